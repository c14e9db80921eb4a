"""Speed of the indirect method on the 3 N GEO transfer (paper 001 problem 3; issue 5).

Measures, at integration tolerance 1e-12 (rtol = atol, scaled variables):

* one shot (the extremal flow from l0 to l_f, residual only) and one Newton iteration (residual and
  forward-mode Jacobian) of the free-end longitude-form BVP, after compilation, best of ``--repeat``;
* the same shot flown by SciPy's DOP853 on the same right-hand side (the jitted JAX extremal flow
  called from ``solve_ivp``), as the baseline ratio;
* with ``--chain``: the total time of the whole ``lowthrust solve --method indirect`` chain (cold
  start at 60 N, thrust continuation to 3 N, global search over revolutions), compilation included,
  and of its phases;
* with ``--search`` (needs ``--solution``): the global search over revolutions at 3 N alone, started
  from the given extremal (``lowthrust solve FILE --method indirect --init SOLUTION``), compilation
  included;
* with ``--loop-baseline``: the same shot and Newton iteration in a subprocess with XLA's
  small-loop compilation switched off (``LOWTHRUST_SMALL_LOOP_BYTES=0``, see ``lowthrust/_jax.py``),
  and the ratio.

Usage::

    python benchmarks/indirect_speed.py [--problem problems/geo_3N_14deg.toml]
        [--solution SOLUTION.json] [--chain] [--search] [--loop-baseline] [--repeat 5]

Without ``--solution`` the shot is flown from the 3 N extremal found by ``--chain`` (or, without
it, from a fixed reference costate: the timing of a shot does not depend much on which extremal).
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import lowthrust
from lowthrust.indirect import mee
from lowthrust.indirect.options import read_options

jax.config.update("jax_enable_x64", True)  # these scripts call lowthrust's internals (lowthrust._jax)


def best_of(fn, repeat):
    out = None
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="problems/geo_3N_14deg.toml")
    ap.add_argument("--solution", help="a solution file of this problem written by the indirect method")
    ap.add_argument("--chain", action="store_true", help="also time the whole solve chain")
    ap.add_argument("--search", action="store_true", help="also time the global search from --solution")
    ap.add_argument("--loop-baseline", action="store_true",
                    help="also time the shot with XLA's small-loop compilation off (a subprocess)")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    problem = lowthrust.load_problem(a.problem)
    report = {"problem": a.problem}
    z = None
    if a.chain:
        t = time.perf_counter()
        sol = lowthrust.solve(problem, "indirect", progress=lambda *x: None)
        report["chain_seconds"] = time.perf_counter() - t
        report["chain_status"] = sol.status
        report["chain_final_time_hours"] = sol.extra.get("final_time_hours")
        chain = sol.extra.get("chain", {})
        report["chain_log"] = {k: v for k, v in chain.items() if k in ("chain", "thrust", "end_folds", "seconds")}
        if sol.converged:
            z = np.asarray(sol.extra["shooting_unknowns"])
    if a.solution:
        z = np.asarray(json.load(open(a.solution))["extra"]["shooting_unknowns"])
    if a.search:
        if not a.solution:
            ap.error("--search needs --solution (the extremal the search starts from)")
        t = time.perf_counter()
        sol = lowthrust.solve(problem, "indirect", init=lowthrust.load_solution(a.solution), progress=lambda *x: None)
        report["search_seconds"] = time.perf_counter() - t
        report["search_status"] = sol.status
        report["search_final_time_hours"] = sol.extra.get("final_time_hours")
        report["search_phases"] = sol.extra.get("chain", {}).get("seconds")
        rows = sol.extra.get("global_search", {}).get("stationary", [])
        report["search_minima"] = [r["final_time_hours"] for r in rows if r["kind"] == "minimum"]
    opts = read_options(problem)
    tr = mee.MeeTransfer(problem, opts)
    if z is None:  # a reference costate (scaled longitude form) near the 3 N family
        z = np.array([0.7634, 0.6455, 0.0092, -0.0222, 0.00075, 0.00066, tr.end_guess(tr.thrust), 0.0004])
        report["shot_from"] = "reference costate (not an extremal)"
    res, rjp = tr.functions(True, thrust=tr.thrust)  # as every shooting at the file's thrust
    p, off = tr.p(), tr.zero_offset()
    zj = jnp.asarray(z)
    t = time.perf_counter()
    r, aux = res(zj, p, off)
    r.block_until_ready()
    report["compile_shot_seconds"] = time.perf_counter() - t
    t = time.perf_counter()
    out = rjp(zj, p, off)
    out[0].block_until_ready()
    report["compile_jacobian_seconds"] = time.perf_counter() - t
    report["shot_seconds"], _ = best_of(lambda: res(zj, p, off)[0].block_until_ready(), a.repeat)
    report["newton_iteration_seconds"], _ = best_of(lambda: rjp(zj, p, off)[0].block_until_ready(), a.repeat)
    report["shot_status"] = int(aux["status"])
    report["final_time_hours"] = tr.hours(aux)
    # the SciPy baseline: the same flow, the same tolerances, DOP853 calling the jitted JAX rhs
    bp = tr.bp(p, True)
    lam, s_f, lam0, _ = bp.split(zj)
    import jax

    F = jax.jit(bp.flow(lam0))
    y0 = np.asarray(bp.initial(lam))
    F(0.0, y0).block_until_ready()

    def scipy_shot():
        return solve_ivp(lambda s, y: np.asarray(F(s, y)), (bp.s0, float(s_f)), y0, method="DOP853",
                         rtol=opts["rtol"], atol=opts["atol"])

    report["scipy_shot_seconds"], ref = best_of(scipy_shot, max(1, a.repeat // 2))
    report["scipy_steps"] = int(ref.t.size - 1)
    report["scipy_final_time_hours"] = float(ref.y[5, -1]) * tr.Tu / 3600.0
    report["speedup_vs_scipy"] = report["scipy_shot_seconds"] / report["shot_seconds"]
    if a.loop_baseline:
        import os
        import subprocess
        import sys

        from lowthrust import _jax

        env = {**os.environ, "LOWTHRUST_SMALL_LOOP_BYTES": "0", "XLA_FLAGS": _jax.XLA_FLAGS_GIVEN}
        cmd = [sys.executable, __file__, "--problem", a.problem, "--repeat", str(a.repeat)]
        if a.solution:
            cmd += ["--solution", a.solution]
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        base = dict(line.split(": ", 1) for line in out.splitlines() if ": " in line)
        report["no_small_loops_shot_seconds"] = float(base["shot_seconds"])
        report["no_small_loops_newton_iteration_seconds"] = float(base["newton_iteration_seconds"])
        report["small_loops_shot_speedup"] = report["no_small_loops_shot_seconds"] / report["shot_seconds"]
        report["small_loops_newton_speedup"] = (report["no_small_loops_newton_iteration_seconds"]
                                                / report["newton_iteration_seconds"])
    for k, v in report.items():
        print(f"{k}: {v}")
    return report


if __name__ == "__main__":
    main()
