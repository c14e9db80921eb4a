"""The one Solution type every method returns, its JSON file and its independent verification."""

from .io import SCHEMA, Solution, load_solution, solution_from_flight
from .verify import verify_solution

__all__ = ["SCHEMA", "Solution", "load_solution", "solution_from_flight", "verify_solution"]
