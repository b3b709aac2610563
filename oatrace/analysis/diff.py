"""Compare two recordings' data (``oatrace diff`` / ``oatrace reproduce``).

Wall-clock fields (solve times) are excluded: the same config and seed must give
identical recorded data otherwise (SPEC §3).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.trace import EllipsoidSet

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import SetMessage

WALL_CLOCK_COLUMNS = ("solve_time_s",)


@dataclass(frozen=True)
class Difference:
    """One difference: where (topic or sets), a one-line description, and the time [s] of
    its first differing row (None when it is not a time series, e.g. a set or the config)."""

    where: str
    text: str
    t: float | None = None

    def __str__(self) -> str:
        return f"{self.where}: {self.text}"


def _item(v: object) -> object:
    return v.item() if isinstance(v, np.generic) else v


def differs(x: np.ndarray, y: np.ndarray, *, atol: float = 0.0, rtol: float = 0.0
            ) -> np.ndarray:
    """Per-element mask of two columns that differ: floats beyond atol + rtol |y| (NaN equals
    NaN; 0 tolerances mean exact), anything else by ``!=``."""
    if x.dtype.kind in "fc" and y.dtype.kind in "fc":
        with np.errstate(invalid="ignore"):  # inf - inf: equal infinities are caught by ==
            same = (x == y) | (np.abs(x - y) <= atol + rtol * np.abs(y))
        same |= np.isnan(x) & np.isnan(y)
        return np.asarray(~same, dtype=bool)
    return np.asarray(x != y, dtype=bool)


def without_wall_clock(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in df.columns])


def column_difference(topic: str, a: pd.DataFrame, c: str, bad: np.ndarray,
                      y: np.ndarray) -> Difference:
    """The Difference of column ``c`` of ``a`` where ``bad`` marks rows differing from ``y``."""
    i = int(np.argmax(bad))
    t = float(a["t"].iloc[i]) if "t" in a.columns else float(i)
    x = a[c].to_numpy()
    return Difference(topic, f"{int(bad.sum())} rows differ in {c!r}, first at t={t:g}: "
                             f"{_item(x[i])!r} vs {_item(y[i])!r}", t)


def _frame_diff(topic: str, a: pd.DataFrame, b: pd.DataFrame) -> Difference | None:
    a, b = without_wall_clock(a), without_wall_clock(b)
    if list(a.columns) != list(b.columns):
        return Difference(topic, f"columns differ: {sorted(set(a.columns) ^ set(b.columns))}")
    if len(a) != len(b):
        return Difference(topic, f"{len(a)} rows vs {len(b)} rows")
    for c in a.columns:
        y = b[c].to_numpy()
        bad = differs(a[c].to_numpy(), y)
        if np.any(bad):
            return column_difference(topic, a, c, bad, y)
    return None


def _sets_diff(a: dict[str, tuple[SetMessage, ...]], b: dict[str, tuple[SetMessage, ...]]
               ) -> list[Difference]:
    """Per family: the set counts, each pair's kind, and an ellipsoid pair's center and P.
    Two sets of the same other kind (polytope, polynomial) are not compared."""
    out = []
    for fam in sorted(set(a) | set(b)):
        sa, sb = a.get(fam, ()), b.get(fam, ())
        if len(sa) != len(sb):
            out.append(Difference(f"/sets/{fam}", f"{len(sa)} sets vs {len(sb)} sets"))
            continue
        for x, y in zip(sa, sb, strict=True):
            if type(x) is not type(y):
                out.append(Difference(f"/sets/{fam}", f"set {x.index} differs (kind)"))
                break
            if (isinstance(x, EllipsoidSet) and isinstance(y, EllipsoidSet)
                    and not (np.array_equal(x.center, y.center) and np.array_equal(x.P, y.P))):
                out.append(Difference(f"/sets/{fam}", f"set {x.index} differs (center or P)"))
                break
    return out


def data_frames(rec: Recording) -> dict[str, pd.DataFrame]:
    """Every time-series frame of a recording: its topics and the steps' matrix decisions
    (``plans()``, keyed ``/controller/<id>/step (plans)``)."""
    out = dict(rec.topics)
    for robot, df in (getattr(rec, "plan_frames", {}) or {}).items():
        out[f"/controller/{robot}/step (plans)"] = df
    return out


def diff_recordings(a: Recording, b: Recording) -> list[Difference]:
    """Every topic's data and every set compared exactly (`_sets_diff`: ellipsoids by center
    and P, sets of another kind by kind only); [] when the runs are identical."""
    out: list[Difference] = []
    fa, fb = data_frames(a), data_frames(b)
    for topic in sorted(set(fa) | set(fb)):
        if topic not in fa or topic not in fb:
            out.append(Difference(topic, "present in only one recording"))
            continue
        d = _frame_diff(topic, fa[topic], fb[topic])
        if d is not None:
            out.append(d)
    out += _sets_diff(a.sets, b.sets)
    if (a.config_toml or "") != (b.config_toml or ""):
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
        bad |= differs(a[c].to_numpy()[:n], b[c].to_numpy()[:n])
    if np.any(bad):
        return int(np.argmax(bad))
    return n if len(a) != len(b) else None


def first_divergence(a: Recording, b: Recording) -> float | None:
    """Time [s] of the first state or input sample (any robot) that differs; None if none.

    Rows are compared in order; a row present in only one recording (one run is longer)
    counts as a difference at its time. Differences elsewhere (steps, sets, config) do not
    count: this is where the two trajectories part.
    """
    ta, tb = a.topics, b.topics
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
