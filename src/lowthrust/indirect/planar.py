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

import time

import jax.numpy as jnp
import numpy as np

from ..flight import end_guess, target_residuals
from ..problem import Problem
from ..solution import verify_solution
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


def solve(problem: Problem, *, init=None, progress=print, **overrides):
    t0 = time.perf_counter()
    opts = read_options(problem, overrides)
    bp = boundary_problem(problem, opts)
    rj = bp.residual_and_jacobian()
    res_fn = bp.residual_function()
    tol = opts["tolerance"]
    found = []
    given = (init.extra.get("shooting_unknowns") if init is not None else None) or []
    if len(given) == bp.layout.size:
        progress("indirect: starting from the given solution's shooting unknowns")
        r = newton_gd(rj, np.asarray(given), residual=res_fn, tol=tol,
                      max_iter=opts["max_iterations"])
        found = [r] if r.converged else []
    estimate = init.extra.get("costate_estimate") if init is not None else None
    if not found and estimate and init.model == problem.model.name:
        z0 = bp.layout.unknowns_from_costates(estimate, float(init.independent["end"]))
        progress(f"indirect: starting from the costate estimate of the given solution ({estimate.get('source')}, "
                 f"stationarity residual {estimate.get('stationarity_residual', float('nan')):.1e})")
        r = newton_gd(rj, z0, residual=res_fn, tol=tol, max_iter=opts["max_iterations"])
        progress(f"  {r.status}: {r.message} ({r.iterations} iterations)")
        found = [r] if r.converged and _admissible(bp, r) else []
    Z0 = starts(problem, bp, opts)
    if not found:
        what = "zero costates" if problem.model.name == "polar_power" else "a random unit costate"
        progress(f"indirect: cold start, Newton from {what}")
        r = newton_gd(rj, Z0[0], residual=res_fn, tol=tol, max_iter=opts["max_iterations"])
        progress(f"  {r.status}: {r.message} ({r.iterations} iterations)")
        found = [r] if r.converged and _admissible(bp, r) else []
    if not found or opts["explore"]:
        progress(f"indirect: vectorised multi-start from {len(Z0)} points")
        more, _ = multi_start(lambda z: bp.residual(z), rj, Z0, tol=tol, polish=min(len(Z0), 8))
        for m in more:
            if _admissible(bp, m) and not any(np.max(np.abs(m.z - f.z)) < 1e-6 * max(1.0, np.max(np.abs(f.z)))
                                              for f in found):
                found.append(m)
    if not found:
        best = r
        sol = build_solution(problem, bp, best, control_tol=opts["control_tolerance"], n_max=opts["max_samples"],
                             wall_time=time.perf_counter() - t0,
                             message=f"no extremal found: {best.message}; try more multi-start points "
                                     "([solver.indirect] multistart) or an --init solution")
        return sol
    found.sort(key=lambda f: float(f.aux["objective"]))
    sols = [build_solution(problem, bp, f, control_tol=opts["control_tolerance"], n_max=opts["max_samples"],
                           wall_time=time.perf_counter() - t0, message=f.message,
                           extra={"extremal_rank": i + 1, "extremals_found": len(found)})
            for i, f in enumerate(found)]
    best = sols[0].with_(others=tuple(o.with_(verification=verify_solution(o)) for o in sols[1:]))
    progress(f"indirect: {len(found)} extremal(s); best J = {best.objective['value']:.12g}")
    return best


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
