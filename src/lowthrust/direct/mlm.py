r"""The modified linearization method (MLM) of paper 001 (Kazmerchuk; Vernigora & Kazmerchuk 2019).

Unknowns: the piecewise-constant control values ``U`` (N segments x m controls) and, when the end
is free, the end ``e`` of the independent variable (final time, or final true longitude). The end
of motion is the zero of ``mu(s) = s - e``; for the sail problem the paper's ``mu = phi - p`` is the
same problem with the final time free and ``phi(T)`` free (see ``problems/sail.toml``).

Each iteration:

1. fly the discretisation (``lowthrust.flight``) and get the objective ``J`` and the terminal
   residuals ``g`` with their exact gradients with respect to every control value and the free
   end (reverse-mode JAX through the fixed-step Runge–Kutta map that was flown);
2. solve the linear program (HiGHS)::

       min  (dJ/sJ) . d + M (1.s+ + 1.s-)
       s.t. g + (dg) d = s+ - s-,        s+, s- >= 0       (elastic: always feasible)
            |d_i| <= box_i,  lower <= U + dU <= upper      (controls honoured exactly)

3. accept the step if the l1 merit ``J/sJ + M |g|_1`` decreases by at least ``accept_ratio`` of the
   LP's prediction, else shrink the box and solve the LP again (no new flight);
4. adapt the box per variable: halve it where the variation changed sign since the last accepted
   step (the LP's vertex solutions oscillate around an interior optimum), widen it where the
   variation sits at the box edge with a steady sign;
5. stop (the paper's criteria) when the predicted change of the scaled objective is below
   ``epsilon`` and every residual is within ``constraint_tolerance``. A few Gauss–Newton
   feasibility steps (minimum-norm corrections, control bounds kept) finish the constraints if
   the box is too small to do it.

Every iterate honours the control bounds exactly. A trial point whose flight is not finite (for
example an MEE orbit whose ``xi = 1 + ex cos l + ey sin l`` reaches zero) is rejected like any
other bad step; nothing returns NaN.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .._aot import cached_jit
from .._blas import with_single_thread_blas
from ..flight import (
    Discretisation,
    NoEndGuess,
    NotFlyable,
    direct_controls,
    end_guess,
    flyable_until,
    initial_controls,
    piecewise_value_at,
    regrid,
    segment_capacity,
    target_names,
)
from ..problem import Problem, ProblemError, load_problem
from ..progress import ProgressEvent
from ..solution import Solution, solution_from_flight
from .adjoint import costate_estimate, variable_scale


def first_stage(problem: Problem, coarse: Problem) -> Problem:
    """The paper's two-stage procedure (``warm_start``): ``problem`` on the control grid and the
    integrator of the file ``coarse`` (its control step, grid, scheme and substeps); everything
    else (constants, orbits, objective, solver options) is the problem's own, so that a sweep's
    case is solved coarse first at its own thrust, not at the thrust of the file named."""
    solver = {k: dict(v) for k, v in problem.solver.items()}
    solver.get("mlm", {}).pop("warm_start", None)
    return dataclasses.replace(problem, step=coarse.step, grid=coarse.grid, scheme=coarse.scheme,
                               substeps=coarse.substeps, solver=solver)


def warm_start_stretch(problem: Problem, init: Solution) -> float:
    """How much farther (> 1) or nearer the free end of ``problem`` is expected to lie than the end
    ``init`` reached, measured from the start: the file's own end rule (e.g. paper 001's
    l_k = 0.1689 / a0 + l0) applied to this problem and to the constants and initial state ``init``
    solved. 1 for a fixed end, an end guess given as a number, or an ``init`` of another model.

    Why: a sweep case starts from its neighbour's solution; doubling the thrust of the GEO transfer
    halves its final longitude, and a start at the neighbour's end flew twice as far as the case can
    use (GEO 14 deg: 3 N from the 1.5 N solution took 190 iterations, 203 cold; scaled, 39)."""
    if not problem.final.free or problem.final.guess is not None or init.model != problem.model.name:
        return 1.0
    x0 = np.asarray(init.initial_state, float)
    if x0.shape != np.shape(problem.x0) or not set(init.constants) >= set(problem.constants):
        return 1.0
    theirs = dataclasses.replace(problem, constants={k: float(init.constants[k]) for k in problem.constants}, x0=x0,
                                 s0=float(init.independent["start"]))
    try:
        own, old = end_guess(problem, fly=False) - problem.s0, end_guess(theirs, fly=False) - theirs.s0
    except (NoEndGuess, ProblemError):
        return 1.0
    ratio = own / old if old > 0 else 1.0
    if not (np.isfinite(ratio) and ratio > 0) or abs(ratio - 1.0) < 1e-9:  # the same rule's end: no stretch
        return 1.0
    return float(ratio)


def warm_start_end(problem: Problem, init: Solution, stretch: float) -> float:
    """Where a warm start from ``init`` puts the free end: ``init``'s range times ``stretch`` from
    this problem's start (``init``'s own end when the stretch is 1), within the file's bounds. Along
    a longitude, to a shorter transfer, one revolution longer (at most ``init``'s range): a start
    that flies too few revolutions converges to a transfer of fewer revolutions and a longer time,
    one that flies too many shortens its end continuously (GEO 14 deg, 10.5 N from a 9 N solution:
    89.79 h at 3.92 revolutions from the rule's end, 80.98 h from the old range)."""
    if stretch == 1.0:
        end = float(init.independent["end"])
    else:
        span = float(init.independent["end"]) - float(init.independent["start"])
        if stretch < 1.0 and problem.model.independent == "l":
            end = problem.s0 + min(span, stretch * span + 2 * np.pi)
        else:
            end = problem.s0 + stretch * span
    return float(np.clip(end, problem.final.lower, problem.final.upper))


def controls_from_solution(problem: Problem, init: Solution, nodes_new, stretch: float = 1.0) -> np.ndarray:
    """Controls of a previous solution (piecewise constant or dense samples, the model's own
    controls) on a new grid, in the direct method's variables (`Model.direct`).

    ``stretch`` (`warm_start_stretch`): the new range is that many times the old one; each new
    segment takes the old control at the same fraction of the way. Along a longitude it takes it
    at the same place in the orbit (the same longitude modulo 2 pi) in the revolution nearest that
    fraction: the steering of an orbit transfer is locked to the orbit's phase."""
    ctl = init.control
    nn = np.asarray(nodes_new, float)
    mid = 0.5 * (nn[:-1] + nn[1:])
    if stretch != 1.0:
        start, end = float(init.independent["start"]), float(init.independent["end"])
        at = start + (mid - problem.s0) / stretch  # the same fraction of the old range
        if problem.model.independent == "l":
            turn = 2 * np.pi
            at = at + (np.mod(mid - at + np.pi, turn) - np.pi)  # the same longitude mod 2 pi, nearest
            # revolutions past either end of the old range (the margin of `warm_start_end`): the last
            # (first) inside it
            at = at - turn * np.ceil(np.maximum(at - end, 0.0) / turn)
            at = at + turn * np.ceil(np.maximum(start - at, 0.0) / turn)
        mid = at
    if ctl["kind"] == "piecewise_constant":
        U = piecewise_value_at(ctl["nodes"], ctl["values"], mid)
    else:
        nodes = np.asarray(ctl["nodes"], float)
        vals = np.asarray(ctl["values"], float).reshape(len(nodes), -1)
        keep = np.concatenate([np.diff(nodes) > 0, [True]])  # a repeated node (a jump): keep the later value
        nodes, vals = nodes[keep], vals[keep]
        U = np.column_stack([np.interp(mid, nodes, vals[:, j]) for j in range(vals.shape[1])])
    V = direct_controls(problem, U)
    if problem.model.control_map is not None:
        # past the end of the previous flight (a fixed end later than a guidance flight's): coast,
        # which keeps the orbit reached (the throttle is the first direct variable)
        V[mid > float(init.independent["end"]), 0] = 0.0
    return V


def _objective_unit(problem) -> str:
    """The objective's unit in the iteration lines (the file's model; its longitude form alike)."""
    from ..solution.describe import _OBJECTIVE_UNITS

    name = problem.model.name
    return _OBJECTIVE_UNITS.get((name, problem.objective.name)) or _OBJECTIVE_UNITS.get(
        (name.split("_")[0], problem.objective.name), "")


class _Problem:
    """The NLP seen by the LP steps: flat variables z = (U.ravel(), [end]); ``n_act`` segments flown.

    Its jitted functions take the discretisation's ``params`` as an argument, so that every
    problem of the same structure shares them (`lowthrust.flight.structure_key`)."""

    def __init__(self, problem: Problem, disc: Discretisation):
        self.problem, self.disc = problem, disc
        self.n, self.m = disc.n, problem.model.n_control
        self.free = problem.final.free
        self.fixed_end = None if self.free else float(problem.final.value)
        self._value, self._value_and_jacrev = _nlp_functions(disc, self.free)

    def split(self, z):
        n, m = self.n, self.m
        U = z[: n * m].reshape(n, m)
        end = z[n * m] if self.free else self.fixed_end
        return U, end

    def _end_arg(self):
        return np.asarray(0.0 if self.free else self.fixed_end, float)

    def end(self, z) -> float:
        return float(z[-1]) if self.free else float(self.problem.final.value)

    def value(self, z, n_act):
        return np.asarray(self._value(self.disc.params, np.asarray(z, float), self._end_arg(), np.int32(n_act)))

    def value_and_jac(self, z, n_act):
        """Outputs and their Jacobian by per-segment transition matrices (the fast path); the
        outputs' gradients with respect to every node state are kept in ``node_adjoints``."""
        U, end = self.split(np.asarray(z, float))
        v, jac_U, jac_end, Ls = self.disc.outputs_and_jacobian(U, end, n_act)
        self.node_adjoints = Ls
        return v, (np.concatenate([jac_U, jac_end[:, None]], axis=1) if self.free else jac_U)

    def memoised_value_and_jac(self, n_act):
        """``z -> value_and_jac(z, n_act)`` remembering its last point: a SciPy optimiser asks for
        the value and the Jacobian at the same z in two calls (the SLSQP baselines)."""
        last = {}

        def both(z):
            key = z.tobytes()
            if key not in last:
                last.clear()
                last[key] = self.value_and_jac(z, n_act)
            return last[key]

        return both

    def value_and_jacrev(self, z, n_act):
        """The same by reverse-mode AD through the whole flight (the reference in tests)."""
        v, j = self._value_and_jacrev(self.disc.params, np.asarray(z, float), self._end_arg(), np.int32(n_act))
        return np.asarray(v), np.asarray(j)

    def regrid(self, z, n_old, n_new, *per_variable):
        """Move controls (and per-variable arrays such as the box) from n_old to n_new segments."""
        end = self.end(z)
        old = np.asarray(self.disc.nodes(end, n_old))[: n_old + 1]
        new = np.asarray(self.disc.nodes(end, n_new))
        n, m = self.n, self.m
        out = []
        for arr in (z, *per_variable):
            a = np.array(arr, float)
            block = regrid(old, a[: n * m].reshape(n, m)[:n_old], new).ravel()
            a[: n * m] = block
            out.append(a)
        return out


@functools.lru_cache(maxsize=32)
def _nlp_cached(compiled_id, n, m, free, key):
    obj, res = _NLP_SOURCES.pop(compiled_id)

    def split(z, fixed_end):
        U = z[: n * m].reshape(n, m)
        return U, (z[n * m] if free else fixed_end)

    def outputs(params, z, fixed_end, n_act):
        U, end = split(z, fixed_end)
        return jnp.concatenate([jnp.reshape(obj(params, U, end, n_act), (1,)), res(params, U, end, n_act)])

    def value_and_jacrev(params, z, fixed_end, n_act):
        return outputs(params, z, fixed_end, n_act), jax.jacrev(outputs, argnums=1)(params, z, fixed_end, n_act)

    nlp_key = (key, free)
    return cached_jit(outputs, "nlp_outputs", nlp_key), jax.jit(value_and_jacrev)


_NLP_SOURCES: dict = {}


def _nlp_functions(disc: Discretisation, free: bool):
    """The NLP's jitted functions, one set per compiled discretisation (shared across problems)."""
    obj, res = disc.functions()
    key = id(disc._compiled)
    _NLP_SOURCES[key] = (obj, res)
    out = _nlp_cached(key, disc.n, disc.model.n_control, free, disc.key)
    _NLP_SOURCES.pop(key, None)
    return out


class _LPSolver:
    """The elastic LP in one HiGHS instance (``highspy``) for the whole run: the structure is the
    same at every iteration (the variations, then ``s+`` and ``s-``; a row per residual), so each
    solve passes the new numbers to the same instance, without SciPy's per-call checks and
    conversions (``scipy.optimize.linprog`` solves the same LP with the same HiGHS: the iterates
    are identical). Not warm-started from the previous basis: the LPs are degenerate (many
    optimal vertices), a warm start picks other vertices and the iteration path changes (measured
    in ``docs/mlm.md``: the sail 59 iterations instead of 49, for 0.9 ms less per LP)."""

    _STATUS = {"kOptimal": "optimal", "kInfeasible": "infeasible", "kUnbounded": "unbounded",
               "kUnboundedOrInfeasible": "unbounded", "kIterationLimit": "iteration_limit"}

    def __init__(self):
        import highspy

        self._hs = highspy
        # the core class, as SciPy uses it: highspy.Highs() prints HiGHS's banner before any option is set
        self.h = getattr(highspy._core, "_Highs", highspy.Highs)()
        self.h.setOptionValue("output_flag", False)

    def solve(self, c, A_eq, b_eq, lower, upper):
        """``min c.x`` s.t. ``A_eq x = b_eq``, ``lower <= x <= upper``: ``(x, status word, row duals)``."""
        hs = self._hs
        ng, nx = A_eq.shape
        lp = hs.HighsLp()
        lp.num_col_, lp.num_row_ = nx, ng
        lp.col_cost_ = np.asarray(c, float)
        lp.col_lower_ = np.asarray(lower, float)
        lp.col_upper_ = np.asarray(upper, float)
        lp.row_lower_ = lp.row_upper_ = np.asarray(b_eq, float)
        lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = nx, ng
        lp.a_matrix_.start_ = np.arange(0, ng * nx + 1, ng, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(ng, dtype=np.int32), nx)
        lp.a_matrix_.value_ = np.asarray(A_eq, float).T.ravel()
        self.h.passModel(lp)
        self.h.run()
        status = self.h.getModelStatus()
        if status.name not in self._STATUS:
            # the elastic LP is always feasible and bounded: anything else is HiGHS's numerics.
            # Measured: GEO 1.5 N in mee, the guidance MLM's 91st LP (entries 1e-23 beside 1)
            # ends "unknown" with presolve and optimal without it (or by IPM); solve it again without
            self.h.setOptionValue("presolve", "off")
            self.h.clearSolver()
            self.h.run()
            status = self.h.getModelStatus()
            self.h.setOptionValue("presolve", "choose")
        word = self._STATUS.get(status.name, "numerical_difficulty")
        if word != "optimal":
            return None, word, None
        solution = self.h.getSolution()
        return np.asarray(solution.col_value), word, np.asarray(solution.row_dual)


def _lp_step(cJ, A, g, lo, hi, penalty, solver: _LPSolver | None = None):
    """The elastic LP; returns (d, s, status word, equality duals). ``solver``: the run's HiGHS
    instance (warm starts); without one, a fresh instance."""
    nz, ng = len(cJ), len(g)
    c = np.concatenate([cJ, penalty * np.ones(2 * ng)])
    A_eq = np.hstack([A, -np.eye(ng), np.eye(ng)])
    lower = np.concatenate([lo, np.zeros(2 * ng)])
    upper = np.concatenate([hi, np.full(2 * ng, np.inf)])
    x, status, duals = (solver or _LPSolver()).solve(c, A_eq, -g, lower, upper)
    if x is None:
        return None, None, status, None
    d = np.clip(x[:nz], lo, hi)  # re-check the backend's answer against the box
    return d, x[nz:], status, duals


@with_single_thread_blas
def solve_mlm(problem: Problem, *, init: Solution | None = None, progress=print, **overrides) -> Solution:
    """Solve ``problem`` by the modified linearization method; always returns a Solution. (Its dense
    algebra is small: BLAS runs on one thread meanwhile, `lowthrust._blas`.)"""
    t_start = time.perf_counter()
    opts = problem.options("mlm", overrides)
    say = progress or (lambda *_: None)
    unit = _objective_unit(problem)
    if init is None and opts.warm_start:
        first = Path(problem.path).parent / opts.warm_start
        say(f"stage 1 (the file's warm_start): this problem on the grid and integrator of {first}")
        init = solve_mlm(first_stage(problem, load_problem(first)), progress=progress)
        say(f"stage 1: {init.status}, objective {init.objective['value']:.10g}, end {init.independent['end']:.6g}, "
            f"{init.iterations} iterations, {init.wall_time:.1f} s")
        if not init.converged:
            say(f"stage 1 did not converge ({init.status}); continuing from what it has")
        say(f"stage 2: {problem.name}")

    stretch = 1.0 if init is None else warm_start_stretch(problem, init)
    if init is not None and problem.final.free:
        end0 = warm_start_end(problem, init, stretch)
        if stretch != 1.0:
            say(f"starting from the given solution's end {init.independent['end']:.6g} scaled by the file's end "
                f"rule ({stretch:.4g} of its range): end = {end0:.6g}")
    else:
        end0 = end_guess(problem)
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end0))
    n_act = disc.flown(end0)
    nodes0 = np.asarray(disc.nodes(end0, n_act))
    U0 = initial_controls(problem, disc.n) if init is None else \
        controls_from_solution(problem, init, nodes0, stretch)
    U0 = np.clip(U0, problem.control_lower, problem.control_upper)
    nlp = _Problem(problem, disc)
    n, m, free = nlp.n, nlp.m, nlp.free
    z = np.concatenate([U0.ravel(), [end0] if free else []])

    lower = np.concatenate([np.tile(problem.control_lower, n), [problem.final.lower] if free else []])
    upper = np.concatenate([np.tile(problem.control_upper, n),
                            [min(problem.final.upper, disc.max_end)] if free else []])
    box0 = np.concatenate([np.full(n * m, opts.box), [opts.box_free * (end0 - problem.s0)] if free else []])
    box = box0.copy()

    reach = flyable_until(disc, U0, end0, n_act)
    if reach is not None and free and reach > problem.s0:
        # the guess escapes before the end (a zero-angle MEE guess raises the energy until the orbit
        # opens): start from the longest end it does fly to, with a margin of a tenth of the range
        end1 = problem.s0 + 0.9 * (reach - problem.s0)
        say(f"the initial guess does not fly to {end0:.6g} (non-finite after {reach:.6g}); starting from "
            f"end = {end1:.6g} instead")
        n_new = disc.flown(end1)
        z[-1] = end1
        z, box0 = nlp.regrid(z, n_act, n_new, box0)
        box0[-1] = opts.box_free * (end1 - problem.s0)
        box, n_act = box0.copy(), n_new
        reach = flyable_until(disc, nlp.split(z)[0], end1, n_act)
    if reach is not None:
        raise NotFlyable(f"{problem.path}: the initial guess does not fly: the state becomes non-finite after "
                         f"{problem.model.independent} = {reach:.6g}; give another control guess"
                         + ("" if free else " or a shorter final value"))
    t_compile = time.perf_counter()
    vals, jac = nlp.value_and_jac(z, n_act)
    t_compile = time.perf_counter() - t_compile
    scale = problem.objective.scale(problem)
    sJ = scale if scale else (abs(vals[0]) if abs(vals[0]) > 0 else 1.0)
    M = opts.penalty

    def merit(v):
        return v[0] / sJ + M * np.sum(np.abs(v[1:]))

    history, prev_d, restarts = [], np.zeros_like(z), 0
    early = {"attempts": [], "at_bound": None, "stable": 0, "next": 0}
    stall = {"worst": [], "raised": []}  # the worst residual after each accepted step; the penalty rises
    newton = {}  # the Newton phase's record (early, or after the LP iteration)
    lp = _LPSolver()
    names = target_names(problem)
    status, message, it = "max_iterations", "", 0
    pred_obj = np.inf
    times = {"flight_and_sensitivities": t_compile, "lp": 0.0, "trial_flights": 0.0}
    say(f"MLM: {n} segments x {m} controls{' + free end' if free else ''}; "
        f"J0 = {vals[0]:.10g}, worst residual {np.max(np.abs(vals[1:])):.2e} (first flight and "
        f"gradients, compile included: {t_compile:.1f} s)")
    for it in range(1, opts.max_iterations + 1):
        t_it = time.perf_counter()
        g = vals[1:]
        worst = float(np.max(np.abs(g)))
        lo, hi = _step_bounds(z, box, lower, upper, n_act, n, m)
        t0 = time.perf_counter()
        d, s, lp_status, _ = _lp_step(jac[0] / sJ, jac[1:], g, lo, hi, M, lp)
        if d is not None and np.sum(s) > 1e-12 * max(1.0, np.sum(np.abs(g))):
            # steering (Byrd, Nocedal & Waltz): the penalty must be large enough that the LP reduces the
            # linearised violation by a fair share of what the box allows at best
            _, s_best, _, _ = _lp_step(np.zeros_like(jac[0]), jac[1:], g, lo, hi, 1.0, lp)
            best = np.sum(s_best) if s_best is not None else np.sum(s)
            while (np.sum(np.abs(g)) - np.sum(s) < 0.1 * (np.sum(np.abs(g)) - best)
                   and M < opts.penalty * 1e6):
                M *= 10.0
                stall["worst"].clear()  # a new penalty: the stall rule's window starts again
                d, s, lp_status, _ = _lp_step(jac[0] / sJ, jac[1:], g, lo, hi, M, lp)
                if d is None:
                    break
        times["lp"] += time.perf_counter() - t0
        if d is None:
            status, message = "lp_failed", f"HiGHS returned {lp_status}; try a larger box or another guess"
            break
        pred_obj = float(jac[0] @ d / sJ)
        pred = -pred_obj + M * (np.sum(np.abs(g)) - np.sum(s))
        if (abs(pred_obj) < opts.epsilon and worst <= opts.constraint_tolerance) or np.all(
                box <= opts.box_min_factor * box0):
            # the paper's test passes also when the box has merely shrunk: the same LP with the
            # initial box measures stationarity; if it still predicts progress, reset the box
            stationarity = _stationarity(jac, vals, sJ, z, box0, lower, upper, M, n_act, n, m, lp)
            if stationarity > opts.stationarity_tolerance and restarts < opts.max_restarts:
                restarts += 1
                say(f"it {it:4d}  box reset {restarts}: predicted change {abs(pred_obj):.1e} < epsilon but with "
                    f"the initial box the LP predicts {stationarity:.1e}")
                box = box0.copy()
                prev_d = np.zeros_like(z)
                continue
            if stationarity > opts.stationarity_tolerance:
                status = "not_stationary"
                message = (f"after {restarts} box resets the LP with the initial box still predicts an objective "
                           f"change of {stationarity:.1e} > {opts.stationarity_tolerance:g}: a kink or a poor "
                           f"local region; try another initial guess (--init) or a smaller control step first")
                break
            if abs(pred_obj) >= opts.epsilon or worst > opts.constraint_tolerance:
                status = "box_collapsed"
                message = (f"the box collapsed below {opts.box_min_factor:g} of its initial size with worst "
                           f"residual {worst:.1e}; try another initial guess (--init), another penalty or box")
                break
            status = "converged"
            message = (f"predicted objective change {abs(pred_obj):.1e} < epsilon {opts.epsilon:g} and worst "
                       f"residual {worst:.1e} <= {opts.constraint_tolerance:g}")
            history.append(_row(it, vals, worst, box, box0, True, lp_status, pred_obj, 1.0, t_it))
            break
        t0 = time.perf_counter()
        z_try = z + d
        v_try = nlp.value(z_try, n_act)
        times["trial_flights"] += time.perf_counter() - t0
        ratio = (merit(vals) - merit(v_try)) / pred if (np.all(np.isfinite(v_try)) and pred > 0) else -np.inf
        if not ratio > opts.accept_ratio and np.all(np.isfinite(v_try)) and pred > 0:
            # second-order correction (Fletcher): the step is often good but for the curvature of the
            # constraints; a minimum-norm correction with the current Jacobian removes it
            A = jac[1:]
            corr = -A.T @ np.linalg.lstsq(A @ A.T, v_try[1:], rcond=None)[0]
            z_soc = np.clip(z_try + corr, lower, upper)
            v_soc = nlp.value(z_soc, n_act)
            r_soc = (merit(vals) - merit(v_soc)) / pred if np.all(np.isfinite(v_soc)) else -np.inf
            if r_soc > ratio:
                z_try, v_try, ratio = z_soc, v_soc, r_soc
                d = z_try - z
        accepted = ratio > opts.accept_ratio
        if accepted:
            z = z_try
            n_new = disc.flown(nlp.end(z))
            if n_new != n_act:  # the end moved by half a step: regrid to keep the file's step
                z, box, prev_d, box0 = nlp.regrid(z, n_act, n_new, box, d, box0)
                d = prev_d
                n_act = n_new
            t0 = time.perf_counter()
            vals, jac = nlp.value_and_jac(z, n_act)
            times["flight_and_sensitivities"] += time.perf_counter() - t0
            flip = np.sign(d) * np.sign(prev_d) < 0
            at_edge = (np.abs(d) >= 0.999 * box) & ~flip
            box = np.where(flip, box * opts.shrink_on_sign_change, box)
            grown = np.minimum(box * opts.grow_at_edge, opts.box_max_factor * box0)
            box = np.where(at_edge & (ratio > opts.grow_ratio), grown, box)
            prev_d = d
            if not (np.all(np.isfinite(vals)) and np.all(np.isfinite(jac))):
                status, message = "nonfinite", "sensitivities became non-finite at an accepted point"
                break
        else:
            box = box * opts.shrink_on_reject
        if accepted and opts.stall_iterations:
            M = _unstall(stall, float(np.max(np.abs(vals[1:]))), M, opts, it, say)
        if accepted and _early_newton_due(early, it, z, vals, lower, upper, n_act, m, free, opts):
            t0 = time.perf_counter()
            found = _early_newton(nlp, z, vals, jac, sJ, lower, upper, n_act, opts, M, box0, lp, merit)
            dt = time.perf_counter() - t0
            times["newton_early"] = times.get("newton_early", 0.0) + dt
            early["attempts"].append({"iteration": it, "kept": found is not None, "seconds": dt})
            say(f"it {it:4d}  early Newton phase: {'a KKT point, kept' if found else 'not kept'} ({dt:.2f} s)")
            if found is not None:
                z, vals, jac, newton = found
                status = "converged"
                message = (f"the Newton phase at LP iteration {it} reached a KKT point of the grid's problem "
                           f"(residual {newton['kkt_after']:.1e}; the LP with the initial box predicts "
                           f"{newton['stationarity']:.1e})")
                pred_obj = newton["stationarity"]
                history.append(_row(it, vals, float(np.max(np.abs(vals[1:]))), box, box0, True, lp_status,
                                    pred_obj, 1.0, t_it))
                break
        history.append(_row(it, vals, float(np.max(np.abs(vals[1:]))), box, box0, accepted, lp_status, pred_obj,
                            ratio, t_it))
        history[-1]["penalty"] = M
        h = history[-1]
        if free:
            h["end"] = nlp.end(z)
        worst_name = names[int(np.argmax(np.abs(vals[1:])))]
        end_text = f"  end = {h['end']:.6g}" if free else ""
        say(ProgressEvent(f"it {it:4d}  J = {vals[0]:.10g}  worst = {h['worst_constraint']:.2e} ({worst_name})"
                          f"{end_text}  box = {h['box']:.2e}  "
                          f"{'accepted' if accepted else 'rejected'} (ratio {ratio:.2f})  LP {lp_status}  M = {M:g}  "
                          f"{h['seconds']:.2f} s", stage="mlm", iteration=it, budget=opts.max_iterations,
                          objective=float(vals[0]), unit=unit, residual=float(h["worst_constraint"])))
    else:
        message = f"{opts.max_iterations} iterations without meeting the stopping criteria; raise max_iterations"

    # The paper's test (predicted change < epsilon) also passes when the box has merely shrunk;
    # the same LP with the initial box measures stationarity independently of the box.
    stationarity = _stationarity(jac, vals, sJ, z, box0, lower, upper, M, n_act, n, m, lp)
    polish = {}
    stationary = abs(pred_obj) < opts.epsilon and stationarity <= opts.stationarity_tolerance
    near = status == "converged" or (status in ("box_collapsed", "max_iterations") and stationary)
    # (a Newton record here: the early phase ended the LP iteration at a KKT point, nothing left to do)
    if (not newton and (near or status == "not_stationary") and opts.newton_steps
            and n_act * m <= opts.newton_max_variables):
        t0 = time.perf_counter()
        before = z, vals, jac
        z, vals, jac, newton = _newton(nlp, z, vals, jac, sJ, lower, upper, n_act, opts, M)
        times["newton"] = time.perf_counter() - t0
        if newton["steps"]:
            say(f"Newton phase: {len(newton['steps'])} steps, J = {vals[0]:.12g} (LP iteration "
                f"{newton['objective_before']:.12g}), KKT residual {newton['kkt_before']:.1e} -> "
                f"{newton['kkt_after']:.1e}, {times['newton']:.2f} s")
        if newton["steps"] and _newton_lost(before[1], vals, newton, opts):
            # a Newton phase that ends at no KKT point, above the LP's objective or outside its
            # feasibility, is not kept (circularisation at 50 N, fuel in 5.35 h, 1068 variables:
            # 20.3621 kg feasible -> 20.4804 kg at residual 2.7e-6, KKT 2.3e-5): the LP's point stands
            z, vals, jac = before
            nlp.value_and_jac(z, n_act)  # the node adjoints of the point kept
            newton = {**newton, "kept": False}
            say("Newton phase: not kept (no KKT point reached, and the objective or the residuals worse than the "
                "LP iteration's); the LP iteration's point stands")
        stationarity = _stationarity(jac, vals, sJ, z, box0, lower, upper, M, n_act, n, m, lp)
        if status == "not_stationary" and newton["kkt_after"] <= max(opts.constraint_tolerance, 1e-12):
            # the LP iteration stalled, but Newton's method reached a KKT point of the grid's problem
            message = (f"the LP iteration stopped not stationary after {restarts} box resets; the Newton phase "
                       f"reached a KKT point (residual {newton['kkt_after']:.1e}; with the initial box the LP now "
                       f"predicts {stationarity:.1e})")
            status, near = "converged", True
    if near:
        z, vals, polish = _polish(nlp, z, vals, lower, upper, opts, n_act)
        worst = float(np.max(np.abs(vals[1:])))
        if worst <= opts.constraint_tolerance and status != "converged":
            message = (f"stationary: the LP's predicted objective change {abs(pred_obj):.1e} < epsilon "
                       f"{opts.epsilon:g} ({status.replace('_', ' ')}); Gauss-Newton steps brought the worst residual "
                       f"to {worst:.1e} <= {opts.constraint_tolerance:g}")
            status = "converged"
        elif worst > opts.constraint_tolerance:
            status = "not_feasible" if status == "converged" else status
            message += f"; after polishing the worst residual is {worst:.1e}"
    elif status == "box_collapsed":
        message += (f"; not stationary: with the initial box the LP still predicts a change of {stationarity:.1e}")
    if polish.get("steps"):  # the polish moved z: the last Jacobian (and node adjoints) is stale
        _, jac = nlp.value_and_jac(z, n_act)
    out_of_reach = _out_of_reach(jac, vals, z, box0, lower, upper, n_act, n, m, opts, lp)
    if out_of_reach:
        message += f"; {out_of_reach}"
    costates = costate_estimate(problem, disc, np.asarray(nlp.node_adjoints), nlp.end(z), n_act, jac, z, lower, upper)
    return _finish(problem, disc, nlp, z, n_act, status, message, it, history, t_start, opts,
                   {"costate_estimate": costates, **({"out_of_reach": out_of_reach} if out_of_reach else {}),
                    "timing": {**times, "first_flight_with_compile": t_compile}, "polish": polish,
                    "newton": newton, "newton_early": early["attempts"], "penalty_raised": stall["raised"],
                    "stopping": {"predicted_objective_change": abs(pred_obj),
                                 "stationarity_initial_box": stationarity, "box_resets": restarts,
                                 "epsilon": opts.epsilon,
                                 "constraint_tolerance": opts.constraint_tolerance}})


def _unstall(stall, worst, M, opts, it, say):
    """The penalty after an accepted step: tenfold when the worst residual, still above 1e-4, has not
    fallen by 1 % over the last ``stall_iterations`` accepted steps. The steering rule raises the
    penalty only when the LP's own linearised violation falls short of what the box allows; where
    the linearisation is poor that never happens, and the iteration trades the objective against a
    residual that stays put (the 2-revolution Earth -> Venus minimum fuel: 500 iterations at worst
    residual 3.4e-2 with M = 10, 694.55 kg, before its box collapsed; with the rule its residuals
    are below 1e-8 at iteration 320). Why not below 1e-4: a plateau near the tolerance is the LP working on the
    objective (the reproduced GEO and Earth -> Mars runs have plateaus of 25 accepted iterations at
    7e-8 - 3e-6, and their results must not move)."""
    w = stall["worst"]
    w.append(worst)
    window = opts.stall_iterations
    if (len(w) > window and worst > max(1e-4, opts.constraint_tolerance) and worst > 0.99 * w[-1 - window]
            and M < opts.penalty * 1e6):
        M *= 10.0
        w.clear()
        stall["raised"].append({"iteration": it, "penalty": M, "worst": worst})
        say(f"it {it:4d}  feasibility stall: worst residual {worst:.2e} has not fallen 1 % in {window} accepted "
            f"iterations; penalty raised to {M:g}")
    return M


def _at_bound(z, lower, upper):
    width = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    return (z - lower <= 1e-12 * width) | (upper - z <= 1e-12 * width)


def _early_newton_due(early, it, z, vals, lower, upper, n_act, m, free, opts) -> bool:
    """Whether to try the Newton phase now: the LP iteration approaches an interior optimum only
    linearly (power T = 1.741: 25 iterations, the last 15 each halving the predicted change), while
    Newton's method on the KKT conditions converges in 2 - 4 steps from there. So: no control at a
    bound for 3 accepted iterations (an interior point; where controls sit on bounds the LP finds
    them at its vertices), residuals below 1e-6, at most ``newton_early`` attempts, 5 iterations
    apart, and a fixed end only (on the free-end solar sail an attempt at iteration 36 was not kept
    and cost 0.9 s, more than the LP iterations left; not examined further)."""
    if free or not opts.newton_early or not opts.newton_steps or n_act * m > opts.newton_max_variables:
        return False
    bound = _at_bound(z, lower, upper)
    same = early["at_bound"] is not None and np.array_equal(bound, early["at_bound"])
    early["stable"] = early["stable"] + 1 if same else 0
    early["at_bound"] = bound
    due = (len(early["attempts"]) < opts.newton_early and it >= early["next"] and early["stable"] >= 3
           and not bound[: n_act * m].any() and float(np.max(np.abs(vals[1:]))) <= 1e-6)
    if due:
        early["next"] = it + 5
    return due


def _early_newton(nlp, z, vals, jac, sJ, lower, upper, n_act, opts, M, box0, lp, merit):
    """The Newton phase from an LP iterate; its point is kept only if it is a KKT point (residual at
    most the constraint tolerance) no worse in the merit, where the LP with the initial box predicts
    no change (below 1e-9: at a KKT point with the wrong active set, a saddle or a worse local
    point, it predicts a descent; the solar sail's attempt at iteration 26 found J = 6.97676 with a
    predicted 2.4e-4, where the LP goes on to 6.97556). Else None, and the LP iteration goes on from
    the point it had (its node adjoints restored)."""
    n, m = nlp.n, nlp.m
    z_n, vals_n, jac_n, out = _newton(nlp, z, vals, jac, sJ, lower, upper, n_act, opts, M)
    if out["kkt_after"] <= max(opts.constraint_tolerance, 1e-12) and merit(vals_n) <= merit(vals) + 1e-12:
        out["stationarity"] = _stationarity(jac_n, vals_n, sJ, z_n, box0, lower, upper, M, n_act, n, m, lp)
        if out["stationarity"] <= 1e-9:
            return z_n, vals_n, jac_n, out
    nlp.value_and_jac(z, n_act)
    return None


def _step_bounds(z, box, lower, upper, n_act, n, m):
    """The LP step's bounds ``(lo, hi)``: the trust box ``box`` inside the variables' bounds, and
    zero for the controls of the idle segments (zero-length segments beyond the end do not vary)."""
    lo = np.maximum(-box, lower - z)
    hi = np.minimum(box, upper - z)
    idle = np.repeat(np.arange(n) >= n_act, m)
    lo[: n * m][idle] = 0.0
    hi[: n * m][idle] = 0.0
    return lo, hi


def _stationarity(jac, vals, sJ, z, box0, lower, upper, M, n_act, n, m, lp=None) -> float:
    """|predicted objective change| of the LP solved with the initial box: zero at a KKT point."""
    lo, hi = _step_bounds(z, box0, lower, upper, n_act, n, m)
    d0, _, _, _ = _lp_step(jac[0] / sJ, jac[1:], vals[1:], lo, hi, M, lp)
    return float(abs(jac[0] @ d0 / sJ)) if d0 is not None else np.inf


def _kkt(jac, vals, sJ, F, scale=None):
    """Least-squares multipliers ``nu`` of the terminal conditions on the variables ``F`` and the
    KKT residual ``max(|(dJ/sJ + A^T nu) scale|_inf on F, |g|_inf)``; ``scale`` (`adjoint.variable_scale`)
    the variables' sizes, so that each row is the derivative per relative change of its variable."""
    gJ, A = jac[0] / sJ, jac[1:]
    w = np.ones(len(gJ)) if scale is None else np.asarray(scale, float)
    nu = np.linalg.lstsq((A[:, F] * w[F]).T, -gJ[F] * w[F], rcond=None)[0]
    rows = (gJ[F] + A[:, F].T @ nu) * w[F]
    return nu, float(max(np.max(np.abs(rows), initial=0.0), np.max(np.abs(vals[1:]))))


def _newton_lost(vals_before, vals, newton, opts) -> bool:
    """Whether the Newton phase's end is worse than its start: no KKT point (residual above the
    constraint tolerance), and a higher objective (beyond 1e-9 relative) or larger residuals."""
    if newton["kkt_after"] <= max(opts.constraint_tolerance, 1e-12):
        return False
    worst_before = float(np.max(np.abs(vals_before[1:]))) if len(vals_before) > 1 else 0.0
    worst = float(np.max(np.abs(vals[1:]))) if len(vals) > 1 else 0.0
    higher = vals[0] > vals_before[0] + 1e-9 * max(abs(vals_before[0]), 1e-300)
    return bool(higher or worst > max(opts.constraint_tolerance, worst_before))


def _newton(nlp: _Problem, z, vals, jac, sJ, lower, upper, n_act, opts, M):
    r"""The final phase: Newton steps on the KKT conditions of the grid's own problem.

    The LP iteration stops when its predicted change falls below ``epsilon``; its vertex steps in a
    shrinking box approach an interior optimum only linearly, so that stop lies above the grid's
    optimum (power T = 9.138: 4.4e-5 relative). On the variables ``F`` that are not at a bound (the
    LP found that active set; zero-length segments beyond the end are not variables), each step
    solves

        [ H_FF  A_F^T ] [ d   ]     [ dJ_F / sJ ]
        [ A_F     0   ] [ nu+ ] = - [ g         ]

    with ``H`` the Hessian of the Lagrangian ``J / sJ + nu . g`` of the flown map
    (`Discretisation.lagrangian_hessian`) and ``nu`` the multipliers of the previous step (least
    squares at the first). A variable that a step would take past its bound is put on the bound and
    the step solved again without it. A step is kept when the KKT residual (`_kkt`) falls, or the
    l1 merit ``J / sJ + M |g|_1`` falls with the residuals no worse than the tolerance, halved
    up to three times otherwise; the phase stops when a step changes nothing. Nearly quadratic
    convergence (the Hessian's forward differences err by ~1e-6): 3 - 5 steps take the KKT residual
    from the LP's 1e-3 - 2e-5 to rounding on the three planar problems.
    """
    n, m, free = nlp.n, nlp.m, nlp.free
    idle = np.zeros(len(z), bool)
    idle[: n * m] = np.repeat(np.arange(n) >= n_act, m)
    fixed = idle | _at_bound(z, lower, upper)
    scale = variable_scale(nlp.problem, len(z), z[-1], n_act)
    nu, kkt0 = _kkt(jac, vals, sJ, ~fixed, scale)
    out = {"objective_before": float(vals[0]), "kkt_before": kkt0, "steps": []}
    kkt = kkt0

    def merit(v):
        return v[0] / sJ + M * np.sum(np.abs(v[1:]))

    H, kkt_at_H = None, np.inf
    for _ in range(opts.newton_steps):
        if H is None or (kkt > 1e-2 * kkt_at_H and kkt > 1e-11):
            # a new Hessian unless the last step with this one cut the residual a hundredfold or the
            # residual is down to rounding (near the solution the Hessian hardly changes: the step is
            # then one flight and one solve; power T = 9.138 took a third Hessian at 3e-13)
            U, end = nlp.split(z)
            w = np.concatenate([[1.0 / sJ], nu])
            H = nlp.disc.lagrangian_hessian(np.asarray(U), end, n_act, w, nlp.node_adjoints)
            if not free:
                H = H[:-1, :-1]
            out["hessians"] = out.get("hessians", 0) + 1
        kkt_at_H = kkt
        gJ, A = jac[0] / sJ, jac[1:]
        for _clip in range(5):
            F = ~fixed
            nf, ng = int(F.sum()), A.shape[0]
            K = np.block([[H[np.ix_(F, F)], A[:, F].T], [A[:, F], np.zeros((ng, ng))]])
            rhs = -np.concatenate([gJ[F], vals[1:]])
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
            d = np.zeros_like(z)
            d[F] = sol[:nf]
            out_of_box = F & ((z + d < lower) | (z + d > upper))
            if not out_of_box.any():
                break
            fixed = fixed | out_of_box  # on the bound: no longer a variable of the step
        nu_new = sol[nf:]
        accepted = False
        for alpha in (1.0, 0.5, 0.25, 0.125):
            z_try = np.clip(z + alpha * d, lower, upper)
            if free and nlp.disc.flown(z_try[-1]) != n_act:
                break  # the end would move by half a step: the grid (and the problem) would change
            v_try, j_try = nlp.value_and_jac(z_try, n_act)
            if not (np.all(np.isfinite(v_try)) and np.all(np.isfinite(j_try))):
                continue
            nu_try, kkt_try = _kkt(j_try, v_try, sJ, ~fixed, scale)
            worst = float(np.max(np.abs(v_try[1:])))
            if kkt_try < kkt or (merit(v_try) < merit(vals)
                                 and worst <= max(opts.constraint_tolerance, float(np.max(np.abs(vals[1:]))))):
                accepted = True
                break
        if not accepted:
            nlp.value_and_jac(z, n_act)  # the node adjoints of the point kept
            break
        out["steps"].append({"objective": float(v_try[0]), "kkt": kkt_try, "step": float(np.max(np.abs(z_try - z))),
                             "alpha": alpha, "worst_constraint": float(np.max(np.abs(v_try[1:])))})
        moved = float(np.max(np.abs(z_try - z)))
        z, vals, jac, kkt = z_try, v_try, j_try, kkt_try
        nu = nu_new if alpha == 1.0 else nu_try
        if moved <= 1e-13 * max(1.0, float(np.max(np.abs(z)))) or kkt <= 1e-14:
            break
    out["kkt_after"] = kkt
    out["objective_after"] = float(vals[0])
    out["variables"] = int((~fixed).sum())
    return z, vals, jac, out


def _polish(nlp: _Problem, z, vals, lower, upper, opts, n_act):
    """Gauss–Newton minimum-norm corrections of the terminal residuals, bounds kept."""
    steps = []
    for _ in range(opts.polish_steps):
        g = vals[1:]
        if np.max(np.abs(g)) <= 0.01 * opts.constraint_tolerance:
            break
        _, jac = nlp.value_and_jac(z, n_act)
        A = jac[1:]
        d = -A.T @ np.linalg.solve(A @ A.T, g)
        z_try = np.clip(z + d, lower, upper)
        v_try = nlp.value(z_try, n_act)
        if not np.all(np.isfinite(v_try)) or np.max(np.abs(v_try[1:])) >= np.max(np.abs(g)):
            break
        steps.append({"worst_before": float(np.max(np.abs(g))), "worst_after": float(np.max(np.abs(v_try[1:]))),
                      "objective_change": float(v_try[0] - vals[0])})
        z, vals = z_try, v_try
    return z, vals, {"steps": steps}


def _row(it, vals, worst, box, box0, accepted, lp_status, pred, ratio, t_it):
    return {"iteration": it, "objective": float(vals[0]), "worst_constraint": worst,
            "box": float(np.max(box / box0)), "accepted": bool(accepted), "lp_status": lp_status,
            "predicted_change": float(pred), "ratio": float(ratio) if np.isfinite(ratio) else None,
            "seconds": time.perf_counter() - t_it}


#: an answer that misses its target where the linearised conditions cannot remove more than this
#: share of the miss within the initial box is a stationary point of the miss (`_out_of_reach`).
#: Measured: 0.8 % and 0.7 % on two transfers out of reach (below), 100 % on a reachable one
#: stopped after 3 iterations
STATIONARY_MISS = 0.05


def _out_of_reach(jac, vals, z, box0, lower, upper, n_act, n, m, opts, lp=None) -> str:
    """A line saying that the flight is at a stationary point of its miss, or "" (the target met,
    or the miss still reducible). The LP of the MLM's step without its objective, ``min |g + A d|_1``
    in the initial box: convex, so where it removes (almost) nothing, no change of the controls
    brings the flight nearer the target to first order, however large. Measured: Earth -> Mars
    leaving 2035-08-01 in 600 d converges at 0.4 N (280.6 kg) and 0.33 N (367.0 kg, 13.45 km/s);
    at 0.28 N and 0.25 N the MLM ends with the thrust full throughout, 8e-2 from Mars on both grids
    (at 0.25 N the LP removes 0.8 % of the miss); the 50 N circularisation in 3 h, under its minimum
    time: 0.7 %."""
    g = np.asarray(vals[1:], float)
    miss = float(np.sum(np.abs(g)))
    if not len(g) or float(np.max(np.abs(g))) <= opts.constraint_tolerance:
        return ""
    lo, hi = _step_bounds(z, box0, lower, upper, n_act, n, m)
    d, slack, _, _ = _lp_step(np.zeros(len(z)), jac[1:], g, lo, hi, 1.0, lp)
    if d is None:
        return ""
    share = 1.0 - float(np.sum(slack)) / miss
    if share > STATIONARY_MISS:
        return ""
    return (f"the miss is stationary (within the initial box the linearised conditions remove {share:.1e} of it): "
            "no nearby control brings the flight closer to the target; it is probably out of reach with this thrust "
            "in this time (more thrust, another time of flight or date), or a start in another basin (--init)")


def _finish(problem, disc, nlp, z, n_act, status, message, iterations, history, t_start, opts, extra):
    U, end = nlp.split(np.asarray(z, float))
    end = float(end)
    names = target_names(problem)
    sol = solution_from_flight(problem, disc, np.asarray(U), end, status, method="mlm", message=message,
                               iterations=iterations, wall_time=time.perf_counter() - t_start, history=history,
                               n_act=n_act,
                               extra={**extra, "residual_names": names, "options": dict(opts)})
    return sol
