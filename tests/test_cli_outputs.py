"""What the command line and the package say (issue 13): ``--version``; ``verify --json`` prints
JSON only and ``verify`` names the file's status; the summary's key figures (final mass,
propellant, delta-v, time of flight, revolutions) and the other extremal files; and ``import
lowthrust`` leaves the process as it found it (no forced platform, no float64 outside lowthrust,
no exit on a malformed setting)."""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from conftest import PROBLEMS_DIR
from lowthrust import __version__, fly_problem, load_problem, load_solution
from lowthrust.cli import main
from lowthrust.solution.summary import key_figures, summary_lines

DATA = Path(__file__).parent / "data"


def _run_main(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:  # --version and --help exit from argparse
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def test_version():
    rc, out, _ = _run_main(["--version"])
    assert rc == 0 and out.strip() == f"lowthrust {__version__}"


def test_every_argument_has_help():
    from lowthrust.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command")
    for name, parser in sub.choices.items():
        for action in parser._actions:
            if action.dest == "help":
                continue
            assert action.help, f"lowthrust {name}: {action.dest} has no help"


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    root = tmp_path_factory.mktemp("flown")
    sol = fly_problem(load_problem(PROBLEMS_DIR / "sail.toml"))
    return sol.save(root / "sail.json"), sol.save(root / "sail_copy.json")


def test_verify_json_prints_only_json(flown):
    rc, out, err = _run_main(["verify", "--json", *flown])
    lines = out.splitlines()
    assert len(lines) == 2, out
    for line, path in zip(lines, flown):
        d = json.loads(line)  # every line parses: nothing else is printed
        assert d["file"] == str(path) and d["status"] == "flown" and d["passes"] is False
        assert d["objective_rel_diff"] < 1e-9
    assert rc == 1  # the flown guess misses its targets


def test_verify_text_names_the_status(flown):
    rc, out, _ = _run_main(["verify", flown[0], "--target-tol", "1"])
    assert rc == 0
    line = out.strip()
    assert line.startswith(f"{flown[0]}: OK, status flown (the re-flight agrees with the file; the solution "
                           "itself is flown, not a converged optimum)"), line


def test_key_figures_of_the_geo_transfer():
    """The MLM control of the GTO -> GEO file: 283.696 h, 14.66 revolutions; mass from the constant
    thrust, delta-v from the rocket equation."""
    sol = load_solution(DATA / "geo_3N_14deg_mlm_control.json")
    kf = key_figures(sol)
    tof = sol.final_state[5]
    c = sol.constants
    mf = c["mass"] - c["thrust"] / c["exhaust_velocity"] * tof
    assert kf["time_of_flight"] == tof and kf["time_of_flight_text"].startswith(f"{tof / 3600:.4f} h")
    assert abs(kf["final_mass"] - mf) < 1e-9 and abs(kf["propellant"] - (c["mass"] - mf)) < 1e-9
    assert abs(kf["delta_v"] - c["exhaust_velocity"] * math.log(c["mass"] / mf)) < 1e-9
    assert abs(kf["revolutions"] - (sol.independent["end"] - sol.independent["start"]) / (2 * math.pi)) < 1e-12
    assert 1340 < kf["final_mass"] < 1345 and 2000 < kf["delta_v"] < 2200


def test_summary_lines_name_everything(tmp_path):
    sol = load_solution(DATA / "geo_3N_14deg_mlm_control.json")
    lines = summary_lines(sol, tmp_path / "solution.json", others=[(tmp_path / "solution_2.json", sol)])
    text = "\n".join(lines)
    assert lines[0].endswith("status converged (mlm)")
    assert "objective final_time = 1021305.68 s" in text
    assert "time of flight 283.6960 h" in text and "14.664 revolutions" in text
    assert "final mass 1343.3726 kg, propellant 156.6274 kg, delta-v" in text
    assert f"also wrote {tmp_path / 'solution_2.json'}: another extremal (converged)" in text


def _python(code, **env):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **env})


def test_import_leaves_the_process_alone():
    """Platform and dtype are JAX's defaults after ``import lowthrust``; lowthrust's own functions
    still compute in float64 (a flight re-flown to 1e-10); a user's float32 is float32 after."""
    code = """
import jax, jax.numpy as jnp
import lowthrust
assert jax.config.jax_platforms in (None, ""), jax.config.jax_platforms
assert not jax.config.jax_enable_x64
sol = lowthrust.fly_problem(lowthrust.load_problem("problems/sail.toml"))
assert sol.verification["final_state_max_rel_diff"] < 1e-10, sol.verification
assert jnp.ones(1).dtype == jnp.float32 and not jax.config.jax_enable_x64
print("ok")
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=PROBLEMS_DIR.parent)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr


def test_a_malformed_setting_warns_and_never_exits_on_import():
    p = _python("import warnings, lowthrust\nprint(lowthrust._jax.SETUP_ERROR)\n", LOWTHRUST_SMALL_LOOP_BYTES="lots")
    assert p.returncode == 0, p.stderr
    assert "LOWTHRUST_SMALL_LOOP_BYTES" in p.stdout and "Traceback" not in p.stderr
