"""The ``lowthrust`` command: bad input is exit status 2 and one line naming the key (no
traceback); ``lowthrust fly`` on every shipped problem writes a solution file that the shared,
independent verifier (``../shared/verify/verify_solution.py``) re-flies to the same objective
and final state.

Flights run in-process through ``lowthrust.cli.main`` (JAX is imported and compiled once per
problem, in module-scoped fixtures); the bad-input checks that need a real process (exit status,
stderr, no traceback) run as subprocesses, started together.
"""

from __future__ import annotations

import io
import json
import re
import shutil
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from conftest import MINIMAL_POWER_TOML, PROBLEM_FILES, VERIFIER, require_verifier
from lowthrust.cli import main

# Agreement the issue asks for between a written solution and the independent re-flight. Our
# flights are fixed-step RK8 and the verifier's adaptive DOP853 at rtol 1e-12; measured
# differences are 1e-15..5e-11 (the largest on the GEO guess, which escapes on a hyperbola).
AGREEMENT = 1e-9
#: a flight under the Earth's shadow crosses its edges twice a revolution; each eclipse segment
#: leaves about 1e-9 of the fixed-step flight's own error (the penumbra's rate goes as the 3/2
#: power of the distance past its edges), summed over the ~200 eclipses of the GTO -> GEO fly
#: (measured 8.6e-8: segment defects 1e-10 - 4e-9, their sum 6.5e-8); lowthrust's own re-flight,
#: which stops at the edges, agrees with the fixed-step flight and differs from the shared verifier's
#: by as much (8.8e-8 in CI): the shared verifier steps across the edges (SCHEMA.md: 8 cm in 3 days)
AGREEMENT_SHADOW = 2e-7
#: the propellant under a shadow is the integral of nu T |u| / c: the same per-eclipse error, on a
#: smaller number (the one-day raise of gto_raise_fuel_shadow, 3 eclipses: 1.7e-9 of 9.1 kg)
AGREEMENT_SHADOW_OBJECTIVE = 1e-8

BAD_PROBLEM = MINIMAL_POWER_TOML.replace('name = "test"', 'name = "bad"').replace(
    "guess = [0.0, 0.0]\n", "stpe = 0.1\n")


def _run_main(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


# ---------------------------------------------------------------- bad input, in real processes

def test_bad_problem_file_exit_2_one_line_no_traceback(tmp_path):
    """Two real processes, started together: ``python -m lowthrust.cli`` on an unknown nested key
    and the ``lowthrust`` console script (when installed) on the paper's non-unit Lambda0."""
    bad = tmp_path / "unknown_key.toml"
    bad.write_text(BAD_PROBLEM)
    cases = {"control.stpe": (bad, [sys.executable, "-m", "lowthrust.cli", "fly", str(bad)])}
    quat = next((p for p in PROBLEM_FILES if p.stem == "quaternion_variant1"), None)
    script = shutil.which("lowthrust")
    if quat is not None:
        non_unit = tmp_path / "non_unit.toml"
        non_unit.write_text(quat.read_text().replace("L2 = -0.593909", "L2 = -0.539909"))
        launcher = [script] if script else [sys.executable, "-m", "lowthrust.cli"]
        cases["initial.L0..L3"] = (non_unit, [*launcher, "solve", str(non_unit)])
    procs = {key: subprocess.Popen([*cmd, "--out", str(tmp_path / "o")], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True) for key, (_, cmd) in cases.items()}
    for key, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 2, (key, proc.returncode, err)
        assert "Traceback" not in err and "Traceback" not in out
        lines = err.splitlines()
        assert len(lines) == 1, err
        assert lines[0].startswith(f"lowthrust: {cases[key][0]}: {key}: "), lines[0]
    assert not (tmp_path / "o").exists(), "nothing may be written on bad input"


@pytest.mark.parametrize("argv_tail, key, fragment", [
    (["fly", "{missing}"], "file", "cannot read: No such file"),
    (["solve", "{bad}"], "control.stpe", "unknown key (did you mean 'step'?)"),
    (["fly", "{latin1}"], "file", "not UTF-8 text"),
    (["fly", "{power}", "--control", "{missing}"], None, "cannot read"),
    (["fly", "{power}", "--control", "{notjson}"], None, "not JSON"),
    (["fly", "{power}", "--control", "{wrongschema}"], None, "schema: expected 'lowthrust.solution/1'"),
    (["fly", "{power}", "--control", "{sail}"], "model", "expected 'polar_power', got 'solar_sail'"),
    (["verify", "{notjson}"], None, "not JSON"),
    (["plot", "{missing}"], None, "cannot read"),
])
def test_user_errors_in_process(argv_tail, key, fragment, tmp_path):
    power = next(p for p in PROBLEM_FILES if p.stem == "power_T1.741")
    paths = {"missing": tmp_path / "missing.toml", "bad": tmp_path / "bad.toml", "power": power,
             "notjson": tmp_path / "x.json", "wrongschema": tmp_path / "y.json"}
    paths["bad"].write_text(BAD_PROBLEM)
    paths["latin1"] = tmp_path / "latin1.toml"
    paths["latin1"].write_bytes(BAD_PROBLEM.replace('"bad"', '"caf\xe9"').encode("latin-1"))
    paths["notjson"].write_text("{not json")
    paths["wrongschema"].write_text(json.dumps({"schema": "other/1"}))
    paths["sail"] = tmp_path / "sail.json"  # a well-formed solution file of another model
    paths["sail"].write_text(json.dumps({
        "schema": "lowthrust.solution/1", "model": "solar_sail", "constants": {"a0": 0.16892},
        "independent": {"name": "t", "start": 0.0, "end": 1.0}, "state_names": ["v_r", "v_phi", "r", "phi"],
        "control_names": ["theta"], "initial_state": [0, 1, 1, 0], "final_state": [0, 1, 1, 1],
        "control": {"kind": "piecewise_constant", "nodes": [0.0, 1.0], "values": [[0.5]]},
        "objective": {"name": "final_time", "value": 1.0}, "targets": {"r": 1.52}, "status": "flown"}))
    argv = [a.format(**paths) if a.startswith("{") else a for a in argv_tail]
    rc, out, err = _run_main([*argv, "--out", tmp_path / "o"] if argv[0] in ("fly", "solve", "plot") else argv)
    assert rc == 2, (rc, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("lowthrust: ") and fragment in lines[0], err
    if key is not None:
        assert f": {key}: " in lines[0]
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- fly every shipped problem

PLOTTED = "power_T1.741"  # plots cost ~2 s a problem: drawn for one, stubbed for the others
GIVEN_CONTROL = {"power_T1.741": 0.5, "quaternion_variant1": 0.6}  # nonzero control amplitudes


def _nonzero_control(solution: Path, scale: float, out: Path, seed: int = 1) -> Path:
    """A copy of a flown solution file whose control is a smooth nonzero history on the same grid."""
    rng = np.random.default_rng(seed)
    d = json.loads(solution.read_text())
    n, m = np.asarray(d["control"]["values"]).shape
    s = np.linspace(0, 1, n)[:, None]
    d["control"]["values"] = (scale * np.sin(2 * np.pi * s * (1 + np.arange(m)) + rng.uniform(0, 6, m))).tolist()
    out.write_text(json.dumps(d))
    return out


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """``lowthrust fly`` on every shipped problem, and ``fly --control`` with a nonzero control on
    the energy problems (their zero-thrust guesses have objective 0, which makes the agreement
    check vacuous): {label: (exit status, solution path, output)}."""
    import lowthrust.plotting as plotting

    root = tmp_path_factory.mktemp("fly")
    real_plot = plotting.plot_solution
    results = {}
    try:
        for path in PROBLEM_FILES:
            plotting.plot_solution = real_plot if path.stem == PLOTTED else (lambda sol, out, prefix="": [])
            rc, out, err = _run_main(["fly", path, "--out", root / path.stem])
            results[path.stem] = (rc, root / path.stem / "solution.json", out + err)
            if path.stem in GIVEN_CONTROL and rc == 0:
                plotting.plot_solution = lambda sol, out, prefix="": []
                control = _nonzero_control(results[path.stem][1], GIVEN_CONTROL[path.stem],
                                           root / f"{path.stem}_control.json")
                label = f"{path.stem}+control"
                rc, out, err = _run_main(["fly", path, "--control", control, "--out", root / label])
                results[label] = (rc, root / label / "solution.json", out + err)
    finally:
        plotting.plot_solution = real_plot
    return results


def _parse_text_report(text):
    """The verifier's one-line text report -> the numbers its --json output would hold."""
    rep = {}
    for line in text.splitlines():
        m = re.match(r"(?P<file>.+?): (OK|FAILS) \S+ \S+: claimed (?P<claimed>\S+), recomputed (?P<rec>\S+) "
                     r"\(rel diff (?P<rel>\S+)\); final state diff (?P<fs>\S+);", line)
        if m:
            rep[m["file"]] = {"objective_claimed": float(m["claimed"]), "objective_recomputed": float(m["rec"]),
                              "objective_rel_diff": float(m["rel"]), "final_state_max_rel_diff": float(m["fs"]),
                              "via": "text"}
    return rep


@pytest.fixture(scope="module")
def verifier(flown):
    """The shared verifier on every written file: (reports by file, the --json run). Its ``--json``
    output is preferred; for files it cannot print as JSON (it crashes serialising a numpy bool
    whenever a target residual is a numpy float) the numbers come from its text report."""
    require_verifier()
    files = [str(f) for _, f, _ in flown.values() if f.is_file()]
    reports = {}
    as_json = subprocess.run([sys.executable, str(VERIFIER), *files, "--json"], capture_output=True, text=True,
                             timeout=600)
    for line in as_json.stdout.splitlines():
        try:
            d = json.loads(line)
        except json.JSONDecodeError:
            continue
        reports[d["file"]] = {**d, "via": "json"}
    rest = [f for f in files if f not in reports]
    if rest:
        text = subprocess.run([sys.executable, str(VERIFIER), *rest], capture_output=True, text=True, timeout=600)
        assert text.returncode in (0, 1), f"the verifier could not read a file: {text.stderr}"
        assert "cannot verify" not in text.stderr, text.stderr
        reports.update(_parse_text_report(text.stdout))
    return reports, as_json, files


STEMS = [p.stem for p in PROBLEM_FILES]


@pytest.mark.parametrize("stem", STEMS)
def test_fly_writes_a_solution_file(stem, flown):
    rc, path, out = flown[stem]
    assert rc == 0, out
    assert path.is_file(), out
    d = json.loads(path.read_text())
    assert d["schema"] == "lowthrust.solution/1"
    for field in ("model", "constants", "independent", "state_names", "control_names", "initial_state",
                  "final_state", "control", "objective", "targets", "status"):
        assert field in d, field
    nodes, values = d["control"]["nodes"], d["control"]["values"]
    assert d["control"]["kind"] == "piecewise_constant" and len(values) == len(nodes) - 1
    assert nodes[0] == d["independent"]["start"] and nodes[-1] == d["independent"]["end"]
    assert np.all(np.diff(nodes) > 0)
    assert f"wrote {path}" in out
    if stem == PLOTTED:
        assert len(list(path.parent.glob("*.png"))) >= 3, "fly writes the standard plots"


@pytest.mark.parametrize("label", STEMS + [f"{s}+control" for s in GIVEN_CONTROL])
def test_fly_solution_agrees_with_shared_verifier(label, flown, verifier, measured):
    if label not in flown:
        pytest.skip(f"problems/{label.split('+')[0]}.toml is not shipped")
    rc, path, out = flown[label]
    assert rc == 0, out
    rep = verifier[0].get(str(path))
    assert rep is not None, f"the verifier reported nothing for {path}"
    objective_tol = AGREEMENT_SHADOW_OBJECTIVE if "shadow" in label else AGREEMENT
    msg1 = measured(f"{label}: objective rel diff (verify_solution.py, via {rep['via']})",
                    rep["objective_rel_diff"], objective_tol)
    state_tol = AGREEMENT_SHADOW if "shadow" in label else AGREEMENT
    msg2 = measured(f"{label}: final state max rel diff (verify_solution.py, via {rep['via']})",
                    rep["final_state_max_rel_diff"], state_tol)
    assert rep["objective_rel_diff"] <= objective_tol, msg1
    assert rep["final_state_max_rel_diff"] <= state_tol, msg2
    d = json.loads(path.read_text())
    # lowthrust's own stored verification (shares the rhs, not the integrator) says the same
    own = d["verification"]
    assert own["ok"]
    assert abs(own["objective_recomputed"] - rep["objective_recomputed"]) <= objective_tol * max(
        1.0, abs(rep["objective_recomputed"]))
    if "final_state_recomputed" in rep:
        fs = np.asarray(rep["final_state_recomputed"])
        assert np.max(np.abs(np.asarray(own["final_state_recomputed"]) - fs) / np.maximum(np.abs(fs), 1)) <= state_tol
    if label.endswith("+control"):
        # the same grid keeps the given control, and the energy of a piecewise-constant control
        # is sum |u_k|^2 (segment length): RK8 integrates a constant exactly, so to rounding
        stem = label.split("+")[0]
        given = json.loads((path.parent.parent / f"{stem}_control.json").read_text())["control"]["values"]
        values, nodes = np.asarray(d["control"]["values"]), np.asarray(d["control"]["nodes"])
        assert np.array_equal(values, np.asarray(given))
        exact = float(np.sum(np.sum(values**2, axis=1) * np.diff(nodes)))
        assert d["objective"]["name"] == "energy" and exact > 1e-2
        assert abs(d["objective"]["value"] - exact) <= 1e-12 * exact


def test_verifier_json_output(verifier):
    """The shared verifier's --json must print one object per file (SCHEMA.md, 'Run')."""
    _, proc, files = verifier
    if "TypeError: Object of type bool is not JSON serializable" in proc.stderr:
        pytest.xfail("known bug in ../shared/verify/verify_solution.py: rep['ok'] is a numpy bool, which "
                     "json.dumps refuses; the numbers above were read from its text report instead")
    assert proc.returncode in (0, 1), proc.stderr
    assert len([line for line in proc.stdout.splitlines() if line.startswith("{")]) == len(files)


def test_a_control_that_escapes_stops_where_the_orbit_opens_and_exits_1(tmp_path):
    """The GEO file's zero-angle guess reaches parabolic speed near l = 87.6 (the paper's rule);
    flown to 98.4 the orbit opens, a 14 deg segment then lasts longer than the propellant (51 kg of
    1500 kg are left at the last valid node, l = 92.33, after 109 days) and the MEE state becomes
    non-finite: the flight is written up to its last valid node, marked (``mass_depleted``: the
    mass is what runs out first; ``escaped`` where the orbit opens with mass left), exit 1 (a
    flight outcome, not bad input), no traceback, and the file re-flies to finite numbers."""
    from lowthrust.solution import load_solution, verify_solution

    geo = next(p for p in PROBLEM_FILES if p.stem == "geo_3N_14deg")
    text = geo.read_text().replace("guess_inverse_acceleration = 0.1689", "guess = 98.4")
    f = tmp_path / "escape.toml"
    f.write_text(text)
    rc, out, err = _run_main(["fly", f, "--out", tmp_path / "o"])
    assert rc == 1, (rc, err)
    assert "Traceback" not in err and "the flight stops at l = " in out, out
    sol = load_solution(tmp_path / "o" / "solution.json")
    assert sol.status in ("escaped", "mass_depleted") and 87.0 < sol.independent["end"] < 98.4
    rep = verify_solution(sol)
    assert rep["ok"] and rep["objective_rel_diff"] < 1e-9, rep


def test_a_malformed_small_loop_setting_is_one_line_and_exit_2():
    # LOWTHRUST_SMALL_LOOP_BYTES is read when lowthrust is imported (lowthrust/_jax.py)
    import os

    env = {**os.environ, "LOWTHRUST_SMALL_LOOP_BYTES": "lots"}
    p = subprocess.run([sys.executable, "-m", "lowthrust.cli", "--help"], env=env, capture_output=True, text=True)
    assert p.returncode == 2, p
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "LOWTHRUST_SMALL_LOOP_BYTES" in lines[0] and "'lots'" in lines[0], p.stderr
    assert "Traceback" not in p.stderr
