"""``lowthrust solve`` on a quaternion problem file: which problem the file poses, and the driver.

The file decides (``[objective]``, ``[final]``):

=====================================  ===========================================================
fixed ``[final] value``                energy-optimal, fixed duration: every extremal found by the
                                       target homotopies (+-Lambda*) and the multi-start, polished,
                                       ranked by J
``free = true``, ``time_weight = w>0``  ``J + w T``: from the energy extremals at the guess, a
                                       continuation in the price from ``H(T_guess)`` to ``w``
``free = true``, ``name = final_time``  minimum time, ``|p| <= 1``: continuation in the price until
                                       the weighted extremal is saturated all along, then the
                                       minimum-time BVP
``free = true``, no price              the paper's formulation: `quaternion_scan` (J(T), H(T))
=====================================  ===========================================================

Every extremal becomes a `Solution` (control as dense samples, initial costates in ``extra``); the
best one is returned, the others ride in ``extra["_others"]``; ``extra["report_rows"]`` holds the
lines of the reproduction report (J per extremal, H, the paper's qualitative features checked one
by one, RK4 against the adaptive integrator).
"""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ..flight import end_guess
from ..problem import Problem
from ..solution import Solution, verify_solution
from .chain import PathEnd, run_chain
from .continuation import pseudo_arclength
from .options import read_options
from .pmp import FixedIntegrator
from .quaternion import (
    ENERGY,
    TIME,
    WEIGHTED,
    Extremal,
    Params,
    Reorientation,
    _target,
    dedupe_and_rank,
    end_hamiltonian,
    find_energy_extremals,
    polish,
    profile,
    supports,
    target_sign,
)
from .quaternion_report import _failure, feature_rows, to_solution
from .quaternion_scan import scan_free_duration


def _quiet(*a, **k):
    pass


def mode_of(problem: Problem) -> str:
    if problem.objective.name == "final_time":
        return "time"
    if problem.final.free:
        return "weighted" if problem.time_weight > 0 else "scan"
    return "energy"


def print_scales(problem: Problem, progress):
    sc = getattr(problem, "scales", None) or {}
    if sc:
        progress("scales (paper 000 section 3): " + ", ".join(f"{k} = {v:.12g}" for k, v in sc.items()))

# --------------------------------------------------------------------------------------------
# Free end: price on time, minimum time


def weighted_from_energy(problem, opts, ext: Extremal, w_target: float, progress=_quiet, bvps=None):
    """``J + w T`` extremal by pseudo-arclength continuation in ``log w`` from ``w0 = H(T0)`` of the
    fixed-T energy extremal ``ext`` (at ``w0``, ``T0`` is stationary) to ``w_target``. ``bvps``:
    the (energy, weighted) `Reorientation` pair to reuse (their compiled functions)."""
    energy, wbvp = bvps or (Reorientation(problem, opts, ENERGY), Reorientation(problem, opts, WEIGHTED))
    T0 = ext.params.end
    w0 = end_hamiltonian(energy, ext)
    if not (w0 > 0 and w_target > 0):
        return None
    target = jnp.asarray(ext.params.target, float)
    z0 = np.concatenate([np.asarray(ext.paper.z), [T0]])
    progress(f"indirect: price on time from w0 = H(T0) = {w0:.6g} (T0 = {T0:.6g}) to w = {w_target:.6g}")

    def rjp(z, lw):
        return wbvp.rjp_price(jnp.asarray(z), jnp.asarray(lw, float), target, T0)

    res = pseudo_arclength(rjp, z0, float(np.log(w0)), float(np.log(w_target)), step=0.25, max_step=2.0,
                           max_steps=200, tol=1e-11, progress=progress, label="price")
    if not res.reached:
        progress(f"  {res.message}")
        return None
    params = Params(ext.params.target, float(res.z[6]), w_target)
    r = wbvp.newton(res.z, params)
    if not r.converged:
        return None
    out = Extremal(WEIGHTED, params, r, origin=ext.origin + ", price continuation")
    return polish(wbvp, out, progress)


def time_from_energy(problem, opts, ext: Extremal, progress=_quiet, max_steps=200, bvps=None):
    """Minimum-time extremals from the energy extremal ``ext``: pseudo-arclength continuation
    (`continuation.pseudo_arclength`, through folds) of the ``J + w T`` extremal in ``log w`` from
    ``w0 = H(T0)``; at accepted points (``w`` at least ``weight_factor`` times the last try) the
    minimum-time BVP is tried from the weighted costates rescaled to ``|lam(0)| = 1`` with
    ``lam0 = -(1 + w)``, which is exact once the weighted extremal is saturated all along. A
    minimum-time extremal ending at the other sign of Lambda* than ``ext`` belongs to another
    family: it is kept and the continuation goes on. Returns a list (possibly empty).
    ``bvps``: the (energy, weighted, time) triple to reuse."""
    energy, wbvp, tbvp = bvps or (Reorientation(problem, opts, ENERGY), Reorientation(problem, opts, WEIGHTED),
                                  Reorientation(problem, opts, TIME))
    target = ext.params.target
    tq = jnp.asarray(target, float)
    T0 = ext.params.end
    sign = target_sign(ext.xf, target)
    w0 = end_hamiltonian(energy, ext)
    if not w0 > 0:
        return []
    found = []
    state = {"w_try": w0}
    progress(f"indirect: minimum time by continuation in the price on time from w = H(T0) = {w0:.6g}")

    def attempt(z, lw, aux):
        """At an accepted point of the price path: the minimum-time BVP from it; stops the path
        with a reason when it found this family's minimum-time extremal."""
        w = float(np.exp(lw))
        if w < state["w_try"]:
            return None
        state["w_try"] = w * opts["weight_factor"]
        lam8 = np.asarray(tbvp.embed(jnp.asarray(np.concatenate([z[:6], [z[6], -1.0]]))))[:8]
        scale = float(np.linalg.norm(lam8))
        zt = np.concatenate([z[:6] / scale, [z[6], -(1.0 + w) / scale]])
        rt = tbvp.newton(zt, Params(target, z[6], w), max_iter=25)
        if rt.converged and float(rt.z[7]) < 0 and float(rt.z[6]) > 0:
            T = float(rt.z[6])
            same = target_sign(np.asarray(rt.aux["zf"])[:8], target) == sign
            progress(f"  minimum-time BVP converged from w = {w:.6g} (T(w) = {z[6]:.6g}): T = {T:.12g}"
                     + ("" if same else " (ends at the other sign of Lambda*: another family; kept)"))
            if same or all(abs(T - f.end) > 1e-9 for f in found):
                origin = ext.origin + f", price continuation to w = {w:.4g}"
                out = Extremal(TIME, Params(target, T, w), rt, origin=origin)
                found.append(polish(tbvp, out, progress))
            if same:
                return f"minimum-time extremal of this family from w = {w:.6g}: T = {T:.12g}"
            state["w_try"] = 4.0 * w  # the same jump is likely from nearby prices
        return None

    def rjp(z, lw):
        return wbvp.rjp_price(jnp.asarray(z), jnp.asarray(lw, float), tq, T0)

    z0 = np.concatenate([np.asarray(ext.paper.z), [T0]])
    res = pseudo_arclength(rjp, z0, float(np.log(w0)), float(np.log(w0) + np.log(1e6)), step=0.25, max_step=2.0,
                           max_steps=max_steps, tol=1e-11, stop=attempt, label="price")
    if not res.stopped:
        progress(f"  price continuation ended without a minimum-time extremal of this family: {res.message}")
    return found


# --------------------------------------------------------------------------------------------
# The paper's RK4 against the adaptive integrator


def rk4_rows(problem, opts, bvp: Reorientation, ext: Extremal, steps_list, progress=_quiet):
    """J by the paper's RK4 (the full BVP re-solved with each step count) against the adaptive J."""
    rows, table = [], []
    J_ad = ext.J
    for steps in steps_list:
        o = dict(opts, integrator="rk4", steps=int(steps))
        fb = Reorientation(problem, o, bvp.kind)
        fb.integrator = FixedIntegrator(steps=int(steps), scheme="rk4")
        z0 = np.asarray(ext.result.z) if ext.formulation == "full" else np.asarray(fb.embed(jnp.asarray(ext.paper.z)))
        r = fb.newton(z0, ext.params, formulation="full")
        J = float(r.aux["objective"])
        table.append({"steps": int(steps), "J": J, "dJ": J - J_ad, "residual": float(r.residual_norm),
                      "status": r.status})
        rows.append(f"RK4 with {steps} steps: J = {J:.12f}, J - J(adaptive DOP853) = {J - J_ad:+.3e} "
                    f"(shooting {r.status}, |r| = {r.residual_norm:.1e})")
    return rows, table


# --------------------------------------------------------------------------------------------
# The chain as strategy objects (`chain.run_chain`): the energy extremals at the guessed duration
# start every mode; the mode's path (polish, price continuation, minimum-time continuation) and the
# report rows finish it; the paper's free-duration formulation is a scan (`quaternion_scan`)


@dataclasses.dataclass
class _Run:
    """One solve's context for the chain's strategies: the problem, its options and mode, the
    energy BVP, the target and guessed duration, the given solution's reduced costates."""

    problem: Problem
    opts: dict
    mode: str
    energy: Reorientation
    init_z: np.ndarray | None
    say: object
    t0: float
    timing: dict = dataclasses.field(default_factory=dict)
    label: str = "indirect"
    no_start: str = "no energy extremal"

    def failure(self, message):
        return _failure(self.problem, self.mode, self.t0)


@dataclasses.dataclass
class _Finals:
    """A path's converged extremals, distinct and ranked, and the BVP they solve."""

    finals: list
    bvp: Reorientation


@dataclasses.dataclass(frozen=True)
class EnergyExtremals:
    """Start (every mode): `find_energy_extremals` at the guessed duration (from the given solution's
    reduced costates when it has them), the list possibly empty (the scan still runs)."""

    name: str = "energy extremals"

    def run(self, ctx: _Run) -> list:
        target, T0 = _target(ctx.problem), float(end_guess(ctx.problem))
        exts = find_energy_extremals(ctx.energy, Params(target, T0), ctx.say, ctx.init_z)
        ctx.say(f"indirect: {len(exts)} distinct energy extremal(s) at T = {T0:.9g}: "
                + ", ".join(f"J = {e.J:.10g} ({'+' if target_sign(e.xf, target) > 0 else '-'}Lambda*)"
                            for e in exts))
        return exts


def _ranked(finals, bvp, key, what) -> PathEnd:
    finals = sorted(dedupe_and_rank([f for f in finals if f.result.converged]), key=key)
    n = len(finals)
    return PathEnd(_Finals(finals, bvp), bool(finals), f"{n} {what} extremal{'' if n == 1 else 's'}",
                   f"no {what} extremal")


@dataclasses.dataclass(frozen=True)
class Polish:
    """Path, fixed duration: each energy extremal polished (`polish`), ranked by J."""

    name: str = "polish"

    def run(self, ctx: _Run, exts) -> PathEnd:
        return _ranked([polish(ctx.energy, e, ctx.say) for e in exts], ctx.energy, lambda e: e.J, "energy")


@dataclasses.dataclass(frozen=True)
class PriceContinuation:
    """Path, ``J + w T``: from each energy extremal, the continuation in the price to ``w``
    (`weighted_from_energy`), ranked by J + w T."""

    name: str = "price continuation"

    def run(self, ctx: _Run, exts) -> PathEnd:
        bvp = Reorientation(ctx.problem, ctx.opts, WEIGHTED)
        finals = [weighted_from_energy(ctx.problem, ctx.opts, e, ctx.problem.time_weight, ctx.say, (ctx.energy, bvp))
                  for e in exts]
        return _ranked([f for f in finals if f is not None], bvp, lambda e: e.J, "weighted")


@dataclasses.dataclass(frozen=True)
class MinimumTimePath:
    """Path, minimum time: from each energy extremal, the price continuation until saturated, then
    the minimum-time BVP (`time_from_energy`), ranked by T."""

    name: str = "minimum-time continuation"

    def run(self, ctx: _Run, exts) -> PathEnd:
        bvp = Reorientation(ctx.problem, ctx.opts, TIME)
        triple = (ctx.energy, Reorientation(ctx.problem, ctx.opts, WEIGHTED), bvp)
        finals = [f for e in exts for f in time_from_energy(ctx.problem, ctx.opts, e, ctx.say, bvps=triple)]
        return _ranked(finals, bvp, lambda e: e.end, "minimum-time")


@dataclasses.dataclass(frozen=True)
class ScanFinish:
    """Finish, the paper's free duration with no price: the scan of J(T), H(T) from the energy
    extremals (`scan_free_duration`)."""

    def run(self, ctx: _Run, exts) -> Solution:
        return scan_free_duration(ctx.problem, ctx.opts, ctx.energy, exts, progress=ctx.say, t_start=ctx.t0)


@dataclasses.dataclass(frozen=True)
class ReportFinish:
    """Finish: every extremal a `Solution` (the first the answer, the others in ``others``) and the
    reproduction report's rows (``extra["report_rows"]``): one per extremal, the end Hamiltonian,
    the paper's features checked, RK4 against the adaptive integrator."""

    def run(self, ctx: _Run, fin: _Finals) -> Solution:
        problem, opts, mode, progress, t0 = ctx.problem, ctx.opts, ctx.mode, ctx.say, ctx.t0
        finals, bvp = fin.finals, fin.bvp
        rows = []
        sols = [to_solution(problem, bvp, f, opts, rank=i + 1, count=len(finals), wall=time.perf_counter() - t0)
                for i, f in enumerate(finals)]
        best_ext, best = finals[0], sols[0]
        pub = problem.published
        if mode == "energy":
            if "t_star" in pub:
                rows.append(f"paper's t* = {pub['t_star']} (used here as the fixed duration T = {best_ext.end:.6f})")
            for i, (f, s) in enumerate(zip(finals, sols)):
                rows.append(f"extremal {i + 1} of {len(finals)} ({s.extra['end_sign']}, {f.found_by}): J = "
                            f"{f.J:.10g}, shooting |r| = {f.result.residual_norm:.1e} ({f.formulation}), H(T) = "
                            f"{s.extra['hamiltonian_end']:.6g} (spread along {s.extra['hamiltonian_spread']:.1e}) "
                            f"so dJ/dT = {-s.extra['hamiltonian_end']:.6g}: T is not a stationary duration")
            if opts["rk4_steps"]:
                progress("indirect: RK4 against adaptive DOP853 (the paper's integrator)")
                r4, table = rk4_rows(problem, opts, ctx.energy, best_ext, opts["rk4_steps"], progress)
                rows += r4
                best.extra["rk4_table"] = table
        elif mode == "weighted":
            for i, (f, s) in enumerate(zip(finals, sols)):
                rows.append(f"extremal {i + 1} of {len(finals)} ({s.extra['end_sign']}): T = {f.end:.10g}, J = "
                            f"{s.objective['value']:.10g}, J + w T = {s.extra['total_cost']:.10g} "
                            f"(w = {problem.time_weight}), "
                            f"H(T) = {s.extra['hamiltonian_end']:.6g} (= w at a stationary T), |r| = "
                            f"{f.result.residual_norm:.1e}")
        else:
            for i, (f, s) in enumerate(zip(finals, sols)):
                rows.append(f"minimum time {i + 1} of {len(finals)} ({s.extra['end_sign']}, from the energy "
                            f"extremal {f.origin}): T = {f.end:.10g} (= "
                            f"{f.end * float(pub.get('time_unit_hours', np.nan)):.6g} h), "
                            f"|p| = 1 to {s.extra['max_abs_pnorm_minus_1']:.1e}, |r| = {f.result.residual_norm:.1e}")
            if "t_star" in pub:
                feasible = "feasible" if finals[0].end < float(pub["t_star"]) else "infeasible"
                rows.append(f"paper's duration t* = {pub['t_star']} vs minimum time {finals[0].end:.6f}: the "
                            f"paper's duration is {feasible} with |p| <= 1")
        for i, f in enumerate(finals):
            frows = feature_rows(problem, profile(bvp, f))
            rows += [f"extremal {i + 1}: {r}" for r in frows] if len(finals) > 1 else frows
        others = tuple(s.with_(verification=verify_solution(s)) for s in sols[1:])
        best = best.with_extra(report_rows=rows).with_(wall_time=time.perf_counter() - t0, others=others)
        for r in rows:
            progress("  " + r)
        return best


#: each mode's path (`mode_of`); the scan has none, its finish is the scan
PATHS = {"energy": (Polish(),), "weighted": (PriceContinuation(),), "time": (MinimumTimePath(),), "scan": ()}


def solve_quaternion(problem: Problem, *, init=None, progress=print, **overrides):
    """`EnergyExtremals`, the mode's path (`PATHS`) and `ReportFinish` (`ScanFinish` for the scan),
    run by `chain.run_chain`."""
    t0 = time.perf_counter()
    progress = progress or _quiet
    opts = read_options(problem, overrides)
    print_scales(problem, progress)
    mode = mode_of(problem)
    init_z = None
    if init is not None and "reduced_costates0" in init.extra:
        init_z = np.asarray(init.extra["reduced_costates0"], float)[:6]
    ctx = _Run(problem, opts, mode, Reorientation(problem, opts, ENERGY), init_z, progress, t0)
    finish = ScanFinish() if mode == "scan" else ReportFinish()
    return run_chain([EnergyExtremals()], PATHS[mode], finish, ctx, progress)


#: the quaternion family's entry point (`lowthrust.indirect.FAMILIES`), with `supports`
solve = solve_quaternion

__all__ = ["end_hamiltonian", "feature_rows", "mode_of", "profile", "rk4_rows", "solve", "solve_quaternion",
           "supports", "time_from_energy", "to_solution", "weighted_from_energy"]
