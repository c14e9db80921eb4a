"""The small planar problems a user tries first: lowthrust against CasADi + IPOPT on the same grid.

Issue 14. For each of paper 001's planar problems (power-limited T = 1.741 and 9.138, the solar
sail) on the paper's grid from the trivial guess:

- **lowthrust**: `solve_mlm` in this process, twice (the first call loads the traced programs and
  the compiled code from the caches, or makes them; the second reuses them in memory): wall time,
  iterations, the Newton phase, and what was traced and compiled (`lowthrust._aot.counts`);
- **CasADi + IPOPT** (skipped with a message where ``casadi`` is not installed; it is not a
  dependency of lowthrust): the same discrete problem, built independently: piecewise-constant
  controls on the MLM's final grid (its segment count; the sail's final time free on the scaled
  grid), the same RK8 (DOP853 weights) or RK4 steps and substeps as the problem file, the same
  terminal conditions, as a multiple-shooting NLP with IPOPT's exact Hessian. Timed at IPOPT's
  default tolerance; solved again at ``tol = 1e-12``, which is **the grid's discrete optimum** the
  MLM's value is compared with (``|J_MLM - J*| / |J*|``, the issue asks for 1e-8);
- **the whole command**: ``lowthrust solve FILE --no-plots`` in a fresh process (median of
  ``--runs``), and once with plots (the plots' own time, from the summary's line);
- **start-up**: ``lowthrust --help``, ``lowthrust --version`` and a bad problem file, each a fresh
  process, against ``python -c pass`` and ``python -c "import numpy"`` in the same run;
- **a sweep**: ``--sweep`` cases of one shape (power-limited, T = 1.741, the target radius spread
  over 1.3 .. 1.7) solved in one process: per-case time and what each case traced and compiled
  (the first case of the shape may load or make the programs; the others none).

Times are wall clock on whatever machine runs this (a loaded one gives upper bounds); read the
ratios, which come from the same run.

    python benchmarks/small_problems.py [--cases power_T1.741 power_T9.138 sail] [--runs 3] [--sweep 20]
                                        [--skip-process] [--skip-sweep]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

import lowthrust as lt
from lowthrust import _aot
from lowthrust.direct.mlm import solve_mlm
from lowthrust.flight import compiled_sets
from lowthrust.integrate import TABLEAUS

jax.config.update("jax_enable_x64", True)  # these scripts call lowthrust's internals (lowthrust._jax)

ROOT = Path(__file__).resolve().parents[1]
CASES = ["power_T1.741", "power_T9.138", "sail"]


# ------------------------------------------------------------------ CasADi + IPOPT, the same grid

def casadi_problem(problem, n, end):
    """The discrete problem of ``problem`` on ``n`` scaled segments to ``end`` (free when the file's
    end is free) as a CasADi multiple-shooting NLP: ``(solver factory, x0, bounds, unpack)``."""
    import casadi as ca

    model = problem.model.name
    tab = TABLEAUS[problem.scheme]
    sub = problem.substeps
    m = problem.model.n_control
    free = problem.final.free
    k = problem.k

    def rhs(x, u):
        v_r, v_phi, r = x[0], x[1], x[2]
        if model == "polar_power":
            return ca.vertcat(u[0] + v_phi**2 / r - 1 / r**2, u[1] - v_r * v_phi / r, v_r, v_phi / r)
        c = ca.cos(u[0])
        return ca.vertcat(v_phi**2 / r + (k[0] * c**3 - 1) / r**2, -v_r * v_phi / r + k[0] * ca.sin(u[0]) * c**2 / r**2,
                          v_r, v_phi / r)

    x, u, h = ca.SX.sym("x", 4), ca.SX.sym("u", m), ca.SX.sym("h")
    y = x
    hs = h / sub
    for _ in range(sub):  # the same explicit RK steps as lowthrust.integrate.fixed.rk_step
        ks = []
        for i in range(tab.stages):
            yi = y
            for j in range(i):
                if tab.a[i, j] != 0.0:
                    yi = yi + hs * tab.a[i, j] * ks[j]
            ks.append(rhs(yi, u))
        y = y + sum(hs * tab.b[i] * ks[i] for i in range(tab.stages) if tab.b[i] != 0.0)
    F1 = ca.Function("F", [x, u, h], [y])
    F = F1.map(n)

    X = ca.SX.sym("X", 4, n + 1)
    U = ca.SX.sym("U", m, n)
    T = ca.SX.sym("T") if free else float(end)
    hseg = (T - problem.s0) / n
    xs = F(X[:, :-1], U, ca.repmat(hseg, 1, n))
    g = [ca.vec(X[:, 1:] - xs), X[:, 0] - problem.x0]
    names = problem.model.state_names
    for c in problem.conditions:
        g.append(X[names.index(c.quantity), -1] - c.value)
    J = T if problem.objective.name == "final_time" else hseg * ca.sumsqr(U)
    w = ca.vertcat(ca.vec(X), ca.vec(U), *( [T] if free else []))
    nlp = {"x": w, "f": J, "g": ca.vertcat(*g)}

    # the MLM's start: the file's constant control, its states flown (single shooting's guess)
    U0 = np.tile(problem.control_guess, (n, 1)).T
    Xg = np.zeros((4, n + 1))
    Xg[:, 0] = problem.x0
    for i in range(n):
        Xg[:, i + 1] = np.asarray(F1(Xg[:, i], U0[:, i], float((end - problem.s0) / n))).ravel()
    x0 = np.concatenate([Xg.ravel(order="F"), U0.ravel(order="F"), [end] if free else []])
    lo = np.concatenate([np.full(4 * (n + 1), -np.inf), np.tile(problem.control_lower, n),
                         [problem.s0] if free else []])
    hi = np.concatenate([np.full(4 * (n + 1), np.inf), np.tile(problem.control_upper, n), [np.inf] if free else []])
    ng = int(nlp["g"].shape[0])

    def make(tol):
        return ca.nlpsol("S", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                             "ipopt.tol": tol})

    return make, x0, (lo, hi, np.zeros(ng)), nlp


def ipopt(problem, n, end):
    """IPOPT timed at its default tolerance, then the reference optimum at tol 1e-12."""
    t0 = time.perf_counter()
    make, x0, (lo, hi, g0), _ = casadi_problem(problem, n, end)
    solver = make(1e-8)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = solver(x0=x0, lbx=lo, ubx=hi, lbg=g0, ubg=g0)
    wall = time.perf_counter() - t0
    st = solver.stats()
    tight = make(1e-12)(x0=np.asarray(r["x"]).ravel(), lbx=lo, ubx=hi, lbg=g0, ubg=g0)
    return {"J": float(r["f"]), "iterations": int(st.get("iter_count", -1)), "wall": wall, "build": build,
            "status": st.get("return_status"), "J_star": float(tight["f"]),
            "worst_g": float(np.max(np.abs(np.asarray(tight["g"]))))}


# ------------------------------------------------------------------ processes

def process_wall(cmd, runs, env=None):
    """Median wall time of ``runs`` fresh processes (and the last one's output)."""
    times, p = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), p


def startup(runs):
    exe = [sys.executable, "-m", "lowthrust.cli"]
    bad = Path(tempfile.mkdtemp()) / "bad.toml"
    bad.write_text((ROOT / "problems" / "power_T1.741.toml").read_text().replace("step = 0.01", "stpe = 0.01"))
    rows = []
    base, _ = process_wall([sys.executable, "-c", "pass"], runs)
    base_np, _ = process_wall([sys.executable, "-c", "import numpy"], runs)
    base_jax, _ = process_wall([sys.executable, "-c", "import jax"], runs)
    for label, cmd in (("lowthrust --help", [*exe, "--help"]), ("lowthrust --version", [*exe, "--version"]),
                       ("bad problem file (control.stpe)", [*exe, "solve", str(bad), "--out", str(bad.parent)])):
        wall, p = process_wall(cmd, runs)
        rows.append((label, wall, p.returncode))
    print(f"\nstart-up (median of {runs} fresh processes each): python -c pass {base:.3f} s, "
          f"python -c 'import numpy' {base_np:.3f} s, python -c 'import jax' {base_jax:.3f} s")
    print("| command | wall [s] | exit | / python -c pass | / import numpy | / import jax |")
    print("|---|---|---|---|---|---|")
    for label, wall, rc in rows:
        print(f"| {label} | {wall:.3f} | {rc} | {wall / base:.2f} | {wall / base_np:.2f} | {wall / base_jax:.2f} |")
    return base_jax


def whole_command(case, runs, base_jax):
    out = tempfile.mkdtemp()
    wall, p = process_wall([sys.executable, "-m", "lowthrust.cli", "solve", str(ROOT / "problems" / f"{case}.toml"),
                            "--no-plots", "--out", out], runs)
    _, q = process_wall([sys.executable, "-m", "lowthrust.cli", "solve", str(ROOT / "problems" / f"{case}.toml"),
                         "--out", out], 1)
    plots = next((line.strip() for line in q.stdout.splitlines() if line.strip().startswith("plots:")), "?")
    verification = next((line.split("(verification")[-1].strip(" )") for line in p.stdout.splitlines()
                         if "(verification" in line), "?")
    return {"wall": wall, "rc": p.returncode, "plots": plots, "verification": verification,
            "over_import_jax": wall / base_jax}


# ------------------------------------------------------------------ lowthrust in process

def timed_solve(problem):
    c0, s0 = _aot.counts(), compiled_sets()
    t0 = time.perf_counter()
    sol = solve_mlm(problem, progress=None)
    wall = time.perf_counter() - t0
    c1 = _aot.counts()
    delta = {k: c1.get(k, 0) - c0.get(k, 0) for k in sorted(set(c0) | set(c1)) if c1.get(k, 0) != c0.get(k, 0)}
    delta["new_structures"] = compiled_sets() - s0
    return sol, wall, delta


def fmt_counts(d):
    keys = ("new_structures", "exported_traced", "exported_loaded", "executables_compiled", "executables_loaded",
            "xla_compilations", "persistent_cache_hits",
            "persistent_cache_misses")
    return ", ".join(f"{k} {d.get(k, 0)}" for k in keys)


def sweep(count):
    base = lt.load_problem(ROOT / "problems" / "power_T1.741.toml")
    print(f"\nsweep: {count} cases of one shape (power-limited, T = 1.741, 174 segments; target r over 1.3 .. 1.7), "
          "one process")
    print("| case | r1 | J | status | iterations | wall [s] | traced and compiled by this case |")
    print("|---|---|---|---|---|---|---|")
    walls = []
    for i, r1 in enumerate(np.linspace(1.3, 1.7, count)):
        conds = tuple(dataclasses.replace(c, value=(1.0 / np.sqrt(r1) if c.quantity == "v_phi" else
                                                    r1 if c.quantity == "r" else c.value))
                      for c in base.conditions)
        problem = dataclasses.replace(base, conditions=conds, name=f"sweep {i}")
        sol, wall, delta = timed_solve(problem)
        walls.append(wall)
        print(f"| {i + 1} | {r1:.4f} | {sol.objective['value']:.10g} | {sol.status} | {sol.iterations} | {wall:.2f} | "
              f"{fmt_counts(delta)} |", flush=True)
    print(f"per case: first {walls[0]:.2f} s, the others median {statistics.median(walls[1:]):.2f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=CASES)
    ap.add_argument("--runs", type=int, default=3, help="fresh processes per timed command (median)")
    ap.add_argument("--sweep", type=int, default=20)
    ap.add_argument("--skip-process", action="store_true", help="no fresh-process timings (start-up, whole command)")
    ap.add_argument("--skip-sweep", action="store_true")
    args = ap.parse_args(argv)
    try:
        import casadi
        have_casadi = True
        print(f"CasADi {casadi.__version__} (IPOPT bundled)")
    except ImportError:
        have_casadi = False
        print("CasADi is not installed here: the IPOPT columns are skipped (pip install casadi, in the "
              "benchmark's environment only; it is not a dependency of lowthrust)")
    base_jax = None if args.skip_process else startup(args.runs)
    rows = []
    for case in args.cases:
        problem = lt.load_problem(ROOT / "problems" / f"{case}.toml")
        sol1, wall1, d1 = timed_solve(problem)
        sol, wall2, d2 = timed_solve(problem)
        n, end = int(sol.problem["segments"]), float(sol.independent["end"])
        ip = ipopt(problem, n, end) if have_casadi else None
        whole = whole_command(case, args.runs, base_jax) if not args.skip_process else None
        newton = sol.extra.get("newton", {})
        rows.append((case, sol, wall1, wall2, d1, ip, whole, newton))
        print(f"{case}: MLM {sol.status} J = {sol.objective['value']:.12g} ({sol.iterations} it, Newton "
              f"{len(newton.get('steps', []))} steps from {newton.get('objective_before', float('nan')):.12g}); "
              f"first {wall1:.2f} s [{fmt_counts(d1)}], second {wall2:.2f} s"
              + (f"; IPOPT J = {ip['J']:.12g} ({ip['iterations']} it, {ip['wall']:.3f} s; build {ip['build']:.2f} s), "
                 f"J* (tol 1e-12) = {ip['J_star']:.12g}" if ip else ""), flush=True)
    print("\n| case | segments | lowthrust J | grid optimum J* (IPOPT, tol 1e-12) | |J - J*| / J* | MLM iterations "
          "+ Newton steps | lowthrust solver: first / repeat [s] | IPOPT [s] (iterations) | repeat / IPOPT | "
          "whole `solve --no-plots` [s] | / `import jax` | verification | plots |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case, sol, w1, w2, _counts, ip, whole, newton in rows:
        J = sol.objective["value"]
        rel = abs(J - ip["J_star"]) / abs(ip["J_star"]) if ip else float("nan")
        print(f"| {case} | {sol.problem['segments']} | {J:.12g} | "
              + (f"{ip['J_star']:.12g} | {rel:.1e} {'(ok)' if rel <= 1e-8 else '(ABOVE 1e-8)'} | " if ip
                 else "— | — | ")
              + f"{sol.iterations} + {len(newton.get('steps', []))} | {w1:.2f} / {w2:.2f} | "
              + (f"{ip['wall']:.3f} ({ip['iterations']}) | {w2 / ip['wall']:.1f} | " if ip else "— | — | ")
              + (f"{whole['wall']:.2f} | {whole['over_import_jax']:.2f} | {whole['verification']} | {whole['plots']} |"
                 if whole else "— | — | — | — |"))
    if not args.skip_sweep and args.sweep > 0:
        sweep(args.sweep)


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()
