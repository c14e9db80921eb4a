"""Chains of methods and forms: what runs around a method when the user gives it no start, or
when the problem is solved in another form. No solver calls another; the chains live here, and
`lowthrust.solvers.solve` runs every method through `run`.

- **The longitude form.** A problem on the grid ``[control] grid = "longitude"`` (the default of
  model ``mee``) is solved in its longitude form (`lowthrust.problem.forms`: nodes at equal steps
  of true longitude, phase-locked to the orbit) and written back in time
  (`lowthrust.solution.build.in_time_form`): exactly the trajectory flown. A start given in time
  is mapped to longitude first.
- **Guidance -> direct.** A problem with no ``--init`` and no ``[control] guess`` whose target is
  an orbit (``[solver.mlm] guidance = "auto"`` or ``"qlaw"``) is first flown by the Q-law; its
  flight (and, for a free end without a guess, its end) starts the MLM. For a fixed final time
  later than the flight's, the flight is extended by a coast arc (the orbit reached is kept).

Each stage is logged (``progress``) and recorded in the final solution's ``extra["chain"]``.
"""

from __future__ import annotations

import math
import time

from .problem import Problem
from .problem.forms import longitude_problem, mean_motion
from .solution import Solution
from .solution.build import extend_with_coast, in_longitude_form, in_time_form


def run(problem: Problem, method: str, init: Solution | None, progress, call, **options) -> Solution:
    """Solve ``problem`` by ``method`` through the chain it needs; ``call(problem, method, init,
    **options)`` runs one method (the registry's function)."""
    say = progress or (lambda *a: None)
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
    if needs_guidance(problem, method, init):
        init, stage = guidance_start(problem, say, call, progress)
        chain.append(stage)
    sol = call(problem, method, init, progress, **options)
    if chain:
        chain.append({"stage": method, "status": str(sol.status), "seconds": sol.wall_time})
        sol = sol.with_extra(chain=chain).with_(wall_time=time.perf_counter() - t0)
    return sol


def needs_guidance(problem: Problem, method: str, init: Solution | None) -> bool:
    """Whether ``method`` should start from a guidance flight (module docstring). Not for a
    rendezvous: the law steers the orbit, not the phase (a target on ``l``, or in the longitude
    form a fixed end)."""
    if init is not None or method != "mlm" or problem.control_guess_given:
        return False
    if "l" in problem.targets or (problem.model.independent == "l" and not problem.final.free):
        return False
    if problem.options("mlm")["guidance"] == "none":
        return False
    from . import solvers

    return solvers.available(problem, "qlaw")


def guidance_start(problem: Problem, say, call, progress=None):
    """``(start, stage)``: the Q-law flight as the MLM's start (module docstring)."""
    t0 = time.perf_counter()
    say("stage 1: guidance (Q-law) for a start: the file has no [control] guess")
    guess = call(problem, "qlaw", None, progress)
    seconds = time.perf_counter() - t0
    end = float(guess.independent["end"])
    worst = guess.extra["qlaw"]["worst_residual"]
    say(f"stage 1: {guess.status} at {problem.model.independent} = {end:.6g}, worst scaled residual "
        f"{worst:.2e}, {seconds:.1f} s")
    stage = {"stage": "qlaw", "status": str(guess.status), "end": end, "seconds": seconds, "worst_residual": worst}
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
            say(f"stage 1: the guidance needs t = {t_q:.6g} s, longer than the fixed {t_cond:.6g} s")
    say("stage 2: MLM from the guidance flight")
    return guess, stage
