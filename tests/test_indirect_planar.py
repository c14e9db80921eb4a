"""Paper 001 problems 1 and 2 by the indirect method, from cold starts, checked independently.

References: REFERENCE.md (shared) for what the true optima must look like; paper 001 Tables 1-4
for the published numbers (0.538 / 0.540 at T = 1.741; phi = 6.660 at T = 9.138; 405.496 days).
"""

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import lowthrust
from conftest import shared_verifier
from lowthrust import ProblemError, load_problem
from lowthrust.indirect import planar
from lowthrust.indirect.options import read_options
from lowthrust.indirect.shooting import newton_gd
from lowthrust.models import SOLAR_SAIL

QUIET = dict(progress=lambda *a: None)


def _verifier():
    return shared_verifier()


def verify_file(sol, tmp_path, name):
    """The shared verifier (own equations, SciPy DOP853, cubic spline of the samples) on the file
    written; returns (ok at targets 1e-8 and objective 1e-9, report)."""
    path = sol.save(tmp_path / f"{name}.json")
    rep = _verifier().check(json.loads(path.read_text()), 1e-12)
    ok = rep["max_target_residual"] <= 1e-8 and rep["objective_rel_diff"] <= 1e-9
    return ok, rep


@pytest.fixture(scope="module")
def power_short():
    return lowthrust.solve(load_problem("problems/power_T1.741.toml"), "indirect", **QUIET)


@pytest.fixture(scope="module")
def sail():
    return lowthrust.solve(load_problem("problems/sail.toml"), "indirect", **QUIET)


def test_power_T1741_cold_start(power_short, tmp_path):
    sol = power_short
    assert sol.converged and sol.extra["shooting_residual_norm"] < 1e-10
    J = sol.objective["value"]
    # REFERENCE.md: the true optimum at T = 1.741 is slightly above the literature's 0.538; the
    # paper's own direct result 0.540 (Table 2) must not beat it (a direct method's J is above the
    # true optimum only by its discretisation error)
    assert 0.538 < J < 0.5404
    assert abs(J - 0.5403456490) < 1e-9  # this extremal, computed to 1e-12 residual
    assert abs(sol.free_parameters["final_phi"] - 1.311) < 1e-3  # Table 2's 1.311 (3 digits)
    ok, rep = verify_file(sol, tmp_path, "power1741")
    assert ok, rep
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9


def test_power_T9138_cold_start_and_two_integrators(tmp_path):
    problem = load_problem("problems/power_T9.138.toml")
    sol = lowthrust.solve(problem, "indirect", **QUIET)
    assert sol.converged and sol.extra["shooting_residual_norm"] < 1e-10
    J, phi = sol.objective["value"], sol.free_parameters["final_phi"]
    assert abs(J - 0.004) < 0.0005  # Tables 1-2 print 0.004
    # REFERENCE.md: the optimal final angle is close to the paper's 6.660, not the table's 6.987
    assert abs(phi - 6.66) < 0.05 and abs(phi - 6.987) > 0.3
    ok, rep = verify_file(sol, tmp_path, "power9138")
    assert ok, rep
    # a second integrator: fixed-step RK8 with 4000 steps over T (h = 2.3e-3, error ~h^8 ~ 1e-21
    # times the derivatives: far below 1e-9) solves the same BVP from the adaptive solution
    opts = read_options(problem, {"integrator": "rk8", "steps": 4000})
    bp = planar.boundary_problem(problem, opts)
    out = newton_gd(bp.residual_and_jacobian(), np.asarray(sol.extra["shooting_unknowns"]), tol=1e-12)
    assert out.converged
    assert abs(float(out.aux["objective"]) - J) < 1e-9


def test_dJ_dT_equals_minus_H(power_short):
    # sensitivity of the optimal energy to the fixed duration: dJ/dT = -H(T) (H of the max form,
    # constant along this autonomous extremal); central difference of two solves at T +- 1e-4
    # (O(1e-8) truncation, J to 1e-12). The BVP is built inside the trace, so T is an argument.
    problem = load_problem("problems/power_T1.741.toml")
    opts = read_options(problem)
    bp0 = planar.boundary_problem(problem, opts)

    def fun(z, end):
        r, aux = dataclasses.replace(bp0, end=end).residual_aux(z)
        return r, (r, aux)

    jac = jax.jit(jax.jacfwd(fun, has_aux=True))
    Js = []
    for dT in (-1e-4, 1e-4):
        end = problem.final.value + dT

        def rj(z, end=end):
            J, (r, aux) = jac(z, end)
            return r, J, aux

        out = newton_gd(rj, np.asarray(power_short.extra["costates0"]), tol=1e-12)
        assert out.converged
        Js.append(float(out.aux["objective"]))
    dJdT = (Js[1] - Js[0]) / 2e-4
    H = power_short.trajectory["hamiltonian"]
    assert abs(dJdT + H[-1]) < 1e-6 * max(1.0, abs(H[-1]))


def test_sail_law_maximises_H():
    # the closed form against brute force on the model's own H over |theta| <= pi/2
    rng = np.random.default_rng(1)
    k = jnp.array([0.16892])
    x = jnp.array([0.05, 0.9, 1.2, 1.0])
    H = jax.jit(jax.vmap(lambda th, lam: jnp.dot(lam, SOLAR_SAIL.rhs(0.0, x, jnp.reshape(th, (1,)), k)),
                         in_axes=(0, None)))
    grid = jnp.linspace(-np.pi / 2, np.pi / 2, 314160 + 1)  # spacing 1e-5
    for _ in range(20):
        lam = jnp.asarray(rng.standard_normal(4))
        th = float(planar.sail_law(0.0, x, lam, k)[0])
        best = float(grid[int(jnp.argmax(H(grid, lam)))])
        assert abs(th - best) < 2e-5


def test_sail_minimum_time_cold_start(sail, tmp_path):
    sol = sail
    assert sol.converged and sol.extra["shooting_residual_norm"] < 1e-10
    days = sol.objective["value"] * sol.problem["published"]["objective_scale"]
    # REFERENCE.md: the true minimum lies a little below the paper's 405.496 d (Table 4), and above
    # the rounded 405 d of Zhukov & Lebedev
    assert 405.0 < days < 405.496
    assert abs(sol.free_parameters["final_phi"] - 4.3275) < 0.01  # Table 4's angular range
    assert sol.extra["lam0"] < 0  # a normal extremal
    H = np.asarray(sol.trajectory["hamiltonian"])
    assert np.ptp(H) < 1e-10 and abs(H[-1] - 1.0) < 1e-10  # H = -lam0 = 1 (normalised), constant
    ok, rep = verify_file(sol, tmp_path, "sail")
    assert ok, rep


def test_kims_407_62_days_is_mars_at_1_524_au(sail, tmp_path):
    """REFERENCE.md: Kim's 407.62 d (Table 3) is the optimum with Mars' orbit at r1 = 1.524 AU, not
    1.52. The exact minimum time of ``problems/sail_r1.524.toml`` (the same problem, r1 = 1.524 and
    its circular speed) equals the published value to its two decimals (407.619 d measured), and
    the 1.52 AU optimum is more than two days shorter, so the two numbers are not one problem's."""
    problem = load_problem("problems/sail_r1.524.toml")
    assert problem.targets["r"] == 1.524 and abs(problem.targets["v_phi"] - 1.524 ** -0.5) < 1e-15
    sol = lowthrust.solve(problem, **QUIET)
    assert sol.converged and sol.method == "indirect"
    scale = float(problem.published["objective_scale"])
    days = sol.objective["value"] * scale
    assert abs(days - float(problem.published["objective"])) < 0.005
    assert days - sail.objective["value"] * scale > 2.0  # 407.62 against 405.4 d
    ok, rep = verify_file(sol, tmp_path, "sail_r1.524")
    assert ok, rep


def test_unknown_option_is_named(tmp_path):
    text = Path("problems/power_T1.741.toml").read_text() + "\n[solver.indirect]\ntolerence = 1e-12\n"
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ProblemError, match=r"solver\.indirect\.tolerence: unknown option \(did you mean 'tolerance'"):
        read_options(load_problem(p))
