"""The modified linearization method (paper 001): sensitivities, LP step, reproductions.

Published values: Vernigora & Kazmerchuk 2019 (paper 001), Tables 2 and 4, as quoted in the
problem files; the bounds asserted are the ones issue 3 sets (the paper's values, rounded up at
the last printed digit), which a converged run of the same discretisation must meet.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lowthrust as lt
from conftest import PROBLEMS_DIR, shared_verifier
from lowthrust.direct.mlm import _lp_step, _LPSolver, _Problem, solve_mlm
from lowthrust.flight import Discretisation, end_guess
from lowthrust.problem import ProblemError


@pytest.mark.parametrize("case", ["power_T1.741", "sail", "geo_3N_14deg"])
def test_sensitivities_match_finite_differences(case, measured):
    """The gradients the LP uses are those of the discrete map flown (fourth-order central
    differences with h = 1e-4 relative: truncation O(h^4) ~ 1e-16, round-off ~ 1e-12 relative)."""
    p = lt.load_problem(PROBLEMS_DIR / f"{case}.toml")
    disc = Discretisation(p)
    nlp = _Problem(p, disc)
    rng = np.random.default_rng(1)
    n_act = disc.flown(end_guess(p))
    U = np.clip(rng.normal(0.0, 0.3, (disc.n, nlp.m)), p.control_lower, p.control_upper)
    if p.model.name == "polar_power":
        U *= 0.3
    z = np.concatenate([U.ravel(), [end_guess(p) * 0.98] if nlp.free else []])
    v, J = nlp.value_and_jac(z, n_act)
    worst = 0.0
    for i in [0, 1, 7, nlp.m * (n_act // 2), nlp.m * n_act - 1] + ([len(z) - 1] if nlp.free else []):
        h = 1e-4 * max(1.0, abs(z[i]))
        e = np.zeros_like(z)
        e[i] = h

        def f(c, e=e):
            return nlp.value(z + c * e, n_act)

        fd = (-f(2) + 8 * f(1) - 8 * f(-1) + f(-2)) / (12 * h)
        scale = np.maximum(np.abs(J[:, i]), np.abs(v) * 1e-3 + 1e-12)
        worst = max(worst, float(np.max(np.abs(fd - J[:, i]) / scale)))
    assert worst < 1e-5, measured(f"{case} relative gradient error vs central differences", worst, 1e-5)


@pytest.mark.parametrize("case", ["power_T1.741", "sail", "geo_3N_14deg", "quaternion_variant1"])
def test_transition_matrix_jacobian_equals_reverse_mode(case, measured):
    """The fast sensitivities (per-segment Jacobians by one vmap, chained backwards) are the same
    derivative as reverse-mode AD through the whole flight, idle segments beyond the end included:
    the two differ only by round-off."""
    p = lt.load_problem(PROBLEMS_DIR / f"{case}.toml")
    disc = Discretisation(p)
    nlp = _Problem(p, disc)
    rng = np.random.default_rng(2)
    n_act = disc.flown(end_guess(p)) - (2 if nlp.free else 0)
    U = np.clip(rng.normal(0.0, 0.2, (disc.n, nlp.m)), p.control_lower, p.control_upper)
    z = np.concatenate([U.ravel(), [end_guess(p) * 0.97] if nlp.free else []])
    v1, J1 = nlp.value_and_jac(z, n_act)
    v2, J2 = nlp.value_and_jacrev(z, n_act)
    scale = np.max(np.abs(J2), axis=1, keepdims=True)
    worst = float(np.max(np.abs(J1 - J2) / scale))
    assert np.allclose(v1, v2, rtol=1e-13, atol=1e-15)  # the same flight (compiled twice)
    assert worst < 1e-10, measured(f"{case} transition-matrix vs reverse-mode Jacobian (relative to row max)",
                                   worst, 1e-10)


def test_lp_step_stays_in_box_and_bounds():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 20))
    g = rng.normal(size=3)
    lo, hi = -rng.uniform(0.01, 0.2, 20), rng.uniform(0.01, 0.2, 20)
    d, s, status, duals = _lp_step(rng.normal(size=20), A, g, lo, hi, 10.0)
    assert status == "optimal"
    assert np.all(d >= lo) and np.all(d <= hi)
    # elastic variables measure exactly the linearised violation that remains
    assert np.allclose(np.abs(g + A @ d).sum(), s.sum(), atol=1e-9)


def test_lp_that_highs_presolve_leaves_unknown_is_still_solved():
    """An elastic LP of the guidance MLM for GEO at 1.5 N in mee (iteration 91: sensitivities of 1e-23
    beside 1): HiGHS 1.16 ends it "unknown" with its presolve, which stopped the MLM as lp_failed;
    the LP is feasible and bounded by construction, so the step must come back, optimal, in its box,
    at the objective HiGHS's IPM (presolve off) reaches."""
    import highspy

    d = np.load(Path(__file__).parent / "data" / "lp_presolve_unknown.npz")
    x, word, _ = _LPSolver().solve(d["c"], d["A"], d["b"], d["lo"], d["hi"])
    assert word == "optimal"
    assert np.all(x >= d["lo"] - 1e-12) and np.all(x <= d["hi"] + 1e-12)
    assert np.max(np.abs(d["A"] @ x - d["b"])) < 1e-12
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("solver", "ipm")
    h.setOptionValue("presolve", "off")
    lp = highspy.HighsLp()
    ng, nx = d["A"].shape
    lp.num_col_, lp.num_row_ = nx, ng
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = d["c"], d["lo"], d["hi"]
    lp.row_lower_ = lp.row_upper_ = d["b"]
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = nx, ng
    lp.a_matrix_.start_ = np.arange(0, ng * nx + 1, nx, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(nx, dtype=np.int32), ng)
    lp.a_matrix_.value_ = d["A"].ravel()
    h.passModel(lp)
    h.run()
    assert h.getModelStatus().name == "kOptimal"
    ipm = h.getInfo().objective_function_value
    # within the IPM's own optimality tolerance (HiGHS's ipm_optimality_tolerance, 1e-8)
    assert abs(d["c"] @ x - ipm) <= 1e-8


def test_unknown_option_is_a_problem_error(tmp_path):
    text = (PROBLEMS_DIR / "power_T1.741.toml").read_text().replace("epsilon = 1e-4", "epsilonn = 1e-4")
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ProblemError, match=r"solver\.mlm\.epsilonn: unknown option"):
        lt.load_problem(f)  # refused when the file is loaded


def _verify(path):
    """The shared verifier's own check (lowthrust's own re-flight, with a warning, where it is absent)."""
    rep = shared_verifier().check(json.loads(path.read_text()), 1e-12)
    ok = rep["objective_rel_diff"] <= 1e-9 and rep["max_target_residual"] <= 1e-8
    return (0 if ok else 1), rep


@pytest.fixture(scope="module")
def planar_solutions(tmp_path_factory):
    out = tmp_path_factory.mktemp("mlm")
    sols = {}
    for case in ("power_T1.741", "power_T9.138", "sail"):
        sol = solve_mlm(lt.load_problem(PROBLEMS_DIR / f"{case}.toml"), progress=None)
        sols[case] = (sol, sol.save(out / f"{case}.json"))
    return sols


@pytest.mark.slow
@pytest.mark.parametrize("case, bound, scale", [
    ("power_T1.741", 0.54040, 1.0),            # Table 2: J0 = 0.540
    ("power_T9.138", 0.004076, 1.0),           # Table 2: J0 = 0.004 (issue 3's bound)
    ("sail", 405.50, 365.25 / (2 * np.pi)),    # Table 4: 405.496 days
])
def test_planar_reproductions_meet_the_paper(planar_solutions, case, bound, scale, measured):
    sol, path = planar_solutions[case]
    assert sol.converged, sol.message
    value = sol.objective["value"] * scale
    assert value <= bound, measured(f"{case} objective minus the paper's bound", value - bound, 0.0)
    rc, rep = _verify(path)
    assert rc == 0, rep
    assert rep["max_target_residual"] <= 1e-8, measured(f"{case} re-flown terminal residual",
                                                         rep["max_target_residual"], 1e-8)
    problem = lt.load_problem(PROBLEMS_DIR / f"{case}.toml")
    lower, upper = problem.control_lower, problem.control_upper
    U = np.asarray(sol.control["values"])
    assert np.all(U >= lower) and np.all(U <= upper)  # the control box is honoured exactly


@pytest.mark.slow
def test_sail_final_angle_matches_table4(planar_solutions, measured):
    """The paper's angular range 4.3275 rad (Table 4) at the same grid in time."""
    sol, _ = planar_solutions["sail"]
    err = abs(sol.free_parameters["final_phi"] - 4.3275)
    assert err < 2e-3, measured("sail final angle vs Table 4", err, 2e-3)


def test_non_convergence_exits_1_and_writes_the_file(tmp_path):
    text = (PROBLEMS_DIR / "power_T1.741.toml").read_text().replace(
        "[solver.mlm]\n", "[solver.mlm]\nmax_iterations = 2\n")
    f = tmp_path / "short.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "lowthrust.cli", "solve", str(f), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1, r.stdout + r.stderr
    sol = json.loads((out / "solution.json").read_text())
    assert sol["status"] == "max_iterations"
    assert "raise max_iterations" in sol["message"]


@pytest.mark.slow
def test_reproduce_reports_the_case_against_its_bound(tmp_path):
    """The main job, as a user runs it, on one case: exit 0, a report row that meets the bound."""
    out = tmp_path / "rep"
    r = subprocess.run([sys.executable, "-m", "lowthrust.cli", "reproduce", "--only", "power_T9.138", "--quick",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    report = (out / "report.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| power_T9.138"))
    assert "meets the bound 0.004076" in row
    assert (out / "power_T9.138" / "solution.json").is_file()
    assert (out / "power_T9.138" / "solution_convergence.png").is_file()


@pytest.mark.slow
def test_mlm_on_quaternion_variant1_is_within_its_discretisation_error_of_the_indirect_J(measured):
    """Issue 4's cross-check: the direct method from zero thrust, |p| <= 1 kept in every iterate.
    Piecewise-constant controls are a subset of the admissible ones, so the direct J cannot lie below
    the indirect optimum 0.1100260931 (docs/quaternion.md); on 130 segments its excess is O(h^2),
    estimated at 6.1e-6 there, so 2e-5 is a bound with margin."""
    from lowthrust.indirect import solve_indirect

    problem = lt.load_problem(PROBLEMS_DIR / "quaternion_variant1.toml")
    direct = solve_mlm(problem, progress=None)
    assert direct.converged, direct.message
    U = np.asarray(direct.control["values"])
    assert np.all(np.linalg.norm(U, axis=1) <= 1.0 + 1e-12) and np.all(np.abs(U) <= 1.0)
    exact = solve_indirect(problem, progress=None)
    gap = direct.objective["value"] - exact.objective["value"]
    assert -1e-9 <= gap <= 2e-5, measured("MLM J minus indirect J, quaternion variant 1", gap, 2e-5)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["power_T1.741", "sail"])
def test_discrete_adjoint_seeds_the_indirect_method(planar_solutions, case, measured):
    """Warm start direct -> indirect: the MLM solution's discrete-adjoint costates (chained transition
    matrices, multipliers from the stationarity condition) approximate the continuous costates to the
    grid's O(h^2) (steps 0.01 and 0.08: 1e-4..1e-3), close enough that Newton converges at once."""
    sol, _ = planar_solutions[case]
    est = sol.extra["costate_estimate"]
    assert est["stationarity_residual"] < 1e-2, est["stationarity_residual"]
    p = lt.load_problem(PROBLEMS_DIR / f"{case}.toml")
    ind = lt.solve(p, "indirect", init=sol, progress=None)
    assert ind.converged and ind.iterations <= 3, (ind.status, ind.iterations)
    lam_direct = np.asarray(est["values"][0])
    lam_exact = np.asarray(ind.extra["shooting_unknowns"][:4])
    if p.model.name == "solar_sail":  # normalised costates: compare directions
        lam_direct = lam_direct / np.linalg.norm(lam_direct)
    err = float(np.max(np.abs(lam_direct - lam_exact)) / np.max(np.abs(lam_exact)))
    assert err < 1e-3, measured(f"{case} discrete-adjoint lam(0) vs the indirect extremal's (relative)", err, 1e-3)
    assert ind.objective["value"] <= sol.objective["value"] + 1e-12  # the exact optimum lies below the grid's


@pytest.mark.slow
def test_geo_from_the_trivial_guess_then_indirect_from_its_costates(tmp_path, measured):
    """Issue 3's GEO case from the paper's trivial guess on the fixed grid, accepted by the shared
    verifier and below Table 5's 287.511 h; then issue 5's warm start: the indirect shooting from the
    MLM's discrete-adjoint costates converges to the continuous extremal next to it (283.3256 h at
    l_f = 95.266, the one the indirect global search lists; the 14 deg grid costs ~0.4 h)."""
    p = lt.load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    sol = solve_mlm(p, progress=None)
    assert sol.converged, sol.message
    path = sol.save(tmp_path / "mlm.json")
    code, rep = _verify(path)
    assert code == 0, rep
    hours = sol.objective["value"] / 3600
    assert hours < 287.511, hours
    ind = lt.solve(p, "indirect", init=sol, progress=None, global_search=False)
    assert ind.converged, ind.message
    gap = hours - ind.extra["final_time_hours"]
    assert 0 < gap < 1.0, measured("GEO 14 deg MLM minus the extremal shot from its costates [h]", gap, 1.0)
    assert abs(ind.independent["end"] - sol.independent["end"]) < 0.05


def test_a_guess_that_escapes_pulls_the_free_end_back(tmp_path):
    """With the end guessed beyond where the zero-angle guess escapes, the MLM starts from 90 % of
    the range it does fly (and says so) instead of returning non-finite numbers."""
    text = (PROBLEMS_DIR / "geo_3N_14deg.toml").read_text().replace(
        "guess_inverse_acceleration = 0.1689", "guess = 98.4")
    f = tmp_path / "escape.toml"
    f.write_text(text)
    said = []
    sol = solve_mlm(lt.load_problem(f), progress=said.append, max_iterations=1)
    line = next(s for s in said if "does not fly to 98.4" in s)
    reach = float(line.split("non-finite after ")[1].split(")")[0])
    start = float(line.split("end = ")[1].split(" ")[0])
    assert 87.0 < reach < 98.4 and abs(start - (np.pi + 0.9 * (reach - np.pi))) < 1e-4, line  # 6 digits printed
    assert np.isfinite(sol.objective["value"]) and sol.status == "max_iterations"


def test_a_feasibility_stall_raises_the_penalty_and_a_falling_residual_does_not():
    """`_unstall`: tenfold after `stall_iterations` accepted steps whose worst residual (above 1e-4)
    has not fallen 1 %; never while it falls, never for a plateau below 1e-4 (the LP near the
    tolerance working on the objective), never past 1e6 times the starting penalty."""
    from lowthrust.direct.mlm import _unstall
    from lowthrust.problem.options import MLM, read

    opts = read(MLM, None)

    def run(worsts, M=10.0):
        stall = {"worst": [], "raised": []}
        for it, w in enumerate(worsts, 1):
            M = _unstall(stall, w, M, opts, it, lambda *a: None)
        return M, [r["iteration"] for r in stall["raised"]]

    window = opts.stall_iterations
    assert run([3.4e-2] * window) == (10.0, [])  # the window is not full yet
    assert run([3.4e-2] * (window + 1)) == (100.0, [window + 1])
    assert run([3.4e-2] * (3 * window + 3)) == (1e4, [window + 1, 2 * window + 2, 3 * window + 3])
    assert run([3.4e-2 * 0.995 ** i for i in range(200)])[1] == []  # falls 12 % per window: no stall
    assert run([5e-5] * 200) == (10.0, [])  # below 1e-4
    assert run([1.0] * 2000)[0] == 1e7  # the cap: 1e6 times the file's penalty


def _pretend_solution(p, constants, start, end, nodes, values):
    """A converged-looking solution of ``p`` with other constants: what a sweep's neighbour hands on."""
    from lowthrust.solution import Solution

    return Solution(model=p.model.name, constants=dict(constants),
                    independent={"name": "l", "start": start, "end": end},
                    state_names=list(p.model.state_names), control_names=list(p.model.control_names),
                    initial_state=list(map(float, p.x0)), final_state=list(map(float, p.x0)),
                    control={"kind": "piecewise_constant", "nodes": list(nodes), "values": values},
                    objective={"name": "final_time", "value": 1.0}, targets={}, status="converged")


def test_a_warm_start_from_another_thrust_scales_the_free_end_by_the_files_rule():
    """Paper 001's end rule l_k = 0.1689 / a0 + l0 puts the GEO transfer's end at a range inversely
    proportional to the thrust: started from a 1.5 N solution, the 3 N case starts at half its
    range (not at the 1.5 N end, twice as far as it can use), and from its own thrust at the
    given end, untouched."""
    from lowthrust.direct.mlm import warm_start_stretch

    p = lt.load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    nodes = p.s0 + p.step * np.arange(5)
    other = _pretend_solution(p, {**p.constants, "thrust": 1.5}, p.s0, p.s0 + 200.0, nodes, [[0.0, 0.0]] * 4)
    own = _pretend_solution(p, p.constants, p.s0, p.s0 + 200.0, nodes, [[0.0, 0.0]] * 4)
    assert warm_start_stretch(p, other) == pytest.approx(0.5, rel=1e-12)
    assert warm_start_stretch(p, own) == 1.0
    light = _pretend_solution(p, {**p.constants, "mass": 750.0}, p.s0, p.s0 + 200.0, nodes, [[0.0, 0.0]] * 4)
    assert warm_start_stretch(p, light) == pytest.approx(2.0, rel=1e-12)  # a0 = thrust / mass was doubled


def test_a_stretched_warm_start_keeps_the_orbit_phase_and_the_fraction_of_the_way():
    """Each new segment takes the old control at the same longitude modulo 2 pi, in the revolution
    nearest the same fraction of the way (counted from each solution's own start), and within the
    old range up to the start's end (its margin of a revolution included); with no stretch the old
    regridding (midpoints) stands."""
    import dataclasses

    from lowthrust.direct.mlm import controls_from_solution, warm_start_end
    from lowthrust.flight import regrid

    p = lt.load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    n_old = 400
    old_nodes = p.s0 + p.step * np.arange(n_old + 1)
    # control values that say where they were taken: the first angle is 0.001 x (the old segment's
    # midpoint longitude - the old start), inside its bounds
    mid_old = 0.5 * (old_nodes[:-1] + old_nodes[1:])
    values = np.column_stack([0.001 * (mid_old - p.s0), np.zeros(n_old)])
    init = _pretend_solution(p, {**p.constants, "thrust": 1.5}, p.s0, float(old_nodes[-1]), old_nodes, values.tolist())
    later = dataclasses.replace(p, s0=p.s0 + 2.5)  # this case starts 2.5 rad further on
    end = warm_start_end(later, init, 0.5)
    assert end == pytest.approx(later.s0 + 0.5 * (old_nodes[-1] - p.s0) + 2 * np.pi)  # a revolution long
    new_nodes = np.append(later.s0 + later.step * np.arange(int((end - later.s0) / later.step)), end)
    V = controls_from_solution(later, init, new_nodes, stretch=0.5)
    taken = p.s0 + V[:, 0] / 0.001  # the old longitude each new segment's control came from
    mid_new = 0.5 * (new_nodes[:-1] + new_nodes[1:])
    phase_err = np.angle(np.exp(1j * (taken - mid_new)))
    assert np.max(np.abs(phase_err)) < p.step  # same place in the orbit, to the old grid's step
    off = np.abs((taken - p.s0) - 2 * (mid_new - later.s0))
    inside = 2 * (mid_new - later.s0) < old_nodes[-1] - p.s0 - 2 * np.pi
    assert np.max(off[inside]) <= np.pi + p.step  # the nearest revolution
    assert np.all((taken >= p.s0) & (taken <= old_nodes[-1]))  # the margin's tail: the last revolutions inside
    same = controls_from_solution(p, init, new_nodes)
    np.testing.assert_array_equal(same, regrid(old_nodes, values, new_nodes))


def test_a_warm_starts_end():
    """Its own end with no stretch; scaled from the problem's start otherwise; a revolution longer
    to a shorter transfer along a longitude, at most the old range; within the file's bounds."""
    import dataclasses

    from lowthrust.direct.mlm import warm_start_end

    p = lt.load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    init = _pretend_solution(p, p.constants, p.s0, p.s0 + 100.0, [p.s0, p.s0 + 100.0], [[0.0, 0.0]])
    assert warm_start_end(p, init, 1.0) == p.s0 + 100.0
    assert warm_start_end(p, init, 2.0) == pytest.approx(p.s0 + 200.0)
    assert warm_start_end(p, init, 0.5) == pytest.approx(p.s0 + 50.0 + 2 * np.pi)
    assert warm_start_end(p, init, 0.99) == pytest.approx(p.s0 + 100.0)  # capped at the old range
    capped = dataclasses.replace(p, final=dataclasses.replace(p.final, upper=p.s0 + 150.0))
    assert warm_start_end(capped, init, 2.0) == pytest.approx(p.s0 + 150.0)


def test_the_first_stage_is_this_problem_on_the_coarse_files_grid():
    """``warm_start`` (the paper's two-stage procedure) solves this problem, at its own constants,
    on the named file's control step and integrator: a sweep's 12 N case is solved coarse at 12 N,
    not at the 3 N of the file named. The 1 deg file and the 14 deg file it names differ in
    nothing else, so the reproduction's first stage is the 14 deg problem itself."""
    import dataclasses

    from lowthrust.direct.mlm import first_stage

    fine = lt.load_problem(PROBLEMS_DIR / "geo_3N_1deg.toml")
    coarse = lt.load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    stage = first_stage(fine, coarse)
    assert (stage.step, stage.grid, stage.scheme, stage.substeps) == \
        (coarse.step, coarse.grid, coarse.scheme, coarse.substeps)
    assert stage.options("mlm").warm_start == "" and fine.options("mlm").warm_start
    assert stage.solver == coarse.solver and stage.constants == coarse.constants
    assert np.array_equal(stage.x0, coarse.x0) and stage.conditions == coarse.conditions
    swept = first_stage(dataclasses.replace(fine, constants={**fine.constants, "thrust": 12.0}), coarse)
    assert swept.constants["thrust"] == 12.0 and swept.step == coarse.step
    assert end_guess(swept) - swept.s0 == pytest.approx((end_guess(coarse) - coarse.s0) / 4, rel=1e-12)


def test_a_fixed_time_out_of_the_thrusters_reach_is_said_to_be(tmp_path):
    """Minimum fuel for the shipped 50 N circularisation in 3 h, less than its minimum time (about
    4.2 h): the MLM cannot meet the target and ends where its LP, without the objective, removes
    almost none of the miss within the initial box; the message says the transfer is probably out
    of reach (not only "try another guess"). The same file in 5 h, stopped after 3 iterations short
    of its target, does not say so."""
    base = ((PROBLEMS_DIR / "circularise_50N.toml").read_text()
            .replace('name = "final_time"', 'name = "fuel"').replace("step = 120.0", "step = 600.0"))
    said = "it is probably out of reach with this thrust in this time"
    for hours, iterations, out_of_reach in ((3.0, 100, True), (5.0, 3, False)):
        f = tmp_path / f"fuel_{hours:g}h.toml"
        f.write_text(base.replace("free = true", f"value_h = {hours}"))
        sol = lt.solve(lt.load_problem(f), "mlm", progress=None, max_iterations=iterations, guidance="none")
        assert not sol.converged, hours
        assert (said in sol.message) == out_of_reach, (hours, sol.message)
