"""The ``lowthrust`` command: solve | fly | verify | plot | export | reproduce | sweep.

Exit status: 0 success (converged), 1 a solver or a check did not converge or failed (what it has
is still written, marked), 2 bad input (one line on stderr naming the file and the field).

Start-up: this module imports nothing heavy. ``--help``, ``--version`` and a usage error answer
without importing NumPy or JAX; ``solve`` and ``fly`` load and check the problem file first (the
checks of a planar file need no JAX, `lowthrust._lazy`), so a bad file is rejected before JAX is
imported. ``solve`` and ``fly`` print the answer, then re-fly it (the verification), save it, and
draw the plots (``--no-plots``: none), each step's cost on its own line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ._base import METHODS, NoAnswer, NoEndGuess, NotFlyable, ProblemError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


class UserError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


def _say(msg):
    print(msg, flush=True)


def _load_problem(path):
    from .problem import ProblemError, load_problem

    try:
        problem = load_problem(path)
    except ProblemError as exc:
        raise UserError(str(exc)) from None
    for w in problem.warnings:  # implausible values: said where they are made, and in the summary
        print(f"lowthrust: {w}", file=sys.stderr, flush=True)
    return problem


def _check_init(init, problem, path):
    """An --init solution must be of the problem's own model (its controls and grid mean nothing
    to another model)."""
    if init is not None and init.model != problem.model.name:
        raise UserError(f"{path}: model: expected {problem.model.name!r}, got {init.model!r} (a solution starts "
                        f"only a problem of its own model; {problem.path} is {problem.model.name})")


def _load_solution(path):
    from .solution.io import SolutionError, load_solution

    try:
        return load_solution(path)
    except SolutionError as exc:
        raise UserError(str(exc)) from None


def _finish(sol, out: Path, plots=True):
    """The answer first (the summary) and its file, then its re-flight (the file written again with
    it), the other files and the plots, each timed: a user reads the result before the checks and
    figures that follow it, and nothing after the answer's first write can lose it."""
    from .reproduce import write_plots
    from .solution import verify_solution
    from .solution.summary import also_wrote_lines, forces_lines, summary_lines, verification_line

    for line in summary_lines(sol):
        _say(line)
    path = out / "solution.json"
    by_solver = bool(sol.verification)  # the solver re-flew it already (the indirect methods do)
    try:
        sol.save(path)  # before the re-flight: a converged answer is on disk whatever follows
    except ValueError as exc:  # a NaN where the verifier reads: no file can say it honestly
        raise NoAnswer(f"{path}: not written: {exc} in the {sol.method} answer ({sol.status}): a bug; "
                       "please report it with the problem file") from None
    t0 = time.perf_counter()
    if not by_solver:
        sol = sol.with_(verification=_reflown(sol, verify_solution))
    written = [(out / f"solution_{i + 2}.json", o) for i, o in enumerate(sol.others)]  # other answers: beside
    if not by_solver:
        sol.save(path)  # again, with its re-flight
    written = [(p, o if o.verification else o.with_(verification=_reflown(o, verify_solution))) for p, o in written]
    kept = []
    for other_path, other in written:
        try:
            other.save(other_path)
            kept.append((other_path, other))
        except ValueError as exc:  # another stage's answer with a NaN where the verifier reads: not written
            _say(f"  not written: {other_path} ({other.method}, {other.status}): {exc}")
    written = kept
    here = time.perf_counter() - t0  # this re-flight (and the other extremals')
    timed = f"verification {here:.2f} s"
    if by_solver:
        inside = (sol.extra.get("timing") or {}).get("verification")
        timed = ("verified in the solver" + (f" {inside:.2f} s" if isinstance(inside, (int, float)) else "")
                 + (f"; {timed} here" if here >= 0.01 else ""))
    _say(verification_line(sol) + f" ({timed})")
    for line in forces_lines(sol):
        _say(line)
    _say(f"  wrote {path}")
    for line in also_wrote_lines(sol, written):
        _say(line)
    if not plots:
        _say("  plots: none (--no-plots)")
        return sol
    t0 = time.perf_counter()
    try:
        pngs = [p for target, s in [(path, sol), *written] for p in write_plots(s, target)]
    except Exception as exc:  # noqa: BLE001 - a figure that fails must not cost the answer written above
        _say(f"  plots: failed ({type(exc).__name__}: {exc}); the solution files are written")
        return sol
    _say(f"  plots: {len(pngs)} files in {out} ({time.perf_counter() - t0:.2f} s)")
    return sol


def _reflown(sol, verify_solution) -> dict:
    """The re-flight's report; a re-flight that raises is a failed one (``ok`` False, the error
    as its message), never a lost answer."""
    try:
        return verify_solution(sol)
    except Exception as exc:  # noqa: BLE001
        return {"ok": False, "message": f"the re-flight raised {type(exc).__name__}: {exc}"}


def cmd_solve(args):
    problem = _load_problem(args.problem)  # no JAX yet: a bad file is rejected at once
    from . import _aot, _jax

    method = args.method or problem.method
    # the executables this file's last solve used load in the background while the solvers import
    _aot.prefetch(repr((problem.text, method, args.init)))
    from . import solvers

    with _jax.float64():
        init = _load_solution(args.init) if args.init else None
        _check_init(init, problem, args.init)
        if not solvers.available(problem, method):
            raise UserError(f"{args.problem}: method: {solvers.unavailable(problem, method)}")
        from .progress import Display

        display = Display(live=False if args.log else None)  # live on a terminal, plain lines otherwise
        try:
            sol = solvers.solve(problem, method, init=init, progress=display, verify=False)
        finally:
            display.close()
        sol = _finish(sol, Path(args.out), plots=not args.no_plots)
    v = sol.verification
    checked = v.get("ok") and v.get("control_bound_ok", True) and v.get("end_ok", True)
    return EXIT_OK if sol.converged and checked else EXIT_NOT_CONVERGED


def cmd_fly(args):
    problem = _load_problem(args.problem)
    from . import _jax
    from .solvers import fly_problem

    with _jax.float64():
        control = _load_solution(args.control) if args.control else None
        _check_init(control, problem, args.control)
        sol = fly_problem(problem, control, verify=False)
        sol = _finish(sol, Path(args.out), plots=not args.no_plots)
    return EXIT_OK if sol.status == "flown" else EXIT_NOT_CONVERGED


def cmd_verify(args):
    """Re-fly each file; a line of text per file (or, with --json, one JSON object per file and
    nothing else). The file's own status is shown: a re-flight that agrees says the numbers are
    what the file claims, not that the solution is an optimum."""
    from .solution import verify_solution

    worst = EXIT_OK
    for f in args.solutions:
        sol = _load_solution(f)
        rep = verify_solution(sol, rtol=args.rtol)
        status = str(sol.status)
        if not rep.get("ok"):
            worst = EXIT_NOT_CONVERGED
            if args.json:
                print(json.dumps({"file": str(f), "status": status, "passes": False, **rep}), flush=True)
            else:
                _say(f"{f}: FAILS: {rep.get('message')} (file status {status})")
            continue
        ok = rep["objective_rel_diff"] <= args.objective_tol and rep["max_target_residual"] <= args.target_tol
        if not ok:
            worst = EXIT_NOT_CONVERGED
        if args.json:
            print(json.dumps({"file": str(f), "status": status, "message": sol.message, "passes": bool(ok),
                              **rep}), flush=True)
            continue
        res = ", ".join(f"{n}={v:.2e}" for n, v in rep["target_residuals"].items())
        verdict = "OK" if ok else "FAILS"
        note = "" if status == "converged" else (f" (the re-flight agrees with the file; the solution itself is "
                                                 f"{status}, not a converged optimum)" if ok else "")
        _say(f"{f}: {verdict}, status {status}{note}: {sol.model} {sol.objective['name']}: claimed "
             f"{rep['objective_claimed']:.12g}, re-flown {rep['objective_recomputed']:.12g} "
             f"(rel diff {rep['objective_rel_diff']:.1e}); final state diff "
             f"{rep['final_state_max_rel_diff']:.1e}; targets: {res}")
    return worst


def cmd_export(args):
    """``lowthrust export``: one file in the chosen format, sampled every --step."""
    from .export import FORMATS, ExportError, SeriesError, export_solution

    if args.step is not None and not args.step > 0:
        raise UserError(f"--step: expected a positive step, got {args.step:g}")
    sol = _load_solution(args.solution)
    out = Path(args.out) if args.out else Path(args.solution).with_suffix(FORMATS[args.format])
    try:
        path = export_solution(sol, args.format, out, step=args.step, source=str(args.solution))
    except (ExportError, SeriesError) as exc:
        raise UserError(f"{args.solution}: {exc}") from None
    except ImportError as exc:
        raise UserError(f"--format {args.format}: needs the package {exc.name!r}, a dependency of lowthrust "
                        "(pip install -e .)") from None
    except OSError as exc:
        raise UserError(f"{out}: cannot write: {exc.strerror}") from None
    _say(f"wrote {path}")
    return EXIT_OK


def cmd_plot(args):
    from .plotting import plot_solution

    sol = _load_solution(args.solution)
    if args.html:  # the interactive 3-D view alone
        from .plotting.html import write_html

        _say(f"wrote {write_html(sol, Path(args.out) / (Path(args.solution).stem + '_3d.html'))}")
        return EXIT_OK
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
    from .sweep import SweepError, load_sweep

    try:
        sw = load_sweep(args.file, args.vary or [], args.set or [])
    except SweepError as exc:
        raise UserError(str(exc)) from None
    out = Path(args.out) if args.out else Path("out") / f"sweep_{Path(args.file).stem}"
    return _run_sweep(args, sw, out)


def _run_sweep(args, sw, out, plots=None):
    from . import solvers
    from .problem import ProblemError, parse_problem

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
    if method == "auto":  # a sweep's cases are warm-started along the direct method (docs/scale.md)
        method = "mlm"
    if not solvers.available(first, method):
        raise UserError(f"{args.file}: method: {solvers.unavailable(first, method)}")
    if args.pin_cores == "yes" and args.scheduler:
        raise UserError("sweep: --pin-cores yes: only for the embedded cluster (a cluster's workers are placed "
                        "by whoever starts them: dask worker --nworkers K --nthreads 1)")
    if args.init:
        _load_solution(args.init)
    from .sweep.engine import run_sweep

    return run_sweep(sw, out, method=method, workers=args.workers, scheduler=args.scheduler, timeout=args.timeout,
                     chains=args.chains, attempts=args.attempts, cold=args.cold, seed_at=args.seed_at,
                     init=Path(args.init) if args.init else None,
                     plots=not args.no_plots if plots is None else plots,
                     pin_cores=args.pin_cores, polish=args.polish)


def cmd_porkchop(args):
    """The problem over departure epochs and times of flight, and its porkchop plot (lowthrust.sweep.porkchop)."""
    from .sweep import SweepError, load_sweep
    from .sweep import porkchop as pc

    try:
        departures = pc.parse_axis(args.departure, "--departure", dates=True)
        tofs = pc.parse_axis(args.tof, "--tof", dates=False)
        sw = load_sweep(args.file, pc.vary_arguments(departures, tofs), args.set or [], parse=False)
        pc.check_planet_problem(sw)
        from .sweep.spec import check_cases

        check_cases(sw)
    except SweepError as exc:
        raise UserError(str(exc)) from None
    out = Path(args.out) if args.out else Path("out") / f"porkchop_{Path(args.file).stem}"
    if args.polish is None:
        args.polish = True  # a porkchop's cells are compared with each other: each the best of its neighbours'
    rc = _run_sweep(args, sw, out, plots=args.case_plots and not args.no_plots)
    rows = pc.read_rows(out)
    best = pc.best_cell(rows)
    from .epochs import tdb_text

    if best is not None:
        print(f"porkchop: best converged cell: departure {tdb_text(best[pc.DEPARTURE_KEY])} "
              f"(MJD2000 TDB {best[pc.DEPARTURE_KEY]:.4f}), time of flight {best[pc.TOF_KEY]:g} d, "
              f"{best['objective_name']} = {best['objective']:.9g} ({best['case']})", flush=True)
    refined = None
    if best is not None and not args.no_refine:
        refined = _refine_best(best, out, departures, tofs, args)
    if not args.no_plots and rows:
        from .sweep.results import _objective_scale

        scale, label = _objective_scale(sw.base, rows[0].get("objective_name") or "objective")
        path = pc.porkchop_plot(rows, departures, tofs, label, out, scale, refined=refined)
        print(f"porkchop: {path}")
    return rc


def _refine_best(best, out: Path, departures, tofs, args):
    """The best cell refined by a free-epoch solve (`sweep.porkchop.refined_problem`), written in
    ``out/refined``; ``(departure, time of flight, objective)`` of its converged answer, or None."""
    from . import _jax, solvers
    from .epochs import tdb_text
    from .progress import Display
    from .sweep import porkchop as pc

    with _jax.float64():
        problem = pc.refined_problem(best, out, departures, tofs)
        if problem is None:
            print(f"porkchop: the best cell's solution file is absent ({best['case']}): not refined")
            return None
        print("porkchop: refining the best cell: its departure free within one grid spacing either side"
              + (" and its time of flight too" if problem.final.free else ""), flush=True)
        display = Display(live=False if getattr(args, "log", False) else None)
        try:
            sol = solvers.solve(problem, "auto", progress=display, verify=False)
        finally:
            display.close()
        sol = _finish(sol, out / "refined", plots=False)
    rec = sol.to_dict().get("boundary") or {}
    dep = float(rec["initial"]["epoch_tdb"])
    tof = (float(sol.independent["end"]) - float(sol.independent["start"])) / 86400.0
    if not sol.converged:
        print(f"porkchop: the refinement did not converge ({sol.status}); the grid's best cell stands")
        return None
    print(f"porkchop: refined: departure {tdb_text(dep)} (MJD2000 TDB {dep:.4f}), time of flight {tof:.4f} d, "
          f"{sol.objective['name']} = {sol.objective['value']:.9g} (the best cell's {best['objective']:.9g}); "
          f"{out / 'refined' / 'solution.json'}")
    return dep, tof, float(sol.objective["value"])


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit 2), like every other user error."""

    def error(self, message):
        print(f"{self.prog}: {message} (see {self.prog.split()[0]} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser():
    from . import __version__

    ap = _Parser(prog="lowthrust", description="Low-thrust trajectory optimisation: solve a problem file, fly, "
                 "verify, plot and export solution files.")
    ap.add_argument("--version", action="version", version=f"lowthrust {__version__}",
                    help="print the version and exit")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    s = sub.add_parser("solve", help="solve a problem file", description="Solve a problem file; write "
                       "OUT/solution.json (and solution_2.json ... for other extremals) with plots; print a summary. "
                       "Exit 0 converged, 1 not converged (still written, marked), 2 bad input.")
    s.add_argument("problem", help="the problem file (TOML, docs/problem-files.md)")
    s.add_argument("--method", choices=METHODS, help="default: the problem file's method (auto unless it names "
                   "one: the direct method, then the indirect one where it applies, the better verified answer)")
    s.add_argument("--init", metavar="SOLUTION", help="a solution file to start from (regridded if needed)")
    s.add_argument("--out", default="out", help="output directory (default: out)")
    s.add_argument("--no-plots", action="store_true", help="write no plots (they are drawn after the answer and "
                   "its re-flight are printed, their time on their own line)")
    s.add_argument("--log", action="store_true", help="plain progress lines, one per iteration, even on a terminal "
                   "(the default there is a live status line; elsewhere plain lines)")
    s.set_defaults(fn=cmd_solve, light=True)
    f = sub.add_parser("fly", help="fly the initial-guess (or a given) control and write a solution file")
    f.add_argument("problem", help="the problem file (TOML)")
    f.add_argument("--control", metavar="SOLUTION", help="a solution file whose control is flown")
    f.add_argument("--out", default="out", help="output directory (default: out)")
    f.add_argument("--no-plots", action="store_true", help="write no plots")
    f.set_defaults(fn=cmd_fly, light=True)
    v = sub.add_parser("verify", help="re-fly solution files with DOP853 and print their defects and status")
    v.add_argument("solutions", nargs="+", metavar="SOLUTION", help="solution files (JSON)")
    v.add_argument("--rtol", type=float, default=1e-12, help="DOP853 relative tolerance (default 1e-12)")
    v.add_argument("--objective-tol", type=float, default=1e-6,
                   help="largest relative objective difference that passes (default 1e-6)")
    v.add_argument("--target-tol", type=float, default=1e-6,
                   help="largest re-flown target residual that passes (default 1e-6)")
    v.add_argument("--json", action="store_true", help="print one JSON object per file and nothing else")
    v.set_defaults(fn=cmd_verify)
    p = sub.add_parser("plot", help="plot a solution file")
    p.add_argument("solution", help="a solution file (JSON)")
    p.add_argument("--out", default="out", help="output directory for the PNGs (default: out)")
    p.add_argument("--html", action="store_true", help="write the interactive 3-D view instead: OUT/NAME_3d.html, "
                   "self-contained (plotly), it opens without a network")
    p.set_defaults(fn=cmd_plot)
    e = sub.add_parser("export", help="export a solution as CCSDS OEM, CSV or Parquet",
                       description="Sample a solution every --step and write it as a CCSDS OEM 2.0 (KVN) ephemeris, "
                       "a CSV or a Parquet table (docs/export.md).")
    e.add_argument("solution", help="a solution file (JSON)")
    e.add_argument("--format", required=True, choices=("oem", "csv", "parquet"), help="output format")
    e.add_argument("--step", type=float, metavar="S", help="sampling step: seconds for the SI models (the model's "
                   "time unit for the dimensionless ones); default 1/400 of the shortest orbital period, rounded")
    e.add_argument("--out", metavar="FILE", help="output file (default: the solution file's name with .oem, .csv "
                   "or .parquet)")
    e.set_defaults(fn=cmd_export)
    r = sub.add_parser("reproduce", help="solve every shipped problem and report against the papers")
    r.add_argument("--quick", action="store_true", help="skip the cross-checks by the other method")
    r.add_argument("--full", action="store_true", help="also run the cases marked slow (the GEO transfers)")
    r.add_argument("--problems", default="problems", help="folder of problem files (default: problems)")
    r.add_argument("--out", default="out/reproduce", help="output folder (default: out/reproduce)")
    r.add_argument("--only", nargs="*", metavar="CASE", help="problem file stems to run")
    r.set_defaults(fn=cmd_reproduce)
    w = sub.add_parser("sweep", help="solve a problem over a grid of parameter values, warm-started, on Dask")
    w.add_argument("file", help="a problem file, or a sweep file with a [sweep] table (docs/scale.md)")
    w.add_argument("--vary", action="append", metavar="KEY=VALUES",
                   help="a problem key and its values: a,b,c or START:STOP:NUM[:log]; repeat for a grid")
    w.add_argument("--set", action="append", metavar="KEY=VALUE", help="a problem key set in every case")
    _sweep_options(w, "out/sweep_FILE")
    w.set_defaults(fn=cmd_sweep)
    pk = sub.add_parser("porkchop", help="a planet-to-planet problem over departure dates and times of flight",
                        description="The problem solved over a grid of departure epochs and times of flight (a sweep "
                        "on Dask, warm-started from solved neighbours), with the porkchop plot of the objective; "
                        "unconverged cells are marked, not interpolated (docs/planets.md).")
    pk.add_argument("file", help="a problem file with [initial] body or [target] body (docs/planets.md)")
    pk.add_argument("--departure", required=True, metavar="START:STOP:NUM",
                    help="departure epochs: dates (2033-01-01, read in TDB) or MJD2000 TDB days, START:STOP:NUM "
                    "(both ends included) or a comma list")
    pk.add_argument("--tof", required=True, metavar="START:STOP:NUM", help="times of flight [d], the same forms")
    pk.add_argument("--set", action="append", metavar="KEY=VALUE", help="a problem key set in every case")
    pk.add_argument("--case-plots", action="store_true", help="also plot every case (off: a porkchop has many)")
    pk.add_argument("--no-refine", action="store_true",
                    help="skip the refinement of the best cell (by default: a solve with its departure, and for "
                    "minimum fuel its time of flight, free within one grid spacing; written in OUT/refined)")
    _sweep_options(pk, "out/porkchop_FILE")
    pk.set_defaults(fn=cmd_porkchop)
    return ap


def _sweep_options(w, default_out):
    """The options a sweep and a porkchop share: the cluster, the continuation, the output."""
    w.add_argument("--method", choices=("mlm", "indirect", "qlaw"), help="default: the problem file's method")
    w.add_argument("--out", help=f"output directory (default: {default_out})")
    w.add_argument("--workers", type=int, default=2, help="workers of the embedded local cluster (default 2)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster (tcp://host:port)")
    w.add_argument("--timeout", type=float, help="seconds per attempt of one case (default 3600)")
    w.add_argument("--chains", type=int, help="warm-start chains at the start (default: the cluster's threads); "
                   "a worker that would idle splits the longest chain left")
    w.add_argument("--attempts", type=int, help="attempts per case before it is recorded failed (default 3)")
    w.add_argument("--seed-at", choices=("middle", "first", "last"),
                   help="where each chain starts in its block of cases (default middle: both ways)")
    w.add_argument("--init", help="a solution file the seeds of the chains start from (default: cold)")
    w.add_argument("--cold", action="store_true", help="no continuation: every case from the file's own guess")
    polish_default = "on" if default_out.startswith("out/porkchop") else "off"
    w.add_argument("--polish", action=argparse.BooleanOptionalAction, default=None,
                   help="once every case has an outcome, solve each again from its solved neighbours' answers "
                   f"(one step along one key) and keep the better (default {polish_default}"
                   + (", or the sweep file's polish" if polish_default == "off" else "") + ")")
    w.add_argument("--no-plots", action="store_true", help="write no plots (per case and of the sweep)")
    w.add_argument("--pin-cores", choices=("auto", "yes", "no"), default="auto",
                   help="each worker's solver on a CPU core of its own (embedded cluster; default auto: when "
                   "there are at least as many workers as cores; docs/scale.md)")


def main(argv=None) -> int:
    from . import _env

    if _env.SETUP_ERROR:  # a malformed LOWTHRUST_* variable: bad input, one line
        print(f"lowthrust: {_env.SETUP_ERROR}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return _main(argv)


def _main(argv=None) -> int:
    args = build_parser().parse_args(argv)  # --help, --version, a usage error: no NumPy, no JAX
    t0 = time.perf_counter()
    try:
        if getattr(args, "light", False):  # solve, fly: the file is checked before JAX is imported
            return args.fn(args)
        from . import _jax

        with _jax.float64():
            return args.fn(args)
    except (UserError, NoEndGuess, ProblemError) as exc:
        print(f"lowthrust: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (NotFlyable, NoAnswer) as exc:  # a guess that escapes, every stage failed: nothing to write
        print(f"lowthrust: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except KeyboardInterrupt:
        print(f"lowthrust: interrupted after {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
