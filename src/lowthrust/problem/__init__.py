"""What the user asks for: problem files loaded into frozen, validated specs."""

from .spec import FinalSpec, Problem, ProblemError, load_problem, parse_problem

__all__ = ["FinalSpec", "Problem", "ProblemError", "load_problem", "parse_problem"]
