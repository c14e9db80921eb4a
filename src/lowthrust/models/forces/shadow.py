"""The central body's shadow on the engine (and on radiation pressure): the fraction ``nu`` of the
Sun's disk seen from the spacecraft.

- ``conical`` (Montenbruck & Gill, *Satellite Orbits*, section 3.4.2): with the apparent radii
  ``a = asin(R_sun/|d|)`` of the Sun and ``b = asin(R/|r|)`` of the body and their separation ``c``
  (``d`` the Sun from the spacecraft), ``nu = 1`` for ``c >= a + b``, 0 for ``c <= b - a``
  (umbra), ``1 - b^2/a^2`` for ``c <= a - b`` (annular), else one less the overlap of two disks
  over the Sun's: continuous through the penumbra, kinked at its two edges;
- ``cylindrical``: 0 inside the cylinder of the body's radius behind it, 1 outside (a jump).

``c`` is computed as ``atan2(|r x d|, -r . d)`` and every branch on safe arguments, so that the
derivatives are finite everywhere (the indirect method and the direct method's sensitivities
differentiate through it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..._lazy import jnp
from .base import Context, Shadow


def _norm(v):
    return jnp.sqrt(jnp.sum(v * v) + 1e-300)


def cone_angles(ctx: Context, shadow: Shadow):
    """(a, b, c): apparent radii of the Sun and of the body and their separation, seen from r."""
    r = ctx.rv[0]
    d = ctx.body("sun") - r
    rn, dn = _norm(r), _norm(d)
    a = jnp.arcsin(jnp.minimum(shadow.sun_radius / dn, 1.0))
    b = jnp.arcsin(jnp.minimum(shadow.occulting_radius / rn, 1.0))
    c = jnp.arctan2(_norm(jnp.cross(r, d)), -jnp.dot(r, d))
    return a, b, c


def _partial(a, b, cs):
    """The fraction of the Sun's disk seen when the two disks overlap partly (separation ``cs``)."""
    x = (cs * cs + a * a - b * b) / (2.0 * cs)
    y = jnp.sqrt(jnp.maximum((a - x) * (a + x), 1e-300))
    # the half-angles of the chord as atan2, not arccos of x / a: arccos(1 - d) ~ sqrt(2 d) turns a
    # rounding error into a visible one at the edges, and the Earth's term carries (b / a)^2 ~ 1e5
    # (arccos clipped at 1 - 1e-15 left nu = -1e-3 at the umbra's edge: a jump, where nu is continuous)
    area = a * a * jnp.arctan2(y, x) + b * b * jnp.arctan2(y, cs - x) - cs * y
    return 1.0 - area / (math.pi * a * a)


@dataclass(frozen=True)
class Conical(Shadow):
    """``smoothing`` (0: the exact shadow, the only one a problem or a solution file names): the
    indirect method's smoothed shadow, ``nu`` of the separation ``b - a + 2 a s~`` with the
    penumbra's coordinate ``s = (c - (b - a)) / (2 a)`` (0 at the umbra's edge, 1 at the lit one)
    softly clipped into (0, 1), ``s~ = e ln(1 + exp(s / e)) - e ln(1 + exp((s - 1) / e))``: infinitely
    differentiable, and the exact ``nu`` as ``e -> 0`` (within ``e ln 2`` of the penumbra's width
    at its edges, exponentially close beyond). Why: the exact ``nu`` grows as the 3/2 power of the
    depth into the penumbra, so its gradient, which the costate equations carry, has a square-root
    cusp at both edges, where an adaptive integration at tight tolerances cannot step.

    ``smoothing_in_k``: the smoothing is the last entry of the constants ``k`` (traced: one
    compiled flow for a continuation in it, `indirect.time_forces`)."""

    kind = "conical"
    smoothing: float = 0.0
    smoothing_in_k: bool = False

    def illumination(self, ctx: Context):
        a, b, c = cone_angles(ctx, self)
        if self.smoothing_in_k or self.smoothing > 0:
            e = ctx.k[-1] if self.smoothing_in_k else self.smoothing
            s = (c - (b - a)) / (2.0 * a)
            st = e * (jnp.logaddexp(0.0, s / e) - jnp.logaddexp(0.0, (s - 1.0) / e))
            smooth = _partial(a, b, (b - a) + 2.0 * a * st)
            return jnp.where(b > a, smooth, self._exact(a, b, c))  # an annular eclipse: the exact one
        return self._exact(a, b, c)

    @staticmethod
    def _exact(a, b, c):
        lit = c >= a + b
        umbra = c <= b - a
        annular = c <= a - b
        partial = ~(lit | umbra | annular)
        # the two-disk overlap on arguments kept inside its domain (other branches: any valid value)
        cs = jnp.where(partial, c, 0.5 * (a + b + jnp.abs(a - b)))
        return jnp.where(lit, 1.0, jnp.where(umbra, 0.0, jnp.where(annular, 1.0 - b * b / (a * a),
                                                                    _partial(a, b, cs))))

    def kinks(self, ctx: Context):
        a, b, c = cone_angles(ctx, self)
        return jnp.stack([c - (a + b), c - jnp.abs(b - a)])


@dataclass(frozen=True)
class Cylindrical(Shadow):
    kind = "cylindrical"
    jumps = True

    def _along_perp(self, ctx):
        r = ctx.rv[0]
        s = ctx.body("sun")
        sh = s / _norm(s)
        along = jnp.dot(r, sh)
        return along, _norm(r - along * sh), _norm(r)

    def illumination(self, ctx: Context):
        along, perp, _ = self._along_perp(ctx)
        return jnp.where((along < 0.0) & (perp < self.occulting_radius), 0.0, 1.0)

    def kinks(self, ctx: Context):
        # continuous, negative exactly in the shadow cylinder: the distance from its axis behind
        # the body, the distance from the centre in front of it (equal where along = 0)
        along, perp, rn = self._along_perp(ctx)
        return jnp.reshape(jnp.where(along < 0.0, perp, rn) - self.occulting_radius, (1,))


SHADOWS = {"conical": Conical, "cylindrical": Cylindrical}
