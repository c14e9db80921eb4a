"""Solution files, ``lowthrust.solution/1`` (shared/verify/SCHEMA.md), and the `Solution` record.

The fields the independent verifier reads are exactly the schema's; everything else (history,
timings, free parameters, dense trajectory, costates, the problem text, our own verification)
rides along under other keys.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..flight import NotFlyable

SCHEMA = "lowthrust.solution/1"


@dataclass
class Solution:
    model: str
    constants: dict
    independent: dict  # {"name", "start", "end"}
    state_names: list
    control_names: list
    initial_state: list
    final_state: list
    control: dict  # {"kind", "nodes", "values"[, "interpolation"]}
    objective: dict  # {"name", "value"}
    targets: dict
    status: str  # "converged" or a word saying why not
    message: str = ""
    method: str = ""
    problem: dict = field(default_factory=dict)
    iterations: int = 0
    wall_time: float = 0.0
    free_parameters: dict = field(default_factory=dict)
    residuals: dict = field(default_factory=dict)
    history: list = field(default_factory=list)
    trajectory: dict = field(default_factory=dict)  # {"s": [...], "states": [[...]]}
    extra: dict = field(default_factory=dict)
    verification: dict = field(default_factory=dict)
    # what the numbers mean (solution/describe.py); written filled in, derived when left empty
    units: dict = field(default_factory=dict)
    central_body: str = ""
    frame: str = ""
    epoch: str = ""

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def to_dict(self) -> dict:
        from .describe import describe

        d = {**asdict(self), **describe(self)}
        return {"schema": SCHEMA, **_plain(d)}

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(to_json(self.to_dict()))
        return path


def to_json(d) -> str:
    """JSON text of a solution dict: one key per line, but a list of numbers on one line and a
    table (list of lists of numbers) one row per line. Same values as ``json.dumps(d)``, a third
    of the size of ``indent=1`` for the dense arrays (which put every number on its own line)."""

    def scalar(x):
        return not isinstance(x, (dict, list))

    def dump(v, level):
        pad, inner = " " * level, " " * (level + 1)
        if isinstance(v, dict) and v:
            items = [f"{inner}{json.dumps(str(k))}: {dump(x, level + 1)}" for k, x in v.items()]
            return "{\n" + ",\n".join(items) + "\n" + pad + "}"
        if isinstance(v, list) and v and not all(scalar(x) for x in v):
            if all(isinstance(x, list) and all(scalar(y) for y in x) for x in v):
                rows = [inner + json.dumps(x, separators=(",", ":"), allow_nan=False) for x in v]
            else:
                rows = [inner + dump(x, level + 1) for x in v]
            return "[\n" + ",\n".join(rows) + "\n" + pad + "]"
        return json.dumps(v, separators=(",", ":") if isinstance(v, list) else (", ", ": "), allow_nan=False)

    return dump(d, 0) + "\n"


def _plain(v):
    """JSON-ready copy: numpy arrays and scalars to lists and floats; NaN is refused loudly."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray) or hasattr(v, "__array__") and not isinstance(v, (str, bytes)):
        return _plain(np.asarray(v).tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        if not np.isfinite(f):
            raise ValueError("a solution value is not finite")
        return f
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


class SolutionError(ValueError):
    pass


def load_solution(path) -> Solution:
    """Read a solution file (``lowthrust.solution/1``, shared/verify/SCHEMA.md).

    Args:
        path: the JSON file.

    Returns:
        the `Solution`; keys it does not know land in ``extra``.

    Raises:
        SolutionError: the file cannot be read, is not JSON, has another schema or a malformed
            field (the message is one line naming the file and the field).
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except OSError as exc:
        raise SolutionError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise SolutionError(f"{path}: not JSON: {exc}") from None
    if d.get("schema") != SCHEMA:
        raise SolutionError(f"{path}: schema: expected {SCHEMA!r}, got {d.get('schema')!r}")
    d.pop("schema")
    _check_fields(path, d)
    known = set(Solution.__dataclass_fields__)
    extra = {k: d.pop(k) for k in list(d) if k not in known}
    try:
        sol = Solution(**d)
    except TypeError as exc:
        raise SolutionError(f"{path}: {exc}") from None
    sol.extra.update(extra)
    return sol


def _per_target(problem, res) -> dict:
    """Residual per target quantity, measured as the verifiers do (orientation: the vector's norm)."""
    out, i = {}, 0
    for name in problem.targets:
        if name == "orientation":
            out[name] = float(np.linalg.norm(res[i:i + 3]))
            i += 3
        else:
            out[name] = float(res[i])
            i += 1
    return out


_REQUIRED = {"model": str, "constants": dict, "independent": dict, "state_names": list, "control_names": list,
             "initial_state": list, "final_state": list, "control": dict, "objective": dict, "targets": dict,
             "status": str}


def _check_fields(path, d):
    from ..models import MODELS

    for key, kind in _REQUIRED.items():
        if key not in d:
            raise SolutionError(f"{path}: {key}: missing")
        if not isinstance(d[key], kind):
            raise SolutionError(f"{path}: {key}: expected {kind.__name__}, got {type(d[key]).__name__}")
    model = MODELS.get(d["model"])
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


def solution_from_flight(problem, disc, U, end, status, *, method, message="", iterations=0,
                         wall_time=0.0, history=None, extra=None, n_act=None) -> Solution:
    """Build a Solution from a piecewise-constant control flown on a Discretisation."""
    U = np.asarray(U, float)
    end = float(end)
    k = int(n_act) if n_act is not None else disc.flown(end)
    # one flight, dense: node states, the final state, objective and residuals all come from it
    dense = np.asarray(disc.dense(U, end, k))[:k]  # (k, substeps + 1, n + 1); zero-length segments dropped
    if not np.all(np.isfinite(dense)):
        bad = int(np.argmin(np.all(np.isfinite(dense), axis=(1, 2))))
        s_bad = float(np.asarray(disc.nodes(end, k))[bad])
        var = problem.model.independent
        raise NotFlyable(f"{problem.path}: the control does not fly to {var} = {end:.6g}: the state becomes "
                         f"non-finite in segment {bad + 1} of {k} (from {var} = {s_bad:.6g})")
    nodes = np.asarray(disc.nodes(end, k))[: k + 1]
    states = np.concatenate([dense[:, 0, :], dense[-1:, -1, :]])
    J, res = disc.finalize(states[-1], end)
    U = U[:k]
    sub = disc.substeps
    s_dense = np.concatenate([np.linspace(a, b, sub + 1)[:-1] for a, b in zip(nodes[:-1], nodes[1:])] + [nodes[-1:]])
    y_dense = np.concatenate([dense[:, :-1, :].reshape(-1, dense.shape[-1]), dense[-1, -1:, :]])
    model = problem.model
    xf = states[-1, :-1]
    free = {}
    if problem.final.free:
        free[f"final_{model.independent}"] = end
    if model.name == "polar_power" or model.name == "solar_sail":
        free["final_phi"] = float(xf[3])
    if model.name == "mee_longitude":
        free["final_time_hours"] = float(xf[5]) / 3600.0
    res = np.asarray(res)
    return Solution(
        model=model.name,
        constants=dict(problem.constants),
        independent={"name": model.independent, "start": float(problem.s0), "end": end},
        state_names=list(model.state_names),
        control_names=list(model.control_names),
        initial_state=np.asarray(problem.x0).tolist(),
        final_state=xf.tolist(),
        control={"kind": "piecewise_constant", "nodes": nodes.tolist(), "values": U.tolist()},
        # the file's objective is what the verifier recomputes: the energy integral alone (a price
        # on time, J + w T, is reported in `extra`), or the final time
        # (a minimum-time quaternion problem keeps the energy objective in the file, which is the only
        # one the schema knows for that model; its final time is `independent.end`)
        objective=({"name": problem.objective, "value": float(J)} if problem.objective in model.objectives
                   and problem.objective != "energy" else {"name": "energy", "value": float(states[-1, -1])}),
        targets={k: (np.asarray(v).tolist() if k == "orientation" else float(v)) for k, v in problem.targets.items()},
        status=status,
        message=message,
        method=method,
        problem={"name": problem.name, "path": problem.path, "source": problem.source,
                 "objective": problem.objective, "time_weight": problem.time_weight,
                 "step": problem.step, "segments": int(k), "scheme": problem.scheme,
                 "substeps": int(problem.substeps), "published": problem.published, "text": problem.text,
                 "epoch": getattr(problem, "epoch", "")},
        iterations=int(iterations),
        wall_time=float(wall_time),
        free_parameters=free,
        residuals=_per_target(problem, res),
        history=list(history or []),
        trajectory={"s": s_dense.tolist(), "states": y_dense[:, :-1].tolist(),
                    "running_cost": y_dense[:, -1].tolist()},
        extra={"total_cost": float(J), **(extra or {})},
    )
