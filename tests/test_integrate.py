"""Integrators: the tableaus' invariants, the measured convergence order of fixed-step RK4 and RK8,
segment-by-segment flight against SciPy's adaptive DOP853, and derivatives of the flown map."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lowthrust.integrate import (
    RK4,
    RK8,
    TABLEAUS,
    IntegrationError,
    Tableau,
    dense_segments,
    fly_reference,
    fly_segments,
    integrate_fixed,
)
from lowthrust.models import get_model

# ---------------------------------------------------------------- tableaus


@pytest.mark.parametrize("tab", [RK4, RK8], ids=lambda t: t.name)
def test_tableau_order_conditions(tab):
    """Order conditions of a subset of rooted trees, up to the declared order: the bushy trees
    sum b c^(q-1) = 1/q, the trees sum b A c^(q-1) = 1/(q (q+1)), sum b A A c^(q-1) =
    1/(q (q+1) (q+2)) and the tall trees sum b A^m 1 = 1/(m+1)!. The coefficients are data in
    float64 (RK8's are rationals with large numerators), so the conditions hold to ~1e-14."""
    a, b, c, p = tab.a, tab.b, tab.c, tab.order
    assert tab.stages == len(b) and np.all(np.triu(a) == 0)
    tol = 1e-13
    for q in range(1, p + 1):
        assert abs(b @ c ** (q - 1) - 1 / q) < tol, ("bushy", q)
    for q in range(1, p):
        assert abs(b @ (a @ c ** (q - 1)) - 1 / (q * (q + 1))) < tol, ("b A c^q", q)
    for q in range(1, p - 1):
        assert abs(b @ (a @ (a @ c ** (q - 1))) - 1 / (q * (q + 1) * (q + 2))) < tol, ("b A A c^q", q)
    v = np.ones(tab.stages)
    for m in range(p):
        assert abs(b @ v - 1 / math.factorial(m + 1)) < tol, ("tall", m)
        v = a @ v
    # and not of higher order: the next bushy condition fails clearly
    assert abs(b @ c**p - 1 / (p + 1)) > 1e-6


def test_tableau_registry_and_stage_counts():
    assert TABLEAUS == {"rk4": RK4, "rk8": RK8}
    assert (RK4.stages, RK4.order, RK8.stages, RK8.order) == (4, 4, 12, 8)


@pytest.mark.parametrize("bad, message", [
    (dict(a=np.zeros((2, 2)), b=np.array([0.5, 0.5]), c=np.zeros(3)), "shapes"),
    (dict(a=np.array([[0.0, 1.0], [0.0, 0.0]]), b=np.array([0.5, 0.5]), c=np.array([1.0, 0.0])), "not explicit"),
    (dict(a=np.array([[0.0, 0.0], [1.0, 0.0]]), b=np.array([0.5, 0.6]), c=np.array([0.0, 1.0])), "weights sum"),
    (dict(a=np.array([[0.0, 0.0], [1.0, 0.0]]), b=np.array([0.5, 0.5]), c=np.array([0.0, 0.9])), "row sums"),
])
def test_tableau_rejects_inconsistent_data(bad, message):
    with pytest.raises(ValueError, match=message):
        Tableau(name="bad", order=2, **bad)


# ---------------------------------------------------------------- convergence order

def _rotor(s, y):
    """Nonlinear, non-autonomous, with an exact solution: y1 = 1/(1+s^2) and (y2, y3) the unit
    vector at the angle atan(s), turned at the rate y1."""
    return jnp.stack([-2 * s * y[0] ** 2, y[0] * y[2], -y[0] * y[1]])


def _rotor_exact(s):
    return np.array([1 / (1 + s * s), s / np.sqrt(1 + s * s), 1 / np.sqrt(1 + s * s)])


def _kepler(s, y):
    r = jnp.sqrt(y[0] ** 2 + y[1] ** 2)
    return jnp.stack([y[2], y[3], -y[0] / r**3, -y[1] / r**3])


_E = 0.1
_KEPLER_Y0 = np.array([1 - _E, 0.0, 0.0, math.sqrt((1 + _E) / (1 - _E))])  # pericentre, a = 1, period 2 pi

# Step counts chosen so that the error stays between ~1e-5 and ~1e-11: in the asymptotic range
# and clear of rounding (1e-15). Fitted slopes are 4.08/7.96 (rotor) and 4.21/7.81 (Kepler).
CONVERGENCE = [
    ("rotor", RK4, [20, 28, 40, 56, 80]),
    ("rotor", RK8, [6, 8, 10, 12, 16]),
    ("kepler", RK4, [80, 112, 160, 224, 320]),
    ("kepler", RK8, [24, 30, 36, 45, 54]),
]


@pytest.mark.parametrize("problem, tab, steps", CONVERGENCE, ids=[f"{p}-{t.name}" for p, t, _ in CONVERGENCE])
def test_measured_convergence_order(problem, tab, steps, measured):
    if problem == "rotor":
        f, y0, span, exact = _rotor, np.array([1.0, 0.0, 1.0]), 3.0, _rotor_exact(3.0)
    else:
        f, y0, span, exact = _kepler, _KEPLER_Y0, 2 * math.pi, _KEPLER_Y0  # one period: back to the start
    run = jax.jit(lambda y, n: integrate_fixed(f, y, 0.0, span, n, tab))
    errs = np.array([np.max(np.abs(np.asarray(run(jnp.asarray(y0), n)) - exact)) for n in steps])
    slope = np.polyfit(np.log(span / np.array(steps)), np.log(errs), 1)[0]
    msg = measured(f"{tab.name} order on {problem}: |slope - {tab.order}|", abs(slope - tab.order), 0.5)
    assert abs(slope - tab.order) <= 0.5, f"{msg}; slope {slope:.3f}, errors {errs}"
    assert np.all(np.diff(errs) < 0)


# ---------------------------------------------------------------- segment flight vs DOP853

def _power_case(n=12, seed=3):
    model = get_model("polar_power")
    rng = np.random.default_rng(seed)
    controls = rng.uniform(-0.3, 0.3, (n, 2))
    nodes = np.linspace(0.0, 3.0, n + 1)
    y0 = np.array([0.0, 1.0, 1.0, 0.0, 0.0])  # paper 001's start, with the energy integral appended
    return (lambda s, y, u: model.augmented_rhs(s, y, u, jnp.zeros(0))), y0, nodes, controls


def _geo_case(n=6, seed=4):
    model = get_model("mee_time")
    rng = np.random.default_rng(seed)
    k = jnp.array([3.98600470e14, 1500.0, 10.0, 19561.82])
    controls = np.column_stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-0.8, 0.8, n)])
    nodes = np.linspace(0.0, 86400.0, n + 1)
    y0 = np.array([11625e3, 0.75, 0.0, 0.0612, 0.0, np.pi])
    return (lambda s, y, u: model.rhs(s, y, u, k)), y0, nodes, controls


@pytest.mark.parametrize("case, substeps, tol", [
    # RK8 with h = 0.0625 on a smooth heliocentric arc: local error ~h^9 ~ 1e-11, global ~1e-12
    ("polar_power", 4, 1e-11),
    # 4 h segments of a 12 h, e = 0.75 orbit with 400 RK8 steps each: perigee passes limit it to ~1e-11
    ("mee_time", 400, 1e-10),
])
def test_fly_segments_agrees_with_dop853(case, substeps, tol, measured):
    f, y0, nodes, controls = _power_case() if case == "polar_power" else _geo_case()
    ours = np.asarray(jax.jit(lambda y, nd, u: fly_segments(f, y, nd, u, substeps, RK8))(
        jnp.asarray(y0), jnp.asarray(nodes), jnp.asarray(controls)))
    ref = fly_reference(f, y0, nodes, controls, rtol=1e-13)
    assert ours.shape == ref.shape == (len(nodes), len(y0))
    err = float(np.max(np.abs(ours - ref) / np.maximum(np.abs(ref), 1.0)))
    msg = measured(f"fly_segments (RK8) vs fly_reference (DOP853), {case}", err, tol)
    assert err < tol, msg
    # the switches matter: flying the mean control instead moves the end far beyond the tolerance
    mean = np.tile(controls.mean(axis=0), (len(controls), 1))
    assert np.max(np.abs(fly_reference(f, y0, nodes, mean, rtol=1e-10)[-1] - ref[-1]) /
                  np.maximum(np.abs(ref[-1]), 1.0)) > 1e3 * tol


def test_fly_segments_never_steps_across_a_switch():
    """Flying all segments at once equals chaining one segment at a time (bit for bit up to
    rounding), and the RK4 error with a discontinuous control is still 4th order: a step
    across a switch would make it first order."""
    f, y0, nodes, controls = _power_case(n=6)
    run = jax.jit(lambda nd, u, n: fly_segments(f, jnp.asarray(y0), nd, u, n, RK4))
    states = np.asarray(run(jnp.asarray(nodes), jnp.asarray(controls), 8))
    one = jax.jit(lambda y, a, b, u: integrate_fixed(lambda s, yy: f(s, yy, u), y, a, b, 8, RK4))
    y = jnp.asarray(y0)
    for i in range(len(controls)):
        y = one(y, nodes[i], nodes[i + 1], jnp.asarray(controls[i]))
        assert np.allclose(np.asarray(y), states[i + 1], rtol=1e-14, atol=1e-15)
    ref = fly_reference(f, y0, nodes, controls, rtol=1e-13)[-1]
    e1 = np.max(np.abs(np.asarray(run(jnp.asarray(nodes), jnp.asarray(controls), 4))[-1] - ref))
    e2 = np.max(np.abs(np.asarray(run(jnp.asarray(nodes), jnp.asarray(controls), 8))[-1] - ref))
    assert e1 / e2 > 10, f"halving the step gained only {e1 / e2:.1f} (4th order: ~16)"


def test_dense_segments_matches_fly_segments():
    f, y0, nodes, controls = _power_case(n=5)
    args = (f, jnp.asarray(y0), jnp.asarray(nodes), jnp.asarray(controls), 3, RK8)
    states, dense = np.asarray(fly_segments(*args)), np.asarray(dense_segments(*args))
    assert dense.shape == (5, 4, 5)
    assert np.allclose(dense[:, 0], states[:-1], rtol=1e-15, atol=0)
    assert np.allclose(dense[:, -1], states[1:], rtol=1e-15, atol=0)


def test_jax_derivative_of_the_flown_map(measured):
    """d(final state)/d(controls) by JAX through fly_segments equals central differences of the
    same discrete map (what the direct method relies on). The map is smooth in the controls;
    a step of 1e-6 gives truncation ~1e-12 and rounding ~1e-10 relative to the largest entry."""
    f, y0, nodes, controls = _power_case(n=6)

    def final(u):
        return fly_segments(f, jnp.asarray(y0), jnp.asarray(nodes), u, 4, RK8)[-1]

    jac = np.asarray(jax.jit(jax.jacfwd(final))(jnp.asarray(controls)))  # (5, 6, 2)
    fin = jax.jit(final)
    fd = np.zeros_like(jac)
    for i in range(controls.shape[0]):
        for j in range(controls.shape[1]):
            d = np.zeros_like(controls)
            d[i, j] = 1e-6
            up, down = np.asarray(fin(jnp.asarray(controls + d))), np.asarray(fin(jnp.asarray(controls - d)))
            fd[:, i, j] = (up - down) / 2e-6
    err = float(np.max(np.abs(jac - fd)) / np.max(np.abs(jac)))
    msg = measured("JAX d(final)/d(controls) of fly_segments vs central differences", err, 1e-7)
    assert err < 1e-7, msg


def test_fly_reference_reports_failure():
    """A solution that blows up (y' = y^2, y(0) = 1, singular at s = 1) is an IntegrationError."""
    with pytest.raises(IntegrationError, match=r"DOP853 failed on \[0\.0, 2\.0\]"):
        fly_reference(lambda s, y, u: y**2 * u[0], np.array([1.0]), np.array([0.0, 2.0]), np.array([[1.0]]))


def test_fly_reference_dense_pieces():
    f, y0, nodes, controls = _power_case(n=3)
    states, pieces = fly_reference(f, y0, nodes, controls, rtol=1e-10, dense=True)
    assert len(pieces) == 3
    for (s, ys), a, b, x0, x1 in zip(pieces, nodes[:-1], nodes[1:], states[:-1], states[1:]):
        assert s[0] == a and s[-1] == b
        assert np.array_equal(ys[0], x0) and np.array_equal(ys[-1], x1)
