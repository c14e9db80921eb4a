"""The Q-law guidance (lowthrust.guidance.qlaw) on the GEO transfers: the law is a descent direction
of Q found by no closed form the test shares, its costate seed satisfies the maximum principle's
conditions at the start, the flight reaches near the target and writes a file the shared verifier
accepts, and bad options or a short budget are said in one line."""

import dataclasses
import json
import math
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import PROBLEMS_DIR, shared_verifier
from lowthrust import load_problem, solve
from lowthrust.cli import main as cli_main
from lowthrust.flight import end_guess
from lowthrust.guidance import qlaw
from lowthrust.indirect import mee
from lowthrust.problem import ProblemError, parse_problem
from lowthrust.problem.options import QLAW

GEO60 = PROBLEMS_DIR / "geo_60N.toml"


@pytest.fixture(scope="module")
def law60():
    problem = load_problem(GEO60)
    return problem, qlaw.QLaw(problem, qlaw.read_options(problem))


def _states(problem, n=4, seed=3):
    """The start and a few perturbed orbits at random longitudes and times (longitude form)."""
    rng = np.random.default_rng(seed)
    x0 = np.asarray(problem.x0, float)
    out = [(float(problem.s0), x0)]
    for _ in range(n - 1):
        x = x0 * np.array([1 + rng.uniform(0, 2), rng.uniform(0.2, 1), 1, rng.uniform(0.3, 1), 1, 1])
        x[2], x[4] = rng.uniform(-0.1, 0.1), rng.uniform(-0.02, 0.02)
        x[5] = rng.uniform(0, 3e4)
        out.append((float(rng.uniform(0, 2 * math.pi)), x))
    return out


def _dQdt(law, s, x, u, g=None):
    # the time derivative of Q(p, ex, ey, ix, iy) straight from the model's rhs (d/dl divided by dt/dl)
    f = law.model.rhs(s, x, u, law.k)
    return jnp.dot(jax.grad(law.Q)(x[:5]) if g is None else g, f[:5] / f[5])


def test_direction_minimises_dQdt_over_a_sphere_of_directions(law60):
    problem, law = law60
    th, ps = np.meshgrid(np.linspace(-np.pi, np.pi, 361), np.linspace(-np.pi / 2, np.pi / 2, 181))
    U = jnp.asarray(np.stack([th.ravel(), ps.ravel()], 1))
    grid = jax.jit(jax.vmap(lambda u, s, x, g: _dQdt(law, s, x, u, g), in_axes=(0, None, None, None)))
    for s, x in _states(problem):
        x = jnp.asarray(x)
        best = float(jnp.min(grid(U, s, x, jax.grad(law.Q)(x[:5]))))
        at_law = float(_dQdt(law, s, x, law.control(s, x)))
        assert best < 0
        # the law is at least as good as every grid direction, and within the grid's 1 deg resolution
        assert at_law <= best + 1e-12 * abs(best), (at_law, best)
        assert at_law >= best * (1 + 1e-3), (at_law, best)


def test_costate_seed_gives_the_law_and_the_free_end_hamiltonian(law60):
    # the H-maximising direction of the indirect method at the seed is the Q-law direction, and the
    # maximised Hamiltonian takes its free-end value: H(l) = 0 (longitude form), H(t) = -lam0 = 1
    # (time form, in its own state order p..iy, l)
    problem, law = law60
    forms = [(problem, law)]
    tprob = mee.time_problem(problem, 5e4)
    forms.append((tprob, qlaw.QLaw(tprob, qlaw.read_options(tprob))))
    for _, lw in forms:
        dlaw = mee.direction_law(lw.model)
        for s, x in _states(problem, n=3):
            if lw.model.independent == "t":  # the same orbit, with l a state and t independent
                s, x = float(x[5]), np.concatenate([x[:5], [s]])
            x = jnp.asarray(x)
            lam = lw.costate(s, x)
            u_pmp, u_q = dlaw(s, x, lam, lw.k), lw.control(s, x)
            d = [jnp.array([jnp.cos(u[0]) * jnp.cos(u[1]), jnp.sin(u[0]) * jnp.cos(u[1]), jnp.sin(u[1])])
                 for u in (u_pmp, u_q)]
            assert float(jnp.linalg.norm(d[0] - d[1])) < 1e-9
            terms = lam * lw.model.rhs(s, x, u_q, lw.k)
            H, size = float(jnp.sum(terms)), float(jnp.sum(jnp.abs(terms)))  # size: dt/dl ~ 1e4 s
            expected = 0.0 if lw.model.independent == "l" else 1.0
            assert abs(H - expected) < 1e-13 * size, (lw.model.name, H, size)


def _flight(problem, opts, n_max):
    law = qlaw.QLaw(problem, opts)
    U, X, n, _ = qlaw._sampled_flight(law, n_max)(jnp.asarray(problem.x0), opts["tolerance"])
    n = int(n)
    return law, np.asarray(U)[:n], np.asarray(X)[: n + 1]


def test_the_law_decreases_Q_along_its_flight(law60):
    problem, _ = law60
    law, U, X = _flight(problem, qlaw.read_options(problem), 24)
    S = problem.s0 + problem.step * np.arange(len(X))
    dQds = jax.jit(jax.vmap(lambda s, x: jnp.dot(jax.grad(law.Q)(x[:5]),
                                                 law.model.rhs(s, x, law.control(s, x), law.k)[:5])))
    d = np.asarray(dQds(jnp.asarray(S), jnp.asarray(X)))
    assert np.all(d < 0), d
    # and the piecewise-constant flight itself: Q falls from node to node over the approach
    Q = np.asarray(jax.vmap(lambda x: law.Q(x[:5]))(jnp.asarray(X)))
    assert np.all(np.diff(Q) < 0), np.diff(Q)
    assert Q[-1] < 0.2 * Q[0]


def _verifier():
    return shared_verifier()


def _with_qlaw(path, tmp_path, table: dict):
    text = path.read_text() + "\n[solver.qlaw]\n" + "".join(f"{k} = {v!r}\n" for k, v in table.items())
    out = tmp_path / path.name
    out.write_text(text.replace("'", '"'))
    return out


# the 60 N minimum time, from the indirect method (tests/test_indirect_mee.py::test_60N_cold_start_chain)
T60_EXTREMAL_HOURS = 14.800364


def _check_file(d, f, tol):
    """Grid, costate seed and the shared verifier's re-flight of a Q-law solution file."""
    assert d["method"] == "qlaw"
    assert max(abs(v) for v in d["residuals"].values()) < tol
    step = tomllib.loads(f.read_text())["control"]["step"]
    nodes = np.asarray(d["control"]["nodes"])
    n = len(d["control"]["values"])
    # the file's fixed grid; the flight stops inside its last segment (0.5 to 1.5 steps long)
    np.testing.assert_allclose(np.diff(nodes[:n]), step, rtol=1e-12)
    last = d["independent"]["end"] - nodes[n - 1]
    assert 0.5 * step < last < 1.5 * step
    cs = d["extra"]["costate_estimate"]
    assert cs["s"] == [d["independent"]["start"]] and len(cs["values"][0]) == 6 and cs["objective_multiplier"] == -1.0
    rep = _verifier().check(d, 1e-12)
    assert rep["objective_rel_diff"] < 1e-9 and rep["final_state_max_rel_diff"] < 1e-9, rep
    assert rep["max_target_residual"] < tol


def test_60N_near_target_stops_inside_a_segment(tmp_path, capsys):
    # 60 N is about one revolution at 18 % of GEO gravity: 'auto' takes d_max at the target, and the
    # stop is checked at 8 points per segment; with a tolerance of 0.02 the law gets there
    f = _with_qlaw(GEO60, tmp_path, {"tolerance": 0.02})
    rc = cli_main(["solve", str(f), "--method", "qlaw", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 1, out  # a guidance result is never "converged"
    assert "near_target" in out and "not an optimum" in out, out
    d = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert d["status"] == "near_target" and d["extra"]["qlaw"]["normalisation"] == "target"
    _check_file(d, f, 0.02)


def test_60N_with_the_defaults_reaches_the_target_and_the_mlm_converges_from_it(tmp_path, capsys):
    # with the defaults (tolerance 1e-2) the law gets there (measured: 2.96e-3 at 22.21 h; with the
    # midpoint predicted by the law itself at every stage it stopped at its budget, 1.5e-2), and
    # the MLM started from it converges to the 14 deg grid's optimum, a little above the exact
    # minimum time (piecewise-constant controls are a subset of all controls)
    rc = cli_main(["solve", str(GEO60), "--method", "qlaw", "--out", str(tmp_path / "q")])
    out = capsys.readouterr().out
    assert rc == 1 and "near_target" in out, out
    d = json.loads((tmp_path / "q" / "solution.json").read_text())
    assert d["status"] == "near_target"
    _check_file(d, GEO60, 0.01)
    # the MLM with a free-end box of 2 % of the range (the default 10 % stops not_stationary at
    # 14.8117 h from this flight: the LP with the initial box predicts a change no step achieves)
    f = _with_qlaw(GEO60, tmp_path, {}).read_text().replace("[solver.mlm]", "[solver.mlm]\nbox_free = 0.02")
    assert "box_free = 0.02" in f
    (tmp_path / "g60.toml").write_text(f)
    rc = cli_main(["solve", str(tmp_path / "g60.toml"), "--method", "mlm", "--init",
                   str(tmp_path / "q" / "solution.json"), "--out", str(tmp_path / "m")])
    out = capsys.readouterr().out
    assert rc == 0, out
    m = json.loads((tmp_path / "m" / "solution.json").read_text())
    hours = m["objective"]["value"] / 3600.0
    assert T60_EXTREMAL_HOURS <= hours <= 1.002 * T60_EXTREMAL_HOURS, hours
    assert hours < d["extra"]["qlaw"]["final_time_hours"]


def test_budget_exhausted_is_said(tmp_path, capsys):
    f = _with_qlaw(GEO60, tmp_path, {"budget": 0.5})
    rc = cli_main(["solve", str(f), "--method", "qlaw", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 1
    assert "budget_exhausted" in out and "stopped at its budget" in out and "without reaching the target" in out
    d = json.loads((tmp_path / "out" / "solution.json").read_text())
    assert d["status"] == "budget_exhausted"
    problem = load_problem(f)
    budget = problem.s0 + 0.5 * (end_guess(problem) - problem.s0)
    # written up to the closest approach, which is no later than the budget (plus the stop points
    # checked past the last node, at most half a step)
    assert problem.s0 < d["independent"]["end"] <= budget + 0.5 * problem.step


@pytest.mark.parametrize("key,value,fault", [("w_px", 1.0, "unknown option (did you mean 'w_p'?)"),
                                             ("w_p", "big", "expected a number"),
                                             ("longitude_samples", 2.5, "expected an integer"),
                                             ("tolerance", 0.0, "expected > 0, got 0.0"),
                                             ("w_penalty", 1.0, "needs rp_min > 0"),
                                             ("normalisation", "sideways", "expected one of 'auto'"),
                                             ("normalisation", 1.0, "expected one of 'auto'")])
def test_bad_option_names_the_key(key, value, fault):
    """Refused when the file is loaded (one schema per [solver.*] table), or for the combination
    w_penalty without rp_min when the law reads its options."""
    data = tomllib.loads(GEO60.read_text())
    data["solver"]["qlaw"] = {key: value}
    with pytest.raises(ProblemError) as err:
        qlaw.read_options(parse_problem(data, "geo.toml"))
    where = "rp_min" if key == "w_penalty" else key
    assert str(err.value).startswith(f"geo.toml: solver.qlaw.{where}: ") and fault in str(err.value)
    assert "\n" not in str(err.value)


def test_unknown_solver_table_is_refused():
    data = tomllib.loads(GEO60.read_text())
    data["solver"]["qlow"] = {}
    with pytest.raises(ProblemError, match=r"solver\.qlow: unknown solver \(known: auto, mlm, indirect, qlaw\)"):
        parse_problem(data, "geo.toml")


def test_problem_files_without_a_qlaw_table_take_the_defaults():
    for name in ("geo_60N.toml", "geo_3N_14deg.toml"):
        problem = load_problem(PROBLEMS_DIR / name)
        assert dict(qlaw.read_options(problem)) == {k: o.default for k, o in QLAW.items()}
        assert dataclasses.is_dataclass(problem)


@pytest.mark.slow
def test_qlaw_guess_seeds_the_indirect_method_through_one_mlm_pass():
    """Issue 5's chain without an expert: the 3 N Q-law flight (near the target, a few percent above
    the optimum) -> the MLM from it (converged on the 14 deg grid) -> shooting from the MLM's
    discrete-adjoint costates, which converges to a minimum-time extremal shorter than the guidance
    flight (measured: Q-law 299.26 h -> MLM 283.67 h -> extremal 283.33 h at l_f = 95.266)."""
    import lowthrust as lt

    p = load_problem(PROBLEMS_DIR / "geo_3N_14deg.toml")
    guess = lt.solve(p, "qlaw", progress=None)
    assert guess.status == "near_target", guess.message
    ind = lt.solve(p, "indirect", init=guess, progress=None, global_search=False)
    assert ind.converged, ind.message
    assert ind.extra["chain"]["chain"].startswith("from the costate estimate"), ind.extra["chain"]
    q_hours = guess.objective["value"] / 3600
    assert ind.extra["final_time_hours"] < q_hours  # the optimum beats the guidance law
    assert ind.extra["shooting_residual_norm"] < 1e-10


def test_auto_normalisation_near_its_switch_flies_both_and_keeps_the_better(tmp_path):
    """GEO in mee at 24 N (acceleration 0.071 of the gravity at the target, above the 0.05 switch):
    the target normalisation alone arrives in 125.1 h, the osculating one in 48.3 h (the minimum
    time is 34.7 h); 'auto' flies both there and keeps the osculating flight, saying so."""
    text = (PROBLEMS_DIR / "geo_3N_mee.toml").read_text().replace("thrust = 3.0 ", "thrust = 24.0 ")
    problem = parse_problem(tomllib.loads(text), "geo24.toml", text)
    assert problem.constants["thrust"] == 24.0
    sol = solve(problem, "qlaw", progress=None)
    rec = sol.extra["qlaw"]
    assert sol.status == "near_target" and rec["normalisation"] == "osculating"
    tried = rec["tried"]
    assert set(tried) == {"osculating", "target"}
    assert tried["osculating"]["final_time_hours"] < 0.5 * tried["target"]["final_time_hours"]
    assert rec["final_time_hours"] == pytest.approx(tried["osculating"]["final_time_hours"])
