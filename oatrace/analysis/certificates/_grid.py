"""The declared sample grid of a recording, and the samples missing from it.

A run declares its grid in the metadata (``grid.dt_ns``, ``grid.first_step``,
``grid.robots``, ``grid.per_step``; written by the simulation loop): step i = first,
first + 1, ... at t_i = i * dt, each with one message per robot on every per-step topic
(``state`` -> ``/robot/<id>/state``, ``input`` -> ``/robot/<id>/input``, ``step`` ->
``/controller/<id>/step``, ``features`` -> ``/robot/<id>/features``), then the successor
state at t_N and one ``end`` event at t_N that closes the grid (N steps).

`per_sample` marks a certificate that checks samples of some of these topics: every grid
sample missing from them is a sample it could not check, and any such sample turns a
"holds" into "inconclusive" (missing evidence is never proof).
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from oatrace.analysis.certificates._verdict import Certificate, Verdict

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

TOPIC = {
    "state": "/robot/{r}/state",
    "input": "/robot/{r}/input",
    "step": "/controller/{r}/step",
    "features": "/robot/{r}/features",
}
FINAL = {"state": "required", "features": "optional"}
"""Kinds that carry a sample at t_N (the successor of the last step)."""


@dataclass(frozen=True)
class Grid:
    dt_ns: int
    first: int
    robots: tuple[str, ...]
    kinds: tuple[str, ...]


def declared(meta: dict[str, str]) -> Grid | str:
    """The declared grid, or the reason there is no usable declaration."""
    if "grid.dt_ns" not in meta:
        return "the recording declares no sample grid (grid.* metadata missing)"
    try:
        dt_ns = int(meta["grid.dt_ns"])
        first = int(meta.get("grid.first_step", "0"))
    except ValueError:
        return f"unreadable grid declaration dt_ns={meta.get('grid.dt_ns')!r}"
    robots = tuple(r for r in meta.get("grid.robots", "").split(",") if r)
    kinds = tuple(k for k in meta.get("grid.per_step", "").split(",") if k)
    if dt_ns <= 0 or first < 0 or not robots or not kinds:
        return "the grid declaration is empty or not positive"
    unknown = [k for k in kinds if k not in TOPIC]
    if unknown:
        return f"the grid declares unknown per-step topic kinds {unknown}"
    return Grid(dt_ns, first, robots, kinds)


def end_times(rec: Recording) -> np.ndarray:
    """Times [ns] of the recording's ``end`` events."""
    try:
        ev = rec.events()
    except (AttributeError, LookupError, ValueError):
        return np.zeros(0, dtype=np.int64)
    if len(ev) == 0 or "kind" not in ev.columns:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(ev.loc[ev["kind"] == "end", "t_ns"].to_numpy(), dtype=np.int64)


def topic_times(rec: Recording, topic: str) -> np.ndarray:
    """Times [ns] of a topic's samples in file order (as the reader decoded them)."""
    df = (getattr(rec, "topics", {}) or {}).get(topic)
    if df is None or len(df) == 0 or "t_ns" not in df.columns:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(df["t_ns"].to_numpy(), dtype=np.int64)


def grid_tolerance_ns(dt_ns: int) -> int:
    """How far [ns] a sample time may sit from its grid point: 1 µs, or dt / 10^6."""
    return max(1000, dt_ns // 10**6)


def problems(rec: Recording, grid: Grid, t_end: int, kinds: tuple[str, ...] | None = None
             ) -> tuple[int, list[tuple[str, str, str, int]]]:
    """(N steps, rows (robot, topic, problem, t_ns)) for the grid closed at ``t_end``.

    problem is one of: off the grid, outside the run, out of order, duplicated, missing.
    """
    dt_ns = grid.dt_ns
    tol_ns = grid_tolerance_ns(dt_ns)
    N = int(round(t_end / dt_ns))
    rows: list[tuple[str, str, str, int]] = []
    for r in grid.robots:
        for kind in grid.kinds if kinds is None else [k for k in kinds if k in grid.kinds]:
            topic = TOPIC[kind].format(r=r)
            t = topic_times(rec, topic)
            final = FINAL.get(kind)
            last = N if final else N - 1
            idx = np.rint(t / dt_ns).astype(np.int64)
            on = np.abs(t - idx * dt_ns) <= tol_ns
            rows += [(r, topic, "off the grid", int(x)) for x in t[~on]]
            inside = on & (idx >= grid.first) & (idx <= last)
            rows += [(r, topic, "outside the run", int(x)) for x in t[on & ~inside]]
            if len(t) > 1:
                rows += [(r, topic, "out of order", int(t[j]))
                         for j in np.flatnonzero(np.diff(t) < 0) + 1]
            got, counts = np.unique(idx[inside], return_counts=True)
            rows += [(r, topic, "duplicated", int(g * dt_ns)) for g in got[counts > 1]]
            expect = np.arange(grid.first, N + 1 if final == "required" else N, dtype=np.int64)
            rows += [(r, topic, "missing", int(m * dt_ns))
                     for m in np.setdiff1d(expect, got, assume_unique=True)]
    return N, rows


_MISSING: dict[int, tuple[weakref.ref[Recording], tuple[int, ...], dict[str, int] | None]] = {}
"""Per recording (by id, checked by a weak reference and the ids of its topic frames): the
missing samples per kind, so the per-sample certificates of one check share one count."""


def _missing_by_kind(rec: Recording) -> dict[str, int] | None:
    frames = tuple(id(df) for df in (getattr(rec, "topics", {}) or {}).values())
    hit = _MISSING.get(id(rec))
    if hit is not None and hit[0]() is rec and hit[1] == frames:
        return hit[2]
    grid = declared(getattr(rec, "meta", None) or {})
    ends = end_times(rec)
    out: dict[str, int] | None = None
    if not isinstance(grid, str) and len(ends):
        out = {k: sum(row[2] == "missing" for row in problems(rec, grid, int(ends.max()),
                                                               (k,))[1])
               for k in grid.kinds}
    for key in [k for k, v in _MISSING.items() if v[0]() is None]:
        del _MISSING[key]
    try:
        _MISSING[id(rec)] = (weakref.ref(rec), frames, out)
    except TypeError:  # an object without weak references: no cache
        pass
    return out


def missing_samples(rec: Recording, kinds: tuple[str, ...]) -> int | None:
    """How many samples of those kinds the declared grid promises and the file lacks.

    None when the recording declares no grid or has no end event (nothing to count against).
    """
    by_kind = _missing_by_kind(rec)
    return None if by_kind is None else sum(by_kind.get(k, 0) for k in kinds)


def per_sample(*kinds: str) -> Callable[[Callable[[Recording], Certificate]],
                                        Callable[[Recording], Certificate]]:
    """Decorator: a certificate over samples of ``kinds``; missing samples make it unproven."""

    def wrap(fn: Callable[[Recording], Certificate]) -> Callable[[Recording], Certificate]:
        @functools.wraps(fn)
        def checked(rec: Recording) -> Certificate:
            cert = fn(rec)
            n = missing_samples(rec, kinds)
            if n is None:
                return cert
            values = {**cert.values, "unchecked_samples": float(n)}
            if n and cert.verdict is Verdict.HOLDS:
                return replace(
                    cert, verdict=Verdict.INCONCLUSIVE, values=values,
                    reason=f"{n} samples of the declared grid ({', '.join(kinds)}) are "
                           f"missing and could not be checked; on the rest: {cert.reason}",
                )
            return replace(cert, values=values)

        return checked

    return wrap
