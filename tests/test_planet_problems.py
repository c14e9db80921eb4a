"""Problems from dates: a departure from a planet at the epoch and a rendezvous with a planet after
the time of flight (lowthrust.problem.boundary), solved, written with the schema's boundary record,
re-derived by the shared verifier, and exported in the frame the OEM names."""

from __future__ import annotations

import json
import math
import re
import tomllib

import numpy as np
import pytest

from conftest import REPO, shared_verifier
from lowthrust import ProblemError, ephemeris, problem_from_dict
from lowthrust.epochs import mjd2000_tdb
from lowthrust.models.conversions import mee_to_cartesian

FILE = REPO / "problems" / "earth_mars_2033.toml"


def _data(**changes):
    data = tomllib.loads(FILE.read_text())
    for key, value in changes.items():
        parts = key.split(".")
        table = data
        for p in parts[:-1]:
            table = table.setdefault(p, {})
        if value is None:
            table.pop(parts[-1], None)
        else:
            table[parts[-1]] = value
    return data


def test_the_boundary_states_are_the_planets(measured):
    p = problem_from_dict(_data())
    t0 = mjd2000_tdb("2033-01-01T00:00:00 TDB")
    mu = p.constants["mu"]
    r, v = mee_to_cartesian(*p.x0[:6], mu)
    rb, vb = ephemeris.state("earth", t0, "de440", "ecliptic_j2000")
    assert np.linalg.norm(r - rb) / np.linalg.norm(rb) < 1e-14 and np.linalg.norm(v - vb) / np.linalg.norm(vb) < 1e-14
    tg = p.targets
    rt, vt = mee_to_cartesian(tg["p"], tg["ex"], tg["ey"], tg["ix"], tg["iy"], tg["l"], mu)
    rm, vm = ephemeris.state("mars", t0 + 450.0, "de440", "ecliptic_j2000")
    assert np.linalg.norm(rt - rm) / np.linalg.norm(rm) < 1e-14 and np.linalg.norm(vt - vm) / np.linalg.norm(vm) < 1e-14
    assert p.frame == "ecliptic_j2000" and "m" not in tg
    b = p.boundary
    assert b["initial"]["epoch_tdb"] == t0 and b["final"]["epoch_tdb"] == t0 + 450.0
    assert b["final"]["match"] == "rendezvous" and b["initial"]["provider"] == "de440"
    # 450 d on the mean of the Earth's and Mars's orbits (period 1.42 yr): 0.87 turns; the arrival
    # longitude the first one past the departure's, counted from it
    assert b["final"]["revolutions"] == 0 and p.x0[5] < tg["l"] < p.x0[5] + 2 * math.pi


def test_revolutions_named_and_guessed():
    one = problem_from_dict(_data(**{"target.revolutions": 1}))
    zero = problem_from_dict(_data())
    assert one.targets["l"] - zero.targets["l"] == pytest.approx(2 * math.pi, abs=1e-12)
    long = problem_from_dict(_data(**{"final.value_d": 1300.0}))  # 3.5 turns of the mean orbit at ~ 2.5
    assert long.boundary["final"]["revolutions"] == 2


def test_launch_vinf_is_added_to_the_planets_velocity():
    vinf = [1.0, -2.0, 0.5]  # km/s
    p = problem_from_dict(_data(**{"initial.vinf_km_s": vinf}))
    r, v = mee_to_cartesian(*p.x0[:6], p.constants["mu"])
    _, vb = ephemeris.state("earth", p.boundary["initial"]["epoch_tdb"])
    assert np.allclose(v - vb, np.array(vinf) * 1e3, atol=1e-8)
    assert p.boundary["initial"]["vinf"] == pytest.approx([1e3, -2e3, 500.0])


def test_icrf_frame_and_other_providers():
    ecl = problem_from_dict(_data())
    icrf = problem_from_dict(_data(frame="icrf"))
    assert icrf.frame == "icrf" and icrf.boundary["initial"]["frame"] == "icrf"
    inc = 2 * math.degrees(math.atan(math.hypot(icrf.x0[3], icrf.x0[4])))
    assert abs(inc - 23.44) < 0.01  # the Earth's orbit seen from the equator of J2000
    assert 2 * math.degrees(math.atan(math.hypot(ecl.x0[3], ecl.x0[4]))) < 0.01
    approx = problem_from_dict(_data(ephemeris="jpl_approx"))
    assert abs(approx.x0[0] / ecl.x0[0] - 1) < 1e-3  # the EMB's approximate orbit against the Earth's


@pytest.mark.parametrize("changes, fragment", [
    ({"epoch": None}, "epoch: missing: a problem with [initial] body needs the epoch"),
    ({"final.value_d": None}, "final.value: an arrival at a body needs the time of flight"),
    ({"initial.body": "pluto"}, "initial.body: unknown body 'pluto' for ephemeris 'de440'"),
    ({"target.match": "flyby"}, "target.match: expected one of rendezvous, position"),
    ({"target.match": "position", "target.revolutions": 1}, "target.revolutions: an arrival at the body's "
                                                              "position fixes no true longitude"),
    ({"target.vinf_max_km_s": 1.0}, "target.vinf_max: a rendezvous arrives at the body's velocity"),
    ({"target.match": "position", "target.vinf_max_km_s": -1.0}, "target.vinf_max_km_s: expected a number >= 0"),
    ({"target.match": "position", "control.grid": "longitude"}, "control.grid: a target on position needs a "
                                                                "grid in time"),
    ({"target.revolutions": -1}, "target.revolutions: expected a whole number >= 0"),
    ({"initial.vinf_km_s": [1.0, 2.0]}, "initial.vinf_km_s: expected three finite numbers"),
    ({"initial.a_km": 1.5e8}, "initial.a_km: unknown key beside body"),
    ({"initial.m": None}, "initial.m: missing"),
    ({"ephemeris": "de999"}, "ephemeris: expected one of"),
    ({"frame": "galactic"}, "frame: expected one of"),
    ({"ephemeris": "jpl_approx", "target.body": "moon"}, "target.body: unknown body 'moon' for ephemeris "
                                                         "'jpl_approx'"),
    ({"ephemeris": "de421", "epoch": "2060-01-01T00:00:00 TDB"}, "initial.body: ephemeris 'de421' covers"),
    ({"epoch": "2033-01-01T00:00:00 XYZ"}, "epoch: unknown time scale 'XYZ'"),
])
def test_bad_planet_input_is_one_line_naming_the_field(changes, fragment):
    with pytest.raises(ProblemError) as exc:
        problem_from_dict(_data(**changes), name="em")
    text = str(exc.value)
    assert text.startswith("<em>: ") and fragment in text and "\n" not in text, text


def test_solve_verify_and_export_a_rendezvous_at_dates(tmp_path, measured):
    """`lowthrust solve` of the shipped Earth -> Mars file: converged, the bang-bang optimum by the
    indirect stage, no worse than the direct one; the file's boundary record re-derived by the shared
    verifier (and lowthrust's own); the OEM's first and last states are the planets' in EME2000 at
    the UTC epochs it names."""
    from conftest import run_cli

    rc, out, err = run_cli(["solve", str(FILE), "--out", str(tmp_path), "--no-plots"])
    assert rc == 0, err + out
    d = json.loads((tmp_path / "solution.json").read_text())
    assert d["status"] == "converged" and d["frame"] == "ecliptic_j2000"
    assert d["boundary"]["final"]["epoch_tdb"] == pytest.approx(d["boundary"]["initial"]["epoch_tdb"] + 450.0,
                                                                abs=1e-9)
    auto = d["extra"]["auto"]
    assert auto["chosen"] == "indirect"
    # the file names no revolution count: auto tried the guess and one either side (none below 0)
    revs = d["extra"]["revolutions"]
    assert [r["revolutions"] for r in revs["scanned"]] == [0, 1] and revs["chosen"] == revs["guess"] == 0
    assert min(r["objective"] for r in revs["scanned"] if r["verified"]) >= d["objective"]["value"] - 1e-9
    direct = [s for s in auto["stages"] if s["stage"] == "direct"][0]
    assert d["objective"]["value"] <= direct["objective"] + 1e-9
    rep = shared_verifier().check(d, 1e-12)
    worst = max(v for k, v in rep["target_residuals"].items())
    assert worst < 1e-9, measured("Earth -> Mars at dates: worst target / boundary residual (shared verifier)",
                                  worst, 1e-9)
    if "boundary.final.r" in rep["target_residuals"]:  # the shared verifier re-derives the planets
        assert rep["target_residuals"]["boundary.final.v"] < 1e-9
    own = d["verification"]["target_residuals"]
    assert own["boundary.initial.r"] < 1e-12 and own["boundary.final.r"] < 1e-9 and own["boundary.final.v"] < 1e-9

    rc, out, err = run_cli(["export", str(tmp_path / "solution.json"), "--format", "oem"])
    assert rc == 0, err
    import warnings

    from oem import OrbitEphemerisMessage

    with warnings.catch_warnings():  # astropy calls 2033's UTC "dubious" (leap seconds unknown yet)
        warnings.simplefilter("ignore")
        oem = OrbitEphemerisMessage.open(str(tmp_path / "solution.oem"))
        seg = oem.segments[0]
        states = list(seg.states)
        stamps = [s.epoch.utc.isot + "Z" for s in (states[0], states[-1])]
    assert seg.metadata["REF_FRAME"] == "EME2000" and seg.metadata["CENTER_NAME"] == "SUN"
    for state, stamp, side in zip((states[0], states[-1]), stamps, ("initial", "final")):
        epoch_tdb = mjd2000_tdb(stamp)
        r, v = ephemeris.state(d["boundary"][side]["body"], epoch_tdb, "de440", "icrf")
        dr = float(np.linalg.norm(np.asarray(state.position) * 1e3 - r))
        tol = 5e3 if side == "initial" else 5e4  # the OEM's last sample lies up to a microsecond before the end
        assert dr < tol, measured(f"OEM {side} state vs the planet in EME2000 [m]", dr, tol)


# ------------------------------------------------------------------------------ porkchop

def test_porkchop_axes_parse_dates_and_days():
    from lowthrust.sweep import SweepError
    from lowthrust.sweep.porkchop import parse_axis

    deps = parse_axis("2033-01-01:2033-01-31:4", "--departure", dates=True)
    t0 = mjd2000_tdb("2033-01-01T00:00:00 TDB")
    assert deps == pytest.approx([t0, t0 + 10, t0 + 20, t0 + 30], abs=1e-9)
    assert parse_axis("12054,12060.5", "--departure", dates=True) == [12054.0, 12060.5]
    assert parse_axis("2033-01-01T12:00:00:2033-01-02T12:00:00:2", "--departure", dates=True) == \
        pytest.approx([t0 + 0.5, t0 + 1.5])
    assert parse_axis("300:500:5", "--tof", dates=False) == [300.0, 350.0, 400.0, 450.0, 500.0]
    for text, fragment in (("2033-13-01:2033-12-01:3", "--departure"), ("tomorrow:2033-01-01:3", "expected a date"),
                           ("300:500", "START:STOP:NUM"), ("300,300", "given twice")):
        with pytest.raises(SweepError, match=fragment):
            parse_axis(text, "--departure" if "2033" in text or "tomorrow" in text else "--tof",
                       dates="2033" in text or "tomorrow" in text)


def test_porkchop_refuses_a_problem_without_planets(tmp_path):
    from conftest import run_cli

    rc, out, err = run_cli(["porkchop", REPO / "problems" / "geo_3N_mee.toml", "--departure", "12000:12010:2",
                            "--tof", "300:400:2", "--out", tmp_path])
    assert rc == 2 and "needs [initial] body or [target] body" in err and err.count("\n") == 1, err


def test_porkchop_grid_on_the_embedded_cluster(tmp_path, measured):
    """A 6 x 5 porkchop of the shipped Earth -> Mars file (the direct method on 10-day steps): every
    cell converged and verified, each cell's planets those of its own dates (the shared verifier
    re-derives them), a warm-started cell no better than the exact (indirect) optimum of the same
    dates solved alone by `auto`, and within 1 % of it (a 10-day grid of constant controls is a
    subset of the controls: it cannot beat the extremal it converges to; measured 280.85 against
    280.12 kg at the shortest flight, where the MLM from the file's own start stops at 294.74).
    Without the polish that cell depended on the workers' order: 281.11, 284.85 or 297.85 kg; the
    polish kept 41 of its 90 re-solves (a cell may improve twice), the largest gain 13.9 %. The plot and
    the best cell written."""
    from conftest import run_cli

    rc, out, err = run_cli(["porkchop", FILE, "--departure", "2032-11-01:2033-02-19:6", "--tof", "330:450:5",
                            "--set", "control.step_d=10.0", "--out", tmp_path, "--workers", "2", "--no-refine"])
    assert rc == 0, err + out
    from lowthrust.sweep.porkchop import read_rows

    rows = read_rows(tmp_path)
    assert len(rows) == 30 and all(r["status"] == "converged" for r in rows)
    assert (tmp_path / "porkchop.png").is_file() and "porkchop: best converged cell: departure" in out
    ver = shared_verifier()
    cell = rows[0]  # the first date, the shortest flight: the hardest cell
    d = json.loads((tmp_path / cell["case"] / "solution.json").read_text())
    assert abs(d["boundary"]["initial"]["epoch_tdb"] - cell["epoch"]) < 1e-9
    assert abs(d["boundary"]["final"]["epoch_tdb"] - cell["epoch"] - cell["final.value_d"]) < 1e-9
    rep = ver.check(d, 1e-12)
    worst = max(rep["target_residuals"].values())
    assert worst < 1e-8, measured("porkchop cell: worst target / boundary residual (shared verifier)", worst, 1e-8)
    alone = problem_from_dict({**_data(**{"epoch": cell["epoch"], "final.value_d": cell["final.value_d"],
                                          "control.step_d": 10.0})})
    from lowthrust import solve

    sol = solve(alone)
    assert sol.converged and sol.method == "indirect"
    rel = (cell["objective"] - sol.objective["value"]) / sol.objective["value"]
    assert -1e-9 < rel < 0.01, measured("porkchop cell (polished) above its dates' exact optimum", rel, 0.01)
    polish = re.search(r"sweep: polish: (\d+) re-solves, (\d+) kept", out)
    assert polish and int(polish[1]) >= 30 and int(polish[2]) >= 1, out[-2000:]
    # the refinement's problem (solved in test_porkchop_refines_its_best_cell, --full): the best
    # cell's file with its departure (and, for minimum fuel, its time of flight) free within one
    # grid spacing either side
    from lowthrust.sweep.porkchop import best_cell, refined_problem

    best = best_cell(rows)
    deps = sorted({r["epoch"] for r in rows})
    ref = refined_problem(best, tmp_path, deps, [330.0, 360.0, 390.0, 420.0, 450.0])
    ini = ref.boundary["initial"]
    assert ini["epoch_tdb"] == pytest.approx(best["epoch"], abs=1e-9)
    assert (ini["epoch_min"], ini["epoch_max"]) == pytest.approx((best["epoch"] - 22.0, best["epoch"] + 22.0), abs=1e-6)
    assert ref.boundary["final"]["time_of_flight"]["lower"] == pytest.approx((best["final.value_d"] - 30.0) * 86400.0)
    assert "no-refine" not in out and "refining the best cell" not in out


@pytest.mark.slow
def test_porkchop_refines_its_best_cell(tmp_path, measured):
    """A 3 x 3 porkchop around the 2033 minimum, then its best cell refined by a free-epoch, free
    time-of-flight solve (auto: the window search, the indirect method's exact optimum): no worse
    than the best cell, inside one spacing of it, its derivatives zero there, verified, and marked
    on the plot (measured: 175.130401 kg at the best cell, 175.109321 refined, 12053.58 TDB and
    439.87 d, 4 min 36 s in all with one worker)."""
    from conftest import run_cli

    rc, out, err = run_cli(["porkchop", FILE, "--departure", "2032-12-10:2033-01-21:3", "--tof", "420:480:3",
                            "--set", "control.step_d=10.0", "--out", tmp_path, "--workers", "1"])
    assert rc == 0, err + out
    from lowthrust.sweep.porkchop import best_cell, read_rows

    best = best_cell(read_rows(tmp_path))
    d = json.loads((tmp_path / "refined" / "solution.json").read_text())
    assert d["status"] == "converged" and d["objective"]["value"] <= best["objective"] + 1e-9
    ini = d["boundary"]["initial"]
    assert abs(ini["epoch_tdb"] - best["epoch"]) <= 21.0 + 1e-9
    w = d["extra"]["window"]
    if not w["held_by_bound"]:
        g = max(abs(w["gradient"]["epoch"]), abs(w["gradient"]["time_of_flight"]))
        assert g < 1e-4, measured("refined porkchop cell: its derivatives [kg/day]", g, 1e-4)
    rep = shared_verifier().check(d, 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-9
    assert "porkchop: refined: departure" in out and (tmp_path / "porkchop.png").is_file()


# ------------------------------------------------------------------------------ a free departure

def _coarse(**changes):
    """The shipped Earth -> Mars file on 10-day steps (the tests' speed), with ``changes``."""
    return problem_from_dict(_data(**{"control.step_d": 10.0, **changes}))


@pytest.fixture(scope="module")
def exact_at_dates():
    """Exact optima (auto: the indirect stage) of the coarse file at the epoch and one day either
    side, with no launch v-infinity, and the sensitivities of the middle one."""
    from lowthrust import solve
    from lowthrust.pipeline.window import gradients

    t0 = mjd2000_tdb("2033-01-01T00:00:00 TDB")
    out = {}
    for dt in (-1.0, 0.0, 1.0):
        p = _coarse(epoch=t0 + dt)
        sol = solve(p, progress=None)
        assert sol.converged and sol.method == "indirect"
        out[dt] = (p, sol)
    p, sol = out[0.0]
    return out, gradients(sol, p)


def test_sensitivities_of_the_optimum_agree_with_finite_differences(exact_at_dates, measured):
    """The envelope theorem on the exact optimum: dJ*/depoch = -lambda(t0).dx0/dtau + lambda(tf).dxT/dtau
    (the time of flight held) against the central difference of the optima a day either side; the
    direct method's discrete adjoint gives the same derivative only roughly (its stationarity)."""
    out, g = exact_at_dates
    fd = (out[1.0][1].objective["value"] - out[-1.0][1].objective["value"]) / 2.0
    assert g["source"].startswith("indirect")
    err = abs(g["epoch"] - fd)
    tol = 0.02 * abs(fd) + 1e-3
    assert err < tol, measured(f"dJ*/depoch: costates {g['epoch']:.6g} against differences {fd:.6g} kg/day", err, tol)


def test_launch_vinf_bound_lies_along_the_primer_and_saves_propellant(exact_at_dates, measured):
    """|vinf| <= 1 km/s, direction free: the answer's v-infinity on the bound, along -dJ*/dvinf
    (the primer vector at departure), and less propellant than no v-infinity at the same date;
    the shared verifier checks the bound and the planets."""
    from lowthrust import solve

    out, _ = exact_at_dates
    none = out[0.0][1].objective["value"]
    sol = solve(_coarse(**{"initial.vinf_max_km_s": 1.0}), progress=None)
    assert sol.converged and sol.method == "indirect"
    w = sol.extra["window"]
    v = np.asarray(w["vinf"])
    assert abs(np.linalg.norm(v) - 1000.0) < 1e-9
    gv = np.asarray(w["gradient"]["vinf"])
    angle = math.acos(float(-gv @ v / (np.linalg.norm(gv) * np.linalg.norm(v))))
    assert angle < 1e-3, measured("vinf against the primer direction at departure [rad]", angle, 1e-3)
    assert sol.objective["value"] < none - 10.0  # 147.64 against 175.11 kg: measured
    d = sol.to_dict()
    assert d["boundary"]["initial"]["vinf_max"] == 1000.0
    rep = shared_verifier().check(d, 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-9


def test_free_departure_epoch_in_a_window(exact_at_dates, measured):
    """A 60-day window around the epoch: the answer no worse than the exact optima at the fixed
    dates tried (the epoch and a day either side) and than every direct point of its scan, with its
    epoch derivative zero (or its sign pushing against the window's bound); verified."""
    from lowthrust import solve

    out, _ = exact_at_dates
    p = _coarse(**{"initial.epoch_min": "2032-12-01T00:00:00 TDB", "initial.epoch_max": "2033-01-30T00:00:00 TDB"})
    sol = solve(p, progress=None)
    assert sol.converged and sol.method == "indirect"
    w = sol.extra["window"]
    J = sol.objective["value"]
    fixed = min(s.objective["value"] for _, s in out.values())
    assert J <= fixed + 1e-9, (J, fixed)
    scan = [pt["objective"] for pt in w["points"] if pt["stage"].startswith("scan") and pt["status"] == "converged"]
    assert len(scan) == 13 and J <= min(scan) + 1e-9
    lo, hi = w["free"]["epoch"]
    assert lo <= w["epoch_tdb"] <= hi
    g = w["gradient"]["epoch"]
    if not w["held_by_bound"]:
        assert abs(g) < 1e-3, measured("dJ*/depoch at the window's optimum [kg/day]", abs(g), 1e-3)
    d = sol.to_dict()
    ini = d["boundary"]["initial"]
    assert ini["epoch_min"] == lo and abs(ini["epoch_tdb"] - w["epoch_tdb"]) < 1e-12
    from lowthrust.solution.summary import summary_lines

    text = "\n".join(summary_lines(sol))
    assert "departs earth " in text and "arrives at mars " in text and "free departure: epoch searched over" in text
    rep = shared_verifier().check(d, 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-9


def test_free_time_of_flight_to_a_moving_planet(exact_at_dates, measured):
    """A free time of flight within 430 - 470 d (the arrival epoch moves with it): the answer's
    dJ*/dT = -H(tf) + lambda(tf).dxT/dT, checked first against the central difference of the fixed
    450 +- 1 d optima, is zero there or pushes against a bound, and the answer is no worse than the
    fixed 450 d one."""
    from lowthrust import solve
    from lowthrust.pipeline.window import gradients

    fixed = []
    for tof in (449.0, 451.0):
        s = solve(_coarse(**{"final.value_d": tof}), progress=None)
        assert s.converged
        fixed.append(s.objective["value"])
    p, mid = _coarse(), exact_at_dates[0][0.0][1]
    g = gradients(mid, p)["time_of_flight"]
    fd = (fixed[1] - fixed[0]) / 2.0
    assert abs(g - fd) < 0.02 * abs(fd) + 1e-6, measured("dJ*/dT: costates against differences [kg/day]",
                                                          abs(g - fd), 0.02 * abs(fd) + 1e-6)
    free = _coarse(**{"final.value_d": None, "final.free": True, "final.guess_d": 450.0, "final.lower_d": 430.0,
                      "final.upper_d": 470.0})
    assert free.boundary["final"]["time_of_flight"] == {"guess": 450 * 86400.0, "lower": 430 * 86400.0,
                                                        "upper": 470 * 86400.0}
    sol = solve(free, progress=None)
    assert sol.converged
    w = sol.extra["window"]
    assert 430.0 <= w["time_of_flight_d"] <= 470.0
    assert sol.objective["value"] <= mid.objective["value"] + 1e-9
    if not w["held_by_bound"]:
        gt = abs(w["gradient"]["time_of_flight"])
        assert gt < 1e-4, measured("dJ*/dT at the free arrival's optimum [kg/day]", gt, 1e-4)
    rep = shared_verifier().check(sol.to_dict(), 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-9


def test_window_input_is_checked():
    for changes, fragment in (
            ({"initial.epoch_min": "2033-02-01T00:00:00 TDB", "initial.epoch_max": "2033-03-01T00:00:00 TDB"},
             "epoch: the epoch (where the window's search starts) must lie inside"),
            ({"initial.epoch_min": "2032-12-01T00:00:00 TDB"}, "initial.epoch_max: missing"),
            ({"initial.epoch_min": 12100.0, "initial.epoch_max": 12000.0}, "initial.epoch_max: must be later"),
            ({"initial.vinf_max_km_s": -1.0}, "initial.vinf_max_km_s: expected a number >= 0"),
            ({"initial.vinf_max_km_s": 0.5, "initial.vinf_km_s": [1.0, 0.0, 0.0]}, "is above vinf_max"),
            ({"final.value_d": None, "final.free": True, "final.guess_d": 450.0}, "final.lower: missing"),
            # minimum time to the planet is built (its own tests); from a departure window it is not
            ({"final.value_d": None, "final.free": True, "final.guess_d": 450.0, "final.lower_d": 430.0,
              "final.upper_d": 470.0, "objective.name": "final_time", "initial.epoch_min": "2032-12-01T00:00:00 TDB",
              "initial.epoch_max": "2033-01-30T00:00:00 TDB"}, "initial.epoch_min: minimum time from a departure "
                                                              "window is not built")):
        with pytest.raises(ProblemError) as exc:
            problem_from_dict(_data(**changes), name="em")
        assert fragment in str(exc.value), str(exc.value)


def test_plot_shows_the_planets_at_both_dates():
    """The XY view names the planets' orbits and marks each planet at the departure and at the
    arrival; the arrival planet's mark is the trajectory's end (a rendezvous), within 1e-9."""
    from lowthrust import solve
    from lowthrust.plotting import canvas
    from lowthrust.plotting.figures import add_trajectory_xy

    sol = solve(_coarse(), method="mlm", progress=None)
    fig, ax = canvas.subplots()
    add_trajectory_xy(sol, ax)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert "Earth's orbit at departure (osculating)" in lines and "Mars' orbit at arrival (osculating)" in lines
    arrival = [k for k in lines if k.startswith("Mars at arrival (2034-03-27")]
    assert arrival and any(k.startswith("Earth at departure (2033-01-01") for k in lines)
    end = lines["end"].get_xydata()[0]
    mark = lines[arrival[0]].get_xydata()[0]
    assert np.linalg.norm(end - mark) < 1e-9 * np.linalg.norm(mark)
    assert "ecliptic J2000" in ax.get_title()


def test_a_coarse_grid_is_drawn_along_the_flown_orbit():
    """10-day steps on a 450-day flight: 46 nodes for 0.94 revolutions. The trajectory drawn is
    re-flown between them (180 samples a revolution): no chord longer than 4 deg of the orbit, and
    every drawn point on the flight (the stored nodes among them, to 1e-9)."""
    from lowthrust import solve
    from lowthrust.plotting import canvas
    from lowthrust.plotting.figures import _cartesian, add_trajectory_xy

    sol = solve(_coarse(), method="mlm", progress=None)
    assert len(sol.trajectory["s"]) < 100
    xyz, unit = _cartesian(sol)
    r = np.linalg.norm(xyz, axis=1)
    chords = np.linalg.norm(np.diff(xyz, axis=0), axis=1) / r[:-1]
    assert unit == "AU" and len(xyz) >= 160 and chords.max() < math.radians(4.0)
    fig, ax = canvas.subplots()
    add_trajectory_xy(sol, ax)
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "trajectory")
    assert len(line.get_xdata()) == len(xyz)
    end = np.asarray(mee_to_cartesian(*sol.final_state[:6], sol.constants["mu"])[0]) / 149_597_870_700.0
    assert np.linalg.norm(xyz[-1] - end) < 1e-9 * np.linalg.norm(end)


def test_the_reviews_edge_cases():
    """A free arrival needs a departure at a date; a bad unit beside a body is one line; an arrival
    from an orbit in units counts its revolutions; a window whose search would leave the ephemeris is
    refused at load; a departure at t0 > 0 keeps its date through the search; a porkchop ignores rows
    of another grid; a re-flight that cannot place a planet says so; a time may be fractional where
    the file wrote a whole number."""
    from lowthrust.problem.boundary import fixed_at
    from lowthrust.sweep.spec import _coerce

    orbit = {"initial.body": None, "initial.t": 0.0, "initial.a_km": 1.496e8, "initial.e": 0.0, "initial.i_deg": 0.0,
             "initial.nu_deg": 0.0}
    for changes, fragment in (
            ({**orbit, "final.value_d": None, "final.free": True, "final.guess_d": 450.0, "final.lower_d": 430.0,
              "final.upper_d": 470.0}, "final.free: a free time of flight to a moving body is searched from a"),
            ({"initial.t_foo": 0.0}, "initial.t_foo: unknown unit"),
            ({"ephemeris": "jpl_approx", "epoch": "2048-06-01T00:00:00 TDB",  # arrives 2049-08 at the guess,
              "initial.epoch_min": "2048-05-01T00:00:00 TDB",                # 2050-03 from the window's end
              "initial.epoch_max": "2048-12-31T00:00:00 TDB"},
             "the search would reach beyond the ephemeris")):
        with pytest.raises(ProblemError) as exc:
            problem_from_dict(_data(**changes), name="em")
        assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    p = problem_from_dict(_data(**orbit))  # from an orbit in km: the arrival nearest the mean orbit's
    a = 0.5 * (1.496e11 + p.targets["p"] / (1 - p.targets["ex"] ** 2 - p.targets["ey"] ** 2))
    reach = p.x0[5] + 450 * 86400 * math.sqrt(p.constants["mu"] / a**3)
    assert abs(p.targets["l"] - reach) <= math.pi + 1e-9 and p.targets["l"] > p.x0[5]
    late = problem_from_dict(_data(**{"initial.t": 86400.0, "initial.epoch_min": "2032-12-01T00:00:00 TDB",
                                      "initial.epoch_max": "2033-01-30T00:00:00 TDB"}))
    t0 = mjd2000_tdb("2033-01-02T00:00:00 TDB")
    assert late.boundary["initial"]["epoch_tdb"] == pytest.approx(t0, abs=1e-9)
    v = fixed_at(late, t0 + 5.0, [0.0, 0.0, 0.0])
    assert v.boundary["initial"]["epoch_tdb"] == pytest.approx(t0 + 5.0, abs=1e-9)
    assert abs((v.targets["l"] - v.x0[5]) - (late.targets["l"] - late.x0[5])) < math.pi  # no jump of a turn
    assert _coerce("final.value_d", 450, [133.3]) == [133.3]

    from lowthrust import fly_problem, verify_solution
    from lowthrust.sweep.porkchop import porkchop_plot

    sol = fly_problem(_coarse(), verify=False)
    rec = {**sol.problem, "boundary": {**sol.problem["boundary"],
                                       "initial": {**sol.problem["boundary"]["initial"], "provider": "de999"}}}
    rep = verify_solution(sol.with_(problem=rec))
    assert not rep["ok"] and "the boundary cannot be checked" in rep["message"]
    rows = [{"epoch": 1.0, "final.value_d": 2.0, "status": "converged", "objective": 1.0, "objective_name": "fuel"},
            {"epoch": 9.0, "final.value_d": 9.0, "status": "converged", "objective": 1.0, "objective_name": "fuel"}]
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        assert porkchop_plot(rows, [1.0, 3.0], [2.0, 4.0], "propellant [kg]", Path(d)).is_file()


def test_burn_arcs_are_marked_on_the_static_trajectory():
    """Minimum fuel: the XY view draws the burn arcs over the trajectory, on the points whose
    control has thrust and nowhere else."""
    from lowthrust import solve
    from lowthrust.export.series import control_at, elapsed_end
    from lowthrust.plotting import canvas
    from lowthrust.plotting.figures import _cartesian, add_trajectory_xy

    sol = solve(_coarse(), method="mlm", progress=None)
    fig, ax = canvas.subplots()
    add_trajectory_xy(sol, ax)
    burn = next(ln for ln in ax.get_lines() if ln.get_label() == "burn arcs")
    x = np.asarray(burn.get_xdata(), float)
    xyz, _ = _cartesian(sol)
    t = float(sol.independent["start"]) + np.linspace(0.0, elapsed_end(sol), len(xyz))
    thrust = np.linalg.norm(np.asarray(control_at(sol, t)), axis=1) > 1e-3
    drawn = np.isfinite(x)
    assert thrust.any() and (~thrust).any() and drawn[thrust].all()
    assert not (drawn & ~thrust & ~np.concatenate([[False], thrust[:-1]])).any()  # only burns (and their ends)


# ------------------------------------------------------------------------------ a position-only arrival

@pytest.fixture(scope="module")
def at_position():
    """The coarse file's arrival at Mars' position alone (its velocity free), exact (auto: the
    indirect stage), and the same at 449 and 451 days."""
    from lowthrust import solve

    out = {}
    for tof in (449.0, 450.0, 451.0):
        p = _coarse(**{"target.match": "position", "final.value_d": tof})
        out[tof] = (p, solve(p, progress=None))
    return out


def test_position_arrival_frees_the_velocity(exact_at_dates, at_position, measured):
    """``match = "position"``: the flight ends at Mars' position (the shared verifier re-derives it:
    ``boundary.final.r``, no velocity residual), on a grid in time (the longitude form has no
    position), exactly (the indirect stage from the direct one, no worse than it), with less
    propellant than the rendezvous at the same dates (fewer conditions)."""
    p, sol = at_position[450.0]
    assert p.grid == "scaled" and p.boundary["final"]["match"] == "position"
    assert sol.converged and sol.method == "indirect", sol.message
    direct = [c for c in sol.extra["auto"]["stages"] if c["stage"] == "direct" and c["verified"]]
    assert direct and sol.objective["value"] <= direct[0]["objective"] + 1e-9
    rendezvous = exact_at_dates[0][0.0][1].objective["value"]
    assert sol.objective["value"] < rendezvous - 30.0  # 110.69 against 175.11 kg: measured
    d = sol.to_dict()
    assert "position" not in d["targets"] and "position" not in (d.get("derived_targets") or {})
    rep = shared_verifier().check(d, 1e-12)
    res = rep["target_residuals"]
    assert "boundary.final.v" not in res
    assert res["boundary.final.r"] < 1e-9, measured("position arrival: boundary.final.r (shared verifier)",
                                                    res["boundary.final.r"], 1e-9)
    from lowthrust.solution.summary import boundary_lines

    assert "(position, v-infinity 4.55" in boundary_lines(sol)[0]  # what a capture must remove: 4.555 km/s


def test_position_arrival_sensitivity_to_the_time_of_flight(at_position, measured):
    """The free arrival velocity changes the arrival term of dJ*/dT: ``lambda(tf) . dx`` with ``dx``
    moving the final position with the planet's (`pipeline.window._position_motion`), against the
    central difference of the optima a day either side."""
    from lowthrust.pipeline.window import gradients

    assert all(s.converged for _, s in at_position.values())
    p, mid = at_position[450.0]
    g = gradients(mid, p)["time_of_flight"]
    fd = (at_position[451.0][1].objective["value"] - at_position[449.0][1].objective["value"]) / 2.0
    tol = 0.02 * abs(fd) + 1e-4
    assert abs(g - fd) < tol, measured("position arrival dJ*/dT: costates against differences [kg/day]",
                                       abs(g - fd), tol)


def test_arrival_vinf_bound_by_its_active_set(at_position, measured):
    """``vinf_max`` on a position-only arrival is an inequality: a bound the unbounded answer keeps
    leaves that answer; a tighter one holds the answer on it (|v_inf| = bound to the verifier's
    tolerance), costing propellant; the shared verifier checks the bound's excess."""
    from lowthrust import ephemeris, solve

    _, free = at_position[450.0]
    fin = free.problem["boundary"]["final"]
    vb = ephemeris.state("mars", fin["epoch_tdb"], "de440", "ecliptic_j2000")[1]
    v_free = float(np.linalg.norm(mee_to_cartesian(*free.final_state[:6], free.constants["mu"])[1] - vb))
    assert v_free > 2000.0  # 4.555 km/s: measured
    loose = solve(_coarse(**{"target.match": "position", "target.vinf_max_km_s": 2 * v_free / 1e3}),
                  method="mlm", progress=None)
    assert loose.converged and loose.extra["arrival"]["active"] is False
    tight = solve(_coarse(**{"target.match": "position", "target.vinf_max_km_s": 1.0}), method="mlm", progress=None)
    a = tight.extra["arrival"]
    assert tight.converged and a["active"] is True and a["unbounded"]["vinf"] > 1000.0
    assert abs(a["vinf"] - 1000.0) < 1e-6 * 24e3, measured("arrival |v_inf| on its 1 km/s bound [m/s]",
                                                           abs(a["vinf"] - 1000.0), 1e-6 * 24e3)
    assert tight.objective["value"] > a["unbounded"]["objective"] + 10.0  # 149.7 against 110.9 kg: measured
    d = tight.to_dict()
    assert d["boundary"]["final"]["vinf_max"] == 1000.0 and "vinf" not in (d.get("derived_targets") or {})
    rep = shared_verifier().check(d, 1e-12)
    assert rep["target_residuals"]["boundary.final.vinf_max"] < 1e-9
    assert max(rep["target_residuals"].values()) < 1e-9


def test_arrival_vinf_bound_exactly_by_continuation_from_the_unbounded_extremal(at_position, measured):
    """The indirect method on the bound: the exact extremal without it (4.555 km/s at Mars) shot to
    its own arrival, then continued in the targets to ``|v_inf| = 1 km/s``
    (`indirect.fuel.TargetContinuation`) and down the smoothing to bang-bang: converged, on the
    bound, below the direct answer (the grid's optimum lies above the continuous one), above the
    unbounded optimum, and re-derived by the shared verifier. (Before, the shooting from the direct
    answer's costates did not converge and the direct answer stood.)"""
    from lowthrust import solve

    _, free = at_position[450.0]
    sol = solve(_coarse(**{"target.match": "position", "target.vinf_max_km_s": 1.0}), init=free, progress=None)
    assert sol.converged and sol.method == "indirect", sol.message
    assert sol.extra["start"] == "target continuation"
    a = sol.extra["arrival"]
    assert a["active"] is True and abs(a["vinf"] - 1000.0) < 1e-6, measured(
        "bounded arrival |v_inf| - 1 km/s, indirect [m/s]", abs(a["vinf"] - 1000.0), 1e-6)
    direct = [c for c in sol.extra["auto"]["stages"] if c["stage"] == "direct" and c["verified"]]
    assert direct and sol.objective["value"] < direct[0]["objective"]  # 149.5918 against 149.7120 kg: measured
    assert sol.objective["value"] > free.objective["value"] + 10.0  # 110.69 kg without the bound
    assert sol.extra["structure"]["switches"] >= 2  # bang-bang: 5 switches measured
    rep = shared_verifier().check(sol.to_dict(), 1e-12)
    assert rep["target_residuals"]["boundary.final.vinf_max"] < 1e-9
    assert max(rep["target_residuals"].values()) < 1e-9


# ------------------------------------------------------------------------------ minimum time to a moving planet

def _min_time(**changes):
    return _coarse(**{"objective.name": "final_time", "final.value_d": None, "final.free": True,
                      "final.guess_d": 400.0, "final.lower_d": 100.0, "final.upper_d": 900.0, **changes})


def test_min_time_to_a_moving_planet(measured):
    """Minimum time to Mars: the arrival epoch is the free final time and the condition moves with
    the planet (its states tabulated and interpolated in JAX: the methods differentiate the
    target's motion). `auto`: the direct method, then the indirect method's time form from its
    costates (the free end's condition with the target's rate, ``H + lam0 + nu . dg/dt = 0``), no
    longer than the direct answer. The answer thrusts throughout, meets Mars' state at the flown
    arrival epoch (the shared verifier re-derives it from DE440), and is tight: the exact
    minimum-fuel transfer a day longer converges and needs nearly all its time thrusting (measured:
    265.1065 d exact, 265.7242 d on the 10-day grid; the fuel optimum at 266 d: 379.89 of a
    full-thrust 390.59 kg; at 264 d the MLM's fuel answer did not converge, needing 388.84 kg
    where full thrust spends 387.66: measured, not asserted)."""
    from lowthrust import solve

    p = _min_time()
    assert p.grid == "scaled" and p.boundary["final"]["moving"] is True
    sol = solve(p, progress=None)
    assert sol.converged and sol.method == "indirect", sol.message
    direct = [c for c in sol.extra["auto"]["stages"] if c["stage"] == "direct" and c["verified"]]
    assert direct and sol.objective["value"] <= direct[0]["objective"] + 1e-6
    # the direct method from several arrival guesses (the basins of the arrival's phase), the
    # answer no longer than any verified one of them
    scan = sol.extra["arrival_guesses"]["scanned"]
    assert len(scan) >= 3
    assert sol.objective["value"] <= min(x["objective"] for x in scan if x["verified"] and x["status"] == "converged")
    days = sol.objective["value"] / 86400.0
    assert 250.0 < days < 280.0  # 265.1065 d: measured
    throttle = np.linalg.norm(np.asarray(sol.control["values"]), axis=1)
    assert throttle.min() > 0.999
    d = sol.to_dict()
    assert d["boundary"]["final"]["epoch_tdb"] == pytest.approx(d["boundary"]["initial"]["epoch_tdb"] + days, abs=1e-9)
    rep = shared_verifier().check(d, 1e-12)
    worst = max(rep["target_residuals"].values())
    assert worst < 1e-9, measured("minimum time to Mars: worst boundary residual (shared verifier)", worst, 1e-9)
    mdot = p.constants["thrust"] / p.constants["exhaust_velocity"]
    later = solve(_coarse(**{"final.value_d": days + 1.0}), progress=None)
    assert later.converged
    full = mdot * (days + 1.0) * 86400.0
    coast = 1.0 - later.objective["value"] / full
    assert 0.0 < coast < 0.05, measured("the fuel optimum a day after the minimum time: its coasting fraction",
                                        coast, 0.05)


def test_min_time_to_a_planet_input_is_checked():
    for changes, fragment in (
            ({"final.lower_d": None}, "final.lower: missing: minimum time to a moving body needs guess, lower"),
            ({"target.revolutions": 1}, "target.revolutions: minimum time to a moving body counts no turns"),
            ({"final.guess_d": 950.0}, "final.guess: the guess"),
            ({"control.grid": "longitude"}, "control.grid: a target on arrival_rendezvous needs a grid in time")):
        with pytest.raises(ProblemError) as exc:
            _min_time(**changes)
        assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)


def test_departure_window_holding_the_arrival(measured):
    """``[initial] hold = "arrival"``: a moving departure keeps the file's arrival epoch (the time
    of flight follows it): each point of the search is the fixed problem with that departure and
    ``tof = arrival - departure``, and its derivative dJ*/dtau = -lambda(t0).dx0/dtau + H(tf)
    agrees with the central difference of exact optima a day either side at the same arrival. At
    350 days the time of flight matters (dJ*/dT far from zero), so the two holds differ."""
    from lowthrust import solve
    from lowthrust.pipeline.window import gradients
    from lowthrust.problem.boundary import fixed_at

    t0 = mjd2000_tdb("2033-01-01T00:00:00 TDB")
    p = _coarse(**{"initial.epoch_min": t0 - 10.0, "initial.epoch_max": t0 + 10.0, "initial.hold": "arrival",
                   "final.value_d": 350.0})
    assert p.boundary["initial"]["hold"] == "arrival"
    later = fixed_at(p, t0 + 1.0, (0.0, 0.0, 0.0))
    assert later.final.value == pytest.approx(349.0 * 86400.0, abs=1e-6)
    assert later.boundary["final"]["epoch_tdb"] == pytest.approx(t0 + 350.0, abs=1e-9)
    out = {}
    for dt in (-1.0, 0.0, 1.0):
        q = fixed_at(p, t0 + dt, (0.0, 0.0, 0.0))
        s = solve(q, progress=None)
        assert s.converged and s.method == "indirect"
        out[dt] = (q, s)
    q, mid = out[0.0]
    g = gradients(mid, q, hold="arrival")["epoch"]
    fd = (out[1.0][1].objective["value"] - out[-1.0][1].objective["value"]) / 2.0
    other = gradients(mid, q)["epoch"]  # the time of flight held instead
    tol = 0.02 * abs(fd) + 1e-3
    assert abs(other - fd) > 3 * tol, (other, fd)
    assert abs(g - fd) < tol, measured("dJ*/depoch, the arrival held: costates against differences [kg/day]",
                                       abs(g - fd), tol)
    # the direct method's discrete adjoint, whose mass costate carries the fuel (the terminal form:
    # H = lambda . f, no mass flow subtracted; subtracting it had put the derivative 1.47 kg/day
    # off, the mass flow of a day): roughly the exact derivative (measured 0.0065 kg/day apart)
    direct = solve(q, method="mlm", progress=None)
    gd = gradients(direct, q, hold="arrival")
    assert gd["source"] == "mlm discrete adjoint" and abs(gd["epoch"] - g) < 0.05, (gd["epoch"], g)


@pytest.mark.parametrize("changes, fragment", [
    ({"initial.hold": "arrival"}, "initial.hold: what a moving departure holds: it needs a window"),
    ({"initial.hold": "launch", "initial.epoch_min": 12050.0, "initial.epoch_max": 12060.0},
     "initial.hold: expected one of time_of_flight, arrival"),
])
def test_hold_input_is_checked(changes, fragment):
    with pytest.raises(ProblemError) as exc:
        problem_from_dict(_data(**changes), name="em")
    assert fragment in str(exc.value), str(exc.value)


# ------------------------------------------------------------------------------ Cartesian states

def _cartesian_data(**target):
    """The shipped Earth -> Mars file with its planets typed as Cartesian states (km, km/s), as a
    paper prints them: DE440's states at the two dates."""
    t0 = mjd2000_tdb("2033-01-01T00:00:00 TDB")
    r0, v0 = ephemeris.state("earth", t0, "de440", "ecliptic_j2000")
    rf, vf = ephemeris.state("mars", t0 + 450.0, "de440", "ecliptic_j2000")
    data = _data()
    data["initial"] = {"t": 0.0, "m": 1000.0, "r_km": (r0 / 1e3).tolist(), "v_km_s": (v0 / 1e3).tolist()}
    data["target"] = {"r_km": (rf / 1e3).tolist(), "v_km_s": (vf / 1e3).tolist(), **target}
    return data


def test_cartesian_states_are_the_same_problem():
    """``r_km`` / ``v_km_s`` in [initial] and [target]: the same initial state and targets as the
    planets at those dates (to rounding), the revolutions guessed alike; ``r`` alone is the position
    target; bad vectors are one line naming the key."""
    planets = problem_from_dict(_data())
    typed = problem_from_dict(_cartesian_data())
    assert np.allclose(typed.x0, planets.x0, rtol=1e-13, atol=1e-13)
    for q, v in planets.targets.items():
        assert typed.targets[q] == pytest.approx(v, rel=1e-12, abs=1e-12), q
    assert problem_from_dict(_cartesian_data(revolutions=1)).targets["l"] == pytest.approx(
        planets.targets["l"] + 2 * math.pi, rel=1e-12)
    pos = problem_from_dict({**_cartesian_data(), "target": {"r_km": _cartesian_data()["target"]["r_km"]}})
    assert [c.quantity for c in pos.conditions] == ["position"] and pos.grid == "scaled"
    good = _cartesian_data()

    def changed(where, drop=(), **entries):
        data = _cartesian_data()
        for k in drop:
            data[where].pop(k)
        data[where].update(entries)
        return data

    for data, fragment in (
            (changed("initial", v_km_s=[1.0, 2.0]), "initial.v_km_s: expected three finite numbers"),
            (changed("initial", a_km=1.5e8), "initial.a_km: the orbit is given both as a Cartesian state"),
            (changed("initial", drop=("r_km",), r_mi=[1.0, 2.0, 3.0]), "initial.r_mi: unknown unit 'mi' for r"),
            (changed("initial", drop=("v_km_s",)), "initial.v: missing: a Cartesian state needs both r and v"),
            (changed("initial", v_km_s=[100.0, 0.0, 0.0]), "initial.v_km_s: the state is not on a closed orbit"),
            (changed("target", drop=("v_km_s",), revolutions=1), "target.revolutions: a position target fixes no"),
            (changed("target", drop=("r_km",)), "target.v_km_s: a velocity target needs the position too"),
            (changed("target", e=0.1), "target.e: the target is given both as a Cartesian state")):
        assert good["initial"] != data["initial"] or good["target"] != data["target"]
        with pytest.raises(ProblemError) as exc:
            problem_from_dict(data, name="em")
        assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
