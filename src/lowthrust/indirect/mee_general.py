"""The indirect method on the general model ``mee``: minimum fuel (`lowthrust.indirect.fuel`) and
minimum time (under ``[forces]``: `lowthrust.indirect.time_forces`, which starts from this module's
two-body answer).

Minimum time at full thrust is the problem of ``mee_time`` exactly: with ``|u| = 1`` the mass is
``m0 - (T/c) t`` and the thrust direction is paper 001's angles (`models.mee`: the same Gauss
equations and the same J2 term; `tests/test_mee_model.py` checks the flights agree). So a
minimum-time ``mee`` problem (J2 included) is solved as its ``mee_time`` twin by the MEE chain
(`lowthrust.indirect.mee`: cold start or thrust continuation, the global search over
revolutions, the longitude form) and the answer written back in ``mee``: the mass as a state, the
control as the thrust vector at full throttle. Two models, one answer.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..models import MEE_TIME
from ..models.mee import angles_to_rtn
from ..problem import Problem
from ..solution import Solution, verify_solution
from . import fuel


def supports(problem: Problem) -> bool:
    from . import time_forces

    if fuel.supports(problem) or time_forces.supports(problem):
        return True
    if getattr(problem, "forces", None) is not None:
        return False  # the twin below flies two bodies and J2
    if problem.model.name != "mee" or problem.objective.name != "final_time" or not problem.final.free:
        return False
    return all(q in TIME_TARGETS for q in problem.targets) or moving_target(problem)


def moving_target(problem: Problem) -> bool:
    """Minimum time to a moving planet (`problem.terminal.MovingArrival`: its state at the final
    time), with nothing else targeted but the mass."""
    from ..problem.terminal import MovingArrival

    moving = [c for c in problem.conditions if isinstance(c, MovingArrival)]
    return bool(moving) and all(isinstance(c, MovingArrival) or c.quantity == "m" for c in problem.conditions)


#: the targets of minimum time at full thrust: the orbit's elements, or derived ones (an
#: eccentricity without its apse line, an inclination without its node, a semi-major axis), whose
#: transversality conditions the projection onto the end manifold gives (`pmp`: the costate at the
#: end is normal to the manifold the conditions leave free)
TIME_TARGETS = ("p", "ex", "ey", "ix", "iy", "e", "i", "a")


def time_twin(problem: Problem) -> Problem:
    """The ``mee_time`` problem of a minimum-time ``mee`` problem: the initial mass a constant."""
    c = problem.constants
    x0 = np.asarray(problem.x0, float)
    constants = {"mu": c["mu"], "mass": float(x0[6]), "thrust": c["thrust"], "exhaust_velocity": c["exhaust_velocity"],
                 **{n: c[n] for n in ("j2", "radius") if n in c}}  # J2: the same term (models.mee.mee_rates)
    final = problem.final
    if not final.has_guess:
        from ..problem.forms import time_scale

        final = dataclasses.replace(final, guess=problem.s0 + time_scale(problem))
    return dataclasses.replace(problem, model=MEE_TIME, constants=constants, x0=x0[:6], final=final,
                               control_guess=np.zeros(2), control_lower=np.array(MEE_TIME.control_lower),
                               control_upper=np.array(MEE_TIME.control_upper))


def in_mee(sol: Solution, problem: Problem) -> Solution:
    """A ``mee_time`` solution written in ``mee`` (module docstring)."""
    c = problem.constants
    m0 = float(problem.x0[6])
    rate = c["thrust"] / c["exhaust_velocity"]

    def mass(t):
        return m0 - rate * (np.asarray(t, float) - problem.s0)

    t = np.asarray(sol.trajectory["s"], float)
    X = np.column_stack([np.asarray(sol.trajectory["states"], float), mass(t)])
    ang = np.asarray(sol.control["values"], float).reshape(len(sol.control["values"]), -1)
    U = np.array([np.asarray(angles_to_rtn(a[0], a[1])) for a in ang])
    t_end = float(sol.independent["end"])
    xf = np.concatenate([np.asarray(sol.final_state, float), [float(mass(t_end))]])
    from ..solution.build import free_parameters, problem_record, targets_of

    targets, derived = targets_of(problem)
    out = dataclasses.replace(
        sol, model="mee", constants=dict(problem.constants), state_names=list(problem.model.state_names),
        control_names=list(problem.model.control_names), initial_state=np.asarray(problem.x0).tolist(),
        final_state=xf.tolist(), control={**sol.control, "values": U.tolist()}, targets=targets,
        derived_targets=derived, problem=problem_record(problem),
        free_parameters=free_parameters(problem, t_end, xf),
        trajectory={**sol.trajectory, "states": X.tolist()},
        extra={**sol.extra, "solved_as": "mee_time (full thrust: the mass is m0 - (T/c) t), written in mee"},
        verification={}, others=())
    return out.with_(verification=verify_solution(out))


def twin_start(init: Solution | None, problem: Problem) -> Solution | None:
    """A direct ``mee`` solution's costate estimate as a start of the twin's longitude form
    (``mee_longitude``: state ``(p, ex, ey, ix, iy, t)``, ``l`` independent), or None.

    The elements' costates are the same in every form. The twin has no mass: at full thrust
    ``m = m0 - (T/c) t``, so its value function is ``W(l; el, t) = V(el, l, m0 - (T/c) t)`` and its
    time costate ``mu_t = -H_t - (T/c) lam_m``, with ``H_t = lam · f`` the time form's
    Hamiltonian (mass term included, as in `lowthrust.solution.build.costates_in_time_form`):
    ``mu_t = -(lam_el · f_el + lam_l f_l)``, the mass terms cancel."""
    est = init.extra.get("costate_estimate") if init is not None else None
    if not est or init.model != "mee" or not est.get("values"):
        return None
    lam = np.asarray(est["values"][0], float)
    x0 = np.asarray(init.initial_state, float)
    u0 = np.asarray(init.control["values"][0], float)
    f = np.asarray(problem.model.rhs(float(init.independent["start"]), x0, u0, problem.k), float)
    mu = np.concatenate([lam[:5], [-float(np.dot(lam[:6], f[:6]))]])
    nu = est.get("constraint_multipliers") or []
    l_end = float(init.final_state[list(init.state_names).index("l")])
    estimate = {"s": [float(x0[5])], "values": [mu.tolist()], "objective_multiplier": -1.0, "units": "SI",
                "source": f"{est.get('source', 'direct')} (in the mee_time twin's longitude form)",
                "stationarity_residual": est.get("stationarity_residual", float("nan")),
                **({"constraint_multipliers": list(nu)} if len(nu) == len(problem.conditions) else {})}
    return dataclasses.replace(init, model="mee_longitude", method="mlm",
                               independent={"name": "l", "start": float(x0[5]), "end": l_end},
                               extra={"costate_estimate": estimate}, others=())


def solve(problem: Problem, *, init=None, progress=print, **overrides) -> Solution:
    from . import mee, time_forces

    if fuel.supports(problem):
        return fuel.solve(problem, init=init, progress=progress, **overrides)
    if time_forces.supports(problem):
        return time_forces.solve(problem, init=init, progress=progress, **overrides)

    t0 = time.perf_counter()
    say = progress or (lambda *a: None)
    say("indirect/mee: minimum time at full thrust: solved as the mee_time problem (the mass m0 - (T/c) t)")
    if moving_target(problem):
        return _to_moving_planet(problem, init, say, t0, overrides)
    twin = time_twin(problem)
    sol = mee.solve(twin, init=twin_start(init, problem), progress=progress, **overrides)
    best = in_mee(sol, problem)
    others = tuple(in_mee(o, problem) for o in sol.others)
    return best.with_(others=others, wall_time=time.perf_counter() - t0)


def _to_moving_planet(problem: Problem, init, say, t0, overrides) -> Solution:
    """Minimum time to a moving planet: the twin's time form shot from the direct answer's costates.

    The conditions move with the planet, ``g(t_f, x_f) = 0``: the free end's condition is
    ``H(t_f) + lam0 + nu . dg/dt = 0`` (`pmp.BoundaryProblem`, the generic mechanism: ``dg/dt`` by
    differentiating the planet's interpolated table), the costates at the end normal to the
    manifold the conditions leave free. No global search over revolutions: the direct method's
    basin is the extremal's. ``init``: a direct solution with its ``costate_estimate`` (`auto`
    runs the MLM first); the elements' and the longitude's costates are the twin's (its value
    function is ``mee``'s at ``m = m0 - (T/c) t``), the mass costate drops out."""
    from . import mee
    from .options import read_options
    from .output import build_solution

    est = init.extra.get("costate_estimate") if init is not None else None
    twin = time_twin(problem)
    if not est or init.model != "mee" or not est.get("values"):
        raise ValueError("minimum time to a moving planet starts from a direct solution's costates: run the MLM "
                         "first (lowthrust solve FILE does), or give --init with its solution")
    opts = read_options(twin, overrides)
    tr = mee.MeeTransfer(twin, opts)
    lam = np.asarray(est["values"], float)[:, :6]
    start = {**est, "values": lam.tolist()}
    if len(est.get("constraint_multipliers") or []) != tr.m:
        start.pop("constraint_multipliers", None)
    z0 = tr.unknowns_from_costates(start, float(init.independent["end"]))
    say(f"indirect/mee: to a moving planet: the time form shot from the direct answer's costates "
        f"({est.get('source')}, stationarity residual {est.get('stationarity_residual', float('nan')):.1e})")
    r = tr.shoot(z0, tr.p())
    say(f"indirect/mee: {r.status}, |r| = {r.residual_norm:.1e}, t_f = {tr.hours(r.aux):.6f} h")
    bp = tr.bp(tr.p(), True)
    sol = build_solution(twin, bp, r, state_scale=tr.D, s_scale=tr.S, control_tol=opts["control_tolerance"],
                         n_max=opts["max_samples"], angle_controls=(0,), message=r.message,
                         wall_time=time.perf_counter() - t0,
                         extra={"final_time_hours": tr.hours(r.aux),
                                "chain": "the time form from the direct answer's costates (a moving planet)"})
    from ..solution import Status

    if tr.admissible(r, accept=mee.CROSS_CHECK_ACCEPT):
        if not r.converged:  # a stall at the integrator's floor is a solve: its residual says so
            sol = sol.with_(status=Status.CONVERGED, message=f"{r.status} at |r| = {r.residual_norm:.1e} <= "
                                                             f"{mee.CROSS_CHECK_ACCEPT:g} (the integration's floor)")
    else:
        sol = sol.with_(status=Status.NOT_CONVERGED if r.converged else sol.status,
                        message=f"no normal extremal from the direct answer's costates ({r.status}, |r| = "
                                f"{r.residual_norm:.1e})")
    return in_mee(sol, problem).with_(wall_time=time.perf_counter() - t0)


__all__ = ["in_mee", "moving_target", "solve", "supports", "time_twin"]
