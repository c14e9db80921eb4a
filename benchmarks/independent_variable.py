"""Paper 001, Figure 7, measured: time versus true longitude as the independent variable.

Integrates eq. (12) (time independent) and eq. (13) (true longitude independent) from the initial
orbit of ``problems/geo_3N_14deg.toml`` with that file's spacecraft and zero control angles
(tangential thrust) up to ``l = 84 + pi``, with SciPy's DOP853 at the paper's tolerances 1e-10 and
1e-15 (relative and absolute on every component; SciPy raises an rtol below 100 eps = 2.2e-14 to
that floor and says so, so the "1e-15" runs use rtol = 2.22e-14, atol = 1e-15). Prints the step
counts and wall times, with (12)/(13) ratios measured in the same process, and plots the step
length in time against the step number (the paper's Figure 7).

    python benchmarks/independent_variable.py [--out out/benchmarks]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import jax
import numpy as np
from scipy.integrate import solve_ivp

import lowthrust as lt
from lowthrust.models.mee import mee_longitude_rhs, mee_time_rhs

jax.config.update("jax_enable_x64", True)  # these scripts call lowthrust's internals (lowthrust._jax)

ROOT = Path(__file__).resolve().parents[1]


def run(tol, problem, l_end):
    k = problem.k
    u = np.zeros(2)
    x0 = problem.x0  # p, ex, ey, ix, iy, t at l0
    f_t = jax.jit(lambda t, x: mee_time_rhs(t, x, u, k))
    f_l = jax.jit(lambda l, x: mee_longitude_rhs(l, x, u, k))
    y_t0 = np.concatenate([x0[:5], [problem.s0]])  # (12): state ends with l
    f_t(0.0, y_t0), f_l(problem.s0, x0)  # compile outside the timing

    def reached(t, y):
        return y[5] - l_end

    reached.terminal = True
    rtol = max(tol, 100 * np.finfo(float).eps)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        a = solve_ivp(lambda t, y: np.asarray(f_t(t, y)), (0.0, 1e8), y_t0, method="DOP853", rtol=rtol, atol=tol,
                      events=reached)
        out["time"] = (time.perf_counter() - t0, a.t, a.y)
        t0 = time.perf_counter()
        b = solve_ivp(lambda l, y: np.asarray(f_l(l, y)), (problem.s0, l_end), x0, method="DOP853", rtol=rtol,
                      atol=tol)
        out["longitude"] = (time.perf_counter() - t0, b.y[5], b.y)
    return out, rtol


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/benchmarks")
    args = ap.parse_args(argv)
    problem = lt.load_problem(ROOT / "problems" / "geo_3N_14deg.toml")
    l_end = 84.0 + np.pi
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    print(f"{'tolerance':>10} {'form':>22} {'steps':>7} {'wall [s]':>9} {'final t [h]':>12} {'final p [km]':>13}")
    for ax, tol in zip(axes, (1e-10, 1e-15)):
        res, rtol = run(tol, problem, l_end)
        rows = {}
        for form, (wall, times, y) in res.items():
            steps = len(times) - 1
            rows[form] = (steps, wall)
            t_final = times[-1] if form == "time" else y[5, -1]
            print(f"{tol:>10.0e} {('(12) time' if form == 'time' else '(13) true longitude'):>22} {steps:>7d} "
                  f"{wall:>9.3f} {t_final / 3600:>12.4f} {y[0, -1] / 1e3:>13.1f}")
            ax.semilogy(np.arange(steps), np.diff(times) / 60.0, lw=0.8,
                        label=f"{'(12) t' if form == 'time' else '(13) l'} independent: {steps} steps")
        print(f"{'':>10} ratio (12)/(13): steps {rows['time'][0] / rows['longitude'][0]:.2f}, "
              f"wall {rows['time'][1] / rows['longitude'][1]:.2f}   (rtol used {rtol:.2e})")
        ax.set_xlabel("step number")
        ax.set_ylabel("step length in time [min]")
        ax.set_title(f"DOP853, tolerance {tol:.0e} (rtol {rtol:.1e})")
        ax.legend()
        ax.grid(alpha=0.3)
    fig.suptitle("Paper 001 Fig. 7: zero-angle thrust from the initial orbit to l = 84 + pi")
    fig.tight_layout()
    path = out_dir / "independent_variable.png"
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
