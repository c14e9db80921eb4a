"""Minimum fuel by the indirect method on model ``mee`` (issue 11): the smoothed control law against
a brute-force maximisation of the Hamiltonian, its bang-bang limit, and the whole chain on a
heliocentric rendezvous (MLM -> smoothing homotopy -> exact bang-bang), verified independently.

The law is the closed-form maximiser of ``H = lam·f(u) - L(|u|)`` over the unit ball; a grid of
directions and throttles can only come close to it from below, so the check is that no sampled
control beats the law (to rounding, 1e-12 relative) and the best sample is within the grid's
resolution of it.
"""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import PROBLEMS_DIR, shared_verifier
from lowthrust.indirect.fuel import FuelTransfer, smoothed_cost, smoothed_law, switching_function
from lowthrust.indirect.options import read_options
from lowthrust.problem import parse_problem
from test_mee_methods import MINIMAL, _problem


@pytest.fixture(scope="module")
def transfer():
    p = _problem(MINIMAL)
    return FuelTransfer(p, read_options(p))


@pytest.mark.parametrize("eps", [1.0, 1e-2, 1e-4])
def test_smoothed_law_maximises_the_hamiltonian(transfer, eps):
    tr = transfer
    model = tr.smodel(eps)
    law = jax.jit(smoothed_law(model, tr.kappa, eps))
    L = smoothed_cost(eps)
    rng = np.random.default_rng(1)
    # directions on a fine sphere grid, throttles on (0, 1)
    th, ph = np.meshgrid(np.linspace(-np.pi, np.pi, 121), np.linspace(-np.pi / 2, np.pi / 2, 61))
    dirs = np.stack([np.sin(th) * np.cos(ph), np.cos(th) * np.cos(ph), np.sin(ph)], -1).reshape(-1, 3)
    etas = np.linspace(1e-4, 1 - 1e-4, 400)

    def H(x, lam, u):
        # the scaled model's Hamiltonian: lam·f - L~ (L~ = S L / Mu, physical L)
        return jnp.dot(lam, model.rhs(0.1, x, u, tr.k)) - tr.S * L(0.1, x, u, tr.k) / tr.Mu

    Hv = jax.jit(jax.vmap(H, in_axes=(None, None, 0)))
    for _ in range(3):
        x = np.array([1.2, 0.05, -0.03, 0.01, 0.02, 2.0, 0.9])
        lam = rng.normal(size=7) * np.array([1, 1, 1, 1, 1, 0.1, 1])
        u = np.asarray(law(0.1, jnp.asarray(x), jnp.asarray(lam), tr.k))
        h_law = float(H(jnp.asarray(x), jnp.asarray(lam), jnp.asarray(u)))
        eta_law = float(np.linalg.norm(u))
        # best direction at the law's throttle, then the best throttle along the law's direction
        hd = np.asarray(Hv(jnp.asarray(x), jnp.asarray(lam), jnp.asarray(eta_law * dirs)))
        he = np.asarray(Hv(jnp.asarray(x), jnp.asarray(lam), jnp.asarray(etas[:, None] * (u / eta_law))))
        scale = max(1.0, abs(h_law))
        assert hd.max() <= h_law + 1e-12 * scale and he.max() <= h_law + 1e-12 * scale
        assert h_law - max(hd.max(), he.max()) < 1e-3 * scale


def test_the_law_tends_to_bang_bang_where_the_switching_function_says(transfer):
    tr = transfer
    rng = np.random.default_rng(2)
    model = tr.smodel(1e-9)
    law = jax.jit(smoothed_law(model, tr.kappa, 1e-9))
    rho = jax.jit(switching_function(model, tr.kappa))
    seen = set()
    for _ in range(40):
        x = jnp.asarray([1.2, 0.05, -0.03, 0.01, 0.02, 2.0, 0.9])
        lam = jnp.asarray(rng.normal(size=7) * 3)
        r = float(rho(0.1, x, lam, tr.k))
        eta = float(jnp.linalg.norm(law(0.1, x, lam, tr.k)))
        if abs(r) > 1e-6:
            assert abs(eta - (1.0 if r < 0 else 0.0)) < 1e-3, (r, eta)
            seen.add(r < 0)
    assert seen == {True, False}  # both arcs sampled


class _PathTransfer(FuelTransfer):
    """A `FuelTransfer` whose smoothed extremal is ``z(eps) = (ln eps, 0, ...)``, exactly; its corrector
    refuses every point below ``eps_fail`` (a path that cannot be followed further): the homotopy's
    step rule alone decides where it stops."""

    def __init__(self, eps_fail, noise=0.0):
        self.opts = {"smoothing_step": 0.05, "continuation_corrector_tolerance": 1e-8}
        self.eps_fail = eps_fail
        self.noise = noise  # the corrector's residual cannot go below this (a flight's noise floor)

    def functions(self, coarse=False):
        def rjp(z, p, roff):
            zs = np.zeros(7)
            zs[0] = np.log(float(p[0]))
            tz = np.zeros((7, 2))
            tz[0, 0] = -1.0 / float(p[0])
            return jnp.asarray(np.asarray(z) - zs), jnp.eye(7), jnp.asarray(tz), {"objective": 0.0}
        return None, rjp

    def shoot(self, z0, eps, tol=None, max_iter=None, coarse=False):
        from lowthrust.indirect.shooting import ShootingResult

        z = np.zeros(7)
        z[0] = np.log(eps)
        ok = eps >= self.eps_fail
        if ok and self.noise:  # on the path, to the noise: converged only when the tolerance allows it
            done = tol >= self.noise
            return ShootingResult(z, np.full(7, self.noise), self.noise, "converged" if done else "max_iterations",
                                  "", 2 if done else 8, 2 if done else 8, aux={"objective": 0.0})
        return ShootingResult(z if ok else np.asarray(z0), np.zeros(7), 0.0 if ok else 1.0,
                              "converged" if ok else "stalled", "", 2, 2, aux={"objective": 0.0})

    def correct(self, guess, eps, Jz, tol):  # the homotopy's corrector: this path's shot
        return self.shoot(guess, eps, tol=tol)


def test_the_smoothing_homotopy_hands_over_below_1e_3_and_fails_above():
    from lowthrust.indirect.fuel import HANDOVER_EPS

    # a path that ends at 8e-4 (as GTO -> GEO crawled at 8.1e-4): handed over to the bang-bang solve there
    hom = _PathTransfer(8e-4).homotopy(np.zeros(7), 1e-2, 1e-6)
    assert hom.handover and not hom.reached
    assert 8e-4 <= hom.eps < 8e-4 * 1.05 and hom.eps <= HANDOVER_EPS
    assert hom.z[0] == pytest.approx(np.log(hom.eps))
    # ending above 1e-3, the throttle is not sharp: no handover, the step shrinks to its floor
    hom = _PathTransfer(5e-3).homotopy(np.zeros(7), 1e-2, 1e-6)
    assert not hom.handover and not hom.reached and hom.eps >= 5e-3
    assert "fell below" in hom.message
    # a path that can be followed: the end is reached, no handover
    hom = _PathTransfer(0.0).homotopy(np.zeros(7), 1e-2, 1e-6)
    assert hom.reached and not hom.handover and hom.eps == pytest.approx(1e-6)


def test_the_smoothing_homotopy_stops_its_correctors_at_the_noise_floor():
    """Correctors that cannot get below 3e-7 (GTO -> GEO's flight over 55.6 revolutions: 1e-8 - 2e-7):
    the first one that stops there raises the path's tolerance to it and the path goes on to the end,
    saying so; a floor above NOISE_FLOOR_TOL is not a floor but a failure (no step accepted)."""
    from lowthrust.indirect.fuel import NOISE_FLOOR_TOL

    hom = _PathTransfer(0.0, noise=3e-7).homotopy(np.zeros(7), 1e-2, 1e-6)
    assert hom.reached and hom.noise_floor == pytest.approx(3e-7) and hom.refused == 0
    assert "noise floor" in hom.message
    hom = _PathTransfer(0.0, noise=10 * NOISE_FLOOR_TOL).homotopy(np.zeros(7), 1e-2, 1e-6)
    assert not hom.reached and hom.steps == 0 and hom.noise_floor == 0.0


@pytest.mark.parametrize("first", [1.0, 0.0])
def test_bang_bang_jacobian_from_transition_matrices_equals_forward_mode(transfer, first, measured):
    """The bang-bang solve's Jacobian assembled from each arc's transition matrix (5 passes of 3 tangents
    whatever the switch count) against forward-mode AD of the whole arc-by-arc flight in its 7 + K
    unknowns, at an arbitrary point (an identity of derivatives, not of solutions): three switches,
    either first arc. The switch-time columns are the flow's derivative, the AD ones the discretised
    integrator's: equal to the integration tolerance (rtol 1e-12), hence 1e-8 of the Jacobian's size."""
    from lowthrust.indirect.fuel import BangBang

    tr = transfer
    span = tr.end - tr.s0
    z = np.concatenate([[0.3, -0.2, 0.1, 0.05, -0.04, 0.02, -0.5],
                        tr.s0 + span * np.array([0.2, 0.45, 0.8])])
    bb = BangBang(tr, first, 3)
    r, J, _ = bb.residual_and_jacobian()(jnp.asarray(z))
    r_ad, _ = bb.residual_aux(jnp.asarray(z))
    J_ad = jax.jacfwd(lambda v: bb.residual_aux(v)[0])(jnp.asarray(z))
    assert np.all(np.isfinite(np.asarray(J))) and J.shape == (10, 10)
    np.testing.assert_allclose(np.asarray(r), np.asarray(r_ad), rtol=0, atol=1e-13)
    err = float(np.max(np.abs(np.asarray(J) - np.asarray(J_ad))) / np.max(np.abs(np.asarray(J_ad))))
    msg = measured("bang-bang Jacobian, transition matrices vs forward mode (relative)", err, 1e-8)
    assert err < 1e-8, msg


def test_minimal_rendezvous_minimum_fuel_is_bang_bang_and_below_the_direct_optimum(tmp_path, measured):
    """The issue-10 minimal rendezvous file, --method indirect, both routes: with the multi-start
    off, the chain (MLM -> costates -> smoothing down to 1e-6 -> exact bang-bang) converges; the control is
    bang-bang (every sample's throttle 0 or 1), written with a repeated node at every switch; the
    independent verifier accepts it; the fuel is at most the direct method's on its grid (a
    piecewise-constant control is one of the controls the exact problem allows) and within 1 %. Then
    the default route (the multi-start of the energy problem) reaches the same extremal."""
    from lowthrust import solve

    p = parse_problem(__import__("tomllib").loads(MINIMAL), "minimal.toml", MINIMAL)
    sol = solve(p, "indirect", progress=None, multistart=0)
    assert sol.converged, sol.message
    direct = next(c for c in sol.extra["chain"] if c["stage"] == "mlm")
    fuel, fuel_mlm = sol.objective["value"], direct["objective"]
    assert fuel <= fuel_mlm + 1e-9 and fuel_mlm - fuel < 0.01 * fuel_mlm, (fuel, fuel_mlm)
    st = sol.extra["structure"]
    assert st["switches"] >= 1 and sol.extra["smoothing"]["eps_reached"] <= 1e-6
    eta = np.linalg.norm(np.asarray(sol.control["values"]), axis=1)
    assert np.all(np.minimum(np.abs(eta), np.abs(eta - 1)) < 1e-12)
    nodes = np.asarray(sol.control["nodes"])
    assert int(np.sum(np.diff(nodes) == 0)) == st["switches"]  # one repeated node per switch (a jump)
    rep = shared_verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    msg = measured("minimal rendezvous, indirect fuel: worst target residual (shared verifier)",
                   rep["max_target_residual"], 1e-8)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, msg
    # the default route of a rendezvous: the multi-start of the energy problem, no MLM; two routes
    # (two starts, two solves) to one bang-bang extremal (its switch times located to the
    # integrator's tolerance)
    ms = solve(p, "indirect", progress=None)
    assert ms.converged and [c["stage"] for c in ms.extra["chain"]] == ["indirect from the multi-start"], \
        ms.extra.get("chain")
    assert ms.extra["structure"]["switches"] == st["switches"]
    diff = abs(ms.objective["value"] - fuel) / fuel
    assert diff < 1e-8, measured("minimal rendezvous: multi-start route vs MLM route, propellant (relative)", diff,
                                 1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("revolutions", [2, 3, 4, 5])
def test_earth_venus_family_is_bang_bang_and_not_worse_than_published(revolutions, measured):
    """The Earth -> Venus rendezvous family (Jiang, Baoyin & Li 2012 data) from each file alone,
    --method indirect: converged, bang-bang with no smoothing left, accepted by the independent
    verifier, and a propellant not above the published indirect optimum of the same revolution count
    (ESA's TOPS database, the file's [published] objective_bound; measured 0.0077 kg below it for every
    count). The chain says which start found it: the multi-start of the energy problem (2, 4 and 5
    revolutions) or, where it finds nothing (3 revolutions), the time-of-flight continuation."""
    import lowthrust as lt

    p = lt.load_problem(PROBLEMS_DIR / f"earth_venus_fuel_{revolutions}rev.toml")
    sol = lt.solve(p, "indirect", progress=None)
    assert sol.converged, sol.message
    assert sol.extra["structure"]["switches"] >= 1 and sol.extra["smoothing"]["eps_reached"] <= 1e-6
    eta = np.linalg.norm(np.asarray(sol.control["values"]), axis=1)
    assert np.all(np.minimum(np.abs(eta), np.abs(eta - 1)) < 1e-12)
    bound = float(p.published["objective_bound"])
    fuel = sol.objective["value"]
    assert fuel <= bound, measured(f"Earth -> Venus {revolutions} rev: propellant - published [kg]", fuel - bound, 0.0)
    stages = [c["stage"] for c in sol.extra["chain"]]
    # the route measured (docs/indirect-fuel.md, Starts): the multi-start finds the 2, 4 and 5 revolution
    # extremals; on 3 none of its starts converges, and the multi-start at 1.1 times the time of flight,
    # continued back at eps = 1e-2, gives the start (no MLM)
    assert stages == ["indirect from the multi-start"], sol.extra["chain"]
    assert sol.extra["start"] == ("multi-start" if revolutions != 3 else "time-of-flight continuation")
    rep = shared_verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, rep


def test_the_chain_runner_tries_the_starts_in_order_and_says_which_stage_failed():
    """`chain.run_chain` (the runner `fuel.solve` is configured on), with stub stages: the first start
    that gives a result is used and recorded in ``extra["start"]``; no start gives the context's
    ``no_start`` failure; a path that cannot hand over gives its own failure message, the start still
    recorded and the later paths not run; the paths run in turn, each from the one before's end, a
    skipped one silent; the runner times ``start`` and each path under its name."""
    from lowthrust.indirect.chain import PathEnd, run_chain

    class Ctx:
        label, no_start = "family", "no start"

        def __init__(self):
            self.timing = {}
            self.failure = lambda message: Answer(message)

    class Stub:
        def __init__(self, name, result):
            self.name, self.result, self.calls = name, result, 0

        def run(self, ctx, *args):
            self.calls += 1
            return self.result

    class Answer:  # the few Solution methods the runner uses
        def __init__(self, message, extra=None):
            self.message, self.extra = message, extra or {}

        def with_extra(self, **entries):
            return Answer(self.message, {**self.extra, **entries})

    class Finish:
        def run(self, ctx, point):
            return Answer(f"finished from {point}")

    class Then:  # a second path: goes on from the first path's end
        name = "search"

        def run(self, ctx, point):
            return PathEnd(f"{point}, searched", True, "search done")

    lines = []
    none, first, second = Stub("none", None), Stub("first", "z1"), Stub("second", "z2")
    path = Stub("homotopy", PathEnd("end", True, "path done"))
    idle = Stub("idle", PathEnd("ignored", True, "", skipped=True))  # nothing to do: no line, no time
    ctx = Ctx()
    sol = run_chain([none, first, second], [idle, path, Then()], Finish(), ctx, lines.append)
    assert sol.message == "finished from end, searched" and sol.extra == {"start": "first"}
    assert (none.calls, first.calls, second.calls, idle.calls) == (1, 1, 0, 1)
    assert set(ctx.timing) == {"start", "homotopy", "search"}
    assert lines == [f"family: path done ({ctx.timing['homotopy']:.1f} s)",
                     f"family: search done ({ctx.timing['search']:.1f} s)"]
    sol = run_chain([none], [path], Finish(), Ctx(), lines.append)
    assert sol.message == "no start" and "start" not in sol.extra
    stuck = Stub("homotopy", PathEnd("end", False, "path stuck", "the path did not get there: path stuck"))
    after = Stub("search", PathEnd("never", True, "never"))
    sol = run_chain([first], [stuck, after], Finish(), Ctx(), lines.append)
    assert sol.message == "the path did not get there: path stuck" and sol.extra == {"start": "first"}
    assert after.calls == 0


def test_no_time_budget_stops_a_chains_finish():
    """A time budget (auto's indirect stage beside a verified direct answer: `budgeted`) stops a
    chain where it reports progress while it searches (a start, a path), but not in its finish: the
    path has converged there, and its answer is made whatever the clock says (fails where the
    finish's first line raised and the found extremal was dropped)."""
    from lowthrust._base import StageBudgetSpent
    from lowthrust.indirect.chain import PathEnd, run_chain
    from lowthrust.pipeline.auto import budgeted

    class Answer:
        def __init__(self, message):
            self.message, self.extra = message, {}

        def with_extra(self, **entries):
            self.extra.update(entries)
            return self

    class Ctx:
        label, no_start, timing = "family", "no start", {}

        def __init__(self, say):
            self.say, self.failure = say, Answer

    class Start:
        name = "start"

        def run(self, ctx):
            ctx.say("start: searching")
            return "z"

    class Path:
        name = "path"

        def run(self, ctx, point):
            return PathEnd(point, True, "path done")

    class Finish:
        def run(self, ctx, point):
            ctx.say("finish: the exact problem solved")
            return Answer(f"answer from {point}")

    lines = []
    spent = budgeted(lines.append, -1.0)  # spent before anything ran
    with pytest.raises(StageBudgetSpent):
        run_chain([Start()], [Path()], Finish(), Ctx(spent), spent)
    assert lines == ["start: searching"]

    class Quiet(Start):
        def run(self, ctx):
            return "z"

    lines.clear()
    sol = run_chain([Quiet()], [Path()], Finish(), Ctx(budgeted(lines.append, 3600.0)), lines.append)
    assert sol.message == "answer from z"
    lines.clear()
    spent = budgeted(lines.append, -1.0)
    # the path's end line goes through the runner's own say (here not budgeted); the finish's through ctx.say
    sol = run_chain([Quiet()], [Path()], Finish(), Ctx(spent), lines.append)
    assert sol.message == "answer from z" and lines[-1] == "finish: the exact problem solved"


def test_a_direct_answer_off_bang_bang_starts_the_indirect_method_rescaled(tmp_path, measured):
    """Earth -> Mars leaving 2033-03-01, 500 d at 1 N (DE440): the MLM's 67 segments carry partial
    throttles, and its discrete adjoint's switching function is below zero at every node, coasts
    included: every flight from those costates burns the whole mass (at eps = 1e-3, 1e-2, 1e-1)
    or does not converge (eps = 1). Rescaled (the switching function's level moved:
    `fuel.rescaled_estimates`), they give an extremal at eps = 1e-2, whose homotopy reaches the
    bang-bang optimum below the direct one (measured 177.169323 kg, 5 switches, against the MLM's
    177.321 kg: fails where the chain stopped with no start)."""
    import re

    from lowthrust import load_problem, solve

    text = (PROBLEMS_DIR / "earth_mars_2033.toml").read_text()
    text = re.sub(r"^epoch = .*$", 'epoch = "2033-03-01T00:00:00 TDB"', text, flags=re.M)
    text = re.sub(r"^value_d = .*$", "value_d = 500.0", text, flags=re.M)
    text = re.sub(r"^thrust = 0\.5.*$", "thrust = 1.0", text, flags=re.M)
    f = tmp_path / "mars_2033-03-01_500d_1N.toml"
    f.write_text(text)
    p = load_problem(f)
    direct = solve(p, "mlm", progress=None)
    assert direct.converged, direct.message
    lines = []
    sol = solve(p, "indirect", init=direct, progress=lines.append)
    assert sol.converged, sol.message
    assert any("from the init's costates at eps = 0.01: integration_failed" in ln for ln in lines), lines
    assert any(re.search(r"rescaled .* at eps = 0.01: [1-9] extremals", ln) for ln in lines), lines
    fuel, fuel_mlm = sol.objective["value"], direct.objective["value"]
    assert fuel < fuel_mlm, (fuel, fuel_mlm)
    gain = (fuel_mlm - fuel) / fuel_mlm
    assert gain < 0.01, measured("Earth -> Mars 2033-03-01 500 d 1 N: direct over exact propellant (relative)",
                                 gain, 0.01)
    assert sol.extra["structure"]["switches"] == 5
    rep = shared_verifier().check(json.loads(json.dumps(sol.to_dict())), 1e-12)
    assert rep["max_target_residual"] < 1e-8 and rep["objective_rel_diff"] < 1e-9, rep


def test_the_smoothing_path_hands_over_only_below_1e_3():
    """fuel's path strategy on the homotopies of `_PathTransfer`: ended at 8e-4 the bang-bang finish
    takes over; ended above HANDOVER_EPS the chain fails with a message saying the homotopy did not get
    below it, and why."""
    from types import SimpleNamespace

    from lowthrust.indirect.fuel import SmoothingPath, _Extremal
    from lowthrust.indirect.shooting import ShootingResult

    start = _Extremal(ShootingResult(np.zeros(7), np.zeros(7), 0.0, "converged", "", 0, 0), 1e-2)
    for eps_fail, ok in ((8e-4, True), (5e-3, False)):
        ctx = SimpleNamespace(tr=_PathTransfer(eps_fail), opts={"smoothing_end": 1e-6}, say=None)
        end = SmoothingPath().run(ctx, start)
        assert end.ok is ok and end.message == end.point.message
        if not ok:
            assert end.failure == f"the smoothing homotopy did not get below eps = 0.001: {end.point.message}"
