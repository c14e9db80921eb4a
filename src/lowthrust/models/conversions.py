"""Conversions between element sets: Keplerian, modified equinoctial, Cartesian, quaternion state.

Plain NumPy functions on one orbit at a time (they run at the edges: loading problem files,
writing plots, tests). Angles in radians; ``mu`` in the caller's units. Keplerian elements are
``(a, e, i, raan, argp, nu)``; MEE are ``(p, ex, ey, ix, iy, l)`` with ``ix = tan(i/2) cos(raan)``;
the quaternion-model state is ``(r, v1, c, phi, L0, L1, L2, L3)`` with Lambda the 3-1-3 rotation
``q_z(raan) ∘ q_x(i) ∘ q_z(argp)`` taking the perifocal frame to the inertial one.
"""

from __future__ import annotations

import numpy as np


def _qmul(a, b):
    return np.array([
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] + a[2] * b[0] + a[3] * b[1] - a[1] * b[3],
        a[0] * b[3] + a[3] * b[0] + a[1] * b[2] - a[2] * b[1],
    ])


def quat_rotate(q, v):
    """q ∘ v ∘ conj(q) for a 3-vector v (q need not be unit: it is normalised)."""
    q = np.asarray(q, float) / np.linalg.norm(q)
    qc = q * np.array([1, -1, -1, -1])
    return _qmul(_qmul(q, np.concatenate([[0.0], v])), qc)[1:]


def quat_to_matrix(q):
    """Rotation matrix of ``x -> q ∘ x ∘ conj(q)``."""
    return np.column_stack([quat_rotate(q, e) for e in np.eye(3)])


def matrix_to_quat(m):
    """Unit quaternion with non-negative scalar part for a rotation matrix (Shepperd's method)."""
    m = np.asarray(m, float)
    tr = np.trace(m)
    cands = [tr, m[0, 0], m[1, 1], m[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def euler313_to_quat(raan, inc, argp):
    """Lambda = q_z(raan) ∘ q_x(inc) ∘ q_z(argp)."""
    qz1 = np.array([np.cos(raan / 2), 0, 0, np.sin(raan / 2)])
    qx = np.array([np.cos(inc / 2), np.sin(inc / 2), 0, 0])
    qz2 = np.array([np.cos(argp / 2), 0, 0, np.sin(argp / 2)])
    return _qmul(_qmul(qz1, qx), qz2)


def quat_to_euler313(q):
    """(raan, inc, argp) of a perifocal-to-inertial quaternion (inc in [0, pi])."""
    m = quat_to_matrix(q)
    inc = np.arccos(np.clip(m[2, 2], -1.0, 1.0))
    if np.sin(inc) < 1e-12:  # equatorial: only raan + argp is defined
        return float(np.arctan2(m[1, 0], m[0, 0])), float(inc), 0.0
    raan = np.arctan2(m[0, 2], -m[1, 2])
    argp = np.arctan2(m[2, 0], m[2, 1])
    return float(raan), float(inc), float(argp)


def kepler_to_cartesian(a, e, inc, raan, argp, nu, mu):
    p = a * (1.0 - e**2)
    r = p / (1.0 + e * np.cos(nu))
    r_pf = np.array([r * np.cos(nu), r * np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    q = euler313_to_quat(raan, inc, argp)
    return quat_rotate(q, r_pf), quat_rotate(q, v_pf)


def cartesian_to_kepler(rv, vv, mu):
    rv, vv = np.asarray(rv, float), np.asarray(vv, float)
    h = np.cross(rv, vv)
    r = np.linalg.norm(rv)
    ev = np.cross(vv, h) / mu - rv / r
    e = np.linalg.norm(ev)
    a = 1.0 / (2.0 / r - vv @ vv / mu)
    w = h / np.linalg.norm(h)
    p_hat = ev / e if e > 1e-14 else rv / r
    m = np.column_stack([p_hat, np.cross(w, p_hat), w])
    raan, inc, argp = quat_to_euler313(matrix_to_quat(m))
    nu = np.arctan2(np.cross(p_hat, rv) @ w, p_hat @ rv)
    return a, e, inc, raan, argp, nu


def kepler_to_mee(a, e, inc, raan, argp, nu):
    p = a * (1.0 - e**2)
    t = np.tan(inc / 2.0)
    return (p, e * np.cos(argp + raan), e * np.sin(argp + raan), t * np.cos(raan), t * np.sin(raan),
            raan + argp + nu)


def mee_to_kepler(p, ex, ey, ix, iy, l):
    e = np.hypot(ex, ey)
    inc = 2.0 * np.arctan(np.hypot(ix, iy))
    raan = np.arctan2(iy, ix)
    lper = np.arctan2(ey, ex)  # raan + argp
    return p / (1.0 - e**2), e, inc, raan, lper - raan, l - lper


def mee_to_cartesian(p, ex, ey, ix, iy, l, mu):
    """Position and velocity from MEE (valid for any e, including e >= 1 while xi > 0)."""
    s2 = 1.0 + ix**2 + iy**2
    a2 = ix**2 - iy**2
    xi = 1.0 + ex * np.cos(l) + ey * np.sin(l)
    r = p / xi
    cl, sl = np.cos(l), np.sin(l)
    f = np.array([1.0 + a2, 2 * ix * iy, -2 * iy]) / s2
    g = np.array([2 * ix * iy, 1.0 - a2, 2 * ix]) / s2
    rv = r * (cl * f + sl * g)
    sq = np.sqrt(mu / p)
    vv = sq * (-(sl + ey) * f + (cl + ex) * g)
    return rv, vv


def cartesian_to_mee(rv, vv, mu):
    """MEE from position and velocity (prograde orbits)."""
    rv, vv = np.asarray(rv, float), np.asarray(vv, float)
    h = np.cross(rv, vv)
    hn = np.linalg.norm(h)
    p = hn**2 / mu
    w = h / hn
    ix = -w[1] / (1.0 + w[2])
    iy = w[0] / (1.0 + w[2])
    s2 = 1.0 + ix**2 + iy**2
    a2 = ix**2 - iy**2
    f = np.array([1.0 + a2, 2 * ix * iy, -2 * iy]) / s2
    g = np.array([2 * ix * iy, 1.0 - a2, 2 * ix]) / s2
    ev = np.cross(vv, h) / mu - rv / np.linalg.norm(rv)
    l = np.arctan2(rv @ g, rv @ f)
    return p, ev @ f, ev @ g, ix, iy, l


def quaternion_state_to_cartesian(x, mu=1.0):
    """(r, v1, c, phi, Lambda) -> position, velocity; velocity = v1 e_r + (c/r) e_t."""
    r, v1, c, phi = x[0], x[1], x[2], x[3]
    lam = np.asarray(x[4:8], float)
    e_r = np.array([np.cos(phi), np.sin(phi), 0.0])
    e_t = np.array([-np.sin(phi), np.cos(phi), 0.0])
    return quat_rotate(lam, r * e_r), quat_rotate(lam, v1 * e_r + c / r * e_t)


def cartesian_to_quaternion_state(rv, vv, mu=1.0):
    a, e, inc, raan, argp, nu = cartesian_to_kepler(rv, vv, mu)
    rv = np.asarray(rv, float)
    r = np.linalg.norm(rv)
    return np.array([r, rv @ np.asarray(vv) / r, np.linalg.norm(np.cross(rv, vv)), nu,
                     *euler313_to_quat(raan, inc, argp)])


def kepler_to_quaternion_state(a, e, inc, raan, argp, nu, mu=1.0):
    p = a * (1.0 - e**2)
    c = np.sqrt(mu * p)
    r = p / (1.0 + e * np.cos(nu))
    v1 = np.sqrt(mu / p) * e * np.sin(nu)
    return np.array([r, v1, c, nu, *euler313_to_quat(raan, inc, argp)])


def quaternion_state_to_kepler(x, mu=1.0):
    rv, vv = quaternion_state_to_cartesian(x, mu)
    return cartesian_to_kepler(rv, vv, mu)
