"""Objectives as components: each is a terminal term plus a running term, defined once here and
used by every method, the verifier wrapper, the reports and the plots.

An objective knows

- ``running(model)``: the integrand flown beside the state (``None`` if it has none);
- ``file_value(model, s0, x0, s, x, J, k)``: the value written to the solution file, which the
  independent verifier recomputes from the flight (``J`` is the running integral);
- ``value(...)``: what is minimised, ``file_value`` plus ``time_weight`` times the final time;
- ``scale(problem)``: a typical magnitude, for the direct method's scaling;
- ``unit(model)`` and ``label`` for reports and plots;
- ``check(model, free_end, upper)``: an error message when the problem is ill-posed, else None.

A new objective is one new class here and one line in `OBJECTIVES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class Objective:
    time_weight: float = 0.0

    name: ClassVar[str] = ""
    label: ClassVar[str] = ""

    def running(self, model):
        return None

    def file_value(self, model, s0, x0, s, x, J, k):
        raise NotImplementedError

    def value(self, model, s0, x0, s, x, J, k):
        v = self.file_value(model, s0, x0, s, x, J, k)
        if self.time_weight:
            v = v + self.time_weight * model.final_time(s, x, k)
        return v

    def unit(self, model) -> str:
        return ""

    def scale(self, problem) -> float | None:
        """A typical magnitude (None: take the first iterate's value)."""
        return None

    def check(self, model, free_end: bool, upper: float) -> str | None:
        return None


@dataclass(frozen=True)
class Energy(Objective):
    """``J = ∫ |u|^2 ds`` (the model's running cost), plus ``time_weight * T`` when priced."""

    name: ClassVar[str] = "energy"
    label: ClassVar[str] = "energy"

    def running(self, model):
        return model.running_cost

    def file_value(self, model, s0, x0, s, x, J, k):
        return J

    def check(self, model, free_end, upper):
        if model.running_cost is None:
            return f"model {model.name} has no running cost for an energy objective"
        return None


@dataclass(frozen=True)
class FinalTime(Objective):
    """The final time ``t_f`` (the end of ``t``, or the state ``t`` of a longitude model)."""

    name: ClassVar[str] = "final_time"
    label: ClassVar[str] = "final time"

    def file_value(self, model, s0, x0, s, x, J, k):
        return model.final_time(s, x, k)

    def unit(self, model):
        return "s" if model.dimensional else "time units"

    def check(self, model, free_end, upper):
        if not free_end and model.independent == "t":
            return "a final_time objective needs a free end (free = true)"
        return None


@dataclass(frozen=True)
class Fuel(Objective):
    """The propellant used, ``m(start) - m(end)`` (minimum fuel = maximum final mass)."""

    name: ClassVar[str] = "fuel"
    label: ClassVar[str] = "propellant"

    def file_value(self, model, s0, x0, s, x, J, k):
        return model.mass(s0, x0, k) - model.mass(s, x, k)

    def unit(self, model):
        return "kg"

    def scale(self, problem):
        # the propellant of full thrust over the time of flight: the natural size of a fuel change
        k = problem.constants
        if "thrust" not in k or "exhaust_velocity" not in k:
            return None
        model = problem.model
        if model.independent == "t":
            end = problem.final.value if not problem.final.free else problem.final.upper
            t0 = problem.s0
        else:  # a longitude form: the time of flight is its condition on the state t
            end = next((c.value for c in problem.conditions if c.quantity == "t"), None)
            t0 = float(problem.x0[model.state_names.index("t")]) if "t" in model.state_names else None
        if end is None or t0 is None or not math.isfinite(end) or end <= t0:
            return None
        return float(k["thrust"]) / float(k["exhaust_velocity"]) * (end - t0)

    def check(self, model, free_end, upper):
        if model.mass is None:
            return f"model {model.name} has no mass state for a fuel objective"
        if free_end and not math.isfinite(upper):
            return ("a fuel objective with a free end needs final.upper (minimum fuel without a bound on the "
                    "time of flight may have no solution); or fix the end with final.value")
        return None


OBJECTIVES: dict[str, type[Objective]] = {o.name: o for o in (Energy, FinalTime, Fuel)}


def make_objective(name: str, time_weight: float = 0.0) -> Objective:
    return OBJECTIVES[name](time_weight=time_weight)
