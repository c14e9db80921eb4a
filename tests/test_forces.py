"""Forces on the general model `mee` (`lowthrust.models.forces`) against physics written here.

1. Per force (the Sun and the Moon as point masses, radiation pressure, the conical and the
   cylindrical shadow, all together): an MEE flight of lowthrust's equations agrees with a
   Cartesian integration whose forces are written in this file, with the bodies placed by the
   ephemeris directly (no tables), both stopping at the shadow's edges: 3 mm after 3 days of GTO
   without the shadow (the shared verifier's own check, SCHEMA.md), 0.5 m with it (the penumbra's
   edges limit both integrations there: see the test).
2. The shadow takes thrust and mass flow together and nothing else: a coast is the same flight
   with or without it.
3. The direct method's flight (fixed steps, split at the shadow's edges) agrees with the adaptive
   re-flight; without the split it does not (the edges fall inside steps).
4. Its sensitivities with a shadow edge inside a segment match central differences.
5. A solution flown under forces writes the schema's `forces` record, and the shared verifier
   re-flies it with its own implementation to the same final state.
6. Bad `[forces]` input: one line naming the file and the field, exit 2.
"""

from __future__ import annotations

import math
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import REPO, run_cli, shared_verifier
from lowthrust import ephemeris, problem_from_dict
from lowthrust.models.conversions import cartesian_to_mee, mee_to_cartesian

MU = 3.986004418e14
RE = 6378137.0
EPOCH = "2030-03-20T00:00:00 TDB"  # an equinox: the GTO crosses the Earth's shadow every revolution
GM = {"sun": 1.32712440018e20, "moon": 4.902800118e12}
R_SUN = 695700e3
AU = 149597870700.0
T_END = 3 * 86400.0
THRUST, ISP, M0 = 0.5, 1800.0, 1000.0
VE = ISP * 9.80665

BASE = f"""
schema = "lowthrust.problem/1"
name = "forces test: 3 days of GTO"
model = "mee"
source = "tests/test_forces.py"
epoch = "{EPOCH}"

[constants]
body = "earth"
thrust = {THRUST}
isp = {ISP}

[initial]
t = 0.0
rp_km = 6678.0
ra_km = 42164.0
i_deg = 7.0
raan_deg = 90.0
argp_deg = 17.0
nu_deg = 0.0
m_kg = {M0}

[target]
a_km = 42164.0

[objective]
name = "fuel"

[final]
value_d = 3.0

[control]
step = 1800.0

[integrator]
scheme = "rk8"
substeps = 4
"""


def _problem(forces: dict, **top):
    data = tomllib.loads(BASE)
    data.update(top)
    if forces is not None:
        data["forces"] = forces
    return problem_from_dict(data)


def _sun(t, provider="de440"):
    """The Sun from the Earth [m] at t seconds after the epoch (ICRF), straight from the ephemeris."""
    from lowthrust.epochs import mjd2000_tdb

    r, _ = ephemeris.state("earth", mjd2000_tdb(EPOCH) + t / 86400.0, provider, "icrf")
    return -r


def _moon(t, provider="de440"):
    from lowthrust.epochs import mjd2000_tdb

    day = mjd2000_tdb(EPOCH) + t / 86400.0
    rm, _ = ephemeris.state("moon", day, provider, "icrf")
    re, _ = ephemeris.state("earth", day, provider, "icrf")
    return rm - re


def _nu(r, rs, model):
    """The fraction of the Sun seen from r: written here from Montenbruck & Gill 3.4 (conical) and
    the shadow cylinder."""
    if model is None:
        return 1.0
    if model == "cylindrical":
        s = rs / np.linalg.norm(rs)
        along = r @ s
        return 0.0 if along < 0 and np.linalg.norm(r - along * s) < RE else 1.0
    d = rs - r
    a = math.asin(R_SUN / np.linalg.norm(d))
    b = math.asin(RE / np.linalg.norm(r))
    c = math.acos(np.clip(-(r @ d) / (np.linalg.norm(r) * np.linalg.norm(d)), -1, 1))
    if c >= a + b:
        return 1.0
    if c <= b - a:
        return 0.0
    x = (c * c + a * a - b * b) / (2 * c)
    y = math.sqrt(max((a - x) * (a + x), 0.0))
    # the chord's half-angles as atan2: acos near 1 loses half the digits, and the Earth's term
    # carries (b / a)^2 ~ 1e5 at a GTO's perigee (1.8e-7 in nu near the edges)
    area = a * a * math.atan2(y, x) + b * b * math.atan2(y, c - x) - c * y
    return 1.0 - area / (math.pi * a * a)


def _edges(r, rs, model):
    """Functions whose zeros are the shadow's edges (for the Cartesian flight's events)."""
    if model == "cylindrical":
        s = rs / np.linalg.norm(rs)
        along = r @ s
        return [(np.linalg.norm(r - along * s) if along < 0 else np.linalg.norm(r)) - RE]
    d = rs - r
    a = math.asin(R_SUN / np.linalg.norm(d))
    b = math.asin(RE / np.linalg.norm(r))
    c = math.acos(np.clip(-(r @ d) / (np.linalg.norm(r) * np.linalg.norm(d)), -1, 1))
    return [c - (a + b), c - abs(b - a)]


def _cartesian(t, y, u_rtn, case):
    r, v, m = y[:3], y[3:6], y[6]
    rs = _sun(t)
    nu = _nu(r, rs, case.get("shadow"))
    rh = r / np.linalg.norm(r)
    nh = np.cross(r, v)
    nh /= np.linalg.norm(nh)
    basis = np.array([rh, np.cross(nh, rh), nh])
    a = -MU * r / np.linalg.norm(r) ** 3 + THRUST * nu / m * (u_rtn @ basis)
    for body in case.get("third_bodies", []):
        rb = rs if body == "sun" else _moon(t)
        d = rb - r
        a = a + GM[body] * (d / np.linalg.norm(d) ** 3 - rb / np.linalg.norm(rb) ** 3)
    if "srp_cr" in case:
        d = r - rs
        dn = np.linalg.norm(d)
        a = a + nu * case["srp_cr"] * 4.56e-6 * (AU / dn) ** 2 * case["srp_area_m2"] / m * d / dn
    return np.concatenate([v, a, [-THRUST * nu * np.linalg.norm(u_rtn) / VE]])


def _flow(fun, y0, t1, edges, rtol=1e-12):
    """DOP853 from 0 to t1, stopped at each zero of ``edges(t, y)`` and started again from it; the
    edge just crossed may next be crossed only the other way (no second stop at the same zero)."""
    t, y = 0.0, np.asarray(y0, float)
    atol = rtol * np.maximum(np.abs(y), 1.0)
    n = 0 if edges is None else len(edges(t, y))
    direction = [0.0] * n
    for _ in range(1000):
        evs = []
        for i in range(n):
            def ev(s, yy, i=i):
                return edges(s, yy)[i]
            ev.terminal, ev.direction = True, direction[i]
            evs.append(ev)
        r = solve_ivp(fun, (t, t1), y, method="DOP853", rtol=rtol, atol=atol, events=evs or None)
        assert r.success, r.message
        y, t = r.y[:, -1], float(r.t[-1])
        if r.status != 1 or t >= t1:
            return y
        hit = next(i for i, te in enumerate(r.t_events) if len(te))
        before = evs[hit](r.t[-2], r.y[:, -2]) if len(r.t) > 1 else 0.0
        direction = [0.0] * n
        direction[hit] = -1.0 if before < 0 else 1.0
    raise AssertionError("too many shadow edges")


CASES = {
    "sun_and_moon": {"third_bodies": ["sun", "moon"]},
    "radiation_pressure": {"srp_cr": 1.5, "srp_area_m2": 20.0},
    "conical_shadow": {"shadow": "conical"},
    "cylindrical_shadow": {"shadow": "cylindrical"},
    "all": {"third_bodies": ["sun", "moon"], "shadow": "conical", "srp_cr": 1.5, "srp_area_m2": 20.0},
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_force_against_a_cartesian_flight(name, measured):
    case = CASES[name]
    problem = _problem(case)
    model, k = problem.model, jnp.asarray(problem.k)
    u = np.array([0.3, 0.9, 0.2]) / np.linalg.norm([0.3, 0.9, 0.2]) * 0.8
    rhs = jax.jit(lambda t, x: model.rhs(t, x, jnp.asarray(u), k))
    kinks = None if model.kinks is None else jax.jit(lambda t, x: model.kinks(t, x, k))
    x0 = np.asarray(problem.x0, float)
    # through the penumbra both flights converge slowly (nu ~ depth^(3/2)): with every force the MEE
    # flight moved by 1.5 m from rtol 1e-12 to 1e-13, and the two flights agree to 1.7 m at 1e-12, to
    # 0.095 m at 1e-13; so shadowed cases fly at 1e-13
    rtol = 1e-13 if "shadow" in case else 1e-12
    xf = _flow(lambda t, x: np.asarray(rhs(t, x)), x0, T_END,
               None if kinks is None else (lambda t, x: np.asarray(kinks(t, x))), rtol=rtol)
    r0, v0 = mee_to_cartesian(*x0[:6], MU)
    yc = _flow(lambda t, y: _cartesian(t, y, u, case), np.concatenate([r0, v0, [M0]]), T_END,
               None if "shadow" not in case else (lambda t, y: _edges(y[:3], _sun(t), case["shadow"])), rtol=rtol)
    r_mee, _ = mee_to_cartesian(*xf[:6], MU)
    dr = float(np.linalg.norm(r_mee - yc[:3]))
    # without the shadow, 3 mm (the shared verifier's own check, SCHEMA.md); with it the penumbra
    # limits both sides: nu ~ (distance past the edge)^(3/2) there, so DOP853 converges slowly (each
    # side's answer moved by 0.17 - 0.33 m from rtol 1e-12 to 1e-13 with the shadow alone, 3 - 9 m
    # from 1e-11 to 1e-12)
    tol = 0.5 if "shadow" in case else 0.003
    assert dr < tol, measured(f"{name}: |r_mee - r_cartesian| after 3 days [m]", dr, tol)
    measured(f"{name}: |r_mee - r_cartesian| after 3 days [m]", dr, tol)
    assert abs(xf[6] - yc[6]) < 1e-7, (xf[6], yc[6])
    # the force acts: the flight differs from the two-body + thrust one by far more than the tolerance
    plain = _problem(None)
    x_plain = _flow(lambda t, x: np.asarray(plain.model.rhs(t, x, jnp.asarray(u), jnp.asarray(plain.k))), x0, T_END,
                    None)
    effect = float(np.linalg.norm(mee_to_cartesian(*x_plain[:6], MU)[0] - r_mee))
    assert effect > 100 * tol, (name, effect)
    if "shadow" in case:  # the shadow took thrust: less propellant than in sunlight all the way
        assert M0 - xf[6] < 0.999 * (M0 - x_plain[6])


def test_the_shadow_is_a_factor_on_the_engine_only():
    """A coast flies the same with or without the shadow; a thrust arc in the umbra too."""
    shadowed, plain = _problem({"shadow": "conical"}), _problem(None)
    x0 = jnp.asarray(shadowed.x0)
    for t in np.linspace(0.0, 86400.0, 7):
        coast_s = shadowed.model.rhs(t, x0, jnp.zeros(3), jnp.asarray(shadowed.k))
        coast_p = plain.model.rhs(t, x0, jnp.zeros(3), jnp.asarray(plain.k))
        # (the mass flow of zero thrust is |u| ~ 1e-150 from the safe norm, times nu)
        np.testing.assert_allclose(np.asarray(coast_s), np.asarray(coast_p), rtol=0, atol=1e-140)
    # a point deep in the umbra (behind the Earth from the Sun): thrust commanded, none delivered
    s = _sun(0.0)
    r = -2.0 * RE * s / np.linalg.norm(s)
    v = np.cross([0, 0, 1.0], r)
    v *= math.sqrt(MU / np.linalg.norm(r)) / np.linalg.norm(v)
    x = jnp.asarray([*cartesian_to_mee(r, v, MU), M0])
    u = jnp.asarray([0.0, 1.0, 0.0])
    on = shadowed.model.rhs(0.0, x, u, jnp.asarray(shadowed.k))
    off = shadowed.model.rhs(0.0, x, jnp.zeros(3), jnp.asarray(shadowed.k))
    np.testing.assert_allclose(np.asarray(on), np.asarray(off), rtol=0, atol=0)


def _flight(problem, n=None):
    from lowthrust.flight import Discretisation

    disc = Discretisation(problem)
    U = np.tile([0.8, 0.3, 0.1], (disc.n, 1))
    return disc, U


@pytest.mark.parametrize("shadow", ["conical", "cylindrical"])
def test_direct_flight_splits_steps_at_the_shadow_edges(shadow, measured):
    """The fixed-step flight of the direct method against the adaptive re-flight, with the shadow:
    close when steps are split at the edges, far when the edges are stepped across (measured:
    conical 2.5e-9 against 4.2e-5, cylindrical 2.5e-9 against 3.1e-4)."""
    import dataclasses

    from lowthrust.solution import verify_solution
    from lowthrust.solution.build import solution_from_flight

    problem = _problem({"shadow": shadow})
    disc, U = _flight(problem)
    sol = solution_from_flight(problem, disc, U, T_END, "budget_exhausted", method="mlm")
    rep = verify_solution(sol)
    assert rep["ok"], rep
    split = rep["final_state_max_rel_diff"]
    assert split < 5e-9, measured("direct flight with split steps vs DOP853 re-flight (rel)", split, 5e-9)
    measured("direct flight with split steps vs DOP853 re-flight (rel)", split, 5e-9)
    # the same equations with the split switched off: the edges fall inside the steps
    no_split = dataclasses.replace(problem, model=dataclasses.replace(
        problem.model, kinks=None, longitude_form=dataclasses.replace(problem.model.longitude_form, kinks=None)))
    disc2, _ = _flight(no_split)
    ys = np.asarray(disc2.fly(U, T_END))
    x_ref = np.asarray(rep["final_state_recomputed"])
    across = float(np.max(np.abs(ys[disc2.flown(T_END), :-1] - x_ref) / np.maximum(np.abs(x_ref), 1.0)))
    assert across > 1000 * split, (across, split)


def test_sensitivities_across_a_shadow_edge_match_differences(measured):
    """d(segment end state)/d(entry state, control, segment ends) of one segment with a shadow edge
    inside it (the kinked steps), against central differences of the same map."""
    from lowthrust.flight import augmented_kinks, augmented_rates
    from lowthrust.integrate import TABLEAUS
    from lowthrust.integrate.fixed import integrate_fixed

    problem = _problem({"shadow": "conical"})
    model, k = problem.model, jnp.asarray(problem.k)
    direct = model.direct
    rhs = augmented_rates(direct, None, k)
    kinks = augmented_kinks(model, k)
    tab = TABLEAUS["rk8"]
    # find a segment of 1800 s with an edge inside, along the thrusting flight
    x0 = jnp.concatenate([jnp.asarray(problem.x0), jnp.zeros(1)])
    v = jnp.asarray([0.8, 0.3, 0.1])
    x, a = x0, 0.0
    for _ in range(200):
        g0 = np.asarray(kinks(a, x))
        x1 = integrate_fixed(lambda s, y: rhs(s, y, v), x, a, a + 1800.0, 4, tab, kinks)
        g1 = np.asarray(kinks(a + 1800.0, x1))
        if np.any(g0 * g1 < 0):
            break
        x, a = x1, a + 1800.0
    else:
        pytest.fail("no shadow edge found in 100 h of flight")

    def seg(z):
        return integrate_fixed(lambda s, y: rhs(s, y, z[8:11]), z[:8], z[11], z[12], 4, tab, kinks)

    seg = jax.jit(seg)
    z = jnp.concatenate([x, v, jnp.asarray([a, a + 1800.0])])
    J = np.asarray(jax.jit(jax.jacfwd(seg))(z))
    size = np.maximum(np.abs(np.asarray(z)), 1.0)  # each input's scale (seconds for the segment ends)
    step = size * 1e-5
    fd = np.stack([(np.asarray(seg(z.at[i].add(step[i]))) - np.asarray(seg(z.at[i].add(-step[i])))) / (2 * step[i])
                   for i in range(z.shape[0])], axis=1)
    # each entry's error against the row's largest sensitivity, inputs in their own scale
    scaled = np.abs(fd) * size[None, :]
    rel = np.abs(J - fd) * size[None, :] / np.max(scaled, axis=1, keepdims=True)
    worst = float(np.max(rel[:7]))  # the seven states (the running cost is zero here)
    # central differences at 1e-5 of each input's scale: truncation ~1e-10, rounding ~1e-11
    assert worst < 1e-7, measured("segment Jacobian across a shadow edge vs central differences (rel)", worst, 1e-7)
    measured("segment Jacobian across a shadow edge vs central differences (rel)", worst, 1e-7)


def test_solution_records_the_forces_and_the_shared_verifier_agrees(tmp_path, measured):
    from lowthrust.solution import solution_from_dict
    from lowthrust.solution.build import solution_from_flight

    problem = _problem(CASES["all"])
    disc, U = _flight(problem)
    sol = solution_from_flight(problem, disc, U, T_END, "budget_exhausted", method="mlm")
    path = sol.save(tmp_path / "solution.json")
    d = __import__("json").loads(path.read_text())
    rec = d["forces"]
    assert rec["ephemeris"] == "de440" and rec["frame"] == "icrf" and rec["central_body"] == "earth"
    assert rec["shadow"] == {"model": "conical", "occulting_radius": RE, "sun_radius": R_SUN}
    assert set(rec["third_bodies"]) == {"sun", "moon"} and rec["srp"]["area"] == 20.0
    assert abs(rec["epoch_tdb"] - 11036.0) < 1e-9
    rep = shared_verifier().check(d, 1e-12)
    diff = rep["final_state_max_rel_diff"]
    assert diff < 5e-9, measured("shared verifier's re-flight with every force vs the direct flight (rel)", diff, 5e-9)
    measured("shared verifier's re-flight with every force vs the direct flight (rel)", diff, 5e-9)
    # read back, the solution flies under the same forces (lowthrust's own re-flight)
    from lowthrust.solution import verify_solution

    own = verify_solution(solution_from_dict(d))
    assert own["ok"] and own["final_state_max_rel_diff"] < 5e-9, own
    # the budget the re-flight integrates: at a constant throttle the impulse lost is T |u| times
    # the time in the shadow (1 - nu integrated), and the thrust's delta-v is the rocket equation's
    b = own["forces_budget"]
    throttle = float(np.linalg.norm(d["control"]["values"][0]))
    assert b["umbra_s"] > 3600.0 and b["shadow_s"] > b["umbra_s"]
    # the passes through the shadow, from the re-flight's stops at its edges: one a revolution here
    # (seven in three days), the first from the start (the GTO starts at perigee, in the shadow)
    passes = np.asarray(b["eclipses"])
    assert len(passes) == 7 and passes[0, 0] == 0.0 and np.all(passes[:, 1] > passes[:, 0])
    assert b["umbra_s"] < np.sum(passes[:, 1] - passes[:, 0]) < b["shadow_s"] + 600.0
    assert b["impulse_lost_N_s"] == pytest.approx(THRUST * throttle * b["shadow_s"], rel=1e-9)
    mf = own["final_state_recomputed"][6]
    assert b["thrust_delta_v_m_s"] == pytest.approx(VE * math.log(M0 / mf), rel=1e-9)
    assert b["third_bodies_delta_v_m_s"] > 0.1 and 0 < b["srp_delta_v_m_s"] < b["third_bodies_delta_v_m_s"]
    # what the plots shade: nu along the flight, sampled, integrates to the re-flight's shadow time
    from lowthrust.plotting.figures import illumination_along

    ts = np.linspace(0.0, T_END, 40001)
    nu = illumination_along(sol, ts)
    dark = float(np.sum(1.0 - 0.5 * (nu[1:] + nu[:-1])) * (ts[1] - ts[0]))
    assert dark == pytest.approx(b["shadow_s"], rel=2e-3), (dark, b["shadow_s"])


@pytest.mark.parametrize("forces, top, fragment", [
    ({"third_bodies": ["moon"], "ephemeris": "jpl_approx"}, {}, "forces.third_bodies"),
    ({"shadow": "conic"}, {}, "forces.shadow"),
    ({"srp_cr": 1.2}, {}, "srp_area_m2"),
    ({"third_bodys": ["sun"]}, {}, "forces.third_bodys: unknown key"),
    ({"third_bodies": ["earth"]}, {}, "central body"),
    ({"srp_cr": 1.2, "srp_area_m2": -3.0}, {}, "forces.srp_area_m2"),
])
def test_bad_forces_input_is_one_line_naming_the_field(tmp_path, forces, top, fragment):
    from lowthrust.problem.toml_text import dump_toml

    data = tomllib.loads(BASE)
    data["forces"] = forces
    data.update(top)
    f = tmp_path / "bad.toml"
    f.write_text(dump_toml(data))
    rc, out, err = run_cli(["solve", f, "--out", tmp_path / "o", "--no-plots"])
    assert rc == 2, (rc, out, err)
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and str(f) in lines[0] and fragment in lines[0], err
    assert "Traceback" not in err


def test_forces_need_an_epoch_and_model_mee(tmp_path):
    data = tomllib.loads(BASE)
    del data["epoch"]
    data["forces"] = {"shadow": "conical"}
    with pytest.raises(Exception, match="epoch"):
        problem_from_dict(data)
    quat = tomllib.loads((REPO / "problems" / "quaternion_variant1.toml").read_text())
    quat["forces"] = {"shadow": "conical"}
    with pytest.raises(Exception, match="forces act on model mee only"):
        problem_from_dict(quat)


def test_the_indirect_method_solves_minimum_time_under_the_conical_shadow_and_refuses_the_cylinder():
    """Minimum time under [forces] is `indirect.time_forces` (the model mee itself, forces and all):
    supported under the conical shadow and the third bodies; the cylindrical shadow's jumps are
    refused by name (exit 2 from the CLI, auto's indirect stage skipped with the reason)."""
    from lowthrust.indirect import missing_piece, supports

    problem = _problem({"shadow": "conical"})
    assert supports(problem) and missing_piece(problem) == ""
    timed = _problem({"shadow": "conical"}, objective={"name": "final_time"}, final={"free": True, "guess_d": 3.0})
    assert supports(timed) and missing_piece(timed) == ""
    cyl = _problem({"shadow": "cylindrical"}, objective={"name": "final_time"}, final={"free": True, "guess_d": 3.0})
    assert not supports(cyl) and "cylindrical" in missing_piece(cyl), missing_piece(cyl)


def test_the_conical_shadow_is_continuous_at_both_edges_and_equals_the_disks_overlap():
    """``nu`` of the conical shadow at the edges of the penumbra and inside it, for a GTO perigee's
    geometry (the Earth's disk 140 times the Sun's): 0 at the umbra's edge and 1 at the lit one to
    rounding (arccos clipped at 1 - 1e-15 left -1.1e-3 at the umbra's edge, a jump where nu is
    continuous: an adaptive flight of the costates stepped down to 1e-14 there), and the uncovered
    fraction of the Sun's disk against a quadrature of the two disks' overlap."""
    from scipy.integrate import quad

    from lowthrust.models.forces.shadow import _partial

    a, b = math.asin(695700e3 / 1.496e11), math.asin(6378.137e3 / 6678.0e3)
    for d in (1e-12, 1e-9):
        assert abs(float(_partial(a, b, b - a + d * a))) < 1e-6 * d ** 0.5 + 1e-13
        assert abs(1.0 - float(_partial(a, b, a + b - d * a))) < 1e-6 * d ** 0.5 + 1e-13

    def overlap(c):  # the Sun's disk at the origin, the Earth's at (c, 0): chord lengths inside both
        def width(x):
            hs = math.sqrt(max(a * a - x * x, 0.0))
            he = math.sqrt(max(b * b - (x - c) ** 2, 0.0))
            return 2.0 * min(hs, he) if hs > 0 and he > 0 else 0.0
        chord = (c * c + a * a - b * b) / (2 * c)  # where the two half-chords cross: a kink of the integrand
        return quad(width, max(-a, c - b), min(a, c + b), points=[chord], limit=400, epsabs=1e-18, epsrel=1e-13)[0]

    for frac in (0.05, 0.3, 0.5, 0.8, 0.97):
        c = b - a + 2 * a * frac
        assert float(_partial(a, b, c)) == pytest.approx(1.0 - overlap(c) / (math.pi * a * a), abs=1e-12), frac


def test_the_smoothed_shadow_tends_to_the_exact_one_and_is_smooth():
    """`shadow.Conical.smoothing` (the indirect method's path to the exact shadow): through a
    penumbra of the problem's initial orbit the gap to the exact nu shrinks with the smoothing
    (at most e ln 2 of the penumbra's width, in nu about e), and its derivative along the orbit is
    continuous (no step larger than the smooth one's resolution allows); read from the constants
    (traced, the continuation's form) it is the same."""
    from lowthrust.indirect.time_forces import smoothed, traced_smoothing

    problem = _problem({"shadow": "conical"})
    traced = traced_smoothing(problem.model).forces
    k = jnp.asarray(problem.k)
    x0 = jnp.asarray(problem.x0, float)
    exact = problem.model.forces
    ls = jnp.linspace(float(x0[5]), float(x0[5]) + 2 * np.pi, 40001)
    nu0 = np.asarray(jax.vmap(lambda l: exact.illumination(0.0, x0[:5], l, k))(ls))
    gaps = {}
    for eps in (1e-1, 1e-2, 1e-3):
        f = smoothed(problem.model, eps).forces
        nu = np.asarray(jax.vmap(lambda l, f=f: f.illumination(0.0, x0[:5], l, k))(ls))
        g = np.asarray(jax.vmap(jax.grad(lambda l, f=f: f.illumination(0.0, x0[:5], l, k)))(ls))
        assert np.all(np.isfinite(g)) and nu.min() > -1e-12 and nu.max() < 1 + 1e-12
        gaps[eps] = float(np.max(np.abs(nu - nu0)))
        # the continuation in ln(smoothing) reads it from the last constant (traced): the same nu
        ke = jnp.concatenate([k, jnp.asarray([eps])])
        nu_k = np.asarray(jax.vmap(lambda l, ke=ke: traced.illumination(0.0, x0[:5], l, ke))(ls))
        assert np.max(np.abs(nu_k - nu)) <= 1e-15, eps
    assert gaps[1e-1] > gaps[1e-2] > gaps[1e-3] and gaps[1e-3] < 3e-3, gaps


def test_minimum_time_under_the_shadow_steers_full_throttle_by_the_lit_primer():
    """`indirect.time_forces`: the control law (full throttle along the lit engine's primer vector)
    maximises the shadowed Hamiltonian at lit and penumbra points against 2000 random controls in
    the unit ball (with ``lam_m < 0``: minimum time's, since ``lam_m' > 0`` and ``lam_m(t_f) = 0``),
    and the blended flow of the continuation is the two-body one at sigma = 0 and the file's at 1,
    with the time in the shadow beside it (``1 - nu``, what the path's step control sees)."""
    from lowthrust.indirect.options import read_options
    from lowthrust.indirect.pmp import hamiltonian
    from lowthrust.indirect.time_forces import ForcedTimeTransfer

    problem = _problem({"shadow": "conical", "third_bodies": ["sun", "moon"]}, objective={"name": "final_time"},
                       final={"free": True, "guess_d": 3.0})
    tr = ForcedTimeTransfer(problem, read_options(problem))
    rng = np.random.default_rng(11)
    bp = tr.bp(None)
    H = hamiltonian(bp.model, tr.k, lam0=-1.0, running_cost=None)
    check = jax.jit(lambda s, x, lam, us: (H(s, x, lam, bp.control_law(s, x, lam, tr.k)),
                                           jax.vmap(lambda v: H(s, x, lam, v))(us)))
    two, one = tr.bp(0.0), tr.bp(1.0)
    from lowthrust.models.mee import MEE

    for kind, pts in _shadow_points(problem).items():
        for t, x, nu in pts:
            s, xs = t / tr.S, jnp.asarray(x / tr.D)
            u = jnp.asarray([0.3, 0.5, -0.2])
            f2 = np.asarray(tr.S * MEE.rhs(t, jnp.asarray(x), u, tr.k) / tr.D)
            ff = np.asarray(tr.S * problem.model.rhs(t, jnp.asarray(x), u, tr.k) / tr.D)
            xq = jnp.concatenate([xs, jnp.zeros(1)])  # the path's flights carry the time in the shadow
            f_two, f_one = np.asarray(two.model.rhs(s, xq, u, two.k)), np.asarray(one.model.rhs(s, xq, u, one.k))
            assert np.allclose(f_two[:7], f2, rtol=1e-13, atol=1e-300), kind
            assert np.allclose(f_one[:7], ff, rtol=1e-13, atol=1e-300), kind
            assert f_two[7] == f_one[7] == pytest.approx(1.0 - nu, abs=1e-12), kind
            if kind == "umbra":
                continue
            for _ in range(3):
                lam = rng.standard_normal(7) * [1, 1, 1, 1, 1, 0.1, 1]
                lam[6] = -abs(lam[6])
                d = rng.standard_normal((2000, 3))
                us = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(0.0, 1.0, (2000, 1)) ** (1 / 3)
                best, others = check(s, xs, jnp.asarray(lam), jnp.asarray(us))
                assert np.all(np.asarray(others) <= float(best) + 1e-12 * max(1.0, abs(float(best)))), kind


def test_an_implausible_radiation_area_is_a_warning_line():
    problem = _problem({"srp_cr": 1.3, "srp_area_m2": 400.0})  # 0.4 m^2/kg: a sail's, not a satellite's
    assert any("forces.srp_area_m2: warning" in w and "m^2/kg" in w for w in problem.warnings), problem.warnings
    assert not _problem({"srp_cr": 1.3, "srp_area_m2": 20.0}).warnings


@pytest.mark.slow
def test_direct_sensitivities_with_the_shadow_equal_reverse_mode(measured):
    """The MLM's sensitivities under the shadow (plain Jacobians for the segments that meet no edge,
    the split flights' for those that do, chained backwards) are reverse-mode AD through the whole
    flight, to round-off (one day: reverse mode through every split step is slow to compile)."""
    from lowthrust.direct.mlm import _Problem
    from lowthrust.flight import Discretisation

    problem = _problem({"shadow": "conical", "third_bodies": ["sun", "moon"]}).with_(**{"final.value_d": 1.0})
    disc = Discretisation(problem)
    nlp = _Problem(problem, disc)
    rng = np.random.default_rng(3)
    U = np.column_stack([rng.uniform(0.3, 1.0, disc.n), rng.normal(0.0, 0.3, disc.n), rng.normal(0.0, 0.2, disc.n)])
    z = U.ravel()
    end = 86400.0
    n_act = disc.flown(end)
    X = np.asarray(disc._compiled["segment_inputs"](*disc._args(U, end, n_act), disc.fly(U, end, n_act)))
    X = np.concatenate([X, np.repeat(X[-1:], 128 - len(X), axis=0)])[:128]
    hit = np.asarray(disc._segment["crosses"](disc.k, X))[:n_act]
    assert 0 < hit.sum() < len(hit)  # both kinds of segment are there
    v1, J1 = nlp.value_and_jac(z, n_act)
    v2, J2 = nlp.value_and_jacrev(z, n_act)
    worst = float(np.max(np.abs(J1 - J2) / np.max(np.abs(J2), axis=1, keepdims=True)))
    assert np.allclose(v1, v2, rtol=1e-13, atol=1e-15)
    assert worst < 1e-10, measured("shadow: transition-matrix vs reverse-mode Jacobian (relative to row max)",
                                   worst, 1e-10)


def _shadow_points(problem):
    """Points (t, x) of the coasting initial orbit fully lit, in the penumbra and in the umbra."""
    import jax
    import jax.numpy as jnp

    forces = problem.model.forces
    k = jnp.asarray(problem.k)
    x0 = np.asarray(problem.x0, float)
    ls = np.linspace(x0[5], x0[5] + 2 * np.pi, 400001)
    nu = np.asarray(jax.vmap(lambda l: forces.illumination(0.0, jnp.asarray(x0[:5]), l, k))(jnp.asarray(ls)))
    picks = {"lit": np.flatnonzero(nu == 1.0)[::40000][:3], "penumbra": np.flatnonzero((nu > 0.05) & (nu < 0.95))[:3],
             "umbra": np.flatnonzero(nu == 0.0)[::2000][:3]}
    assert all(len(v) for v in picks.values()), {n: len(v) for n, v in picks.items()}
    out = {}
    for name, idx in picks.items():
        out[name] = [(0.0, np.concatenate([x0[:5], [ls[i]], x0[6:]]), float(nu[i])) for i in idx]
    return out


def test_minimum_fuel_under_the_shadow_costs_the_flow_and_steers_by_the_lit_engine():
    """The indirect method's minimum fuel under the conical shadow (`indirect.fuel`): its cost at
    eps = 0 is the model's own propellant flow ``-dm/dt`` (``nu T |u| / c``: nothing in the umbra),
    and its throttle law, read off the unshadowed model, maximises the shadowed smoothed Hamiltonian
    at lit, penumbra and umbra points (against 2000 random controls in the unit ball each): the
    claim of `fuel.steering_model`, checked on the equations themselves."""
    import jax
    import jax.numpy as jnp

    from lowthrust.indirect.fuel import FuelTransfer, smoothed_cost, smoothed_law
    from lowthrust.indirect.options import read_options
    from lowthrust.indirect.pmp import hamiltonian

    problem = _problem({"shadow": "conical"})
    model, k = problem.model, jnp.asarray(problem.k)
    ve = float(problem.constants["exhaust_velocity"])
    tr = FuelTransfer(problem, read_options(problem))
    rng = np.random.default_rng(7)
    L0 = smoothed_cost(0.0, model=model)
    u = jnp.asarray([0.6, -0.3, 0.2])
    checks = {}
    for eps in (1e-1, 1e-3):
        H = hamiltonian(tr.bp(eps).model, tr.k)
        law = smoothed_law(tr.steer, tr.kappa, eps, tr.barrier)
        checks[eps] = jax.jit(lambda s, x, lam, us, H=H, law=law: (H(s, x, lam, law(s, x, lam, tr.k)),
                                                                   jax.vmap(lambda v: H(s, x, lam, v))(us)))
    for kind, pts in _shadow_points(problem).items():
        for t, x, nu in pts:
            flow = -float(model.rhs(t, jnp.asarray(x), u, k)[6])
            assert float(L0(t, jnp.asarray(x), u, k)) == pytest.approx(flow, rel=1e-14, abs=1e-300)
            assert flow == pytest.approx(nu * THRUST * float(jnp.linalg.norm(u)) / ve, rel=1e-9, abs=1e-300), kind
            s, xs = t / tr.S, jnp.asarray(x / tr.D)
            for eps, check in checks.items():
                for _ in range(3):
                    lam = rng.standard_normal(7) * [1, 1, 1, 1, 1, 0.1, 1]
                    lam[6] = -abs(lam[6])
                    d = rng.standard_normal((2000, 3))
                    us = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(1e-6, 1 - 1e-6, (2000, 1)) ** (1 / 3)
                    best, others = check(s, xs, jnp.asarray(lam), jnp.asarray(us))
                    best, others = float(best), np.asarray(others)
                    assert np.all(others <= best + 1e-12 * max(1.0, abs(best))), (kind, eps, others.max() - best)


@pytest.mark.slow
def test_minimum_fuel_through_the_shadow_is_bang_bang_with_coasting_umbras(tmp_path, measured):
    """`lowthrust solve problems/gto_raise_fuel_shadow.toml` (auto): the indirect method's bang-bang
    extremal beats the direct answer, passes the shared verifier, and its structure is the
    shadow's: the burns cross the umbra (no flow there: the mass is constant between umbra nodes)
    and the penumbra at full throttle (thrust at nu). Measured: 15.0478652 kg (9 switches, 5 burn
    arcs, umbra 0.30 h and penumbra 0.0088 h inside burns at mean nu 0.728) against the MLM's
    15.7616784 kg; the shared verifier 1.5e-10; 25 min on two busy cores (MLM 860 s, indirect 621 s)."""
    import json

    from lowthrust.problem import load_problem

    file = REPO / "problems" / "gto_raise_fuel_shadow.toml"
    rc, out, err = run_cli(["solve", file, "--out", tmp_path, "--no-plots"])
    assert rc == 0, err + out[-3000:]
    d = json.loads((tmp_path / "solution.json").read_text())
    direct = json.loads((tmp_path / "solution_2.json").read_text())
    assert d["method"] == "indirect" and direct["method"] == "mlm"
    gain = (direct["objective"]["value"] - d["objective"]["value"]) / direct["objective"]["value"]
    assert gain > 0.01, measured("direct minus indirect propellant, relative (shadowed GTO raise)", gain, 0.01)
    rep = shared_verifier().check(d, 1e-12)
    worst = max(rep["target_residuals"].values())
    assert worst < 1e-8, measured("shadowed bang-bang: worst target residual (shared verifier)", worst, 1e-8)
    sh = d["extra"]["structure"]["shadow"]
    assert sh["burn_umbra_s"] > 60.0 and 0.0 < sh["burn_penumbra_mean_nu"] < 1.0, sh
    from lowthrust.solution import load_solution

    sol = load_solution(tmp_path / "solution.json")
    problem = load_problem(file)
    forces = problem.model.forces
    k = jnp.asarray(problem.k)
    t = np.asarray(sol.trajectory["s"], float)
    X = np.asarray(sol.trajectory["states"], float)
    U = np.asarray(sol.control["values"], float)
    nu = np.asarray(jax.vmap(lambda tt, x: forces.illumination(tt, x[:5], x[5], k))(jnp.asarray(t), jnp.asarray(X)))
    dark = (nu[1:] == 0.0) & (nu[:-1] == 0.0)
    assert dark.sum() > 10 and np.max(np.abs(np.diff(X[:, 6])[dark])) < 1e-9  # umbra: no flow
    throttle = np.linalg.norm(U, axis=1)
    half = (nu > 0.0) & (nu < 1.0) & (throttle > 0.5)
    assert half.sum() > 0 and np.allclose(throttle[half], 1.0, atol=1e-9)  # penumbra burns at full throttle


@pytest.mark.slow
def test_minimum_time_through_the_shadow_by_both_starts(tmp_path, measured):
    """`lowthrust solve problems/gto_raise_time_shadow.toml` (auto): the indirect method's minimum
    time under the conical shadow, from the MLM's costates, beats the direct answer and passes the
    shared verifier; `--method indirect` alone (the two-body extremal continued in the forces, the
    shadow smoothed then exact) finds the same extremal; and the shadow costs time: the two-body
    extremal's time (in that run's chain) is shorter. Measured: MLM 20.4525 h, indirect 20.405608 h
    by both starts, two bodies 19.905671 h; 27 s from the MLM's costates, 109 s by the continuation
    (the shared verifier 6.9e-10 / 7.2e-10)."""
    import json

    file = REPO / "problems" / "gto_raise_time_shadow.toml"
    rc, out, err = run_cli(["solve", file, "--out", tmp_path / "auto", "--no-plots"])
    assert rc == 0, err + out[-3000:]
    d = json.loads((tmp_path / "auto" / "solution.json").read_text())
    direct = json.loads((tmp_path / "auto" / "solution_2.json").read_text())
    assert d["method"] == "indirect" and direct["method"] == "mlm"
    assert d["objective"]["value"] < direct["objective"]["value"]
    rep = shared_verifier().check(d, 1e-12)
    worst = max(rep["target_residuals"].values())
    assert worst < 1e-8, measured("shadowed minimum time: worst target residual (shared verifier)", worst, 1e-8)
    rc, out, err = run_cli(["solve", file, "--method", "indirect", "--out", tmp_path / "alone", "--no-plots"])
    assert rc == 0, err + out[-3000:]
    alone = json.loads((tmp_path / "alone" / "solution.json").read_text())
    rel = abs(alone["objective"]["value"] - d["objective"]["value"]) / d["objective"]["value"]
    assert rel < 1e-7, measured("shadowed minimum time: the two starts' times (rel)", rel, 1e-7)
    chain = alone["extra"]["chain"]
    assert chain["start"].startswith("the two-body extremal")
    assert chain["two_body"]["final_time_hours"] * 3600.0 < d["objective"]["value"]


def _third_bodies_only(name: str, tmp_path, extra: str = "", epoch: str = ""):
    """A shipped shadowed file with the Sun and the Moon but no shadow (plus ``extra`` lines; at
    ``epoch`` if given)."""
    text = (REPO / "problems" / name).read_text()
    if epoch:
        text = "\n".join(f'epoch = "{epoch}"' if line.startswith("epoch = ") else line for line in text.splitlines())
    text = "\n".join('third_bodies = ["sun", "moon"]' if line.startswith("shadow = ") else line
                     for line in text.splitlines() if not line.startswith("third_bodies"))
    f = tmp_path / name.replace("shadow", "sun_moon")
    f.write_text(text + "\n" + extra)
    return f


def test_the_forces_path_is_flown_as_finely_as_its_start_asks(tmp_path, measured):
    """`time_forces.ForcedTimeTransfer.fit_path_to`: the continuation in the forces flies at an
    rtol where the two-body extremal it starts from misses by at most PATH_NOISE of the corrector's
    tolerance (tightened from a user's loose ``continuation_rtol`` here), and the extremal under the
    Sun and the Moon passes the shared verifier, its time within 0.1 % of the two-body one's (the
    third bodies' delta-v is 0.1 % of the thrust's). Measured: the start's residual 2.8e-8 at 1e-7,
    6.5e-11 at 1e-11; 19.888455 h against 19.905671 h."""
    import json

    from lowthrust.indirect.time_forces import PATH_NOISE, PATH_RTOL_MIN

    f = _third_bodies_only("gto_raise_time_shadow.toml", tmp_path, "[solver.indirect]\ncontinuation_rtol = 1e-7\n")
    rc, out, err = run_cli(["solve", f, "--method", "indirect", "--out", tmp_path / "out", "--no-plots"])
    assert rc == 0, err + out[-3000:]
    d = json.loads((tmp_path / "out" / "solution.json").read_text())
    fit = d["extra"]["chain"]["path_tolerances"]
    assert fit["tried"][0]["rtol"] == 1e-7 and fit["rtol"] < 1e-7
    last = fit["tried"][-1]["start_residual"]
    assert last <= PATH_NOISE * fit["corrector"] or fit["rtol"] == PATH_RTOL_MIN
    two = d["extra"]["chain"]["two_body"]["final_time_hours"]
    rel = abs(d["objective"]["value"] / 3600.0 / two - 1.0)
    assert rel < 1e-3, measured("Sun and Moon on the raise: time against two bodies (rel)", rel, 1e-3)
    rep = shared_verifier().check(d, 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-8


@pytest.mark.slow
def test_a_39_revolution_gto_to_geo_under_the_sun_and_the_moon_by_the_indirect_method(tmp_path, measured):
    """The shipped GTO -> GEO (1 N, 39 revolutions) with the Sun and the Moon and no shadow,
    `--method indirect`: the continuation from the two-body extremal reaches the forces (flown at
    1e-9 its start missed by 1.1e-6 against the corrector's 1e-8, and every step was refused down
    to 1e-6 of arclength), and the extremal passes the shared verifier. Measured (epoch
    2030-06-21): 683.671857 h against 683.404333 h for two bodies, 5 steps, 254 s."""
    import json

    f = _third_bodies_only("gto_geo_1N_shadow.toml", tmp_path, epoch="2030-06-21T00:00:00Z")
    rc, out, err = run_cli(["solve", f, "--method", "indirect", "--out", tmp_path / "out", "--no-plots"])
    assert rc == 0, err + out[-3000:]
    d = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert d["extra"]["chain"]["continuation"]["steps"] <= 20
    two = d["extra"]["chain"]["two_body"]["final_time_hours"]
    rel = abs(d["objective"]["value"] / 3600.0 / two - 1.0)
    assert rel < 1e-2, measured("Sun and Moon on the 39-revolution GTO -> GEO: time against two bodies", rel, 1e-2)
    rep = shared_verifier().check(d, 1e-12)
    assert max(rep["target_residuals"].values()) < 1e-8
