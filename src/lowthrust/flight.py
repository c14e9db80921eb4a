"""The discretisation every direct computation flies: a problem plus a control grid.

Controls are piecewise constant on ``N`` equal segments of the independent variable. ``N`` is
fixed once, ``N = max(1, round((end - start) / step))`` with the end's guess when it is free, and
the grid scales with the end: ``nodes = start + (end - start) * (0, 1/N, ..., 1)``. So the actual
step is ``(end - start) / N`` (within half a step of the file's ``step`` over the whole range), and
the free end is a smooth parameter of the map flown (no segment appears or disappears).

Everything here is a pure JAX function of ``(U, end)``; the direct method differentiates exactly
these functions, so its gradients are those of the discrete map flown.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from .integrate import TABLEAUS, dense_segments, fly_segments
from .models import quat_conj, quat_mul
from .models.mee import thrust_acceleration
from .problem import Problem, ProblemError


def segment_count(problem: Problem, end: float) -> int:
    return max(1, int(round((end - problem.s0) / problem.step)))


def end_guess(problem: Problem) -> float:
    """The end of the independent variable to start from (the fixed end, or the free end's guess)."""
    f = problem.final
    if not f.free:
        return f.value
    if f.guess is not None:
        return f.guess
    if f.guess_inverse_acceleration is not None:  # paper 001: l_k = 0.1689 / a0 + l0
        a0 = float(thrust_acceleration(problem.s0 if problem.model.independent == "t" else problem.x0[5], problem.k))
        return f.guess_inverse_acceleration / a0 + problem.s0
    quantity, value = f.guess_when
    return _first_crossing(problem, quantity, value)


def _first_crossing(problem: Problem, quantity: str, value: float) -> float:
    """Fly the constant initial-guess control until state ``quantity`` reaches ``value``."""
    model, k, u = problem.model, problem.k, problem.control_guess
    i = model.state_names.index(quantity)
    rhs = jax.jit(lambda s, x: model.rhs(s, x, u, k))

    def event(s, x):
        return x[i] - value

    event.terminal = True
    span = 1e3 * max(1.0, abs(problem.step)) * 1e3
    sol = solve_ivp(lambda s, x: np.asarray(rhs(s, x)), (problem.s0, problem.s0 + span), problem.x0,
                    method="DOP853", rtol=1e-11, atol=1e-12, events=event)
    if not sol.t_events[0].size:
        raise ProblemError(problem.path, "final.guess_when",
                           f"the initial control never brings {quantity} to {value}")
    return float(sol.t_events[0][0])


def target_residuals(problem: Problem, x, k):
    """Terminal residuals as one vector, each scaled as the verifier measures it:
    ``(q - target) / max(1, |target|)``; ``orientation`` gives the three components of
    ``vect(conj(Lambda) ∘ Lambda*) / (|Lambda| |Lambda*|)``."""
    q = problem.model.quantities(x, k)
    out = []
    for name, target in problem.targets.items():
        if name == "orientation":
            lam = x[4:8]
            lt = jnp.asarray(target)
            v = quat_mul(quat_conj(lam), lt)[1:] / (jnp.linalg.norm(lam) * jnp.linalg.norm(lt))
            out.append(v)
        else:
            out.append(jnp.reshape((q[name] - target) / max(1.0, abs(target)), (1,)))
    return jnp.concatenate(out)


def target_names(problem: Problem) -> list[str]:
    names = []
    for name in problem.targets:
        names += [f"orientation[{i}]" for i in (1, 2, 3)] if name == "orientation" else [name]
    return names


class Discretisation:
    """Problem + grid: JAX functions of the control matrix ``U`` (N, m) and the end ``end``."""

    def __init__(self, problem: Problem, n_segments: int | None = None):
        self.problem = problem
        self.model = problem.model
        self.n = n_segments or segment_count(problem, end_guess(problem))
        self.k = jnp.asarray(problem.k)
        self.x0 = jnp.asarray(problem.x0)
        self.s0 = float(problem.s0)
        self.tab = TABLEAUS[problem.scheme]
        self.substeps = problem.substeps
        self._compiled = _compiled(problem, self.n)

    def nodes(self, end):
        return self.s0 + (end - self.s0) * jnp.linspace(0.0, 1.0, self.n + 1)

    def fly(self, U, end):
        """States (with the running cost as last column) at every node, ``(N + 1, n + 1)``."""
        return self._compiled["fly"](jnp.asarray(U), jnp.asarray(end, float))

    def dense(self, U, end):
        return self._compiled["dense"](jnp.asarray(U), jnp.asarray(end, float))

    def functions(self):
        """The pair (objective(U, end), residuals(U, end)), pure JAX, unjitted."""
        return self._compiled["objective_fn"], self._compiled["residual_fn"]

    def evaluate(self, U, end):
        """Objective, residuals, final augmented state: one jitted call."""
        return self._compiled["evaluate"](jnp.asarray(U), jnp.asarray(end, float))


def _make_functions(problem: Problem, n: int):
    model = problem.model
    k = jnp.asarray(problem.k)
    x0 = jnp.asarray(problem.x0)
    y0 = jnp.concatenate([x0, jnp.zeros(1)])
    s0 = float(problem.s0)
    tab = TABLEAUS[problem.scheme]
    substeps = problem.substeps
    w = problem.time_weight

    def rhs(s, y, u):
        return model.augmented_rhs(s, y, u, k)

    def nodes(end):
        return s0 + (end - s0) * jnp.linspace(0.0, 1.0, n + 1)

    def fly(U, end):
        return fly_segments(rhs, y0, nodes(end), U, substeps, tab)

    def final(U, end):
        return fly(U, end)[-1]

    def objective_of(yf, end):
        x = yf[:-1]
        t_final = model.final_time(end, x, k)
        if problem.objective == "energy":
            return yf[-1] + w * t_final
        return t_final

    def objective_fn(U, end):
        return objective_of(final(U, end), end)

    def residual_fn(U, end):
        return target_residuals(problem, final(U, end)[:-1], k)

    def evaluate(U, end):
        yf = final(U, end)
        return objective_of(yf, end), target_residuals(problem, yf[:-1], k), yf

    def dense(U, end):
        return dense_segments(rhs, y0, nodes(end), U, substeps, tab)

    return dict(fly=jax.jit(fly), dense=jax.jit(dense), evaluate=jax.jit(evaluate),
                objective_fn=objective_fn, residual_fn=residual_fn)


@functools.lru_cache(maxsize=32)
def _compiled_cached(key, n):
    problem = _PROBLEMS[key]
    return _make_functions(problem, n)


_PROBLEMS: dict[int, Problem] = {}


def _compiled(problem: Problem, n: int):
    key = id(problem)
    _PROBLEMS[key] = problem
    return _compiled_cached(key, n)


def initial_controls(problem: Problem, n: int) -> np.ndarray:
    return np.tile(problem.control_guess, (n, 1))


def regrid(nodes_old, values_old, nodes_new) -> np.ndarray:
    """Piecewise-constant controls on a new grid: each new segment takes the old value at its
    midpoint (the old grid's end is scaled onto the new one's first)."""
    nodes_old = np.asarray(nodes_old, float)
    scale = (nodes_new[-1] - nodes_new[0]) / (nodes_old[-1] - nodes_old[0])
    old = nodes_new[0] + (nodes_old - nodes_old[0]) * scale
    mid = 0.5 * (np.asarray(nodes_new[:-1]) + np.asarray(nodes_new[1:]))
    idx = np.clip(np.searchsorted(old, mid, side="right") - 1, 0, len(values_old) - 1)
    return np.asarray(values_old, float)[idx]


def finite_or_raise(name, value):
    a = np.asarray(value)
    if not np.all(np.isfinite(a)):
        raise FloatingPointError(f"{name} is not finite")
    return a


__all__ = ["Discretisation", "end_guess", "finite_or_raise", "initial_controls", "regrid",
           "segment_count", "target_names", "target_residuals"]
