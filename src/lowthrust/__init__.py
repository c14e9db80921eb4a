"""lowthrust: low-thrust trajectory optimisation, direct (modified linearization) and indirect.

Public API::

    from lowthrust import load_problem, fly_problem, solve, load_solution, verify_solution

Importing it has no process-wide effect beyond the XLA small-loop flag and the compile cache
(``lowthrust._jax``): float64 is switched on inside these functions only (``lowthrust.float64``).
"""

from . import _jax  # noqa: F401  (the XLA small-loop flag before JAX's backend exists; see _jax)
from ._jax import float64
from .models import MODELS, get_model
from .problem import Problem, ProblemError, load_problem
from .solution import Solution, load_solution, verify_solution
from .solvers import SOLVERS, fly_problem, solve

__version__ = "0.1.0"

__all__ = ["MODELS", "SOLVERS", "Problem", "ProblemError", "Solution", "float64", "fly_problem", "get_model",
           "load_problem", "load_solution", "solve", "verify_solution"]
