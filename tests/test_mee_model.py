"""The general model `mee` against physics written independently in this file.

1. A random thrust history (coast segments included) with J2 on an inclined, eccentric orbit:
   the model agrees with a Cartesian two-body + thrust + J2 integration with the mass integrated
   beside it (the thrust vector built from the RTN frame of the Cartesian state, J2 from its
   Cartesian potential gradient).
2. Zero thrust without J2 is Kepler: the five elements stay constant to rounding and the true
   longitude follows Kepler's equation.
3. With the thrust at full throttle along paper 001's angles, `mee` flies exactly the trajectory
   of `mee_time` (same Gauss equations, mass linear in time).
4. The direct method's variables (throttle, theta, psi) give the same rates as the model's
   control vector, and the exact mass-flow derivative at zero throttle.

Integrations are SciPy DOP853 at rtol 1e-13; over the day or two flown each side carries a global
error of order 1e-12, so the 1e-9 tolerances leave a factor ~100, while the thrust and J2 effects
checked are at least 1e-4 (a wrong sign or factor in either shows at that size).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from lowthrust.models import conversions as cv
from lowthrust.models import get_model
from lowthrust.models.mee import MEE_CONTROL_MAP

MU = 3.986004418e14  # m^3/s^2, WGS 84
RE = 6378137.0  # m
J2 = 1.08262668e-3
RTOL = 1e-13
MEE = get_model("mee")
_rhs = jax.jit(MEE.rhs)


def dop853(f, y0, a, b):
    y0 = np.asarray(y0, float)
    sol = solve_ivp(f, (a, b), y0, method="DOP853", rtol=RTOL, atol=RTOL * np.maximum(np.abs(y0), 1.0))
    assert sol.success, sol.message
    return sol.y[:, -1]


def fly_mee(x0, nodes, controls, k):
    xs = [np.asarray(x0, float)]
    kj = jnp.asarray(k, float)
    for a, b, u in zip(nodes[:-1], nodes[1:], controls):
        uj = jnp.asarray(u, float)
        xs.append(dop853(lambda t, x, uj=uj: np.asarray(_rhs(t, x, uj, kj)), xs[-1], a, b))
    return np.array(xs)


def cartesian_j2(r, mu, j2, radius):
    """-grad of the J2 potential U = -mu J2 R^2 (3 z^2 - r^2) / (2 r^5), in inertial coordinates."""
    x, y, z = r
    rn = np.linalg.norm(r)
    c = 1.5 * j2 * mu * radius**2 / rn**5
    return -c * np.array([x * (1 - 5 * z * z / rn**2), y * (1 - 5 * z * z / rn**2), z * (3 - 5 * z * z / rn**2)])


def cartesian_flight(y0, nodes, controls, mu, thrust, ve, j2, radius):
    """(r, v, m) in inertial Cartesian coordinates; thrust fraction u given in the RTN frame of the
    current (r, v): e_r = r/|r|, e_n = r x v / |r x v|, e_t = e_n x e_r."""
    out = [np.asarray(y0, float)]
    for a, b, u in zip(nodes[:-1], nodes[1:], controls):
        def f(t, y, u=u):
            r, v, m = y[:3], y[3:6], y[6]
            e_r = r / np.linalg.norm(r)
            h = np.cross(r, v)
            e_n = h / np.linalg.norm(h)
            e_t = np.cross(e_n, e_r)
            acc = thrust / m * (u[0] * e_r + u[1] * e_t + u[2] * e_n)
            grav = -mu * r / np.linalg.norm(r) ** 3 + cartesian_j2(r, mu, j2, radius)
            return np.concatenate([v, grav + acc, [-thrust * np.linalg.norm(u) / ve]])

        out.append(dop853(f, out[-1], a, b))
    return np.array(out)


def test_random_thrust_and_j2_agree_with_cartesian(measured):
    rng = np.random.default_rng(11)
    n = 10
    thrust, ve, m0 = 5.0, 17651.97, 1000.0  # N, m/s (Isp 1800 s), kg
    k = [MU, thrust, ve, J2, RE]
    el = np.array(cv.kepler_to_mee(24396e3, 0.7, np.radians(28.5), np.radians(40.0), np.radians(130.0), 0.3)[:5])
    x0 = np.array([*el, np.radians(170.0), m0])
    u = rng.normal(size=(n, 3))
    u *= (rng.uniform(0.2, 1.0, n) / np.linalg.norm(u, axis=1))[:, None]
    u[[2, 6]] = 0.0  # coast arcs
    nodes = np.linspace(0.0, 1.5 * 86400, n + 1)
    xs = fly_mee(x0, nodes, u, k)
    r0, v0 = cv.mee_to_cartesian(*x0[:6], MU)
    ys = cartesian_flight(np.concatenate([r0, v0, [m0]]), nodes, u, MU, thrust, ve, J2, RE)
    err = 0.0
    for x, y in zip(xs, ys):
        r, v = cv.mee_to_cartesian(*x[:6], MU)
        err = max(err, np.linalg.norm(r - y[:3]) / np.linalg.norm(y[:3]),
                  np.linalg.norm(v - y[3:6]) / np.linalg.norm(y[3:6]), abs(x[6] - y[6]) / y[6])
    # both effects must matter: the same flight without thrust, and without J2, lands elsewhere
    no_j2 = fly_mee(x0, nodes, u, [MU, thrust, ve, 0.0, 0.0])[-1]
    coast = fly_mee(x0, nodes, np.zeros_like(u), k)[-1]
    r_end = cv.mee_to_cartesian(*xs[-1][:6], MU)[0]
    for other, what in ((no_j2, "J2"), (coast, "thrust")):
        effect = np.linalg.norm(cv.mee_to_cartesian(*other[:6], MU)[0] - r_end) / np.linalg.norm(r_end)
        assert effect > 1e-4, f"the {what} effect is too weak to test anything: {effect:.1e}"
    assert xs[-1][6] < m0 - 1.0, "the mass must fall where the engine fires"
    msg = measured("mee (J2, coasts) vs Cartesian two-body + thrust + J2 + mass", err, 1e-9)
    assert err < 1e-9, msg


def test_zero_thrust_without_j2_is_kepler(measured):
    el = np.array(cv.kepler_to_mee(42164e3 * 0.8, 0.3, np.radians(10.0), np.radians(20.0), np.radians(30.0), 0.0)[:5])
    x0 = np.array([*el, 0.2, 800.0])
    T = 2.5 * 86400
    x1 = fly_mee(x0, [0.0, T], [[0.0, 0.0, 0.0]], [MU, 1.0, 20000.0, 0.0, 0.0])[-1]
    a, e, *_ = cv.mee_to_kepler(*x0[:6])
    lper = np.arctan2(el[2], el[1])

    def mean(nu):  # unwrapped mean anomaly of an unwrapped true anomaly
        k = np.floor((nu + np.pi) / (2 * np.pi))
        w = nu - 2 * np.pi * k
        E = 2 * np.arctan2(np.sqrt(1 - e) * np.sin(w / 2), np.sqrt(1 + e) * np.cos(w / 2))
        return E - e * np.sin(E) + 2 * np.pi * k

    dm = mean(x1[5] - lper) - mean(x0[5] - lper)
    err = max(float(np.max(np.abs(x1[:5] - x0[:5]) / np.maximum(np.abs(x0[:5]), 1.0))), abs(x1[6] - x0[6]),
              abs(dm - np.sqrt(MU / a**3) * T) / (np.sqrt(MU / a**3) * T))
    msg = measured("mee coast = Kepler (elements, mass, mean motion)", err, 1e-10)
    assert err < 1e-10, msg


def test_full_throttle_along_angles_is_mee_time(measured):
    rng = np.random.default_rng(3)
    n = 6
    m0, thrust, ve = 1500.0, 10.0, 19561.82
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.0, 1.0, n)])
    u = np.array([np.asarray(MEE_CONTROL_MAP.to_model(jnp.array([1.0, *a]))) for a in angles])
    x0 = np.array([11625e3, 0.75, 0.0, 0.0612, 0.0, np.pi])
    nodes = np.linspace(0.0, 86400.0, n + 1)
    xs = fly_mee(np.concatenate([x0, [m0]]), nodes, u, [MU, thrust, ve, 0.0, 0.0])
    mt = get_model("mee_time")
    f = jax.jit(mt.rhs)
    xt = [x0]
    for a, b, ang in zip(nodes[:-1], nodes[1:], angles):
        xt.append(dop853(lambda t, x, ang=ang: np.asarray(f(t, x, jnp.asarray(ang), jnp.asarray([MU, m0, thrust, ve]))),
                         xt[-1], a, b))
    xt = np.array(xt)
    err = max(float(np.max(np.abs(xs[:, :6] - xt) / np.maximum(np.abs(xt), 1.0))),
              float(np.max(np.abs(xs[:, 6] - (m0 - thrust / ve * nodes)))))
    msg = measured("mee at |u| = 1 vs mee_time (same angles)", err, 1e-10)
    assert err < 1e-10, msg


def test_direct_variables_give_the_model_rates_and_the_exact_mass_flow():
    k = jnp.asarray([MU, 2.0, 20000.0, J2, RE])
    x = jnp.asarray([2e7, 0.1, -0.2, 0.05, 0.02, 1.3, 900.0])
    v = jnp.asarray([0.6, 0.4, -0.3])
    u = MEE_CONTROL_MAP.to_model(v)
    assert abs(float(jnp.linalg.norm(u)) - 0.6) < 1e-15
    a = np.asarray(MEE.rhs(0.0, x, u, k))
    b = np.asarray(MEE_CONTROL_MAP.rhs(0.0, x, v, k))
    assert np.allclose(a, b, rtol=1e-14, atol=0.0)
    # at zero throttle the mass flow's derivative with respect to the throttle is -thrust / c
    d = jax.jacfwd(lambda vv: MEE_CONTROL_MAP.rhs(0.0, x, vv, k))(jnp.asarray([0.0, 0.4, -0.3]))
    assert abs(float(d[6, 0]) + 2.0 / 20000.0) < 1e-18
    # and the round trip u -> (throttle, theta, psi) -> u, coasts taking their neighbours' angles
    U = np.array([[0.1, 0.5, -0.2], [0.0, 0.0, 0.0], [-0.3, -0.6, 0.1]])
    V = MEE_CONTROL_MAP.from_model(U)
    back = np.array([np.asarray(MEE_CONTROL_MAP.to_model(jnp.asarray(r))) for r in V])
    assert np.allclose(back, U, atol=1e-15)
    assert V[1, 0] == 0.0 and np.isfinite(V).all()


def test_longitude_form_flies_the_same_trajectory(measured):
    """mee_l (true longitude independent, time a state) and mee: the same trajectory, with J2 and a
    coast, when the controls switch at the same points (the longitude nodes and their times)."""
    ml = get_model("mee_l")
    fl = jax.jit(ml.rhs)
    k = [MU, 2.0, 17651.97, J2, RE]
    kj = jnp.asarray(k)
    el = np.array(cv.kepler_to_mee(24396e3, 0.7, np.radians(28.5), 0.3, 0.5, 0.0)[:5])
    y0 = np.array([*el, 0.0, 1000.0])  # t = 0 at l = 1.0
    nodes_l = 1.0 + np.linspace(0.0, 4 * np.pi, 7)
    rng = np.random.default_rng(4)
    u = rng.normal(size=(6, 3))
    u *= (rng.uniform(0.3, 1.0, 6) / np.linalg.norm(u, axis=1))[:, None]
    u[3] = 0.0
    ys = [y0]
    for a, b, uu in zip(nodes_l[:-1], nodes_l[1:], u):
        uj = jnp.asarray(uu)
        ys.append(dop853(lambda l, y, uj=uj: np.asarray(fl(l, y, uj, kj)), ys[-1], a, b))
    ys = np.array(ys)
    times = ys[:, 5]
    xs = fly_mee(np.array([*el, 1.0, 1000.0]), times, u, k)
    err = max(float(np.max(np.abs(xs[:, :5] - ys[:, :5]) / np.maximum(np.abs(ys[:, :5]), 1.0))),
              float(np.max(np.abs(xs[:, 5] - nodes_l))), float(np.max(np.abs(xs[:, 6] - ys[:, 6]) / 1000.0)))
    msg = measured("mee_l vs mee (switches at the longitude nodes' times)", err, 1e-10)
    assert err < 1e-10, msg
