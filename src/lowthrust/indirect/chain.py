"""The chain of an indirect solve, run by strategy objects a model family configures (issue 11).

An indirect solve is a chain of three stages; the family supplies each as an object with one
method, and `run_chain` runs them in the same way for every family:

* the **starts** (`Start`, tried in order): ``name`` and ``run(ctx) -> result | None``, a first
  extremal (of whatever problem the path starts on), or ``None`` when this start finds none;
* the **path** (`Path`): ``name`` (its key in the timing) and ``run(ctx, start) -> PathEnd``, a
  continuation from the start's result to where the finish can take over; the `PathEnd` says
  whether it got there and, if not, why;
* the **finish** (`Finish`): ``run(ctx, point) -> Solution``, the path's end made into the
  answer (its own stages, if it times them, go into ``ctx.timing`` too).

``ctx`` is the family's: the runner reads ``ctx.label`` (the prefix of its progress line),
``ctx.timing`` (stage -> seconds: the runner writes ``"start"`` and the path's name),
``ctx.no_start`` (the failure message when no start gives a result) and calls
``ctx.failure(message) -> Solution`` (the family's unsolved answer). The strategies read whatever
else the family put in it (the problem, its options, its scaled BVPs).

The start used is recorded by name in the answer's ``extra["start"]``, a failure after it
included; the runner prints no line of its own but the path's end (its message and time).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Protocol

from ..solution import Solution


class Start(Protocol):
    name: str

    def run(self, ctx) -> Any | None: ...


@dataclasses.dataclass
class PathEnd:
    """Where a path got: ``point`` (the finish's input), ``ok`` (the finish can take over from it),
    ``message`` (what the path did, printed with its time), ``failure`` (why the finish cannot
    take over: the failed answer's message, when not ``ok``)."""

    point: Any
    ok: bool
    message: str
    failure: str = ""


class Path(Protocol):
    name: str

    def run(self, ctx, start) -> PathEnd: ...


class Finish(Protocol):
    def run(self, ctx, point) -> Solution: ...


def run_chain(starts, path: Path, finish: Finish, ctx, say) -> Solution:
    """The first start that gives a result, the path from it, the finish from the path's end;
    ``ctx.failure`` with the stage's reason where a stage fails (module docstring)."""
    t = time.perf_counter()
    start, used = None, None
    for candidate in starts:
        start = candidate.run(ctx)
        if start is not None:
            used = candidate.name
            break
    ctx.timing["start"] = time.perf_counter() - t
    if start is None:
        return ctx.failure(ctx.no_start)
    t = time.perf_counter()
    end = path.run(ctx, start)
    ctx.timing[path.name] = time.perf_counter() - t
    say(f"{ctx.label}: {end.message} ({ctx.timing[path.name]:.1f} s)")
    if not end.ok:
        return ctx.failure(end.failure).with_extra(start=used)
    return finish.run(ctx, end.point).with_extra(start=used)


__all__ = ["Finish", "Path", "PathEnd", "Start", "run_chain"]
