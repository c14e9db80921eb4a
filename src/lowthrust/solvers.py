"""The registry of methods: a name in a problem file or on the command line -> a solve function.

Each solver is ``solve(problem, *, init=None, progress=print, **options) -> Solution`` and always
returns a Solution (marked not converged when it did not converge); it raises only for bad input.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ._jax import float64
from .flight import Discretisation, end_guess, initial_controls, regrid, segment_capacity
from .problem import Problem
from .solution import Solution, solution_from_flight, verify_solution


@float64
def fly_problem(problem: Problem, control: Solution | None = None, progress=None) -> Solution:
    """Fly the initial-guess control (or the control of ``control``, regridded) and verify it.

    Args:
        problem: a `Problem` (``load_problem``).
        control: a solution whose control is flown, regridded onto the problem's grid (its end
            is taken for a free end); None flies the problem file's constant guess.
        progress: unused (the flight prints nothing); accepted like `solve`'s.

    Returns:
        a `Solution` with status ``"flown"`` and its DOP853 re-flight in ``verification``.
    """
    t0 = time.perf_counter()
    end = end_guess(problem)
    if control is not None and problem.final.free:
        end = float(control.independent["end"])
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end))
    if control is None:
        U = initial_controls(problem, disc.n)
    else:
        U = regrid(control.control["nodes"], control.control["values"], np.asarray(disc.nodes(end)))
    sol = solution_from_flight(problem, disc, U, end, status="flown", method="fly",
                               message="a flight of the given control; nothing was optimised",
                               wall_time=time.perf_counter() - t0)
    sol.verification = verify_solution(sol)
    return sol


SOLVERS: dict[str, Callable] = {}


def register(name: str):
    def deco(fn):
        SOLVERS[name] = fn
        return fn

    return deco


def _load_builtin():
    """Import the methods (each registers itself); a method not yet built is simply absent."""
    import importlib

    for mod in ("lowthrust.direct", "lowthrust.indirect", "lowthrust.guidance"):
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise


def available(problem: Problem, method: str) -> bool:
    _load_builtin()
    fn = SOLVERS.get(method)
    supports = getattr(fn, "supports", None)
    return fn is not None and (supports is None or supports(problem))


@float64
def solve(problem: Problem, method: str | None = None, *, init: Solution | None = None,
          progress: Callable[[str], object] | None = print, **options) -> Solution:
    """Solve ``problem`` with ``method`` and verify the result.

    Args:
        problem: a `Problem` (``load_problem``).
        method: ``"mlm"`` (direct), ``"indirect"`` (Pontryagin shooting) or ``"qlaw"`` (guidance:
            a guess, never an optimum); None: the problem file's ``method``.
        init: a solution to start from: its control (regridded) for the MLM, its costates or
            shooting unknowns for the indirect method (an MLM or Q-law result is turned into
            costates first). None: the method's own start.
        progress: called with one line of text per step of the method (default ``print``);
            None silences the log; any callable receives the lines (a logger, a list's append).
        **options: the method's options, overriding the problem file's ``[solver.METHOD]``
            table: the names, types and defaults in ``docs/problem-files.md`` (an unknown name
            raises `ProblemError`).

    Returns:
        the `Solution` (``sol.status == "converged"`` or a word saying why not; it is returned,
        marked, when the method did not converge), with its DOP853 re-flight in
        ``verification``. Other extremals found, if any, are in ``sol.extra["_others"]``.

    Raises:
        NotImplementedError: the method is not built for the problem's model.
        ProblemError: an unknown or malformed option.
    """
    _load_builtin()
    method = method or problem.method
    if not available(problem, method):
        raise NotImplementedError(f"method {method!r} is not implemented for model {problem.model.name}")
    sol = SOLVERS[method](problem, init=init, progress=progress, **options)
    if not sol.verification:
        sol.verification = verify_solution(sol)
    return sol
