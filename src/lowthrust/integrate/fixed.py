"""Fixed-step explicit Runge–Kutta flight of piecewise-constant controls, in JAX.

Each control segment ``[nodes[k], nodes[k+1]]`` is integrated with ``substeps`` equal steps of
the chosen tableau; the integrator never steps across a control switch. Steps are a
``lax.fori_loop`` and segments a ``lax.scan``, so the trace (and the compile time) does not grow
with the number of steps. Differentiating these functions with JAX gives the exact sensitivities
of the discrete map that is flown (what the direct method needs).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .tableau import Tableau


def rk_step(f, s, y, h, tab: Tableau):
    """One explicit RK step of ``y' = f(s, y)``; the stage loop is over a fixed, small count."""
    ks = []
    for i in range(tab.stages):
        yi = y
        for j in range(i):
            if tab.a[i, j] != 0.0:
                yi = yi + h * tab.a[i, j] * ks[j]
        ks.append(f(s + tab.c[i] * h, yi))
    out = y
    for i in range(tab.stages):
        if tab.b[i] != 0.0:
            out = out + h * tab.b[i] * ks[i]
    return out


def integrate_fixed(f, y0, s0, s1, steps: int, tab: Tableau):
    """Integrate ``y' = f(s, y)`` from s0 to s1 with ``steps`` equal steps."""
    h = (s1 - s0) / steps

    def body(i, y):
        return rk_step(f, s0 + i * h, y, h, tab)

    return jax.lax.fori_loop(0, steps, body, y0)


def fly_segments(f, y0, nodes, controls, substeps: int, tab: Tableau):
    """Fly ``y' = f(s, y, u)`` with ``u = controls[k]`` on ``[nodes[k], nodes[k+1]]``.

    Returns the states at every node, shape ``(N + 1, n)``; row 0 is ``y0``.
    """

    def segment(y, seg):
        a, b, u = seg
        y1 = integrate_fixed(lambda s, yy: f(s, yy, u), y, a, b, substeps, tab)
        return y1, y1

    _, ys = jax.lax.scan(segment, y0, (nodes[:-1], nodes[1:], controls))
    return jnp.concatenate([y0[None, :], ys], axis=0)


def dense_segments(f, y0, nodes, controls, substeps: int, tab: Tableau):
    """Like ``fly_segments`` but also returns every substep state, shape ``(N, substeps + 1, n)``,
    for plots and dense output (the flown map is the same)."""

    def segment(y, seg):
        a, b, u = seg
        h = (b - a) / substeps

        def step(yy, i):
            y2 = rk_step(lambda s, z: f(s, z, u), a + i * h, yy, h, tab)
            return y2, y2

        y1, inner = jax.lax.scan(step, y, jnp.arange(substeps))
        return y1, jnp.concatenate([y[None, :], inner], axis=0)

    _, dense = jax.lax.scan(segment, y0, (nodes[:-1], nodes[1:], controls))
    return dense
