"""``[solver.indirect]`` options: a declared schema (name -> default, type, description), checked.

Every option has a documented default; an unknown key or a wrong type raises
``ProblemError(path, "solver.indirect.KEY", message)``. Model-specific files declare their own
extra options with `declare` and read them with `read_options`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..problem import Problem, ProblemError


@dataclass(frozen=True)
class Option:
    default: object
    kind: type | tuple
    doc: str


COMMON = {
    "tolerance": Option(1e-12, float, "shooting stops when the max-norm of the residual is below this"),
    "max_iterations": Option(60, int, "Newton / gradient-descent iterations per shooting solve"),
    "integrator": Option("adaptive", str, "'adaptive' (DOP853 in JAX), 'rk8' or 'rk4' (fixed steps)"),
    "rtol": Option(1e-12, float, "relative tolerance of the adaptive integrator"),
    "atol": Option(1e-12, float, "absolute tolerance of the adaptive integrator (scaled variables)"),
    "max_steps": Option(200_000, int, "step budget of one adaptive flight"),
    "steps": Option(4000, int, "step count of a fixed-step flight (integrator = 'rk8' / 'rk4')"),
    "transversality": Option("projection", str, "'projection' (multipliers eliminated) or 'multipliers'"),
    "multistart": Option(16, int, "number of starting points of the vectorised multi-start"),
    "seed": Option(0, int, "seed of the multi-start's random costates"),
    "control_tolerance": Option(1e-10, float,
                                "cubic interpolation error allowed in the written control samples"),
    "max_samples": Option(2 ** 16, int, "upper bound of the number of control samples written"),
}


def read_options(problem: Problem, extra: dict[str, Option] | None = None, overrides: dict | None = None) -> dict:
    """The file's ``[solver.indirect]`` merged over the defaults, checked; ``overrides`` (keyword
    options of the solve call) win over the file."""
    schema = {**COMMON, **(extra or {})}
    given = {**problem.solver_options("indirect"), **(overrides or {})}
    out = {k: o.default for k, o in schema.items()}
    for key, value in given.items():
        if key not in schema:
            import difflib

            near = difflib.get_close_matches(key, list(schema), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ProblemError(problem.path, f"solver.indirect.{key}",
                               f"unknown option{hint}; known: {', '.join(sorted(schema))}")
        kind = schema[key].kind
        ok = isinstance(value, kind) and not (isinstance(value, bool) and kind is not bool)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise ProblemError(problem.path, f"solver.indirect.{key}",
                               f"expected {getattr(kind, '__name__', kind)}, got {value!r}")
        out[key] = value
    if out["integrator"] not in ("adaptive", "rk8", "rk4"):
        raise ProblemError(problem.path, "solver.indirect.integrator",
                           f"expected 'adaptive', 'rk8' or 'rk4', got {out['integrator']!r}")
    if out["transversality"] not in ("projection", "multipliers"):
        raise ProblemError(problem.path, "solver.indirect.transversality",
                           f"expected 'projection' or 'multipliers', got {out['transversality']!r}")
    return out


def make_integrator(opts: dict):
    from .pmp import AdaptiveIntegrator, FixedIntegrator

    if opts["integrator"] == "adaptive":
        return AdaptiveIntegrator(rtol=opts["rtol"], atol=opts["atol"], max_steps=opts["max_steps"])
    return FixedIntegrator(steps=opts["steps"], scheme=opts["integrator"])


def describe(extra: dict[str, Option] | None = None) -> str:
    """The options as text (for docs and error messages)."""
    schema = {**COMMON, **(extra or {})}
    return "\n".join(f"{k} = {o.default!r}: {o.doc}" for k, o in schema.items())
