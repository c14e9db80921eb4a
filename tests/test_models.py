"""The five dynamical models against physics written independently in this file.

1. Zero thrust keeps every model Keplerian: compared with the analytic Kepler solution (Kepler's
   equation solved by Newton), not just with conserved quantities.
2. A random piecewise-constant thrust history: each model agrees with a Cartesian two-body +
   thrust integration whose thrust vector is built from the model's own frame convention.
3. ``mee_time`` and ``mee_longitude`` fly the same trajectory.
4. The JAX Jacobians of every right-hand side agree with central finite differences.

All integrations here are SciPy DOP853 at rtol 1e-13 (atol scaled by the state's magnitude), so
each side carries a global error of order 1e-12 over the few revolutions flown; the 1e-9
(relative) tolerances of the issue leave a factor of ~100 while any wrong term (a sign, a factor
of two, a swapped sin/cos) shows at the size of the thrust's effect, which every test checks is
at least 1e-3.
"""

from __future__ import annotations

import importlib.util

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import VERIFIER
from lowthrust.models import FILE_MODELS, get_model
from lowthrust.models import conversions as cv

MU = 3.98600470e14  # m^3/s^2, as in problems/geo_*.toml
GEO_X0 = np.array([11625e3, 0.75, 0.0, 0.0612, 0.0])  # paper 001, Table 5 (p, ex, ey, ix, iy)
ENGINE = (1500.0, 10.0, 19561.82)  # kg, N (above the paper's 3 N: a larger effect to detect), m/s
# paper 000, variant 1: (r, v1, c) as printed; phi is redundant with them (r = c^2 / (1 + e cos phi),
# v1 = e sin(phi) / c), so it is recomputed (the printed 2.954779 is off by 6e-9) to keep the state on
# its own conic; Lambda from round 3-1-3 angles so that it is exactly unit
_R, _V1, _C = 1.729360, 0.268527, 0.571134
_E = np.sqrt(1 + _C**2 * (_V1**2 + _C**2 / _R**2 - 2 / _R))
QUAT_RVC = np.array([_R, _V1, _C, np.arctan2(_V1 * _C / _E, (_C**2 / _R - 1) / _E)])
QUAT_L = cv.euler313_to_quat(np.radians(220.0), np.radians(80.0), 0.7)
RTOL = 1e-13


# ---------------------------------------------------------------- helpers (independent of lowthrust)

def dop853(f, y0, s0, s1, rtol=RTOL, s_eval=None):
    y0 = np.asarray(y0, float)
    sol = solve_ivp(f, (s0, s1), y0, method="DOP853", rtol=rtol, atol=rtol * np.maximum(np.abs(y0), 1.0),
                    t_eval=s_eval)
    assert sol.success, sol.message
    return sol


def model_fn(model, u, k):
    """The model's rhs for SciPy: jitted once per model, control and constants as arguments."""
    fj = _jitted(model.name)
    u, k = jnp.asarray(u, float), jnp.asarray(k, float)
    return lambda s, x: np.asarray(fj(s, x, u, k))


_JIT = {}


def _jitted(name):
    if name not in _JIT:
        _JIT[name] = jax.jit(get_model(name).rhs)
    return _JIT[name]


def fly_model(model, x0, nodes, controls, k, s_eval=None):
    """Model states at every node (DOP853 per segment, never across a switch)."""
    xs = [np.asarray(x0, float)]
    for a, b, u in zip(nodes[:-1], nodes[1:], controls):
        xs.append(dop853(model_fn(model, u, k), xs[-1], a, b).y[:, -1])
    return np.array(xs)


def mean_from_true(nu, e):
    """Unwrapped mean anomaly of an unwrapped true anomaly (elliptic)."""
    k = np.floor((nu + np.pi) / (2 * np.pi))
    w = nu - 2 * np.pi * k
    ecc = 2 * np.arctan2(np.sqrt(1 - e) * np.sin(w / 2), np.sqrt(1 + e) * np.cos(w / 2))
    return ecc - e * np.sin(ecc) + 2 * np.pi * k


def true_from_mean(m, e):
    """Unwrapped true anomaly from an unwrapped mean anomaly: Kepler's equation by Newton."""
    m = np.asarray(m, float)
    k = np.floor((m + np.pi) / (2 * np.pi))
    mw = m - 2 * np.pi * k
    ecc = np.where(e > 0.8, np.pi * np.sign(mw), mw)
    for _ in range(50):
        ecc = ecc - (ecc - e * np.sin(ecc) - mw) / (1 - e * np.cos(ecc))
    return 2 * np.arctan2(np.sqrt(1 + e) * np.sin(ecc / 2), np.sqrt(1 - e) * np.cos(ecc / 2)) + 2 * np.pi * k


def rel_err(a, b, floor=1.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), floor)))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------- 1. zero thrust is Kepler

def planar_kepler(x0, t):
    """Analytic (v_r, v_phi, r, phi) at times t from a planar state, mu = 1."""
    v_r, v_phi, r, phi = x0
    h = r * v_phi
    en = 0.5 * (v_r**2 + v_phi**2) - 1.0 / r
    a, e, p = -0.5 / en, np.sqrt(1 + 2 * en * h * h), h * h
    nu0 = np.arctan2(v_r * h / e, (p / r - 1) / e)
    nu = true_from_mean(mean_from_true(nu0, e) + a**-1.5 * np.asarray(t), e)
    rr = p / (1 + e * np.cos(nu))
    return np.stack([e * np.sin(nu) / h, h / rr, rr, phi - nu0 + nu], axis=-1)


@pytest.mark.parametrize("name, u, k", [("polar_power", [0.0, 0.0], []),
                                         ("solar_sail", [np.pi / 2], [0.16892])])
def test_planar_zero_thrust_is_kepler(name, u, k, measured):
    """polar_power with a = 0, solar_sail edge-on (theta = pi/2: no force): three revolutions."""
    x0 = np.array([0.12, 1.15, 1.0, 0.3])  # e = 0.34
    t = np.linspace(0, 20.0, 41)
    sol = dop853(model_fn(get_model(name), u, k), x0, 0.0, 20.0, s_eval=t)
    err = rel_err(sol.y.T, planar_kepler(x0, t))
    tol = 1e-10  # DOP853 at 1e-13 over 3 revolutions: ~1e-12
    msg = measured(f"{name} zero thrust vs analytic Kepler", err, tol)
    assert err < tol, msg


def test_mee_time_zero_thrust_is_kepler(measured):
    model = get_model("mee_time")
    k = [MU, 1500.0, 0.0, 19561.82]  # thrust 0: the acceleration P/m is exactly zero
    x0 = np.array([*GEO_X0, np.pi])
    t = np.linspace(0, 2 * 86400.0, 25)  # four revolutions (period 12 h)
    sol = dop853(model_fn(model, [0.3, 0.2], k), x0, 0.0, t[-1], s_eval=t)
    p, ex, ey = GEO_X0[:3]
    e, lper = np.hypot(ex, ey), np.arctan2(ey, ex)
    a = p / (1 - e * e)
    nu = true_from_mean(mean_from_true(x0[5] - lper, e) + np.sqrt(MU / a**3) * t, e)
    el_err = rel_err(sol.y[:5].T, np.tile(GEO_X0, (len(t), 1)), floor=1e-300)
    l_err = float(np.max(np.abs(sol.y[5] - (lper + nu))))
    msg = measured("mee_time zero thrust: l vs Kepler [rad]", l_err, 1e-10)
    assert el_err == 0.0 and l_err < 1e-10, f"{msg}; elements moved by {el_err:.1e}"


def test_mee_longitude_zero_thrust_is_kepler(measured):
    model = get_model("mee_longitude")
    k = [MU, 1500.0, 0.0, 19561.82]
    x0 = np.array([*GEO_X0, 0.0])
    l = np.pi + np.linspace(0, 8 * np.pi + 1.0, 30)
    sol = dop853(model_fn(model, [-0.4, 0.3], k), x0, l[0], l[-1], s_eval=l)
    p, ex, ey = GEO_X0[:3]
    e, lper = np.hypot(ex, ey), np.arctan2(ey, ex)
    n = np.sqrt(MU / (p / (1 - e * e)) ** 3)
    t_kepler = (mean_from_true(l - lper, e) - mean_from_true(l[0] - lper, e)) / n  # time of flight
    err = float(np.max(np.abs(sol.y[5] - t_kepler)) / t_kepler[-1])
    el_err = rel_err(sol.y[:5].T, np.tile(GEO_X0, (len(l), 1)), floor=1e-300)
    msg = measured("mee_longitude zero thrust: t(l) vs Kepler time of flight (rel)", err, 1e-10)
    assert el_err == 0.0 and err < 1e-10, f"{msg}; elements moved by {el_err:.1e}"


def test_quaternion_zero_thrust_is_kepler(measured):
    model = get_model("quaternion")
    x0 = np.concatenate([QUAT_RVC, QUAT_L])
    t = np.linspace(0, 15.0, 31)  # e = 0.83, period 6.6: two revolutions and more
    sol = dop853(model_fn(model, [0.0, 0.0, 0.0], [0.35]), x0, 0.0, t[-1], s_eval=t)
    r0, v10, c, phi0 = QUAT_RVC
    e = np.sqrt(1 + c * c * (v10**2 + c * c / r0**2 - 2 / r0))
    p, a = c * c, c * c / (1 - e * e)
    nu = true_from_mean(mean_from_true(phi0, e) + a**-1.5 * t, e)
    r = p / (1 + e * np.cos(nu))
    ref = np.stack([r, e * np.sin(nu) / c, np.full_like(t, c), nu], axis=1)
    err = rel_err(sol.y[:4].T, ref)
    lam_moved = float(np.max(np.abs(sol.y[4:].T - QUAT_L)))
    msg = measured("quaternion zero thrust vs analytic Kepler", err, 1e-10)
    assert err < 1e-10 and lam_moved == 0.0, f"{msg}; Lambda moved by {lam_moved:.1e}"


# ---------------------------------------------------------------- 2. random thrust vs Cartesian

def frame(r, v):
    """Radial, transverse (in-plane, toward the motion) and normal (along r x v) unit vectors."""
    e_r = r / np.linalg.norm(r)
    h = np.cross(r, v)
    e_n = h / np.linalg.norm(h)
    return e_r, np.cross(e_n, e_r), e_n


def planar_frame(r):
    """The polar models' own frame: e_r and e_phi = z x e_r, whatever the sense of motion."""
    e_r = r / np.linalg.norm(r)
    return e_r, np.cross([0.0, 0.0, 1.0], e_r)


def thrust_polar_power(t, r, v, u, k):
    e_r, e_phi = planar_frame(r)
    return u[0] * e_r + u[1] * e_phi


def thrust_solar_sail(t, r, v, u, k):
    e_r, e_phi = planar_frame(r)
    normal = np.cos(u[0]) * e_r + np.sin(u[0]) * e_phi  # sail normal, cone angle theta from the sun line
    return k[0] / (r @ r) * np.cos(u[0]) ** 2 * normal  # ideal sail: a0 cos^2(theta) / r^2 along the normal


def thrust_mee(t, r, v, u, k):
    _, m0, thrust, ve = k
    acc = thrust / (m0 - thrust / ve * t)
    e_r, e_t, e_n = frame(r, v)
    th, psi = u
    return acc * (np.sin(th) * np.cos(psi) * e_r + np.cos(th) * np.cos(psi) * e_t + np.sin(psi) * e_n)


def thrust_quaternion(t, r, v, u, k):
    e_r, e_t, e_n = frame(r, v)
    return k[0] * (u[0] * e_r + u[1] * e_t + u[2] * e_n)


def cartesian_flight(mu, thrust, k, r0, v0, times, controls):
    """Two-body + thrust in inertial Cartesian coordinates, switching controls at ``times``."""
    y = np.concatenate([r0, v0])
    out = [y]
    for a, b, u in zip(times[:-1], times[1:], controls):
        def f(t, y, u=u):
            r, v = y[:3], y[3:]
            return np.concatenate([v, -mu * r / np.linalg.norm(r) ** 3 + thrust(t, r, v, u, k)])

        y = dop853(f, y, a, b).y[:, -1]
        out.append(y)
    return np.array(out)


def _planar_cart(x):
    v_r, v_phi, r, phi = x
    e_r, e_phi = np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])
    return r * e_r, v_r * e_r + v_phi * e_phi


def _case(name, seed=7):
    """(model, x0, constants, nodes, controls, mu, thrust, to_cartesian(s, x))."""
    rng = np.random.default_rng(seed)
    n = 8
    if name in ("polar_power", "solar_sail"):
        x0 = np.array([0.05, 1.05, 1.0, 0.2])
        nodes = np.linspace(0.0, 6.0, n + 1)
        if name == "polar_power":
            ctl, k, thrust = rng.uniform(-0.2, 0.2, (n, 2)), [], thrust_polar_power
        else:
            ctl, k, thrust = rng.uniform(-1.3, 1.3, (n, 1)), [0.16892], thrust_solar_sail
        return x0, k, nodes, ctl, 1.0, thrust, lambda s, x: _planar_cart(x)
    if name in ("mee_time", "mee_longitude"):
        k = [MU, *ENGINE]
        ctl = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.2, 1.2, n)])
        if name == "mee_time":
            x0, nodes = np.array([*GEO_X0, np.pi]), np.linspace(0.0, 1.5 * 86400, n + 1)
            return x0, k, nodes, ctl, MU, thrust_mee, lambda s, x: cv.mee_to_cartesian(*x[:5], x[5], MU)
        x0, nodes = np.array([*GEO_X0, 0.0]), np.pi + np.linspace(0.0, 6 * np.pi, n + 1)
        return x0, k, nodes, ctl, MU, thrust_mee, lambda s, x: cv.mee_to_cartesian(*x[:5], s, MU)
    ctl = rng.normal(size=(n, 3))
    ctl *= (rng.uniform(0.3, 1.0, n) / np.linalg.norm(ctl, axis=1))[:, None]  # inside |p| <= 1
    x0 = np.concatenate([QUAT_RVC, QUAT_L])
    return x0, [0.35], np.linspace(0.0, 7.0, n + 1), ctl, 1.0, thrust_quaternion, \
        lambda s, x: cv.quaternion_state_to_cartesian(x)


@pytest.mark.parametrize("name", [m for m in FILE_MODELS if m != "mee"])  # mee: tests/test_mee_model.py
def test_random_thrust_agrees_with_cartesian(name, measured):
    model = get_model(name)
    x0, k, nodes, ctl, mu, thrust, to_cart = _case(name)
    xs = fly_model(model, x0, nodes, ctl, k)
    # the Cartesian flight switches control at the same instants; for mee_longitude the nodes
    # are in l and their times are the model's own t: if that t were wrong, the Cartesian state
    # there would not sit at the model's true longitude and the comparison below would fail
    times = xs[:, 5] if name == "mee_longitude" else nodes
    r0, v0 = to_cart(nodes[0], x0)
    ys = cartesian_flight(mu, thrust, k, r0, v0, times, ctl)
    errs = []
    for s, x, y in zip(nodes, xs, ys):
        r, v = to_cart(s, x)
        errs.append(max(np.linalg.norm(r - y[:3]) / np.linalg.norm(y[:3]),
                        np.linalg.norm(v - y[3:]) / np.linalg.norm(y[3:])))
    err = max(errs)
    # the thrust must matter: relative change of |h| or of the energy well above the tolerance
    def invariants(y):
        return np.linalg.norm(np.cross(y[:3], y[3:])), y[3:] @ y[3:] / 2 - mu / np.linalg.norm(y[:3])
    (h0, en0), (h1, en1) = invariants(ys[0]), invariants(ys[-1])
    effect = max(abs(h1 - h0) / h0, abs(en1 - en0) / abs(en0))
    assert effect > 1e-3, f"thrust history too weak to test anything: effect {effect:.1e}"
    msg = measured(f"{name} vs Cartesian two-body + thrust (max rel over nodes)", err, 1e-9)
    assert err < 1e-9, msg + f"; thrust effect {effect:.2e}"


def test_quaternion_keeps_unit_norm_and_invariants():
    """Lambda' = Lambda o Omega / 2 with a pure Omega keeps |Lambda| = 1; c and e match r x v."""
    model = get_model("quaternion")
    x0, k, nodes, ctl, mu, thrust, to_cart = _case("quaternion")
    xs = fly_model(model, x0, nodes, ctl, k)
    assert np.max(np.abs(np.linalg.norm(xs[:, 4:], axis=1) - 1)) < 1e-12
    for x in xs:
        r, v = to_cart(0.0, x)
        assert np.isclose(np.linalg.norm(np.cross(r, v)), x[2], rtol=1e-13)
        e_model = float(model.quantities(jnp.asarray(x), jnp.asarray(k))["e"])
        e_vec = np.cross(v, np.cross(r, v)) - r / np.linalg.norm(r)
        assert np.isclose(e_model, np.linalg.norm(e_vec), rtol=1e-12)


# ---------------------------------------------------------------- 3. mee_time == mee_longitude

def test_mee_time_and_longitude_same_trajectory_constant_control(measured):
    k = [MU, *ENGINE]
    u = [0.35, -0.25]
    x0 = np.array([*GEO_X0, np.pi])
    T = 2.0 * 86400
    xt = dop853(model_fn(get_model("mee_time"), u, k), x0, 0.0, T).y[:, -1]
    xl = dop853(model_fn(get_model("mee_longitude"), u, k), np.array([*GEO_X0, 0.0]), np.pi, xt[5]).y[:, -1]
    err = max(rel_err(xl[:5], xt[:5], floor=1e-3), abs(xl[5] - T) / T)
    assert abs(xt[5] - np.pi) > 12, "expected about three revolutions or more"
    msg = measured("mee_time vs mee_longitude, constant control", err, 1e-10)
    assert err < 1e-10, msg


def test_mee_time_and_longitude_same_trajectory_switched_control(measured):
    """Controls piecewise constant in l: mee_time switches at the times mee_longitude reaches
    each node, and must then reach each node's l at that time."""
    rng = np.random.default_rng(11)
    k = [MU, *ENGINE]
    n = 10
    ctl = np.column_stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-0.8, 0.8, n)])
    nodes_l = np.pi + np.linspace(0.0, 5 * np.pi, n + 1)
    xl = fly_model(get_model("mee_longitude"), np.array([*GEO_X0, 0.0]), nodes_l, ctl, k)
    times = xl[:, 5]
    xt = fly_model(get_model("mee_time"), np.array([*GEO_X0, np.pi]), times, ctl, k)
    err = max(rel_err(xt[:, :5], xl[:, :5], floor=1e-3), float(np.max(np.abs(xt[:, 5] - nodes_l))))
    msg = measured("mee_time vs mee_longitude, piecewise-constant control in l", err, 1e-10)
    assert err < 1e-10, msg


# ---------------------------------------------------------------- 4. Jacobians

def _points(name, rng):
    """(s, x, u, k, x scales, s scale) at a random admissible point of each model."""
    if name in ("polar_power", "solar_sail"):
        x = np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.7, 1.3), rng.uniform(0.8, 1.6), rng.uniform(0, 6)])
        if name == "polar_power":
            return rng.uniform(0, 5), x, rng.uniform(-0.3, 0.3, 2), np.zeros(0), np.ones(4), 1.0
        return rng.uniform(0, 5), x, rng.uniform(-1.3, 1.3, 1), np.array([0.16892]), np.ones(4), 1.0
    if name in ("mee_time", "mee_longitude"):
        el = np.array([rng.uniform(1e7, 4e7), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                       rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)])
        u, k = rng.uniform(-1.2, 1.2, 2), np.array([MU, 1500.0, 3.0, 19561.82])
        t, l = rng.uniform(1e5, 1e6), rng.uniform(0, 80)
        sx = np.array([el[0], 1, 1, 1, 1, 1e5])
        if name == "mee_time":
            return t, np.array([*el, l]), u, k, np.where(np.arange(6) == 5, 1.0, sx), 1e5
        return l, np.array([*el, t]), u, k, sx, 1.0
    if name == "mee":  # J2 on; a control inside the unit ball (|u| > 0: |u| has no derivative at 0)
        el = np.array([rng.uniform(1e7, 4e7), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                       rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)])
        u = rng.normal(size=3)
        u *= rng.uniform(0.2, 0.9) / np.linalg.norm(u)
        k = np.array([MU, 3.0, 19561.82, 1.08262668e-3, 6378137.0])
        x = np.array([*el, rng.uniform(0, 80), rng.uniform(500, 1500)])
        return rng.uniform(1e5, 1e6), x, u, k, np.array([el[0], 1, 1, 1, 1, 1, 1e3]), 1e5
    lam = rng.normal(size=4)
    x = np.concatenate([[rng.uniform(1.2, 2.0), rng.uniform(-0.3, 0.3), rng.uniform(0.5, 0.7), rng.uniform(0, 6)],
                        lam / np.linalg.norm(lam)])
    return rng.uniform(0, 5), x, rng.uniform(-0.6, 0.6, 3), np.array([0.35]), np.ones(8), 1.0


@pytest.mark.parametrize("name", list(FILE_MODELS))
def test_jacobians_match_finite_differences(name, measured):
    model = get_model(name)
    rng = np.random.default_rng(5)
    worst = 0.0

    def rates(s, x, u, k):
        return model.augmented_rhs(s, jnp.concatenate([x, jnp.zeros(1)]), u, k)

    jacobian = jax.jit(jax.jacfwd(rates, argnums=(1, 2, 0)))
    rates = jax.jit(rates)
    for _ in range(3):
        s, x, u, k, sx, ss = _points(name, rng)

        def f(s, x, u, k=k):
            return rates(s, x, u, k)

        jx, ju, js = jacobian(s, jnp.asarray(x), jnp.asarray(u), jnp.asarray(k))
        f0 = np.asarray(f(s, x, u))
        # central differences with a step 1e-6 of each variable's scale: truncation ~1e-12 and
        # rounding ~1e-10 of the row's size
        cols, fd = [], []
        for j in range(len(x)):
            h = 1e-6 * sx[j]
            d = np.zeros_like(x)
            d[j] = h
            fd.append((np.asarray(f(s, x + d, u)) - np.asarray(f(s, x - d, u))) / (2 * h) * sx[j])
            cols.append(np.asarray(jx)[:, j] * sx[j])
        for j in range(len(u)):
            d = np.zeros_like(u)
            d[j] = 1e-6
            fd.append((np.asarray(f(s, x, u + d)) - np.asarray(f(s, x, u - d))) / 2e-6)
            cols.append(np.asarray(ju)[:, j])
        h = 1e-6 * ss
        fd.append((np.asarray(f(s + h, x, u)) - np.asarray(f(s - h, x, u))) / (2 * h) * ss)
        cols.append(np.asarray(js) * ss)
        jac, fd = np.column_stack(cols), np.column_stack(fd)
        # error of each entry relative to its row's largest scaled derivative (or the rate itself)
        scale = np.maximum(np.max(np.abs(jac), axis=1), np.abs(f0))
        scale = np.where(scale > 0, scale, 1.0)
        worst = max(worst, float(np.max(np.abs(jac - fd) / scale[:, None])))
        assert np.all(np.isfinite(jac))
    msg = measured(f"{name} JAX Jacobian vs central differences (row-scaled)", worst, 1e-7)
    assert worst < 1e-7, msg


# ---------------------------------------------------------------- metadata and the shared verifier

def _verifier_module():
    if not VERIFIER.is_file():
        pytest.skip(f"the shared verifier is absent: expected {VERIFIER}")
    spec = importlib.util.spec_from_file_location("shared_verify_solution", VERIFIER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", list(FILE_MODELS))
def test_model_matches_the_shared_verifier(name):
    """Names and equations agree with ../shared/verify/verify_solution.py (its own copy of the
    equations, written independently): same order of states, controls, constants, and the same
    rates (augmented with the running cost) at random points to rounding."""
    ver = _verifier_module()
    model = get_model(name)
    spec = ver.MODELS[name]
    assert model.independent == spec["indep"]
    assert list(model.state_names) == spec["states"]
    assert list(model.control_names) == spec["controls"]
    assert list(model.constant_names) == spec["constants"]
    assert set(spec["objectives"]) <= set(model.objectives)
    rng = np.random.default_rng(2)
    for _ in range(5):
        s, x, u, k, _, _ = _points(name, rng)
        g = ver.make_rhs(name, dict(zip(model.all_constant_names, k)))
        y = np.concatenate([x, [0.0]])
        ours = np.asarray(model.augmented_rhs(s, jnp.asarray(y), jnp.asarray(u), jnp.asarray(k)))
        theirs = np.asarray(g(s, y, list(u)), float)
        assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-14 * np.max(np.abs(theirs))), (ours, theirs)


def test_get_model_unknown_name():
    with pytest.raises(KeyError, match="unknown model 'nope'"):
        get_model("nope")
