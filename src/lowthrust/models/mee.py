r"""Modified equinoctial elements with constant thrust, paper 001 eqs. (12) and (13).

State (time form, ``mee_time``): ``x = (p, ex, ey, ix, iy, l)``, independent ``t`` [s].
State (longitude form, ``mee_longitude``): ``x = (p, ex, ey, ix, iy, t)``, independent ``l`` [rad].
Control ``u = (theta, psi)``: theta is the in-plane angle of the thrust from the transverse
direction (toward the radius), psi the angle out of the osculating plane.
Constants ``k = (mu, mass, thrust, exhaust_velocity)`` in SI (m^3/s^2, kg, N, m/s).

Gauss equations (12), with the misprint of the fifth line fixed (``d iy``, printed ``d ix``)::

    xi  = 1 + ex cos l + ey sin l
    eta = ix sin l - iy cos l
    phi = 1 + ix^2 + iy^2                       (the paper reuses "phi" for this)
    kt  = sqrt(p/mu) / xi
    a   = thrust / m(t),   m(t) = mass - thrust / exhaust_velocity * t   (mass equation not printed)
    a_tau = a cos(theta) cos(psi),  a_r = a sin(theta) cos(psi),  a_n = a sin(psi)

    dp/dt  = 2 kt p a_tau
    dex/dt = kt [ a_r xi sin l + a_tau (ex + (xi+1) cos l) - a_n eta ey ]
    dey/dt = kt [-a_r xi cos l + a_tau (ey + (xi+1) sin l) + a_n eta ex ]
    dix/dt = 0.5 kt a_n phi cos l
    diy/dt = 0.5 kt a_n phi sin l
    dl/dt  = kt a_n eta + sqrt(mu p) xi^2 / p^2          (= kt (a_n eta + mu xi^3 / p^2))

Eq. (13) divides the first five by dl/dt and adds dt/dl = 1/(dl/dt); the paper's ``k`` there is a
different symbol, ``1/(a_n eta + mu xi^3/p^2)``. Both forms are built from the single function
``mee_rates`` below, so they cannot drift apart. ``ix = tan(i/2) cos(Omega)``,
``iy = tan(i/2) sin(Omega)``. The equations hold while ``xi > 0`` (always for e < 1).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from .base import Model

ELEMENTS = ("p", "ex", "ey", "ix", "iy")
CONSTANTS = ("mu", "mass", "thrust", "exhaust_velocity")


def thrust_acceleration(t, k):
    """|a| = P / m(t), with the mass decreasing linearly at the rate P / c."""
    m0, thrust, ve = k[1], k[2], k[3]
    return thrust / (m0 - thrust / ve * t)


def mee_rates(elements, l, t, u, k):
    """d(p, ex, ey, ix, iy)/dt and dl/dt at true longitude l and time t (eq. 12)."""
    p, ex, ey, ix, iy = elements[0], elements[1], elements[2], elements[3], elements[4]
    mu = k[0]
    theta, psi = u[0], u[1]
    acc = thrust_acceleration(t, k)
    a_tau = acc * jnp.cos(theta) * jnp.cos(psi)
    a_r = acc * jnp.sin(theta) * jnp.cos(psi)
    a_n = acc * jnp.sin(psi)
    cl, sl = jnp.cos(l), jnp.sin(l)
    xi = 1.0 + ex * cl + ey * sl
    eta = ix * sl - iy * cl
    phi = 1.0 + ix**2 + iy**2
    sq = jnp.sqrt(p / mu)
    kt = sq / xi
    d_el = jnp.stack([
        2.0 * kt * p * a_tau,
        kt * (a_r * xi * sl + a_tau * (ex + (xi + 1.0) * cl) - a_n * eta * ey),
        kt * (-a_r * xi * cl + a_tau * (ey + (xi + 1.0) * sl) + a_n * eta * ex),
        0.5 * kt * a_n * phi * cl,
        0.5 * kt * a_n * phi * sl,  # eq. (12) prints "d ix" here: a misprint
    ])
    dl = kt * a_n * eta + jnp.sqrt(mu * p) * (xi / p) ** 2
    return d_el, dl


def mee_time_rhs(t, x, u, k):
    """Eq. (12): time is the independent variable, ``x = (p, ex, ey, ix, iy, l)``."""
    d_el, dl = mee_rates(x[:5], x[5], t, u, k)
    return jnp.concatenate([d_el, jnp.reshape(dl, (1,))])


def mee_longitude_rhs(l, x, u, k):
    """Eq. (13): true longitude is the independent variable, ``x = (p, ex, ey, ix, iy, t)``."""
    d_el, dl = mee_rates(x[:5], l, x[5], u, k)
    return jnp.concatenate([d_el / dl, jnp.reshape(1.0 / dl, (1,))])


def _quantities(x, k):
    return {name: x[i] for i, name in enumerate(ELEMENTS)}


_BOX = dict(control_lower=(-math.inf, -math.pi / 2), control_upper=(math.inf, math.pi / 2))

MEE_TIME = Model(
    name="mee_time",
    independent="t",
    state_names=(*ELEMENTS, "l"),
    control_names=("theta", "psi"),
    constant_names=CONSTANTS,
    rhs=mee_time_rhs,
    objectives=("final_time",),
    quantities=_quantities,
    units="SI: m, s, rad, kg, N",
    **_BOX,
)

MEE_LONGITUDE = Model(
    name="mee_longitude",
    independent="l",
    state_names=(*ELEMENTS, "t"),
    control_names=("theta", "psi"),
    constant_names=CONSTANTS,
    rhs=mee_longitude_rhs,
    objectives=("final_time",),
    quantities=_quantities,
    final_time=lambda s, x, k: x[5],
    units="SI: m, s, rad, kg, N",
    **_BOX,
)
