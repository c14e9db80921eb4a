"""``[solver.indirect]`` options: read through the one schema (`lowthrust.problem.options`:
the options common to every model and those of the model's family), and the integrator they name.
"""

from __future__ import annotations

from ..problem import Problem
from ..problem.options import Options


def read_options(problem: Problem, overrides: dict | None = None) -> Options:
    """The file's ``[solver.indirect]`` merged over the defaults, checked; ``overrides`` (keyword
    options of the solve call) win over the file."""
    return problem.options("indirect", overrides)


def make_integrator(opts):
    from .pmp import AdaptiveIntegrator, FixedIntegrator

    if opts["integrator"] == "adaptive":
        return AdaptiveIntegrator(rtol=opts["rtol"], atol=opts["atol"], max_steps=opts["max_steps"])
    return FixedIntegrator(steps=opts["steps"], scheme=opts["integrator"])
