"""The ``lowthrust`` command: solve | fly | verify | plot | reproduce | sweep.

Exit status: 0 success (converged), 1 a solver or a check did not converge or failed (what it has
is still written, marked), 2 bad input (one line on stderr naming the file and the field).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .flight import NotFlyable

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


class UserError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


def _say(msg):
    print(msg, flush=True)


def _load_problem(path):
    from .problem import ProblemError, load_problem

    try:
        return load_problem(path)
    except ProblemError as exc:
        raise UserError(str(exc)) from None


def _load_solution(path):
    from .solution.io import SolutionError, load_solution

    try:
        return load_solution(path)
    except SolutionError as exc:
        raise UserError(str(exc)) from None


def _write(sol, out: Path, name="solution.json"):
    from .reproduce import write_with_plots

    return write_with_plots(sol, out / name)


def _summary(sol, path):
    v = sol.verification or {}
    free = ", ".join(f"{k} = {val:.6g}" for k, val in sol.free_parameters.items())
    res = max((abs(r) for r in sol.residuals.values()), default=0.0)
    _say(f"{sol.problem.get('name', '')}: {sol.status} ({sol.method})")
    _say(f"  objective {sol.objective['name']} = {sol.objective['value']:.10g}"
         + (f"; {free}" if free else ""))
    _say(f"  worst terminal residual {res:.2e} (solver), {v.get('max_target_residual', float('nan')):.2e} "
         f"(re-flown with DOP853); objective re-flown rel. diff {v.get('objective_rel_diff', float('nan')):.1e}")
    _say(f"  iterations {sol.iterations}, wall time {sol.wall_time:.2f} s")
    if sol.message:
        _say(f"  {sol.message}")
    _say(f"  wrote {path}")


def cmd_solve(args):
    from . import solvers

    problem = _load_problem(args.problem)
    init = _load_solution(args.init) if args.init else None
    method = args.method or problem.method
    if not solvers.available(problem, method):
        raise UserError(f"{args.problem}: method: {method!r} is not implemented for model {problem.model.name}")
    out = Path(args.out)
    sol = solvers.solve(problem, method, init=init, progress=_say)
    others = sol.extra.pop("_others", None)  # other extremals: written beside, not inside
    path = _write(sol, out)
    for i, other in enumerate(others if isinstance(others, list) else []):
        _write(other, out, name=f"solution_{i + 2}.json")
    _summary(sol, path)
    return EXIT_OK if sol.converged else EXIT_NOT_CONVERGED


def cmd_fly(args):
    from .solvers import fly_problem

    problem = _load_problem(args.problem)
    control = _load_solution(args.control) if args.control else None
    if control is not None and control.model != problem.model.name:
        raise UserError(f"{args.control}: model: expected {problem.model.name!r}, got {control.model!r}")
    sol = fly_problem(problem, control)
    path = _write(sol, Path(args.out))
    _summary(sol, path)
    return EXIT_OK


def cmd_verify(args):
    from .solution import verify_solution

    worst = EXIT_OK
    for f in args.solutions:
        sol = _load_solution(f)
        rep = verify_solution(sol, rtol=args.rtol)
        if not rep.get("ok"):
            _say(f"{f}: FAILS: {rep.get('message')}")
            worst = EXIT_NOT_CONVERGED
            continue
        ok = rep["objective_rel_diff"] <= args.objective_tol and rep["max_target_residual"] <= args.target_tol
        res = ", ".join(f"{n}={v:.2e}" for n, v in rep["target_residuals"].items())
        _say(f"{f}: {'OK' if ok else 'FAILS'} {sol.model} {sol.objective['name']}: claimed "
             f"{rep['objective_claimed']:.12g}, re-flown {rep['objective_recomputed']:.12g} "
             f"(rel diff {rep['objective_rel_diff']:.1e}); final state diff "
             f"{rep['final_state_max_rel_diff']:.1e}; targets: {res}")
        if args.json:
            print(json.dumps(rep))
        if not ok:
            worst = EXIT_NOT_CONVERGED
    return worst


def cmd_plot(args):
    from .plotting import plot_solution

    sol = _load_solution(args.solution)
    paths = plot_solution(sol, Path(args.out))
    if sol.model == "quaternion":
        from .plotting.quaternion import plot_quaternion

        paths += plot_quaternion(sol, Path(args.out))
    for p in paths:
        _say(f"wrote {p}")
    return EXIT_OK


def cmd_reproduce(args):
    from .reproduce import reproduce

    return reproduce(Path(args.problems), Path(args.out), quick=args.quick, only=args.only, say=_say,
                     full=args.full)


def cmd_sweep(args):
    """A trade study: the problem solved over a grid of parameter values on Dask (lowthrust.sweep)."""
    from . import solvers
    from .problem import ProblemError, parse_problem
    from .sweep import SweepError, load_sweep

    try:
        sw = load_sweep(args.file, args.vary or [], args.set or [])
    except SweepError as exc:
        raise UserError(str(exc)) from None
    for name in ("workers", "chains", "attempts"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise UserError(f"sweep: --{name}: must be at least 1, got {getattr(args, name)}")
    if args.timeout is not None and not args.timeout > 0:
        raise UserError(f"sweep: --timeout: must be a positive number of seconds, got {args.timeout}")
    try:
        first = parse_problem(sw.case_data(sw.cases[0]), str(sw.problem_path), sw.text)
    except ProblemError as exc:
        raise UserError(str(exc)) from None
    method = args.method or sw.method or first.method
    if not solvers.available(first, method):
        raise UserError(f"{args.file}: method: {method!r} is not implemented for model {first.model.name}")
    if args.init:
        _load_solution(args.init)
    from .sweep.engine import run_sweep

    out = Path(args.out) if args.out else Path("out") / f"sweep_{Path(args.file).stem}"
    return run_sweep(sw, out, method=method, workers=args.workers, scheduler=args.scheduler, timeout=args.timeout,
                     chains=args.chains, attempts=args.attempts, cold=args.cold, seed_at=args.seed_at,
                     init=Path(args.init) if args.init else None, plots=not args.no_plots)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit 2), like every other user error."""

    def error(self, message):
        print(f"{self.prog}: {message} (see {self.prog.split()[0]} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser():
    ap = _Parser(prog="lowthrust", description="Low-thrust trajectory optimisation.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("solve", help="solve a problem file")
    s.add_argument("problem")
    s.add_argument("--method", choices=("mlm", "indirect", "qlaw"), help="default: the problem file's method")
    s.add_argument("--init", help="a solution file to start from (regridded if needed)")
    s.add_argument("--out", default="out", help="output directory (default: out)")
    s.set_defaults(fn=cmd_solve)
    f = sub.add_parser("fly", help="fly the initial-guess (or a given) control and write a solution file")
    f.add_argument("problem")
    f.add_argument("--control", help="a solution file whose control is flown")
    f.add_argument("--out", default="out")
    f.set_defaults(fn=cmd_fly)
    v = sub.add_parser("verify", help="re-fly solution files with DOP853 and print their defects")
    v.add_argument("solutions", nargs="+")
    v.add_argument("--rtol", type=float, default=1e-12)
    v.add_argument("--objective-tol", type=float, default=1e-6)
    v.add_argument("--target-tol", type=float, default=1e-6)
    v.add_argument("--json", action="store_true")
    v.set_defaults(fn=cmd_verify)
    p = sub.add_parser("plot", help="plot a solution file")
    p.add_argument("solution")
    p.add_argument("--out", default="out")
    p.set_defaults(fn=cmd_plot)
    r = sub.add_parser("reproduce", help="solve every shipped problem and report against the papers")
    r.add_argument("--quick", action="store_true", help="skip the cross-checks by the other method")
    r.add_argument("--full", action="store_true", help="also run the cases marked slow (the GEO transfers)")
    r.add_argument("--problems", default="problems")
    r.add_argument("--out", default="out/reproduce")
    r.add_argument("--only", nargs="*", help="problem file stems to run")
    r.set_defaults(fn=cmd_reproduce)
    w = sub.add_parser("sweep", help="solve a problem over a grid of parameter values, warm-started, on Dask")
    w.add_argument("file", help="a problem file, or a sweep file with a [sweep] table (docs/scale.md)")
    w.add_argument("--vary", action="append", metavar="KEY=VALUES",
                   help="a problem key and its values: a,b,c or START:STOP:NUM[:log]; repeat for a grid")
    w.add_argument("--set", action="append", metavar="KEY=VALUE", help="a problem key set in every case")
    w.add_argument("--method", choices=("mlm", "indirect", "qlaw"), help="default: the problem file's method")
    w.add_argument("--out", help="output directory (default: out/sweep_FILE)")
    w.add_argument("--workers", type=int, default=2, help="workers of the embedded local cluster (default 2)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster (tcp://host:port)")
    w.add_argument("--timeout", type=float, help="seconds per attempt of one case (default 3600)")
    w.add_argument("--chains", type=int, help="independent warm-start chains (default: the cluster's threads)")
    w.add_argument("--attempts", type=int, help="attempts per case before it is recorded failed (default 3)")
    w.add_argument("--seed-at", choices=("middle", "first", "last"),
                   help="where each chain starts in its block of cases (default middle: both ways)")
    w.add_argument("--init", help="a solution file the seeds of the chains start from (default: cold)")
    w.add_argument("--cold", action="store_true", help="no continuation: every case from the file's own guess")
    w.add_argument("--no-plots", action="store_true", help="write no plots (per case and of the sweep)")
    w.set_defaults(fn=cmd_sweep)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.perf_counter()
    try:
        return args.fn(args)
    except UserError as exc:
        print(f"lowthrust: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except NotFlyable as exc:  # a guess or a given control that escapes: nothing finite to write
        print(f"lowthrust: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except KeyboardInterrupt:
        print(f"lowthrust: interrupted after {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
