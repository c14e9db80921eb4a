"""The adaptive DOP853 in JAX: accuracy, agreement with SciPy's DOP853, forward-mode derivatives,
failure statuses."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import lowthrust  # noqa: F401  (float64)
from lowthrust.integrate import integrate_adaptive, integrate_adaptive_info, integrate_adaptive_nodes


def kepler(s, y):
    r = jnp.sqrt(y[0] ** 2 + y[1] ** 2)
    return jnp.concatenate([y[2:], -y[:2] / r**3])


Y0 = jnp.array([1.0, 0.0, 0.0, 1.2])  # e = 0.44, a = 1/(2 - 1.44) = 1.7857
PERIOD = 2 * np.pi * (1 / (2 - 1.44)) ** 1.5


@pytest.fixture(scope="module")
def kepler_flight():
    return jax.jit(lambda y0, s1: integrate_adaptive_info(kepler, y0, 0.0, s1, 1e-12, 1e-12))


def test_same_steps_and_answer_as_scipy(kepler_flight):
    # the same algorithm (tableau, error norm, step rule, initial step): identical step counts and
    # answers equal to rounding (1e-12 absolute after ~90 steps of accumulated round-off)
    y, info = kepler_flight(Y0, 20.0)
    ref = solve_ivp(lambda s, y: np.asarray(kepler(s, y)), (0, 20.0), np.asarray(Y0), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert int(info.status) == 0
    assert int(info.steps) == ref.t.size - 1
    np.testing.assert_allclose(y, ref.y[:, -1], rtol=0, atol=1e-12)


def test_returns_after_one_period(kepler_flight):
    # exact solution: after one period the state returns; rtol 1e-12 over 3 orbits' worth of steps
    y, info = kepler_flight(Y0, PERIOD)
    np.testing.assert_allclose(y, Y0, atol=1e-10)


def test_forward_mode_jacobian_matches_matrix_exponential():
    # linear ODE y' = A y: d y(s1) / d y0 = expm(A s1), d y(s1)/d s1 = A y(s1) exactly; the
    # derivative of the flown map (steps frozen) agrees with them to the integration tolerance
    A = jnp.array([[0.0, 1.0, 0.0], [-2.0, -0.1, 0.5], [0.3, 0.0, -0.4]])

    def flight(y0, s1):
        return integrate_adaptive(lambda s, y: A @ y, y0, 0.0, s1, 1e-12, 1e-12)

    y0 = jnp.array([1.0, -0.5, 2.0])
    Jy, Js = jax.jit(jax.jacfwd(flight, argnums=(0, 1)))(y0, 3.0)
    E = scipy.linalg.expm(np.asarray(A) * 3.0)
    np.testing.assert_allclose(Jy, E, atol=1e-10)
    np.testing.assert_allclose(Js, np.asarray(A) @ (E @ np.asarray(y0)), atol=1e-10)


def test_nodes_equal_single_flight(kepler_flight):
    nodes = jnp.linspace(0.0, 20.0, 7)
    ys, info = jax.jit(lambda y0: integrate_adaptive_nodes(kepler, y0, nodes))(Y0)
    assert int(info.status) == 0 and ys.shape == (7, 4)
    np.testing.assert_allclose(ys[0], Y0)
    # both at rtol 1e-12 with different step sequences: agree to the integration error
    np.testing.assert_allclose(ys[-1], kepler_flight(Y0, 20.0)[0], atol=1e-10)


def test_failures_are_statuses():
    # y' = y^2, y(0) = 1 blows up at s = 1: the step size underflows -> status 2, no exception
    y, info = integrate_adaptive_info(lambda s, y: y**2, jnp.array([1.0]), 0.0, 2.0)
    assert int(info.status) == 2 and float(info.s) < 1.0 + 1e-9 and np.all(np.isfinite(y))
    # a step budget too small -> status 1, stopped before the end
    y, info = integrate_adaptive_info(kepler, Y0, 0.0, 20.0, max_steps=10)
    assert int(info.status) == 1 and float(info.s) < 20.0


def test_backward_integration(kepler_flight):
    y1 = kepler_flight(Y0, 5.0)[0]
    y0, info = integrate_adaptive_info(kepler, y1, 5.0, 0.0)
    assert int(info.status) == 0
    np.testing.assert_allclose(y0, Y0, atol=1e-10)
