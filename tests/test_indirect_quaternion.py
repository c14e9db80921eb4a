"""Paper 000 (quaternion orbit reorientation) by the maximum principle: `indirect/quaternion*.py`.

What is checked, and against what:
* the costate equations obtained by AD from H agree term by term with the printed (3.2), given the
  paper's partial solution chi = N3/2 (and differ when it does not hold: the comparison has teeth);
* the switching vector from AD is eq. (2.4) with the Nb of section 3; the control laws maximise H;
* chi - N3/2 = 0, N0 = 0 and the two invariants of (3.1) are preserved along an extremal flight;
* the generic transversality (null space of the terminal Jacobian) is the coasting direction;
* variant 1 at the paper's duration: shooting residual < 1e-10 from zero costates, J to 10 digits,
  the same J from the full 8-costate formulation, from RK8 fixed steps and from SciPy's root;
  H constant along the extremal; dJ/dT = -H(T) by central differences; the solution file is
  accepted by the shared verifier (targets 1e-7);
* (slow) variant 2 with both end signs, minimum time, J + w T, the free-duration scan's exit 1.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import shared_verifier
from lowthrust.indirect.options import read_options
from lowthrust.indirect.pmp import FixedIntegrator, costate_rhs, extremal_rhs, hamiltonian, saturated_energy_law
from lowthrust.indirect.quaternion import (
    Extremal,
    Params,
    Reorientation,
    embed_costates,
    energy_law,
    invariants,
    polish,
    reduce_costates,
    switching_vector,
    time_law,
)
from lowthrust.models import quat_mul
from lowthrust.models.quaternion import QUATERNION, eccentricity
from lowthrust.problem import ProblemError, load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
NB = 0.35
K = jnp.array([NB])
# Variant 1 at T = 0.652198 (problems/quaternion_variant1.toml): J of the energy extremal, measured
# with adaptive DOP853 (rtol = atol = 1e-12) in both gauges and with RK4/RK8 fixed steps, which agree
# to 5e-13; the tolerance 1e-11 is 20 times that spread.
J_VARIANT1 = 0.110026093075
J_TOL = 1e-11


def random_point(rng, kappa=0.0):
    """A state near the paper's orbit and paper-gauge costates (chi = N3/2 + kappa, N0 = 0)."""
    r = 1.2 + 0.6 * rng.random()
    c = 0.5 + 0.2 * rng.random()
    v1 = 0.3 * rng.standard_normal()
    phi = 2 * np.pi * rng.random()
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    x = jnp.array([r, v1, c, phi, *q])
    y = jnp.asarray(rng.standard_normal(6))
    lam = embed_costates(x[4:8], y).at[3].add(kappa)
    return x, lam


def printed_3_2(x, lam, p):
    """The right-hand sides of (3.2) as printed (dimensionless), with chi = N3/2 and N = conj(L) ∘ M.
    Returns (rho', s1', e', M') in the paper's names (rho, s1, e: costates of r, v1, c)."""
    r, v1, c, phi = x[0], x[1], x[2], x[3]
    rho, s1, e, chi = lam[0], lam[1], lam[2], lam[3]
    M = lam[4:8]
    N = quat_mul(x[4:8] * jnp.array([1, -1, -1, -1]), M)
    p1, p2, p3 = p
    w = N[1] * jnp.cos(phi) + N[2] * jnp.sin(phi)
    rho_dot = 3 * s1 * c**2 / r**4 - 2 * (s1 - chi * c) / r**3 - NB * e * p2 - NB / (2 * c) * p3 * w
    s1_dot = -rho
    e_dot = -2 * c * s1 / r**3 - chi / r**2 + NB / 2 * r * (p3 / c**2) * w
    ecc = eccentricity(r, v1, c)
    X = NB / ecc * (c * p1 * jnp.cos(phi) - (c + r / c) * p2 * jnp.sin(phi))
    omega = jnp.stack([0.0, NB * r / c * p3 * jnp.cos(phi), NB * r / c * p3 * jnp.sin(phi), -X])
    m_dot = 0.5 * quat_mul(M, omega)  # 2 M' = M ∘ Omega
    return rho_dot, s1_dot, e_dot, m_dot


def test_switching_vector_is_eq_2_4_with_nb():
    rng = np.random.default_rng(1)
    n_of = jax.jit(switching_vector(QUATERNION, K))
    for _ in range(5):
        x, lam = random_point(rng)
        n = n_of(0.0, x, lam)
        N = quat_mul(x[4:8] * jnp.array([1, -1, -1, -1]), lam[4:8])
        r, c, phi = x[0], x[2], x[3]
        printed = NB * jnp.array([lam[1], lam[2] * r, 0.5 * (N[1] * jnp.cos(phi) + N[2] * jnp.sin(phi)) * r / c])
        np.testing.assert_allclose(n, printed, rtol=1e-12, atol=1e-12)


def test_ad_costates_agree_with_printed_3_2_term_by_term():
    """Given chi = N3/2, -dH/dx by AD equals (3.2) component by component (to rounding)."""
    rng = np.random.default_rng(2)
    G = jax.jit(costate_rhs(QUATERNION, K))
    printed = jax.jit(printed_3_2)
    for _ in range(8):
        x, lam = random_point(rng)
        p = rng.standard_normal(3)
        p = jnp.asarray(p / max(1.0, np.linalg.norm(p)))
        ad = G(0.0, x, lam, p)
        rho_dot, s1_dot, e_dot, m_dot = printed(x, lam, p)
        scale = 1.0 + float(jnp.max(jnp.abs(ad)))
        for got, want in ((ad[0], rho_dot), (ad[1], s1_dot), (ad[2], e_dot)):
            assert abs(float(got - want)) <= 1e-12 * scale
        np.testing.assert_allclose(ad[4:8], m_dot, atol=1e-12 * scale)


def test_printed_3_2_needs_the_partial_solution():
    """Off the paper's gauge (chi = N3/2 + 0.3) AD and the printed (3.2) differ: the comparison above
    would catch a wrong chi."""
    rng = np.random.default_rng(3)
    G = costate_rhs(QUATERNION, K)
    x, lam = random_point(rng, kappa=0.3)
    p = jnp.array([0.3, -0.2, 0.4])
    ad = G(0.0, x, lam, p)
    rho_dot, _, e_dot, _ = printed_3_2(x, lam, p)
    assert abs(float(ad[0] - rho_dot)) + abs(float(ad[2] - e_dot)) > 1e-3


def test_control_laws_maximise_h():
    """The laws beat 200 random admissible controls (in the ball |p| <= 1) in H, at costate scales
    where the energy law is inside the ball and where it saturates; the energy law equals the generic
    `saturated_energy_law` (Newton step on dH/du = 0, then projection)."""
    rng = np.random.default_rng(4)
    Hq = jax.jit(jax.vmap(hamiltonian(QUATERNION, K), in_axes=(None, None, None, 0)))
    H_time = jax.jit(jax.vmap(hamiltonian(QUATERNION, K, running_cost=None), in_axes=(None, None, None, 0)))
    law, tlaw = jax.jit(energy_law(QUATERNION, K)), jax.jit(time_law(QUATERNION, K))
    generic = jax.jit(saturated_energy_law(QUATERNION, K))
    norms = []
    for scale in (0.1, 1.0, 10.0):  # unsaturated and saturated
        x, lam = random_point(rng)
        lam = scale * lam
        u = law(0.0, x, lam)
        np.testing.assert_allclose(u, generic(0.0, x, lam), rtol=1e-10, atol=1e-14)
        norms.append(float(jnp.linalg.norm(u)))
        assert norms[-1] <= 1 + 1e-12
        ut = tlaw(0.0, x, lam)
        assert abs(float(jnp.linalg.norm(ut)) - 1.0) < 1e-12
        v = rng.standard_normal((200, 3))
        v = jnp.asarray(v / np.linalg.norm(v, axis=1)[:, None] * rng.random((200, 1)) ** (1 / 3))
        assert float(Hq(0.0, x, lam, u[None])[0]) >= float(jnp.max(Hq(0.0, x, lam, v))) - 1e-12
        assert float(H_time(0.0, x, lam, ut[None])[0]) >= float(jnp.max(H_time(0.0, x, lam, v))) - 1e-12
    assert min(norms) < 0.99 and max(norms) > 1 - 1e-12  # both regimes were exercised


def test_gauge_and_invariants_are_preserved_along_an_extremal_flight():
    """From paper-gauge costates, chi - N3/2 = 0, N0 = Lambda·M = 0, |Lambda|^2 and the conic
    invariant psi = 0 are kept along the extremal flow (RK8, 400 steps over 0.65: truncation error
    far below 1e-10). The start is variant 1's with phi put exactly on the conic (the file's phi0 is
    off by 6e-9 from rounding, and psi' is proportional to psi, not zero, off the conic)."""
    prob = load_problem(PROBLEMS / "quaternion_variant1.toml")
    x0 = np.asarray(prob.x0, float).copy()
    r, v1, c = x0[:3]
    x0[3] = math.atan2(c * v1, c * c / r - 1.0)
    x0 = jnp.asarray(x0)
    assert abs(float(invariants(x0)[1])) < 1e-15
    y = jnp.array([-10.0, -3.0, 1.0, 1.4, 13.0, 22.0])  # near variant 1's extremal
    lam = embed_costates(x0[4:8], y)
    F = extremal_rhs(QUATERNION, K, energy_law(QUATERNION, K))
    integ = FixedIntegrator(steps=400, scheme="rk8")
    nodes = jnp.linspace(0.0, 0.65, 14)
    zs, status = jax.jit(lambda z: integ.nodes(F, z, nodes))(jnp.concatenate([x0, lam, jnp.zeros(1)]))
    assert int(status) == 0
    inv0 = invariants(x0)
    for z in np.asarray(zs):
        _, n0, kappa = reduce_costates(jnp.asarray(z[4:8]), jnp.asarray(z[8:16]))
        assert abs(float(kappa)) < 1e-10 and abs(float(n0)) < 1e-10
        np.testing.assert_allclose(invariants(jnp.asarray(z[:8])), inv0, atol=1e-12)
    # the flight is not trivial: the costates and the orientation moved
    assert np.max(np.abs(np.asarray(zs)[-1, 8:16] - np.asarray(zs)[0, 8:16])) > 0.1


def test_transversality_null_space_is_the_coasting_direction():
    """With the invariants among the terminal constraints, null(G) is spanned by f(x, p = 0), so the
    generic condition N^T lam = 0 is lam · f(x, 0) = 0 (REFERENCE.md item 5)."""
    prob = load_problem(PROBLEMS / "quaternion_variant2.toml")
    opts = read_options(prob)
    bvp = Reorientation(prob, opts, "energy")
    target = jnp.asarray(prob.targets["orientation"])
    bp = bvp.boundary_problem(target, 5.0, 0.0, "paper")
    x = jnp.asarray(prob.x0).at[4:8].set(target)  # a point of the end manifold
    G = jax.jacfwd(bp.terminal, argnums=1)(0.0, x)
    assert G.shape == (7, 8)
    sv = np.linalg.svd(np.asarray(G), compute_uv=False)
    assert sv[-1] > 1e-3  # full rank 7
    f0 = QUATERNION.rhs(0.0, x, jnp.zeros(3), K)
    assert float(jnp.max(jnp.abs(G @ f0))) < 1e-13 * float(jnp.linalg.norm(f0))
    # the full formulation (targets only): null(G) has dimension 3 and contains f0
    Gf = jax.jacfwd(bvp.boundary_problem(target, 5.0, 0.0, "full").terminal, argnums=1)(0.0, x)
    assert Gf.shape == (5, 8) and float(jnp.max(jnp.abs(Gf @ f0))) < 1e-13 * float(jnp.linalg.norm(f0))


# --------------------------------------------------------------------------------------------
# Dimensional data (paper 000 section 3)


def test_dimensional_file_reproduces_the_papers_scales():
    """R = 37 000 km, mu = 3.986e14 give the printed V, C, T to all their digits and Nb = 0.35 to
    its printed two digits; the elements give r, v1, c within 1e-4 of the printed ones (the paper
    started from Cartesian data; e = 0.8257 is rounded)."""
    prob = load_problem(PROBLEMS / "quaternion_variant1_dimensional.toml")
    sc, pub = prob.scales, prob.published
    for key in ("V", "C", "T"):
        assert abs(sc[key] / pub[key] - 1) < 1e-9, key
    assert abs(sc["Nb"] - 0.35) < 5e-6 and prob.constants["Nb"] == sc["Nb"]
    for key, i in (("r0", 0), ("v1_0", 1), ("c0", 2)):
        assert abs(prob.x0[i] - pub[key]) < 1e-4
    assert abs(prob.final.value - 0.652198) < 1e-7


def _dimensional(**over):
    d = {"mu": 3.986e14, "p_max": 0.101907, "distance_scale": 3.7e7, "semi_major_axis": 37936238.7597,
         "eccentricity": 0.8257, "true_anomaly": 2.954779, "euler313_deg": [220.0, 80.0, 85.0]}
    d.update(over)
    return {"schema": "lowthrust.problem/1", "name": "t", "model": "quaternion", "source": "test",
            "dimensional": {k: v for k, v in d.items() if v is not None},
            "target": {"c": "initial", "e": "initial", "orientation": [1.0, 0.0, 0.0, 0.0]},
            "objective": {"name": "energy"}, "final": {"value": 0.5}, "control": {"step": 0.01}}


def test_dimensional_euler_angles_and_errors():
    prob = parse_problem(_dimensional())
    assert abs(np.linalg.norm(prob.x0[4:8]) - 1) < 1e-12
    with pytest.raises(ProblemError, match="dimensional.euler313_deg: give one of orientation and euler313_deg"):
        parse_problem(_dimensional(orientation=[1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ProblemError, match="dimensional.eccentricity: expected 0 < e < 1"):
        parse_problem(_dimensional(eccentricity=1.2))
    with pytest.raises(ProblemError, match="dimensional.p_max: must be positive"):
        parse_problem(_dimensional(p_max=-1.0))
    bad = _dimensional()
    bad["constants"] = {"Nb": 0.35}
    with pytest.raises(ProblemError, match="constants: given twice"):
        parse_problem(bad)
    with pytest.raises(ProblemError, match="dimensional.massa: unknown key"):
        parse_problem(_dimensional(massa=1.0))


# --------------------------------------------------------------------------------------------
# Variant 1 at the paper's duration (one compiled BVP shared by the tests below)


@pytest.fixture(scope="module")
def variant1():
    prob = load_problem(PROBLEMS / "quaternion_variant1.toml")
    opts = read_options(prob, {"multistart": 0})
    bvp = Reorientation(prob, opts, "energy")
    params = Params(np.asarray(prob.targets["orientation"]), prob.final.value)
    res = bvp.newton(np.zeros(6), params)
    ext = polish(bvp, Extremal("energy", params, res, origin="zero costates"))
    return prob, opts, bvp, params, ext


def test_variant1_converges_from_zero_costates_to_J_in_10_digits(variant1):
    prob, opts, bvp, params, ext = variant1
    assert ext.paper.converged and ext.paper.iterations <= 15
    assert ext.full.converged and ext.full.residual_norm < 1e-10
    assert abs(ext.J - J_VARIANT1) < J_TOL
    # the paper gauge and the exact 8-costate formulation agree (the file's x0 is off the conic by 5e-9)
    assert abs(float(ext.paper.aux["objective"]) - ext.J) < J_TOL
    # the invariant rows left out of the Newton system really are zero
    assert np.max(np.abs(np.asarray(ext.paper.aux["invariants"]))) < 1e-11


def test_variant1_second_solver_agrees(variant1):
    """SciPy's root (hybr) on the same residual and AD Jacobian, from a 5% perturbed start, returns
    the same extremal."""
    from lowthrust.indirect.shooting import scipy_solve

    prob, opts, bvp, params, ext = variant1
    p = params.tree()
    z0 = np.asarray(ext.paper.z) * 1.05
    r = scipy_solve(lambda z: bvp.rj_paper(jnp.asarray(z), *p), z0, method="hybr")
    assert r.converged and np.max(np.abs(r.z - ext.paper.z)) < 1e-8


@pytest.mark.slow
def test_variant1_fixed_step_integrators_agree(variant1):
    """RK8 with 300 fixed steps gives J within J_TOL; RK4 (the paper's integrator) converges to the
    adaptive J as its step count grows (the RK4 table of the report)."""
    from lowthrust.indirect.quaternion_solve import rk4_rows

    prob, opts, bvp, params, ext = variant1
    fixed = Reorientation(prob, dict(opts, integrator="rk8", steps=300), "energy")
    rf = fixed.newton(ext.paper.z, params)
    assert rf.converged and abs(float(rf.aux["objective"]) - J_VARIANT1) < J_TOL
    rows, table = rk4_rows(prob, opts, bvp, ext, [250, 1000])
    assert all(t["status"] == "converged" for t in table)
    assert abs(table[0]["dJ"]) < 1e-10 and abs(table[1]["dJ"]) < 1e-11


def test_variant1_hamiltonian_constant_and_dJdT_is_minus_H(variant1):
    from lowthrust.indirect.quaternion import along
    from lowthrust.indirect.quaternion_solve import end_hamiltonian

    prob, opts, bvp, params, ext = variant1
    a = along(bvp, ext, np.linspace(0.0, params.end, 41))
    H = a["H"]
    assert np.max(H) - np.min(H) < 1e-9 * max(1.0, abs(H[0]))
    H_T = end_hamiltonian(bvp, ext)
    assert H_T > 0.1  # |p(T)|^2: the paper's t* is not stationary
    assert abs(H_T - float(np.sum(a["p"][-1] ** 2))) < 1e-9  # H(T) = |p(T)|^2 (unsaturated end)
    # dJ/dT by central differences on the fixed-T family; error O(delta^2 J''') ~ 1e-6 relative
    delta = 2e-3
    Js = []
    for T in (params.end - delta, params.end + delta):
        r = bvp.newton(ext.paper.z, Params(params.target, T))
        assert r.converged
        Js.append(float(r.aux["objective"]))
    dJdT = (Js[1] - Js[0]) / (2 * delta)
    assert abs(dJdT + H_T) < 1e-4 * H_T


def test_variant1_solution_file_passes_the_shared_verifier(variant1, tmp_path):
    from lowthrust.indirect.quaternion_solve import to_solution

    prob, opts, bvp, params, ext = variant1
    sol = to_solution(prob, bvp, ext, dict(opts, control_tolerance=1e-9), rank=1, count=1, wall=0.0)
    assert sol.control["kind"] == "samples" and len(sol.extra["costates0"]) == 8
    assert abs(sol.extra["chi_minus_N3_over_2_at_0"]) >= 0.0  # recorded (nonzero in the full gauge)
    path = sol.save(tmp_path / "v1.json")
    rep = shared_verifier().check(json.loads(path.read_text()), 1e-12)
    assert rep["max_target_residual"] < 1e-9 and abs(rep["objective_recomputed"] - J_VARIANT1) < 1e-9


# --------------------------------------------------------------------------------------------
# Slow: variant 2, free durations, the CLI


def _verify(path, tol="1e-7"):
    rep = shared_verifier().check(json.loads(path.read_text()), 1e-12)
    assert rep["objective_rel_diff"] <= 1e-6 and rep["max_target_residual"] <= float(tol), rep


@pytest.mark.slow
def test_variant2_extremals_for_both_end_signs(tmp_path):
    from lowthrust.indirect.quaternion import find_energy_extremals, target_sign
    from lowthrust.indirect.quaternion_solve import to_solution

    prob = load_problem(PROBLEMS / "quaternion_variant2.toml")
    opts = read_options(prob, {"multistart": 0})
    bvp = Reorientation(prob, opts, "energy")
    params = Params(np.asarray(prob.targets["orientation"]), prob.final.value)
    exts = find_energy_extremals(bvp, params, progress=lambda *a: None)
    signs = {target_sign(e.xf, params.target) for e in exts}
    assert signs == {1, -1}
    Js = [e.J for e in exts]
    assert Js == sorted(Js) and min(np.diff(Js)) > 1e-6
    for i, e in enumerate(exts):
        polish(bvp, e)
        assert e.full.converged and e.full.residual_norm < 1e-10
        sol = to_solution(prob, bvp, e, dict(opts, control_tolerance=1e-8), rank=i + 1, count=len(exts), wall=0.0)
        _verify(sol.save(tmp_path / f"v2_{i}.json"))


@pytest.mark.slow
def test_variant1_minimum_time_and_price_on_time(tmp_path):
    from lowthrust.indirect.quaternion_solve import solve_quaternion

    sol = solve_quaternion(load_problem(PROBLEMS / "quaternion_variant1_min_time.toml"), progress=None,
                           multistart=0, end_signs="plus")
    T = sol.extra["minimum_time"]
    assert sol.converged and 0.3 < T < 0.652198 and sol.extra["max_abs_pnorm_minus_1"] < 1e-12
    assert abs(sol.objective["value"] - T) < 1e-15  # J = T when |p| = 1 throughout
    _verify(sol.save(tmp_path / "t.json"))
    prob = load_problem(PROBLEMS / "quaternion_variant1_time_weight.toml")
    sw = solve_quaternion(prob, progress=None, multistart=0, end_signs="plus")
    assert sw.converged and T < sw.independent["end"]
    assert abs(sw.extra["hamiltonian_end"] - prob.time_weight) < 1e-9  # H(T) = w: T is stationary
    _verify(sw.save(tmp_path / "w.json"))


@pytest.mark.slow
def test_free_duration_scan_exits_1_with_the_finding(tmp_path):
    text = (PROBLEMS / "quaternion_variant1_free_duration.toml").read_text()
    text = text.replace("scan_points = 16", "scan_points = 4").replace("upper = 2.0", "upper = 1.0")
    assert "scan_points = 4" in text
    f = tmp_path / "free.toml"
    f.write_text(text)
    out = subprocess.run([sys.executable, "-m", "lowthrust.cli", "solve", str(f), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert out.returncode == 1, out.stdout[-2000:] + out.stderr[-2000:]
    assert "no stationary duration" in out.stdout
    sol = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert sol["status"] == "no_stationary_duration"
    scan = sol["extra"]["duration_scan"][0]
    assert all(h > 0 for h in scan["H"]) and all(np.diff(scan["J"]) < 0)
    assert scan["max_rel_err_dJdT_plus_H"] < 1e-3  # central differences of step 1e-3: O(1e-6) expected
    _verify(tmp_path / "o" / "solution.json")
    assert math.isfinite(sol["objective"]["value"])
