r"""Pontryagin's maximum principle written once, for any `Model` and any set of terminal targets.

Conventions (maximum form; used by every file under ``indirect/``)
-----------------------------------------------------------------
Objective ``J = phi(s_f, x_f) + ∫ L(s, x, u) ds``, dynamics ``x' = f(s, x, u)`` (the model's
``rhs`` with its constants ``k``), terminal constraints ``g(s_f, x_f) = 0`` (``m`` equations; for a
problem file, ``lowthrust.flight.target_residuals``).

* Hamiltonian ``H(s, x, lam, u) = lam0 L(s, x, u) + lam · f(s, x, u)`` with ``lam0 <= 0``;
  normal extremals have ``lam0 = -1``. For minimum time ``L = 0`` and the objective is the terminal
  ``phi`` (``phi = s_f`` for time models, ``phi = t(l_f)`` for ``mee_longitude``).
* Control law (a plug-in): ``u = control_law(s, x, lam, k)`` maximises ``H`` over the admissible
  set (see `energy_law`, `saturated_energy_law`; model-specific laws live in ``planar.py``,
  ``mee.py``, ``quaternion.py``).
* Extremal flow (`extremal_rhs`): ``x' = f(s, x, u)``, ``lam' = -∂H/∂x`` at ``u`` held fixed —
  by ``jax.grad`` of ``H``, never hand-written. ``z = (x, lam, J)``: the running cost ``J`` is
  appended so the objective comes out of the same integration.
* Transversality (general mechanism, `BoundaryProblem.residual`):
  ``lam(s_f) = lam0 ∇_x phi + G^T ν`` with ``G = ∂g/∂x (x_f)`` (``m × n``); and for a free end
  ``H(s_f) = -lam0 ∂phi/∂s - ν · ∂g/∂s``.
  The multipliers ``ν`` are either eliminated (``transversality="projection"``: the ``n - m``
  equations ``N^T (w - G^T ν(w)) = 0``, ``w = lam_f - lam0 ∇phi``, ``ν(w) = (G G^T)^{-1} G w``,
  ``N`` an orthonormal basis of ``null(G)``) or extra unknowns (``"multipliers"``: the ``n``
  equations ``w - G^T ν = 0``). ``N`` comes from an SVD held constant under differentiation;
  since ``N^T G^T = 0`` the value is ``N^T w`` while the Jacobian, with ``ν(w)`` and ``G``
  differentiated, is the exact derivative of the projected residual ``P(z) w(z)`` seen through
  the fixed basis. ``|N^T w| = |P w|`` does not depend on the basis, so the merit function is
  well defined. The same ``ν`` serves the free-end condition; aux["nu"] returns it.
  Coordinate targets (``x_j = c``) give ``lam_j(s_f) = 0`` for every free coordinate ``j``.
* Homogeneous problems (``L = 0``: minimum time) may use ``normalise=True``: ``lam0`` becomes an
  unknown and ``|lam(s0)| = 1`` is added; a normal extremal then has ``lam0 < 0`` and is reported
  rescaled to ``lam0 = -1`` (`BoundaryProblem.normalised_costates`). The control law must not
  depend on ``lam0`` then (true when ``L = 0``).

Unknowns of the shooting function (`BoundaryProblem.layout`), in this order:
``lam(s0)`` (n), ``s_f`` (if the end is free), ``lam0`` (if ``normalise``), ``ν`` (m, if
``"multipliers"``). Residual, in this order: ``g`` (m), transversality (n - m or n), the free-end
condition (1, if free), the normalisation (1, if ``normalise``). The system is square.

Integrators are strategies passed in: `AdaptiveIntegrator` (DOP853 in JAX, the default) and
`FixedIntegrator` (RK4/RK8 with a step count), both ``integ(F, y0, s0, s1) -> (y1, status)`` and
``integ.nodes(F, y0, nodes) -> (states, status)``; ``status`` 0 is success.

Scaling: `scaled_model` rescales a model's state and independent variable (canonical units for
the MEE problems in SI) by wrapping its ``rhs``; the equations are still the model's own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .._jax import jacfwd_chunked
from ..integrate.adaptive import integrate_adaptive_info, integrate_adaptive_nodes
from ..integrate.tableau import TABLEAUS
from ..models import Model

# --------------------------------------------------------------------------------------------
# Hamiltonian, costates, extremal flow


def hamiltonian(model: Model, k, lam0=-1.0, running_cost: Callable | None = ...):
    """``H(s, x, lam, u) = lam0 L(s, x, u, k) + lam · f(s, x, u, k)``.

    ``running_cost`` defaults to the model's (``None`` for minimum time: ``L = 0``).
    """
    L = model.running_cost if running_cost is ... else running_cost

    def H(s, x, lam, u):
        h = jnp.dot(lam, model.rhs(s, x, u, k))
        if L is not None:
            h = h + lam0 * L(s, x, u, k)
        return h

    return H


def costate_rhs(model: Model, k, lam0=-1.0, running_cost: Callable | None = ...):
    """``lam' = -∂H/∂x (s, x, lam, u)`` with ``u`` held fixed, by ``jax.grad``."""
    dHdx = jax.grad(hamiltonian(model, k, lam0, running_cost), argnums=1)

    def G(s, x, lam, u):
        return -dHdx(s, x, lam, u)

    return G


def extremal_rhs(model: Model, k, control_law: Callable, lam0=-1.0, running_cost: Callable | None = ...,
                 with_cost: bool = True):
    """The extremal flow ``F(s, z)``, ``z = (x, lam[, J])``: ``x' = f``, ``lam' = -∂H/∂x`` and,
    with ``with_cost``, ``J' = L`` (zero when ``L`` is None), all at ``u = control_law(s, x, lam, k)``."""
    n = model.n_state
    L = model.running_cost if running_cost is ... else running_cost
    lam_dot = costate_rhs(model, k, lam0, L)

    def F(s, z):
        x, lam = z[:n], z[n:2 * n]
        u = control_law(s, x, lam, k)
        parts = [model.rhs(s, x, u, k), lam_dot(s, x, lam, u)]
        if with_cost:
            parts.append(jnp.reshape(L(s, x, u, k) if L is not None else 0.0 * s, (1,)))
        return jnp.concatenate(parts)

    return F


# --------------------------------------------------------------------------------------------
# Generic control laws


def energy_law(model: Model, k=None, lam0=-1.0):
    """``u = argmax_u H`` for an unbounded control, from ``∂H/∂u = 0`` by one Newton step from
    ``u = 0``: exact when ``f`` is affine and ``L`` quadratic in ``u`` (e.g. ``polar_power``,
    where it gives ``a = lam_v / 2``). Derivatives of the model's own ``rhs`` and ``L``."""
    m = model.n_control

    def law(s, x, lam, k_=None):
        H = hamiltonian(model, k if k_ is None else k_, lam0)  # the k passed at call time wins
        u0 = jnp.zeros(m)
        return u0 - jnp.linalg.solve(jax.hessian(H, argnums=3)(s, x, lam, u0), jax.grad(H, argnums=3)(s, x, lam, u0))

    return law


def saturated_energy_law(model: Model, k=None, bound=1.0, lam0=-1.0):
    """`energy_law` projected on the ball ``|u| <= bound``: for ``H = lam0 |u|^2 + b · u`` (any
    model whose cost is ``|u|^2`` and dynamics affine in u) the maximiser is ``b/(2|lam0|)``
    when inside the ball and ``bound · b/|b|`` otherwise."""
    free = energy_law(model, k, lam0)

    def law(s, x, lam, k_=None):
        u = free(s, x, lam, k_)
        nu = jnp.sqrt(jnp.sum(u * u) + 1e-300)
        return jnp.where(nu > bound, u * (bound / nu), u)

    return law


# --------------------------------------------------------------------------------------------
# Integrators as strategies


@dataclass(frozen=True)
class AdaptiveIntegrator:
    """Adaptive DOP853 (``integrate/adaptive.py``); forward-mode differentiable. The extremal flow
    is traced once (``single_trace``): compile time matters more here than 1 evaluation in 13."""

    rtol: float = 1e-12
    atol: float = 1e-12
    max_steps: int = 200_000

    def __call__(self, F, y0, s0, s1):
        y, info = integrate_adaptive_info(F, y0, s0, s1, self.rtol, self.atol, self.max_steps, single_trace=True)
        return y, info.status

    def nodes(self, F, y0, nodes):
        ys, info = integrate_adaptive_nodes(F, y0, nodes, self.rtol, self.atol, self.max_steps, single_trace=True)
        return ys, info.status

    def describe(self):
        return f"adaptive DOP853 rtol={self.rtol:g} atol={self.atol:g}"


def _rk_step_looped(f, s, y, h, tab):
    """One explicit RK step with the stages as a ``lax.fori_loop`` (``f`` traced once: short compile
    times for extremal flows); the same arithmetic as ``integrate.fixed.rk_step``."""
    A, C, B = jnp.asarray(tab.a), jnp.asarray(tab.c), jnp.asarray(tab.b)
    K = jnp.zeros((tab.stages,) + y.shape, y.dtype).at[0].set(f(s, y))

    def stage(i, K):
        return K.at[i].set(f(s + C[i] * h, y + h * jnp.tensordot(A[i], K, axes=1)))

    K = jax.lax.fori_loop(1, tab.stages, stage, K)
    return y + h * jnp.tensordot(B, K, axes=1)


def integrate_fixed_looped(f, y0, s0, s1, steps, tab):
    h = (s1 - s0) / steps
    return jax.lax.fori_loop(0, steps, lambda i, y: _rk_step_looped(f, s0 + i * h, y, h, tab), y0)


@dataclass(frozen=True)
class FixedIntegrator:
    """Fixed-step RK (``scheme`` "rk8" or "rk4") with ``steps`` equal steps over the whole range
    (the paper-000 way: RK4 with a chosen step count)."""

    steps: int = 2000
    scheme: str = "rk8"

    def __call__(self, F, y0, s0, s1):
        y = integrate_fixed_looped(F, y0, s0, s1, self.steps, TABLEAUS[self.scheme])
        return y, jnp.where(jnp.all(jnp.isfinite(y)), 0, 2)

    def nodes(self, F, y0, nodes):
        nodes = jnp.asarray(nodes, float)
        per = max(1, int(np.ceil(self.steps / (nodes.shape[0] - 1))))

        def seg(y, ab):
            y1 = integrate_fixed_looped(F, y, ab[0], ab[1], per, TABLEAUS[self.scheme])
            return y1, y1

        yf, ys = jax.lax.scan(seg, y0, (nodes[:-1], nodes[1:]))
        ys = jnp.concatenate([y0[None, :], ys], axis=0)
        return ys, jnp.where(jnp.all(jnp.isfinite(ys)), 0, 2)

    def describe(self):
        return f"fixed {self.scheme} with {self.steps} steps"


# --------------------------------------------------------------------------------------------
# Scaling


def scaled_model(model: Model, state_scale, s_scale=1.0, cost_scale=1.0) -> Model:
    """The same model in scaled variables ``x = D x̃``, ``s = S s̃``: ``dx̃/ds̃ = S D^{-1} f(S s̃, D x̃)``
    and ``L̃ = S L / cost_scale``. Only ``rhs`` and ``running_cost`` are wrapped; ``k`` is unchanged."""
    D = jnp.asarray(state_scale, float)
    S = float(s_scale)

    def rhs(s, x, u, k):
        return S * model.rhs(S * s, D * x, u, k) / D

    L = None
    if model.running_cost is not None:
        def L(s, x, u, k):
            return S * model.running_cost(S * s, D * x, u, k) / cost_scale

    return dataclasses.replace(model, rhs=rhs, running_cost=L, name=model.name + "[scaled]")


# --------------------------------------------------------------------------------------------
# The boundary-value problem


@dataclass(frozen=True)
class Layout:
    n: int
    m: int
    free_end: bool
    normalise: bool
    multipliers: bool

    @property
    def size(self):
        return self.n + int(self.free_end) + int(self.normalise) + (self.m if self.multipliers else 0)

    def unpack(self, z):
        i = self.n
        lam = z[:i]
        s_f = None
        if self.free_end:
            s_f = z[i]
            i += 1
        lam0 = None
        if self.normalise:
            lam0 = z[i]
            i += 1
        nu = z[i:i + self.m] if self.multipliers else None
        return lam, s_f, lam0, nu

    def pack(self, lam, s_f=None, lam0=None, nu=None):
        parts = [jnp.asarray(lam, float)]
        if self.free_end:
            parts.append(jnp.reshape(jnp.asarray(s_f, float), (1,)))
        if self.normalise:
            parts.append(jnp.reshape(jnp.asarray(-1.0 if lam0 is None else lam0, float), (1,)))
        if self.multipliers:
            parts.append(jnp.zeros(self.m) if nu is None else jnp.asarray(nu, float))
        return jnp.concatenate(parts)

    def unknowns_from_costates(self, estimate: dict, end: float, *, state_scale=1.0, objective_scale=1.0,
                               s_scale=1.0) -> np.ndarray:
        """Shooting unknowns from a costate estimate (``extra["costate_estimate"]`` of a direct
        solution or a guidance law: ``lam(s0)`` in the file's units with ``lam0 = -1`` on the file's
        objective, the multipliers ``nu`` of ``J + nu . g``) and the end ``end`` (file units).

        For a problem shot in scaled variables (`scaled_model`: ``x_c = x / state_scale``,
        ``s_c = s / s_scale``, objective ``J / objective_scale``, the terminal constraints ``g`` in
        the file's units) ``lam_c = lam state_scale / objective_scale`` and ``nu_c = nu /
        objective_scale``; the end becomes ``end / s_scale``. The maximum principle's multipliers
        have the other sign (``lam(s_f) = lam0 dphi/dx + nu_pmp . dg/dx`` is ``-d(J + nu g)/dx``,
        so ``nu_pmp = -nu``). With ``normalise``, ``(lam, lam0, nu)`` are rescaled to
        ``|lam(s0)| = 1``. The scales' defaults (1) leave a dimensionless problem's numbers as they are."""
        lam = np.asarray(estimate["values"][0], float) * state_scale / objective_scale
        lam0 = float(estimate.get("objective_multiplier", -1.0))
        nu = -np.asarray(estimate.get("constraint_multipliers", np.zeros(self.m)), float) / objective_scale
        c = 1.0 / np.linalg.norm(lam) if self.normalise else 1.0
        return np.array(self.pack(c * lam, end / s_scale if self.free_end else None,
                                  c * lam0 if self.normalise else None, c * nu if self.multipliers else None))

    def names(self, state_names, target_names):
        out = [f"lam_{s}(0)" for s in state_names]
        if self.free_end:
            out.append("s_f")
        if self.normalise:
            out.append("lam0")
        if self.multipliers:
            out += [f"nu_{t}" for t in target_names]
        return out


def _null_basis(G, n):
    """Orthonormal basis (n × (n - m)) of null(G), held constant under differentiation."""
    G = jax.lax.stop_gradient(G)
    m = G.shape[0]
    if m == 0:
        return jnp.eye(n)
    _, _, vt = jnp.linalg.svd(G, full_matrices=True)
    return vt[m:].T


@dataclass(frozen=True, eq=False)  # hashed by identity (holds arrays)
class BoundaryProblem:
    """Two-point boundary-value problem of the maximum principle (see the module docstring).

    ``model`` and ``k``: the dynamics (possibly a `scaled_model`); ``control_law(s, x, lam, k)``;
    ``terminal(s, x) -> g`` (m,); ``phi(s, x)`` the terminal part of the objective (None: 0);
    ``running_cost``: use the model's ``L`` (True) or none (False, minimum time); ``end``: the fixed
    end, or the guess of a free one; ``lam0``: fixed multiplier of the cost (ignored if
    ``normalise``)."""

    model: Model
    k: jnp.ndarray
    s0: float
    x0: jnp.ndarray
    control_law: Callable
    terminal: Callable
    m: int
    end: float
    free_end: bool = False
    phi: Callable | None = None
    running_cost: bool = True
    normalise: bool = False
    transversality: str = "projection"
    lam0: float = -1.0
    integrator: object = AdaptiveIntegrator()

    def __post_init__(self):
        if self.transversality not in ("projection", "multipliers"):
            raise ValueError(f"transversality: expected 'projection' or 'multipliers', got {self.transversality!r}")
        if self.normalise and self.running_cost and self.model.running_cost is not None:
            raise ValueError("normalise=True needs L = 0 (a homogeneous problem such as minimum time)")
        if self.m > self.model.n_state:
            raise ValueError(f"{self.m} terminal conditions for {self.model.n_state} states")

    @property
    def n(self):
        return self.model.n_state

    @property
    def layout(self) -> Layout:
        return Layout(self.n, self.m, self.free_end, self.normalise, self.transversality == "multipliers")

    def _L(self):
        return self.model.running_cost if self.running_cost else None

    def flow(self, lam0):
        return extremal_rhs(self.model, self.k, self.control_law, lam0, self._L())

    def hamiltonian(self, lam0):
        return hamiltonian(self.model, self.k, lam0, self._L())

    def _phi_grads(self, s, x):
        if self.phi is None:
            return jnp.zeros(()), jnp.zeros(self.n)
        return jax.grad(self.phi, argnums=0)(s, x), jax.grad(self.phi, argnums=1)(s, x)

    def split(self, z):
        lam, s_f, lam0, nu = self.layout.unpack(z)
        s_f = self.end if s_f is None else s_f
        lam0 = self.lam0 if lam0 is None else lam0
        return lam, s_f, lam0, nu

    def initial(self, lam):
        return jnp.concatenate([self.x0, lam, jnp.zeros(1)])

    def residual_aux(self, z):
        """``(residual, aux)``; aux holds the final point ``zf``, the objective and the
        integrator status (0 is success). Pure JAX: jit it, ``jacfwd`` it."""
        n = self.n
        lam, s_f, lam0, nu = self.split(z)
        zf, status = self.integrator(self.flow(lam0), self.initial(lam), self.s0, s_f)
        xf, lamf, Jf = zf[:n], zf[n:2 * n], zf[2 * n]
        g = self.terminal(s_f, xf)
        G = jax.jacfwd(self.terminal, argnums=1)(s_f, xf)
        gs = jax.jacfwd(self.terminal, argnums=0)(s_f, xf)
        phi_s, phi_x = self._phi_grads(s_f, xf)
        w = lamf - lam0 * phi_x
        parts = [g]
        if nu is None:
            # N is held constant; nu_eff = (G G^T)^{-1} G w is differentiated, so the residual
            # N^T (w - G^T nu_eff) (= N^T w in value) has the exact Jacobian of N0^T P(z) w(z)
            # (docs/indirect-requests.md #1: dropping dN/dz costs convergence when null(G) turns with x_f)
            N = _null_basis(G, n)
            nu_eff = jnp.linalg.solve(G @ G.T, G @ w) if self.m else jnp.zeros(0)
            parts.append(N.T @ (w - G.T @ nu_eff))
        else:
            parts.append(w - G.T @ nu)
            nu_eff = nu
        u_f = self.control_law(s_f, xf, lamf, self.k)
        Hf = self.hamiltonian(lam0)(s_f, xf, lamf, u_f)
        # the free-end condition; at a fixed end its value is the sensitivity of the optimum to the end
        end_condition = Hf + lam0 * phi_s + jnp.dot(nu_eff, gs)
        if self.free_end:
            parts.append(jnp.reshape(end_condition, (1,)))
        if self.normalise:
            parts.append(jnp.reshape(jnp.dot(lam, lam) - 1.0, (1,)))
        objective = Jf + (self.phi(s_f, xf) if self.phi is not None else 0.0)
        r = jnp.concatenate(parts)
        r = jnp.where(status == 0, r, jnp.nan)  # a failed flight is never a small residual
        return r, {"zf": zf, "objective": objective, "status": status, "s_f": s_f, "nu": nu_eff, "H_f": Hf,
                   "end_condition": end_condition}

    def residual(self, z):
        return self.residual_aux(z)[0]

    def residual_function(self):
        """A jitted ``z -> (r, aux)``."""
        return jax.jit(self.residual_aux)

    def residual_and_jacobian(self):
        """A jitted ``z -> (r, J, aux)`` with ``J = ∂r/∂z`` by forward-mode AD."""
        def fun(z):
            r, aux = self.residual_aux(z)
            return r, (r, aux)

        jac = jacfwd_chunked(fun, has_aux=True)  # tangents 4 at a time: see jacfwd_chunked

        @jax.jit
        def rj(z):
            J, (r, aux) = jac(z)
            return r, J, aux

        return rj

    def sample(self, z, nodes):
        """States, costates, controls and H at ``nodes`` (``s0 .. s_f``), integrated node interval by
        node interval. Returns a dict of arrays and the integrator status."""
        n = self.n
        lam, s_f, lam0, nu = self.split(z)
        F = self.flow(lam0)
        zs, status = self.integrator.nodes(F, self.initial(lam), nodes)
        xs, lams = zs[:, :n], zs[:, n:2 * n]
        us = jax.vmap(lambda s, x, lm: self.control_law(s, x, lm, self.k))(nodes, xs, lams)
        Hs = jax.vmap(self.hamiltonian(lam0))(nodes, xs, lams, us)
        return {"s": nodes, "x": xs, "lam": lams, "u": us, "H": Hs, "J": zs[:, 2 * n]}, status

    def normalised_costates(self, z):
        """``lam(s0)`` rescaled to ``lam0 = -1`` (for ``normalise``; else ``lam(s0)`` itself)."""
        lam, s_f, lam0, nu = self.split(z)
        return lam / (-lam0) if self.normalise else lam


__all__ = ["AdaptiveIntegrator", "BoundaryProblem", "FixedIntegrator", "Layout", "costate_rhs",
           "energy_law", "extremal_rhs", "hamiltonian", "saturated_energy_law", "scaled_model"]
