"""Speed of the minimum-fuel indirect method (issue 11) on an Earth -> Venus rendezvous, and the
smoothing's two barriers side by side.

From a direct solution (``--init``, e.g. ``lowthrust solve problems/earth_venus_fuel_3rev.toml
--method mlm``; without it the MLM runs first, timed apart; ``--no-init``: none, the indirect
solver's own start, the multi-start of the energy problem), for each barrier: the smoothing
homotopy's steps, corrector iterations and the shooting time per corrector iteration (a step's
corrector, Broyden's residuals or Newton's Jacobians, and its predictor's Jacobians, over the
step's iterations) and per step, then the bang-bang solve, and the whole indirect solve.
The peer's figure beside it: pykep's epsilon-homotopy (heyoka Taylor integrator) takes about
12 ms per step on an Earth -> Mars case (its documentation; not run here).

    python benchmarks/fuel_speed.py [--problem problems/earth_venus_fuel_3rev.toml] [--init MLM.json]
    python benchmarks/fuel_speed.py --problem problems/earth_venus_fuel_2rev.toml --no-init --barriers log
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import lowthrust as lt

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=str(ROOT / "problems" / "earth_venus_fuel_3rev.toml"))
    ap.add_argument("--init", help="a direct solution of the same problem (else the MLM runs first)")
    ap.add_argument("--no-init", action="store_true", help="no direct solution: the indirect solver's own start")
    ap.add_argument("--barriers", nargs="*", default=["log", "quadratic"])
    ap.add_argument("--save", metavar="DIR", help="write the MLM start and each indirect solution here")
    a = ap.parse_args(argv)
    problem = lt.load_problem(a.problem)
    if a.no_init:
        init = None
    elif a.init:
        init = lt.load_solution(a.init)
    else:
        t0 = time.perf_counter()
        init = lt.solve(problem, "mlm", progress=None)
        print(f"MLM first: {init.status}, fuel {init.objective['value']:.6f} kg, {time.perf_counter() - t0:.1f} s")
        if a.save:
            Path(a.save).mkdir(parents=True, exist_ok=True)
            init.save(Path(a.save) / "mlm.json")
    for barrier in a.barriers:
        for run in ("first (compile included)", "second (compiled)"):
            t0 = time.perf_counter()
            sol = lt.solve(problem, "indirect", init=init, progress=None, smoothing_barrier=barrier)
            wall = time.perf_counter() - t0
            if a.save:
                Path(a.save).mkdir(parents=True, exist_ok=True)
                sol.save(Path(a.save) / f"indirect_{barrier}.json")
            sm = sol.extra.get("smoothing", {})
            path = sm.get("path", [])
            its = sum(p["corrector"] for p in path)
            # a step's shooting: its corrector and its predictor's Jacobians, over its corrector iterations
            per = sum(p["seconds"] + p.get("predictor_seconds", 0.0) for p in path[1:]) / \
                max(sum(p["corrector"] for p in path[1:]), 1)
            step = sum(p["seconds"] + p.get("predictor_seconds", 0.0) for p in path[1:]) / max(len(path) - 1, 1)
            each = sorted(p["seconds_per_iteration"] for p in path[1:])
            spread = f" (steps {1000 * each[0]:.1f} - {1000 * each[-1]:.1f} ms)" if each else ""
            print(f"{barrier:9s} {run}: {sol.status}, fuel {sol.objective['value']:.6f} kg, "
                  f"{sol.extra.get('structure', {}).get('switches')} switches; smoothing {sm.get('steps')} steps "
                  f"({sm.get('refused')} refused), {its} corrector iterations, {1000 * per:.1f} ms per corrector "
                  f"iteration after the first step{spread}, {1000 * step:.1f} ms per step; "
                  f"start {sol.extra.get('start')}; "
                  f"stages {sol.extra.get('timing')}; {wall:.1f} s")
    print("peer: pykep epsilon-homotopy about 12 ms per step on an Earth -> Mars case (documentation)")


if __name__ == "__main__":
    main()
