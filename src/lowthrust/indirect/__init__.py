"""The indirect method: Pontryagin's maximum principle and shooting.

``pmp.py`` holds the generic machinery (Hamiltonian, costates by AD, transversality, the BVP);
``shooting.py`` the solvers; one file per model family (``planar.py``, ``mee.py``,
``quaternion.py``) builds its `BoundaryProblem`, starts and `Solution`. `solve_indirect` dispatches
on the model name through `DISPATCH` (model name -> module with ``solve`` and ``supports``).
"""

from __future__ import annotations

import importlib

from .. import solvers
from ..problem import Problem

# model name -> module (relative to this package) defining solve(problem, ...) and supports(problem)
DISPATCH = {
    "polar_power": ".planar",
    "solar_sail": ".planar",
    "mee_time": ".mee",
    "mee_longitude": ".mee",
    "mee": ".mee_general",
    "quaternion": ".quaternion",
}


def _module(problem: Problem):
    name = DISPATCH.get(problem.model.name)
    if name is None:
        return None
    try:
        return importlib.import_module(name, __name__)
    except ModuleNotFoundError as exc:  # a model family not built yet
        if exc.name == __name__ + name:
            return None
        raise


def supports(problem: Problem) -> bool:
    mod = _module(problem)
    return mod is not None and mod.supports(problem)


@solvers.register("indirect")
def solve_indirect(problem: Problem, *, init=None, progress=print, **options):
    """Solve ``problem`` by the maximum principle; returns a `Solution` (its ``others`` are the
    other extremals found, ranked by the objective)."""
    mod = _module(problem)
    if mod is None or not mod.supports(problem):
        raise NotImplementedError(f"the indirect method does not handle model {problem.model.name} "
                                  f"with objective {problem.objective.name}")
    return mod.solve(problem, init=init, progress=progress or (lambda *a: None), **options)


solve_indirect.supports = supports

__all__ = ["DISPATCH", "solve_indirect", "supports"]
