"""A user's own mission (issue 10): mission-style problem files for model ``mee`` (Keplerian input,
units in the keys, a body by name, Isp), their errors and plausibility warnings, and flights that
stop where the mass or the orbit stops making sense.

Numbers checked against conversions written out here (a = (rp + ra)/2, e = (ra - rp)/(ra + rp),
p = a (1 - e^2), ix = tan(i/2) cos(raan), ...; Isp g0 = exhaust velocity, g0 = 9.80665 m/s^2).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from conftest import PROBLEMS_DIR
from lowthrust.cli import main as cli_main
from lowthrust.problem import ProblemError, load_problem, parse_problem

GTO = """schema = "lowthrust.problem/1"
name = "gto"
model = "mee"
source = "test"

[constants]
body = "earth"
thrust_mN = 1000.0
isp = 1800.0

[initial]
t = 0.0
rp_km = 6628.137
ra_km = 42164.0
i_deg = 28.5
raan_deg = 10.0
argp_deg = 20.0
nu_deg = 30.0
m_kg = 1000.0

[target]
a_km = 42164.0
e = 0.0
i_deg = 0.0

[objective]
name = "final_time"

[final]
free = true
guess_d = 30.0

[control]
step_min = 30.0
"""


def _parse(text, path="gto.toml"):
    return parse_problem(tomllib.loads(text), path, text)


def test_keplerian_input_with_units_becomes_the_model_state():
    p = _parse(GTO)
    rp, ra = 6628.137e3, 42164.0e3
    a, e = (rp + ra) / 2, (ra - rp) / (ra + rp)
    inc, raan, argp, nu = (math.radians(v) for v in (28.5, 10.0, 20.0, 30.0))
    want = [a * (1 - e * e), e * math.cos(argp + raan), e * math.sin(argp + raan),
            math.tan(inc / 2) * math.cos(raan), math.tan(inc / 2) * math.sin(raan), raan + argp + nu, 1000.0]
    assert np.allclose(p.x0, want, rtol=1e-14, atol=1e-15)
    assert p.constants == {"mu": 3.986004418e14, "thrust": 1.0, "exhaust_velocity": 1800.0 * 9.80665}
    assert p.body == "earth" and p.body_radius == 6378137.0
    # GEO as elements: e = 0 fixes ex = ey = 0 whatever the apse line, i = 0 fixes ix = iy = 0
    assert p.targets == {"p": 42164.0e3, "ex": 0.0, "ey": 0.0, "ix": 0.0, "iy": 0.0}
    assert p.final.guess == 30 * 86400.0 and p.step == 1800.0 and p.grid == "longitude"
    assert p.warnings == ()


def test_targets_without_an_apse_line_or_node_stay_on_derived_quantities():
    text = GTO.replace("e = 0.0\ni_deg = 0.0", "e = 0.1\ni_deg = 5.0")
    p = _parse(text)
    assert p.targets == {"p": 42164.0e3 * (1 - 0.01), "e": 0.1, "i": math.radians(5.0)}
    p2 = _parse(text.replace("i_deg = 5.0", "i_deg = 5.0\nraan_deg = 30.0\nargp_deg = 40.0"))
    t = math.tan(math.radians(2.5))
    assert np.allclose([p2.targets[k] for k in ("ex", "ey", "ix", "iy")],
                       [0.1 * math.cos(math.radians(70)), 0.1 * math.sin(math.radians(70)),
                        t * math.cos(math.radians(30)), t * math.sin(math.radians(30))], rtol=1e-14)


def test_j2_from_the_body_and_as_a_number():
    p = _parse(GTO.replace('body = "earth"', 'body = "earth"\nj2 = true'))
    assert p.constants["j2"] == 1.08262668e-3 and p.constants["radius"] == 6378137.0
    assert p.k.tolist()[-2:] == [1.08262668e-3, 6378137.0]
    q = _parse(GTO.replace('body = "earth"', 'mu = 3.986e14\nj2 = 1e-3\nradius_km = 6378.0'))
    assert q.constants["j2"] == 1e-3 and q.constants["radius"] == 6378e3 and q.body is None
    assert _parse(GTO).k.tolist()[-2:] == [0.0, 0.0]  # J2 off unless asked for


BAD = [
    ("thrust_mN = 1000.0", "thrust_mN = 1000.0\nthrust = 1.0", "constants.thrust", "thrust is given twice"),
    ("thrust_mN = 1000.0", "thrust_uN = 1000.0", "constants.thrust_uN", "unknown unit 'uN' for thrust"),
    ('body = "earth"', 'body = "vulcan"', "constants.body", "unknown body 'vulcan'"),
    ("isp = 1800.0", "", "constants.exhaust_velocity", "missing (give isp [s] or exhaust_velocity [m/s])"),
    ("isp = 1800.0", "isp = 1800.0\nexhaust_velocity = 17000.0", "constants.isp", "not both"),
    ("isp = 1800.0", 'isp = "1800"', "constants.isp", "expected a number, got '1800'"),
    ("ra_km = 42164.0\n", "", "initial.ra", "apsis radii come in pairs"),
    ("i_deg = 28.5\n", "i_deg = 28.5\ni = 0.5\n", "initial.i", "i is given twice"),
    ("nu_deg = 30.0", "nu_deg = 30.0\np = 1e7", "initial.p", "both as MEE"),
    ("m_kg = 1000.0", "mass_kg = 1000.0", "initial.mass_kg", "unknown key"),
    ("m_kg = 1000.0", "m_kg = -5.0", "initial.m", "a mass must be positive"),
    ("\na_km = 42164.0", "\na_km = 42164.0\nnu = 1.0", "target.nu", "absolute true longitude l"),
    ("e = 0.0\n", "e = 1.5\n", "target.e", "expected 0 <= e < 1"),
    ("step_min = 30.0", "step_fortnight = 1.0", "control.step_fortnight", "unknown unit"),
    ("[control]", "[control]\nlower = [0.0, 0.0, 0.0]", "control.lower", "unknown key"),
    ("[control]", "[control]\nguess = [0.8, 0.8, 0.0]", "control.guess", "|u| must be <= 1"),
    ('name = "final_time"', 'name = "fuel"', "final.upper", "a fuel objective with a free end needs final.upper"),
    ("[final]", "[solver.mlm]\nepsilom = 1e-6\n\n[final]", "solver.mlm.epsilom", "did you mean 'epsilon'?"),
    ("[final]", "[solver.mlm]\nepsilon = \"small\"\n\n[final]", "solver.mlm.epsilon", "expected a number"),
    ("[final]", "[solver.qlaw]\neffectivity = 2.0\n\n[final]", "solver.qlaw.effectivity", "expected <= 1"),
]


@pytest.mark.parametrize("old, new, key, fragment", BAD, ids=[b[2] + ":" + b[3][:20] for b in BAD])
def test_mission_errors_name_the_key(old, new, key, fragment):
    assert GTO.count(old) == 1, f"test bug: {old!r}"
    with pytest.raises(ProblemError) as err:
        _parse(GTO.replace(old, new))
    text = str(err.value)
    assert text.startswith(f"gto.toml: {key}: ") and fragment in text and "\n" not in text, text


def test_a_misspelled_key_is_unknown_not_missing():
    """A typo is reported as the unknown key with the right one suggested, never as the right key
    'missing', and the suggestion is never the user's own wrong key."""
    text = (PROBLEMS_DIR / "geo_60N.toml").read_text().replace("thrust = ", "thrustt = ")
    with pytest.raises(ProblemError) as err:
        parse_problem(tomllib.loads(text), "geo.toml", text)
    assert str(err.value).startswith("geo.toml: constants.thrustt: unknown key (did you mean 'thrust'?)")


WARNINGS = [
    ("rp_km = 6628.137\nra_km = 42164.0", "rp = 6628.137\nra = 42164.0", "initial", "inside the body of earth"),
    ("\na_km = 42164.0", "\na = 42164.0", "target", "inside the body of earth"),
    ("isp = 1800.0", "exhaust_velocity = 1800.0", "constants.exhaust_velocity", "an Isp in seconds goes in isp"),
    ("isp = 1800.0", "exhaust_velocity = 3.0e7", "constants.exhaust_velocity", "above any flown thruster"),
    ("guess_d = 30.0", "guess_d = 300.0", "constants.isp", "more than the initial mass"),
    ("thrust_mN = 1000.0", "thrust = 1000.0", "constants.thrust", "low thrust is below"),
]


@pytest.mark.parametrize("old, new, key, fragment", WARNINGS, ids=[w[3][:24] for w in WARNINGS])
def test_implausible_values_give_one_warning_line(old, new, key, fragment):
    p = _parse(GTO.replace(old, new))
    hits = [w for w in p.warnings if w.startswith(f"gto.toml: {key}: warning: ") and fragment in w]
    assert len(hits) == 1 and all("\n" not in w for w in p.warnings), p.warnings


def test_warnings_are_printed_by_the_command_line(tmp_path, capsys):
    f = tmp_path / "gto.toml"
    f.write_text(GTO.replace("isp = 1800.0", "exhaust_velocity = 1800.0").replace("[final]", "[final]\nupper = 1e9"))
    rc = cli_main(["fly", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert f"{f}: constants.exhaust_velocity: warning: " in err and rc in (0, 1)


def test_the_shipped_mission_files_load_without_warnings():
    for f in sorted(PROBLEMS_DIR.glob("*.toml")):
        p = load_problem(f)
        assert p.warnings == (), (f, p.warnings)


def _burn(tmp_path, ve):
    text = (PROBLEMS_DIR / "geo_60N.toml").read_text().replace("exhaust_velocity = 19561.82",
                                                                 f"exhaust_velocity = {ve}")
    assert f"exhaust_velocity = {ve}" in text
    f = tmp_path / f"burn{ve}.toml"
    f.write_text(text)
    return f


def test_mass_running_out_stops_the_flight_and_says_so(tmp_path, capsys):
    """The 60 N file with an exhaust velocity of 300 m/s: the mass m = 1500 - 60/300 t is used up
    at t = 7500 s, a seventh of the way; `fly` writes the flight up to the last node before,
    status mass_depleted, exit 1, and the file re-flies to finite numbers."""
    from lowthrust.solution import load_solution, verify_solution

    f = _burn(tmp_path, 300.0)
    rc = cli_main(["fly", str(f), "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    assert rc == 1, cap.out
    assert "constants.exhaust_velocity: warning: " in cap.err
    assert "mass_depleted" in cap.out and "the mass is used up" in cap.out, cap.out
    sol = load_solution(tmp_path / "o" / "solution.json")
    assert sol.status == "mass_depleted"
    t_end = sol.final_state[5]
    assert 0.5 * 7500.0 < t_end < 7500.0  # the flight ends before the mass is gone
    rep = verify_solution(sol)
    assert rep["ok"] and np.isfinite(rep["objective_recomputed"]) and rep["objective_rel_diff"] < 1e-6


def test_mass_used_up_in_the_first_segment_is_one_line_and_exit_1(tmp_path, capsys):
    """Exhaust velocity 3 m/s (issue 10: found by mutating the shipped files at random): the mass
    is gone at t = 75 s, inside the first segment: nothing to write; one line naming the file and
    the reason, exit 1, no traceback (and the warning at load)."""
    f = _burn(tmp_path, 3.0)
    rc = cli_main(["fly", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 2, err
    assert "warning" in err[0] and str(f) in err[1] and "the mass is used up" in err[1], err
    assert not (tmp_path / "o" / "solution.json").exists()


def test_an_init_of_another_model_is_refused(tmp_path, capsys):
    f = tmp_path / "gto.toml"
    f.write_text(GTO)
    other = PROBLEMS_DIR / "power_T1.741.toml"
    rc = cli_main(["fly", str(other), "--out", str(tmp_path / "p")])
    assert rc == 0
    capsys.readouterr()
    rc = cli_main(["solve", str(f), "--init", str(tmp_path / "p" / "solution.json"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "model: expected 'mee', got 'polar_power'" in err[0], err


def test_solution_files_of_internal_forms_are_refused(tmp_path):
    from lowthrust.solution import SolutionError, load_solution

    d = json.loads(json.dumps({"schema": "lowthrust.solution/1", "model": "mee_l"}))
    (tmp_path / "x.json").write_text(json.dumps(d))
    with pytest.raises(SolutionError):
        load_solution(tmp_path / "x.json")
