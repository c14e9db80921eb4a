"""``auto`` (the default method) and the guarantees around it: the best verified answer of the
stages, the others written beside it, a stage that fails costs nothing earlier, a fixed end stays
fixed, a converged answer is written before anything that can fail after it.

The problems are held-back-style cases written here (not shipped files): a one-revolution
circularisation of an elliptic LEO at 50 N (minimum time; minimum fuel at a fixed time shorter than
the guidance flight), and the shipped power-limited family at another duration.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from conftest import PROBLEMS_DIR, shared_verifier
from lowthrust import fly_problem, load_problem, solve
from lowthrust.cli import main as cli_main
from lowthrust.pipeline import auto
from lowthrust.problem import ProblemError, parse_problem
from lowthrust.solution import Solution, Status, verify_solution
from lowthrust.solution.control import sample_pieces

#: the shipped circularisation with its objective and end as fields to fill (the variants below)
CIRCULARISE = ((PROBLEMS_DIR / "circularise_50N.toml").read_text()
               .replace('name = "final_time"', 'name = "{objective}"').replace("free = true", "{final}"))


def _orbit_change(tmp_path, name, initial, target, constants=""):
    """A minimum-time variant of the circularisation: its initial and target orbits replaced (TOML
    lines), more constants added (e.g. ``j2 = true``)."""
    f = tmp_path / f"{name}.toml"
    f.write_text(CIRCULARISE.replace('body = "earth"', 'body = "earth"' + constants)
                 .replace('rp_km = 7000.0\nra_km = 9000.0\ni_deg = 0.0', initial)
                 .replace('a_km = 9000.0\ne = 0.0\ni_deg = 0.0', target)
                 .format(objective="final_time", final="free = true"))
    return f


LEO = 'a_km = 7000.0\ne = 0.001\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0'
LEO_TARGET = 'a_km = 8000.0\ne = 0.0\ni_deg = 27.5'


def _circularise(tmp_path, objective="final_time", final="free = true"):
    f = tmp_path / f"circ_{objective}.toml"
    f.write_text(CIRCULARISE.format(objective=objective, final=final))
    return f


def _fake(objective, status="converged", verification=None, **extra):
    """A candidate: only what `auto.choose` reads."""
    v = {"ok": True, "objective_rel_diff": 0.0, "max_target_residual": 0.0, "control_bound_ok": True,
         "end_ok": True} if verification is None else verification
    return Solution(model="polar_power", constants={}, independent={"name": "t", "start": 0.0, "end": 1.0},
                    state_names=[], control_names=[], initial_state=[], final_state=[], control={},
                    objective={"name": "energy", "value": objective}, targets={}, status=Status(status),
                    verification=v, extra=extra)


def test_choose_takes_the_best_verified_converged_candidate():
    good, better = _fake(1.0), _fake(0.9)
    unverified = _fake(0.5, verification={"ok": True, "objective_rel_diff": 0.0, "max_target_residual": 1e-3})
    late = _fake(0.8, verification={"ok": True, "objective_rel_diff": 0.0, "max_target_residual": 0.0,
                                    "end_ok": False, "fixed_end": 1.0})
    stalled = _fake(0.7, status="not_stationary")
    assert auto.choose([("direct", good), ("indirect", better)]) == 1
    # a lower objective that the re-flight does not confirm, or that ends elsewhere, never wins
    assert auto.choose([("direct", good), ("indirect", unverified)]) == 0
    assert auto.choose([("direct", good), ("indirect", late)]) == 0
    assert "not at the file's fixed end" in auto.why_not_verified(late)
    # converged before not converged; with none converged, the best verified one
    assert auto.choose([("direct", good), ("indirect", stalled)]) == 0
    assert auto.choose([("direct", _fake(2.0, status="not_stationary")), ("indirect", stalled)]) == 1


def test_auto_on_the_power_family_answers_the_exact_optimum_and_keeps_the_direct_one(tmp_path):
    """The shipped power-limited file at T = 1.741 without its method: auto's answer is the indirect
    extremal (below the MLM's grid optimum by the grid's error), the direct answer written beside it;
    both pass the shared verifier; the evidence names the difference."""
    text = (PROBLEMS_DIR / "power_T1.741.toml").read_text().replace('method = "mlm"', "")
    f = tmp_path / "power.toml"
    f.write_text(text)
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    assert rc == 0
    best = json.loads((tmp_path / "o" / "solution.json").read_text())
    direct = json.loads((tmp_path / "o" / "solution_2.json").read_text())
    assert best["method"] == "indirect" and direct["method"] == "mlm"
    rec = best["extra"]["auto"]
    assert rec["chosen"] == "indirect" and [s["stage"] for s in rec["stages"]] == ["direct", "indirect"]
    assert all(s["verified"] for s in rec["stages"])
    jd, ji = direct["objective"]["value"], best["objective"]["value"]
    # the 174-segment grid's optimum lies above the exact one by its discretisation error (4.3e-5
    # relative here; the README's table): positive, and well below 1e-3
    gap = rec["evidence"]["direct_minus_indirect_relative"]
    assert gap == pytest.approx((jd - ji) / ji) and 0 < gap < 1e-3
    for d in (best, direct):
        rep = shared_verifier().check(d, 1e-12)
        assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-8


def test_auto_one_revolution_minimum_time_is_the_exact_optimum(tmp_path):
    """Minimum time, one-revolution class (1.9 revolutions at 50 N): auto's answer is no worse than
    either method alone, the indirect stage starts from the direct answer's costates (no cold start
    needed), and the answer passes the shared verifier."""
    problem = load_problem(_circularise(tmp_path))
    sol = solve(problem, progress=None)
    assert sol.converged, sol.message
    rec = sol.extra["auto"]
    assert rec["chosen"] == "indirect"
    direct = next(o for o in sol.others if o.extra.get("auto_candidate") == "direct")
    assert direct.converged and sol.objective["value"] <= direct.objective["value"]
    assert "costate estimate of the given solution" in str(sol.extra.get("chain", {}).get("chain", ""))
    # the direct grid optimum is within 1e-3 of the exact minimum time (120 s steps)
    assert 0 <= rec["evidence"]["direct_minus_indirect_relative"] < 1e-3
    rep = shared_verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-7


def test_a_fixed_time_shorter_than_the_guidance_flight_ends_at_that_time(tmp_path):
    """Minimum fuel in 4.17 h: less than the Q-law's flight (4.23 h), more than the minimum time
    (4.12 h). The start is adapted (minimum time first, then a coast to the fixed end), never the
    problem; the MLM's answer converges and ends at the fixed time exactly. (From the guidance flight
    itself the MLM stopped not_stationary at 24.5936 kg.)"""
    f = _circularise(tmp_path, "fuel", "value_h = 4.17")
    problem = load_problem(f)
    sol = solve(problem, "mlm", progress=None)
    assert sol.converged, sol.message
    assert sol.independent["end"] == pytest.approx(4.17 * 3600.0, rel=1e-12, abs=0)
    assert sol.verification["end_ok"] and sol.verification["max_target_residual"] < 1e-8
    stage = sol.extra["chain"][0]
    assert stage["end"] and stage["minimum_time"]["final_time"] <= 4.17 * 3600.0
    assert sol.objective["value"] < 24.5936
    rep = shared_verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-7


def test_the_verifier_fails_a_solution_that_ends_elsewhere_than_its_fixed_end(tmp_path):
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text())
    sol = solve(load_problem(f), "mlm", progress=None)
    assert sol.verification["end_ok"] and sol.verification["fixed_end"] == pytest.approx(1.741)
    moved = sol.with_(independent={**sol.independent, "end": 1.741 * (1 + 1e-6)},
                      control={**sol.control, "nodes": [*sol.control["nodes"][:-1], 1.741 * (1 + 1e-6)]})
    rep = verify_solution(moved)
    assert rep["ok"] and not rep["end_ok"]
    assert "not at the file's fixed end" in auto.why_not_verified(moved.with_(verification=rep))


def test_a_stage_that_raises_hands_back_the_earlier_candidate(tmp_path, monkeypatch):
    """The indirect stage raising (as the re-flight of an extremal once did) costs the direct answer
    nothing: it is the answer, the failure recorded."""
    from lowthrust.indirect import mee_general

    def broken(*a, **k):
        raise ValueError("`x` must be strictly increasing sequence.")

    monkeypatch.setattr(mee_general, "solve", broken)
    problem = load_problem(_circularise(tmp_path))
    sol = solve(problem, progress=None)
    assert sol.converged and sol.method == "mlm"
    failed = [s for s in sol.extra["auto"]["stages"] if s["stage"] == "indirect"][0]
    assert failed["status"] == "failed" and "strictly increasing" in failed["error"]


def test_the_answer_is_written_before_its_re_flight(tmp_path, monkeypatch):
    """A re-flight that raises after the solve (a bug in any later step) leaves the answer on disk,
    its status kept and the failed re-flight recorded, exit 1 (not a traceback)."""
    import lowthrust.solution as solution_pkg

    def broken(sol, rtol=1e-12):
        raise RuntimeError("re-flight bug")

    monkeypatch.setattr(solution_pkg, "verify_solution", broken)
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text())
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert d["status"] == "converged" and d["objective"]["value"] == pytest.approx(0.5404, abs=1e-4)
    assert d["verification"]["ok"] is False and "re-flight bug" in d["verification"]["message"]
    assert rc == 1  # the solver converged, but the check failed: said by the exit status, the file kept


def test_sample_pieces_accept_repeated_and_crossing_switch_nodes():
    """A node three times (an arc of zero length) and a switch node an ulp before the previous one
    cut the samples; every piece is strictly increasing, so the re-flight's splines take it."""
    t = [0.0, 1.0, 2.0, 3.0, 3.0, 3.0, 4.0, 5.0, 6.0, 7.0, 7.0 - 1e-15, 8.0, 9.0, 10.0]
    u = np.arange(len(t), dtype=float)[:, None]
    pieces = sample_pieces(t, u)
    assert [list(x) for x, _ in pieces] == [[0, 1, 2, 3], [3, 4, 5, 6, 7], [7 - 1e-15, 8, 9, 10]]
    assert all(np.all(np.diff(x) > 0) for x, _ in pieces)


def test_a_bang_bang_control_with_a_zero_length_arc_is_re_flown(tmp_path):
    """The power-limited MLM answer written as samples with a jump at every node, one node three
    times (a zero-length arc): the re-flight accepts it and agrees with the piecewise-constant one."""
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text())
    sol = solve(load_problem(f), "mlm", progress=None)
    nodes, vals = np.asarray(sol.control["nodes"]), np.asarray(sol.control["values"])
    sn, sv = [], []
    for k in range(len(vals)):
        sn += [nodes[k], nodes[k + 1]]
        sv += [vals[k], vals[k]]
    sn.insert(10, sn[9])
    sv.insert(10, sv[9])
    samples = sol.with_(control={"kind": "samples", "interpolation": "linear", "nodes": sn,
                                 "values": np.asarray(sv).tolist()})
    rep = verify_solution(samples)
    assert rep["ok"] and rep["objective_rel_diff"] < 1e-9 and rep["max_target_residual"] < 1e-9


def test_non_finite_numbers_anywhere_in_a_file_are_bad_input(tmp_path, capsys):
    text = CIRCULARISE.format(objective="final_time", final="free = true")
    for where, bad in (("published", text + "[published]\nobjective = inf\n"),
                       ("constants.thrust", text.replace("thrust = 50.0", "thrust = nan"))):
        f = tmp_path / "bad.toml"
        f.write_text(bad)
        rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and where in err[0] and "finite" in err[0], err


def test_an_unknown_method_and_a_missing_piece_are_named():
    problem = load_problem(PROBLEMS_DIR / "power_T1.741.toml")
    with pytest.raises(ProblemError, match="method: unknown method 'mlmm'"):
        solve(problem, "mlmm", progress=None)
    text = CIRCULARISE.format(objective="fuel", final="free = true\nupper_h = 8.0")
    free_fuel = parse_problem(tomllib.loads(text), "fuel_free.toml", text)
    with pytest.raises(ProblemError, match="method: 'indirect' does not solve this problem: not built: minimum fuel "
                                           "with a free final time"):
        solve(free_fuel, "indirect", progress=None)


def test_a_cross_check_is_accepted_by_its_residual_not_its_stop():
    from lowthrust.indirect.mee import CROSS_CHECK_ACCEPT, MeeTransfer
    from lowthrust.indirect.shooting import ShootingResult

    z = np.array([1, 0, 0, 0, 0, 0, 5.0, -1.0])
    r = ShootingResult(z, np.zeros(7), 1.5e-12, "stalled", "", 10, 10)

    class T:
        s0 = 0.0

    assert not MeeTransfer.admissible(T, r)
    assert MeeTransfer.admissible(T, r, accept=CROSS_CHECK_ACCEPT)
    assert not MeeTransfer.admissible(T, ShootingResult(z, np.zeros(7), 1e-6, "stalled", "", 1, 1),
                                      accept=CROSS_CHECK_ACCEPT)
    assert math.isclose(CROSS_CHECK_ACCEPT, 1e-9)


def test_minimum_time_with_the_node_free_is_solved_by_the_indirect_method(tmp_path):
    """An inclination target without its node (a derived target ``i``): the indirect method takes
    it (the transversality condition from the projection onto the end manifold, not typed), auto's
    answer is its extremal, below the direct grid optimum, the node left free and the target met in
    the shared verifier's re-flight."""
    f = _orbit_change(tmp_path, "leo", LEO, LEO_TARGET)
    problem = load_problem(f)
    assert "i" in problem.targets and "ix" not in problem.targets
    _exact_and_verified(problem)


def test_minimum_time_with_j2_is_solved_by_the_indirect_method(tmp_path):
    """The same transfer with J2: the indirect method's twin carries the same J2 term (its costate
    equations by differentiation), and the shared verifier re-flies it with its own J2."""
    f = _orbit_change(tmp_path, "leo_j2", LEO, LEO_TARGET, constants="\nj2 = true")
    problem = load_problem(f)
    assert problem.constants["j2"] > 1e-3
    sol = _exact_and_verified(problem)
    assert sol.to_dict()["constants"]["j2"] == problem.constants["j2"]


def _exact_and_verified(problem):
    """auto on a node-free LEO raise: the indirect extremal, below the direct one, verified."""
    sol = solve(problem, progress=None)
    assert sol.converged and sol.extra["auto"]["chosen"] == "indirect", sol.message
    direct = next(o for o in sol.others if o.extra.get("auto_candidate") == "direct")
    assert sol.objective["value"] < direct.objective["value"]
    d = json.loads(json.dumps(sol.to_dict()))
    assert d["derived_targets"]["i"] == pytest.approx(math.radians(27.5))
    rep = shared_verifier().check(d, 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9
    # the node is free: the final node differs from the initial one
    ix, iy = sol.final_state[3], sol.final_state[4]
    assert abs(math.atan2(iy, ix)) > 1e-4
    return sol


def test_without_a_verified_direct_answer_the_indirect_stage_has_no_time_budget(monkeypatch):
    """The budget of the indirect stage stands beside a verified direct answer only: here the direct
    stage hands back the file's guess flown (it misses the target), and the indirect stage, with a
    budget that would stop it at once, runs to its end and gives the answer."""
    from lowthrust import solvers

    solvers._load_builtin()
    monkeypatch.setitem(solvers.SOLVERS, "mlm", lambda p, init=None, progress=None, **o: solvers.fly_problem(p))
    sol = solve(load_problem(PROBLEMS_DIR / "power_T1.741.toml"), "auto", progress=None, indirect_time_factor=1e-9,
                indirect_min_seconds=0.0)
    direct, indirect = sol.extra["auto"]["stages"]
    assert direct["stage"] == "direct" and not direct["verified"], direct
    assert indirect["stage"] == "indirect" and indirect["verified"] and indirect["chosen"], indirect
    assert sol.converged and sol.method == "indirect"


def test_the_indirect_stage_stops_at_its_time_budget_and_the_direct_answer_stands(tmp_path):
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text())
    sol = solve(load_problem(f), "auto", progress=None, indirect_time_factor=1e-9, indirect_min_seconds=0.0)
    assert sol.converged and sol.method == "mlm"
    stopped = sol.extra["auto"]["stages"][1]
    assert stopped["stage"] == "indirect" and stopped["status"] == "stopped" and "time budget" in stopped["error"]
    with pytest.raises(ProblemError, match="solver.auto.no_such_option"):
        solve(load_problem(f), "auto", progress=None, no_such_option=1)


def test_the_time_budget_counts_processor_time_not_the_wall_clock():
    """A stage waiting on a busy machine (here: asleep) does not spend its budget; computing does.
    Fails on a wall-clock budget, which stopped the indirect stage earlier in its work when the
    tests ran on both cores, so that the answer depended on the machine's load."""
    import time

    from lowthrust._base import StageBudgetSpent
    from lowthrust.pipeline.auto import budgeted

    lines = []
    say = budgeted(lines.append, 0.3)
    time.sleep(0.6)
    say("after waiting")  # 0.6 s of wall clock, almost no processor time
    c = time.process_time()
    while time.process_time() - c < 0.4:
        pass
    with pytest.raises(StageBudgetSpent, match="processor time"):
        say("after computing")
    assert lines == ["after waiting", "after computing"]


def test_every_layer_word_maps_to_a_status_through_one_table():
    from lowthrust.solution import status_of

    assert status_of("converged") is Status.CONVERGED and status_of("reached") is Status.CONVERGED
    assert status_of("stalled") is Status.NOT_CONVERGED and status_of("fold") is Status.NOT_CONVERGED
    assert status_of("integration_failed") is Status.INTEGRATION_FAILED
    assert status_of("box_collapsed") is Status.BOX_COLLAPSED
    assert status_of("a word nobody wrote") is Status.NOT_CONVERGED  # never silently converged


def test_every_stage_failing_is_one_line_and_exit_1(tmp_path, monkeypatch, capsys):
    from lowthrust.pipeline import auto as auto_mod

    monkeypatch.setattr(auto_mod, "_stage", lambda label, fn, say, records: (
        records.append({"stage": label, "status": "failed", "error": "FloatingPointError: a stage that breaks",
                        "seconds": 0.0, "verified": False}), None)[1])
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text().replace('method = "mlm"', ""))
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "every stage of auto failed" in err[0] and "a stage that breaks" in err[0]


def test_problem_from_dict_of_something_else_is_a_problem_error():
    from lowthrust import problem_from_dict

    with pytest.raises(ProblemError, match="data: expected a dictionary of tables"):
        problem_from_dict(None)
    with pytest.raises(ProblemError, match="got list"):
        problem_from_dict([1, 2])


def test_a_newton_phase_that_ends_worse_is_not_kept(tmp_path):
    """Minimum fuel in 5.35 h on a 60 s grid (1068 control variables, inside the Newton phase's
    reach): the LP iteration stops feasible at 20.3621 kg with a KKT residual of 4.4e-3; the Newton
    phase ends at no KKT point, 20.4804 kg and residuals of 2.7e-6 (which were written, not_feasible);
    the LP's point stands, converged."""
    f = _circularise(tmp_path, "fuel", "value_h = 5.35")
    f.write_text(f.read_text().replace("step = 120.0", "step = 60.0"))
    sol = solve(load_problem(f), "mlm", progress=None)
    assert sol.converged, sol.message
    assert sol.objective["value"] < 20.3622 and sol.verification["max_target_residual"] < 1e-9


def test_a_nan_in_what_rides_along_is_written_as_null_not_lost(tmp_path):
    f = tmp_path / "power.toml"
    f.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text())
    sol = solve(load_problem(f), "mlm", progress=None)
    odd = sol.with_extra(failed_step={"residual": float("nan")}).with_(
        trajectory={**sol.trajectory, "hamiltonian": [1.0, float("inf")]})
    d = json.loads(odd.save(tmp_path / "s.json").read_text())
    assert d["extra"]["failed_step"]["residual"] is None and d["trajectory"]["hamiltonian"] == [1.0, None]
    assert d["objective"]["value"] == sol.objective["value"]
    with pytest.raises(ValueError, match="not finite"):  # never a NaN where the verifier reads
        sol.with_(final_state=[float("nan")] * 4).save(tmp_path / "bad.json")


def test_a_leo_raise_with_a_10_degree_plane_change_at_50_newton(tmp_path):
    """6878 -> 7878 km circular with 10 deg of inclination at 50 N (6.1 revolutions): the direct
    stage stops not_stationary (residual 4.9e-3) from the Q-law's flight; the indirect stage from its
    costates reaches the minimum (10.879448 h, 2 % below Edelbaum's averaged 11.1 h), verified."""
    f = _orbit_change(tmp_path, "leo10", "a_km = 6878.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0",
                      "a_km = 7878.0\ne = 0.0\ni_deg = 38.5\nraan_deg = 0.0")
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert rc == 0 and d["status"] == "converged" and d["extra"]["auto"]["chosen"] == "indirect"
    assert abs(d["objective"]["value"] / 3600 - 10.879448) < 1e-5
    rep = shared_verifier().check(d, 1e-12)
    assert rep["max_target_residual"] < 1e-8


def test_a_circularisation_in_less_than_a_revolution_keeps_the_indirect_optimum(tmp_path):
    """7000 x 7500 km circularised at 7500 km, 50 N (0.68 revolutions; `benchmarks/auto_scan.py`'s
    ``circularise_time(50.0, 7500.0)``): the indirect stage's free-end optimum, 4236.23013 s, lies
    beside a fold of the fixed-end family and was classed an inflection; its end search then
    called the traced upper edge (2.81 h) a possible shorter transfer (at_search_edge), and auto
    kept the direct answer, 4236.9017 s, 1.6e-4 above. Now the answer is the indirect stage's."""
    f = _orbit_change(tmp_path, "circ7500", "rp_km = 7000.0\nra_km = 7500.0\ni_deg = 0.0",
                      "a_km = 7500.0\ne = 0.0\ni_deg = 0.0")
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert rc == 0 and d["status"] == "converged" and d["extra"]["auto"]["chosen"] == "indirect"
    direct = next(r for r in d["extra"]["auto"]["stages"] if r["stage"] == "direct")
    assert d["objective"]["value"] < direct["objective"]
    assert d["objective"]["value"] == pytest.approx(4236.23013, rel=1e-8)
    rep = shared_verifier().check(d, 1e-12)
    assert rep["max_target_residual"] < 1e-8


@pytest.mark.slow
def test_a_leo_raise_with_a_20_degree_plane_change_keeps_the_indirect_answer(tmp_path, measured):
    """6878 -> 7878 km circular with 20 deg of inclination at 5 N (108 revolutions, 600 s steps,
    `benchmarks/auto_scan.py`'s family): the indirect stage's shortest extremal, 743693.69 s, 2.5 %
    below the direct answer (762669.54 s) and 0.9 % below Edelbaum's averaged 750735 s, was lost:
    its 2^16 control samples went to the smooth arcs at 1e-10, while at the late revolutions'
    nodes the thrust, almost normal to the plane, turns over in ~40 s; re-flown it missed `iy` by
    1.1e-5 and auto kept the direct answer. Now the last samples go to the worst intervals first:
    re-flown to 5.8e-8, the answer is the indirect stage's (541 s)."""
    f = _orbit_change(tmp_path, "leo20", "a_km = 6878.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0",
                      "a_km = 7878.0\ne = 0.0\ni_deg = 48.5\nraan_deg = 0.0")
    f.write_text(f.read_text().replace("thrust = 50.0", "thrust = 5.0").replace("step = 120.0", "step = 600.0"))
    rc = cli_main(["solve", str(f), "--out", str(tmp_path / "o"), "--no-plots"])
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert rc == 0 and d["status"] == "converged" and d["extra"]["auto"]["chosen"] == "indirect"
    direct = next(r for r in d["extra"]["auto"]["stages"] if r["stage"] == "direct")
    assert d["objective"]["value"] < 0.98 * direct["objective"]
    assert d["objective"]["value"] == pytest.approx(743693.69, rel=1e-6)
    rep = shared_verifier().check(d, 1e-12)
    assert rep["max_target_residual"] < 1e-6, measured("LEO 20 deg at 5 N: re-flown miss", rep["max_target_residual"],
                                                       1e-6)


def test_a_leo_raise_at_5_newton_mlm_from_closer_guidance_then_the_end_search(tmp_path):
    """6878 -> 7878 km circular with 10 deg of inclination at 5 N (~62 revolutions, 600 s steps):
    the Q-law's stop at its tolerance 1e-2 leaves ~0.8 deg of inclination (196 m/s, 10 % of the
    flight), and the MLM from that flight stopped not_stationary at residual 7.7e-3 (its box
    collapsed). The guidance now flies on to 1e-3 (0.9 % left) and the MLM converges, within 3 %
    of the exact minima the indirect stage finds (109.797910 h at 61.16 revolutions from this
    MLM answer; 109.711005 h from another grid optimum: the shortest known, the bound below)."""
    f = _orbit_change(tmp_path, "leo5", "a_km = 6878.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0",
                      "a_km = 7878.0\ne = 0.0\ni_deg = 38.5\nraan_deg = 0.0")
    f.write_text(f.read_text().replace("thrust = 50.0", "thrust = 5.0").replace("step = 120.0", "step = 600.0"))
    rc = cli_main(["solve", str(f), "--method", "mlm", "--out", str(tmp_path / "o"), "--no-plots"])
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert rc == 0 and d["status"] == "converged"
    guidance = next(c for c in d["extra"]["chain"] if c["stage"] == "qlaw")
    first, second = guidance["tolerance_refined"][:2]
    assert first["tolerance"] == 1e-2 and first["kept"] and first["hours_left_estimate"] > 0.05 * first["hours"]
    assert second["tolerance"] == 1e-3 and second["hours_left_estimate"] < 0.05 * second["hours"]
    assert 109.711005 <= d["objective"]["value"] / 3600 < 1.03 * 109.711005
    rep = shared_verifier().check(d, 1e-12)
    assert rep["max_target_residual"] < 1e-8
    # the indirect method from it: its end search stalls early at the continuations' rtol 1e-9 (one
    # minimum, 109.7979 h, was all it found), traces the family at 1e-11: 5 minima, the shortest
    rc = cli_main(["solve", str(f), "--method", "indirect", "--init", str(tmp_path / "o" / "solution.json"),
                   "--out", str(tmp_path / "i"), "--no-plots"])
    d = json.loads((tmp_path / "i" / "solution.json").read_text())
    search = d["extra"]["global_search"]
    minima = sorted(r["final_time_hours"] for r in search["stationary"] if r["kind"] == "minimum")
    assert rc == 0 and d["status"] == "converged" and search["continuation_rtol"] < 1e-9
    assert len(minima) >= 4 and d["objective"]["value"] / 3600 == pytest.approx(minima[0], abs=1e-6)
    assert d["objective"]["value"] / 3600 == pytest.approx(109.711006, abs=2e-6)
    # (its control re-flown from cubic samples over 62 revolutions: 9.3e-9 measured)
    assert shared_verifier().check(d, 1e-12)["max_target_residual"] < 1e-7


def test_the_delta_v_left_is_edelbaums_for_small_differences(tmp_path):
    """`forms.remaining_delta_v`: a size change alone is the difference of circular speeds, a plane
    change alone pi/2 v per radian (the node's direction counts: a node moved at fixed inclination
    is a plane change too), an eccentricity change half the circular speed per unit."""
    from lowthrust.problem.forms import remaining_delta_v

    p = load_problem(_orbit_change(tmp_path, "leo",
                                   "a_km = 7000.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0",
                                   "a_km = 7000.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0"))
    mu, names = p.constants["mu"], p.model.state_names
    v = math.sqrt(mu / 7.0e6)

    def state(a=7.0e6, ex=0.0, i_deg=28.5, raan_deg=0.0):
        t = math.tan(math.radians(i_deg) / 2)
        st = {"p": a * (1 - ex * ex), "ex": ex, "ey": 0.0, "ix": t * math.cos(math.radians(raan_deg)),
              "iy": t * math.sin(math.radians(raan_deg)), "l": 0.0, "m": 1000.0, "t": 0.0}
        return [st[n] for n in names]

    assert remaining_delta_v(p, state()) == pytest.approx(0.0, abs=1e-9)
    assert remaining_delta_v(p, state(a=7.1e6)) == pytest.approx(v - math.sqrt(mu / 7.1e6), rel=1e-12)
    assert remaining_delta_v(p, state(i_deg=29.5)) == pytest.approx(0.5 * math.pi * v * math.radians(1.0), rel=1e-9)
    assert remaining_delta_v(p, state(ex=0.01)) == pytest.approx(0.5 * v * 0.01, rel=1e-12)  # same a
    # the node moved by 2 deg at 28.5 deg: the angle between the planes is 2 asin(sin(i) sin(1 deg))
    angle = 2 * math.asin(math.sin(math.radians(28.5)) * math.sin(math.radians(1.0)))
    assert remaining_delta_v(p, state(raan_deg=2.0)) == pytest.approx(0.5 * math.pi * v * angle, rel=1e-9)


def test_a_problem_variant_is_validated_again_and_a_solution_reprs_in_one_line():
    """Issue 25's rough edges: ``Problem.with_`` (a variant without editing a dict) and a one-line
    ``repr`` of a Solution (its fields hold the whole trajectory)."""
    p = load_problem(PROBLEMS_DIR / "power_T1.741.toml")
    q = p.with_({"final.value": 2.0})
    assert q.final.value == 2.0 and p.final.value == 1.741 and q.text != p.text
    with pytest.raises(ProblemError, match="constants.nope: unknown key"):
        p.with_(**{"constants.nope": 1.0})
    with pytest.raises(ProblemError, match="final.value"):
        p.with_({"final.value": "soon"})
    sol = solve(q, "mlm", progress=None)
    text = repr(sol)
    assert "\n" not in text and len(text) < 300 and "converged" in text and "energy=" in text
    # what the numbers mean, in memory as in the file (not only after a save and a load)
    assert sol.units["objective"] == "AU^2/TU^3" and sol.units["r"] == "AU" and sol.central_body == "sun"
    assert (sol.objective.unit, sol.objective.name) == ("AU^2/TU^3", "energy")  # the objective carries its unit
    assert sol.objective.value == sol.objective["value"] and sol.to_dict()["objective"] == dict(sol.objective)
    assert sol.epoch == "2000-01-01T12:00:00.000000Z" and sol.frame == ""  # dimensionless: no frame
    geo = fly_problem(load_problem(PROBLEMS_DIR / "geo_3N_mee.toml"))
    assert (geo.units["p"], geo.central_body, geo.frame) == ("m", "earth", "icrf")
    # solved in the longitude form and written back in time: the units are the time model's
    mars = solve(load_problem(PROBLEMS_DIR / "earth_mars_2033.toml").with_({"control.step_d": 10.0}), "mlm",
                 progress=None)
    assert mars.units["p"] == "m" and mars.units["objective"] == "kg" and mars.frame == "ecliptic_j2000"


def test_a_direct_answer_outside_the_unit_ball_is_not_verified_and_not_chosen():
    """Quaternion minimum time with |p| <= 1: the MLM's box is the ball's bounding cube, where it
    reaches |p| = sqrt(3) and a time of 0.3824 (paper 000's T is 0.4513 at |p| <= 1). The re-flight
    flags the bound, auto answers the indirect extremal."""
    problem = load_problem(PROBLEMS_DIR / "quaternion_variant1_min_time.toml")
    sol = solve(problem, "auto", progress=None)
    assert sol.converged and sol.extra["auto"]["chosen"] == "indirect"
    assert sol.objective["value"] == pytest.approx(0.4512876821, rel=1e-9)
    direct = sol.extra["auto"]["stages"][0]
    assert not direct["verified"] and "exceeds its bound" in direct["not_verified"]
    assert sol.verification["control_bound_ok"] and sol.verification["max_control_norm"] <= 1 + 1e-9
