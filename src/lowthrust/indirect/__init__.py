"""The indirect method: Pontryagin's maximum principle and shooting.

``pmp.py`` holds the generic machinery (Hamiltonian, costates by AD, transversality, the BVP);
``shooting.py`` the solvers; ``continuation.py`` the pseudo-arclength continuation; ``chain.py``
the one chain runner every family's solve goes through (starts, paths, a finish: strategy
objects the family configures). Each model family (`Model.family`) has its modules, which build
their `BoundaryProblem` and configure the chain: ``planar.py``; ``mee.py`` (the angle models,
minimum time) and ``mee_general.py`` (the thrust-vector model: ``fuel.py`` for minimum fuel,
minimum time through its ``mee_time`` twin); ``quaternion_solve.py`` (on the BVPs of
``quaternion.py``). `solve_indirect`
takes the first module of the problem's family whose ``supports(problem)`` is true: no model
names here.
"""

from __future__ import annotations

import importlib

from .. import solvers
from ..problem import Problem

#: model family -> the modules (relative to this package) with solve(problem, ...) and supports(problem)
FAMILIES = {
    "planar": (".planar",),
    "mee": (".mee", ".mee_general"),
    "quaternion": (".quaternion_solve",),
}


def _module(problem: Problem):
    for name in FAMILIES.get(problem.model.family, ()):
        mod = importlib.import_module(name, __name__)
        if mod.supports(problem):
            return mod
    return None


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

__all__ = ["FAMILIES", "solve_indirect", "supports"]
