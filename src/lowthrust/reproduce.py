"""``lowthrust reproduce``: solve every shipped problem and report it beside the published values.

For each problem file (``problems/*.toml``) the method the file names is run; the table holds the
published value(s) from the file's ``[published]`` table, lowthrust's value, the difference, the
terminal residuals re-flown with DOP853, iterations, wall time and a verdict. Problems whose
method is not built yet are listed as "solver not implemented". The table is printed and written
to ``OUT/report.md``; each case's solution file and plots go to ``OUT/<case>/``.
"""

from __future__ import annotations

import math
import time
import traceback
from pathlib import Path

from . import solvers
from ._jax import float64
from .problem import ProblemError, load_problem

VERIFIED_TARGET_TOL = 1e-8


def _scale(problem):
    return float(problem.published.get("objective_scale", 1.0))


def _free_parameter(problem, sol):
    if problem.model.name in ("polar_power", "solar_sail"):
        return sol.free_parameters.get("final_phi")
    return sol.free_parameters.get(f"final_{problem.model.independent}")


def revolutions(sol) -> float | None:
    """Revolutions of true longitude flown (MEE models), else None."""
    from .solution.describe import true_longitudes

    ends = true_longitudes(sol)
    return None if ends is None else (ends[1] - ends[0]) / (2 * math.pi)


def _fmt(v, digits=7):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def run_case(path: Path, out: Path, say=print, exact=True, full=False) -> dict:
    row = {"case": path.stem, "file": str(path)}
    try:
        problem = load_problem(path)
    except ProblemError as exc:
        row.update(verdict=f"bad problem file: {exc}")
        return row
    pub = problem.published
    row.update(name=problem.name, method=problem.method, label=pub.get("objective_label", problem.objective.name),
               published=pub.get("objective"), published_free=pub.get("free_parameter"),
               published_iterations=pub.get("iterations"))
    # auto (a file that names no method) runs both methods; --quick skips the indirect stage, as it
    # skips every indirect column: the direct method alone
    method = "mlm" if problem.method == "auto" and not exact else problem.method
    row["method"] = method
    if not solvers.available(problem, method):
        row["verdict"] = "solver not implemented"
        return row
    say(f"== {path.stem}: {problem.name} ({method})")
    t0 = time.perf_counter()
    try:
        sol = solvers.solve(problem, method, progress=lambda m: say(f"   {m}"))
    except Exception as exc:  # a crash in one case must not hide the others
        row["verdict"] = f"error: {type(exc).__name__}: {exc}"
        say(traceback.format_exc())
        return row
    wall = time.perf_counter() - t0
    case_dir = out / path.stem
    write_with_plots(sol, case_dir / "solution.json")
    for i, other in enumerate(sol.others):  # other extremals: written beside, not inside
        write_with_plots(other, case_dir / f"solution_{i + 2}.json")
    v = sol.verification
    value = sol.objective["value"] * _scale(problem) if problem.objective.name == "final_time" \
        else sol.objective["value"]
    row.update(value=value, free=_free_parameter(problem, sol), iterations=sol.iterations, wall=wall,
               residual=v.get("max_target_residual"), status=sol.status)
    if row["published"] is not None:
        row["difference"] = value - float(row["published"])
    ok_v = v.get("ok") and v.get("max_target_residual", 1.0) <= VERIFIED_TARGET_TOL
    expected_exit = pub.get("expect_exit")
    if expected_exit == 1 and not sol.converged:
        row["verdict"] = f"expected finding ({sol.status}): {sol.message}"
    elif expected_exit == 1:
        row["verdict"] = "NOT CONVERGED (expected a finding of no solution, got one): check the problem"
    elif not sol.converged:
        row["verdict"] = f"NOT CONVERGED ({sol.status}): {sol.message}"
    elif not ok_v:
        worst = v.get("max_target_residual", float("nan"))
        row["verdict"] = f"converged but re-flight residual {worst:.1e} > {VERIFIED_TARGET_TOL:g}"
    elif pub.get("objective_bound") is not None:
        bound = float(pub["objective_bound"])
        row["verdict"] = f"verified; {'meets' if value <= bound else 'ABOVE'} the bound {bound:g}"
    elif row.get("difference") is not None:
        below = row["difference"] <= 1e-12 * abs(value) + 1e-12
        row["verdict"] = "verified; " + ("at or below published" if below else "above published")
    else:
        row["verdict"] = "verified"
    row["revolutions"] = revolutions(sol)
    for extra_row in sol.extra.get("report_rows", []):
        row.setdefault("extra_rows", []).append(extra_row)
    if method == "auto":  # the stages, and the indirect one's optimum as the exact column
        scale = _scale(problem) if problem.objective.name == "final_time" else 1.0
        for st in sol.extra.get("auto", {}).get("stages", []):
            got = (f"{row['label']} = {st['objective'] * scale:.10g}" if "objective" in st
                   else st.get("error") or st.get("message", ""))
            row.setdefault("extra_rows", []).append(
                f"auto stage {st['stage']}: {st['status']}, {got}"
                + (", verified" if st.get("verified") else "") + (" (the answer)" if st.get("chosen") else "")
                + (f", {st['seconds']:.1f} s" if "seconds" in st else ""))
            if st["stage"] == "indirect" and st.get("verified") and st["status"] == "converged":
                row.update(exact=st["objective"] * scale, gap=value - st["objective"] * scale,
                           exact_status=st["status"])
    if method == "mlm" and exact and solvers.available(problem, "indirect"):
        if pub.get("exact_slow", False) and not full:
            row.setdefault("extra_rows", []).append("exact optimum (indirect): not run by default for this "
                                                    "file ([published] exact_slow); `lowthrust reproduce "
                                                    "--full` runs it")
        else:
            _exact(problem, row, value, case_dir, say, init=sol)
    if exact and pub.get("cross_check") == "mlm" and problem.method != "mlm":
        _cross_check_direct(problem, row, sol, case_dir, say)
    return row


def _cross_check_direct(problem, row, sol, case_dir, say):
    """The direct method on the same problem from the file's initial guess, beside the indirect J."""
    say(f"   cross-check by the direct method (MLM) for {row['case']}")
    t0 = time.perf_counter()
    d = solvers.solve(problem, "mlm", progress=None)
    d.save(case_dir / "mlm.json")
    gap = d.objective["value"] - sol.objective["value"]
    row.setdefault("extra_rows", []).append(
        f"direct method (MLM, {d.problem.get('segments')} segments, from the file's guess): {d.status}, "
        f"J = {d.objective['value']:.10g} against the indirect J = {sol.objective['value']:.10g}: difference "
        f"{gap:+.3e} (the direct J lies above the optimum by the grid's discretisation error), re-flown residual "
        f"{d.verification.get('max_target_residual', float('nan')):.1e}, {time.perf_counter() - t0:.1f} s")


def _exact(problem, row, mlm_value, case_dir, say, init=None):
    """The indirect (Pontryagin) optimum of the same problem beside the direct result, started from
    the direct solution's costate estimate (the default chain if that fails)."""
    say(f"   exact optimum by the indirect method for {row['case']}")
    t0 = time.perf_counter()
    try:
        ind = solvers.solve(problem, "indirect", init=init, progress=lambda m: say(f"   {m}"))
    except Exception as exc:  # report, do not hide the direct result
        row["exact_verdict"] = f"indirect error: {type(exc).__name__}: {exc}"
        return
    ind.save(case_dir / "indirect.json")
    v = ind.objective["value"] * (_scale(problem) if problem.objective.name == "final_time" else 1.0)
    row.update(exact=v if ind.converged else None, gap=(mlm_value - v) if ind.converged else None,
               exact_status=ind.status, exact_wall=time.perf_counter() - t0)
    row.setdefault("extra_rows", []).append(
        f"indirect: {ind.status}, {row.get('label')} = {v:.10g}, re-flown residual "
        f"{ind.verification.get('max_target_residual', float('nan')):.1e}, {time.perf_counter() - t0:.1f} s; "
        f"MLM gap {mlm_value - v:+.3e}")
    minima = [s for s in ind.extra.get("global_search", {}).get("stationary", []) if s.get("kind") == "minimum"]
    if minima and init is not None and "final_longitude" in minima[0]:
        # a local method converges to the minimum of its own basin: name it, and the grid's cost to it
        near = min(minima, key=lambda s: abs(s["final_longitude"] - float(init.independent["end"])))
        row["extra_rows"].append(
            f"the MLM's own basin: the local minimum nearest its l_k is {near['final_time_hours']:.6f} h at "
            f"l_f = {near['final_longitude']:.6g} ({near['revolutions']:.3f} rev), MLM - that minimum "
            f"{mlm_value - near['final_time_hours']:+.3e} h (the grid's cost); the global search lists "
            f"{len(minima)} minima")


@float64
def write_with_plots(sol, path: Path) -> Path:
    """Save a solution file and its plots beside it (the paper's figure layout for quaternion cases)."""
    sol.save(path)
    write_plots(sol, path)
    return path


@float64
def write_plots(sol, path: Path) -> list[Path]:
    """The plots of a solution saved at ``path``, beside it (``path.stem`` as prefix); the PNGs
    written (none when matplotlib is absent)."""
    written = []
    try:
        from .plotting import plot_solution

        written += plot_solution(sol, path.parent, prefix=path.stem) or []
        if sol.model == "quaternion":
            from .plotting.quaternion import plot_quaternion

            written += plot_quaternion(sol, path.parent, prefix=path.stem) or []
        if sol.extra.get("global_search"):  # t_f against revolutions, with the minima and maxima found
            from .indirect.search_plot import plot_global_search

            written.append(plot_global_search(sol, path.parent / f"{path.stem}_global_search.png"))
    except ImportError:
        pass
    return written


COLUMNS = [("case", "case"), ("method", "method"), ("label", "quantity"), ("published", "published"),
           ("value", "lowthrust"), ("difference", "difference"), ("published_free", "published free param"),
           ("free", "lowthrust free param"), ("revolutions", "revolutions"),
           ("exact", "exact optimum (indirect)"), ("gap", "lowthrust - exact"),
           ("residual", "worst target residual (re-flown)"),
           ("published_iterations", "published iterations"), ("iterations", "iterations"),
           ("wall", "wall time [s]"), ("verdict", "verdict")]


def table(rows) -> str:
    lines = ["| " + " | ".join(h for _, h in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = []
        for key, _ in COLUMNS:
            v = r.get(key)
            if key in ("residual", "difference", "gap") and isinstance(v, float):
                cells.append(f"{v:.2e}")
            elif key == "wall" and isinstance(v, float):
                cells.append(f"{v:.1f}")
            else:
                cells.append(_fmt(v, 9))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


@float64
def reproduce(problems: Path, out: Path, quick=False, only=None, say=print, full=False) -> int:
    """Solve the shipped problems and write the report. By default the cases marked ``slow = true``
    in their ``[published]`` table are listed but not run (``full`` runs them), and the exact optimum
    of a file marked ``exact_slow = true`` is not computed; ``quick`` also skips the exact
    (indirect) optimum beside each direct result."""
    files = sorted(problems.glob("*.toml"))
    if only:
        files = [f for f in files if f.stem in only]
    if not files:
        say(f"lowthrust: no problem files in {problems}")
        return 2
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for f in files:
        if not full and not only:
            try:
                if load_problem(f).published.get("slow", False):
                    rows.append({"case": f.stem, "verdict": "slow case: run with --full or --only"})
                    continue
            except ProblemError:
                pass
        rows.append(run_case(f, out, say=say, exact=not quick, full=full))
    text = "# lowthrust reproduction report\n\n" + table(rows) + "\n"
    extras = [(r["case"], e) for r in rows for e in r.get("extra_rows", [])]
    if extras:
        text += "\n## Details\n\n" + "\n".join(f"- {c}: {e}" for c, e in extras) + "\n"
    (out / "report.md").write_text(text)
    say("")
    say(text)
    say(f"wrote {out / 'report.md'}")
    failed = [r for r in rows if r.get("verdict", "").startswith(("NOT CONVERGED", "error", "bad", "converged but"))]
    return 1 if failed else 0
