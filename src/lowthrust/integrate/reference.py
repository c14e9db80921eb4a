"""SciPy's adaptive DOP853 as the independent reference integrator.

Used to check the JAX integrators and to verify every solution: it shares only the model's
right-hand side with the solvers (``verify_solution.py`` in shared/ shares nothing at all).
"""

from __future__ import annotations

import jax
import numpy as np
from scipy.integrate import solve_ivp


class IntegrationError(RuntimeError):
    pass


def fly_reference(f, y0, nodes, controls, rtol=1e-12, atol=None, dense=False):
    """Fly ``y' = f(s, y, u)`` segment by segment with DOP853 (never across a control switch).

    ``f`` is a JAX function; it is jit-compiled once here. Returns the node states
    ``(N + 1, n)`` and, with ``dense``, a list of ``(s, y)`` arrays per segment.
    """
    fj = jax.jit(f)
    y = np.asarray(y0, float)
    out = [y]
    pieces = []
    for a, b, u in zip(np.asarray(nodes)[:-1], np.asarray(nodes)[1:], np.asarray(controls)):
        tol = atol if atol is not None else rtol * np.maximum(np.abs(y), 1.0)
        sol = solve_ivp(lambda s, yy, u=u: np.asarray(fj(s, yy, u)), (a, b), y, method="DOP853",
                        rtol=rtol, atol=tol, dense_output=False)
        if not sol.success:
            raise IntegrationError(f"DOP853 failed on [{a}, {b}]: {sol.message}")
        if not np.all(np.isfinite(sol.y)):
            raise IntegrationError(f"DOP853 produced non-finite values on [{a}, {b}]")
        y = sol.y[:, -1]
        out.append(y)
        if dense:
            pieces.append((sol.t, sol.y.T))
    states = np.array(out)
    return (states, pieces) if dense else states
