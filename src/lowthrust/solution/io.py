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

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def to_dict(self) -> dict:
        d = asdict(self)
        return {"schema": SCHEMA, **_plain(d)}

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False))
        return path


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
    known = set(Solution.__dataclass_fields__)
    extra = {k: d.pop(k) for k in list(d) if k not in known}
    try:
        sol = Solution(**d)
    except TypeError as exc:
        raise SolutionError(f"{path}: {exc}") from None
    sol.extra.update(extra)
    return sol


def solution_from_flight(problem, disc, U, end, status, *, method, message="", iterations=0,
                         wall_time=0.0, history=None, extra=None, n_act=None) -> Solution:
    """Build a Solution from a piecewise-constant control flown on a Discretisation."""
    from ..flight import target_names

    U = np.asarray(U, float)
    end = float(end)
    k = int(n_act) if n_act is not None else disc.flown(end)
    J, res, _ = disc.evaluate(U, end, k)
    # zero-length segments beyond the end are not part of the solution
    nodes = np.asarray(disc.nodes(end, k))[: k + 1]
    states = np.asarray(disc.fly(U, end, k))[: k + 1]
    dense = np.asarray(disc.dense(U, end, k))[:k]  # (k, substeps + 1, n + 1)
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
        objective={"name": problem.objective,
                   "value": float(states[-1, -1]) if problem.objective == "energy" else float(J)},
        targets={k: (np.asarray(v).tolist() if k == "orientation" else float(v)) for k, v in problem.targets.items()},
        status=status,
        message=message,
        method=method,
        problem={"name": problem.name, "path": problem.path, "source": problem.source,
                 "objective": problem.objective, "time_weight": problem.time_weight,
                 "step": problem.step, "segments": int(k), "scheme": problem.scheme,
                 "substeps": int(problem.substeps), "published": problem.published, "text": problem.text},
        iterations=int(iterations),
        wall_time=float(wall_time),
        free_parameters=free,
        residuals=dict(zip(target_names(problem), res.tolist())),
        history=list(history or []),
        trajectory={"s": s_dense.tolist(), "states": y_dense[:, :-1].tolist(),
                    "running_cost": y_dense[:, -1].tolist()},
        extra={"total_cost": float(J), **(extra or {})},
    )
