"""Minimum-time MEE transfers by the maximum principle (paper 001 problem 3) and the continuation
machinery. The 60 N transfer (problems/geo_60N.toml: geo_3N_14deg.toml with 60 N) is the quick
case; the 3 N chain is a slow reproduction."""

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import lowthrust
from conftest import shared_verifier
from lowthrust import load_problem
from lowthrust.indirect import mee
from lowthrust.indirect.continuation import pseudo_arclength
from lowthrust.indirect.options import read_options
from lowthrust.indirect.output import build_solution

QUIET = dict(progress=lambda *a: None)
# the 60 N extremal found by lowthrust's own cold start (Newton homotopy from signed random
# costates, seed 0): (lam(6), l_f, lam0) in the scaled longitude form; used as a warm start here
Z60 = np.array([-0.57089158, -0.75976974, -0.27201497, -0.07900713, 0.02870431, -0.12559671, 9.71413962,
                -0.13194088])
T60_HOURS = 14.800364469  # its final time (both forms agree to 1e-12 relative)


def _verifier():
    return shared_verifier()


@pytest.fixture(scope="module")
def transfer60():
    problem = load_problem("problems/geo_60N.toml")
    opts = read_options(problem)
    tr = mee.MeeTransfer(problem, opts)
    r = tr.shoot(Z60, tr.p())
    return problem, opts, tr, r


@pytest.mark.parametrize("form", ["mee_longitude", "mee_time"])
def test_direction_law_maximises_H(form, transfer60):
    # the closed form (primer vector; linear-fractional in the longitude form) against brute force
    # over a 0.5 deg grid of (theta, psi) on the model's own H; the law must be at least as good
    problem, opts, tr, _ = transfer60
    if form == "mee_time":
        tr = mee.MeeTransfer(mee.time_problem(problem, 50000.0), opts)
    rng = np.random.default_rng(2)
    th, ps = np.meshgrid(np.linspace(-np.pi, np.pi, 721), np.linspace(-np.pi / 2, np.pi / 2, 361))
    U = jnp.asarray(np.stack([th.ravel(), ps.ravel()], 1))
    H = jax.jit(jax.vmap(lambda u, x, lam, s: jnp.dot(lam, tr.smodel.rhs(s, x, u, tr.k)),
                         in_axes=(0, None, None, None)))
    x = tr.x0
    for _ in range(6):
        lam = jnp.asarray(rng.standard_normal(6))
        s = float(rng.uniform(0, 6))
        u = tr.law(s, x, lam, tr.k)
        h_law = float(jnp.dot(lam, tr.smodel.rhs(s, x, u, tr.k)))
        h_grid = float(jnp.max(H(U, x, lam, s)))
        assert h_law >= h_grid - 1e-12 * max(1.0, abs(h_grid))
        assert h_law - h_grid < 1e-4 * max(1.0, abs(h_grid))  # and not more than the grid's resolution


def test_60N_extremal(transfer60):
    problem, opts, tr, r = transfer60
    assert r.converged and r.residual_norm < 1e-12
    assert abs(tr.hours(r.aux) - T60_HOURS) < 1e-6
    assert float(r.z[7]) < 0  # normal extremal
    assert abs(float(r.aux["H_f"])) < 1e-12  # the free end: H(l_f) = 0
    # Newton from a perturbed guess returns to it
    again = tr.shoot(Z60 * (1 + 0.02 * np.sin(np.arange(8))), tr.p())
    assert again.converged
    np.testing.assert_allclose(again.z, r.z, atol=1e-8)


def test_60N_solution_file_verified_and_time_form_agrees(transfer60, tmp_path):
    problem, opts, tr, r = transfer60
    bp = tr.bp(tr.p(), True)
    sol = build_solution(problem, bp, r, state_scale=tr.D, s_scale=tr.S, angle_controls=(0,))
    assert sol.converged
    path = sol.save(tmp_path / "geo60.json")
    rep = _verifier().check(json.loads(path.read_text()), 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, rep
    # the same transfer with time as the independent variable (mee_time), from the converted
    # costates: the two final times agree to 1e-9 relative (both shot to 1e-12)
    other = mee._other_form(problem, problem, tr, r, sol, opts, lambda *a: None)
    assert other is not None and other.converged
    assert abs(other.objective["value"] - sol.objective["value"]) < 1e-9 * sol.objective["value"]


def test_end_condition_is_the_sensitivity(transfer60):
    # dJ/ds_f = E / lam0 at a fixed end (pmp): central differences of fixed-end solves at
    # l_f = 10.2 +- 1e-4 (J to ~1e-12, truncation ~1e-8 J''')
    problem, opts, tr, r = transfer60
    zf = tr.to_fixed(r.z)
    out = {}
    for e in (10.2 - 1e-4, 10.2, 10.2 + 1e-4):
        s = tr.shoot(zf, tr.p(end=e), free=False)
        assert s.converged
        out[e] = s
        zf = s.z
    dJ = (float(out[10.2 + 1e-4].aux["objective"]) - float(out[10.2 - 1e-4].aux["objective"])) / 2e-4
    mid = out[10.2]
    predicted = float(mid.aux["end_condition"]) / float(mid.z[6])
    assert abs(dJ - predicted) < 1e-6 * max(1.0, abs(predicted))


def test_pseudo_arclength_detects_a_fold():
    # r(z, tau) = z^2 + tau^2 - 1 from (z, tau) = (-1, 0) towards tau = 2: the circle turns back at
    # tau = 1; the continuation must report the fold there, not jump
    def rjp(z, tau):
        return np.array([z[0] ** 2 + tau**2 - 1]), np.array([[2 * z[0]]]), np.array([2 * tau]), {}

    out = pseudo_arclength(rjp, np.array([-1.0]), 0.0, 2.0, step=0.05, stop_at_fold=True, tol=1e-12)
    assert out.status == "fold"
    assert abs(out.folds[0]["tau"] - 1.0) < 0.05
    # and it lands exactly on the end when there is no fold
    out = pseudo_arclength(rjp, np.array([-1.0]), 0.0, 0.8, step=0.05, tol=1e-12)
    assert out.reached and abs(out.z[0] + 0.6) < 1e-10


def test_pseudo_arclength_stops_where_the_caller_says():
    # the circle of the fold test; stop(z, tau, aux) ends the path at an accepted point with its reason
    def rjp(z, tau):
        return np.array([z[0] ** 2 + tau**2 - 1]), np.array([[2 * z[0]]]), np.array([2 * tau]), {}

    def record(z, tau, aux):
        return float(tau)

    out = pseudo_arclength(rjp, np.array([-1.0]), 0.0, 0.8, step=0.05, tol=1e-12, record=record,
                           stop=lambda z, tau, aux: f"tau = {tau:.3f}" if tau > 0.3 else None)
    assert out.stopped and not out.reached and out.message == f"tau = {out.tau:.3f}"
    assert 0.3 < out.tau < 0.8 and abs(out.z[0] ** 2 + out.tau**2 - 1) < 1e-12
    assert out.path and max(out.path) <= 0.3  # the stopping point is not recorded
    # at the start, and at the landed end
    out = pseudo_arclength(rjp, np.array([-1.0]), 0.0, 0.8, stop=lambda z, tau, aux: "at once")
    assert out.stopped and out.message == "at once" and out.tau == 0.0 and out.steps == 0
    out = pseudo_arclength(rjp, np.array([-1.0]), 0.0, 0.8, step=0.05, tol=1e-12,
                           stop=lambda z, tau, aux: "landed" if tau == 0.8 else None)
    assert out.stopped and out.message == "landed" and out.tau == 0.8 and abs(out.z[0] + 0.6) < 1e-10


def test_capped_control_samples_go_to_the_sharp_turns(monkeypatch):
    # a control like a many-revolution plane change's: smooth arcs (cheap to spend the cap on at
    # 1e-10) and, twice a revolution, a turn 0.01 rad wide. With the cap binding, the nodes left go
    # where the error is: the spline over 20 revolutions within 1e-4 everywhere (spending them as
    # midpoints of every bad interval left it at 1e-2 with the same cap)
    from types import SimpleNamespace

    from scipy.interpolate import CubicSpline

    from lowthrust.indirect import output

    def law(s):
        return (0.3 * np.sin(3.0 * s) + np.tanh(np.cos(s) / 0.01))[:, None]

    monkeypatch.setattr(output, "sample_extremal",
                        lambda bp, z, nodes: (np.zeros((len(nodes), 1)), law(nodes), np.zeros(len(nodes)), True))
    s_f, cap = 40 * np.pi, 8192
    nodes, _, us, _, ok, err = output.choose_samples(SimpleNamespace(s0=0.0), None, s_f, tol=1e-10, n_max=cap)
    s = np.linspace(0.0, s_f, 1_000_001)
    e = np.max(np.abs(CubicSpline(nodes, us, axis=0)(s) - law(s)))
    assert ok and len(nodes) <= 2 * cap
    assert e < 1e-4
    assert err >= e / 10  # the error it reports is the one the file has (midpoints: within a factor)


def test_options_are_checked(tmp_path):
    text = Path("problems/geo_60N.toml").read_text() + "\n[solver.indirect]\nsearch_revs = 3.0\n"
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(lowthrust.ProblemError, match=r"solver\.indirect\.search_revs: unknown option"):
        read_options(load_problem(p))


def test_another_thrust_needs_no_code_change(transfer60):
    # the end guess and the thrust come from the file: the same code at 45 N (a copy of the file
    # with another thrust) continues from the 60 N extremal (end moved like 1/thrust) to a
    # converged transfer
    problem, opts, tr, r = transfer60
    p45 = dataclasses.replace(problem, constants=dict(problem.constants, thrust=45.0))
    tr45 = mee.MeeTransfer(p45, opts)
    assert tr45.thrust == 45.0 and tr45.end_guess(45.0) > tr.end_guess(60.0)
    cont = mee.thrust_continuation(tr, r.z, 60.0, 45.0, lambda *a: None)
    assert cont.reached and not cont.folds
    s45 = tr45.shoot(tr.to_free(cont.z, cont.end), tr45.p())
    assert s45.converged and tr45.hours(s45.aux) > T60_HOURS  # less thrust, longer transfer


@pytest.mark.slow
def test_60N_cold_start_chain():
    # the whole chain from a cold start: Newton homotopy from signed random costates, end search
    sol = lowthrust.solve(load_problem("problems/geo_60N.toml"), "indirect", **QUIET)
    assert sol.converged
    assert abs(sol.extra["final_time_hours"] - T60_HOURS) < 1e-6
    assert sol.extra["time_form_check"]["relative_difference"] < 1e-9


# 3 N (problems/geo_3N_14deg.toml): stationary points found by lowthrust's chain (cold start at
# 60 N, thrust continuation, end search; `lowthrust solve problems/geo_3N_14deg.toml --method
# indirect`), stored as (lam(6), l_f, lam0), scaled longitude form
Z3_MIN = np.array([0.9087235603639173, 0.37420437048018157, 0.004388088171170114, -0.18475604034955626,
                   0.004164570355770531, -0.004602884244047029, 98.37579231776833, -0.005178293118937025])
Z3_MAX = np.array([0.947781656782739, 0.06779597762761908, -0.0030986113019674313, -0.3113653694056681,
                   0.006836133147157054, -0.010435952812975628, 102.6438175168641, -0.011394415434007347])


@pytest.fixture(scope="module")
def transfer3():
    problem = load_problem("problems/geo_3N_14deg.toml")
    opts = read_options(problem)
    return problem, opts, mee.MeeTransfer(problem, opts)


@pytest.mark.slow
def test_3N_shorter_than_the_published_285_77(transfer3, tmp_path):
    problem, opts, tr = transfer3
    r = tr.shoot(Z3_MIN, tr.p())
    assert r.converged and r.residual_norm < 1e-10 and tr.admissible(r)
    hours = tr.hours(r.aux)
    # REFERENCE.md: a 3 N transfer strictly shorter than CGN 2003's 285.77 h exists
    assert hours < 285.77 - 3.0
    assert abs(hours - 281.974655) < 1e-5
    sol = build_solution(problem, tr.bp(tr.p(), True), r, state_scale=tr.D, s_scale=tr.S, angle_controls=(0,))
    path = sol.save(tmp_path / "geo3.json")
    rep = _verifier().check(json.loads(path.read_text()), 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, rep


@pytest.mark.slow
def test_3N_285_77_is_a_maximum_over_the_final_longitude(transfer3):
    # REFERENCE.md: 285.77 h is a Pontryagin extremal but not a minimiser. The free-end extremal at
    # l_f = 102.644 has t_f = 285.7707 h (the published value to its 5 digits), and fixed-end
    # solutions on either side (l_f +- 0.3 rad) are shorter: a local maximum of t_f(l_f)
    problem, opts, tr = transfer3
    r = tr.shoot(Z3_MAX, tr.p())
    assert r.converged and abs(tr.hours(r.aux) - 285.77) < 0.005
    for de in (-0.3, 0.3):
        s = tr.shoot(tr.to_fixed(r.z), tr.p(end=float(r.z[6]) + de), free=False)
        assert s.converged and tr.hours(s.aux) < tr.hours(r.aux) - 0.01


@pytest.mark.slow
def test_geo_0_7N_many_revolutions_from_the_file_alone(measured):
    """GEO at 0.7 N in model mee (about 65 revolutions), plain `solve --method indirect`: the default
    many-revolution start (Q-law -> MLM -> shooting from its costates -> end search) converges and
    is no longer than the literature's indirect value held by the file (control-toolbox, after
    Caillau, Gergaud & Noailles: 1214.592 h; measured 1211.558 h at 65.16 revolutions, ~10 min); the
    independent verifier accepts the file (the sampled control over 64 revolutions re-flies to ~4e-8)."""
    problem = load_problem("problems/geo_0.7N_mee.toml")
    sol = lowthrust.solve(problem, "indirect", progress=None)
    assert sol.converged, sol.message
    hours = sol.objective["value"] / 3600.0
    bound = float(problem.published["objective_bound"])
    assert hours <= bound, measured("GEO 0.7 N: t_f - published [h]", hours - bound, 0.0)
    assert sol.extra.get("chain", {}).get("guidance", {}).get("mlm_status") == "converged"
    rep = _verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-6 and rep["objective_rel_diff"] < 1e-9, rep


@pytest.mark.slow
def test_geo_3N_in_mee_gives_the_longitude_forms_shortest_transfer():
    """Two models, one answer: the 3 N GEO transfer written in the general model mee, plain
    `solve --method indirect` (the guidance start: Q-law -> MLM -> shooting -> end search; ~145 s),
    returns the shortest transfer the mee_longitude chain finds (281.974655 h, Z3_MIN above)."""
    sol = lowthrust.solve(load_problem("problems/geo_3N_mee.toml"), "indirect", progress=None)
    assert sol.converged, sol.message
    assert abs(sol.objective["value"] / 3600.0 - 281.974655) < 1e-5
    rep = _verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, rep


@pytest.mark.slow
def test_geo_1_5N_in_mee_shoots_from_the_mlm_estimate_without_the_continuation(tmp_path):
    """The 3 N mee file at 1.5 N (about 30 revolutions): the free-end shooting from the guidance
    MLM's costates stalls (residual 1.3e-4), the fixed-end one at the MLM's end converges; the end
    search from that extremal must then run (no fall-back to the 60 N thrust continuation, which
    took 557 s and found the 566.342166 h minimum at 29.65 revolutions) and return a transfer no
    longer than that one (measured: 565.033081 h at 30.158 revolutions)."""
    text = Path("problems/geo_3N_mee.toml").read_text()
    f = tmp_path / "geo_1.5N_mee.toml"
    # the default search (1 revolution above) ends at its edge on the 565.03 h minimum: 2 above
    f.write_text(text.replace("thrust = 3.0 ", "thrust = 1.5 ")
                 + "\n[solver.indirect]\nsearch_revolutions_above = 2.0\n")
    sol = lowthrust.solve(load_problem(f), "indirect", progress=None)
    assert sol.converged, sol.message
    chain = sol.extra["chain"]
    assert "continuation" not in chain["chain"], chain["chain"]
    assert sol.objective["value"] / 3600.0 <= 566.342166 + 1e-6
    rep = _verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-7 and rep["objective_rel_diff"] < 1e-9, rep
