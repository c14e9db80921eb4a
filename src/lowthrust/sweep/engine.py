"""Running a sweep on Dask distributed: an embedded local cluster, or an existing one.

Default: `distributed.LocalCluster` with process workers, one thread each, started with the
``spawn`` method (JAX is never forked) and stopped by the command. ``--scheduler ADDRESS`` connects
to a cluster started with ``dask scheduler`` / ``dask worker`` instead (docs/scale.md).

Each worker keeps a solver process per thread (`worker`, `child`); a case is one Dask task that
hands the case to it under a time limit. The task returns the solution file and its plots as
bytes, so workers need no shared disk; the client writes them, each to a temporary name in the
case's folder then renamed, the solution file last: a folder with a ``solution.json`` is a finished
case and nothing partial ever has that name. A worker lost mid-case (killed, its machine gone)
loses nothing: the scheduler reruns its task on another worker.

On start, every case folder that has a ``solution.json`` is re-verified (on the workers): a file
that solved this very case (same problem and method), converged, and re-flies within tolerance is
a finished case and is skipped; any other case runs. So an interrupted sweep resumes by running
the same command again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import sys
import threading
import time
import types
import uuid
from pathlib import Path

from . import worker as worker_side
from .plan import COLD, Planner
from .results import atomic_write_bytes, write_plots, write_table
from .spec import Sweep

DEFAULT_TIMEOUT = 3600.0  # seconds per attempt of one case

# Dask settings of the embedded cluster (its workers get them from their nanny). Spawned workers,
# never forked; non-daemonic (a worker starts its solver processes). The scheduler's and workers'
# periodic chores are slowed down from their defaults (an event-loop tick every 20 ms, a system
# monitor every 500 ms, work stealing every 100 ms): a sweep's tasks last seconds to hours, and on
# a small machine idle Dask processes otherwise take a noticeable share of the CPU the solvers need.
# Work stealing is off: the engine never queues more cases than there are threads.
QUIET = {"distributed.worker.multiprocessing-method": "spawn",
         "distributed.worker.daemon": False,
         "distributed.scheduler.allowed-failures": 3,
         "distributed.scheduler.work-stealing": False,
         "distributed.admin.tick.interval": "500ms",
         "distributed.admin.tick.limit": "30s",
         "distributed.admin.system-monitor.interval": "5s",
         "distributed.admin.system-monitor.gil.enabled": False,
         "distributed.worker.profile.enabled": False}


# ---------------------------------------------------------------------------------------------
# client side: progress display


def _clock(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


class Progress:
    """One live line on stderr (rewritten in place on a terminal) and one line per case on stdout."""

    def __init__(self, total: int, out=None, err=None):
        self.out, self.err = out or sys.stdout, err or sys.stderr
        self.total = total
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.err, "isatty") and self.err.isatty()
        self.finished_here = 0
        self._shown = False
        self.counts = {}

    def line(self, counts: dict) -> str:
        self.counts = counts
        done, failed, running = counts["done"], counts["failed"], counts["running"]
        remaining = self.total - done - failed
        el = time.perf_counter() - self.t0
        eta = "?" if self.finished_here == 0 else _clock(el / self.finished_here * remaining)
        return (f"sweep: {done}/{self.total} done, {failed} failed, {running} running, {remaining - running} waiting; "
                f"elapsed {_clock(el)}, ETA {eta if remaining else '0m00s'}")

    def show(self, counts: dict):
        text = self.line(counts)
        if self.tty:
            self.err.write("\r\033[K" + text)
            self._shown = True
        else:
            self.err.write(text + "\n")
        self.err.flush()

    def tick(self, counts: dict):
        if self.tty:
            self.show(counts)

    def log(self, msg: str):
        if self.tty and self._shown:
            self.err.write("\r\033[K")
            self.err.flush()
        print(msg, file=self.out, flush=True)

    def close(self):
        if self.tty and self._shown:
            self.err.write("\n")
            self.err.flush()


# ---------------------------------------------------------------------------------------------
# client side: the sweep


@contextlib.contextmanager
def _plain_main():
    """Start processes without re-running ``__main__`` in them.

    ``spawn`` runs the parent's main module again in each new process; for ``lowthrust`` (or
    ``python -m lowthrust.cli``, or pytest) that imports lowthrust and JAX into every Dask worker,
    seconds of CPU and hundreds of MB for nothing: a worker's solves run in its solver process.
    While the embedded cluster starts its workers, ``__main__`` is a blank module."""
    saved = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = saved


def _cluster(workers: int):
    """The embedded cluster: process workers, one thread each, spawned (never forked)."""
    import dask
    from distributed import LocalCluster

    dask.config.set(QUIET)
    with _plain_main():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=logging.ERROR, memory_limit=0)


def _import_outputs(plots: bool):
    """Import what the table and the plots need (run in a thread while the cases run)."""
    try:
        import pyarrow.csv  # noqa: F401
        import pyarrow.parquet  # noqa: F401

        if plots:
            from ..plotting import canvas  # noqa: F401
    except Exception:  # noqa: BLE001  (reported where they are used, in the main thread)
        pass


def expected_sizes(sw, budget: float = 2.0) -> dict[str, float] | None:
    """Each case's expected size, the planner's measure of its work (`Planner._behind`): the
    segments of its control grid up to the end its file guesses (a thrust sweep's low-thrust cases
    fly more revolutions). None, every case alike, when a case cannot say, its guess is a flight
    (``guess_when``: seconds a case) or the guesses take more than ``budget`` seconds in all."""
    from ..flight import end_guess, segment_count
    from ..problem import parse_problem

    t0, out = time.perf_counter(), {}
    for case in sw.cases:
        try:
            problem = parse_problem(sw.case_data(case), str(sw.problem_path), sw.case_text(case))
            out[case.name] = float(max(1, segment_count(problem, end_guess(problem, fly=False))))
        except Exception:  # noqa: BLE001  (a case whose end has no guess: sizes unknown, not an error)
            return None
        if time.perf_counter() - t0 > budget:
            return None
    return out


def pinned_cores(pin: str, workers: int) -> list[int] | None:
    """The cores the embedded cluster's solver processes are pinned to (worker k on core k mod C),
    or None. ``auto`` pins when there are at least as many workers as cores: each core then has a
    solver of its own, and unpinned solvers (XLA's intra-op pool has a thread per core) oversubscribe
    them (on 2 cores the 8-case GEO sweep ran a quarter faster pinned; with fewer workers than cores
    a solver keeps the spare cores, which pinning would take from it: docs/scale.md, measured by
    `benchmarks/sweep_speed.py`)."""
    cpus = sorted(os.sched_getaffinity(0))
    if pin == "yes" or (pin == "auto" and workers >= len(cpus)):
        return cpus
    return None


def _case_dir(out: Path, name: str) -> Path:
    return out / name


def _write_case(out: Path, name: str, resp: dict):
    """A case's files: plots first, the solution file last (each written to a temporary name and
    renamed), then ``case.json`` with the record of its attempts."""
    d = _case_dir(out, name)
    d.mkdir(parents=True, exist_ok=True)
    files = resp.get("files") or {}
    for fname, blob in files.items():
        if fname != "solution.json":
            atomic_write_bytes(d / fname, blob)
    if "solution.json" in files:
        atomic_write_bytes(d / "solution.json", files["solution.json"])


def _record(out: Path, name: str, record: dict):
    atomic_write_bytes(_case_dir(out, name) / "case.json", (json.dumps(record, indent=1, default=str) + "\n").encode())


def run_sweep(sw: Sweep, out: Path, *, method: str, workers: int = 2, scheduler: str | None = None,
              timeout: float | None = None, chains: int | None = None, attempts: int | None = None,
              cold: bool = False, init: Path | None = None, plots: bool = True, seed_at: str | None = None,
              pin_cores: str = "auto", polish: bool | None = None, stdout=None, stderr=None) -> int:
    """Run every case of ``sw`` into ``out``; returns 0 when every case converged, else 1.
    ``pin_cores`` (embedded cluster only, `pinned_cores`): ``"yes"``, ``"no"`` or ``"auto"``.
    ``polish`` (default: the sweep file's, else off): every case again from its solved neighbours'
    answers once all have an outcome, keeping the better (`plan`, `_polish`)."""
    from distributed import Client, as_completed, wait

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clean_partial(out)
    timeout = float(timeout or sw.timeout or DEFAULT_TIMEOUT)
    attempts = int(attempts or sw.attempts or 3)
    polish = bool(sw.polish) if polish is None else bool(polish)
    init_blob = Path(init).read_bytes() if init else None
    seed_source = "init" if init_blob is not None else COLD
    cases = {c.name: c for c in sw.cases}
    hashes = {c.name: sw.case_hash(c, method) for c in sw.cases}
    progress = Progress(len(cases), stdout, stderr)
    t_start = time.perf_counter()
    atomic_write_bytes(out / "sweep.json", (json.dumps({
        "problem": str(sw.problem_path), "method": method, "keys": sw.keys, "values": sw.values,
        "cases": [c.name for c in sw.cases], "cold": cold, "timeout": timeout, "attempts": attempts,
    }, indent=1) + "\n").encode())

    cluster = None
    client = None
    rows: dict[str, dict] = {}
    stop = threading.Event()
    old_handlers = _interrupts_as_flag(stop)
    records: dict[str, dict] = {}
    importer = None
    try:
        if scheduler:
            client = Client(scheduler, timeout="60s")
        else:
            cluster = _cluster(workers)
            client = Client(cluster)
        # the worker side travels by value: a Dask worker process never imports lowthrust (nor JAX)
        import cloudpickle

        cloudpickle.register_pickle_by_value(worker_side)
        cpus = None if scheduler else pinned_cores(pin_cores, workers)
        client.register_plugin(worker_side.SolverPlugin(cpus), name=worker_side.SolverPlugin.name)
        task = worker_side.task_function()

        def submit(req, key, **kw):
            return client.submit(task, req, key=key, pure=False, **kw)

        slot_cache = [0.0, 1]

        def slots() -> int:
            """Threads of the cluster (asked of the scheduler at most every 5 s: workers may come and go)."""
            if time.perf_counter() - slot_cache[0] > 5.0:
                slot_cache[:] = [time.perf_counter(), max(1, sum(client.nthreads().values()))]
            return slot_cache[1]

        n_slots = slots()
        if cold:  # no continuation: every case from the problem file's own guess, all at once
            planner = Planner(sw.cases, chains=len(sw.cases), attempts=1, seed_source=seed_source)
        else:
            planner = Planner(sw.cases, chains=chains or sw.chains or n_slots, attempts=attempts,
                              seed_source=seed_source, seed_at=seed_at or sw.seed_at or "middle",
                              sizes=expected_sizes(sw))
        # the table's and the plots' libraries load while the cases run (the client waits on
        # them): at the end only the writing is left (0.13 s + 0.41 s after the last case before)
        importer = threading.Thread(target=_import_outputs, args=(plots,), daemon=True)
        importer.start()
        where = scheduler or f"a local cluster of {workers} process worker{'s' * (workers > 1)}"
        progress.log(f"sweep: {len(cases)} cases of {sw.problem_path} by {method} on {where} "
                     f"({n_slots} thread{'s' * (n_slots > 1)}); output {out}")

        # resume: every folder with a solution file is re-verified on the workers
        found = [n for n in cases if (_case_dir(out, n) / "solution.json").is_file()]
        if found:
            futs = {}
            for n in found:
                req = {"kind": "verify", "blob": (_case_dir(out, n) / "solution.json").read_bytes(),
                       "hash": hashes[n], "timeout": timeout}
                futs[submit(req, f"verify-{uuid.uuid4().hex[:10]}")] = n
            for fut in as_completed(futs):
                n = futs[fut]
                try:
                    resp = fut.result()
                except Exception as exc:  # noqa: BLE001  (a verification that cannot run: the case reruns)
                    resp = {"ok": False, "message": str(exc)}
                if resp.get("ok"):
                    meta = resp.get("meta") or {}
                    rows[n] = {**_values(sw, cases[n]), **resp["row"], "case": n, "resumed": True,
                               "worker": meta.get("worker"), "source": meta.get("source"),
                               "attempts": meta.get("attempt"), "message": ""}
                    planner.mark_done(n)
                    progress.log(f"{n}: finished before, verified; skipped")
                else:
                    progress.log(f"{n}: its solution.json does not count ({resp.get('message')}); solving it again")

        def request(name, source, attempt):
            case = cases[name]
            return {"kind": "solve", "problem": sw.case_data(case), "path": str(sw.problem_path),
                    "text": sw.case_text(case), "method": method, "case": name,
                    "values": _values(sw, case), "source": source, "attempt": attempt,
                    "hash": hashes[name], "timeout": timeout, "plots": plots,
                    "init": (init_blob if source == "init" else
                             None if source == COLD else (_case_dir(out, source) / "solution.json").read_bytes())}

        inflight: dict = {}
        ac = as_completed()
        last_tick = 0.0
        changed = False
        watch = _WorkerWatch(client)
        while not planner.done():
            if stop.is_set():  # Ctrl-C or SIGTERM, raised here: between Dask calls, never inside one
                raise KeyboardInterrupt
            free = slots() - len(inflight)
            for name, source in planner.next_work(free):
                fut = submit(request(name, source, len(planner.cases[name].tried)), f"case-{uuid.uuid4().hex[:10]}",
                             retries=1)
                inflight[fut] = (name, source, time.perf_counter())
                ac.add(fut)
            if not inflight:
                break  # nothing runs and nothing can start: the planner has recorded the rest as failed
            for line in watch.poll({fut.key: item[0] for fut, item in inflight.items()}):
                progress.log(line)
            if changed:  # after the new cases are started, so that "running" counts them
                progress.show(planner.counts())
                changed = False
            elif time.perf_counter() - last_tick > 1.0:
                progress.tick(planner.counts())
                last_tick = time.perf_counter()
            if not ac.has_ready():
                try:  # block until a case finishes, waking each second to redraw the progress line
                    wait(list(inflight), timeout=1.0, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    pass
            batch = ac.next_batch(block=False)
            if not batch:
                continue
            for fut in batch:
                name, source, t_sub = inflight.pop(fut)
                try:
                    resp = fut.result()
                except Exception as exc:  # noqa: BLE001  (a task Dask gave up on: e.g. workers lost again and again)
                    resp = {"status": "crashed", "message": f"{type(exc).__name__}: {exc}", "worker": "?"}
                status = resp.get("status", "crashed")
                ok = status == "converged"
                rec = records.setdefault(name, {"case": name, "values": _values(sw, cases[name]), "attempts": []})
                rec["attempts"].append({"source": source, "status": status, "message": resp.get("message", ""),
                                        "seconds": resp.get("seconds"), "worker": resp.get("worker"),
                                        "peak_rss_mb": resp.get("peak_rss_mb"),
                                        "cpu_seconds": resp.get("cpu_seconds"),
                                        "programs_compiled": resp.get("programs_compiled"),
                                        "programs_from_cache": resp.get("programs_from_cache")})
                _write_case(out, name, resp)
                state = planner.finished(name, ok)
                progress.finished_here += state != "pending"
                row = _row(sw, cases[name], name, resp, status, source, rec, watch)
                if watch.lost_by_case.get(name):
                    rec["workers_lost"] = watch.lost_by_case[name]
                row["case_seconds"] = sum(a.get("seconds") or 0.0 for a in rec["attempts"])
                rows[name] = row
                rec.update(status=status if state != "pending" else "retrying", message=resp.get("message", ""))
                if state != "pending":
                    if "files" not in resp or not resp["files"]:
                        stale = _case_dir(out, name) / "solution.json"
                        if stale.exists():
                            stale.unlink()  # a solution of an earlier run that no longer stands
                    _record(out, name, rec)
                progress.log(_case_line(name, source, resp, state))
                changed = True
        if changed:
            progress.show(planner.counts())
        if stop.is_set():  # interrupted as the last case came in: still an interrupt
            raise KeyboardInterrupt
        if polish and not cold and len(cases) > 1:
            _polish(planner, rows, records, request, submit, slots, stop, watch, progress, out, sw, cases)
        for name in planner.unfinished():
            rows.setdefault(name, {**_values(sw, cases[name]), "case": name, "status": "not_run"})
    finally:
        for signum, handler in old_handlers.items():
            signal.signal(signum, handler)
        progress.close()
        try:
            if client is not None:
                client.close(timeout=20)
        except Exception:  # noqa: BLE001  (closing a client that lost its scheduler)
            pass
        try:
            if cluster is not None:
                cluster.close(timeout=30)
        except Exception:  # noqa: BLE001
            pass
        if importer is not None:
            importer.join()
        if rows:
            ordered = [rows[c.name] for c in sw.cases if c.name in rows]
            for r in ordered:
                if "case_seconds" not in r:
                    r["case_seconds"] = None
            write_table(ordered, sw.keys, out)
            if plots:
                write_plots(ordered, sw.keys, sw.values, sw.base, out)

    ordered = [rows[c.name] for c in sw.cases if c.name in rows]
    bad = [r for r in ordered if r["status"] != "converged"]
    el = time.perf_counter() - t_start
    progress.log(f"sweep: {len(ordered) - len(bad)} of {len(cases)} cases converged and verified"
                 + (f"; not converged: {', '.join(r['case'] + ' (' + r['status'] + ')' for r in bad)}" if bad else "")
                 + f"; {_clock(el)}; table {out / 'results.parquet'} and {out / 'results.csv'}")
    return 0 if not bad else 1


def _row(sw, case, name, resp, status, source, rec, watch) -> dict:
    """The table's row of a case after an attempt (the main pass and the polish alike)."""
    row = {**_values(sw, case), **(resp.get("row") or {}), "case": name, "status": status,
           "worker": resp.get("worker"), "source": source, "attempts": len(rec["attempts"]),
           "workers_lost": watch.lost_by_case.get(name, 0), "resumed": False, "message": resp.get("message", "")}
    row["wall_time"] = resp.get("seconds") if row.get("wall_time") is None else row["wall_time"]
    return row


def _polish(planner, rows, records, request, submit, slots, stop, watch, progress, out, sw, cases):
    """The polish (`plan`): every case solved again from its solved neighbours' answers along each
    key, an answer kept only when it is converged, verified and lower; an improved case is a new
    start for its neighbours. An attempt that does not improve changes nothing on disk."""
    from distributed import as_completed, wait

    planner.start_polish({n: r["objective"] for n, r in rows.items()
                          if r.get("status") == "converged" and r.get("objective") is not None})
    progress.log("sweep: polish: each case again from its solved neighbours' answers (one step along one key), "
                 "keeping the better")
    inflight: dict = {}
    ac = as_completed()
    tried = kept = 0
    gains: list[tuple[float, str]] = []
    while True:
        if stop.is_set():
            raise KeyboardInterrupt
        for name, source, _version in planner.polish_work(slots() - len(inflight)):
            st = planner.cases[name]
            fut = submit(request(name, source, len(st.tried) + st.polish_attempts), f"polish-{uuid.uuid4().hex[:10]}",
                         retries=1)
            inflight[fut] = (name, source)
            ac.add(fut)
        if not inflight:
            break
        for line in watch.poll({fut.key: item[0] for fut, item in inflight.items()}):
            progress.log(line)
        if not ac.has_ready():
            try:
                wait(list(inflight), timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
        for fut in ac.next_batch(block=False):
            name, source = inflight.pop(fut)
            try:
                resp = fut.result()
            except Exception as exc:  # noqa: BLE001  (a polish attempt Dask gave up on: the case keeps its answer)
                resp = {"status": "crashed", "message": f"{type(exc).__name__}: {exc}", "worker": "?"}
            status = resp.get("status", "crashed")
            row_new = resp.get("row") or {}
            old = planner.objective.get(name)
            better = planner.polished(name, status == "converged", row_new.get("objective"))
            tried += 1
            rec = records.setdefault(name, {"case": name, "values": _values(sw, cases[name]), "attempts": []})
            rec["attempts"].append({"source": source, "polish": True, "kept": better, "status": status,
                                    "objective": row_new.get("objective"), "message": resp.get("message", ""),
                                    "seconds": resp.get("seconds"), "worker": resp.get("worker")})
            name_obj = row_new.get("objective_name", "objective")
            if better:
                kept += 1
                _write_case(out, name, resp)
                row = _row(sw, cases[name], name, resp, status, source, rec, watch)
                rec.update(status=status, message=resp.get("message", ""))
                if old is not None:
                    gains.append(((old - row_new["objective"]) / max(abs(old), 1e-300), name))
                    line = f"{name}: polish from {source}: {name_obj} {old:.10g} -> {row_new['objective']:.10g}, kept"
                else:
                    line = f"{name}: polish from {source}: converged ({name_obj} = {row_new['objective']:.10g}), kept"
            else:
                row = rows[name]
                why = (f"{name_obj} = {row_new['objective']:.10g}, no lower" if status == "converged"
                       and row_new.get("objective") is not None else status)
                line = f"{name}: polish from {source}: {why}; keeps its answer"
            row["case_seconds"] = sum(a.get("seconds") or 0.0 for a in rec["attempts"])
            rows[name] = row
            _record(out, name, rec)
            progress.log(line)
    best = max(gains, default=None)
    progress.log(f"sweep: polish: {tried} re-solves, {kept} kept"
                 + (f" (largest gain {100 * best[0]:.3g} %: {best[1]})" if best else ""))


class _WorkerWatch:
    """Workers that leave the cluster while cases run on them (killed, their machine gone): Dask
    reruns such a case elsewhere by itself, silently; this says so in the output and counts it per
    case (the table's ``workers_lost``). Asks the scheduler at most every `EVERY` seconds."""

    EVERY = 2.0

    def __init__(self, client):
        self.client = client
        self.known: set = set()
        self.processing: dict = {}
        self.lost_by_case: dict = {}
        self.t = 0.0

    def poll(self, running: dict) -> list[str]:
        """``running``: future key -> case name. Returns the lines to print."""
        if time.perf_counter() - self.t < self.EVERY:
            return []
        self.t = time.perf_counter()
        try:
            workers = set(self.client.scheduler_info().get("workers", {}))
            processing = {w: set(keys) for w, keys in self.client.processing().items()}
        except Exception:  # noqa: BLE001  (a scheduler that does not answer now: asked again later)
            return []
        lines = []
        for gone in sorted(self.known - workers):
            cases = sorted(running[k] for k in self.processing.get(gone, ()) if k in running)
            for name in cases:
                self.lost_by_case[name] = self.lost_by_case.get(name, 0) + 1
            lines.append(f"sweep: worker {gone} lost" + (f"; Dask reruns {', '.join(cases)} on another worker"
                                                         if cases else " (it was running no case)"))
        for new in sorted(workers - self.known) if self.known else ():
            lines.append(f"sweep: worker {new} joined")
        self.known, self.processing = workers, processing
        return lines


def _interrupts_as_flag(stop: threading.Event) -> dict:
    """Ctrl-C (SIGINT) and SIGTERM (a batch system stopping the job, ``kill``) set ``stop``; the
    main loop raises KeyboardInterrupt at its next turn (within a second), so the cluster is closed
    and what finished is in the table. A KeyboardInterrupt raised by the signal itself could land
    inside the Dask client's waits, which absorbed it (the sweep then ran on to the end). Returns
    the previous handlers (none outside the main thread, where signals cannot be handled)."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(signum, frame):
        stop.set()

    return {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}


def _values(sw: Sweep, case) -> dict:
    return dict(zip(sw.keys, case.values))


def _case_line(name: str, source: str, resp: dict, state: str) -> str:
    status = resp.get("status", "crashed")
    src = "cold" if source == COLD else ("from --init" if source == "init" else f"from {source}")
    row = resp.get("row") or {}
    parts = [f"{name}: {status} ({src}"]
    if row.get("objective") is not None:
        parts.append(f"; {row['objective_name']} = {row['objective']:.10g}, {row.get('iterations')} iterations")
    parts.append(f"; {resp.get('seconds', float('nan')):.1f} s on {resp.get('worker', '?')})")
    line = "".join(parts)
    if status != "converged" and resp.get("message"):
        line += f": {resp['message']}"
    if state == "pending":
        line += "; will retry from another start"
    return line


def clean_partial(out: Path):
    """Remove temporary files a killed run left (names starting with '.' and holding '.tmp-')."""
    for p in Path(out).glob("*/.*.tmp-*"):
        try:
            p.unlink()
        except OSError:
            pass


__all__ = ["DEFAULT_TIMEOUT", "Progress", "clean_partial", "run_sweep"]
