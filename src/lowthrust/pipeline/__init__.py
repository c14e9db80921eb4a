"""Chains of methods and forms: what runs around a method when the user gives it no start, or
when the problem is solved in another form. No solver calls another; the chains live here, and
`lowthrust.solvers.solve` runs every method through `run`.

- **auto** (the default method, `lowthrust.pipeline.auto`): the direct method, then the indirect
  one from its costates where it applies; the best verified answer, the others beside it.
- **A free departure** (a window of departure epochs, a launch v-infinity bound;
  `lowthrust.pipeline.window`): the fixed-departure problem solved at each point of a search
  moved by the optimum's own sensitivities.

- **The longitude form.** A problem on the grid ``[control] grid = "longitude"`` (the default of
  model ``mee``) is solved in its longitude form (`lowthrust.problem.forms`: nodes at equal steps
  of true longitude, phase-locked to the orbit) and written back in time
  (`lowthrust.solution.build.in_time_form`): exactly the trajectory flown. A start given in time
  is mapped to longitude first.
- **Multi-start, then direct -> indirect.** The indirect method on a minimum-fuel problem of model
  ``mee`` with no ``--init``: a rendezvous (a target on ``l``) first tries the vectorised
  multi-start of the energy problem (``eps`` = ``smoothing_start``) and the homotopy from it; if
  that finds no extremal, or for an orbit target, it starts from the MLM's solution (its
  discrete-adjoint costates, converted to the time form). Measured on the 2-revolution
  Earth -> Venus rendezvous: the multi-start route 63.5 s to 463.667542 kg, the MLM route 118.8 s
  to the same; on 3 revolutions the multi-start finds nothing (none of 16 random starts converges
  at eps = 1) and the MLM route follows.
- **Guidance -> direct.** A problem with no ``--init`` and no ``[control] guess`` whose target is
  an orbit (``[solver.mlm] guidance = "auto"`` or ``"qlaw"``) is first flown by the Q-law; its
  flight (and, for a free end without a guess, its end) starts the MLM. For a fixed final time
  later than the flight's, the flight is extended by a coast arc (the orbit reached is kept).

Each stage is logged (``progress``) and recorded in the final solution's ``extra["chain"]``.
"""

from __future__ import annotations

import math
import time

from ..problem import Problem
from ..problem.forms import longitude_problem, mean_motion, remaining_delta_v
from ..solution import Solution, Status
from ..solution.build import extend_with_coast, in_longitude_form, in_time_form


def run(problem: Problem, method: str, init: Solution | None, progress, call, **options) -> Solution:
    """Solve ``problem`` by ``method`` through the chain it needs; ``call(problem, method, init,
    **options)`` runs one method (the registry's function)."""
    say = progress or (lambda *a: None)

    def again(p, m, i, pr, **o):  # a stage's inner solves go through the whole chain again
        return run(p, m, i, pr, call, **o)

    if method in ("auto", "mlm", "indirect"):
        from .window import arrival_bound, has_free_departure, solve_arrival_bound, solve_window

        if has_free_departure(problem):  # a departure window or a v-infinity bound: a search of fixed points
            return solve_window(problem, method, init, progress, again, **options)
        if arrival_bound(problem) is not None:  # a bound on a position-only arrival's v-infinity
            return solve_arrival_bound(problem, method, init, progress, again, **options)
    if method == "auto":
        from .window import arrival_guesses, revolutions_to_scan, solve_arrival_guesses, solve_revolutions

        if revolutions_to_scan(problem):  # an arrival at a planet whose file names no revolution count
            return solve_revolutions(problem, method, init, progress, again, **options)
        if init is None and arrival_guesses(problem):  # minimum time to a moving planet: starts' basins
            return solve_arrival_guesses(problem, method, init, progress, again, **options)
        from .auto import solve_auto

        return solve_auto(problem, init, progress, again, **options)
    if problem.grid == "longitude" and method in ("mlm", "qlaw", "fly"):
        lp = longitude_problem(problem)
        say(f"{method} in the longitude form: nodes every {math.degrees(lp.step):.4g} deg of true longitude "
            f"(the file's step {problem.step:.6g} s on the initial orbit); written back in time")
        linit = in_longitude_form(init, lp) if init is not None else None
        sol_l = run(lp, method, linit, progress, call, **options)
        others = tuple(in_time_form(o, problem) for o in sol_l.others)
        return in_time_form(sol_l, problem).with_(others=others)
    t0 = time.perf_counter()
    chain = []
    fuel_start = method == "indirect" and init is None and needs_direct_start(problem)
    if fuel_start and multistart_first(problem, options):
        say("stage: a rendezvous: the multi-start of the energy problem first (the MLM's costates if it finds no "
            "extremal)")
        t1 = time.perf_counter()
        sol = call(problem, method, None, progress, **options)
        chain.append({"stage": "indirect from the multi-start", "status": str(sol.status),
                      "seconds": time.perf_counter() - t1, "message": sol.message})
        if sol.converged:
            return sol.with_extra(chain=chain).with_(wall_time=time.perf_counter() - t0)
        say(f"stage: from the multi-start {sol.status} ({sol.message}); now the MLM first")
        options = {**options, "multistart": 0}  # tried already, with the same seed: not again after the MLM
    if fuel_start:
        say("stage: the direct method (MLM) first: its discrete adjoint starts the indirect method")
        t1 = time.perf_counter()
        init = run(problem, "mlm", None, progress, call)
        chain.append({"stage": "mlm", "status": str(init.status), "seconds": time.perf_counter() - t1,
                      "objective": init.objective["value"]})
        say(f"stage: MLM {init.status}, {init.objective['name']} = {init.objective['value']:.10g}, "
            f"{time.perf_counter() - t1:.1f} s; now the indirect method from its costates")
    if needs_guidance(problem, method, init, options):
        init, stage = guidance_start(problem, say, call, progress)
        chain.append(stage)
    elif init is None and method == "mlm" and not problem.control_guess_given:
        problem = constant_start(problem, say)
    sol = call(problem, method, init, progress, **options)
    if chain:
        chain.append({"stage": method, "status": str(sol.status), "seconds": sol.wall_time})
        sol = sol.with_extra(chain=chain).with_(wall_time=time.perf_counter() - t0)
    return sol


def constant_start(problem: Problem, say) -> Problem:
    """A constant start for a problem with no guess and no guidance (a rendezvous): tangential thrust
    at the throttle that spends the estimated delta-v over the time of flight (`time_scale`: the
    transfer time at full thrust, over the time available), halved while the flight does not reach
    the end (a spiral that escapes first), down to a coast."""
    import dataclasses

    import numpy as np

    from ..flight import Discretisation, end_guess, flyable_until, initial_controls, segment_capacity
    from ..problem.forms import time_scale

    t_cond = next((c.value for c in problem.conditions if c.quantity == "t"), None)
    tof = (t_cond - float(problem.x0[problem.model.state_names.index("t")])) if t_cond is not None else \
        (problem.final.value - problem.s0 if not problem.final.free else None)
    if problem.objective.name == "final_time":
        throttle = 1.0  # minimum time thrusts throughout
    else:
        throttle = float(np.clip(time_scale(problem) / tof, 0.05, 1.0)) if tof else 0.5
    end = end_guess(problem)
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end))
    for _ in range(6):
        guess = np.array(problem.control_guess, float)
        guess[0] = throttle
        trial = dataclasses.replace(problem, control_guess=guess)
        if flyable_until(disc, initial_controls(trial, disc.n), end) is None:
            say(f"start: tangential thrust at throttle {throttle:.3g} (the estimated delta-v over the time of "
                "flight; the file gives no guess)")
            return trial
        throttle *= 0.5
    say("start: a coast (no constant thrust flies to the end)")
    guess = np.array(problem.control_guess, float)
    guess[0] = 0.0
    return dataclasses.replace(problem, control_guess=guess)


def needs_direct_start(problem: Problem) -> bool:
    """Whether the indirect method starts from a direct solution (its discrete-adjoint costates):
    for the thrust-vector model's minimum fuel (model mee), where random costates rarely reach a
    multi-revolution extremal, and for minimum time to a moving planet (its shooting starts there)."""
    if problem.model.control_map is None:
        return False
    return problem.objective.name == "fuel" or any(c.quantity.startswith("arrival_") for c in problem.conditions)


def multistart_first(problem: Problem, options: dict | None = None) -> bool:
    """Whether a minimum-fuel rendezvous (a target on ``l``) tries the multi-start before the MLM
    (module docstring): yes unless ``[solver.indirect] multistart = 0``."""
    return "l" in problem.targets and problem.options("indirect", options)["multistart"] > 0


def needs_guidance(problem: Problem, method: str, init: Solution | None, options: dict | None = None) -> bool:
    """Whether ``method`` should start from a guidance flight (module docstring). Not for a
    rendezvous: the law steers the orbit, not the phase (a target on ``l``, or in the longitude
    form a fixed end). ``options``: the MLM's keyword options (``guidance = "none"`` there wins
    over the file's)."""
    if init is not None or method != "mlm" or problem.control_guess_given:
        return False
    if "l" in problem.targets or (problem.model.independent == "l" and not problem.final.free):
        return False
    if any(c.in_boundary for c in problem.conditions):  # a planet's position (and velocity): a phase too
        return False
    if problem.options("mlm", options)["guidance"] == "none":
        return False
    from .. import solvers

    return solvers.available(problem, "qlaw")


def guidance_start(problem: Problem, say, call, progress=None):
    """``(start, stage)``: the Q-law flight as the MLM's start (module docstring)."""
    t0 = time.perf_counter()
    say("stage 1: guidance (Q-law) for a start: the file has no [control] guess")
    guess = call(problem, "qlaw", None, progress)
    guess, refined = closer_guidance(problem, guess, say, call, progress)
    seconds = time.perf_counter() - t0
    end = float(guess.independent["end"])
    worst = guess.extra["qlaw"]["worst_residual"]
    say(f"stage 1: {guess.status} at {problem.model.independent} = {end:.6g}, worst scaled residual "
        f"{worst:.2e}, {seconds:.1f} s")
    stage = {"stage": "qlaw", "status": str(guess.status), "end": end, "seconds": seconds, "worst_residual": worst}
    if refined:
        stage["tolerance_refined"] = refined
    t_cond = next((c.value for c in problem.conditions if c.quantity == "t"), None)
    if t_cond is not None and problem.final.free:
        # a fixed final time in the longitude form: coast on the orbit reached until then
        t_q = float(guess.final_state[problem.model.state_names.index("t")])
        tg = problem.targets
        n_T = mean_motion(problem.constants["mu"], tg.get("p", guess.final_state[0]),
                          math.hypot(tg.get("ex", guess.final_state[1]), tg.get("ey", guess.final_state[2])))
        if t_cond > t_q:
            guess = extend_with_coast(guess, end + n_T * (t_cond - t_q))
            say(f"stage 1: the flight reaches the target at t = {t_q:.6g} s, before the fixed {t_cond:.6g} s: "
                f"coasting on to l = {float(guess.independent['end']):.6g}")
        else:
            say(f"stage 1: the guidance needs t = {t_q:.6g} s, longer than the fixed {t_cond:.6g} s: the minimum "
                "time first, for a start that arrives in time")
            guess, stage["minimum_time"] = fixed_time_start(problem, guess, t_cond, say, call)
    say("stage 2: MLM from the guidance flight" if "minimum_time" not in stage else "stage 2: MLM from that start")
    return guess, stage


GUIDANCE_LEFT_FRACTION = 0.05  # of the flight's time: more left than this, and the law flies on
GUIDANCE_TOLERANCE_MIN = 1e-4


def closer_guidance(problem: Problem, guess: Solution, say, call, progress):
    """``(flight, record)``: the Q-law's flight, flown again to a tenth of its tolerance while its
    stop leaves much of the transfer unflown (``record``: the tolerances tried, what each left).

    The law stops when every scaled residual is below ``tolerance`` (1e-2); on a plane change that
    leaves a degree of inclination. Measured on a LEO raise 6878 -> 7878 km with 10 deg at 0.5 N
    (1000 kg, Isp 3000 s, 600 s steps): the stop at 1e-2 is at 1044.7 h with 201 m/s left
    (`forms.remaining_delta_v`: 104 h at the final acceleration, 10 % of the flight), and the MLM
    from it stalls at residual 7e-3 (1128 LP iterations, 1340 s, its per-variable box collapsed);
    at 1e-4 (1150.2 h) the MLM converges to 1128.47 h in 280 iterations. On the shipped GEO and
    GTO transfers the stop leaves 1 - 2 % (circularisation 50 N: 4.6 %), and a tighter tolerance
    costs the law more than it gains (GEO 3 N: 301 h at 1e-2, 364 h at 1e-3, 1137 h at 1e-4: it
    chatters about the target). So: fly on to tolerance/10 (not below ``GUIDANCE_TOLERANCE_MIN``)
    while the time left exceeds ``GUIDANCE_LEFT_FRACTION`` of the flight, and keep the new flight
    only if it stops near the target within twice the time estimated left. A file's own
    ``[solver.qlaw] tolerance`` is flown as given."""
    if "tolerance" in problem.solver_options("qlaw") or "thrust" not in problem.constants:
        return guess, None
    record = []
    tol = problem.options("qlaw").tolerance
    while guess.status == Status.NEAR_TARGET and tol / 10 >= GUIDANCE_TOLERANCE_MIN * (1 - 1e-9):
        x = guess.final_state
        mass = float(problem.model.mass(guess.independent["end"], x, problem.k))
        hours = float(guess.extra["qlaw"]["final_time_hours"])
        left = remaining_delta_v(problem, x) * mass / problem.constants["thrust"] / 3600.0
        record.append({"tolerance": tol, "hours": hours, "hours_left_estimate": left})
        if not left > GUIDANCE_LEFT_FRACTION * hours:
            break
        say(f"stage 1: the guidance stopped at {hours:.6g} h with about {left:.3g} h of thrust left "
            f"({100 * left / hours:.1f} % of the flight): flying it on to the tolerance {tol / 10:g}")
        closer = call(problem, "qlaw", None, progress, tolerance=tol / 10)
        more = float(closer.extra["qlaw"]["final_time_hours"]) - hours
        if closer.status != Status.NEAR_TARGET or more > 2.0 * left:
            say(f"stage 1: not kept ({closer.status}, {more:+.4g} h): the first stop stands")
            record[-1]["kept"] = False
            break
        record[-1]["kept"] = True
        guess, tol = closer, tol / 10
    return guess, record if any("kept" in r for r in record) else None


def fixed_time_start(problem: Problem, flight: Solution, t_fixed: float, say, call):
    """``(start, record)`` for a fixed final time shorter than the guidance flight's (longitude
    form: the time is the condition ``t = T``, the end free): the problem is never changed, the
    start is. The MLM solves the same transfer for minimum time from the flight; when that time is
    at most ``T`` its answer, coasted on the orbit reached until ``T``, starts the fixed-time
    problem (it meets ``t = T`` and the orbit). A minimum time above ``T`` is said: no transfer
    exists in the fixed time (the start stays the flight, and the MLM reports what it reaches)."""
    import dataclasses

    from ..problem.objectives import make_objective

    t0 = time.perf_counter()
    names = problem.model.state_names
    i_t = names.index("t")
    fastest = dataclasses.replace(problem, name=f"{problem.name} (minimum time, for a start)",
                                  objective=make_objective("final_time"),
                                  conditions=tuple(c for c in problem.conditions if c.quantity != "t"))
    sol = call(fastest, "mlm", flight, None)
    t_min = float(sol.final_state[i_t])
    record = {"status": str(sol.status), "final_time": t_min, "seconds": time.perf_counter() - t0}
    if t_min > t_fixed * (1 + 1e-9):
        say(f"stage 1: the minimum time found is t = {t_min:.6g} s ({sol.status}), above the fixed {t_fixed:.6g} s: "
            "no transfer reaches the target in the fixed time from this start; the MLM goes on from the guidance "
            "flight")
        return flight, record
    tg = problem.targets
    xf = sol.final_state
    n_T = mean_motion(problem.constants["mu"], tg.get("p", xf[0]), math.hypot(tg.get("ex", xf[1]), tg.get("ey", xf[2])))
    end = float(sol.independent["end"])
    start = extend_with_coast(sol, end + n_T * (t_fixed - t_min))
    say(f"stage 1: minimum time {t_min:.6g} s ({sol.status}, {time.perf_counter() - t0:.1f} s), at most the fixed "
        f"{t_fixed:.6g} s: its answer coasted on to l = {float(start.independent['end']):.6g} starts the MLM")
    return start, record
