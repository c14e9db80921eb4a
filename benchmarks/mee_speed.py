"""Speed of a user's own mission in model ``mee`` (issue 10), from the problem file alone.

Cases (the shipped files):

- ``geo_3N_mee``: GEO 3 N minimum time in the minimal file form, one command (Q-law guidance, then
  the MLM on the longitude grid), target under 60 s;
- ``earth_mars_rendezvous``: a heliocentric minimum-fuel rendezvous (fixed time, all six elements
  fixed, 199 segments), the MLM from the constant start, target under 120 s;
- ``gto_geo_1N_min_time`` (``--cases`` to add it): GTO -> GEO at 1 N from Keplerian input.

For each: the whole `lowthrust.solve` (compile included), then the same again in the same process
(compiled functions reused), with the stages of the chain (guidance, MLM) and the MLM's iterations.
Baseline, in the same process: the same problem on the grid in time (``[control] grid =
"fixed"``, which the longitude grid replaces), given the same iteration budget as the longitude
grid needed, and the ratio of the objectives reached and of the times.

    python benchmarks/mee_speed.py [--cases geo_3N_mee earth_mars_rendezvous] [--no-baseline]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import lowthrust as lt

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["geo_3N_mee", "earth_mars_rendezvous"]


def run(problem, **options):
    t0 = time.perf_counter()
    sol = lt.solve(problem, "mlm", progress=None, **options)
    return sol, time.perf_counter() - t0


def describe(sol, seconds):
    chain = sol.extra.get("chain", [])
    stages = ", ".join(f"{c['stage']} {c['seconds']:.1f} s" for c in chain) or "mlm only"
    unit = 3600.0 if sol.objective["name"] == "final_time" else 1.0
    return (f"{sol.status}, {sol.objective['name']} = {sol.objective['value'] / unit:.6f} "
            f"{'h' if unit > 1 else 'kg'}, {sol.iterations} MLM iterations, {seconds:.1f} s ({stages}), "
            f"re-flown residual {sol.verification.get('max_target_residual', float('nan')):.1e}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=DEFAULT)
    ap.add_argument("--no-baseline", action="store_true", help="skip the grid-in-time baseline")
    a = ap.parse_args(argv)
    for case in a.cases:
        problem = lt.load_problem(ROOT / "problems" / f"{case}.toml")
        print(f"== {case}: {problem.name}")
        sol, t1 = run(problem)
        print(f"  first solve (compile included): {describe(sol, t1)}")
        sol2, t2 = run(problem)
        print(f"  second solve (compiled):        {describe(sol2, t2)}")
        if a.no_baseline:
            continue
        fixed = dataclasses.replace(problem, grid="fixed")
        base, tb = run(fixed, max_iterations=max(sol.iterations, 1))
        unit = 3600.0 if sol.objective["name"] == "final_time" else 1.0
        print(f"  baseline, grid in time, same iteration budget: {describe(base, tb)}")
        print(f"  ratio time (longitude grid / grid in time): {t2 / tb:.2f}; "
              f"objective {sol2.objective['value'] / unit:.6f}"
              f" vs {base.objective['value'] / unit:.6f}")


if __name__ == "__main__":
    main()
