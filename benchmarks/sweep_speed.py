"""Benchmark of ``lowthrust sweep``: the GEO minimum-time transfer over thrust levels.

Runs ``lowthrust sweep problems/geo_3N_14deg.toml --vary constants.thrust=1.5:12:8`` (MLM) as
subprocesses, each into its own folder:

- ``warm2``: warm-started along the thrust, 2 workers, 2 chains;
- ``warm1``: the same plan (2 chains, so the same cases start from the same neighbours) on 1 worker:
  the speed-up is warm1 / warm2 wall time;
- ``cold2``: ``--cold``, every case from the file's trivial guess, 2 workers: per case against warm.

Each run has an empty JAX compilation cache of its own (``LOWTHRUST_CACHE``) unless ``--shared-cache``
(the usual cache) or ``--cache-from DIR`` (each run a fresh copy of DIR: e.g. the cache a run of the
same sweep left, so that both runs find every program compiled and the ratio shows the engine's side),
so that no run profits from another's compilations; ``--warm-up`` first runs each asked run once, unmeasured, into
one fresh cache and then starts every measured run from a copy of it (every program compiled: the engine's side
alone). Per case it reports the attempt's wall time
in the solver process (solve, verification, plots), the solver's own wall time, iterations, the
process's peak resident memory and the worker; per run the sweep's wall time. A JSON report and a
markdown table go to ``--out`` (default ``out/bench_sweep``).

    python benchmarks/sweep_speed.py                       # all three runs
    python benchmarks/sweep_speed.py --runs warm2 warm1    # only the speed-up
    python benchmarks/sweep_speed.py --seed-at first       # warm chains seeded at the lowest thrust
    python benchmarks/sweep_speed.py --pin-cores yes       # one core per worker: the 1-worker run on one core
    python benchmarks/sweep_speed.py --runs warm2 warm1 --warm-up   # both from a cache that holds every program
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RUNS = {
    "warm2": {"workers": 2, "args": ["--chains", "2"]},
    "warm1": {"workers": 1, "args": ["--chains", "2"]},
    "cold2": {"workers": 2, "args": ["--cold"]},
}


def run(name: str, problem: Path, vary: str, out: Path, shared_cache: bool, timeout: float, extra: list,
        cache_from: str | None = None, cache: str | None = None) -> dict:
    """One sweep as a subprocess; ``cache``: the compile cache to use as it is (the warm-up's), else a fresh
    one (a copy of ``cache_from`` if given) unless ``shared_cache``."""
    spec = RUNS[name]
    folder = out / name
    env = dict(os.environ, PYTHONPATH=str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""),
               MPLBACKEND="Agg")
    if cache is None and not shared_cache:
        cache = tempfile.mkdtemp(prefix=f"lowthrust-bench-cache-{name}-")
        if cache_from:
            shutil.copytree(cache_from, cache, dirs_exist_ok=True)
    if cache is not None:
        env["LOWTHRUST_CACHE"] = cache
    cmd = [sys.executable, "-m", "lowthrust.cli", "sweep", str(problem), "--vary", vary, "--out", str(folder),
           "--workers", str(spec["workers"]), "--timeout", str(timeout), *spec["args"], *extra]
    print(f"[{name}] {' '.join(cmd[2:])}" + (f" (LOWTHRUST_CACHE={cache})" if cache else ""), flush=True)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with open(out / f"{name}.log", "w") as log:
        r = subprocess.run(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    load = (load0, os.getloadavg()[0])  # the 1-minute load average before and after: others' jobs show here
    cases = []
    for d in sorted(folder.iterdir()):
        rec = d / "case.json"
        if not rec.is_file():
            continue
        record = json.loads(rec.read_text())
        sol_path = d / "solution.json"
        sol = json.loads(sol_path.read_text()) if sol_path.is_file() else None
        meta = (sol or {}).get("extra", {}).get("sweep", {})
        last = record["attempts"][-1]
        cases.append({
            "case": record["case"], "values": record["values"], "status": record["status"],
            "attempts": [{k: a.get(k) for k in ("source", "status", "seconds", "worker", "peak_rss_mb", "cpu_seconds",
                                                "programs_compiled", "programs_from_cache")}
                         for a in record["attempts"]],
            "case_seconds": sum(a.get("seconds") or 0.0 for a in record["attempts"]),
            "last_seconds": last.get("seconds"), "solver_wall": (sol or {}).get("wall_time"),
            "solve_seconds": meta.get("solve_seconds"), "iterations": (sol or {}).get("iterations"),
            "objective_hours": (sol or {}).get("objective", {}).get("value", float("nan")) / 3600.0,
            "peak_rss_mb": last.get("peak_rss_mb"), "worker": last.get("worker"), "source": last.get("source"),
        })
    cases.sort(key=lambda c: list(c["values"].values()))
    print(f"[{name}] exit {r.returncode}, {wall:.1f} s", flush=True)
    return {"name": name, "command": " ".join(["lowthrust", *cmd[3:]]), "exit": r.returncode, "wall": wall,
            "workers": spec["workers"], "load": load, "cases": cases}


def table(results: list[dict]) -> str:
    lines = []
    for res in results:
        lines.append(f"### {res['name']}: `{res['command']}`\n")
        lines.append(f"exit {res['exit']}, sweep wall time {res['wall']:.1f} s; 1-minute load average "
                     f"{res['load'][0]:.1f} before, {res['load'][1]:.1f} after (2 cores)\n")
        lines.append("| case | status | start | T [h] | iterations | solver wall [s] | attempt wall [s] | "
                     "case total [s] | peak RSS [MB] | programs compiled / from cache | worker |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for c in res["cases"]:
            last = c["attempts"][-1] if c["attempts"] else {}
            compiled = last.get("programs_compiled")
            programs = "" if compiled is None else f"{compiled} / {last.get('programs_from_cache')}"
            lines.append(f"| {c['case']} | {c['status']} | {c['source']} | {c['objective_hours']:.4f} | "
                         f"{c['iterations']} | {_f(c['solver_wall'])} | {_f(c['last_seconds'])} | "
                         f"{_f(c['case_seconds'])} | {_f(c['peak_rss_mb'], 0)} | {programs} | {c['worker']} |")
        lines.append("")
    by = {r["name"]: r for r in results}
    if "warm1" in by and "warm2" in by:
        lines.append(f"speed-up, 1 -> 2 workers (same plan): {by['warm1']['wall'] / by['warm2']['wall']:.2f} "
                     f"({by['warm1']['wall']:.1f} s / {by['warm2']['wall']:.1f} s)\n")
    if "cold2" in by and ("warm2" in by or "warm1" in by):
        warm = by.get("warm2") or by["warm1"]
        w = {c["case"]: c for c in warm["cases"]}
        pairs = [(w[c["case"]], c) for c in by["cold2"]["cases"] if c["case"] in w]
        if pairs:
            lines.append("| case | warm: start, iterations, case total [s] | cold: iterations, case total [s] |")
            lines.append("|---|---|---|")
            for a, b in pairs:
                lines.append(f"| {a['case']} | {a['source']}, {a['iterations']}, {_f(a['case_seconds'])} | "
                             f"{b['iterations']}, {_f(b['case_seconds'])} ({b['status']}) |")
            mw = statistics.mean(a["case_seconds"] for a, _ in pairs)
            mc = statistics.mean(b["case_seconds"] for _, b in pairs)
            lines.append(f"\nmean case time: warm {mw:.1f} s, cold {mc:.1f} s\n")
    return "\n".join(lines)


def _f(v, digits=1):
    return "" if v is None else f"{v:.{digits}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=["warm2", "warm1", "cold2"], choices=list(RUNS))
    ap.add_argument("--problem", default=str(REPO / "problems" / "geo_3N_14deg.toml"))
    ap.add_argument("--vary", default="constants.thrust=1.5:12:8")
    ap.add_argument("--out", default="out/bench_sweep")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per attempt of one case")
    ap.add_argument("--shared-cache", action="store_true", help="use the usual compile cache (warm after the first)")
    ap.add_argument("--cache-from", metavar="DIR", help="each run starts from a copy of this compile cache")
    ap.add_argument("--warm-up", action="store_true",
                    help="run each asked run once unmeasured into one cache, then every measured run from a copy")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed to lowthrust sweep")
    ap.add_argument("--seed-at", choices=["middle", "first", "last"], default=None,
                    help="passed to lowthrust sweep for the warm runs (where the chains start)")
    ap.add_argument("--pin-cores", choices=("auto", "yes", "no"), default="auto",
                    help="passed to lowthrust sweep (default auto: pinned when workers >= cores)")
    args = ap.parse_args()
    if args.warm_up and args.shared_cache:
        ap.error("--warm-up and --shared-cache: choose one (the warm-up fills a cache of its own)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    extra = (["--no-plots"] if args.no_plots else []) + ["--pin-cores", args.pin_cores] + \
        [a for kv in args.set for a in ("--set", kv)]
    results = []
    report = out / "report.json"
    old = {r["name"]: r for r in json.loads(report.read_text())} if report.is_file() else {}

    def seeds(name):  # where the warm runs' chains start
        return ["--seed-at", args.seed_at] if args.seed_at and name.startswith("warm") else []

    cache_from = args.cache_from
    if args.warm_up:
        # the programs of every run's cases (a split's cold seed has shapes the 1-worker plan never makes), in one
        # cache at a path of its own: the measured runs copy it (the cache's path is not in the programs' keys)
        cache_from = tempfile.mkdtemp(prefix="lowthrust-bench-warm-up-")
        if args.cache_from:
            shutil.copytree(args.cache_from, cache_from, dirs_exist_ok=True)
        warm_out = out / "warm_up"
        warm_out.mkdir(exist_ok=True)
        for name in args.runs:
            shutil.rmtree(warm_out / name, ignore_errors=True)
            warm = run(name, Path(args.problem), args.vary, warm_out, False, args.timeout, extra + seeds(name),
                       cache=cache_from)
            if warm["exit"] != 0:  # a partial cache would make the measured runs compile: say so, go on
                print(f"[warm-up {name}] exit {warm['exit']}: the measured runs may compile what it did not",
                      flush=True)
    for name in args.runs:
        if (out / name).exists():
            shutil.rmtree(out / name)
        results.append(run(name, Path(args.problem), args.vary, out, args.shared_cache, args.timeout,
                           extra + seeds(name), cache_from))
        old[name] = results[-1]
        report.write_text(json.dumps(list(old.values()), indent=1))
    text = table([old[n] for n in RUNS if n in old])
    (out / "report.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
