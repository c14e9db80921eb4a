"""Methods on the general model ``mee`` (issue 10): the Q-law with coasting and derived targets, the
MLM from a cold start on the issue's minimal rendezvous file, and the longitude grid written in time.

Tolerances: the re-flights (lowthrust's DOP853 at 1e-12 and the independent verifier) agree with
the solver's RK8 flight to ~1e-12 on these grids, so objective and target residuals are held to
1e-9 / 1e-8; the Q-law is a guidance law, held to its own stopping tolerance.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np

from conftest import shared_verifier
from lowthrust import solve
from lowthrust.cli import main as cli_main
from lowthrust.problem import parse_problem

# the minimal form, as written there (heliocentric, fuel, fixed time, all six elements)
MINIMAL = """schema = "lowthrust.problem/1"
name = "issue 10 minimal rendezvous"
model = "mee"
source = "issue 10 (illustrative numbers)"
[constants]
mu = 1.32712440018e20
thrust = 0.25
exhaust_velocity = 30000.0
[initial]
t = 0.0
p = 1.496e11
ex = 0.0
ey = 0.0
ix = 0.0
iy = 0.0
l = 0.0
m = 1000.0
[target]
p = 2.279e11
ex = 0.09
ey = 0.0
ix = 0.0
iy = 0.0
l = 5.5
[objective]
name = "fuel"
[final]
value = 4.0e7
[control]
step = 2.0e5
"""

# a one-revolution GEO transfer (60 N on 1500 kg, the shipped geo_60N.toml's orbits) in model mee
GEO60 = """schema = "lowthrust.problem/1"
name = "GEO 60 N in mee"
model = "mee"
source = "problems/geo_60N.toml in model mee"
[constants]
mu = 398600470000000.0
thrust = 60.0
exhaust_velocity = 19561.82
[initial]
t = 0.0
p = 11625000.0
ex = 0.75
ey = 0.0
ix = 0.0612
iy = 0.0
l = 3.141592653589793
m = 1500.0
[target]
p = 42165000.0
ex = 0.0
ey = 0.0
ix = 0.0
iy = 0.0
[objective]
name = "final_time"
[final]
free = true
guess = 60000.0
[control]
step = 600.0
"""


def _problem(text, **tables):
    data = tomllib.loads(text)
    for k, v in tables.items():
        data.setdefault("solver", {})[k] = v
    return parse_problem(data, "test.toml", text)


def test_minimal_rendezvous_file_solves_from_the_file_alone(tmp_path, measured):
    """MLM cold start (no guidance for a rendezvous: tangential thrust at the estimated throttle),
    longitude grid, written in time; verified by both verifiers, every target met, l included."""
    f = tmp_path / "minimal.toml"
    f.write_text(MINIMAL)
    rc = cli_main(["solve", str(f), "--method", "mlm", "--out", str(tmp_path / "o")])
    assert rc == 0
    d = json.loads((tmp_path / "o" / "solution.json").read_text())
    assert d["model"] == "mee" and d["independent"]["name"] == "t" and d["status"] == "converged"
    assert d["objective"]["name"] == "fuel" and 100.0 < d["objective"]["value"] < 300.0
    assert d["independent"]["end"] == 4.0e7 and d["targets"]["l"] == 5.5
    assert d["problem"]["grid"] == "longitude"
    rep = shared_verifier().check(d, 1e-12)
    msg = measured("minimal rendezvous: worst target residual re-flown (shared verifier)",
                   rep["max_target_residual"], 1e-8)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, msg
    # the control is piecewise constant in time on the longitude nodes' times; |u| <= 1
    u = np.asarray(d["control"]["values"])
    assert np.all(np.linalg.norm(u, axis=1) <= 1 + 1e-12)
    assert np.all(np.diff(d["control"]["nodes"]) > 0)


def test_qlaw_on_mee_coasts_below_its_effectivity_and_still_gets_there():
    # at 60 N the law's closest approach is 1.19e-2 (scaled) from GEO: both runs at tolerance 2e-2
    full = solve(_problem(GEO60, qlaw={"tolerance": 0.02}), "qlaw", progress=None)
    coast = solve(_problem(GEO60, qlaw={"effectivity": 0.5, "tolerance": 0.02}), "qlaw", progress=None)
    for sol in (full, coast):
        assert sol.status == "near_target", sol.message
        assert sol.verification["objective_rel_diff"] < 1e-9
    eta_full = np.linalg.norm(np.asarray(full.control["values"]), axis=1)
    eta = np.linalg.norm(np.asarray(coast.control["values"]), axis=1)
    assert np.allclose(eta_full, 1.0)  # effectivity 0: always thrust
    coasting = np.mean(eta < 1e-12)
    assert 0.05 < coasting < 0.9 and np.all((eta < 1e-12) | (np.abs(eta - 1) < 1e-12)), coasting
    # coasting where thrust is least effective costs time and saves propellant
    m = lambda s: s.initial_state[6] - s.final_state[6]  # noqa: E731
    assert coast.independent["end"] > full.independent["end"] and m(coast) < m(full)


def test_qlaw_steers_a_derived_target():
    """A target eccentricity with a free apse line (a Keplerian target without argp): the law
    steers e = |(ex, ey)| itself, and gets there."""
    text = GEO60.replace("[target]\np = 42165000.0\nex = 0.0\ney = 0.0\nix = 0.0\niy = 0.0",
                         "[target]\na_km = 30000.0\ne = 0.3\ni_deg = 0.0")
    p = _problem(text)
    assert set(p.targets) == {"p", "e", "ix", "iy"}
    sol = solve(p, "qlaw", progress=None)
    assert sol.status == "near_target", sol.message
    ex, ey = sol.final_state[1], sol.final_state[2]
    assert abs(math.hypot(ex, ey) - 0.3) < 0.01
    assert "e" in sol.derived_targets and "e" not in sol.targets
    assert sol.verification["target_residuals"]["e"] < 0.01


def test_geo_60N_mee_chain_gives_the_indirect_time():
    """One command from a cold start (plain solve: auto): the exact minimum time of this transfer
    (14.800364 h, the indirect method on geo_60N.toml: the same orbits, engine and mass). The
    direct stage alone lands in a two-revolution basin from the Q-law's flight (21.68 h,
    not_stationary); the indirect stage starts from its costates, and its end search finds the
    one-revolution minimum."""
    sol = solve(_problem(GEO60), progress=None)
    hours = sol.objective["value"] / 3600
    assert sol.converged and sol.extra["auto"]["chosen"] == "indirect", sol.message
    assert abs(hours - 14.800364) < 1e-6, hours
    assert sol.verification["max_target_residual"] < 1e-8
    search = sol.extra["auto"]["evidence"]["end_search"]
    assert search["minima"] >= 1 and search["revolutions_scanned"][0] < 1.1
