r"""Chelnokov's quaternion model of orbit orientation, paper 000 eq. (3.1), dimensionless.

State ``x = (r, v1, c, phi, L0, L1, L2, L3)``: radius, radial velocity, angular-momentum modulus,
true anomaly and the orientation quaternion Lambda of the orbital frame (xi1 toward pericentre,
xi3 along the angular momentum; ``x_inertial = Lambda ∘ x_xi ∘ conj(Lambda)``).
Control ``u = (p1, p2, p3)``: thrust acceleration in units of ``p_max`` in the radial,
transverse and angular-momentum directions, ``|p| <= 1``. Constant ``k = (Nb,)``,
``Nb = p_max R^3 / C^2`` (section 3). Units: R, V = sqrt(mu/R), C = R V, T = R / V, mu = 1.

Equations (3.1), with the dots the paper dropped restored::

    r'   = v1
    v1'  = c^2 / r^3 - 1 / r^2 + Nb p1
    c'   = Nb r p2
    X    = Nb (1/e) (c p1 cos(phi) - (c + r/c) p2 sin(phi))
    phi' = c / r^2 + X
    2 Lambda' = Lambda ∘ Omega,  Omega = (0, Nb (r/c) p3 cos(phi), Nb (r/c) p3 sin(phi), -X)

The paper writes the factor of X as ``r cos(phi) / (c^2 - r)``; on the trajectory
``c^2 - r = r e cos(phi)`` (the conic), so it equals ``1/e``. The printed form is 0/0 at
``phi = ±pi/2``; the ``1/e`` form is singular only on circular orbits (REFERENCE.md).
Eccentricity: ``e = sqrt(1 + c^2 (v1^2 + c^2/r^2 - 2/r))`` (first formula of section 1).
"""

from __future__ import annotations

from .._lazy import jnp
from .base import Model, quat_mul

STATES = ("r", "v1", "c", "phi", "L0", "L1", "L2", "L3")


def eccentricity(r, v1, c):
    """Eccentricity from (r, v1, c) in units with mu = 1."""
    return jnp.sqrt(1.0 + c**2 * (v1**2 + c**2 / r**2 - 2.0 / r))


def quaternion_rhs(t, x, u, k):
    """Eq. (3.1) in the ``1/e`` form (see the module docstring)."""
    r, v1, c, phi = x[0], x[1], x[2], x[3]
    lam = x[4:8]
    p1, p2, p3 = u[0], u[1], u[2]
    nb = k[0]
    e = eccentricity(r, v1, c)
    cphi, sphi = jnp.cos(phi), jnp.sin(phi)
    big_x = nb / e * (c * p1 * cphi - (c + r / c) * p2 * sphi)
    omega = jnp.stack([0.0 * r, nb * r / c * p3 * cphi, nb * r / c * p3 * sphi, -big_x])
    dlam = 0.5 * quat_mul(lam, omega)
    head = jnp.stack([v1, c**2 / r**3 - 1.0 / r**2 + nb * p1, nb * r * p2, c / r**2 + big_x])
    return jnp.concatenate([head, dlam])


def _energy(t, x, u, k):
    return u[0] ** 2 + u[1] ** 2 + u[2] ** 2


def _quantities(x, k):
    return {"c": x[2], "e": eccentricity(x[0], x[1], x[2]), "orientation": x[4:8]}


QUATERNION = Model(
    name="quaternion",
    independent="t",
    state_names=STATES,
    control_names=("p1", "p2", "p3"),
    constant_names=("Nb",),
    rhs=quaternion_rhs,
    running_cost=_energy,
    objectives=("energy", "final_time"),
    quantities=_quantities,
    control_lower=(-1.0, -1.0, -1.0),
    control_upper=(1.0, 1.0, 1.0),
    # |p| <= 1 (paper 000): the box above is only its bounding cube, where a direct method on the box
    # reaches |p| = sqrt(3) (minimum time 0.3824 against 0.4513): the verifier checks the ball
    unit_ball_control=True,
    units="dimensionless: R, V = sqrt(mu/R), C = R V, T = R/V (paper 000 section 3)",
    family="quaternion",
)
