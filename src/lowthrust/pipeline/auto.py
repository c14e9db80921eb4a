"""``auto``, the default method: the best verified answer that lowthrust's methods find.

The stages, each run through `lowthrust.pipeline.run` (so each keeps its own chain: the guidance
flight where a direct start is missing, the longitude form, the multi-start of a rendezvous):

1. **direct**: the MLM. It converges from the starts lowthrust builds itself and gives the
   optimum of its control grid, with the discrete adjoint as a costate estimate.
2. **indirect**, wherever its family supports the problem (`lowthrust.indirect.supports`), from
   the direct answer (its costates are handed over as the ``init``; a family that cannot use them
   takes its own starts), with its revolution / end search. Skipped with ``[solver.auto]
   indirect = false``. It has a time budget (``indirect_time_factor`` times the direct stage's
   processor time, at least ``indirect_min_seconds`` of it) when the direct answer is verified: a
   stage that runs past it is stopped where it next reports progress (`budgeted`), and the direct
   answer stands. Without a verified direct answer the indirect stage runs to its own end, unless the
   direct one stopped at a stationary miss (the target probably out of reach: its message says so).

Every stage's answer is re-flown (`verify_solution`) and kept as a candidate. A candidate is
*verified* when its re-flight agrees with it (objective within `OBJECTIVE_TOL`, terminal
conditions within `TARGET_TOL`, the control inside its bounds, a fixed end met). The answer is
the verified candidate with the best objective among the converged ones (all objectives are
minimised), else the best verified one, else the direct one; the others are written beside it
(``solution_2.json``, ...). A stage that raises (anything but bad input) is recorded with its
error and the earlier candidates stand: nothing converged is lost to a later stage.

``extra["auto"]`` records every stage (status, objective, verified or why not, seconds), which
won, and the evidence a user can check: the direct grid optimum against the exact extremal
(their relative difference) and the indirect method's search over the end (the revolutions
scanned and the minima found).
"""

from __future__ import annotations

import math
import time

from .._base import NoAnswer, ProblemError, StageBudgetSpent
from ..problem import Problem
from ..solution import Solution, verify_solution

#: a candidate is verified when its re-flight agrees this well (the shared verifier's defaults)
OBJECTIVE_TOL = 1e-6
TARGET_TOL = 1e-6


def why_not_verified(sol: Solution) -> str:
    """Empty when ``sol``'s re-flight confirms it (module docstring), else the reason."""
    v = sol.verification or {}
    if not v:
        return "not re-flown"
    if not v.get("ok"):
        return f"the re-flight failed: {v.get('message', '')}"
    if not v.get("end_ok", True):
        return f"it ends at {sol.independent['end']:.9g}, not at the file's fixed end {v.get('fixed_end'):.9g}"
    if v.get("objective_rel_diff", 1.0) > OBJECTIVE_TOL:
        return f"the re-flown objective differs by {v['objective_rel_diff']:.1e} (relative)"
    if v.get("max_target_residual", 1.0) > TARGET_TOL:
        return f"the re-flown terminal residual is {v['max_target_residual']:.1e}"
    if not v.get("control_bound_ok", True):
        return f"the control exceeds its bound (|u| = {v.get('max_control_norm', float('nan')):.6g})"
    return ""


def _record(stage: str, sol: Solution | None, seconds: float, error: str = "") -> dict:
    if sol is None:
        return {"stage": stage, "status": "failed", "error": error, "seconds": seconds, "verified": False}
    why = why_not_verified(sol)
    return {"stage": stage, "method": sol.method, "status": str(sol.status), "objective": sol.objective["value"],
            "verified": not why, **({"not_verified": why} if why else {}), "seconds": seconds,
            "iterations": sol.iterations, "message": sol.message}


def choose(candidates: list[tuple[str, Solution]]) -> int:
    """Index of the answer among ``(stage, solution)`` candidates (module docstring)."""
    verified = [i for i, (_, s) in enumerate(candidates) if not why_not_verified(s)]
    converged = [i for i in verified if candidates[i][1].converged]
    pool = converged or verified
    if not pool:
        return 0
    return min(pool, key=lambda i: float(candidates[i][1].objective["value"]))


def budgeted(progress, seconds: float):
    """``progress`` that raises `StageBudgetSpent` after ``seconds`` of this process's processor
    time (inf: never); its ``without_budget`` is ``progress`` that never raises
    (`lowthrust._base.without_budget`: a chain's finish from a converged path is not a search in
    vain). Processor time, not the wall clock: a machine busy with other work stretches the wall
    clock and would stop the stage earlier in its work, so the answer would depend on the load (a
    test run on both cores made the 2033-03-01 Earth -> Mars rendezvous miss its bang-bang answer)."""
    deadline = time.process_time() + seconds

    def plain(*a):
        if progress is not None:
            progress(*a)

    def say(*a):
        plain(*a)
        if time.process_time() > deadline:
            raise StageBudgetSpent(f"its time budget of {seconds:.0f} s of processor time is spent ([solver.auto] "
                                   "indirect_time_factor, indirect_min_seconds)")

    say.without_budget = plain
    return say


def _stage(label, fn, say, records):
    """Run one stage and append its record to ``records``: its verified solution, or None when it
    failed (a crash is recorded, not raised; bad input is raised: it is the user's, and every stage
    would meet it)."""
    t, c = time.perf_counter(), time.process_time()
    try:
        sol = fn()
        if not sol.verification:
            sol = sol.with_(verification=verify_solution(sol))
    except (ProblemError, KeyboardInterrupt):
        raise
    except StageBudgetSpent as exc:
        rec = _record(label, None, time.perf_counter() - t, str(exc))
        rec["status"] = "stopped"
        say(f"auto: the {label} stage stopped: {exc}; the earlier candidates stand")
        records.append(rec)
        return None
    except Exception as exc:  # noqa: BLE001 - a stage that fails hands back the earlier candidates
        rec = _record(label, None, time.perf_counter() - t, f"{type(exc).__name__}: {exc}")
        say(f"auto: the {label} stage failed ({rec['error']}); the earlier candidates stand")
        records.append(rec)
        return None
    rec = _record(label, sol, time.perf_counter() - t)
    rec["cpu_seconds"] = time.process_time() - c
    records.append(rec)
    say(f"auto: {label}: {sol.status}, {sol.objective['name']} = {sol.objective['value']:.10g}, "
        + ("verified" if rec["verified"] else f"not verified ({rec['not_verified']})")
        + f", {rec['seconds']:.1f} s")
    return sol


def evidence(candidates: list[tuple[str, Solution]]) -> dict:
    """What a user can check of the answer's optimality: the direct grid optimum against the exact
    extremal, and the indirect method's search over the end."""
    out = {}
    by = dict(candidates)
    d, i = by.get("direct"), by.get("indirect")
    if d is not None and i is not None and d.converged and i.converged:
        jd, ji = float(d.objective["value"]), float(i.objective["value"])
        out["direct_minus_indirect_relative"] = (jd - ji) / max(abs(ji), 1e-300)
    search = (i.extra.get("global_search") if i is not None else None) or {}
    minima = [r for r in search.get("stationary", []) if r.get("kind") == "minimum"]
    if search.get("stationary"):
        revs = [r["revolutions"] for r in search["stationary"]]
        out["end_search"] = {"revolutions_scanned": [min(revs), max(revs)], "minima": len(minima),
                             "stationary_points": len(search["stationary"])}
        if search.get("edge"):
            out["end_search"]["edge"] = search["edge"]
    return out


def solve_auto(problem: Problem, init: Solution | None, progress, run, **options) -> Solution:
    """The stages of the module docstring; ``run(problem, method, init, progress, **options)``
    solves by one method through its chain (`lowthrust.pipeline.run`)."""
    from .. import solvers

    say = progress or (lambda *a: None)
    own, by_stage = split_options(problem, options)
    opts = problem.options("auto", own)
    t0 = time.perf_counter()
    records: list[dict] = []
    candidates: list[tuple[str, Solution]] = []
    direct_ok = solvers.available(problem, "mlm")
    indirect_ok = solvers.available(problem, "indirect")
    if direct_ok:
        say("auto: stage 1, the direct method (MLM)")
        sol = _stage("direct", lambda: run(problem, "mlm", init, progress, **by_stage["mlm"]), say, records)
        if sol is not None:
            candidates.append(("direct", sol))
    if indirect_ok and opts["indirect"]:
        direct = candidates[0][1] if candidates else None
        spent = sum(r.get("cpu_seconds", 0.0) for r in records)
        # a budget beside a verified direct answer, or one whose miss is stationary (the target
        # probably out of reach: the indirect stage's multi-start ran 20 min in vain on such a one);
        # otherwise the indirect stage is the only chance of an answer and runs to its own end
        bounded = any(r["stage"] == "direct" and r["verified"] for r in records) or (
            direct is not None and "out_of_reach" in direct.extra)
        budget = max(opts["indirect_min_seconds"], opts["indirect_time_factor"] * spent) if bounded else math.inf
        for start, whence in indirect_starts(problem, init, direct):
            say("auto: stage 2, the indirect method" + whence)
            sol = _stage("indirect", lambda s=start: run(problem, "indirect", s, budgeted(progress, budget),
                                                         **by_stage["indirect"]), say, records)
            if sol is not None:
                candidates.append(("indirect", sol))
                if sol.converged:
                    break
    elif not indirect_ok:
        records.append({"stage": "indirect", "status": "not run", "verified": False,
                        "message": indirect_gap(problem)})
        say(f"auto: no indirect stage: {records[-1]['message']}")
    if not candidates:
        raise NoAnswer(f"{problem.path}: every stage of auto failed: "
                       + "; ".join(f"{r['stage']}: {r.get('error', r.get('message', ''))}" for r in records))
    k = choose(candidates)
    stage, best = candidates[k]
    for r in records:
        r["chosen"] = r["stage"] == stage and r.get("objective") == best.objective["value"]
    note = _answer_line(stage, best, candidates)
    say(f"auto: {note}")
    record = {"stages": records, "chosen": stage, "evidence": evidence(candidates), "summary": note}
    # the answer's own other extremals stay with it; the other stages' answers follow them
    rest = [(s, c) for j, (s, c) in enumerate(candidates) if j != k]
    more = (tuple(best.others) + tuple(c.with_(others=()).with_extra(auto_candidate=s) for s, c in rest)
            + tuple(x for _, c in rest for x in c.others))
    return best.with_extra(auto=record).with_(others=more, wall_time=time.perf_counter() - t0,
                                              message=f"{best.message}; {note}" if best.message else note)


def indirect_starts(problem: Problem, init: Solution | None,
                    direct: Solution | None) -> list[tuple[Solution | None, str]]:
    """The starts of auto's indirect stage, in order, each with its words for the progress line:
    an exact indirect minimum-fuel answer of the same flight given as ``init`` (its own costates:
    the answer itself, or a flight of other targets that the indirect method continues to these:
    `indirect.fuel.TargetContinuation`),
    then the direct answer's costates, else ``init`` as it is (the indirect method's own starts)."""
    from ..indirect.fuel import exact_start_for

    starts = []
    # the minimum-fuel chain is the one with a start from exact costates (the other families'
    # answers carry theirs in their own forms, and take the direct answer's estimate); an answer of
    # another flight (a window search's neighbouring departure) would only send the chain to its
    # multi-starts (the launch v-infinity test: 1735 s against 140 s)
    if exact_start_for(init, problem):
        starts.append((init, " from the exact costates of the start given"))
    if direct is not None and "costate_estimate" in direct.extra:
        starts.append((direct, " from the direct answer's costates"))
    return starts or [(init, "")]


def split_options(problem: Problem, options: dict) -> tuple[dict, dict]:
    """Keyword options of ``solve(problem, "auto", **options)``: ``(auto's own, {"mlm": ...,
    "indirect": ...})``, each stage taking the names its ``[solver.*]`` table declares (a name both
    declare goes to both); a name no stage knows raises `ProblemError` naming it."""
    from ..problem import options as options_mod

    own, by_stage = {}, {"mlm": {}, "indirect": {}}
    for key, value in options.items():
        taken = False
        if key in options_mod.AUTO:
            own[key], taken = value, True
        for stage in by_stage:
            if key in (options_mod.schema(stage, problem.model) or {}):
                by_stage[stage][key], taken = value, True
        if not taken:
            raise ProblemError(f"{problem.path} (keyword option)", f"solver.auto.{key}",
                               "no stage of auto has this option (solver.auto, solver.mlm, solver.indirect)")
    return own, by_stage


def _answer_line(stage, best, candidates) -> str:
    rest = [(s, c) for s, c in candidates if c is not best]
    if not rest:
        return f"the answer is the {stage} stage's (the only candidate)"
    parts = []
    for s, c in rest:
        why = why_not_verified(c)
        what = f"{c.objective['value']:.10g}" + (f", {c.status}" if not c.converged else "") + \
            (f", not verified: {why}" if why else "")
        parts.append(f"{s} {what}")
    return f"the answer is the {stage} stage's ({best.objective['value']:.10g}); also: " + "; ".join(parts)


def indirect_gap(problem: Problem) -> str:
    """Why the indirect method does not take ``problem``: the missing piece, named."""
    from ..indirect import missing_piece

    return missing_piece(problem)


__all__ = ["OBJECTIVE_TOL", "TARGET_TOL", "choose", "evidence", "solve_auto", "why_not_verified"]
