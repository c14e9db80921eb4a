"""Issue 14: what makes small problems fast, asserted as behaviour (the timings live in
``benchmarks/small_problems.py``):

- the command line answers ``--help``, ``--version`` and a usage error without importing NumPy or
  JAX, and rejects a bad planar problem file before importing JAX, with the same message as the
  full loader;
- a planar file is loaded without JAX into the same problem as with it;
- a second problem of the same structure (a sweep's next case) makes no new compiled functions
  and compiles nothing; a second process loads the traced programs instead of tracing them;
- the MLM's final Newton phase reaches the grid's own discrete optimum, computed independently
  (SciPy's SLSQP from the trivial guess with the exact gradients of the same discretisation), to
  1e-8 relative, and its Hessian is that of the flown map;
- ``solve`` / ``fly`` print the answer before the re-flight, and ``--no-plots`` writes no plot.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

import lowthrust as lt
from conftest import MINIMAL_POWER_TOML, PROBLEM_FILES, PROBLEMS_DIR
from lowthrust import _aot
from lowthrust._blas import single_thread_blas
from lowthrust.direct.mlm import _Problem, solve_mlm
from lowthrust.flight import Discretisation, compiled_sets, end_guess, initial_controls, segment_capacity

PLANAR = [p for p in PROBLEM_FILES if lt.load_problem(p).model.family == "planar"]


def _python(code, **env):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **env}, cwd=PROBLEMS_DIR.parent)


def test_help_version_and_usage_errors_import_neither_numpy_nor_jax():
    code = """
import sys
from lowthrust.cli import main
codes = []
for argv in (["--help"], ["--version"], ["solve"], ["nonsense"]):
    try:
        codes.append(main(argv))
    except SystemExit as exc:
        codes.append(exc.code)
heavy = sorted(m for m in ("numpy", "jax", "scipy", "matplotlib") if m in sys.modules)
print("RESULT", codes, heavy, file=sys.stderr)
"""
    p = _python(code)
    line = next(line for line in p.stderr.splitlines() if line.startswith("RESULT"))
    assert line == "RESULT [0, 0, 2, 2] []", p.stderr


def test_a_bad_planar_file_is_rejected_before_jax_with_the_loaders_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((PROBLEMS_DIR / "power_T1.741.toml").read_text().replace("step = 0.01", "stpe = 0.01"))
    code = f"""
import sys
from lowthrust.cli import main
rc = main(["solve", {str(bad)!r}, "--out", {str(tmp_path / "o")!r}])
print("RESULT", rc, "jax" in sys.modules, file=sys.stderr)
"""
    p = _python(code)
    lines = p.stderr.splitlines()
    assert lines[-1] == "RESULT 2 False", p.stderr
    with pytest.raises(lt.ProblemError) as exc:  # the full loader, here with JAX imported
        lt.load_problem(bad)
    assert lines[0] == f"lowthrust: {exc.value}" and ": control.stpe: unknown key" in lines[0]
    assert not (tmp_path / "o").exists()


_RECORD = """
import numpy as np


def _record(problem):
    return {"x0": np.asarray(problem.x0).tolist(), "k": np.asarray(problem.k).tolist(),
            "guess": np.asarray(problem.control_guess).tolist(), "lower": np.asarray(problem.control_lower).tolist(),
            "upper": np.asarray(problem.control_upper).tolist(), "conditions": repr(problem.conditions),
            "final": repr(problem.final), "objective": repr(problem.objective), "scheme": problem.scheme,
            "substeps": problem.substeps, "grid": problem.grid, "step": problem.step, "model": problem.model.name,
            "warnings": list(problem.warnings)}
"""


def test_planar_files_load_without_jax_into_the_same_problem():
    files = [str(p) for p in PLANAR]
    code = _RECORD + f"""
import json, sys
import lowthrust
out = {{f: _record(lowthrust.load_problem(f)) for f in {files!r}}}
print(json.dumps({{"jax": "jax" in sys.modules, "problems": out}}))
"""
    p = _python(code)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert got["jax"] is False
    scope = {}
    exec(_RECORD, scope)
    for f in files:
        assert got["problems"][f] == json.loads(json.dumps(scope["_record"](lt.load_problem(f)))), f


def test_the_schemes_the_loader_accepts_are_the_tableaus():
    from lowthrust._base import SCHEMES
    from lowthrust.integrate import TABLEAUS

    assert SCHEMES == tuple(TABLEAUS)


def _small(tmp_path, r1):
    f = tmp_path / f"small_{r1}.toml"
    f.write_text(MINIMAL_POWER_TOML.replace("r = 1.52", f"r = {r1}").replace("[control]", "[solver.mlm]\n"
                 "epsilon = 1e-8\nconstraint_tolerance = 1e-10\n\n[control]"))
    return lt.load_problem(f)


def test_a_second_problem_of_the_same_shape_compiles_nothing(tmp_path):
    first = solve_mlm(_small(tmp_path, 1.3), progress=None)
    assert first.converged, first.message
    sets, c0 = compiled_sets(), _aot.counts()
    second = solve_mlm(_small(tmp_path, 1.35), progress=None)
    c1 = _aot.counts()
    assert second.converged, second.message
    assert compiled_sets() == sets  # the same structure: the same compiled functions
    for key in ("xla_compilations", "exported_traced", "exported_loaded", "executables_compiled", "executables_loaded",
                "plain_jit"):
        assert c1.get(key, 0) == c0.get(key, 0), (key, c0, c1)
    assert second.objective["value"] > first.objective["value"]  # a farther orbit costs more


def test_discretisations_of_other_lengths_share_the_segment_jacobian_program(tmp_path):
    """The per-segment Jacobians (the costliest program to compile: 18-20 s for GEO in MEE) take a
    fixed number of rows, so a sweep's next case with another segment count, or the Newton phase's
    difference batch, calls the program already compiled; the chunked result is the row-by-row one."""
    problem = _small(tmp_path, 1.3)
    a, b = Discretisation(problem, n_segments=40), Discretisation(problem, n_segments=173)
    assert a._segment["jacobians"] is b._segment["jacobians"]
    for disc in (a, b):
        U = initial_controls(problem, disc.n) + 0.01
        end = end_guess(problem)
        disc.outputs_and_jacobian(U, end, disc.flown(end))
    assert len(a._segment["jacobians"]._calls) == 1  # one signature: (chunk rows, inputs)
    rng = np.random.default_rng(0)
    ys = np.asarray(b.fly(initial_controls(problem, b.n) + 0.01, end_guess(problem)))
    X = np.concatenate([ys[:-1], rng.normal(0.0, 0.1, (b.n, problem.model.n_control)),
                        np.linspace(0.0, 1.0, b.n)[:, None], np.linspace(0.01, 1.01, b.n)[:, None]], axis=1)
    J = b.segment_jacobians(X)
    assert J.shape == (b.n, ys.shape[1], X.shape[1])
    for i in (0, 127, 128, b.n - 1):  # rows at the chunk edges and the padded last chunk
        np.testing.assert_allclose(b.segment_jacobians(X[i:i + 1])[0], J[i], rtol=0, atol=1e-13)


def _fly_counts(tmp_path, cache: Path, *keys) -> tuple[list[int], str]:
    """Fly the minimal planar problem in a fresh process with the compile cache at ``cache``;
    returns the `lowthrust._aot.counts` entries ``keys`` and the process's output (for messages)."""
    problem = tmp_path / "small.toml"
    problem.write_text(MINIMAL_POWER_TOML)
    code = f"""
import lowthrust
from lowthrust import _aot
lowthrust.fly_problem(lowthrust.load_problem({str(problem)!r}))
c = _aot.counts()
print("RESULT", *(c.get(k, 0) for k in {list(keys)!r}))
"""
    r = _python(code, LOWTHRUST_CACHE=str(cache))
    line = next((line for line in r.stdout.splitlines() if line.startswith("RESULT")), None)
    assert line is not None, r.stdout + r.stderr
    return [int(v) for v in line.split()[1:]], r.stdout + r.stderr


def test_a_second_process_loads_the_traced_programs(tmp_path):
    keys = ("exported_traced", "exported_loaded", "executables_compiled", "executables_loaded", "xla_compilations",
            "persistent_cache_hits")
    (traced1, loaded1, made1, _, _, _), out1 = _fly_counts(tmp_path, tmp_path / "cache", *keys)
    (traced2, loaded2, made2, xloaded2, compiled2, hits2), out2 = _fly_counts(tmp_path, tmp_path / "cache", *keys)
    assert traced1 > 0 and loaded1 == 0 and made1 == traced1, out1
    # the second process neither traces nor lowers them: it loads their executables
    assert traced2 == 0 and loaded2 == 0 and made2 == 0 and xloaded2 == traced1, out2
    assert compiled2 == hits2, out2  # the rest (small eager operations) come from JAX's cache


def test_a_compile_cache_copied_elsewhere_is_hit(tmp_path):
    """The cache's own path must not enter the programs' cache keys (JAX's default GPU autotuning
    cache put it there; the kept executables are named by program and host only): a copy at
    another path (a cluster's shared disk, a benchmark's copy) compiles nothing again."""
    keys = ("persistent_cache_misses", "xla_compilations", "persistent_cache_hits", "executables_loaded")
    (m1, _, _, _), out1 = _fly_counts(tmp_path, tmp_path / "here", *keys)
    shutil.copytree(tmp_path / "here", tmp_path / "there")
    (m2, c2, h2, x2), out2 = _fly_counts(tmp_path, tmp_path / "there", *keys)
    assert m1 > 0, out1
    assert m2 == 0 and c2 == h2 and x2 > 0, out2


def test_an_edit_that_leaves_a_program_unchanged_keeps_its_executable(tmp_path):
    """The executables are named by the lowered program, not by lowthrust's source: after an edit
    (here: another source hash) the programs are traced again, and their executables still load."""
    problem = tmp_path / "small.toml"
    problem.write_text(MINIMAL_POWER_TOML)
    code = f"""
import lowthrust
from lowthrust import _aot
_aot._SOURCE_HASH[:] = [{{tag!r}}]
lowthrust.fly_problem(lowthrust.load_problem({str(problem)!r}))
c = _aot.counts()
print("RESULT", *(c.get(k, 0) for k in ("exported_traced", "executables_compiled", "executables_loaded")))
"""
    runs = []
    for tag in ("before the edit", "after the edit"):
        r = _python(code.format(tag=tag), LOWTHRUST_CACHE=str(tmp_path / "cache"))
        line = next((line for line in r.stdout.splitlines() if line.startswith("RESULT")), None)
        assert line is not None, r.stdout + r.stderr
        runs.append([int(v) for v in line.split()[1:]])
    (traced1, made1, _), (traced2, made2, loaded2) = runs
    assert traced1 > 0 and made1 == traced1, runs
    assert traced2 == traced1 and made2 == 0 and loaded2 == traced1, runs


def test_a_second_solve_of_a_file_loads_its_executables_while_the_solvers_import(tmp_path):
    """`lowthrust solve` keeps the list of executables a file's solve used; the next solve of that
    file loads them in the background from the start (`lowthrust._aot.prefetch`): every one it uses
    was prefetched, and the answer is the same."""
    problem = tmp_path / "small.toml"
    problem.write_text(MINIMAL_POWER_TOML)
    code = f"""
import json
from lowthrust import cli, _aot
code = cli.main(["solve", {str(problem)!r}, "--no-plots", "--out", {str(tmp_path / "out")!r}])
c = _aot.counts()
value = json.load(open({str(tmp_path / "out" / "solution.json")!r}))["objective"]["value"]
print("RESULT", code, repr(value), *(c.get(k, 0) for k in ("executables_loaded", "executables_prefetched")))
"""
    runs = []
    for _ in range(2):
        r = _python(code, LOWTHRUST_CACHE=str(tmp_path / "cache"))
        line = next((line for line in r.stdout.splitlines() if line.startswith("RESULT")), None)
        assert line is not None, r.stdout + r.stderr
        runs.append(line.split()[1:])
    (code1, value1, loaded1, pre1), (code2, value2, loaded2, pre2) = runs
    assert code1 == code2 == "0" and value1 == value2, runs  # the same objective, to the last digit
    assert int(loaded1) == 0 and int(pre1) == 0, runs  # the first solve compiled them (and kept the list)
    assert int(loaded2) > 0 and int(pre2) == int(loaded2), runs  # the second: every one prefetched


def test_a_program_whose_executable_cannot_be_serialised_goes_through_jax_cache(tmp_path):
    """Where serialisation fails, the program compiled with JAX's cache off is used once and marked on
    disk; the next process compiles nothing of it again (JAX's cache supplies it)."""
    problem = tmp_path / "small.toml"
    problem.write_text(MINIMAL_POWER_TOML)
    code = f"""
import lowthrust
from lowthrust import _aot
from jax.experimental import serialize_executable

def refuse(compiled):
    raise NotImplementedError("not serialisable")

serialize_executable.serialize = refuse
lowthrust.fly_problem(lowthrust.load_problem({str(problem)!r}))
c = _aot.counts()
print("RESULT", *(c.get(k, 0) for k in ("exported_traced", "exported_loaded", "executables_compiled",
                                        "xla_compilations", "persistent_cache_hits")))
"""
    runs = []
    for _ in range(3):
        r = _python(code, LOWTHRUST_CACHE=str(tmp_path / "cache"))
        line = next((line for line in r.stdout.splitlines() if line.startswith("RESULT")), None)
        assert line is not None, r.stdout + r.stderr
        runs.append([int(v) for v in line.split()[1:]])
    (traced1, _, made1, _, _), (_, loaded2, made2, compiled2, hits2), (_, loaded3, _, compiled3, hits3) = runs
    marks = list((tmp_path / "cache" / "lowthrust-exported").glob("*.unserialisable"))
    assert traced1 > 0 and made1 == 0 and len(marks) == traced1, runs
    assert loaded2 == traced1 and made2 == 0, runs
    # the second process compiled those programs once more into JAX's cache; the third, nothing
    assert compiled3 == hits3 and hits3 >= hits2, runs


def _damage_executables(cache: Path) -> int:
    """Make every kept executable unusable in one of two ways: garbage (it cannot be read), or
    another program's executable (it loads, and fails on its first call); returns how many."""
    files = sorted((cache / "lowthrust-exported").glob("*.xla"))
    blobs = [f.read_bytes() for f in files]
    for i, f in enumerate(files):
        f.write_bytes(b"not an executable" if i % 2 else blobs[(i + 1) % len(files)])
    return len(files)


def test_a_damaged_or_foreign_executable_is_compiled_again_with_the_same_result(tmp_path):
    """An executable file that cannot be read, or that is another program's (so that it loads and
    then fails on its first call), is removed and the program compiled again: the flight's result
    is the one of a clean cache, and the next process loads the replaced executables."""
    code = """
import numpy as np
import lowthrust
from lowthrust import _aot
fl = lowthrust.fly_problem(lowthrust.load_problem({problem!r}))
c = _aot.counts()
print("RESULT", repr(np.asarray(fl.final_state).tolist()), c.get("executables_loaded", 0),
      c.get("executables_rejected", 0), c.get("executables_compiled", 0))
"""
    problem = tmp_path / "small.toml"
    problem.write_text(MINIMAL_POWER_TOML)
    cache = tmp_path / "cache"

    def run():
        r = _python(code.format(problem=str(problem)), LOWTHRUST_CACHE=str(cache))
        line = next((line for line in r.stdout.splitlines() if line.startswith("RESULT")), None)
        assert line is not None, r.stdout + r.stderr
        final, *nums = line[len("RESULT "):].rsplit(" ", 3)
        return eval(final), [int(v) for v in nums], r.stdout + r.stderr

    clean, (_, _, made), out = run()
    assert made > 1, out
    assert _damage_executables(cache) == made
    again, (loaded, rejected, remade), out = run()
    assert again == clean, out  # the same numbers, bit for bit
    # every entry compiled again; the foreign ones were loaded and failed on their first call
    assert loaded == 0 and remade == made and rejected == made // 2 + made % 2, out
    third, (loaded3, rejected3, made3), out = run()
    assert third == clean and loaded3 == made and rejected3 == 0 and made3 == 0, out


def _slsqp_optimum(problem):
    """The grid's discrete optimum by SciPy's SLSQP from the file's guess, with the exact gradients of
    the same discretisation (independent of the MLM's steps, its LP and its Newton phase)."""
    end = end_guess(problem)
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end))
    nlp = _Problem(problem, disc)
    n_act = disc.flown(end)
    z0 = initial_controls(problem, disc.n).ravel()
    sJ = abs(float(problem.objective.scale(problem) or 1.0))
    both = nlp.memoised_value_and_jac(n_act)

    with single_thread_blas():  # SLSQP's dense algebra is small too (lowthrust._blas)
        res = minimize(lambda z: both(z)[0][0] / sJ, z0, jac=lambda z: both(z)[1][0] / sJ, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda z: both(z)[0][1:], "jac": lambda z: both(z)[1][1:]}],
                       options={"maxiter": 200, "ftol": 1e-14})
    v = nlp.value(res.x, n_act)
    return float(v[0]), float(np.max(np.abs(v[1:]))), res.nit


def test_the_mlm_reports_the_grids_own_optimum(measured):
    """Power-limited, T = 9.138 (paper 001, step 0.1, 91 segments, the trivial guess): the LP iteration
    stops 4.4e-5 above the grid's optimum on its own rule; the Newton phase closes that gap."""
    problem = lt.load_problem(PROBLEMS_DIR / "power_T9.138.toml")
    sol = solve_mlm(problem, progress=None)
    assert sol.converged, sol.message
    reference, worst, _ = _slsqp_optimum(problem)
    assert worst < 1e-9
    J = sol.objective["value"]
    rel = abs(J - reference) / reference
    assert rel <= 1e-8, measured("power T = 9.138: |J_MLM - J_SLSQP| / J_SLSQP", rel, 1e-8)
    newton = sol.extra["newton"]
    assert newton["steps"] and newton["objective_before"] - reference > 1e-6 * reference  # the LP's stop
    assert newton["kkt_after"] < 1e-12 and max(abs(r) for r in sol.residuals.values()) < 1e-12


def test_the_newton_phase_can_be_switched_off():
    problem = lt.load_problem(PROBLEMS_DIR / "power_T9.138.toml")
    sol = solve_mlm(problem, progress=None, newton_steps=0)
    assert sol.converged and sol.extra["newton"] == {}


def test_the_lagrangian_hessian_is_that_of_the_flown_map(measured):
    """Columns of the Hessian (second-order adjoints, segment curvature by differences of exact
    segment Jacobians) against central differences of the exact gradient (their own error ~1e-10);
    the sail's free end too. Forward differences (the default, step 1e-8 ~ the square root of the
    rounding unit): error O(sqrt(eps)) with the problem's scale, measured 8.8e-7, bound 3e-6; central
    (step 1e-5): O(step^2), measured 3.3e-9, bound 3e-8."""
    problem = lt.load_problem(PROBLEMS_DIR / "sail.toml")
    end = end_guess(problem)
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end))
    nlp = _Problem(problem, disc)
    rng = np.random.default_rng(3)
    n_act = disc.flown(end)
    z = np.concatenate([np.clip(0.7 + 0.1 * rng.standard_normal(disc.n), -1.4, 1.4), [end]])
    v, _ = nlp.value_and_jac(z, n_act)
    w = rng.standard_normal(len(v))
    U, e = nlp.split(z)
    hessians = {central: disc.lagrangian_hessian(np.asarray(U), e, n_act, w, nlp.node_adjoints, central=central)
                for central in (False, True)}  # both before the differences below move the node adjoints
    columns = []
    for i in [0, n_act // 2, n_act - 1, len(z) - 1]:
        h = 1e-5 * max(1.0, abs(z[i]))
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        columns.append((i, (w @ nlp.value_and_jac(zp, n_act)[1] - w @ nlp.value_and_jac(zm, n_act)[1]) / (2 * h)))
    for central, tol in ((False, 3e-6), (True, 3e-8)):
        H = hessians[central]
        worst = max(float(np.max(np.abs(col - H[:, i])) / np.max(np.abs(col))) for i, col in columns)
        assert np.allclose(H, H.T)
        label = f"sail: Hessian column ({'central' if central else 'forward'} differences) vs the gradient's"
        assert worst < tol, measured(label, worst, tol)


def test_fly_prints_the_answer_first_and_no_plots_writes_none(tmp_path):
    from test_cli import _run_main

    f = tmp_path / "small.toml"
    f.write_text(MINIMAL_POWER_TOML)
    rc, out, err = _run_main(["fly", f, "--out", tmp_path / "o", "--no-plots"])
    assert rc == 0, err
    lines = out.splitlines()
    answer = next(i for i, line in enumerate(lines) if "objective energy" in line)
    reflown = next(i for i, line in enumerate(lines) if "(re-flown with DOP853)" in line)
    assert answer < reflown and "(verification " in lines[reflown]
    assert lines[-1].strip() == "plots: none (--no-plots)"
    assert (tmp_path / "o" / "solution.json").is_file() and not list((tmp_path / "o").glob("*.png"))
    assert lt.load_solution(tmp_path / "o" / "solution.json").verification["ok"]


def test_sweep_cases_share_one_structure(tmp_path):
    """`dataclasses.replace` of the numbers (what a sweep does) keeps the structure key."""
    from lowthrust.flight import structure_key

    a = _small(tmp_path, 1.3)
    b = dataclasses.replace(a, x0=a.x0 * 1.01)
    assert structure_key(a, 10) == structure_key(b, 10) == structure_key(_small(tmp_path, 1.4), 10)
