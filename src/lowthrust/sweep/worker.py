"""The worker side of a sweep: each Dask worker's solver processes and the task that uses them.

Each worker keeps one solver process (`child`) per thread, started when the worker starts (by
`SolverPlugin`) so that it imports lowthrust while the worker waits for work. A case is one task,
`run_on_child`, that hands the case to that process and waits at most the case's time limit:
past it the process is killed, a fresh one started, and the case recorded as ``timeout``; a
solver process that dies is recorded as ``crashed``.

This module imports nothing of lowthrust, and the engine ships it to the workers by value
(``cloudpickle.register_pickle_by_value``): a Dask worker process never imports lowthrust or JAX
(importing lowthrust costs seconds of CPU and hundreds of MB per process); only its solver
processes do, once each. The pool of solver processes is kept on the `distributed.Worker` object,
which the plugin and the task (each unpickled on its own) share.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from multiprocessing.connection import Connection
from pathlib import Path

from distributed import WorkerPlugin

START_TIMEOUT = 300.0  # seconds for a solver process to import lowthrust and say it is ready
CPU_VARIABLE = "LOWTHRUST_SOLVER_CPU"  # the core a pinned solver process runs on (child.py reads it)


class ChildDied(RuntimeError):
    pass


class Child:
    """One solver process (``python -m lowthrust.sweep.child``) and its two pipes."""

    def __init__(self, cpu: int | None = None):
        self.log = tempfile.NamedTemporaryFile(prefix="lowthrust-solver-", suffix=".log", delete=False)
        env = dict(os.environ) if cpu is None else {**os.environ, CPU_VARIABLE: str(cpu)}
        self.proc = subprocess.Popen([sys.executable, "-m", "lowthrust.sweep.child"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.log, close_fds=True, env=env)
        self.tx = Connection(os.dup(self.proc.stdin.fileno()), readable=False)
        self.rx = Connection(os.dup(self.proc.stdout.fileno()), writable=False)
        self.ready = False

    def _recv(self, timeout: float | None):
        if not self.rx.poll(timeout):
            raise TimeoutError
        try:
            return self.rx.recv()
        except (EOFError, OSError):
            raise ChildDied(self._death()) from None

    def _death(self) -> str:
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        why = f"signal {-code}" if code is not None and code < 0 else f"exit status {code}"
        tail = ""
        try:
            lines = Path(self.log.name).read_text(errors="replace").strip().splitlines()
            tail = lines[-1] if lines else ""
        except OSError:
            pass
        return f"the solver process died ({why})" + (f": {tail}" if tail else "")

    def wait_ready(self):
        if not self.ready:
            try:
                msg = self._recv(START_TIMEOUT)
            except TimeoutError:
                raise ChildDied(f"the solver process did not start within {START_TIMEOUT:g} s") from None
            self.ready = bool(msg.get("ready"))

    def call(self, req: dict, timeout: float | None) -> dict:
        """Send one request and wait for its answer (`TimeoutError` past ``timeout`` seconds)."""
        self.wait_ready()
        try:
            self.tx.send(req)
        except (BrokenPipeError, OSError):
            raise ChildDied(self._death()) from None
        return self._recv(timeout)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self):
        for c in (self.tx, self.rx):
            try:
                c.close()
            except OSError:
                pass
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        try:
            os.unlink(self.log.name)
        except OSError:
            pass


class Pool:
    """The idle solver processes of one worker process."""

    def __init__(self, cpu: int | None = None):
        self.idle: deque = deque()
        self.lock = threading.Lock()
        self.cpu = cpu  # the core its solver processes are pinned to (None: the machine's cores)

    def take(self) -> Child:
        with self.lock:
            while self.idle:
                c = self.idle.popleft()
                if c.alive():
                    return c
                c.kill()
        return Child(self.cpu)

    def give(self, c: Child):
        with self.lock:
            self.idle.append(c)

    def prestart(self, n: int):
        """Start solver processes until ``n`` are idle (they import lowthrust meanwhile)."""
        with self.lock:
            missing = n - len(self.idle)
        for _ in range(max(0, missing)):
            self.give(Child(self.cpu))

    def shutdown(self):
        with self.lock:
            while self.idle:
                self.idle.popleft().kill()


def _current():
    """(this worker's pool of solver processes, this worker's name); no module-level state, since
    this module is shipped by value (each unpickled copy has globals of its own)."""
    from distributed import get_worker

    w = get_worker()
    pool = getattr(w, "_lowthrust_pool", None)
    if pool is None:
        pool = w._lowthrust_pool = Pool()
    name = str(w.name) if str(w.name) != str(w.address) else str(w.address).replace("tcp://", "")
    return pool, name


class SolverPlugin(WorkerPlugin):
    """Starts each worker's solver processes with the worker and ends them with it. With ``cpus``
    (the embedded cluster's ``--pin-cores``), worker number k's solver process runs on core
    ``cpus[k % len(cpus)]`` alone: one core a case, as on a cluster node with a worker per core
    (unpinned, XLA's intra-op threads let one solve use about 1.3 cores when it can have them)."""

    name = "lowthrust-solver"

    def __init__(self, cpus: list[int] | None = None):
        self.cpus = list(cpus) if cpus else None

    def setup(self, worker):
        pool = getattr(worker, "_lowthrust_pool", None)
        if pool is None:
            cpu = None
            if self.cpus and isinstance(worker.name, int):
                cpu = self.cpus[worker.name % len(self.cpus)]
            pool = worker._lowthrust_pool = Pool(cpu)
        pool.prestart(max(1, int(getattr(worker.state, "nthreads", 1) or 1)))

    def teardown(self, worker):
        pool = getattr(worker, "_lowthrust_pool", None)
        if pool is not None:
            pool.shutdown()


def run_on_child(req: dict, pool: Pool | None = None) -> dict:
    """A Dask task: one request to this worker's solver process, at most ``req["timeout"]`` seconds.
    Outside a worker (tests), give the ``pool`` to take the solver process from."""
    pool, name = (pool, "local") if pool is not None else _current()
    req = {**req, "worker": name}
    t0 = time.perf_counter()
    child = pool.take()
    try:
        resp = child.call(req, req.get("timeout"))
    except TimeoutError:
        child.kill()
        pool.give(Child(pool.cpu))  # a fresh process for the next case (it imports while the worker is idle)
        limit = req.get("timeout")
        return {"status": "timeout", "ok": False, "message": f"no result within the limit of {limit:g} s; stopped",
                "seconds": time.perf_counter() - t0, "worker": name}
    except ChildDied as exc:
        child.kill()
        return {"status": "crashed", "ok": False, "message": str(exc), "seconds": time.perf_counter() - t0,
                "worker": name}
    pool.give(child)
    resp.setdefault("seconds", time.perf_counter() - t0)
    resp["worker"] = name
    return resp


def task_function():
    """`run_on_child` wrapped in a local function: plain pickle cannot name it, so Dask pickles
    each task with cloudpickle, by value (with this module registered by value), and a worker
    never imports this module or lowthrust. (A function scattered once would be re-pickled by
    name when one worker hands it to another, and importing it would import lowthrust.)"""

    def run_case(req: dict) -> dict:
        return run_on_child(req)

    return run_case
