"""`auto` (the default method) against the direct method alone, on the same problems in one process.

For each problem: ``solve(problem, "mlm")`` and ``solve(problem, "auto")`` (the MLM, then the
indirect method from its costates), each ``--runs`` times after one unmeasured call of each (the
compiled programs in memory), alternating so that a drift of the machine's speed falls on both.
Printed and written to ``docs/results/auto_speed.md``: the median wall time of each, their ratio
(auto / MLM), and the answers (the MLM's grid optimum, auto's answer and the stage it came from),
so that what the extra time buys is beside it.

The default cases: the paper's small planar problems (the shipped files with their own method
replaced), and a one-revolution minimum-time circularisation of an elliptic LEO at 50 N (written
here: not a shipped file).

    python benchmarks/auto_speed.py [--runs 3] [--cases power_T1.741 power_T9.138 sail circularise]
"""

from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import sys
import time
import tomllib
from pathlib import Path

import jax

import lowthrust as lt
from lowthrust.problem import parse_problem

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
CIRCULARISE = (ROOT / "problems" / "circularise_50N.toml").read_text()


def problem_of(case: str):
    if case == "circularise":
        return parse_problem(tomllib.loads(CIRCULARISE), "circularise.toml", CIRCULARISE)
    return lt.load_problem(ROOT / "problems" / f"{case}.toml")


def timed(problem, method):
    t0 = time.perf_counter()
    sol = lt.solve(problem, method, progress=None)
    return time.perf_counter() - t0, sol


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cases", nargs="*", default=["power_T1.741", "power_T9.138", "sail", "circularise"])
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "auto_speed.md"))
    args = ap.parse_args(argv)
    rows = []
    for case in args.cases:
        problem = problem_of(case)
        timed(problem, "mlm")  # unmeasured: the programs compiled (or loaded) once for both
        timed(problem, "auto")
        t_mlm, t_auto = [], []
        for _ in range(args.runs):
            t, d = timed(problem, "mlm")
            t_mlm.append(t)
            t, a = timed(problem, "auto")
            t_auto.append(t)
        m, au = statistics.median(t_mlm), statistics.median(t_auto)
        rec = a.extra.get("auto", {})
        rows.append((case, m, au, au / m, d.status, d.objective["value"], a.status, a.objective["value"],
                     rec.get("chosen", "?"), (rec.get("evidence") or {}).get("direct_minus_indirect_relative")))
        print(f"{case}: mlm {m:.2f} s, auto {au:.2f} s, ratio {au / m:.2f}; mlm {d.objective['value']:.10g} "
              f"({d.status}), auto {a.objective['value']:.10g} ({a.status}, the {rec.get('chosen')} stage)",
              flush=True)
    lines = [
        "# `auto` against the MLM alone",
        "",
        f"Written by `python benchmarks/auto_speed.py --runs {args.runs}` on "
        f"{datetime.date.today().isoformat()}, {platform.processor() or platform.machine()}, "
        f"{platform.python_version()}: median wall time of {args.runs} solves each in one process, after one "
        "unmeasured solve of each (compiled programs in memory). Ratios come from the same run.",
        "",
        "| case | MLM [s] | auto [s] | auto / MLM | MLM answer | auto answer | stage | MLM - exact (relative) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for case, m, au, r, ds, dv, as_, av, chosen, gap in rows:
        g = f"{gap:.2e}" if isinstance(gap, float) else "—"
        lines.append(f"| {case} | {m:.2f} | {au:.2f} | {r:.2f} | {dv:.10g} ({ds}) | {av:.10g} ({as_}) | {chosen} "
                     f"| {g} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
