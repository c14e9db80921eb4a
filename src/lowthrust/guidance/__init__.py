"""Guidance laws: feedback controls that fly a feasible near-transfer without optimisation, as
initial guesses for the direct method (``--init``) and costate seeds for the indirect one.

``qlaw.py``: Petropoulos' Q-law on the MEE elements (method ``qlaw``, options ``[solver.qlaw]``).
"""

from ..solvers import register
from .qlaw import QLaw, read_options, solve_qlaw

register("qlaw")(solve_qlaw)

__all__ = ["QLaw", "read_options", "solve_qlaw"]
