"""Speed of the MLM on paper 001's cases, against SciPy's SLSQP on the same discretised problem.

For each case: wall time of a first solve (compile included) and of a second solve in the same
process (compiled functions reused), iterations, and the time per iteration split into flight +
sensitivities, LP, trial flights and the rest; then ``scipy.optimize.minimize(method="SLSQP")``
from the same initial guess with the same exact (JAX) gradients of the same discrete map, and the
ratio of the two wall times. For a free end SLSQP keeps the initial segment count (the grid scales
with the end), while the MLM regrids to keep the file's step: the objective values are reported
side by side.

A two-stage file (``warm_start``, the 1 deg GEO case) times its first stage on its own and then
the refinement from it, which is what the issue's speed target is about.

    python benchmarks/mlm_speed.py [--cases power_T1.741 sail ...] [--slsqp-maxiter 300]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np
from scipy.optimize import minimize

import lowthrust as lt
from lowthrust._blas import single_thread_blas
from lowthrust.direct.mlm import _Problem, solve_mlm
from lowthrust.flight import Discretisation, end_guess, initial_controls, segment_capacity

jax.config.update("jax_enable_x64", True)  # these scripts call lowthrust's internals (lowthrust._jax)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["power_T1.741", "power_T9.138", "sail", "geo_3N_14deg", "geo_3N_1deg"]


def slsqp(problem, maxiter):
    end0 = end_guess(problem)
    disc = Discretisation(problem, n_segments=segment_capacity(problem, end0))
    nlp = _Problem(problem, disc)
    n_act = disc.flown(end0)
    U0 = initial_controls(problem, disc.n)
    z0 = np.concatenate([U0.ravel(), [end0] if nlp.free else []])
    lower = np.concatenate([np.tile(problem.control_lower, disc.n), [problem.final.lower] if nlp.free else []])
    upper = np.concatenate([np.tile(problem.control_upper, disc.n), [disc.max_end] if nlp.free else []])
    bounds = [(None if not np.isfinite(a) else a, None if not np.isfinite(b) else b) for a, b in zip(lower, upper)]
    v0, _ = nlp.value_and_jac(z0, n_act)  # compile outside the timing
    sJ = abs(v0[0]) if v0[0] != 0 else 1.0
    both = nlp.memoised_value_and_jac(n_act)

    t0 = time.perf_counter()
    with single_thread_blas():  # as the MLM runs (lowthrust._blas): OpenBLAS's threads contend with XLA's
        res = minimize(lambda z: both(z)[0][0] / sJ, z0, jac=lambda z: both(z)[1][0] / sJ, method="SLSQP",
                       bounds=bounds, constraints=[{"type": "eq", "fun": lambda z: both(z)[0][1:],
                                                    "jac": lambda z: both(z)[1][1:]}],
                       options={"maxiter": maxiter, "ftol": 1e-12})
    wall = time.perf_counter() - t0
    v = nlp.value(res.x, n_act)
    return {"wall": wall, "iterations": res.nit, "objective": float(v[0]), "worst": float(np.max(np.abs(v[1:]))),
            "success": bool(res.success), "message": res.message}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=DEFAULT)
    ap.add_argument("--slsqp-maxiter", type=int, default=300)
    ap.add_argument("--slsqp-max-variables", type=int, default=500,
                    help="skip the SLSQP baseline above this many variables (its QP is dense)")
    args = ap.parse_args(argv)
    rows = []
    for case in args.cases:
        problem = lt.load_problem(ROOT / "problems" / f"{case}.toml")
        init = None
        warm = problem.options("mlm").warm_start
        if warm:  # a two-stage file: time the stage it refines separately, then the refinement alone
            t0 = time.perf_counter()
            init = solve_mlm(lt.load_problem(ROOT / "problems" / warm), progress=None)
            print(f"{case}: stage 1 ({warm}) {init.status} in {init.iterations} it, "
                  f"{time.perf_counter() - t0:.1f} s (compile included)", flush=True)
        t0 = time.perf_counter()
        first = solve_mlm(problem, init=init, progress=None)
        wall_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = solve_mlm(problem, init=init, progress=None)
        wall = time.perf_counter() - t0
        tm = sol.extra["timing"]
        it = max(sol.iterations, 1)
        rest = wall - tm["flight_and_sensitivities"] - tm["lp"] - tm["trial_flights"]
        n_var = sol.problem["segments"] * problem.model.n_control
        if n_var > args.slsqp_max_variables or init is not None:
            base = {"wall": float("nan"), "iterations": 0, "objective": float("nan"), "worst": float("nan"),
                    "message": f"skipped ({n_var} variables{', warm start' if init is not None else ''})"}
        else:
            base = slsqp(problem, args.slsqp_maxiter)
        rows.append((case, sol, wall_first, wall, it, tm, rest, base))
        print(f"{case}: MLM {sol.status} J = {sol.objective['value']:.10g} in {sol.iterations} it, first "
              f"{wall_first:.1f} s (compile included), second {wall:.1f} s; SLSQP {base['message']} "
              f"J = {base['objective']:.10g}, worst residual {base['worst']:.1e}, {base['iterations']} it, "
              f"{base['wall']:.1f} s", flush=True)
        del first
    print()
    print("| case | MLM status | MLM J | iterations | first solve [s] | solve [s] | per iteration [ms]: flight+sens "
          "/ LP / trial flights / rest | SLSQP J | SLSQP worst residual | SLSQP it | SLSQP [s] | MLM / SLSQP time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case, sol, wf, w, it, tm, rest, b in rows:
        per = " / ".join(f"{1e3 * x / it:.1f}" for x in (tm["flight_and_sensitivities"], tm["lp"],
                                                          tm["trial_flights"], rest))
        print(f"| {case} | {sol.status} | {sol.objective['value']:.10g} | {sol.iterations} | {wf:.1f} | {w:.1f} | "
              f"{per} | {b['objective']:.10g} | {b['worst']:.1e} | {b['iterations']} | {b['wall']:.1f} | "
              f"{w / b['wall']:.2f} |")


if __name__ == "__main__":
    main()
