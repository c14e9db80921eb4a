"""Adaptive 8th-order Dormand–Prince (DOP853) in JAX, differentiable in forward mode.

The algorithm is SciPy's ``DOP853`` (Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4 and II.10):
the 12-stage 8th-order formula, the combined 5th/3rd-order error estimate, the step-size rule
``h *= clip(0.9 err^(-1/8), 0.2, 10)`` (no growth right after a rejection) and Hairer's initial
step. Coefficients are read from ``scipy.integrate._ivp.dop853_coefficients`` (as ``tableau.py``
does), never retyped. The error norm is the RMS of ``err / (atol + rtol max(|y|, |y_new|))``.

The step loop is one ``lax.while_loop``; the integrator is jit-able and **forward-mode
differentiable** (``jax.jacfwd``), which is what shooting Jacobians need. The step-size sequence is
held constant under differentiation (``stop_gradient`` on the error norm), so the derivative is that
of the discrete map actually flown with its steps frozen — an O(tol) approximation of the exact
flow's sensitivity, and exactly consistent with the value. The derivative with respect to the end
point ``s1`` enters through the last step, which is clipped to land exactly on ``s1``.

Failure is a status, never an exception: ``AdaptiveInfo.status`` is 0 (reached ``s1``), 1 (the
step budget ``max_steps`` ran out) or 2 (step size underflow, e.g. non-finite right-hand side).
When the status is not 0 the returned state is the last accepted one (``s < s1``), so callers must
check the status (the shooting code turns it into a NaN-free residual and a message).

Public functions::

    integrate_adaptive(f, y0, s0, s1, rtol=1e-12, atol=1e-12, ...) -> y(s1)
    integrate_adaptive_info(f, y0, s0, s1, ...)                   -> (y(s1), AdaptiveInfo)
    integrate_adaptive_nodes(f, y0, nodes, ...)                   -> (states at nodes, AdaptiveInfo)

``f(s, y)`` is a JAX function; ``atol`` may be a scalar or a vector of ``y``'s shape.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop

_S = _dop.N_STAGES  # 12 stages; the 13th evaluation is f(s + h, y_new), used by the error estimate
_A = np.array(_dop.A[:_S, :_S], float)
_B = np.array(_dop.B, float)
_C = np.array(_dop.C[:_S], float)
_E3 = np.array(_dop.E3, float)
_E5 = np.array(_dop.E5, float)
ORDER = 8
ERROR_EXPONENT = -1.0 / 8.0  # error estimator of order 7 (as SciPy)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0

STATUS_MESSAGES = {
    0: "reached the end of the interval",
    1: "the step budget (max_steps) ran out: raise max_steps or loosen rtol/atol",
    2: "the step size underflowed (a non-finite or singular right-hand side?)",
}


class AdaptiveInfo(NamedTuple):
    status: jnp.ndarray  # int: 0 ok, 1 max_steps, 2 step underflow
    steps: jnp.ndarray  # accepted steps
    rejected: jnp.ndarray  # rejected steps
    s: jnp.ndarray  # where the integration stopped (== s1 when status is 0)
    h: jnp.ndarray  # the step size proposed for a next step (to continue on a next interval)


def _rms(v):
    return jnp.sqrt(jnp.mean(v * v))


# the 13 rows of the stage loop: the 12 stages, then y_new = y + h B K (the 13th evaluation)
_A13 = np.zeros((_S + 1, _S + 1))
_A13[:_S, :_S] = _A
_A13[_S, :_S] = _B
_C13 = np.concatenate([_C, [1.0]])


def _stages(f, s, y, h, k0=None):
    """The stages of one step; returns y_new and the 13 slopes (the last is ``f(s + h, y_new)``).

    The stages are one ``lax.fori_loop``, so ``f`` is traced once (compile times stay short when
    ``f`` is itself a derivative, e.g. an extremal flow). With ``k0 = f(s, y)`` given the loop
    starts at stage 1; without, stage 0 is evaluated in the loop too (one more evaluation per
    step, no trace of ``f`` outside the loop)."""
    A, C, B = jnp.asarray(_A13), jnp.asarray(_C13), jnp.asarray(_B)
    K = jnp.zeros((_S + 1,) + y.shape, y.dtype)
    if k0 is not None:
        K = K.at[0].set(k0)

    def stage(i, K):
        return K.at[i].set(f(s + C[i] * h, y + h * jnp.tensordot(A[i], K, axes=1)))

    K = jax.lax.fori_loop(0 if k0 is None else 1, _S + 1, stage, K)
    y_new = y + h * jnp.tensordot(B, K[:_S], axes=1)
    return y_new, K, K[_S]


def _error_norm(K, h, scale):
    """SciPy's DOP853 error norm (``rk.py``, ``_estimate_error_norm``)."""
    err5 = jnp.tensordot(_E5, K, axes=1) / scale
    err3 = jnp.tensordot(_E3, K, axes=1) / scale
    e5 = jnp.sum(err5 * err5)
    e3 = jnp.sum(err3 * err3)
    denom = e5 + 0.01 * e3
    safe = jnp.where(denom > 0, denom, 1.0)
    return jnp.where(denom > 0, jnp.abs(h) * e5 / jnp.sqrt(safe * scale.size), 0.0)


def initial_step(f, s0, y0, f0, s1, rtol, atol):
    """Hairer's starting step (SciPy ``select_initial_step``), without derivative."""
    y0, f0 = jax.lax.stop_gradient((y0, f0))
    length = jnp.abs(jax.lax.stop_gradient(s1 - s0))
    direction = jnp.sign(jax.lax.stop_gradient(s1 - s0))
    scale = atol + jnp.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = jnp.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / jnp.where(d1 > 0, d1, 1.0))
    h0 = jnp.minimum(h0, length)
    f1 = jax.lax.stop_gradient(f(s0 + h0 * direction, y0 + h0 * direction * f0))
    d2 = _rms((f1 - f0) / scale) / jnp.where(h0 > 0, h0, 1.0)
    dm = jnp.maximum(d1, d2)
    h1 = jnp.where(dm <= 1e-15, jnp.maximum(1e-6, h0 * 1e-3), (0.01 / jnp.where(dm > 0, dm, 1.0)) ** (1.0 / ORDER))
    h = jnp.minimum(jnp.minimum(100.0 * h0, h1), length)
    return jnp.where(jnp.isfinite(h) & (h > 0), h, 1e-6 * jnp.maximum(length, 1e-300))


def integrate_adaptive_info(f, y0, s0, s1, rtol=1e-12, atol=1e-12, max_steps=100_000, h0=None,
                            max_step=jnp.inf, single_trace=False):
    """Integrate ``y' = f(s, y)`` from ``s0`` to ``s1``; returns ``(y, AdaptiveInfo)``.

    ``h0`` (optional) is the first step's size (absolute value); by default Hairer's estimate.
    ``single_trace``: trace ``f`` only once (inside the stage loop), at the price of one more
    evaluation per step (13 instead of 12); ``h0`` then defaults to ``1e-3 |s1 - s0|`` (the
    controller adapts it within a few steps). Use it for expensive-to-compile ``f`` (extremal flows).
    """
    y0 = jnp.asarray(y0, float)
    s0 = jnp.asarray(s0, float)
    s1 = jnp.asarray(s1, float)
    atol = jnp.broadcast_to(jnp.asarray(atol, float), y0.shape)
    direction = jnp.where(jax.lax.stop_gradient(s1 - s0) >= 0, 1.0, -1.0)
    if single_trace:
        f0 = jnp.zeros_like(y0)
        h_abs0 = 1e-3 * jnp.abs(s1 - s0) if h0 is None else jnp.asarray(h0, float)
    else:
        f0 = f(s0, y0)
        h_abs0 = initial_step(f, s0, y0, f0, s1, rtol, atol) if h0 is None else jnp.asarray(h0, float)
    h_abs0 = jax.lax.stop_gradient(h_abs0)
    tiny = 1e-14

    def cond(c):
        s, y, k, h_abs, steps, rej, status, was_rejected = c
        return (status == 0) & (direction * (s1 - s) > 0) & (steps + rej < max_steps)

    def body(c):
        s, y, k, h_abs, steps, rej, status, was_rejected = c
        remaining = direction * (s1 - s)
        h_abs = jnp.minimum(h_abs, max_step)
        last = jax.lax.stop_gradient(h_abs) >= jax.lax.stop_gradient(remaining)
        h = direction * jnp.where(last, remaining, h_abs)
        y_new, K, k_new = _stages(f, s, y, h, None if single_trace else k)
        scale = atol + rtol * jnp.maximum(jnp.abs(y), jnp.abs(y_new))
        err = jax.lax.stop_gradient(_error_norm(K, h, scale))
        finite = jnp.all(jnp.isfinite(jax.lax.stop_gradient(y_new))) & jnp.isfinite(err)
        err = jnp.where(finite, err, jnp.inf)
        accept = err < 1.0
        h_used = jax.lax.stop_gradient(jnp.abs(h))
        grow = jnp.where(err == 0.0, MAX_FACTOR,
                         jnp.minimum(MAX_FACTOR, SAFETY * jnp.where(err > 0, err, 1.0) ** ERROR_EXPONENT))
        grow = jnp.where(was_rejected, jnp.minimum(1.0, grow), grow)
        shrink = jnp.where(finite, jnp.maximum(MIN_FACTOR, SAFETY * jnp.where(finite, err, 1.0) ** ERROR_EXPONENT),
                           MIN_FACTOR)
        h_next = jnp.where(accept, h_used * grow, h_used * shrink)
        s_new = jnp.where(last, s1, s + h)
        s = jnp.where(accept, s_new, s)
        y = jnp.where(accept, y_new, y)
        k = jnp.where(accept, k_new, k)
        underflow = h_next < tiny * jnp.maximum(jnp.abs(jax.lax.stop_gradient(s)), 1.0)
        status = jnp.where(underflow, 2, status)
        return (s, y, k, h_next, steps + accept, rej + (~accept), status, ~accept)

    init = (s0, y0, f0, h_abs0, jnp.asarray(0), jnp.asarray(0), jnp.asarray(0), jnp.asarray(False))
    s, y, k, h_abs, steps, rej, status, _ = jax.lax.while_loop(cond, body, init)
    status = jnp.where((status == 0) & (direction * (s1 - s) > 0), 1, status)
    return y, AdaptiveInfo(status=status, steps=steps, rejected=rej, s=s, h=h_abs)


def integrate_adaptive(f, y0, s0, s1, rtol=1e-12, atol=1e-12, max_steps=100_000, h0=None, single_trace=False):
    """``y(s1)`` of ``y' = f(s, y)``, ``y(s0) = y0`` (see `integrate_adaptive_info` for the status)."""
    return integrate_adaptive_info(f, y0, s0, s1, rtol, atol, max_steps, h0, single_trace=single_trace)[0]


def integrate_adaptive_nodes(f, y0, nodes, rtol=1e-12, atol=1e-12, max_steps=100_000, single_trace=False):
    """States at every node (``(len(nodes), n)``, row 0 is ``y0``), integrating node interval by
    node interval (never stepping over a node; the step size carries over). The info is summed
    over the intervals; its status is the worst one."""
    nodes = jnp.asarray(nodes, float)
    y0 = jnp.asarray(y0, float)

    def interval(carry, ab):
        y, h, status, steps, rej = carry
        a, b = ab
        y1, info = integrate_adaptive_info(f, y, a, b, rtol, atol, max_steps, h0=h, single_trace=single_trace)
        h1 = jnp.where(info.steps > 0, jnp.maximum(info.h, h), h)  # a clipped last step does not shrink h
        return (y1, h1, jnp.maximum(status, info.status), steps + info.steps, rej + info.rejected), y1

    if single_trace:
        h0 = 1e-3 * jnp.abs(nodes[-1] - nodes[0])
    else:
        f0 = f(nodes[0], y0)
        h0 = initial_step(f, nodes[0], y0, f0, nodes[1], rtol, jnp.broadcast_to(jnp.asarray(atol, float), y0.shape))
    init = (y0, h0, jnp.asarray(0), jnp.asarray(0), jnp.asarray(0))
    (yf, h, status, steps, rej), ys = jax.lax.scan(interval, init, (nodes[:-1], nodes[1:]))
    info = AdaptiveInfo(status=status, steps=steps, rejected=rej, s=nodes[-1], h=h)
    return jnp.concatenate([y0[None, :], ys], axis=0), info
