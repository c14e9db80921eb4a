"""The order of a sweep: which case runs next, and from which solved neighbour it starts.

Continuation across the sweep: a case starts from the solution of its nearest solved neighbour,
so the cases must be solved in an order in which neighbours exist. The grid's cases are laid on a
snake path (each key's index runs back and forth, so consecutive cases are grid neighbours) and
the path is cut into ``chains`` blocks; each block's middle case (``seed_at``: or its first or
last, so that the chain runs one way, from the first values of the keys or from the last) is its
seed, solved from the problem file's own guess ("cold"), and the block then grows outward from it, every case starting
from a solved grid neighbour (index distance 1 along every key, the nearest first). With
``chains`` equal to the number of workers, every worker has a chain to follow from the start.

Of the cases ready to start, the one with the most work behind it goes first (`Planner._behind`:
the case and the untouched cases only it leads to, each weighed by its expected size when the
engine knows it, e.g. the segments its file's end rule gives: a low-thrust case of a thrust sweep
flies more revolutions), and of equals the latest to get a solved neighbour: the chain just
extended goes on towards its far end, which waits on every case before it.

A case whose attempt fails is retried, while it has attempts left (``attempts``, default 3), from
another solved neighbour that it has not started from yet, once one exists; its last attempt, or
any attempt when nothing else can run (the sweep has stalled), starts from the farther solved
cases, nearest first, and finally cold. Only then is it recorded as failed. A lost worker is not a
failed attempt (Dask reruns the task elsewhere); a timeout or a crash is.

The polish (``polish``: a porkchop's default): a warm start is a local method's start, and which
neighbour a case starts from depends on the order in which the workers finish (a porkchop cell at
the shortest flight landed 6 % above the same dates' exact optimum from one neighbour, within
0.4 % from another). Once every case has an outcome, each case is solved again from the answer of
every solved neighbour along one key (index distance 1 along exactly one key) that it has not
started from yet, and keeps the better (a lower objective); a case that improves by more than
`POLISH_GAIN` is a new start for its neighbours, until nothing improves so or each case has used
`POLISH_PER_NEIGHBOUR` attempts per neighbour. (Smaller gains are the direct method's stopping
tolerance, not another basin: on the 6 x 5 Earth -> Mars porkchop, passing them on as new starts
took 174 re-solves for 52 gains, most below 1e-4; the gains that matter were 0.4 - 14 %.) The
answer of a case is then the best over its neighbours' answers, whichever order the workers ran in.

The planner is plain bookkeeping (no Dask, no solver): `engine` asks it for work and tells it
what finished, and the tests drive it directly.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

COLD = "cold"
SEED_AT = ("middle", "first", "last")  # where in its block a chain's seed sits (along the snake path)
POLISH_GAIN = 1e-3  # relative: an improvement by more is a new start for the case's neighbours
POLISH_PER_NEIGHBOUR = 2  # a case's polish attempts: at most this many per neighbour along a key
FRONT_LIMIT = 256  # ready cases beyond which the next case is the latest fed, unweighed (`Planner.next_work`)


def snake_order(shape: tuple) -> list[tuple]:
    """Every index tuple of a grid of this shape, consecutive ones adjacent (boustrophedon)."""
    if not shape:
        return [()]
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    out = []
    inner = snake_order(shape[1:])
    for i in range(shape[0]):
        seq = inner if i % 2 == 0 else inner[::-1]
        out.extend((i,) + t for t in seq)
    return out


def _distance(a: tuple, b: tuple) -> float:
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def _adjacent(a: tuple, b: tuple) -> bool:
    return a != b and max(abs(x - y) for x, y in zip(a, b)) <= 1


@dataclass
class CaseState:
    name: str
    index: tuple
    block: int
    state: str = "pending"  # pending | running | done | failed
    tried: list = field(default_factory=list)  # sources started from, in order
    seed: bool = False
    version: int = 0  # how many times the polish improved its answer
    polish_tried: set = field(default_factory=set)  # (source, its version) started from in the polish
    polish_attempts: int = 0


class Planner:
    """Bookkeeping of a sweep's cases: `next_work` hands out (case, source) pairs; `finished`
    records an attempt's outcome. ``source`` is a case name, `COLD`, or ``"init"`` (a given
    solution file) for the seeds when the sweep has one."""

    def __init__(self, cases, chains: int = 1, attempts: int = 3, seed_source: str = COLD, seed_at: str = "middle",
                 sizes: dict[str, float] | None = None):
        self.sizes = dict(sizes or {})  # case -> expected size (its work); absent: 1
        self.cases = {c.name: CaseState(c.name, tuple(c.index), 0) for c in cases}
        self.by_index = {s.index: s for s in self.cases.values()}
        self.attempts = max(1, int(attempts))
        self.seed_source = seed_source
        if seed_at not in SEED_AT:
            raise ValueError(f"seed_at: expected one of {', '.join(SEED_AT)}, got {seed_at!r}")
        self.seed_at = seed_at
        shape = tuple(max(ix[k] for ix in self.by_index) + 1 for k in range(len(next(iter(self.by_index)))))
        path = [ix for ix in snake_order(shape) if ix in self.by_index]
        self.path = [self.by_index[ix].name for ix in path]
        chains = max(1, min(int(chains), len(path)))
        self.blocks: list[list[str]] = []
        for b in range(chains):
            lo, hi = (b * len(path)) // chains, ((b + 1) * len(path)) // chains
            names = [self.by_index[ix].name for ix in path[lo:hi]]
            for n in names:
                self.cases[n].block = b
            self.blocks.append(names)
        self._ready_order = itertools.count()
        self._queued: dict[str, int] = {}  # pending cases that have a neighbour, in the order they got it

    # -- state -----------------------------------------------------------------------------------

    def mark_done(self, name: str):
        """A case already solved (e.g. found finished on resume): a source for its neighbours."""
        self.cases[name].state = "done"
        self._enqueue_neighbours(name)

    def _feeds(self, src: tuple, dst: tuple) -> bool:
        """Whether a solved case at ``src`` is a neighbour ``dst`` starts from: adjacent, and with the
        seeds at the first (last) values, no later (earlier) along any key: chains run one way."""
        if not _adjacent(src, dst):
            return False
        if self.seed_at == "first":
            return all(a <= b for a, b in zip(src, dst))
        if self.seed_at == "last":
            return all(a >= b for a, b in zip(src, dst))
        return True

    def _enqueue_neighbours(self, name):
        me = self.cases[name]
        for other in self._neighbours(me.index):  # in grid order, as the cases
            if other.state == "pending" and other.name not in self._queued and self._feeds(me.index, other.index):
                self._queued[other.name] = next(self._ready_order)

    def solved(self) -> list[str]:
        return [n for n, s in self.cases.items() if s.state == "done"]

    def unfinished(self) -> list[str]:
        return [n for n, s in self.cases.items() if s.state in ("pending", "running")]

    def running(self) -> list[str]:
        return [n for n, s in self.cases.items() if s.state == "running"]

    def counts(self) -> dict:
        out = {"pending": 0, "running": 0, "done": 0, "failed": 0}
        for s in self.cases.values():
            out[s.state] += 1
        return out

    # -- choosing work ---------------------------------------------------------------------------

    def _sources(self, case: CaseState, far: bool) -> list[str]:
        """Solved cases this one has not started from, nearest first (adjacent ones only unless far)."""
        pool = self.cases.values() if far else self._neighbours(case.index)  # a neighbour's 3^d, not every case
        cands = [s for s in pool if s.state == "done" and s.name not in case.tried
                 and (far or self._feeds(s.index, case.index))]
        cands.sort(key=lambda s: (_distance(s.index, case.index), s.name))
        return [s.name for s in cands]

    def _source_for(self, case: CaseState, stalled: bool) -> str | None:
        """Where the case's next attempt starts from; None: wait (or, when stalled, nothing left)."""
        n = len(case.tried)
        if n >= self.attempts:
            return None
        cold_tried = COLD in case.tried or self.seed_source in case.tried
        if n == self.attempts - 1:  # the last attempt: cold if not tried yet, else the nearest untried case
            if not cold_tried:
                return self.seed_source
            far = self._sources(case, far=True)
            return far[0] if far else None
        near = self._sources(case, far=False)
        if near:
            return near[0]
        if not stalled:
            return None  # wait: a neighbour may be solved yet
        far = self._sources(case, far=True)
        if far:
            return far[0]
        return None if cold_tried else self.seed_source

    def _seeds(self, taken) -> list[str]:
        """For every block with nothing solved or running and no case able to start from a
        neighbour, its middle case that has not been tried yet (started from the seed source)."""
        out = []
        for names in self.blocks:
            states = [self.cases[n] for n in names]
            if any(s.state in ("done", "running") or s.name in taken for s in states):
                continue
            pend = [s for s in states if s.state == "pending" and not s.tried]
            if not pend:
                continue
            pick = {"middle": self._middle, "first": lambda seq: seq[0], "last": lambda seq: seq[-1]}[self.seed_at]
            mid = self.cases[pick(names)]
            seed = mid if mid in pend else pick(pend)
            seed.seed = True
            out.append(seed.name)
        return out

    def _middle(self, seq):
        """The case of ``seq`` (consecutive along the path) whose two sides carry the least work
        at most (the larger side's): with equal sizes the middle (the upper of two), with the
        expected sizes of a thrust sweep lower, towards its large low-thrust cases (the GEO sweep's
        first block 1.5 - 6 N: 3 N, the chain to 1.5 N then 3 + 1.5 N, not 4.5 + 3 + 1.5 N)."""
        w = [self.sizes.get(getattr(c, "name", c), 1.0) for c in seq]
        before = [0.0, *itertools.accumulate(w)]  # before[k]: the work ahead of case k
        best = min(range(len(seq)), key=lambda k: (max(before[k], before[-1] - before[k + 1]), -k))
        return seq[best]

    def _split_seed(self, taken) -> str | None:
        """The case that splits the longest run (along the snake path) of cases not started, not
        waiting for a retry and not about to start; None when no run has 2 cases or more (a lone
        case waits for its neighbour instead: a warm start is worth more than an early cold one).
        Where in the run: its middle. With one-way chains (seeds at the first values) the new
        seed is the middle case and its chain grows upward through the run's upper half, while the
        run's lower half stays with the old chain, whose head below it is still running and
        continues into it warm (mirrored for the last values). The old chain keeps ``len // 2``
        cases, as if its head were half done: a run of two keeps its lower case, which would
        otherwise start cold on the idle worker, its upper one then waiting on it while the old
        head's worker, done, idled (the GEO thrust sweep, 2 workers: 4.5 N cold and then 6 N from
        it, the worker that had solved 3 N idle between)."""
        runs, cur = [], []
        for name in self.path:
            s = self.cases[name]
            if s.state == "pending" and not s.tried and name not in self._queued and name not in taken:
                cur.append(name)
            elif cur:
                runs.append(cur)
                cur = []
        if cur:
            runs.append(cur)
        runs = [r for r in runs if len(r) >= 2]
        if not runs:
            return None
        run = max(runs, key=len)  # the first of the longest
        k = len(run) - 1 - len(run) // 2 if self.seed_at == "last" else len(run) // 2  # "last": mirrored
        return run[k]

    def _neighbours(self, index: tuple):
        """The cases adjacent to ``index`` (index distance 1 along every key)."""
        for step in itertools.product((-1, 0, 1), repeat=len(index)):
            other = self.by_index.get(tuple(i + d for i, d in zip(index, step)))
            if other is not None and other.index != index:
                yield other

    def _behind(self, name: str, active: set, cap: int = 32) -> float:
        """The work on the path through ``name``: its own expected size and that of the untouched
        cases only it leads to (up to ``cap`` of them), reached neighbour by neighbour, that no other
        case of ``active`` (solved, running or startable) feeds. (The GEO thrust sweep, seeds 4.5 N
        and 10.5 N: when 4.5 N is solved, 3 N leads to 1.5 N, the sweep's largest case, and 6 N to
        7.5 N, 9 N being fed from 10.5 N: 3 N goes first.)"""
        region, frontier = {name}, [self.cases[name]]
        while frontier and len(region) <= cap:
            me = frontier.pop()
            for other in self._neighbours(me.index):
                if other.name in region or other.state != "pending" or other.tried or other.name in self._queued \
                        or not self._feeds(me.index, other.index):
                    continue
                if any(a.name in active and a.name != name and self._feeds(a.index, other.index)
                       for a in self._neighbours(other.index)):
                    continue  # another front reaches it
                region.add(other.name)
                frontier.append(other)
        return sum(self.sizes.get(n, 1.0) for n in region)

    def next_work(self, free: int) -> list[tuple[str, str]]:
        """Up to ``free`` (case, source) pairs to start now; marks them running."""
        work: list[tuple[str, str]] = []
        if free <= 0:
            return work
        queued = sorted((n for n in self._queued if self.cases[n].state == "pending"), key=self._queued.get)
        # the case with the most work behind it first (critical path first): a chain's far end
        # waits on its every case, while a case the other chains also reach can wait; of equals,
        # the latest fed (the chain just extended goes on, depth first, towards its far end)
        # (only when not all of them start now; on a front of more than FRONT_LIMIT ready cases,
        # the latest fed alone: weighing every ready case on every call would dominate the client)
        if len(queued) > free:
            if len(queued) <= FRONT_LIMIT:
                active = {n for n, c in self.cases.items() if c.state in ("done", "running")} | set(queued)
                queued.sort(key=lambda n: (-self._behind(n, active), -self._queued[n]))
            else:
                queued.sort(key=lambda n: -self._queued[n])
        startable = [(n, src) for n in queued if (src := self._source_for(self.cases[n], stalled=False))]
        for name in self._seeds({n for n, _ in startable}):
            if len(work) < free:
                work.append((name, self.seed_source))
        for pair in startable:
            if len(work) >= free:
                break
            work.append(pair)
        if len(work) < free and (work or self.running()):
            # a slot would idle while the chains' heads run: split the longest run of untouched
            # cases with a new seed, so that the costly end of a sweep is not one long chain
            taken = {n for n, _ in work}
            while len(work) < free and (name := self._split_seed(taken)):
                self.cases[name].seed = True
                work.append((name, self.seed_source))
                taken.add(name)
        if not work and not self.running():
            # stalled: nothing runs and no case has a neighbour to start from; widen the search
            pending = [s for s in self.cases.values() if s.state == "pending"]
            # cases not tried yet first (one may become the neighbour a failed case lacks), nearest first
            pending.sort(key=lambda s: (bool(s.tried), min((_distance(s.index, d.index) for d in self.cases.values()
                                                            if d.state == "done"), default=math.inf), s.name))
            for s in pending:
                if len(work) >= free:
                    break
                src = self._source_for(s, stalled=True)
                if src is None:
                    s.state = "failed"
                else:
                    work.append((s.name, src))
        for name, src in work:
            st = self.cases[name]
            st.state = "running"
            st.tried.append(src)
            self._queued.pop(name, None)
        return work

    def finished(self, name: str, ok: bool) -> str:
        """Record an attempt's outcome; returns the case's state afterwards (done, pending, failed)."""
        st = self.cases[name]
        if ok:
            st.state = "done"
            self._enqueue_neighbours(name)
            return "done"
        if len(st.tried) >= self.attempts or not self._may_start(st):
            st.state = "failed"
            return "failed"
        st.state = "pending"
        self._queued.setdefault(name, next(self._ready_order))
        return "pending"

    def _may_start(self, case: CaseState) -> bool:
        """Whether some start is left for this case, now or once other cases are solved."""
        if COLD not in case.tried and self.seed_source not in case.tried:
            return True
        return any(s.name not in case.tried and s.state != "failed" and s.name != case.name
                   for s in self.cases.values())

    def lost(self, name: str):
        """An attempt that never ran to an outcome (a lost worker, an interrupted sweep): not counted."""
        st = self.cases[name]
        if st.tried:
            st.tried.pop()
        st.state = "pending"
        self._queued.setdefault(name, next(self._ready_order))

    def done(self) -> bool:
        return not self.unfinished()

    # -- the polish (module docstring) -------------------------------------------------------------

    def start_polish(self, objectives: dict[str, float]):
        """Begin the polish; ``objectives``: each solved case's objective (lower is better). The
        sources a case started from in the sweep count as tried (their answers have not changed)."""
        self.objective = {n: float(v) for n, v in objectives.items() if self.cases[n].state == "done"}
        self._polishing: set[str] = set()
        for st in self.cases.values():
            st.polish_tried |= {(s, 0) for s in st.tried if s in self.cases}

    def _axis_neighbours(self, index: tuple):
        """The cases one step away along exactly one key."""
        for k in range(len(index)):
            for d in (-1, 1):
                other = self.by_index.get(index[:k] + (index[k] + d,) + index[k + 1:])
                if other is not None:
                    yield other

    def polish_work(self, free: int) -> list[tuple[str, str, int]]:
        """Up to ``free`` (case, source, source's version) polish attempts to start now, in the
        order of the snake path (deterministic); one at a time per case."""
        work: list[tuple[str, str, int]] = []
        for name in self.path:
            if len(work) >= free:
                break
            st = self.cases[name]
            if name in self._polishing or st.state not in ("done", "failed"):
                continue
            nbrs = list(self._axis_neighbours(st.index))
            if st.polish_attempts >= POLISH_PER_NEIGHBOUR * len(nbrs):
                continue
            for other in nbrs:
                if other.state == "done" and (other.name, other.version) not in st.polish_tried:
                    work.append((name, other.name, other.version))
                    st.polish_tried.add((other.name, other.version))
                    st.polish_attempts += 1
                    self._polishing.add(name)
                    break
        return work

    def polished(self, name: str, ok: bool, objective: float | None) -> bool:
        """A polish attempt's outcome; True when its answer replaces the case's (converged, and
        lower, or the case had none); by more than `POLISH_GAIN`, or where it had none, it is a new
        start for the case's neighbours."""
        self._polishing.discard(name)
        st = self.cases[name]
        if not ok or objective is None or not math.isfinite(objective):
            return False
        old = self.objective.get(name)
        if st.state == "done" and old is not None and not objective < old:
            return False
        self.objective[name] = float(objective)
        if st.state != "done" or old is None or objective < old - POLISH_GAIN * max(abs(old), 1e-300):
            st.version += 1
        st.state = "done"
        return True

    def polishing(self) -> bool:
        return bool(self._polishing)
