"""The solver process a sweep worker keeps: ``python -m lowthrust.sweep.child``.

Why a process of its own: a case must be stoppable at its time limit and a crash of the solver
(a segfault, running out of memory) must not take the Dask worker down. The worker starts this
process once (``exec``, never a fork of a process that holds JAX), it imports lowthrust and the
solvers once, and then solves case after case sent to it; its compiled functions stay in memory
and the persistent compilation cache on disk is shared by all of them. When a case runs past its
limit the worker kills this process and starts a fresh one.

Protocol: pickled dictionaries over stdin/stdout (`multiprocessing.connection.Connection` framing);
anything else the solvers print goes to stderr. Requests: ``{"kind": "solve", ...}`` (see
`solve_request`) and ``{"kind": "verify", ...}`` (a finished case's file, re-verified on resume).
The process exits when its stdin closes or its parent is gone.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import replace
from multiprocessing.connection import Connection
from pathlib import Path


def _watch_parent(parent: int):
    """Exit when the worker that started this process is gone (killed workers leave no orphans)."""
    while True:
        if os.getppid() != parent:
            os._exit(0)
        time.sleep(1.0)


class _PeakMemory:
    """Peak resident memory of this process while a case runs (sampled every 50 ms), and the CPU
    time it used."""

    def __init__(self):
        import psutil

        self.proc = psutil.Process()
        self.peak = 0
        self._stop = threading.Event()

    def __enter__(self):
        self.peak = self.proc.memory_info().rss
        self.cpu0 = self.proc.cpu_times()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()
        return self

    def _run(self):
        while not self._stop.wait(0.05):
            self.peak = max(self.peak, self.proc.memory_info().rss)

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self.peak = max(self.peak, self.proc.memory_info().rss)
        c1 = self.proc.cpu_times()
        # CPU seconds of every thread of this process (JAX's included): the case's work, however
        # busy the machine is with other jobs
        self.cpu = (c1.user - self.cpu0.user) + (c1.system - self.cpu0.system)

    @property
    def mb(self) -> float:
        return self.peak / 2**20


def _programs_since(before: dict) -> dict:
    """The XLA programs this process made since ``before`` (`lowthrust._aot.counts`): compiled (not
    found on disk) and loaded from disk (JAX's persistent cache, or lowthrust's kept executables).
    A sweep whose cases keep compiling shows it here (a cache that is not hit, or a structure that
    changes from case to case)."""
    from lowthrust import _aot

    now = _aot.counts()

    def grown(key):
        return now.get(key, 0) - before.get(key, 0)

    hits = grown("persistent_cache_hits")
    return {"programs_compiled": grown("xla_compilations") - hits,
            "programs_from_cache": hits + grown("executables_loaded")}


def _warm():
    """Import lowthrust, its solvers and the plotting once, before the first case arrives."""
    import lowthrust  # noqa: F401  (float64 and the compile cache)
    from lowthrust import solvers

    solvers._load_builtin()
    try:
        import lowthrust.plotting  # noqa: F401
    except ImportError:
        pass


def _load(blob: bytes, tmp: Path, name: str):
    from lowthrust.solution import load_solution

    path = tmp / name
    path.write_bytes(blob)
    return load_solution(path)


def solve_request(req: dict) -> dict:
    """Solve one case: parse its problem, start from the given solution (or cold), verify, plot.

    Returns ``status`` and ``message`` always; ``files`` (name -> bytes: the solution file and its
    plots) and ``row`` (the table's numbers) when the solver returned a solution."""
    from lowthrust import _aot
    from lowthrust.problem import ProblemError, parse_problem
    from lowthrust.solvers import solve

    from .results import check_verification, row_from_solution

    t0 = time.perf_counter()
    counts0 = _aot.counts()
    log: list[str] = []
    with tempfile.TemporaryDirectory(prefix="lowthrust-case-") as td:
        tmp = Path(td)
        try:
            problem = parse_problem(req["problem"], req["path"], req["text"])
            init = _load(req["init"], tmp, "init.json") if req.get("init") else None
        except (ProblemError, ValueError) as exc:
            return {"status": "bad_input", "message": " ".join(str(exc).split()),
                    "seconds": time.perf_counter() - t0}
        mem = _PeakMemory()
        try:
            with mem:
                sol = solve(problem, req["method"], init=init, progress=log.append)
        except Exception as exc:  # a solver that raises is a failed case, recorded, never the sweep's end
            kind = "not_flyable" if type(exc).__name__ == "NotFlyable" else "crashed"
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            return {"status": kind, "message": " ".join(last.split()), "log": log[-20:],
                    "seconds": time.perf_counter() - t0, "peak_rss_mb": mem.mb, "cpu_seconds": mem.cpu}
        solve_seconds = time.perf_counter() - t0
        status, message = check_verification(sol)
        meta = {"case": req["case"], "values": req["values"], "source": req["source"], "attempt": req["attempt"],
                "hash": req["hash"], "worker": req.get("worker", ""), "status": status,
                "solve_seconds": solve_seconds, "peak_rss_mb": mem.mb, "cpu_seconds": mem.cpu}
        # other extremals a solver returns under "_others" are not part of a sweep's result
        extra = {k: v for k, v in sol.extra.items() if k != "_others"}
        sol = replace(sol, extra={**extra, "sweep": meta})
        out = tmp / "out"
        out.mkdir()
        if req.get("plots", True):
            from lowthrust.reproduce import write_with_plots

            write_with_plots(sol, out / "solution.json")
        else:
            sol.save(out / "solution.json")
        files = {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}
    row = row_from_solution(sol)
    programs = _programs_since(counts0)  # the solve, its verification and its plots
    row.update(status=status, solve_seconds=solve_seconds, peak_rss_mb=mem.mb, cpu_seconds=mem.cpu, **programs)
    return {"status": status, "message": message or sol.message, "files": files, "row": row, "log": log[-20:],
            "seconds": time.perf_counter() - t0, "peak_rss_mb": mem.mb, "cpu_seconds": mem.cpu,
            "iterations": sol.iterations, **programs}


def verify_request(req: dict) -> dict:
    """Re-verify a finished case's solution file: it counts only if it solved this case (same
    fingerprint), converged, and the re-flight agrees."""
    from lowthrust.solution import verify_solution

    from .results import VERIFY_TOLERANCES, row_from_solution

    with tempfile.TemporaryDirectory(prefix="lowthrust-verify-") as td:
        try:
            sol = _load(req["blob"], Path(td), "solution.json")
        except ValueError as exc:
            return {"ok": False, "message": f"unreadable: {exc}"}
    meta = sol.extra.get("sweep") or {}
    if meta.get("hash") != req["hash"]:
        return {"ok": False, "message": "solved another problem or method (fingerprint differs)"}
    if sol.status != "converged" or meta.get("status", "converged") != "converged":
        return {"ok": False, "message": f"status {meta.get('status', sol.status)}"}
    rep = verify_solution(sol)
    if not rep.get("ok"):
        return {"ok": False, "message": f"re-flight failed: {rep.get('message')}"}
    if rep["objective_rel_diff"] > VERIFY_TOLERANCES["objective"] or \
            rep["max_target_residual"] > VERIFY_TOLERANCES["target"]:
        return {"ok": False, "message": f"re-flight differs: objective {rep['objective_rel_diff']:.1e}, "
                                        f"targets {rep['max_target_residual']:.1e}"}
    row = row_from_solution(replace(sol, verification=rep))
    row.update(status="converged", solve_seconds=meta.get("solve_seconds"), peak_rss_mb=meta.get("peak_rss_mb"),
               cpu_seconds=meta.get("cpu_seconds"))
    return {"ok": True, "row": row, "meta": meta}


def _pin():
    """Run on the one core the worker gave (``LOWTHRUST_SOLVER_CPU``), before JAX starts its
    thread pools (XLA sizes them from the cores this process may use)."""
    cpu = os.environ.get("LOWTHRUST_SOLVER_CPU")
    if cpu:
        os.sched_setaffinity(0, {int(cpu)})


def main():
    _pin()
    parent = os.getppid()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    out_fd = os.dup(1)
    os.dup2(2, 1)  # anything printed goes to stderr; stdout carries the protocol only
    sys.stdout = sys.stderr
    rx = Connection(os.dup(0), writable=False)
    tx = Connection(out_fd, readable=False)
    _warm()
    tx.send({"ready": True, "pid": os.getpid()})
    while True:
        try:
            req = rx.recv()
        except (EOFError, OSError):
            break
        try:
            if req.get("kind") == "verify":
                resp = verify_request(req)
            else:
                resp = solve_request(req)
        except Exception as exc:  # a fault of this process's own: reported, the process lives on
            resp = {"status": "crashed", "ok": False,
                    "message": " ".join(traceback.format_exception_only(type(exc), exc)[-1].split())}
        tx.send(resp)


if __name__ == "__main__":
    main()
