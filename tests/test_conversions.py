"""Element-set conversions: Keplerian <-> MEE <-> Cartesian <-> quaternion-model state.

Each conversion is checked against an independent textbook formula written here (rotation
matrices R3(raan) R1(i) R3(argp), vis-viva, |h| = sqrt(mu p)) and by round trips. Tolerances:
the maps are a handful of trigonometric operations in float64, so round trips hold to a few
hundred ulps; 1e-12 relative leaves room for the ill-conditioning near e -> 0 and i -> 0 while
still catching any wrong sign or swapped angle (those give O(1) errors).
"""

from __future__ import annotations

import numpy as np
import pytest

from lowthrust.models import conversions as cv

MU_EARTH = 3.98600470e14
RTOL = 1e-12


def _wrap(a):
    """Angle difference folded into (-pi, pi]."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _rot(axis, ang):
    c, s = np.cos(ang), np.sin(ang)
    if axis == 3:
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _textbook_rv(a, e, inc, raan, argp, nu, mu):
    """Vallado, algorithm 10 (COE2RV): perifocal state rotated by R3(raan) R1(i) R3(argp)."""
    p = a * (1 - e * e)
    r_pqw = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pqw = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    m = _rot(3, raan) @ _rot(1, inc) @ _rot(3, argp)
    return m @ r_pqw, m @ v_pqw


def _random_orbits(n, seed, mu):
    """Elliptic, inclined, prograde orbits away from the element singularities (e, i not ~0)."""
    rng = np.random.default_rng(seed)
    scale = 1.0 if mu == 1.0 else 1e7
    out = []
    for _ in range(n):
        out.append((scale * rng.uniform(0.8, 5.0), rng.uniform(0.05, 0.9), rng.uniform(0.1, 2.8),
                    rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi)))
    return out


ORBITS = _random_orbits(12, 1, MU_EARTH)
UNIT_ORBITS = _random_orbits(12, 2, 1.0)


def _close_rv(r1, v1, r2, v2):
    return max(np.linalg.norm(r1 - r2) / np.linalg.norm(r2), np.linalg.norm(v1 - v2) / np.linalg.norm(v2))


def _same_kepler(k1, k2):
    """Max difference of two element sets (a relative, angles wrapped)."""
    return max(abs(k1[0] - k2[0]) / abs(k2[0]), abs(k1[1] - k2[1]), abs(k1[2] - k2[2]),
               *(abs(_wrap(x - y)) for x, y in zip(k1[3:], k2[3:])))


@pytest.mark.parametrize("orbit", ORBITS)
def test_kepler_to_cartesian_matches_textbook(orbit, measured):
    r, v = cv.kepler_to_cartesian(*orbit, MU_EARTH)
    r_ref, v_ref = _textbook_rv(*orbit, MU_EARTH)
    err = _close_rv(r, v, r_ref, v_ref)
    msg = measured("kepler_to_cartesian vs textbook", err, RTOL)
    assert err < RTOL, msg
    # vis-viva and |h| = sqrt(mu p): two invariants that do not use any angle
    a, e = orbit[0], orbit[1]
    energy = v @ v / 2 - MU_EARTH / np.linalg.norm(r)
    assert abs(energy + MU_EARTH / (2 * a)) < RTOL * MU_EARTH / a
    assert abs(np.linalg.norm(np.cross(r, v)) - np.sqrt(MU_EARTH * a * (1 - e * e))) < RTOL * np.linalg.norm(
        np.cross(r, v))


@pytest.mark.parametrize("orbit", ORBITS)
def test_kepler_cartesian_round_trip(orbit, measured):
    back = cv.cartesian_to_kepler(*cv.kepler_to_cartesian(*orbit, MU_EARTH), MU_EARTH)
    err = _same_kepler(back, orbit)
    msg = measured("kepler -> cartesian -> kepler", err, 1e-10)
    assert err < 1e-10, msg


@pytest.mark.parametrize("orbit", ORBITS)
def test_kepler_mee_round_trip_and_definition(orbit, measured):
    a, e, inc, raan, argp, nu = orbit
    mee = cv.kepler_to_mee(*orbit)
    p, ex, ey, ix, iy, l = mee
    # the definitions (paper 001, problem 3): ix = tan(i/2) cos(raan), iy = tan(i/2) sin(raan)
    assert np.isclose(ix, np.tan(inc / 2) * np.cos(raan), rtol=0, atol=1e-15)
    assert np.isclose(iy, np.tan(inc / 2) * np.sin(raan), rtol=0, atol=1e-15)
    assert np.isclose(np.hypot(ex, ey), e, rtol=1e-15)
    assert np.isclose(p, a * (1 - e * e), rtol=1e-15)
    back = cv.mee_to_kepler(*mee)
    err = _same_kepler(back, orbit)
    msg = measured("kepler -> mee -> kepler", err, RTOL)
    assert err < RTOL, msg


@pytest.mark.parametrize("orbit", ORBITS)
def test_mee_cartesian_agree_with_kepler_cartesian(orbit, measured):
    mee = cv.kepler_to_mee(*orbit)
    r, v = cv.mee_to_cartesian(*mee, MU_EARTH)
    r_ref, v_ref = _textbook_rv(*orbit, MU_EARTH)
    err = _close_rv(r, v, r_ref, v_ref)
    msg = measured("mee_to_cartesian vs textbook", err, RTOL)
    assert err < RTOL, msg
    back = np.array(cv.cartesian_to_mee(r, v, MU_EARTH))
    mee = np.array(mee)
    err2 = max(abs(back[0] - mee[0]) / mee[0], *np.abs(back[1:5] - mee[1:5]), abs(_wrap(back[5] - mee[5])))
    msg = measured("mee -> cartesian -> mee", err2, RTOL)
    assert err2 < RTOL, msg


def test_mee_to_cartesian_hyperbolic_branch():
    """The GEO guess escapes (e > 1) while xi > 0: the MEE map must still give the conic."""
    p, ex, ey, l = 4.0e8, 0.3, 1.0, 0.4  # e = 1.044, xi = 1.66 > 0
    r, v = cv.mee_to_cartesian(p, ex, ey, 0.01, -0.02, l, MU_EARTH)
    h = np.cross(r, v)
    assert np.isclose(h @ h / MU_EARTH, p, rtol=1e-13)
    ev = np.cross(v, h) / MU_EARTH - r / np.linalg.norm(r)
    assert np.isclose(np.linalg.norm(ev), np.hypot(ex, ey), rtol=1e-12)
    back = cv.cartesian_to_mee(r, v, MU_EARTH)
    assert np.allclose(back[1:5], (ex, ey, 0.01, -0.02), rtol=0, atol=1e-12)


@pytest.mark.parametrize("orbit", UNIT_ORBITS)
def test_quaternion_state_round_trips(orbit, measured):
    x = cv.kepler_to_quaternion_state(*orbit)
    assert np.isclose(np.linalg.norm(x[4:8]), 1.0, rtol=0, atol=1e-15)
    r, v = cv.quaternion_state_to_cartesian(x)
    r_ref, v_ref = _textbook_rv(*orbit, 1.0)
    err = _close_rv(r, v, r_ref, v_ref)
    msg = measured("quaternion state -> cartesian vs textbook", err, RTOL)
    assert err < RTOL, msg
    # the model's own eccentricity formula (paper 000, section 1) on the converted state
    e = np.sqrt(1 + x[2] ** 2 * (x[1] ** 2 + x[2] ** 2 / x[0] ** 2 - 2 / x[0]))
    assert np.isclose(e, orbit[1], rtol=1e-12)
    x2 = cv.cartesian_to_quaternion_state(r, v)
    # Lambda and -Lambda are one rotation: compare up to sign
    sign = np.sign(x2[4:8] @ x[4:8])
    err2 = max(np.max(np.abs(x2[:3] - x[:3]) / np.maximum(np.abs(x[:3]), 1)), abs(_wrap(x2[3] - x[3])),
               np.max(np.abs(sign * x2[4:8] - x[4:8])))
    msg = measured("quaternion -> cartesian -> quaternion", err2, 1e-11)
    assert err2 < 1e-11, msg
    err3 = _same_kepler(cv.quaternion_state_to_kepler(x), orbit)
    msg = measured("kepler -> quaternion -> kepler", err3, 1e-10)
    assert err3 < 1e-10, msg


def test_quaternion_frame_convention():
    """Lambda rotates the perifocal frame into the inertial one: xi1 -> pericentre, xi3 -> h."""
    orbit = (2.0, 0.4, 0.7, 1.1, -0.6, 2.2)
    x = cv.kepler_to_quaternion_state(*orbit)
    r, v = cv.quaternion_state_to_cartesian(x)
    h = np.cross(r, v)
    ev = np.cross(v, h) - r / np.linalg.norm(r)
    assert np.allclose(cv.quat_rotate(x[4:8], [1.0, 0, 0]), ev / np.linalg.norm(ev), atol=1e-14)
    assert np.allclose(cv.quat_rotate(x[4:8], [0, 0, 1.0]), h / np.linalg.norm(h), atol=1e-14)


def test_quaternion_helpers():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = cv.quat_to_matrix(q)
        assert np.allclose(m.T @ m, np.eye(3), atol=1e-14) and np.isclose(np.linalg.det(m), 1.0)
        q2 = cv.matrix_to_quat(m)
        assert np.allclose(q2, q * np.sign(q[0]), atol=1e-14)
        raan, inc, argp = rng.uniform(-np.pi, np.pi), rng.uniform(0.05, 3.0), rng.uniform(-np.pi, np.pi)
        m313 = _rot(3, raan) @ _rot(1, inc) @ _rot(3, argp)
        assert np.allclose(cv.quat_to_matrix(cv.euler313_to_quat(raan, inc, argp)), m313, atol=1e-14)
        back = cv.quat_to_euler313(cv.euler313_to_quat(raan, inc, argp))
        assert np.allclose(_wrap(np.array(back) - (raan, inc, argp)), 0, atol=1e-12)


def test_paper000_initial_quaternion_angles():
    """REFERENCE.md: with Lambda0_2 = -0.593909 the 3-1-3 angles are round (i = 80, Omega = 220 deg)."""
    lam = np.array([0.679417, -0.245862, -0.593909, -0.353860])
    assert abs(np.linalg.norm(lam) - 1) < 1e-6
    raan, inc, _ = cv.quat_to_euler313(lam)
    # six printed digits give the angles to ~1e-5 degrees; 1e-3 degrees is ample and still tight
    assert abs(np.degrees(inc) - 80.0) < 1e-3
    assert abs(np.degrees(raan) % 360 - 220.0) < 1e-3


@pytest.mark.parametrize("orbit", [(2.0, 0.3, 0.0, 0.7, 0.5, 1.0), (2.0, 0.0, 0.5, 0.7, 0.5, 1.0),
                                   (2.0, 0.0, 0.0, 0.7, 0.5, 1.0)], ids=["equatorial", "circular", "both"])
def test_degenerate_orbits_keep_the_state(orbit, measured):
    """At e = 0 or i = 0 some angles are undefined; the conversions must still reproduce the state."""
    r, v = cv.kepler_to_cartesian(*orbit, 1.0)
    r2, v2 = cv.kepler_to_cartesian(*cv.cartesian_to_kepler(r, v, 1.0), 1.0)
    err = _close_rv(r2, v2, r, v)
    msg = measured("degenerate kepler round trip (state)", err, RTOL)
    assert err < RTOL, msg
    r3, v3 = cv.mee_to_cartesian(*cv.cartesian_to_mee(r, v, 1.0), 1.0)
    assert _close_rv(r3, v3, r, v) < RTOL
    r4, v4 = cv.quaternion_state_to_cartesian(cv.cartesian_to_quaternion_state(r, v))
    assert _close_rv(r4, v4, r, v) < RTOL
