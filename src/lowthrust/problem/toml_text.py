"""TOML text of a problem dictionary: `tomllib` reads only; the problem dictionaries hold tables,
numbers, strings, booleans and lists, which `dump_toml` writes back so that `tomllib` reads the
same dictionary (checked on every call). The text a solution records of a problem built in code
(`problem_from_dict`), and of each case of a sweep."""

from __future__ import annotations

import json
import math
import re
import tomllib


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dump_toml(data: dict) -> str:
    """TOML text of a problem dictionary (tables as ``[a.b]`` headers, round-trip exact)."""
    lines: list[str] = []

    def table(d: dict, prefix: tuple):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and (scalars or not tables):
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in prefix) + "]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in tables.items():
            table(v, prefix + (k,))

    table(data, ())
    text = "\n".join(lines).lstrip("\n") + "\n"
    if tomllib.loads(text) != data:  # a value this writer does not round-trip: a bug here, not bad input
        raise AssertionError("dump_toml does not round-trip this problem dictionary")
    return text
