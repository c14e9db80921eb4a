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
from ..solution import verify_solution
from .continuation import pseudo_arclength
from .options import read_options
from .output import build_solution
from .pmp import FixedIntegrator, hamiltonian
from .quaternion import (
    ENERGY,
    TIME,
    WEIGHTED,
    Extremal,
    Params,
    Reorientation,
    _target,
    along,
    dedupe_and_rank,
    find_energy_extremals,
    polish,
    reduce_costates,
    target_sign,
)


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


def end_hamiltonian(bvp: Reorientation, ext: Extremal) -> float:
    """H at the end of an extremal, from the final point of its own flight."""
    zf = np.asarray(ext.result.aux["zf"])
    xf, lf = jnp.asarray(zf[:8]), jnp.asarray(zf[8:16])
    lam0 = -1.0
    if bvp.kind == TIME:
        lam0 = float(ext.result.z[-1])
    u = bvp.law(0.0, xf, lf, bvp.k)
    L = None if bvp.kind == TIME else bvp.model.running_cost
    return float(hamiltonian(bvp.model, bvp.k, lam0, L)(ext.end, xf, lf, u))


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
# Along an extremal: the paper's qualitative features


def _extremum_time(t, y, i):
    """Parabolic refinement of a sampled extremum at index i."""
    if 0 < i < len(t) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return float(t[i] + 0.5 * (y0 - y2) / den * (t[i + 1] - t[i]))
    return float(t[i])


def _interior_extrema(t, y):
    """Times of the local extrema of samples ``y(t)`` strictly inside the interval."""
    d = np.diff(y)
    idx = np.where(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0] + 1
    return [_extremum_time(t, y, i) for i in idx]


def _sign_changes(t, y):
    idx = np.where(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return [float(t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])) for i in idx]


def profile(bvp: Reorientation, ext: Extremal, n=4001) -> dict:
    """Dense samples along an extremal with c, e, |p| and the quaternion components."""
    nodes = np.linspace(float(bvp.problem.s0), ext.end, n)
    a = along(bvp, ext, nodes)
    x = a["x"]
    e = np.sqrt(np.maximum(0.0, 1 + x[:, 2] ** 2 * (x[:, 1] ** 2 + x[:, 2] ** 2 / x[:, 0] ** 2 - 2 / x[:, 0])))
    a.update(c=x[:, 2], e=e, pnorm=np.linalg.norm(a["p"], axis=1), L=x[:, 4:8])
    return a


def feature_rows(problem: Problem, prof: dict) -> list[str]:
    """The paper's qualitative features named in ``[published]``, each "holds" or "differs"."""
    pub = problem.published
    t, c, e = prof["t"], prof["c"], prof["e"]
    T = float(t[-1])
    tol = float(pub.get("feature_time_tolerance", 0.02 * T))
    rows = []

    def at_time(name, what, series, key):
        if key not in pub:
            return
        sgn = series if what == "maximum" else -series
        i = int(np.argmax(sgn[1:-1])) + 1
        tt = _extremum_time(t, sgn, i)
        d = tt - float(pub[key])
        verdict = "holds" if abs(d) <= tol else "differs"
        rows.append(f"{what} of {name} at t = {tt:.6f} ({name} = {series[i]:.6f}); paper t = {pub[key]}: "
                    f"{verdict} (|dt| = {abs(d):.4f}, tolerance {tol:g})")

    at_time("c", "maximum", c, "c_max_time")
    at_time("e", "minimum", e, "e_min_time")
    at_time("e", "maximum", e, "e_max_time")
    at_time("c", "minimum", c, "c_min_time")
    if "near_circular_time" in pub:
        i = int(np.argmin(e))
        tt = _extremum_time(t, -e, i)
        ok = abs(tt - float(pub["near_circular_time"])) <= tol and e[i] <= 0.1
        rows.append(f"near-circular passage: min e = {e[i]:.6f} at t = {tt:.6f}; paper: close to circular at "
                    f"t = {pub['near_circular_time']}: {'holds' if ok else 'differs'} (e <= 0.1 and |dt| <= {tol:g})")
    i, j = int(np.argmax(e)), int(np.argmin(c))
    rows.append(f"extremes along the flight: max e = {e[i]:.6f} at t = {t[i]:.4f}, min c = {c[j]:.6f} at "
                f"t = {t[j]:.4f}, min e = {np.min(e):.6f} at t = {t[int(np.argmin(e))]:.4f}"
                + (" (a near-rectilinear passage)" if e[i] > 0.99 else ""))
    if "e_max_time" in pub:
        i = int(np.argmax(e))
        ok = e[i] > e[0] and e[i] > 0.9
        rows.append(f"maximum eccentricity {e[i]:.6f} (initial {e[0]:.6f}); paper: close to one and above the "
                    f"initial value: {'holds' if ok else 'differs'} (criterion e_max > e0 and e_max > 0.9)")
    if "extrema_count" in pub:
        want = str(pub["extrema_count"])
        nc, ne = len(_interior_extrema(t, c)), len(_interior_extrema(t, e))
        ok = (nc == 1 and ne == 1) if want == "one" else (nc > 1 or ne > 1)
        said = "exactly one each" if want == "one" else "several"
        rows.append(f"interior extrema: c has {nc}, e has {ne}; paper: {said}: {'holds' if ok else 'differs'}")
    if "p_at_time" in pub:
        ta = float(pub["p_at_time"])
        p = np.array([np.interp(ta, t, prof["p"][:, j]) for j in range(3)])
        want = float(pub.get("p1_p2_value", 0.0))
        ok = abs(p[0] - want) <= 0.003 and abs(p[1] - want) <= 0.003
        rows.append(f"p1 = {p[0]:.5f}, p2 = {p[1]:.5f} at t = {ta}; paper: p1 ≈ p2 ≈ {want}: "
                    f"{'holds' if ok else 'differs'} (within 0.003)")
    if "lambda_feature_time" in pub:
        tl = float(pub["lambda_feature_time"])
        for name in pub.get("lambda_sign_changes", []):
            j = ["L0", "L1", "L2", "L3"].index(name)
            ch = _sign_changes(t, prof["L"][:, j])
            near = min(ch, key=lambda s: abs(s - tl)) if ch else None
            ok = near is not None and abs(near - tl) <= tol
            rows.append(f"{name} changes sign at t = {', '.join(f'{s:.4f}' for s in ch) or 'never'}; paper: at "
                        f"t = {tl}: {'holds' if ok else 'differs'}"
                        + (f" (nearest |dt| = {abs(near - tl):.4f})" if ch else ""))
        for name in pub.get("lambda_local_extrema", []):
            j = ["L0", "L1", "L2", "L3"].index(name)
            ex = _interior_extrema(t, prof["L"][:, j])
            near = min(ex, key=lambda s: abs(s - tl)) if ex else None
            ok = near is not None and abs(near - tl) <= tol
            rows.append(f"{name} has local extrema at t = {', '.join(f'{s:.4f}' for s in ex) or 'none'}; paper: a "
                        f"local extremum at t = {tl}: {'holds' if ok else 'differs'}"
                        + (f" (nearest |dt| = {abs(near - tl):.4f})" if ex else ""))
    if pub.get("slow_quaternion", False):
        L = prof["L"]
        span = np.max(L, axis=0) - np.min(L, axis=0)
        rows.append("quaternion component ranges over the flight: " + ", ".join(f"L{j} {span[j]:.4f}" for j in range(4))
                    + f"; paper: slowly changing: {'holds' if np.max(span) < 0.1 else 'differs'} (all ranges < 0.1)")
    return rows


# --------------------------------------------------------------------------------------------
# Solutions


def to_solution(problem: Problem, bvp: Reorientation, ext: Extremal, opts, *, rank, count, wall, extra=None):
    form = ext.formulation
    p = ext.params
    bp = bvp.boundary_problem(jnp.asarray(p.target), p.end, p.w, form)
    res = ext.result
    if form == "paper":
        res = dataclasses.replace(res, z=np.asarray(bvp.embed(jnp.asarray(res.z))))
    lam8 = np.asarray(res.z)[:8]
    _, n0, kappa = reduce_costates(bvp.quat0, jnp.asarray(lam8))
    sign = target_sign(ext.xf, p.target)
    info = {
        "extremal_rank": rank, "extremals_found": count, "origin": ext.origin, "also_found_by": list(ext.also),
        "end_sign": "+Lambda*" if sign > 0 else "-Lambda*",
        "formulation": form,
        "objective_paper_gauge": float(ext.paper.aux["objective"]),
        "objective_full": float(ext.full.aux["objective"]) if ext.full is not None and ext.full.converged else None,
        "residual_paper_gauge": float(ext.paper.residual_norm),
        "reduced_costates0": np.asarray(ext.paper.z).tolist(),
        "reduced_costates_names": ["rho", "s1", "e", "N1", "N2", "N3"] + (["T"] if bvp.free_end else [])
        + (["lam0"] if bvp.normalise else []),
        "chi_minus_N3_over_2_at_0": float(kappa), "N0_at_0": float(n0),
        "invariants_drift_paper_gauge": np.asarray(ext.paper.aux.get("invariants", [np.nan, np.nan])).tolist(),
        "kind": bvp.kind,
        **(extra or {}),
    }
    sol = build_solution(problem, bp, res, control_tol=opts["control_tolerance"], n_max=opts["max_samples"],
                         wall_time=wall, message=res.message, extra=info)
    H = np.asarray(sol.trajectory["hamiltonian"])
    more = {"hamiltonian_end": float(H[-1]), "hamiltonian_spread": float(np.max(H) - np.min(H))}
    if bvp.kind == TIME:
        # the file's objective is final_time (the end of t), which the verifiers recompute
        U = np.asarray(sol.control["values"])
        more.update(minimum_time=float(sol.independent["end"]),
                    max_abs_pnorm_minus_1=float(np.max(np.abs(np.linalg.norm(U, axis=1) - 1.0))))
    if bvp.kind == WEIGHTED:
        more["price_on_time"] = float(p.w)
    return sol.with_extra(**more)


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


def solve_quaternion(problem: Problem, *, init=None, progress=print, **overrides):
    t0 = time.perf_counter()
    progress = progress or _quiet
    opts = read_options(problem, overrides)
    print_scales(problem, progress)
    mode = mode_of(problem)
    target = _target(problem)
    T0 = float(end_guess(problem))
    energy = Reorientation(problem, opts, ENERGY)
    init_z = None
    if init is not None and "reduced_costates0" in init.extra:
        init_z = np.asarray(init.extra["reduced_costates0"], float)[:6]
    exts = find_energy_extremals(energy, Params(target, T0), progress, init_z)
    progress(f"indirect: {len(exts)} distinct energy extremal(s) at T = {T0:.9g}: "
             + ", ".join(f"J = {e.J:.10g} ({'+' if target_sign(e.xf, target) > 0 else '-'}Lambda*)" for e in exts))
    if mode == "scan":
        from .quaternion_scan import scan_free_duration

        return scan_free_duration(problem, opts, energy, exts, progress=progress, t_start=t0)
    if mode == "energy":
        finals = [polish(energy, e, progress) for e in exts]
        bvp = energy
        key = lambda e: e.J  # noqa: E731
    elif mode == "weighted":
        bvp = Reorientation(problem, opts, WEIGHTED)
        finals = [f for f in (weighted_from_energy(problem, opts, e, problem.time_weight, progress, (energy, bvp))
                              for e in exts) if f is not None]
        key = lambda e: e.J  # noqa: E731  (J + w T)
    else:
        bvp = Reorientation(problem, opts, TIME)
        triple = (energy, Reorientation(problem, opts, WEIGHTED), bvp)
        finals = [f for e in exts for f in time_from_energy(problem, opts, e, progress, bvps=triple)]
        key = lambda e: e.end  # noqa: E731
    finals = [f for f in finals if f.result.converged]
    finals = sorted(dedupe_and_rank(finals), key=key)
    if not finals:
        return _failure(problem, mode, t0)
    rows = []
    sols = []
    for i, f in enumerate(finals):
        sols.append(to_solution(problem, bvp, f, opts, rank=i + 1, count=len(finals), wall=time.perf_counter() - t0))
    best_ext, best = finals[0], sols[0]
    # report rows: one per extremal, the end Hamiltonian, the features, RK4
    pub = problem.published
    if mode == "energy":
        if "t_star" in pub:
            rows.append(f"paper's t* = {pub['t_star']} (used here as the fixed duration T = {best_ext.end:.6f})")
        for i, (f, s) in enumerate(zip(finals, sols)):
            rows.append(f"extremal {i + 1} of {len(finals)} ({s.extra['end_sign']}, {f.found_by}): J = {f.J:.10g}, "
                        f"shooting |r| = {f.result.residual_norm:.1e} ({f.formulation}), H(T) = "
                        f"{s.extra['hamiltonian_end']:.6g} (spread along {s.extra['hamiltonian_spread']:.1e}) so "
                        f"dJ/dT = {-s.extra['hamiltonian_end']:.6g}: T is not a stationary duration")
        if opts["rk4_steps"]:
            progress("indirect: RK4 against adaptive DOP853 (the paper's integrator)")
            r4, table = rk4_rows(problem, opts, energy, best_ext, opts["rk4_steps"], progress)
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
            rows.append(f"minimum time {i + 1} of {len(finals)} ({s.extra['end_sign']}, from the energy extremal "
                        f"{f.origin}): T = {f.end:.10g} (= {f.end * float(pub.get('time_unit_hours', np.nan)):.6g} h), "
                        f"|p| = 1 to {s.extra['max_abs_pnorm_minus_1']:.1e}, |r| = {f.result.residual_norm:.1e}")
        if "t_star" in pub:
            feasible = "feasible" if finals[0].end < float(pub["t_star"]) else "infeasible"
            rows.append(f"paper's duration t* = {pub['t_star']} vs minimum time {finals[0].end:.6f}: the paper's "
                        f"duration is {feasible} with |p| <= 1")
    for i, f in enumerate(finals):
        frows = feature_rows(problem, profile(bvp, f))
        rows += [f"extremal {i + 1}: {r}" for r in frows] if len(finals) > 1 else frows
    best = best.with_extra(report_rows=rows).with_(
        wall_time=time.perf_counter() - t0, others=tuple(s.with_(verification=verify_solution(s)) for s in sols[1:]))
    for r in rows:
        progress("  " + r)
    return best


def _failure(problem, mode, t0):
    """No extremal: a Solution of the best attempt (or of zero thrust), marked not converged."""
    from ..solvers import fly_problem

    sol = fly_problem(problem)
    return sol.with_(status="not_converged", method="indirect", wall_time=time.perf_counter() - t0,
                     message=(f"no {mode} extremal found: try more multi-start points ([solver.indirect] multistart), "
                              "a larger start_scale, or --init with a solution of a nearby problem"))


__all__ = ["feature_rows", "mode_of", "profile", "rk4_rows", "solve_quaternion", "time_from_energy", "to_solution",
           "weighted_from_energy"]
