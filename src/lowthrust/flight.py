"""The discretisation every direct computation flies: a problem plus a control grid.

Controls are piecewise constant on ``n_act = round((end - start) / step)`` segments of the
independent variable, on one of two grids (``[control] grid`` in the problem file):

- ``scaled`` (default): equal segments that stretch with the end; the actual step is
  ``(end - start) / n_act``, within half a step over the whole range of the file's step.
- ``fixed``: nodes at ``start + k step``; the last flown segment ends at the end, between half and
  one and a half steps long. Use it when the controls are tied to the independent variable itself,
  as thrust angles are to the true longitude in an MEE transfer: on a scaled grid a change of
  ``l_k`` by ``dl`` shifts segment ``k`` by ``k dl / n`` against the orbit, so every control is
  de-phased and the end can only creep (measured on the 3 N GEO transfer: stalled at ``l_k`` 83-92
  with ``ex`` 3e-2..0.17 on the scaled grid; converged in ~230 iterations on the fixed one).

On either grid, for a fixed ``n_act`` the map flown is a smooth function of the free end (no node
is crossed as the end moves; a grid whose last segment shrinks to zero would put a kink in the
constraints at every node, which traps an LP method there). When the end moves far enough that
``round`` gives another count, the solver regrids the controls (same values along the same
trajectory). The segment array is sized once for the largest end allowed (``HEADROOM`` times the
guessed range, or the file's ``final.upper``); the ``N - n_act`` unused segments have zero length,
so shapes are static and nothing recompiles. Solution files keep only the flown segments.

Everything here is a pure JAX function of ``(U, end)``; the direct method differentiates exactly
these functions, so its gradients are those of the discrete map flown.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from .integrate import TABLEAUS, dense_segments, fly_segments
from .integrate.fixed import integrate_fixed
from .models import quat_conj, quat_mul
from .models.mee import thrust_acceleration
from .problem import Problem, ProblemError

HEADROOM = 1.25


def segment_count(problem: Problem, end: float) -> int:
    """Segments of about the file's step up to ``end``: ``round((end - start) / step)``, at least 1."""
    return max(1, int(round((end - problem.s0) / problem.step)))


def segment_capacity(problem: Problem, end: float) -> int:
    """Size of the segment array: enough for the end itself or, when free, the largest end allowed."""
    if not problem.final.free:
        return segment_count(problem, end)
    top = problem.s0 + HEADROOM * (end - problem.s0)
    if math.isfinite(problem.final.upper):
        top = min(top, problem.final.upper)
    return segment_count(problem, max(top, end))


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


class NotFlyable(RuntimeError):
    """A control that cannot be flown to the end (the state becomes non-finite on the way, e.g. an
    MEE orbit escaping with ``xi = 1 + ex cos l + ey sin l`` reaching zero)."""


def flyable_until(disc: Discretisation, U, end, n_act=None) -> float | None:
    """``None`` if ``U`` flies to ``end``; else the last node up to which every state is finite."""
    ys = np.asarray(disc.fly(U, end, n_act))
    ok = np.all(np.isfinite(ys), axis=1)
    if ok.all():
        return None
    nodes = np.asarray(disc.nodes(end, n_act))
    return float(nodes[max(int(np.argmin(ok)) - 1, 0)])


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
    """Problem + grid: JAX functions of the control matrix ``U`` (N, m), the end ``end`` and the
    number of flown segments ``n_act`` (a traced integer: changing it does not recompile)."""

    def __init__(self, problem: Problem, n_segments: int | None = None):
        self.problem = problem
        self.model = problem.model
        self.n = n_segments or segment_capacity(problem, end_guess(problem))
        self.h = float(problem.step)
        self.k = jnp.asarray(problem.k)
        self.x0 = jnp.asarray(problem.x0)
        self.s0 = float(problem.s0)
        self.tab = TABLEAUS[problem.scheme]
        self.substeps = problem.substeps
        self._compiled = _compiled(problem, self.n)

    def flown(self, end) -> int:
        """Segments flown up to ``end``: ``round((end - start) / step)``, at least 1, at most N."""
        return min(self.n, segment_count(self.problem, float(end)))

    def nodes(self, end, n_act=None):
        return _nodes(self.s0, self.n, end, self.flown(end) if n_act is None else n_act, self.problem.grid, self.h)

    @property
    def max_end(self) -> float:
        return self.s0 + (self.n + 0.49) * self.h

    def _args(self, U, end, n_act):
        return (jnp.asarray(U), jnp.asarray(end, float),
                jnp.asarray(self.flown(end) if n_act is None else n_act, jnp.int32))

    def fly(self, U, end, n_act=None):
        """States (with the running cost as last column) at every node, ``(N + 1, n + 1)``."""
        return self._compiled["fly"](*self._args(U, end, n_act))

    def dense(self, U, end, n_act=None):
        return self._compiled["dense"](*self._args(U, end, n_act))

    def functions(self):
        """The pair (objective(U, end, n_act), residuals(U, end, n_act)), pure JAX, unjitted."""
        return self._compiled["objective_fn"], self._compiled["residual_fn"]

    def outputs_and_jacobian(self):
        """``(U, end, n_act) -> (G, dG/dU.ravel(), dG/dend, dG/dy_k)`` with ``G = (objective, residuals)``,
        pure JAX, unjitted (transition matrices per segment; see ``_make_functions``)."""
        return self._compiled["outputs_and_jacobian"]

    def evaluate(self, U, end, n_act=None):
        """Objective, residuals, final augmented state: one jitted call."""
        return self._compiled["evaluate"](*self._args(U, end, n_act))

    def finalize(self, yf, end):
        """Objective and residuals from a final augmented state (what ``evaluate`` returns)."""
        return self._compiled["finalize"](jnp.asarray(yf), jnp.asarray(end, float))


def _make_functions(problem: Problem, n: int):
    model = problem.model
    k = jnp.asarray(problem.k)
    x0 = jnp.asarray(problem.x0)
    y0 = jnp.concatenate([x0, jnp.zeros(1)])
    s0 = float(problem.s0)
    tab = TABLEAUS[problem.scheme]
    substeps = problem.substeps
    w = problem.time_weight
    grid, step = problem.grid, float(problem.step)

    def grid_nodes(end, n_act):
        return _nodes(s0, n, end, n_act, grid, step)

    def rhs(s, y, u):
        return model.augmented_rhs(s, y, u, k)

    def fly(U, end, n_act):
        return fly_segments(rhs, y0, grid_nodes(end, n_act), U, substeps, tab)

    def final(U, end, n_act):
        return fly(U, end, n_act)[-1]

    def objective_of(yf, end):
        x = yf[:-1]
        t_final = model.final_time(end, x, k)
        if problem.objective == "energy":
            return yf[-1] + w * t_final
        return t_final

    def objective_fn(U, end, n_act):
        return objective_of(final(U, end, n_act), end)

    def residual_fn(U, end, n_act):
        return target_residuals(problem, final(U, end, n_act)[:-1], k)

    def evaluate(U, end, n_act):
        yf = final(U, end, n_act)
        return objective_of(yf, end), target_residuals(problem, yf[:-1], k), yf

    def dense(U, end, n_act):
        return dense_segments(rhs, y0, grid_nodes(end, n_act), U, substeps, tab)

    def finalize(yf, end):
        return objective_of(yf, end), target_residuals(problem, yf[:-1], k)

    def outputs_of(yf, end):
        return jnp.concatenate([jnp.reshape(objective_of(yf, end), (1,)), target_residuals(problem, yf[:-1], k)])

    def segment_map(y, u, a, b):
        return integrate_fixed(lambda s, yy: rhs(s, yy, u), y, a, b, substeps, tab)

    def backward(U, end, n_act):
        """``G = (J, residuals)``, ``dG/dy_k`` at every node and ``dG/dU``, ``dG/dend`` of the flown
        map, by transition matrices: every segment's Jacobian with respect to its entry state, its
        control and its two nodes is independent of the others given the node states, so one
        ``vmap`` of ``jacfwd`` computes them all at once; a backward scan of small matrix products
        chains them. The same derivative as ``jacrev`` through the whole flight (checked in tests),
        without its long sequential reverse pass."""
        nodes = grid_nodes(end, n_act)
        ys = fly_segments(rhs, y0, nodes, U, substeps, tab)
        jac_seg = jax.vmap(jax.jacfwd(segment_map, argnums=(0, 1, 2, 3)))
        Phi, B, Da, Db = jac_seg(ys[:-1], U, nodes[:-1], nodes[1:])
        dnode = _node_derivative(n, n_act, grid)
        G, (C, Ge) = outputs_of(ys[-1], end), jax.jacfwd(outputs_of, argnums=(0, 1))(ys[-1], end)

        def back(L, seg):
            phi, b, da, db, wa, wb = seg
            return L @ phi, (L @ phi, L @ b, L @ (da * wa + db * wb))

        _, (Ls, dU, dE) = jax.lax.scan(back, C, (Phi, B, Da, Db, dnode[:-1], dnode[1:]), reverse=True)
        return G, jnp.concatenate([Ls, C[None]], axis=0), dU, Ge + jnp.sum(dE, axis=0)

    def outputs_and_jacobian(U, end, n_act):
        """``G``, ``dG/dU.ravel()``, ``dG/dend`` and ``dG/dy_k`` at every node (the last for costate
        estimates: returned with the Jacobian so that no second function has to be compiled)."""
        G, Ls, dU, dE = backward(U, end, n_act)
        return G, jnp.transpose(dU, (1, 0, 2)).reshape(G.shape[0], -1), dE, Ls

    return dict(fly=jax.jit(fly), dense=jax.jit(dense), evaluate=jax.jit(evaluate), finalize=jax.jit(finalize),
                objective_fn=objective_fn, residual_fn=residual_fn, outputs=outputs_of,
                outputs_and_jacobian=outputs_and_jacobian)


@functools.lru_cache(maxsize=32)
def _compiled_cached(key, n):
    problem = _PROBLEMS[key]
    return _make_functions(problem, n)


_PROBLEMS: dict[int, Problem] = {}


def _compiled(problem: Problem, n: int):
    key = id(problem)
    _PROBLEMS[key] = problem
    return _compiled_cached(key, n)


def _nodes(s0, n, end, n_act, grid="scaled", step=None):
    """``n_act`` segments from s0 to end, then ``n - n_act`` zero-length ones at the end.

    ``scaled``: equal segments of ``(end - s0) / n_act``. ``fixed``: nodes at ``s0 + k step`` and the
    last flown segment ends at ``end`` (between half and one and a half steps long, since
    ``n_act = round((end - s0) / step)``)."""
    k = jnp.arange(n + 1)
    if grid == "fixed":
        return jnp.where(k < n_act, s0 + step * k, end)
    return s0 + (end - s0) * jnp.minimum(k / n_act, 1.0)


def _node_derivative(n, n_act, grid="scaled"):
    """d node_k / d end of ``_nodes``."""
    k = jnp.arange(n + 1)
    if grid == "fixed":
        return jnp.where(k < n_act, 0.0, 1.0)
    return jnp.minimum(k / n_act, 1.0)


def initial_controls(problem: Problem, n: int) -> np.ndarray:
    return np.tile(problem.control_guess, (n, 1))


def regrid(nodes_old, values_old, nodes_new) -> np.ndarray:
    """Piecewise-constant controls on a new grid: each new segment takes the old value at its
    midpoint (segments beyond the old grid's end take its last value)."""
    old = np.asarray(nodes_old, float)
    mid = 0.5 * (np.asarray(nodes_new[:-1]) + np.asarray(nodes_new[1:]))
    idx = np.clip(np.searchsorted(old, mid, side="right") - 1, 0, len(values_old) - 1)
    return np.asarray(values_old, float)[idx]


__all__ = ["Discretisation", "NotFlyable", "end_guess", "flyable_until", "initial_controls", "regrid",
           "segment_capacity", "segment_count", "target_names", "target_residuals"]
