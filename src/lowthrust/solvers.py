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
    """Fly the initial-guess control (or the control of ``control``, regridded) and verify it."""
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
def solve(problem: Problem, method: str | None = None, **options) -> Solution:
    _load_builtin()
    method = method or problem.method
    if not available(problem, method):
        raise NotImplementedError(f"method {method!r} is not implemented for model {problem.model.name}")
    sol = SOLVERS[method](problem, **options)
    if not sol.verification:
        sol.verification = verify_solution(sol)
    return sol
