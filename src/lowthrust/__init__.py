"""lowthrust: low-thrust trajectory optimisation, direct (modified linearization) and indirect.

Public API::

    from lowthrust import load_problem, fly_problem, solve, load_solution, verify_solution
"""

from . import _jax  # noqa: F401  (float64 and the compile cache, before any array exists)
from .models import MODELS, get_model
from .problem import Problem, ProblemError, load_problem
from .solution import Solution, load_solution, verify_solution
from .solvers import SOLVERS, fly_problem, solve

__version__ = "0.1.0"

__all__ = ["MODELS", "SOLVERS", "Problem", "ProblemError", "Solution", "fly_problem", "get_model",
           "load_problem", "load_solution", "solve", "verify_solution"]
