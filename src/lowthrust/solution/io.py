"""Solution files, ``lowthrust.solution/1`` (the schema the independent verifier reads): loading
and checking them. The fields the verifier reads are exactly the schema's; everything else
(history, timings, free parameters, dense trajectory, costates, the problem text, our own
verification) rides along under other keys. Writing is `Solution.save` (atomic).
"""

from __future__ import annotations

import json
from pathlib import Path

from .solution import SCHEMA, Solution, Status


class SolutionError(ValueError):
    """A file that is not a readable solution: ``str(err)`` is one line naming the file and the field."""


def load_solution(path) -> Solution:
    """Read the solution file at ``path`` (a ``solution.json`` written by ``lowthrust solve`` or
    `Solution.save`) into a `Solution`; raises `SolutionError` (one line) if it cannot be read or
    checked."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except OSError as exc:
        raise SolutionError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise SolutionError(f"{path}: not JSON: {exc}") from None
    return solution_from_dict(d, path)


def solution_from_dict(d: dict, path="<solution>") -> Solution:
    """A `Solution` from the JSON object of a file (what `Solution.to_dict` gives)."""
    d = dict(d)
    if d.get("schema") != SCHEMA:
        raise SolutionError(f"{path}: schema: expected {SCHEMA!r}, got {d.get('schema')!r}")
    d.pop("schema")
    _check_fields(path, d)
    known = set(Solution.__dataclass_fields__) - {"others"}
    unknown = {k: d.pop(k) for k in list(d) if k not in known}
    try:
        Status(d["status"])
    except ValueError:
        d["extra"] = {**d.get("extra", {}), "status_in_file": d["status"]}
        d["status"] = Status.NOT_CONVERGED.value
    try:
        return Solution(**d).with_extra(**unknown)
    except TypeError as exc:
        raise SolutionError(f"{path}: {exc}") from None


_REQUIRED = {"model": str, "constants": dict, "independent": dict, "state_names": list, "control_names": list,
             "initial_state": list, "final_state": list, "control": dict, "objective": dict, "targets": dict,
             "status": str}


def _check_fields(path, d):
    from ..models import FILE_MODELS, MODELS

    for key, kind in _REQUIRED.items():
        if key not in d:
            raise SolutionError(f"{path}: {key}: missing")
        if not isinstance(d[key], kind):
            raise SolutionError(f"{path}: {key}: expected {kind.__name__}, got {type(d[key]).__name__}")
    model = MODELS.get(d["model"]) if d["model"] in FILE_MODELS else None
    if model is None:
        raise SolutionError(f"{path}: model: unknown model {d['model']!r}")
    for n in model.constant_names:
        if n not in d["constants"]:
            raise SolutionError(f"{path}: constants.{n}: missing for model {model.name}")
    for key in ("name", "start", "end"):
        if key not in d["independent"]:
            raise SolutionError(f"{path}: independent.{key}: missing")
    for key in ("kind", "nodes", "values"):
        if key not in d["control"]:
            raise SolutionError(f"{path}: control.{key}: missing")
    if d["control"]["kind"] not in ("piecewise_constant", "samples"):
        kind = d["control"]["kind"]
        raise SolutionError(f"{path}: control.kind: expected piecewise_constant or samples, got {kind!r}")
    nn, nv = len(d["control"]["nodes"]), len(d["control"]["values"])
    if nv != (nn - 1 if d["control"]["kind"] == "piecewise_constant" else nn):
        raise SolutionError(f"{path}: control.values: {nv} rows do not fit {nn} nodes")
    if len(d["initial_state"]) != model.n_state:
        raise SolutionError(f"{path}: initial_state: expected {model.n_state} numbers, got {len(d['initial_state'])}")
    for key in ("name", "value"):
        if key not in d["objective"]:
            raise SolutionError(f"{path}: objective.{key}: missing")
