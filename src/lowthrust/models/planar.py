"""Planar heliocentric models of paper 001 (Vernigora & Kazmerchuk 2019), dimensionless, mu = 1.

State ``x = (v_r, v_phi, r, phi)``: radial and transverse velocity, radius, polar angle.
Units: length 1 AU, time 1/(2 pi) year (365.25/(2 pi) days), so the Earth's circular speed is 1.
"""

from __future__ import annotations

import math

from .._lazy import jnp
from .base import Model

STATES = ("v_r", "v_phi", "r", "phi")


def _planar_quantities(x, k):
    return {"v_r": x[0], "v_phi": x[1], "r": x[2], "phi": x[3]}


def polar_power_rhs(t, x, u, k):
    r"""Power-limited planar motion, paper 001 eq. (1)::

        dv_r/dt   = a_r + v_phi^2 / r - 1 / r^2
        dv_phi/dt = a_phi - v_r v_phi / r
        dr/dt     = v_r
        dphi/dt   = v_phi / r

    Control ``u = (a_r, a_phi)``, unbounded thrust acceleration (units of solar gravity at 1 AU).
    Energy objective eq. (3): ``J0 = ∫ (a_r^2 + a_phi^2) dt``.
    """
    v_r, v_phi, r = x[0], x[1], x[2]
    a_r, a_phi = u[0], u[1]
    return jnp.stack([a_r + v_phi**2 / r - 1.0 / r**2, a_phi - v_r * v_phi / r, v_r, v_phi / r])


def _energy(t, x, u, k):
    return u[0] ** 2 + u[1] ** 2


def solar_sail_rhs(t, x, u, k):
    r"""Ideal flat solar sail, paper 001 eq. (7)::

        dv_r/dt   = v_phi^2 / r + (a0 cos^3 theta - 1) / r^2
        dv_phi/dt = -v_r v_phi / r + a0 sin theta cos^2 theta / r^2
        dr/dt     = v_r
        dphi/dt   = v_phi / r

    Control ``u = (theta,)``: cone angle between the sail normal and the sun line,
    ``|theta| <= pi/2``. Constant ``k = (a0,)``: characteristic acceleration in units of the solar
    gravity at 1 AU (0.16892 is about 1 mm/s^2, eq. 11).
    """
    v_r, v_phi, r = x[0], x[1], x[2]
    a0 = k[0]
    th = u[0]
    c = jnp.cos(th)
    return jnp.stack([
        v_phi**2 / r + (a0 * c**3 - 1.0) / r**2,
        -v_r * v_phi / r + a0 * jnp.sin(th) * c**2 / r**2,
        v_r,
        v_phi / r,
    ])


POLAR_POWER = Model(
    name="polar_power",
    independent="t",
    state_names=STATES,
    control_names=("a_r", "a_phi"),
    constant_names=(),
    rhs=polar_power_rhs,
    running_cost=_energy,
    objectives=("energy",),
    quantities=_planar_quantities,
    control_lower=(-math.inf, -math.inf),
    control_upper=(math.inf, math.inf),
    units="dimensionless: AU, year/(2 pi), mu_sun = 1",
    family="planar",
)

SOLAR_SAIL = Model(
    name="solar_sail",
    independent="t",
    state_names=STATES,
    control_names=("theta",),
    constant_names=("a0",),
    rhs=solar_sail_rhs,
    objectives=("final_time",),
    quantities=_planar_quantities,
    control_lower=(-math.pi / 2,),
    control_upper=(math.pi / 2,),
    units="dimensionless: AU, year/(2 pi), mu_sun = 1",
    family="planar",
)
