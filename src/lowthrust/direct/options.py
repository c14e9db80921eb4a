"""Options of the modified linearization method, declared once with types, defaults and meaning.

A problem file sets them in ``[solver.mlm]``; unknown keys and wrong types are errors naming the
key. The defaults are the ones documented in ``docs/mlm.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..problem import Problem, ProblemError


@dataclass(frozen=True)
class MLMOptions:
    #: stop when the LP's predicted change of the (scaled) objective is below this ...
    epsilon: float = 1e-6
    #: ... and every terminal residual (scaled as the verifier measures it) is below this
    constraint_tolerance: float = 1e-9
    #: the same LP with the initial box must predict less than this too, else the box is reset
    stationarity_tolerance: float = 1e-3
    #: how many times the box may be reset to its initial size before giving up
    max_restarts: int = 10
    max_iterations: int = 2000
    #: initial half-width of the box of admissible control variations, in control units
    box: float = 0.3
    #: initial half-width for the free end, as a fraction of the range (end - start)
    box_free: float = 0.1
    #: the box never grows beyond this many times its initial size
    box_max_factor: float = 10.0
    #: give up when every half-width is below this fraction of its initial value
    box_min_factor: float = 1e-9
    #: weight of the l1 constraint violation in the merit function and in the elastic LP
    penalty: float = 10.0
    #: a step is accepted when actual / predicted merit reduction exceeds this
    accept_ratio: float = 0.1
    #: per-variable box factor when a variation changes sign between accepted steps
    shrink_on_sign_change: float = 0.5
    #: per-variable box factor when a variation keeps its sign at the box's edge
    grow_at_edge: float = 1.3
    #: ... provided the step's actual / predicted merit reduction exceeds this
    grow_ratio: float = 0.25
    #: box factor after a rejected step
    shrink_on_reject: float = 0.3
    #: a problem file solved first, whose solution starts this one (two-stage procedure)
    warm_start: str = ""
    #: Gauss-Newton feasibility steps at the end, to bring residuals below the tolerance
    polish_steps: int = 8

    @classmethod
    def from_problem(cls, problem: Problem, overrides: dict | None = None) -> MLMOptions:
        given = problem.solver_options("mlm")
        given.update(overrides or {})
        kinds = {f.name: f.type for f in fields(cls)}
        values = {}
        for key, v in given.items():
            if key not in kinds:
                raise ProblemError(problem.path, f"solver.mlm.{key}", f"unknown option (known: {', '.join(kinds)})")
            want = kinds[key]
            if want == "float" and isinstance(v, (int, float)) and not isinstance(v, bool):
                v = float(v)
            elif want == "int" and isinstance(v, int) and not isinstance(v, bool):
                pass
            elif want == "str" and isinstance(v, str):
                pass
            else:
                raise ProblemError(problem.path, f"solver.mlm.{key}", f"expected {want}, got {v!r}")
            if want in ("float", "int") and v <= 0 and key != "warm_start":
                raise ProblemError(problem.path, f"solver.mlm.{key}", f"expected a positive value, got {v}")
            values[key] = v
        return cls(**values)
