"""``lowthrust sweep``: parsing of --vary and sweep files, the warm-start order, and real sweeps on
Dask: an embedded cluster interrupted and resumed, and a real ``dask scheduler`` with two
``dask worker`` processes, one of them killed mid-sweep.

The Dask tests solve the power-limited problem (``problems/power_T1.741.toml``) over three target
radii. Each value is a new problem for the compiler, so each case pays an XLA compilation on a
cold cache; the three radii are the same in both tests so the second finds them in the
persistent compilation cache.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from conftest import PROBLEM_FILES, PROBLEMS_DIR, REPO, require_verifier
from lowthrust.cli import main
from lowthrust.problem.toml_text import dump_toml
from lowthrust.sweep import SweepError, load_sweep
from lowthrust.sweep.plan import COLD, Planner
from lowthrust.sweep.results import pareto_front
from lowthrust.sweep.spec import Case, parse_vary

POWER = PROBLEMS_DIR / "power_T1.741.toml"
GEO = PROBLEMS_DIR / "geo_3N_14deg.toml"
RADII = "target.r=1.45,1.5,1.52"


# ---------------------------------------------------------------------------------------------
# parsing


def test_parse_vary_lists_and_ranges():
    assert parse_vary("constants.thrust=1.5,3,6") == ("constants.thrust", [1.5, 3, 6])
    key, vals = parse_vary("constants.thrust=1.5:12:8")
    assert key == "constants.thrust" and vals == [1.5, 3.0, 4.5, 6.0, 7.5, 9.0, 10.5, 12.0]
    _, vals = parse_vary("constants.thrust=1:16:5:log")
    assert [round(v, 12) for v in vals] == [1.0, 2.0, 4.0, 8.0, 16.0]
    assert parse_vary("control.grid=fixed,scaled") == ("control.grid", ["fixed", "scaled"])


def test_grid_of_two_keys_and_types_follow_the_file():
    sw = load_sweep(POWER, ["final.value=1.741,2", "integrator.substeps=2:4:3"])
    assert len(sw.cases) == 6
    data = sw.case_data(sw.cases[-1])
    assert data["final"]["value"] == 2.0 and isinstance(data["final"]["value"], float)
    assert data["integrator"]["substeps"] == 4 and isinstance(data["integrator"]["substeps"], int)
    assert sw.cases[-1].index == (1, 2)
    # the case's text is a problem file that reads back as exactly its dictionary
    text = sw.case_text(sw.cases[-1])
    assert tomllib.loads(text) == data


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=lambda p: p.stem)
def test_problem_dictionaries_round_trip_through_dump_toml(path):
    data = tomllib.loads(path.read_text())
    assert tomllib.loads(dump_toml(data)) == data


@pytest.mark.parametrize("vary, words", [
    (["constants.thrusts=1,2"], ["constants.thrusts", "unknown key", "thrust"]),
    (["constants.thrust=fast,slow"], ["constants.thrust", "expected a number"]),
    (["constants.thrust=1:2:0"], ["constants.thrust", "empty range"]),
    (["constants.thrust=3:3:4"], ["constants.thrust", "empty range"]),
    (["constants.thrust=-1,2"], ["constants.thrust", "positive"]),
    (["constants.thrust="], ["constants.thrust", "no values"]),
    (["integrator.substeps=1.5"], ["integrator.substeps", "integer"]),
    (["constants.thrust"], ["KEY=VALUES"]),
    (["constants.thrust=1,1"], ["given twice"]),
    (["published.objective=1,2"], ["published.objective", "changes nothing that is solved"]),
    (["name=a,b"], ["name", "changes nothing that is solved"]),
])
def test_bad_vary_is_one_line_exit_2(vary, words, capsys):
    argv = ["sweep", str(GEO)] + [a for v in vary for a in ("--vary", v)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def test_sweep_file_names_its_problem(tmp_path):
    f = tmp_path / "thrust.toml"
    f.write_text(f'[sweep]\nproblem = "{GEO.as_posix()}"\nmethod = "mlm"\ntimeout = 600\nchains = 2\n'
                 '[sweep.vary]\n"constants.thrust" = { start = 1.5, stop = 12.0, num = 8 }\n')
    sw = load_sweep(f)
    assert sw.keys == ["constants.thrust"] and len(sw.cases) == 8 and sw.timeout == 600 and sw.chains == 2
    assert sw.case_data(sw.cases[0])["constants"]["thrust"] == 1.5
    # the command line overrides the file's values
    assert [c.values[0] for c in load_sweep(f, ["constants.thrust=2,4"]).cases] == [2.0, 4.0]
    # a problem file may carry its own [sweep] table
    g = tmp_path / "inline.toml"
    g.write_text(POWER.read_text() + '\n[sweep.vary]\n"final.value" = [1.741, 2.0]\n')
    assert [c.values for c in load_sweep(g).cases] == [(1.741,), (2.0,)]
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nproblem = "x.toml"\nworkers = 3\n')
    with pytest.raises(SweepError, match="sweep.workers: unknown key"):
        load_sweep(bad)


# ---------------------------------------------------------------------------------------------
# the order of the cases


def _cases(n):
    return [Case(f"c{i}", (i,), (i,)) for i in range(n)]


def _run(planner, outcome, slots=2):
    log = []
    while not planner.done():
        work = planner.next_work(slots)
        assert work, "the planner stalled with cases unfinished"
        for name, src in work:
            ok = outcome(name, src)
            log.append((name, src, ok))
            planner.finished(name, ok)
    return log


def test_every_case_starts_from_a_solved_neighbour():
    log = _run(Planner(_cases(8), chains=2), lambda n, s: True)
    solved = set()
    for name, src, _ in log:
        i = int(name[1:])
        if src == COLD:
            assert name in ("c2", "c6")  # the middles of the two blocks
        else:
            assert src in solved and abs(int(src[1:]) - i) == 1, (name, src)
        solved.add(name)
    assert len(solved) == 8


def test_a_failed_case_is_retried_from_another_neighbour_then_cold():
    # c3 fails from c4; it must then try c2 (its other neighbour, once solved) and last start cold
    tries = []

    def outcome(name, src):
        if name == "c3":
            tries.append(src)
            return src == COLD
        return True

    planner = Planner(_cases(8), chains=1)  # seed c4
    _run(planner, outcome, slots=1)
    assert tries == ["c4", "c2", COLD] and planner.cases["c3"].state == "done"


def test_a_case_failing_everywhere_is_recorded_and_the_rest_finish():
    planner = Planner(_cases(5), chains=1, attempts=3)
    log = _run(planner, lambda n, s: n != "c1", slots=1)
    assert planner.cases["c1"].state == "failed" and len([x for x in log if x[0] == "c1"]) == 3
    assert all(planner.cases[f"c{i}"].state == "done" for i in (0, 2, 3, 4))


def _grid(n, m):
    return [Case(f"c{i}{j}", (i, j), (i, j)) for i in range(n) for j in range(m)]


def _polish_run(planner, solve, slots=2):
    """Drive the polish as the engine does: ``solve(name, source) -> (ok, objective)``."""
    planner.start_polish(dict(planner.objective_seen))
    log = []
    while True:
        work = planner.polish_work(slots)
        if not work:
            assert not planner.polishing()
            return log
        for name, src, _version in work:
            ok, obj = solve(name, src)
            log.append((name, src, planner.polished(name, ok, obj)))


@pytest.mark.parametrize("chains", [1, 2, 3])
def test_the_polish_spreads_the_better_basin_whatever_the_order(chains):
    """A 3 x 4 grid with two basins: the good one (objective 1 + 0.01 (i + j)) is reached only at
    the corner c00 or from a case already in it, every other start lands in the bad one (2.0).
    Whatever the sweep's order (1, 2 or 3 chains), the polish leaves every case in the good basin,
    each attempt from a solved neighbour one step along one key, at most 2 per neighbour."""
    basin = {}

    def solve(name, src):
        good = name == "c00" or basin.get(src) == "good"
        basin[name] = "good" if good else "bad"
        i, j = int(name[1]), int(name[2])
        return True, (1.0 + 0.01 * (i + j)) if good else 2.0

    planner = Planner(_grid(3, 4), chains=chains)
    planner.objective_seen = {}

    def outcome(name, src):
        ok, obj = solve(name, src)
        planner.objective_seen[name] = obj
        return ok

    _run(planner, outcome)
    assert any(b == "bad" for b in basin.values())  # the sweep alone leaves the bad basin somewhere
    log = _polish_run(planner, solve)
    assert all(b == "good" for b in basin.values()), basin
    assert all(abs(planner.objective[n] - (1.0 + 0.01 * (int(n[1]) + int(n[2])))) < 1e-15 for n in basin)
    for name, src, _ in log:
        a, b = planner.cases[name].index, planner.cases[src].index
        assert sum(abs(x - y) for x, y in zip(a, b)) == 1, (name, src)
    for name, st in planner.cases.items():
        nbrs = len(list(planner._axis_neighbours(st.index)))
        assert sum(1 for n, _, _ in log if n == name) <= 2 * nbrs


def test_the_polish_passes_on_only_gains_beyond_the_solvers_tolerance():
    """Every re-solve returns 1e-5 less than the case had (a local method's stopping tolerance, not
    another basin): each lower answer is kept, but none is a new start, so each case is tried once
    from each neighbour it did not start from, and the polish ends."""
    planner = Planner(_grid(3, 3), chains=1)
    _run(planner, lambda n, s: True, slots=1)
    planner.objective_seen = dict.fromkeys(planner.cases, 1.0)
    log = _polish_run(planner, lambda n, s: (True, planner.objective[n] * (1 - 1e-5)), slots=1)
    assert all(kept for _, _, kept in log)
    expected = sum(sum(1 for o in planner._axis_neighbours(st.index) if o.name not in st.tried)
                   for st in planner.cases.values())
    assert len(log) == expected
    # a failed case is a target too, of a neighbour's new answer (the old one failed it already)
    p2 = Planner(_grid(1, 3), chains=1)
    _run(p2, lambda n, s: n != "c02", slots=1)
    assert p2.cases["c02"].state == "failed"
    p2.objective_seen = {"c00": 1.0, "c01": 1.0}
    log = _polish_run(p2, lambda n, s: (True, 0.5), slots=1)
    assert log[0] == ("c01", "c00", True) and ("c02", "c01", True) in log
    assert p2.cases["c02"].state == "done"


def test_pareto_front():
    pts = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (2.5, 3.0)]
    assert pareto_front(pts) == [0, 1, 3]


# ---------------------------------------------------------------------------------------------
# the solver process of a worker: time limit and bad input, without Dask


def test_solver_process_enforces_the_time_limit():
    from lowthrust.sweep.worker import Pool, run_on_child

    # a case that takes far longer than its 1 s limit on any machine (the GEO transfer's MLM: tens of
    # seconds; the planar power case once used here solves within the second on a fast machine)
    sw = load_sweep(GEO, ["constants.thrust=3"])
    case = sw.cases[0]
    req = {"kind": "solve", "problem": sw.case_data(case), "path": str(GEO), "text": sw.case_text(case),
           "method": "mlm", "case": case.name, "values": {"constants.thrust": 3.0}, "source": COLD, "attempt": 1,
           "hash": "x", "timeout": 1.0, "plots": False, "init": None}
    pool = Pool()
    try:
        bad = run_on_child({**req, "method": "no-such-method", "timeout": 120.0}, pool)
        assert bad["status"] == "crashed" and "no-such-method" in bad["message"]
        t0 = time.perf_counter()
        resp = run_on_child(req, pool)
        assert resp["status"] == "timeout" and "1 s" in resp["message"], resp
        assert time.perf_counter() - t0 < 15
    finally:
        pool.shutdown()


def test_pinned_workers_run_their_solver_on_a_core_of_their_own():
    """--pin-cores: worker k's solver process is bound to core cpus[k % len(cpus)] before JAX starts
    (XLA sizes its thread pools from the cores the process may use)."""
    from types import SimpleNamespace

    from lowthrust.sweep.engine import pinned_cores
    from lowthrust.sweep.worker import SolverPlugin

    cpus = sorted(os.sched_getaffinity(0))
    plugin = SolverPlugin(cpus)
    workers = [SimpleNamespace(name=k, state=SimpleNamespace(nthreads=1)) for k in range(len(cpus) + 1)]
    try:
        for w in workers:
            plugin.setup(w)
        for k, w in enumerate(workers):
            child = w._lowthrust_pool.take()
            child.wait_ready()
            assert os.sched_getaffinity(child.proc.pid) == {cpus[k % len(cpus)]}
            w._lowthrust_pool.give(child)
        # auto pins when the workers are at least the cores; unpinned, the machine's cores
        assert pinned_cores("auto", len(cpus)) == cpus and pinned_cores("no", len(cpus)) is None
        assert pinned_cores("auto", len(cpus) - 1) is None if len(cpus) > 1 else True
        assert pinned_cores("yes", 1) == cpus
        free = SimpleNamespace(name=0, state=SimpleNamespace(nthreads=1))
        SolverPlugin().setup(free)
        assert free._lowthrust_pool.cpu is None
        free._lowthrust_pool.shutdown()
    finally:
        for w in workers:
            plugin.teardown(w)


def test_pin_cores_yes_with_a_scheduler_is_one_line_exit_2(capsys):
    assert main(["sweep", str(GEO), "--vary", "constants.thrust=3,6", "--pin-cores", "yes",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--pin-cores" in err and "Traceback" not in err, err


# ---------------------------------------------------------------------------------------------
# real sweeps


def _env():
    env = dict(os.environ, PYTHONPATH=str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""),
               MPLBACKEND="Agg")
    return env


def _check_case(folder: Path, shared: Path | None):
    """Every finished case: converged, re-verified by lowthrust's verifier and the shared one."""
    from lowthrust.solution import load_solution, verify_solution

    sol = load_solution(folder / "solution.json")
    assert sol.status == "converged", folder
    rep = verify_solution(sol)
    assert rep["ok"] and rep["max_target_residual"] < 1e-6 and rep["objective_rel_diff"] < 1e-6, (folder, rep)
    if shared is not None:
        r = subprocess.run([sys.executable, str(shared), str(folder / "solution.json")], capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, (folder, r.stdout[-2000:], r.stderr[-2000:])
    return sol


def _shared():
    """The shared verifier, or None (then only lowthrust's verifier checks, and a warning says so)."""
    try:
        return require_verifier()
    except pytest.skip.Exception as exc:
        import warnings

        warnings.warn(f"only lowthrust's verifier checks this sweep: {exc}", stacklevel=2)
        return None


def _wait_for(pred, timeout, what, proc=None):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the sweep ended (exit {proc.returncode}) before {what}")
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_sweep_interrupted_then_resumed(tmp_path):
    """Warm-started sweep on the embedded cluster, interrupted after its first case, run again:
    the finished case is skipped (not re-solved), the others start from it; all verified."""
    out = tmp_path / "sweep"
    # one worker, one chain: the cases run one after another, so the interrupt sent when the first
    # is written finds the second running (with two workers and compiled code on disk both others
    # finished within the interrupt's latency)
    cmd = [sys.executable, "-m", "lowthrust.cli", "sweep", str(POWER), "--vary", RADII, "--chains", "1",
           "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seed = out / "target.r=1.5" / "solution.json"
    try:
        _wait_for(seed.exists, 240, "the first case finished", proc)
        proc.send_signal(signal.SIGINT)  # one Ctrl-C (it once got absorbed inside Dask's waits)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (stdout, stderr)
    finished = sorted(p.parent.name for p in out.glob("*/solution.json"))
    assert "target.r=1.5" in finished and len(finished) < 3, finished
    mtimes = {n: (out / n / "solution.json").stat().st_mtime_ns for n in finished}

    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    print(stdout, r.stdout)
    assert r.returncode == 0, (r.stdout, r.stderr)
    for n in finished:
        assert f"{n}: finished before, verified; skipped" in r.stdout, r.stdout
        assert (out / n / "solution.json").stat().st_mtime_ns == mtimes[n], f"{n} was written again"
    shared = _shared()
    sources = {}
    for n in ("target.r=1.45", "target.r=1.5", "target.r=1.52"):
        sol = _check_case(out / n, shared)
        sources[n] = sol.extra["sweep"]["source"]
        assert (out / n / "solution_trajectory.png").is_file()
    assert sources == {"target.r=1.45": "target.r=1.5", "target.r=1.5": COLD, "target.r=1.52": "target.r=1.5"}
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [row["target.r"] for row in table] == [1.45, 1.5, 1.52]
    assert all(row["status"] == "converged" and math.isfinite(row["objective"]) for row in table)
    assert [row["resumed"] for row in table] == [n in finished for n in ("target.r=1.45", "target.r=1.5",
                                                                         "target.r=1.52")]
    # each solved case says what it compiled: the cases share one structure, and the one solved after
    # another in the same process (or after the first run) compiles nothing
    solved_here = [row for row in table if not row["resumed"]]
    assert all(isinstance(row["programs_compiled"], int) and row["programs_compiled"] >= 0
               and row["programs_from_cache"] >= 0 for row in solved_here), solved_here
    # the first case a process solves makes programs (from the cache or compiled): the counting works
    assert max(row["programs_compiled"] + row["programs_from_cache"] for row in solved_here) > 0, solved_here
    if len(solved_here) >= 2 or os.environ.get("LOWTHRUST_CACHE") != "":  # the second in-process, or a cache
        assert 0 in [row["programs_compiled"] for row in solved_here], solved_here
    # the energy needed grows with the radius to reach
    assert table[0]["objective"] < table[1]["objective"] < table[2]["objective"]
    assert (out / "results.csv").read_text().count("\n") == 4
    assert (out / "objective_vs_target.r.png").is_file()
    print(f"resumed sweep: {wall:.1f} s")


def _start(cmd, log):
    return subprocess.Popen(cmd, env=_env(), stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def test_sweep_on_a_real_cluster_survives_a_killed_worker(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on localhost; the sweep runs through
    ``--scheduler``; one worker is killed (SIGKILL) while it solves a case: every case still
    finishes, converged and verified, all of them on the surviving worker."""
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched_file = tmp_path / "scheduler.json"
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "w1", "w2")]
    procs = [_start(dask + ["--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                            str(sched_file)], logs[0])]
    try:
        _wait_for(sched_file.exists, 60, "the scheduler file")
        address = json.loads(sched_file.read_text())["address"]
        for i in (1, 2):
            procs.append(_start([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                 "--no-nanny", "--host", "127.0.0.1", "--name", f"w{i}", "--memory-limit", "0"],
                                logs[i]))
        out = tmp_path / "sweep"
        # GEO cases, seeded at 3 N (about 190 MLM iterations) and 12 N (about 40): the 12 N seed ends
        # seconds before the other, whose worker is then killed mid-solve (planar cases of a second
        # each ended together on a fast machine, and the victim was idle)
        cmd = [sys.executable, "-m", "lowthrust.cli", "sweep", str(GEO), "--vary", "constants.thrust=3,6,12",
               "--chains", "2", "--seed-at", "first", "--set", "solver.mlm.stationarity_tolerance=0.01",
               "--scheduler", address, "--out", str(out), "--no-plots"]
        sweep = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _wait_for(lambda: any(out.glob("*/solution.json")), 600, "a first case", sweep)
            done = list(out.glob("*/solution.json"))
            assert len(done) == 1, done  # the other seed is still being solved: the victim is busy
            first = done[0]
            winner = json.loads(first.read_text())["extra"]["sweep"]["worker"]
            victim = {"w1": procs[1], "w2": procs[2]}["w2" if winner == "w1" else "w1"]
            os.kill(victim.pid, signal.SIGKILL)
            stdout, stderr = sweep.communicate(timeout=600)
        finally:
            if sweep.poll() is None:
                sweep.kill()
        print(stdout)
        assert sweep.returncode == 0, (stdout, stderr)
        shared = _shared()
        for n in ("constants.thrust=3", "constants.thrust=6", "constants.thrust=12"):
            sol = _check_case(out / n, shared)
            assert sol.extra["sweep"]["worker"] == winner, (n, sol.extra["sweep"])
        assert stdout.count("converged (") == 3, stdout
        # the lost worker is said, with the case Dask reran, and counted in the table
        assert re.search(r"sweep: worker tcp://127\.0\.0\.1:\d+ lost; Dask reruns constants\.thrust=\d+ on another "
                         r"worker", stdout), stdout
        import pyarrow.parquet as pq

        table = pq.read_table(out / "results.parquet").to_pylist()
        assert sum(r["workers_lost"] or 0 for r in table) == 1, [(r["case"], r["workers_lost"]) for r in table]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        for f in logs:
            f.close()


def test_table_and_plots_of_a_two_key_grid(tmp_path):
    """Synthetic rows of a 3 x 3 grid with one failed case: the table holds every row, the plots
    are the objective against each key, the contour and the fuel-time front."""
    import pyarrow.parquet as pq

    from lowthrust.sweep.results import write_plots, write_table

    keys, values = ["constants.thrust", "initial.m"], [[1.0, 2.0, 4.0], [1000.0, 1500.0, 2000.0]]
    rows = []
    for T in values[0]:
        for m in values[1]:
            tof = m / T * 100.0
            ok = not (T == 2.0 and m == 1500.0)
            rows.append({"case": f"T={T},m={m}", "constants.thrust": T, "initial.m": m,
                         "status": "converged" if ok else "timeout", "objective_name": "final_time",
                         "objective": tof if ok else None, "fuel": T * tof / 2e4 if ok else None,
                         "time_of_flight": tof if ok else None, "iterations": 10})
    paths = write_table(rows, keys, tmp_path)
    table = pq.read_table(paths[0]).to_pylist()
    assert len(table) == 9 and table[4]["status"] == "timeout" and table[4]["objective"] is None
    assert table[0]["constants.thrust"] == 1.0 and table[0]["initial.m"] == 1000.0
    plots = {p.name for p in write_plots(rows, keys, values, {"model": "mee_longitude"}, tmp_path)}
    assert plots == {"objective_vs_constants.thrust.png", "objective_vs_initial.m.png",
                     "contour_constants.thrust_initial.m.png", "pareto_fuel_time.png"}


def test_seeds_at_the_first_values_make_one_way_chains():
    log = _run(Planner(_cases(8), chains=2, seed_at="first"), lambda n, s: True)
    assert [(n, s) for n, s, _ in log if s == COLD] == [("c0", COLD), ("c4", COLD)]
    assert all(s == COLD or int(s[1:]) == int(n[1:]) - 1 for n, s, _ in log)  # every start from below


def _simulate(planner, cost, slots=2, cold=None):
    """Run a planner as the engine does, each case taking ``cost(name)`` time units on one of
    ``slots`` workers (``cold(name)`` when it starts cold, if given); returns the starts in order
    and the sweep's wall time."""
    clock, running, log = 0.0, [], []
    while not planner.done():
        for name, src in planner.next_work(slots - len(running)):
            log.append((name, src))
            running.append((clock + (cold(name) if cold and src == COLD else cost(name)), name))
        assert running, "the planner stalled with cases unfinished"
        running.sort()
        clock, name = running.pop(0)
        planner.finished(name, True)
    return log, clock


def test_an_idle_worker_splits_the_longest_chain_with_a_new_seed():
    # a thrust sweep: the low end costs most. Two one-way chains c0..c3, c4..c7; c0 alone is as
    # long as the whole second chain, so the second worker would idle while c1..c3 wait on c0
    def cost(name):
        return {"c0": 10.0, "c1": 5.0}.get(name, 2.0)

    log, wall = _simulate(Planner(_cases(8), chains=2, seed_at="first"), cost)
    colds = [n for n, s in log if s == COLD]
    assert colds[:2] == ["c0", "c4"] and len(colds) == 3, log
    assert all(s == COLD or int(s[1:]) == int(n[1:]) - 1 for n, s in log)  # still every start from below
    # without the split the chain c0 -> c1 -> c2 -> c3 takes 10 + 5 + 2 + 2 = 19
    assert wall < 19.0, wall
    # a run of two above a running head: the head's chain keeps the lower case (warm from it), the
    # new seed takes the upper one (the GEO thrust sweep's costs, in seconds: the split came when
    # the second chain ended at 58, the first chain's 3 N still running until 69)
    geo = {"c0": 45.0, "c1": 24.0, "c2": 12.0, "c3": 12.0, "c4": 28.0, "c5": 10.0, "c6": 10.0, "c7": 10.0}
    log, wall = _simulate(Planner(_cases(8), chains=2, seed_at="first"), geo.get)
    assert ("c3", COLD) in log and ("c2", "c1") in log, log
    assert wall == 81.0, wall  # c1 ends at 69, then c2 from it; c3 cold on the idle worker 58 - 70
    # a lone waiting case is not started cold: with equal costs the two chains never split
    log, _ = _simulate(Planner(_cases(8), chains=2, seed_at="first"), lambda n: 1.0)
    assert [n for n, s in log if s == COLD] == ["c0", "c4"]


def test_the_case_with_the_most_work_behind_it_starts_first():
    # the GEO thrust sweep's case times of 2026-12-23 (seconds, 14 deg, seeds 4.5 N = c2 and
    # 10.5 N = c6): when c2 is solved, c1 (3 N) is the only way to c0 (1.5 N, the costliest case),
    # while c3 and c4 are reached from both chains. In the order the cases got a neighbour, c4 went
    # first and c0 ended at 15.5; critical path first, c1 starts at once, c0 as soon as c1 is
    # solved, and the sweep takes its critical path c2 -> c1 -> c0, 5.3 + 2.4 + 6.6
    geo = {"c0": 6.6, "c1": 2.4, "c2": 5.3, "c3": 3.0, "c4": 1.9, "c5": 1.8, "c6": 2.8, "c7": 1.9}
    log, wall = _simulate(Planner(_cases(8), chains=2), geo.get)
    assert [n for n, s in log if s == COLD] == ["c2", "c6"], log
    assert log.index(("c1", "c2")) < log.index(("c3", "c2")) < log.index(("c0", "c1")), log
    assert wall == pytest.approx(5.3 + 2.4 + 6.6), wall
    # the 1 deg sweep of 2026-12-23: when c2 was solved, c1 led to c0 and c3 to c4, one case each;
    # counted alike the chain just extended upward went first (c3), c1 waited for the other
    # worker and the sweep took 91 s. With the sizes c1 goes first: 3 N with 1.5 N behind it
    sizes = {f"c{i}": 1.0 / (1.5 * (i + 1)) for i in range(8)}  # segments ~ 1 / thrust (the end rule)
    for weights, first in ((None, "c3"), (sizes, "c1")):
        planner = Planner(_cases(8), chains=2, sizes=weights)
        planner.mark_done("c2")
        planner.cases["c6"].state = "running"
        assert planner.next_work(1) == [(first, "c2")], weights


def test_with_sizes_a_blocks_seed_splits_its_work_in_two():
    # the GEO thrust sweep, 14 deg, 2026-12-23 (case totals in seconds, cold and warm): by count
    # the seeds are 4.5 N and 10.5 N and the chain 4.5 cold -> 3 -> 1.5 N is the critical path;
    # with the sizes of the end rule (~ 1 / thrust) the seeds are 3 N and 9 N: 3 N cold -> 1.5 N
    sizes = {f"c{i}": 1.0 / (1.5 * (i + 1)) for i in range(8)}
    cold = {"c0": 13.6, "c1": 7.0, "c2": 5.2, "c3": 4.1, "c4": 2.5, "c5": 2.5, "c6": 2.4, "c7": 2.6}
    warm = {"c0": 7.2, "c1": 2.5, "c2": 2.5, "c3": 3.2, "c4": 2.0, "c5": 1.9, "c6": 2.0, "c7": 2.1}
    log, by_count = _simulate(Planner(_cases(8), chains=2), warm.get, cold=cold.get)
    assert [n for n, s in log if s == COLD] == ["c2", "c6"] and by_count == pytest.approx(5.2 + 2.5 + 7.2)
    log, by_size = _simulate(Planner(_cases(8), chains=2, sizes=sizes), warm.get, cold=cold.get)
    assert [n for n, s in log if s == COLD] == ["c1", "c5"], log
    assert by_size < by_count and 7.0 + 7.2 <= by_size <= 14.3, log  # 3 N cold -> 1.5 N, the other worker's tail
    # equal sizes: the middle as before (the upper of two)
    assert [n for n, s in _simulate(Planner(_cases(8), chains=2, sizes=dict.fromkeys(sizes, 3.0)), warm.get)[0]
            if s == COLD] == ["c2", "c6"]


def test_expected_sizes_follow_the_files_end_rule():
    """The planner's sizes are the segments to the end the file's rule guesses: l_k - l0 =
    0.1689 / a0, so a case of half the thrust has twice the segments."""
    from lowthrust.sweep.engine import expected_sizes

    sw = load_sweep(PROBLEMS_DIR / "geo_3N_14deg.toml", ["constants.thrust=1.5:12:8"], [])
    sizes = expected_sizes(sw)
    n = [sizes[c.name] for c in sw.cases]
    assert n == sorted(n, reverse=True) and abs(n[0] / n[3] - 4.0) < 0.05, n  # 1.5 N against 6 N
