"""The generic Pontryagin machinery (indirect/pmp.py, indirect/shooting.py) on polar_power at
T = 1.741: costates by AD, the generic control law, transversality both ways, H constant, Newton
from a perturbed guess, a second solver, failures as statuses."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lowthrust import load_problem
from lowthrust.flight import target_residuals
from lowthrust.indirect.pmp import BoundaryProblem, costate_rhs, energy_law, hamiltonian
from lowthrust.indirect.shooting import newton_gd, scipy_solve
from lowthrust.models import POLAR_POWER

PROBLEM = "problems/power_T1.741.toml"
K = jnp.zeros(0)
X = jnp.array([0.1, 0.95, 1.2, 0.3])
LAM = jnp.array([1.5, 1.2, 2.5, 0.1])


def make_bp(problem, transversality="projection"):
    k = jnp.asarray(problem.k)
    return BoundaryProblem(model=problem.model, k=k, s0=problem.s0, x0=jnp.asarray(problem.x0),
                           control_law=energy_law(problem.model, k),
                           terminal=lambda s, x: target_residuals(problem, x, k), m=len(problem.targets),
                           end=problem.final.value, transversality=transversality)


@pytest.fixture(scope="module")
def solved():
    problem = load_problem(PROBLEM)
    bp = make_bp(problem)
    rj, res = bp.residual_and_jacobian(), bp.residual_function()
    out = newton_gd(rj, np.zeros(4), residual=res, tol=1e-12)
    return problem, bp, rj, res, out


def test_costates_by_ad_match_finite_differences():
    # lam' = -dH/dx from jax.grad against central differences of H itself (step 1e-6: the FD
    # truncation error is ~1e-12 * H''', round-off ~1e-10)
    H = hamiltonian(POLAR_POWER, K)
    u = jnp.array([0.3, -0.2])
    ad = costate_rhs(POLAR_POWER, K)(0.0, X, LAM, u)
    eye = np.eye(4)
    fd = [-(H(0.0, X + 1e-6 * e, LAM, u) - H(0.0, X - 1e-6 * e, LAM, u)) / 2e-6 for e in eye]
    np.testing.assert_allclose(ad, fd, atol=1e-8)


def test_costates_by_ad_match_the_hand_derivation():
    # polar_power by hand: lam_vr' = -(lam_r - lam_vphi v_phi/r), etc. (an independent transcription)
    vr, vp, r, _ = X
    lr_, lp_, lrr, lph = LAM
    u = jnp.array([0.3, -0.2])
    hand = jnp.array([
        -(lrr - lp_ * vp / r),
        -(2 * lr_ * vp / r - lp_ * vr / r + lph / r),
        -(lr_ * (-vp**2 / r**2 + 2 / r**3) + lp_ * vr * vp / r**2 - lph * vp / r**2),
        0.0,
    ])
    np.testing.assert_allclose(costate_rhs(POLAR_POWER, K)(0.0, X, LAM, u), hand, atol=1e-14)


def test_generic_energy_law_is_half_the_velocity_costates():
    u = energy_law(POLAR_POWER, K)(0.0, X, LAM, K)
    np.testing.assert_allclose(u, LAM[:2] / 2, atol=1e-15)


def test_cold_start_converges_and_H_is_constant(solved):
    problem, bp, rj, res, out = solved
    assert out.converged and out.residual_norm < 1e-12
    # the samples: H constant along the autonomous extremal (to the integration tolerance)
    nodes = jnp.linspace(0.0, problem.final.value, 41)
    samp, status = jax.jit(bp.sample)(jnp.asarray(out.z), nodes)
    assert int(status) == 0
    H = np.asarray(samp["H"])
    assert np.ptp(H) < 1e-10 * max(1.0, abs(H[0]))
    # transversality lam_phi(T) = 0 (phi is free)
    assert abs(float(samp["lam"][-1, 3])) < 1e-12


def test_newton_returns_from_a_perturbed_guess(solved):
    problem, bp, rj, res, out = solved
    z0 = out.z * (1 + 0.2 * np.array([1, -1, 1, 0])) + np.array([0, 0, 0, 0.05])
    again = newton_gd(rj, z0, residual=res, tol=1e-12)
    assert again.converged
    np.testing.assert_allclose(again.z, out.z, atol=1e-9)


def test_scipy_solver_agrees(solved):
    problem, bp, rj, res, out = solved
    other = scipy_solve(rj, out.z + 0.05, method="hybr")
    assert other.converged
    np.testing.assert_allclose(float(other.aux["objective"]), float(out.aux["objective"]), rtol=1e-11)


def test_multipliers_as_unknowns_give_the_same_extremal(solved):
    problem, bp, rj, res, out = solved
    bpm = make_bp(problem, "multipliers")
    assert bpm.layout.size == 4 + 3
    rjm = bpm.residual_and_jacobian()
    m = newton_gd(rjm, bpm.layout.pack(out.z[:4] * 1.05), tol=1e-12)
    assert m.converged
    np.testing.assert_allclose(m.z[:4], out.z, atol=1e-9)


def test_jacobian_by_ad_matches_finite_differences(solved):
    problem, bp, rj, res, out = solved
    z = out.z + 0.1
    r, J, _ = rj(z)
    eps = 1e-6  # residual accurate to ~1e-12 (adaptive, frozen-step derivative): FD error ~1e-6
    fd = np.stack([(np.asarray(res(z + eps * e)[0]) - np.asarray(res(z - eps * e)[0])) / (2 * eps)
                   for e in np.eye(4)], axis=1)
    np.testing.assert_allclose(J, fd, atol=1e-5 * np.max(np.abs(fd)))


def test_failure_is_a_status_not_an_exception(solved):
    problem, bp, rj, res, out = solved
    bad = newton_gd(rj, np.array([1e6, -1e6, 1e6, 0.0]), residual=res, tol=1e-12, max_iter=5)
    assert not bad.converged
    assert bad.status in ("integration_failed", "stalled", "max_iterations")
    assert bad.message


def test_chunked_forward_jacobian_equals_jacfwd(solved):
    # jacfwd_chunked pushes the tangents 4 at a time through a lax.map (so XLA compiles the
    # integrator's loops as single functions); it must be jacfwd itself: on a function of 11
    # variables (chunks 4 + 4 + 3, the last padded) with a pytree aux, and on the shooting residual
    from lowthrust._jax import jacfwd_chunked

    W = jnp.asarray(np.random.default_rng(3).normal(size=(5, 11)))

    def f(v):
        y = jnp.sin(W @ v) * jnp.exp(0.1 * v[:5])
        return y, {"y": y, "s": jnp.sum(v)}

    v = jnp.linspace(-1.0, 1.0, 11)
    J1, aux1 = jacfwd_chunked(f, chunk=4, has_aux=True)(v)
    J0, aux0 = jax.jacfwd(f, has_aux=True)(v)
    assert J1.shape == (5, 11)
    assert float(jnp.max(jnp.abs(J1 - J0))) <= 1e-15
    assert float(aux1["s"]) == float(aux0["s"])
    problem, bp, rj, res, out = solved
    z = jnp.asarray(out.z) + 0.01
    r, J, _ = rj(z)
    Jref = jax.jacfwd(lambda z: bp.residual_aux(z)[0])(z)
    assert float(jnp.max(jnp.abs(J - Jref))) <= 1e-12 * max(1.0, float(jnp.max(jnp.abs(Jref))))


def test_newton_patience_stops_at_a_noise_floor():
    """A linear residual with a deterministic 1e-9 jitter that differs between the Jacobian's program
    and the residual's (as an adaptive flight's does over many revolutions, where two compilations of
    one flight round differently): Newton gets to the jitter in a few iterations, then wanders in it,
    each line search finding some lower trial point. With ``patience`` it stops there as ``stalled``;
    without, it spends its whole budget; with a tolerance above the jitter it converges as usual."""
    from lowthrust.indirect.shooting import newton_gd

    A = np.array([[3.0, 1.0, 0.0], [1.0, 4.0, 1.0], [0.0, 1.0, 5.0]])
    b = np.array([1.0, -2.0, 0.5])

    def jittered(z, program):
        seed = int.from_bytes(np.asarray(z, float).tobytes()[:8], "little") ^ program
        return A @ z - b + 1e-9 * np.random.default_rng(seed).standard_normal(3)

    def residual(z):
        return jittered(z, 1), {}

    def rj(z):
        return jittered(z, 2), A, {}

    z0 = np.array([10.0, -7.0, 3.0])
    out = newton_gd(rj, z0, residual=residual, tol=1e-14, max_iter=40, patience=4)
    assert out.status == "stalled" and "not halved" in out.message, out.message
    assert out.residual_norm < 1e-8 and out.iterations < 12, (out.residual_norm, out.iterations)
    full = newton_gd(rj, z0, residual=residual, tol=1e-14, max_iter=40)
    assert full.status == "max_iterations" and full.iterations == 40, (full.status, full.iterations)
    easy = newton_gd(rj, z0, residual=residual, tol=1e-7, max_iter=40, patience=4)
    assert easy.converged and easy.iterations <= 3


def _bent(z):
    """A small nonlinear system with the root (1, 2, -1) and its exact Jacobian."""
    r = np.array([z[0] ** 2 + z[1] - 3.0, z[0] - z[1] ** 3 / 8.0 + z[2] + 1.0, np.sin(z[2] + 1.0) + 0.5 * z[0] - 0.5])
    J = np.array([[2 * z[0], 1.0, 0.0], [1.0, -3 * z[1] ** 2 / 8.0, 1.0], [0.5, 0.0, np.cos(z[2] + 1.0)]])
    return r, J


def test_newton_computes_no_jacobian_at_the_converged_point():
    """The line search's residual at the accepted point already says converged: no Jacobian there
    (the Jacobian is evaluated at the start and after each step that did not converge)."""
    calls = []

    def rj(z):
        calls.append(1)
        r, J = _bent(z)
        return r, J, {}

    out = newton_gd(rj, np.array([1.3, 1.6, -0.7]), residual=lambda z: (_bent(z)[0], {}), tol=1e-13)
    assert out.converged and np.allclose(out.z, [1.0, 2.0, -1.0], atol=1e-12)
    assert len(calls) == out.iterations, (len(calls), out.iterations)


def test_broyden_from_a_nearby_jacobian_converges_on_residuals_alone():
    """`shooting.broyden` (the fuel homotopy's corrector): from the Jacobian of a point 0.1 away, the
    secant iterations reach the root Newton reaches, superlinearly, evaluating residuals only; from
    a Jacobian that points the wrong way it stops as not converged at its best point (Newton's turn)."""
    from lowthrust.indirect.shooting import broyden

    root = np.array([1.0, 2.0, -1.0])
    z0 = root + np.array([0.05, -0.08, 0.06])
    J_near = _bent(root + np.array([0.1, 0.1, -0.1]))[1]
    out = broyden(lambda z: (_bent(z)[0], {}), z0, J_near, tol=1e-13, max_iter=20)
    assert out.converged and np.allclose(out.z, root, atol=1e-12), out.message
    assert out.iterations <= 10 and out.evaluations <= 2 * out.iterations + 1
    res = [h["residual"] for h in out.history]
    assert res[-1] < 1e-3 * res[-3]  # superlinear at the end: two iterations gain more than three digits
    bad = broyden(lambda z: (_bent(z)[0], {}), z0, -J_near, tol=1e-13, max_iter=20)
    assert not bad.converged and bad.residual_norm <= _bent(z0)[0].__abs__().max()
