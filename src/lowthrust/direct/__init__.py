"""Direct method: the modified linearization method (LP steps in a trust box)."""

from ..solvers import register
from .mlm import solve_mlm


def _supports(problem) -> bool:
    return True  # every model: piecewise-constant controls on the problem's grid


solve_mlm.supports = _supports
register("mlm")(solve_mlm)

__all__ = ["solve_mlm"]
