r"""Paper 001's planar problems by the maximum principle: ``polar_power`` and ``solar_sail``.

polar_power (energy optimal, fixed T, free final phi)
    ``H = -|a|^2 + lam · f``; the control law is the generic `energy_law` (``a = (lam_vr,
    lam_vphi) / 2``, derived from the model's rhs by AD). Transversality from the targets
    ``r, v_r, v_phi``: ``lam_phi(T) = 0``. Unknowns ``lam(0)`` (4); cold start from zero costates,
    else a vectorised multi-start.

solar_sail (minimum time, free t_f, free final phi)
    ``H = lam · f`` (``L = 0``) maximised over the cone angle in closed form, `sail_law`. The
    theta-dependent part of H is ``(a0/r^2) cos^2(theta) (lam_vr cos(theta) + lam_vphi sin(theta))``
    (eq. 7); ``dH/dtheta = 0`` is a cubic in ``cos theta`` that, divided by ``cos^3 theta``, is the
    quadratic ``2 lam_vphi tau^2 + 3 lam_vr tau - lam_vphi = 0`` in ``tau = tan theta``. The
    maximiser is the root with the sign of ``lam_vphi`` (``H(theta) - H(-theta) = 2 cos^2 theta
    lam_vphi sin theta``), which in a cancellation-free form is::

        theta* = atan2(2 lam_vphi, sqrt(9 lam_vr^2 + 8 lam_vphi^2) + 3 lam_vr)  in (-pi/2, pi/2]

    Free final time with ``normalise``: unknowns ``lam(0)`` (4), ``t_f``, ``lam0``; equations the
    3 targets, ``lam_phi(t_f) = 0``, ``H(t_f) = -lam0`` and ``|lam(0)| = 1``. The system is
    autonomous, so ``H`` is constant and a start's ``lam0`` is taken as ``-H(0)``.
"""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ..flight import end_guess, target_residuals
from ..problem import Problem
from ..solution import Solution, verify_solution
from .chain import PathEnd, run_chain
from .options import make_integrator, read_options
from .output import build_solution
from .pmp import BoundaryProblem, energy_law
from .shooting import multi_start, newton_gd


def sail_law(s, x, lam, k):
    """Closed-form maximiser of H over the cone angle (module docstring)."""
    lr, lp = lam[0], lam[1]
    return jnp.reshape(jnp.arctan2(2.0 * lp, jnp.sqrt(9.0 * lr**2 + 8.0 * lp**2) + 3.0 * lr), (1,))


def boundary_problem(problem: Problem, opts: dict) -> BoundaryProblem:
    """The BVP of a planar problem file (no scaling: the models are dimensionless already)."""
    model = problem.model
    k = jnp.asarray(problem.k)
    integ = make_integrator(opts)

    def terminal(s, x):
        return target_residuals(problem, x, k)

    common = dict(model=model, k=k, s0=float(problem.s0), x0=jnp.asarray(problem.x0), terminal=terminal,
                  m=len(problem.targets), transversality=opts["transversality"], integrator=integ)
    if model.name == "polar_power":
        if problem.final.free:
            raise NotImplementedError("polar_power with a free duration")
        law = energy_law(model, k)
        phi = None
        if problem.time_weight:
            w = problem.time_weight

            def phi(s, x):
                return w * s
        return BoundaryProblem(control_law=law, end=float(problem.final.value), free_end=False,
                               phi=phi, running_cost=True, **common)
    if model.name == "solar_sail":
        return BoundaryProblem(control_law=sail_law, end=float(end_guess(problem)), free_end=True,
                               phi=lambda s, x: s, running_cost=False, normalise=True, **common)
    raise NotImplementedError(model.name)


def starts(problem: Problem, bp: BoundaryProblem, opts: dict) -> np.ndarray:
    """Cold starts: zero (or tiny) costates first, then random ones (``seed``, ``multistart``)."""
    rng = np.random.default_rng(opts["seed"])
    n = bp.n
    count = max(1, opts["multistart"])
    lay = bp.layout
    if problem.model.name == "polar_power":
        lams = np.concatenate([np.zeros((1, n)), opts["start_scale"] * rng.standard_normal((count - 1, n))])
        return np.stack([np.asarray(lay.pack(l_)) for l_ in lams])
    # solar sail: random unit costates, lam0 = -H(0) (autonomous: H is constant), t_f from the file
    H = bp.hamiltonian(-1.0)
    out = []
    while len(out) < count:
        lam = rng.standard_normal(n)
        lam /= np.linalg.norm(lam)
        u = sail_law(bp.s0, bp.x0, jnp.asarray(lam), bp.k)
        h0 = float(H(bp.s0, bp.x0, jnp.asarray(lam), u))
        if h0 > 1e-3:
            out.append(np.asarray(lay.pack(lam, bp.end, -h0)))
    return np.stack(out)


# --------------------------------------------------------------------------------------------
# The chain as strategy objects (`chain.run_chain`): the given solution, a cold Newton, the
# vectorised multi-start; with ``explore`` the multi-start as a path that adds the other extremals


@dataclasses.dataclass
class _Run:
    """One solve's context for the chain's strategies: the problem, options, BVP and its compiled
    residual (and Jacobian), the multi-start's points, the last shot (the unsolved answer's)."""

    problem: Problem
    opts: dict
    bp: BoundaryProblem
    rj: object
    res_fn: object
    Z0: np.ndarray
    init: object
    say: object
    t0: float
    timing: dict = dataclasses.field(default_factory=dict)
    last: object = None
    label: str = "indirect"

    def newton(self, z0):
        self.last = newton_gd(self.rj, z0, residual=self.res_fn, tol=self.opts["tolerance"],
                              max_iter=self.opts["max_iterations"])
        return self.last

    @property
    def no_start(self) -> str:
        return f"no extremal found: {self.last.message}; try more multi-start points " \
               "([solver.indirect] multistart) or an --init solution"

    def failure(self, message):
        return build_solution(self.problem, self.bp, self.last, control_tol=self.opts["control_tolerance"],
                              n_max=self.opts["max_samples"], wall_time=time.perf_counter() - self.t0,
                              message=message)


@dataclasses.dataclass
class _Found:
    """The extremals found so far, and whether the multi-start has run."""

    extremals: list
    multistarted: bool = False


@dataclasses.dataclass(frozen=True)
class GivenUnknowns:
    """Start: the given solution's own shooting unknowns."""

    name: str = "given shooting unknowns"

    def run(self, ctx: _Run) -> _Found | None:
        given = (ctx.init.extra.get("shooting_unknowns") if ctx.init is not None else None) or []
        if len(given) != ctx.bp.layout.size:
            return None
        ctx.say("indirect: starting from the given solution's shooting unknowns")
        r = ctx.newton(np.asarray(given))
        return _Found([r]) if r.converged else None


@dataclasses.dataclass(frozen=True)
class GivenCostates:
    """Start: the costate estimate of the given solution (a direct solution's discrete adjoint)."""

    name: str = "given solution's costates"

    def run(self, ctx: _Run) -> _Found | None:
        init = ctx.init
        estimate = init.extra.get("costate_estimate") if init is not None else None
        if not estimate or init.model != ctx.problem.model.name:
            return None
        z0 = ctx.bp.layout.unknowns_from_costates(estimate, float(init.independent["end"]))
        ctx.say(f"indirect: starting from the costate estimate of the given solution ({estimate.get('source')}, "
                f"stationarity residual {estimate.get('stationarity_residual', float('nan')):.1e})")
        r = ctx.newton(z0)
        ctx.say(f"  {r.status}: {r.message} ({r.iterations} iterations)")
        return _Found([r]) if r.converged and _admissible(ctx.bp, r) else None


@dataclasses.dataclass(frozen=True)
class ColdNewton:
    """Start: Newton from the first of the multi-start's points (zero costates for polar_power, a
    random unit costate for the sail)."""

    name: str = "cold start"

    def run(self, ctx: _Run) -> _Found | None:
        what = "zero costates" if ctx.problem.model.name == "polar_power" else "a random unit costate"
        ctx.say(f"indirect: cold start, Newton from {what}")
        r = ctx.newton(ctx.Z0[0])
        ctx.say(f"  {r.status}: {r.message} ({r.iterations} iterations)")
        return _Found([r]) if r.converged and _admissible(ctx.bp, r) else None


def _multi_start(ctx: _Run, found: list) -> list:
    """``found`` and the normal extremals of the vectorised multi-start not already in it."""
    ctx.say(f"indirect: vectorised multi-start from {len(ctx.Z0)} points")
    more, _ = multi_start(lambda z: ctx.bp.residual(z), ctx.rj, ctx.Z0, tol=ctx.opts["tolerance"],
                          polish=min(len(ctx.Z0), 8))
    found = list(found)
    for m in more:
        if _admissible(ctx.bp, m) and not any(np.max(np.abs(m.z - f.z)) < 1e-6 * max(1.0, np.max(np.abs(f.z)))
                                              for f in found):
            found.append(m)
    return found


@dataclasses.dataclass(frozen=True)
class MultiStart:
    """Start: the vectorised multi-start from all the points (`starts`)."""

    name: str = "multi-start"

    def run(self, ctx: _Run) -> _Found | None:
        found = _multi_start(ctx, [])
        return _Found(found, multistarted=True) if found else None


@dataclasses.dataclass(frozen=True)
class Explore:
    """Path (``explore``): the multi-start also after a start found an extremal, for the others."""

    name: str = "explore"

    def run(self, ctx: _Run, found: _Found) -> PathEnd:
        if not ctx.opts["explore"] or found.multistarted:
            return PathEnd(found, True, "", skipped=True)
        more = _multi_start(ctx, found.extremals)
        return PathEnd(_Found(more, True), True, f"explored: {len(more)} extremal(s)")


@dataclasses.dataclass(frozen=True)
class BestExtremal:
    """Finish: the extremals as solutions, the least cost the answer and the others in ``others``."""

    def run(self, ctx: _Run, found: _Found) -> Solution:
        opts = ctx.opts
        ext = sorted(found.extremals, key=lambda f: float(f.aux["objective"]))
        sols = [build_solution(ctx.problem, ctx.bp, f, control_tol=opts["control_tolerance"],
                               n_max=opts["max_samples"], wall_time=time.perf_counter() - ctx.t0, message=f.message,
                               extra={"extremal_rank": i + 1, "extremals_found": len(ext)})
                for i, f in enumerate(ext)]
        best = sols[0].with_(others=tuple(o.with_(verification=verify_solution(o)) for o in sols[1:]))
        ctx.say(f"indirect: {len(ext)} extremal(s); best J = {best.objective['value']:.12g}")
        return best


STARTS = (GivenUnknowns(), GivenCostates(), ColdNewton(), MultiStart())


def solve(problem: Problem, *, init=None, progress=print, **overrides):
    """The `STARTS` in turn, `Explore`, `BestExtremal`, run by `chain.run_chain`."""
    t0 = time.perf_counter()
    say = progress or (lambda *a: None)
    opts = read_options(problem, overrides)
    bp, rj, res = _compiled(problem, opts)
    ctx = _Run(problem, opts, bp, rj, res, starts(problem, bp, opts), init, say, t0)
    return run_chain(STARTS, [Explore()], BestExtremal(), ctx, say)


_COMPILED: dict = {}


def _compiled(problem: Problem, opts) -> tuple:
    """``(bp, rj, res)``: the BVP and its jitted residual (with the Jacobian) for this problem's
    numbers and options, kept for the process: the same problem solved again (auto after the MLM
    in a loop, a benchmark, a notebook) neither traces nor compiles them again (0.6 s a solve for
    the power-limited problem, against 0.1 s for the whole MLM)."""
    key = repr((problem.model.name, problem.objective, np.asarray(problem.x0).tolist(), problem.k.tolist(),
                problem.s0, problem.final, problem.conditions, sorted(dict(opts).items())))
    if key not in _COMPILED:
        if len(_COMPILED) >= 32:  # a sweep over many constants: keep the memory bounded
            _COMPILED.pop(next(iter(_COMPILED)))
        bp = boundary_problem(problem, opts)
        _COMPILED[key] = (bp, bp.residual_and_jacobian(), bp.residual_function())
    return _COMPILED[key]


def _admissible(bp: BoundaryProblem, r) -> bool:
    """A normal extremal of a normalised problem has lam0 < 0 and a positive duration."""
    lam, s_f, lam0, nu = bp.split(jnp.asarray(r.z))
    ok = float(s_f) > float(bp.s0)
    if bp.normalise:
        ok = ok and float(lam0) < 0
    return bool(ok)


def supports(problem: Problem) -> bool:
    m = problem.model.name
    if m == "polar_power":
        return problem.objective.name == "energy" and not problem.final.free
    if m == "solar_sail":
        return problem.objective.name == "final_time" and problem.final.free
    return False


__all__ = ["boundary_problem", "sail_law", "solve", "starts", "supports"]
