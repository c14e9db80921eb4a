"""Re-fly a solution with SciPy's adaptive DOP853 and measure its defects.

This shares the model's right-hand side with the solvers but nothing of their integrators or
discretisation: it measures how far the solver's own flight is from the true trajectory of the
control it reports. (``shared/verify/verify_solution.py`` goes further and shares nothing.)
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline, interp1d

from .._jax import float64
from ..models import get_model, quat_conj, quat_mul
from .io import Solution


def _residual(model, x, k, name, target):
    if name == "orientation":
        lam, lt = np.asarray(x[4:8]), np.asarray(target, float)
        v = np.asarray(quat_mul(quat_conj(jnp.asarray(lam)), jnp.asarray(lt)))[1:]
        return float(np.linalg.norm(v) / (np.linalg.norm(lam) * np.linalg.norm(lt)))
    q = float(np.asarray(model.quantities(jnp.asarray(x), k)[name]))
    return abs(q - float(target)) / max(1.0, abs(float(target)))


@float64
def verify_solution(sol: Solution, rtol: float = 1e-12) -> dict:
    """Defects of ``sol``: its control re-flown with SciPy's adaptive DOP853 from its initial state.

    Args:
        sol: a `Solution`.
        rtol: DOP853's relative tolerance (absolute: ``rtol * max(|y|, 1)`` per component).

    Returns:
        ``{"ok": bool (the re-flight finished), "objective_claimed", "objective_recomputed",
        "objective_rel_diff", "final_state_recomputed", "final_state_max_rel_diff",
        "target_residuals" {quantity: residual}, "max_target_residual", "seconds", ...}``;
        ``{"ok": False, "message"}`` when the re-flight fails. The solution's own ``status`` is
        not judged here: a re-flight can agree with a solution that is not an optimum.
    """
    t0 = time.perf_counter()
    model = get_model(sol.model)
    k = jnp.asarray([float(sol.constants[n]) for n in model.constant_names])
    f = jax.jit(lambda s, y, u: model.augmented_rhs(s, y, u, k))
    y = np.concatenate([np.asarray(sol.initial_state, float), [0.0]])
    nodes = np.asarray(sol.control["nodes"], float)
    values = np.asarray(sol.control["values"], float).reshape(len(sol.control["values"]), -1)
    kind = sol.control["kind"]
    if kind == "samples":
        interp = (interp1d(nodes, values, axis=0) if sol.control.get("interpolation") == "linear"
                  else CubicSpline(nodes, values, axis=0))
        ctrl = lambda s, i: interp(s)  # noqa: E731
    else:
        ctrl = lambda s, i: values[i]  # noqa: E731
    for i, (a, b) in enumerate(zip(nodes[:-1], nodes[1:])):
        atol = rtol * np.maximum(np.abs(y), 1.0)
        r = solve_ivp(lambda s, yy, i=i: np.asarray(f(s, yy, ctrl(s, i))), (a, b), y,
                      method="DOP853", rtol=rtol, atol=atol)
        if not r.success or not np.all(np.isfinite(r.y)):
            return {"ok": False, "message": f"re-flight failed on [{a}, {b}]: {r.message}"}
        y = r.y[:, -1]
    x = y[:-1]
    name = sol.objective["name"]
    if name == "energy":
        recomputed = float(y[-1])  # the energy integral alone; a price on time is reported apart
    else:
        recomputed = float(model.final_time(float(sol.independent["end"]), x, k))
    claimed = float(sol.objective["value"])
    fs = np.asarray(sol.final_state, float)
    residuals = {n: _residual(model, x, k, n, t) for n, t in sol.targets.items()}
    return {
        "ok": True,
        "integrator": f"scipy DOP853 rtol={rtol:g}",
        "objective_claimed": claimed,
        "objective_recomputed": recomputed,
        "objective_rel_diff": abs(recomputed - claimed) / max(abs(claimed), 1e-300),
        "final_state_recomputed": x.tolist(),
        "final_state_max_rel_diff": float(np.max(np.abs(fs - x) / np.maximum(np.abs(x), 1.0))),
        "target_residuals": residuals,
        "max_target_residual": max(residuals.values()) if residuals else 0.0,
        "seconds": time.perf_counter() - t0,
    }
