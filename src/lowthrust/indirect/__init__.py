"""The indirect method: Pontryagin's maximum principle and shooting.

``pmp.py`` holds the generic machinery (Hamiltonian, costates by AD, transversality, the BVP);
``shooting.py`` the solvers; ``continuation.py`` the pseudo-arclength continuation; ``chain.py``
the one chain runner every family's solve goes through (starts, paths, a finish: strategy
objects the family configures). Each model family (`Model.family`) has its modules, which build
their `BoundaryProblem` and configure the chain: ``planar.py``; ``mee.py`` (the angle models,
minimum time) and ``mee_general.py`` (the thrust-vector model: ``fuel.py`` for minimum fuel,
minimum time through its ``mee_time`` twin, ``time_forces.py`` for minimum time under
``[forces]``); ``quaternion_solve.py`` (on the BVPs of
``quaternion.py``). `solve_indirect`
takes the first module of the problem's family whose ``supports(problem)`` is true: no model
names here.
"""

from __future__ import annotations

import importlib

from .. import solvers
from ..problem import Problem, ProblemError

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


def missing_piece(problem: Problem) -> str:
    """What the indirect method lacks for ``problem`` (empty when it supports it): the piece named,
    not just the model."""
    if supports(problem):
        return ""
    forces = getattr(problem, "forces", None)
    if forces is not None and problem.objective.name == "final_time":
        if forces.model.shadow is not None and forces.model.shadow.jumps:
            return (f"not built: minimum time under the {forces.model.shadow.kind} shadow (its factor jumps at the "
                    "edges, which the extremal's flight does not step across); the conical shadow is built, and "
                    "the direct method flies this one")
        return ("not built: minimum time under the forces of [forces] to a target other than the orbit's "
                "elements (a moving planet, a position) or at a fixed end; the direct method flies them")
    m, obj = problem.model, problem.objective.name
    if m.name == "mee":
        pieces = []
        if obj == "final_time":
            if not problem.final.free:
                pieces.append("minimum time with the final time fixed (nothing left to minimise)")
            odd = [q for q in problem.targets if q not in ("p", "ex", "ey", "ix", "iy", "e", "i", "a")]
            if any(q.startswith("arrival_") for q in odd):
                pieces.append("minimum time to a moving planet (the end condition H(tf) = -nu . dg/dt of a target "
                              "that moves)")
            elif odd:
                pieces.append(f"minimum time with a target on {', '.join(odd)} (the transversality conditions of "
                              "such a target)")
        elif obj == "fuel" and problem.final.free:
            pieces.append("minimum fuel with a free final time")
        if pieces:
            return "not built: " + "; ".join(pieces)
    return f"not built for model {m.name} with objective {obj}"


@solvers.register("indirect")
def solve_indirect(problem: Problem, *, init=None, progress=print, **options):
    """Solve ``problem`` by the maximum principle; returns a `Solution` (its ``others`` are the
    other extremals found, ranked by the objective)."""
    mod = _module(problem)
    if mod is None or not mod.supports(problem):
        raise ProblemError(problem.path, "method", f"'indirect' does not solve this problem: "
                           f"{missing_piece(problem)}")
    return mod.solve(problem, init=init, progress=progress or (lambda *a: None), **options)


solve_indirect.supports = supports

__all__ = ["FAMILIES", "missing_piece", "solve_indirect", "supports"]
