"""The one Solution type every method returns, its JSON file and its independent verification."""

from .build import solution_from_flight
from .io import SolutionError, load_solution, solution_from_dict
from .solution import LAYER_STATUS, SCHEMA, Solution, Status, status_of
from .verify import verify_solution

__all__ = ["LAYER_STATUS", "SCHEMA", "Solution", "SolutionError", "Status", "load_solution", "solution_from_dict",
           "solution_from_flight", "status_of", "verify_solution"]
