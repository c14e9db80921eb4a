"""What a sweep is: a base problem file, the keys varied and their values, the grid of cases.

A key is a dotted path into the problem file's TOML tables (``constants.thrust``, ``final.value``,
``initial.m``, ``solver.mlm.epsilon``); every case is the base file's dictionary with its values
set and re-parsed by `lowthrust.problem.parse_problem`, so any key the loader accepts can be varied
and any fault (an unknown key, a wrong type, a non-physical value) is found before anything runs,
as one line naming the key.

Values, on the command line (``--vary KEY=VALUES``):

- a comma list: ``constants.thrust=1.5,3,6``, ``control.grid=fixed,scaled``;
- a range of NUM evenly spaced values, both ends included: ``constants.thrust=1.5:12:8``;
- the same, evenly spaced in logarithm: ``constants.thrust=1:16:5:log``.

In a sweep file (``[sweep.vary]``): a TOML list, or a table ``{start, stop, num, scale}`` with
``scale = "linear"`` (default) or ``"log"``. Several keys make the full grid (their product).

A sweep file is TOML with a ``[sweep]`` table. Either it names its problem file
(``problem = "path.toml"``, relative to the sweep file) and holds nothing else, or it is itself a
problem file with an extra ``[sweep]`` table (removed before the problem is parsed)::

    [sweep]
    problem = "../problems/geo_3N_14deg.toml"
    method = "mlm"          # optional: default the problem file's method
    timeout = 1800          # optional: seconds per attempt of one case
    chains = 2              # optional: independent warm-start chains (default: the workers)
    seed_at = "first"       # optional: where each chain starts: "middle" (default), "first", "last"
    polish = true           # optional: every case again from its neighbours' answers (default false)
    [sweep.vary]
    "constants.thrust" = { start = 1.5, stop = 12.0, num = 8 }
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..problem.toml_text import dump_toml

SWEEP_KEYS = {"problem", "method", "timeout", "chains", "attempts", "seed_at", "polish", "vary", "set"}
RANGE_KEYS = {"start", "stop", "num", "scale"}
#: keys of [final] and [control] that are times (``value_d``...): a float is valid where the file has an int
TIME_KEYS = ("value", "guess", "lower", "upper", "step")
#: the problem file's labels: a sweep over one of them would solve the same problem in every case
LABELS = {"published": "the source's values, for the reports", "name": "the problem's title",
          "description": "free text", "source": "where the problem comes from", "schema": "the file format"}


class SweepError(ValueError):
    """Bad sweep input: ``str(err)`` is one line naming the key and what is wrong."""


@dataclass(frozen=True)
class Case:
    """One point of the grid: its folder name, the values set, and its index along each key."""

    name: str
    values: tuple  # one value per varied key, in the sweep's key order
    index: tuple  # position of each value in its key's list

    def assignments(self, keys) -> dict:
        return dict(zip(keys, self.values))


@dataclass
class Sweep:
    """A parsed sweep: the base problem (its TOML dictionary and text), the keys and their values."""

    problem_path: Path
    base: dict
    text: str
    keys: list
    values: list  # one list per key
    fixed: dict = field(default_factory=dict)  # KEY -> value set in every case (--set, [sweep.set])
    method: str | None = None
    timeout: float | None = None
    chains: int | None = None
    attempts: int | None = None
    seed_at: str | None = None
    polish: bool | None = None
    cases: list = field(default_factory=list)

    def case_data(self, case: Case) -> dict:
        """The problem dictionary of one case: the base with the case's values set."""
        data = copy.deepcopy(self.base)
        for key, value in self.fixed.items():
            _set(data, key, value)
        for key, value in zip(self.keys, case.values):
            _set(data, key, value)
        return data

    def case_text(self, case: Case) -> str:
        """TOML text of one case's problem (what its solution file records as the problem)."""
        assigned = ", ".join(f"{k} = {_show(v)}" for k, v in [*self.fixed.items(), *zip(self.keys, case.values)])
        return (f"# lowthrust sweep case {case.name}: {self.problem_path} with {assigned}\n"
                + dump_toml(self.case_data(case)))

    def case_hash(self, case: Case, method: str) -> str:
        """Fingerprint of what a case solves (its problem dictionary and method): a finished case
        is reused on resume only if it solved exactly this."""
        blob = json.dumps({"problem": self.case_data(case), "method": method}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# values


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def _token(s: str):
    """A command-line value: an integer, a float, a boolean, or else the string itself."""
    t = s.strip()
    if re.fullmatch(r"[+-]?\d+", t):
        return int(t)
    try:
        return float(t)
    except ValueError:
        pass
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    return t


def _range(key: str, start, stop, num, scale="linear") -> list:
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SweepError(f"--vary {key}: range {name}: expected a finite number, got {v!r}")
    if isinstance(num, float) and num.is_integer():
        num = int(num)
    if isinstance(num, bool) or not isinstance(num, int):
        raise SweepError(f"--vary {key}: range: the number of values must be an integer, got {num!r}")
    if num < 1:
        raise SweepError(f"--vary {key}: empty range: {num} values")
    if num > 1 and start == stop:
        raise SweepError(f"--vary {key}: empty range: start = stop = {start} with {num} values")
    if scale not in ("linear", "log"):
        raise SweepError(f"--vary {key}: range scale: expected 'linear' or 'log', got {scale!r}")
    if scale == "log" and (start <= 0 or stop <= 0):
        raise SweepError(f"--vary {key}: a log range needs positive ends, got {start} and {stop}")
    if num == 1:
        return [float(start)]
    if scale == "log":
        a, b = math.log(start), math.log(stop)
        vals = [math.exp(a + (b - a) * i / (num - 1)) for i in range(num)]
        vals[0], vals[-1] = float(start), float(stop)
        return vals
    return [float(start) + (float(stop) - float(start)) * i / (num - 1) for i in range(num)]


def parse_vary(arg: str) -> tuple[str, list]:
    """``KEY=VALUES`` from the command line -> (key, raw values)."""
    if "=" not in arg:
        raise SweepError(f"--vary {arg}: expected KEY=VALUES (e.g. constants.thrust=1.5:12:8 or final.value=1.5,2)")
    key, text = arg.split("=", 1)
    key = key.strip()
    _check_key_syntax(key)
    text = text.strip()
    if not text:
        raise SweepError(f"--vary {key}: no values")
    if ":" in text and "," not in text:
        parts = text.split(":")
        if len(parts) not in (3, 4):
            raise SweepError(f"--vary {key}: a range is START:STOP:NUM or START:STOP:NUM:log, got {text!r}")
        nums = [_token(p) for p in parts[:3]]
        for name, v in zip(("START", "STOP", "NUM"), nums):
            if isinstance(v, (str, bool)):
                raise SweepError(f"--vary {key}: range {name}: expected a number, got {v!r}")
        return key, _range(key, nums[0], nums[1], nums[2], parts[3].strip() if len(parts) == 4 else "linear")
    items = [p for p in text.split(",")]
    if any(not p.strip() for p in items):
        raise SweepError(f"--vary {key}: an empty value in {text!r}")
    return key, [_token(p) for p in items]


def vary_from_table(key: str, spec) -> list:
    """A ``[sweep.vary]`` entry -> raw values: a list, or a range table."""
    _check_key_syntax(key)
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"sweep.vary.{key}: empty list")
        return list(spec)
    if isinstance(spec, dict):
        unknown = set(spec) - RANGE_KEYS
        if unknown:
            raise SweepError(f"sweep.vary.{key}: unknown range key {sorted(unknown)[0]!r} "
                             f"(expected {', '.join(sorted(RANGE_KEYS))})")
        for need in ("start", "stop", "num"):
            if need not in spec:
                raise SweepError(f"sweep.vary.{key}: range: missing {need!r}")
        return _range(key, spec["start"], spec["stop"], spec["num"], spec.get("scale", "linear"))
    raise SweepError(f"sweep.vary.{key}: expected a list of values or a table {{start, stop, num}}, got {spec!r}")


def _check_key_syntax(key: str):
    if not key or not all(re.fullmatch(r"[A-Za-z0-9_-]+", p) for p in key.split(".")):
        raise SweepError(f"--vary {key!r}: a key is a dotted path of names, e.g. constants.thrust")


# ---------------------------------------------------------------------------------------------
# the problem dictionary


def _lookup(data: dict, key: str):
    """The current value at a dotted key (``_MISSING`` when absent); an intermediate non-table is an error."""
    node = data
    parts = key.split(".")
    for i, p in enumerate(parts[:-1]):
        nxt = node.get(p, _MISSING) if isinstance(node, dict) else _MISSING
        if nxt is _MISSING:
            return _MISSING
        if not isinstance(nxt, dict):
            raise SweepError(f"--vary {key}: {'.'.join(parts[:i + 1])} is a value, not a table")
        node = nxt
    return node.get(parts[-1], _MISSING)


def _set(data: dict, key: str, value):
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


class _Missing:
    def __repr__(self):
        return "<missing>"


_MISSING = _Missing()


def _coerce(key: str, current, values: list) -> list:
    """Give each value the type of the key's value in the base file (an int where a float is, a float
    that is an integer where an int is); a value of another kind is an error naming the key."""
    out = []
    for v in values:
        if key == "epoch" and isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(float(v))  # an epoch may be MJD2000 TDB days where the file has a date (lowthrust.epochs)
        elif current is _MISSING:
            out.append(v)
        elif isinstance(current, bool):
            if not isinstance(v, bool):
                raise SweepError(f"--vary {key}: expected true or false (the file has {_show(current)}), got {v!r}")
            out.append(v)
        elif isinstance(current, int) and isinstance(v, float) and not v.is_integer() and \
                key.rsplit(".", 1)[-1].split("_")[0] in TIME_KEYS:
            out.append(v)  # a time written as a whole number in the file is no integer option
        elif isinstance(current, int):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            if isinstance(v, bool) or not isinstance(v, int):
                raise SweepError(f"--vary {key}: expected an integer (the file has {current}), got {v!r}")
            out.append(v)
        elif isinstance(current, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise SweepError(f"--vary {key}: expected a number (the file has {_show(current)}), got {v!r}")
            out.append(float(v))
        elif isinstance(current, str):
            if not isinstance(v, str):
                # a number where the file has a string: keep the token's spelling only if asked as text
                raise SweepError(f"--vary {key}: expected a string (the file has {current!r}), got {v!r}")
            out.append(v)
        elif isinstance(current, dict):
            raise SweepError(f"--vary {key}: is a table; vary one of its keys ({', '.join(sorted(current))})")
        else:
            if not isinstance(v, type(current)):
                raise SweepError(f"--vary {key}: expected a {type(current).__name__} like the file's, got {v!r}")
            out.append(v)
    if isinstance(current, float) or current is _MISSING and all(isinstance(v, (int, float)) for v in out):
        if any(isinstance(v, float) and not math.isfinite(v) for v in out):
            raise SweepError(f"--vary {key}: values must be finite")
    seen = set()
    for v in out:
        h = json.dumps(v, sort_keys=True, default=str)
        if h in seen:
            raise SweepError(f"--vary {key}: value {_show(v)} is given twice")
        seen.add(h)
    return out


# ---------------------------------------------------------------------------------------------
# building a sweep


def _case_name(keys, values) -> str:
    parts = []
    for k, v in zip(keys, values):
        s = _show(v)
        s = re.sub(r"[^A-Za-z0-9_.+-]", "_", s)
        parts.append(f"{k}={s}")
    return ",".join(parts)


def load_sweep(path, vary_args=(), set_args=(), *, parse=True) -> Sweep:
    """Read FILE (a problem file, or a sweep file with ``[sweep]``), the ``--vary`` arguments and
    the ``--set KEY=VALUE`` ones (one value set in every case, e.g. a solver option).

    Every case's problem is parsed here (``parse``), so a bad value is found before anything runs."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not TOML: {exc}") from None
    table = data.pop("sweep", None)
    if table is not None and not isinstance(table, dict):
        raise SweepError(f"{path}: sweep: expected a table, got {table!r}")
    table = table or {}
    unknown = set(table) - SWEEP_KEYS
    if unknown:
        raise SweepError(f"{path}: sweep.{sorted(unknown)[0]}: unknown key (expected one of "
                         f"{', '.join(sorted(SWEEP_KEYS))})")
    problem_path, base, base_text = path, data, text
    if "problem" in table:
        if data:
            raise SweepError(f"{path}: sweep.problem names the problem file, so the sweep file holds only "
                             f"[sweep]; found {', '.join(sorted(data))}")
        if not isinstance(table["problem"], str):
            raise SweepError(f"{path}: sweep.problem: expected a path, got {table['problem']!r}")
        problem_path = (path.parent / table["problem"]).resolve()
        try:
            base_text = problem_path.read_text()
            base = tomllib.loads(base_text)
        except OSError as exc:
            raise SweepError(f"{path}: sweep.problem: cannot read {problem_path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise SweepError(f"{problem_path}: not TOML: {exc}") from None
        base.pop("sweep", None)

    sw = Sweep(problem_path=problem_path, base=base, text=base_text, keys=[], values=[])
    for name, kind in (("method", str), ("timeout", (int, float)), ("chains", int), ("attempts", int),
                       ("seed_at", str)):
        if name in table:
            v = table[name]
            if isinstance(v, bool) or not isinstance(v, kind):
                raise SweepError(f"{path}: sweep.{name}: wrong type: {v!r}")
            if name == "seed_at" and v not in ("middle", "first", "last"):
                raise SweepError(f"{path}: sweep.seed_at: expected middle, first or last, got {v!r}")
            if name not in ("method", "seed_at") and v <= 0:
                raise SweepError(f"{path}: sweep.{name}: must be positive, got {v!r}")
            setattr(sw, name, v)
    if "polish" in table:
        if not isinstance(table["polish"], bool):
            raise SweepError(f"{path}: sweep.polish: expected true or false, got {table['polish']!r}")
        sw.polish = table["polish"]
    raw: dict[str, list] = {}
    vary_table = table.get("vary", {})
    if not isinstance(vary_table, dict):
        raise SweepError(f"{path}: sweep.vary: expected a table of KEY = values")
    for key, spec in vary_table.items():
        raw[key] = vary_from_table(key, spec)
    given = set()
    for arg in vary_args:
        key, vals = parse_vary(arg)
        if key in given:
            raise SweepError(f"--vary {key}: given twice")
        given.add(key)
        raw[key] = vals  # the command line overrides the file
    set_table = table.get("set", {})
    if not isinstance(set_table, dict):
        raise SweepError(f"{path}: sweep.set: expected a table of KEY = value")
    fixed_raw = dict(set_table)
    for arg in set_args:
        key, vals = parse_vary(arg)
        if len(vals) != 1:
            raise SweepError(f"--set {key}: one value, got {len(vals)}")
        fixed_raw[key] = vals[0]
    for key, value in fixed_raw.items():
        _check_key_syntax(key)
        if key in raw:
            raise SweepError(f"--set {key}: is also varied")
        sw.fixed[key] = _coerce(key, _lookup(base, key), [value])[0]
    if not raw:
        raise SweepError(f"{path}: nothing to vary: give --vary KEY=VALUES or a [sweep.vary] table")
    for key, vals in raw.items():
        if key.split(".")[0] in LABELS:
            raise SweepError(f"--vary {key}: changes nothing that is solved ({key.split('.')[0]} is "
                             f"{LABELS[key.split('.')[0]]}): every case would be the same problem")
        current = _lookup(base, key)
        sw.keys.append(key)
        sw.values.append(_coerce(key, current, vals))
    sw.cases = [Case(_case_name(sw.keys, combo), combo, idx)
                for idx, combo in zip(itertools.product(*[range(len(v)) for v in sw.values]),
                                      itertools.product(*sw.values))]
    names = [c.name for c in sw.cases]
    if len(set(names)) != len(names):
        raise SweepError(f"--vary {', '.join(sw.keys)}: two values print alike to 10 digits; space them further")
    if parse:
        check_cases(sw)
    return sw


def check_cases(sw: Sweep):
    """Parse every case's problem; the first fault is a `SweepError` naming the varied values."""
    from ..problem import ProblemError, parse_problem

    for case in sw.cases:
        try:
            parse_problem(sw.case_data(case), str(sw.problem_path), sw.text)
        except ProblemError as exc:
            key = getattr(exc, "key", None)
            if key in sw.keys:
                lead = f"{key}={_show(case.values[sw.keys.index(key)])}"
            else:
                lead = ", ".join(f"{k}={_show(v)}" for k, v in zip(sw.keys, case.values))
            raise SweepError(f"--vary {lead}: {exc}") from None
        except (TypeError, ValueError, KeyError) as exc:  # a loader that trips on a value of the wrong kind
            varied = ", ".join(f"{k}={_show(v)}" for k, v in zip(sw.keys, case.values))
            raise SweepError(f"--vary {varied}: not a valid problem: {exc}") from None
