"""The chain of an indirect solve, run by strategy objects a model family configures (issue 11).

An indirect solve is a chain of three kinds of stage; the family supplies each as an object with
one method, and `run_chain` runs them in the same way for every family:

* the **starts** (`Start`, tried in order): ``name`` and ``run(ctx) -> result | None``, a first
  extremal (of whatever problem the path starts on), or ``None`` when this start finds none;
* the **paths** (`Path`, run in turn, each from the one before's end): ``name`` (its key in the
  timing) and ``run(ctx, point) -> PathEnd``, a continuation or a search from the start's result
  towards where the finish can take over; the `PathEnd` says whether it got there and, if not,
  why, or that it had nothing to do (``skipped``: no line, no time);
* the **finish** (`Finish`): ``run(ctx, point) -> Solution``, the path's end made into the
  answer (its own stages, if it times them, go into ``ctx.timing`` too).

``ctx`` is the family's: the runner reads ``ctx.label`` (the prefix of its progress line),
``ctx.timing`` (stage -> seconds: the runner writes ``"start"`` and each path's name),
``ctx.no_start`` (the failure message when no start gives a result; a start may set it to say
why it found none) and calls
``ctx.failure(message) -> Solution`` (the family's unsolved answer). The strategies read whatever
else the family put in it (the problem, its options, its scaled BVPs).

The start used is recorded by name in the answer's ``extra["start"]``, a failure after it
included; the runner prints no line of its own but each path's end (its message and time).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Protocol

from .._base import without_budget
from ..solution import Solution


class Start(Protocol):
    name: str

    def run(self, ctx) -> Any | None: ...


@dataclasses.dataclass
class PathEnd:
    """Where a path got: ``point`` (the finish's input), ``ok`` (the finish can take over from it),
    ``message`` (what the path did, printed with its time), ``failure`` (why the finish cannot
    take over: the failed answer's message, when not ``ok``), ``skipped`` (the path had nothing to
    do from this point: ``point`` is its input)."""

    point: Any
    ok: bool
    message: str
    failure: str = ""
    skipped: bool = False


class Path(Protocol):
    name: str

    def run(self, ctx, start) -> PathEnd: ...


class Finish(Protocol):
    def run(self, ctx, point) -> Solution: ...


def run_chain(starts, paths, finish: Finish, ctx, say) -> Solution:
    """The first start that gives a result, the paths from it in turn, the finish from the last
    path's end; ``ctx.failure`` with the stage's reason where a stage fails (module docstring)."""
    t = time.perf_counter()
    point, used = None, None
    for candidate in starts:
        point = candidate.run(ctx)
        if point is not None:
            used = candidate.name
            break
    ctx.timing["start"] = time.perf_counter() - t
    if point is None:
        return ctx.failure(ctx.no_start)
    for path in paths:
        t = time.perf_counter()
        end = path.run(ctx, point)
        if end.skipped:
            continue
        ctx.timing[path.name] = ctx.timing.get(path.name, 0.0) + time.perf_counter() - t
        say(f"{ctx.label}: {end.message} ({ctx.timing[path.name]:.1f} s)")
        if not end.ok:
            return ctx.failure(end.failure).with_extra(start=used)
        point = end.point
    if hasattr(ctx, "say"):  # from here the answer is made, not searched for: no time budget stops it
        ctx.say = without_budget(ctx.say)
    return finish.run(ctx, point).with_extra(start=used)


__all__ = ["Finish", "Path", "PathEnd", "Start", "run_chain"]
