"""A TOML writer for the parsed experiment tables (`tomllib` reads, nothing in the
standard library writes): enough for what `tomllib.loads` returns from an experiment file
(tables, arrays, arrays of tables, strings, integers, floats, booleans).

Every table is written as a ``[header]`` section, every value as an inline value, so an
array of tables becomes an array of inline tables; ``tomllib.loads(dumps(d)) == d``.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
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
        return json.dumps(v)  # a JSON string is a TOML basic string (\uXXXX escapes)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(str(k))} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _section(path: list[str], table: dict[str, Any], out: list[str]) -> None:
    plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
    subs = {k: v for k, v in table.items() if isinstance(v, dict)}
    if path and (plain or not subs):
        out.append("[" + ".".join(_key(p) for p in path) + "]")
    for k, v in plain.items():
        out.append(f"{_key(k)} = {_value(v)}")
    if path and (plain or not subs):
        out.append("")
    for k, v in subs.items():
        _section([*path, k], v, out)


def dumps(doc: dict[str, Any], *, header: str = "") -> str:
    """The TOML text of ``doc`` (a `tomllib.loads` result); ``header``: comment lines."""
    out = [f"# {line}" for line in header.splitlines()]
    if out:
        out.append("")
    _section([], doc, out)
    return "\n".join(out).rstrip("\n") + "\n"


__all__ = ["dumps"]
