"""What the user asks for: problem files loaded into frozen, validated specs; objectives and
terminal conditions as components; the option schema of every method; units and bodies."""

from .bodies import BODIES, Body
from .objectives import OBJECTIVES, Objective
from .options import Option, Options
from .spec import METHODS, FinalSpec, Problem, ProblemError, load_problem, parse_problem, problem_from_dict
from .terminal import CONDITIONS, Target

__all__ = ["BODIES", "CONDITIONS", "METHODS", "OBJECTIVES", "Body", "FinalSpec", "Objective", "Option", "Options",
           "Problem", "ProblemError", "Target", "load_problem", "parse_problem", "problem_from_dict"]
