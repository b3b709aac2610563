"""Compare two recordings' data (``oatrace diff`` / ``oatrace reproduce``).

Wall-clock fields (solve times) are excluded: the same config and seed must give
identical recorded data otherwise (SPEC §3).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

WALL_CLOCK_COLUMNS = ("solve_time_s",)


@dataclass(frozen=True)
class Difference:
    """One difference: where (topic or sets), and a one-line description."""

    where: str
    text: str

    def __str__(self) -> str:
        return f"{self.where}: {self.text}"


def _item(v: object) -> object:
    return v.item() if isinstance(v, np.generic) else v


def _frame_diff(topic: str, a: pd.DataFrame, b: pd.DataFrame) -> Difference | None:
    a = a.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in a.columns])
    b = b.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in b.columns])
    if list(a.columns) != list(b.columns):
        return Difference(topic, f"columns differ: {sorted(set(a.columns) ^ set(b.columns))}")
    if len(a) != len(b):
        return Difference(topic, f"{len(a)} rows vs {len(b)} rows")
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if x.dtype.kind in "fc" and y.dtype.kind in "fc":
            bad = ~((x == y) | (np.isnan(x) & np.isnan(y)))
        else:
            bad = x != y
        if np.any(bad):
            i = int(np.argmax(bad))
            t = a["t"].iloc[i] if "t" in a.columns else i
            return Difference(
                topic, f"{int(bad.sum())} rows differ in {c!r}, first at t={t:g}: "
                f"{_item(x[i])!r} vs {_item(y[i])!r}"
            )
    return None


def _sets_diff(a: dict, b: dict) -> list[Difference]:
    out = []
    for fam in sorted(set(a) | set(b)):
        sa, sb = a.get(fam, ()), b.get(fam, ())
        if len(sa) != len(sb):
            out.append(Difference(f"/sets/{fam}", f"{len(sa)} sets vs {len(sb)} sets"))
            continue
        for x, y in zip(sa, sb, strict=True):
            if not (np.array_equal(x.center, y.center) and np.array_equal(x.P, y.P)):
                out.append(Difference(f"/sets/{fam}", f"set {x.index} differs (center or P)"))
                break
    return out


def diff_recordings(a: object, b: object) -> list[Difference]:
    """Every topic's data and every set compared exactly; [] when the runs are identical."""
    out: list[Difference] = []
    ta, tb = a.topics, b.topics  # type: ignore[attr-defined]
    for topic in sorted(set(ta) | set(tb)):
        if topic not in ta or topic not in tb:
            out.append(Difference(topic, "present in only one recording"))
            continue
        d = _frame_diff(topic, ta[topic], tb[topic])
        if d is not None:
            out.append(d)
    pa, pb = getattr(a, "plan_frames", {}), getattr(b, "plan_frames", {})
    for robot in sorted(set(pa) | set(pb)):  # the steps' matrix decisions (plans())
        where = f"/controller/{robot}/step (plans)"
        if robot not in pa or robot not in pb:
            out.append(Difference(where, "present in only one recording"))
            continue
        d = _frame_diff(where, pa[robot], pb[robot])
        if d is not None:
            out.append(d)
    out += _sets_diff(a.sets, b.sets)  # type: ignore[attr-defined]
    if (a.config_toml or "") != (b.config_toml or ""):  # type: ignore[attr-defined]
        out.append(Difference("config.toml", "the experiment configs differ"))
    return out


_SAMPLE_TOPIC = re.compile(r"^/robot/[^/]+/(state|input)$")


def _first_row_diff(a: pd.DataFrame, b: pd.DataFrame) -> int | None:
    """Index of the first row whose values differ (NaN equals NaN); None when equal."""
    n = min(len(a), len(b))
    if list(a.columns) != list(b.columns):
        return 0 if max(len(a), len(b)) else None
    bad = np.zeros(n, dtype=bool)
    for c in a.columns:
        x, y = a[c].to_numpy()[:n], b[c].to_numpy()[:n]
        if x.dtype.kind in "fc" and y.dtype.kind in "fc":
            bad |= ~((x == y) | (np.isnan(x) & np.isnan(y)))
        else:
            bad |= x != y
    if np.any(bad):
        return int(np.argmax(bad))
    return n if len(a) != len(b) else None


def first_divergence(a: object, b: object) -> float | None:
    """Time [s] of the first state or input sample (any robot) that differs; None if none.

    Rows are compared in order; a row present in only one recording (one run is longer)
    counts as a difference at its time. Differences elsewhere (steps, sets, config) do not
    count: this is where the two trajectories part.
    """
    ta, tb = a.topics, b.topics  # type: ignore[attr-defined]
    times: list[float] = []
    for topic in sorted(set(ta) | set(tb)):
        if not _SAMPLE_TOPIC.match(topic):
            continue
        fa, fb = ta.get(topic), tb.get(topic)
        if fa is None or fb is None:
            f = fa if fa is not None else fb
            if f is not None and len(f):
                times.append(float(f["t"].iloc[0]))
            continue
        i = _first_row_diff(fa, fb)
        if i is None:
            continue
        ts = [float(f["t"].iloc[i]) for f in (fa, fb) if i < len(f) and "t" in f.columns]
        if ts:
            times.append(min(ts))
    return min(times) if times else None
