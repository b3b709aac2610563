"""Compare a reproduced run with its original: data within a tolerance, designs as designs.

``oatrace reproduce`` has two honest semantics (and says which it used):

- **data** (default): the online loop re-run against the design stored in the recording.
  The data must be identical; where last-bit floating-point differences of another machine
  make them differ, every number must agree within ``atol + rtol * |original|``
  (`DATA_ATOL`, `DATA_RTOL`), and the first divergence is named either way.
- **design** (``--redesign``): the offline design recomputed. A chain of hundreds of SDPs
  is not bit-reproducible across CPUs and BLAS builds, so the new design is compared *as a
  design*: every new set certified (its own certificates hold), per family the set count
  within `COUNT_RTOL` and the covered path within `PATH_RTOL` of the original, and every
  closed-loop verdict unchanged. The provenance lines that differ are listed beside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from oatrace.analysis.diff import WALL_CLOCK_COLUMNS, Difference
from oatrace.record import is_provenance_key

DATA_ATOL = 1e-9
"""Absolute tolerance of a reproduced run's numbers (states in m, m/s; inputs; decisions)."""
DATA_RTOL = 1e-9
"""Relative tolerance of a reproduced run's numbers."""
COUNT_RTOL = 0.25
"""A redesigned family may have up to 25 % more or fewer sets than the original."""
PATH_RTOL = 0.10
"""... and cover a path up to 10 % shorter or longer (the chain's equilibria polyline)."""


@dataclass(frozen=True)
class DataComparison:
    """Outcome of comparing two runs' recorded data (wall-clock columns excluded)."""

    identical: bool
    within_tolerance: bool
    max_abs_diff: float
    first_difference: Difference | None
    first_beyond_tolerance: Difference | None
    differences: tuple[Difference, ...] = ()

    @property
    def verdict(self) -> str:
        if self.identical:
            return "identical"
        return "within tolerance" if self.within_tolerance else "differs"


def _frames(rec: Any) -> dict[str, pd.DataFrame]:
    out = dict(rec.topics)
    for robot, df in (getattr(rec, "plan_frames", {}) or {}).items():
        out[f"/controller/{robot}/step (plans)"] = df
    return out


def _compare_frame(topic: str, a: pd.DataFrame, b: pd.DataFrame, atol: float, rtol: float
                   ) -> tuple[Difference | None, Difference | None, float]:
    """(first exact difference, first beyond tolerance, max |a - b|) of one topic."""
    a = a.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in a.columns])
    b = b.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in b.columns])
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        d = Difference(topic, f"{len(a)} rows x {len(a.columns)} columns vs {len(b)} x "
                              f"{len(b.columns)}")
        return d, d, math.inf
    first: tuple[int, Difference] | None = None
    beyond: tuple[int, Difference] | None = None
    worst = 0.0
    t = a["t"].to_numpy() if "t" in a.columns else np.arange(len(a), dtype=float)
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if x.dtype.kind in "fc" and y.dtype.kind in "fc":
            both_nan = np.isnan(x) & np.isnan(y)
            err = np.where(both_nan, 0.0, np.abs(x - y))
            err = np.where(np.isnan(err), np.inf, err)
            exact = err > 0
            far = err > atol + rtol * np.abs(np.nan_to_num(y))
            worst = max(worst, float(err.max(initial=0.0)))
        else:
            exact = far = np.asarray(x != y, dtype=bool)
            if exact.any():
                worst = math.inf
        for mask, slot in ((exact, "first"), (far, "beyond")):
            if not mask.any():
                continue
            i = int(np.argmax(mask))
            xi, yi = (v.item() if isinstance(v, np.generic) else v for v in (x[i], y[i]))
            d = Difference(topic, f"{int(mask.sum())} rows differ in {c!r}, first at "
                                  f"t={t[i]:g}: {xi!r} vs {yi!r}")
            cur = first if slot == "first" else beyond
            if cur is None or i < cur[0]:
                if slot == "first":
                    first = (i, d)
                else:
                    beyond = (i, d)
    return (None if first is None else first[1], None if beyond is None else beyond[1],
            worst)


def compare_data(a: Any, b: Any, *, atol: float = DATA_ATOL, rtol: float = DATA_RTOL
                 ) -> DataComparison:
    """Every topic (and the plans) of two recordings, exactly and within tolerance."""
    fa, fb = _frames(a), _frames(b)
    firsts: list[tuple[float, Difference]] = []
    beyonds: list[tuple[float, Difference]] = []
    diffs: list[Difference] = []
    worst = 0.0
    for topic in sorted(set(fa) | set(fb)):
        if topic not in fa or topic not in fb:
            d = Difference(topic, "present in only one recording")
            firsts.append((-math.inf, d))
            beyonds.append((-math.inf, d))
            diffs.append(d)
            worst = math.inf
            continue
        first, beyond, w = _compare_frame(topic, fa[topic], fb[topic], atol, rtol)
        worst = max(worst, w)
        for d, bucket in ((first, firsts), (beyond, beyonds)):
            if d is not None:
                bucket.append((_time_of(d), d))
        if first is not None:
            diffs.append(first)
    if (a.config_toml or "") != (b.config_toml or ""):
        d = Difference("config.toml", "the experiment configs differ")
        firsts.append((-math.inf, d))
        beyonds.append((-math.inf, d))
        diffs.append(d)
    first = min(firsts, key=lambda x: x[0])[1] if firsts else None
    beyond = min(beyonds, key=lambda x: x[0])[1] if beyonds else None
    return DataComparison(not firsts, not beyonds, worst, first, beyond, tuple(diffs))


def _time_of(d: Difference) -> float:
    txt = d.text
    if "first at t=" in txt:
        try:
            return float(txt.split("first at t=", 1)[1].split(":", 1)[0])
        except ValueError:
            return math.inf
    return -math.inf


# --------------------------------------------------------------------------- designs


@dataclass(frozen=True)
class FamilyRow:
    family: str
    sets_a: int
    sets_b: int
    path_a_m: float
    path_b_m: float

    @property
    def count_ok(self) -> bool:
        return abs(self.sets_b - self.sets_a) <= COUNT_RTOL * max(self.sets_a, 1)

    @property
    def path_ok(self) -> bool:
        return abs(self.path_b_m - self.path_a_m) <= PATH_RTOL * max(self.path_a_m, 1.0)


@dataclass(frozen=True)
class DesignComparison:
    families: tuple[FamilyRow, ...]
    verdicts: tuple[tuple[str, str, str], ...]
    """(certificate, original verdict, redesigned verdict) for every certificate."""
    provenance: tuple[tuple[str, str, str], ...]
    """(key, original, redesigned) for every provenance line that differs."""
    notes: tuple[str, ...] = field(default=())

    @property
    def verdicts_unchanged(self) -> bool:
        return all(a == b for _, a, b in self.verdicts)

    @property
    def ok(self) -> bool:
        return (self.verdicts_unchanged and all(f.count_ok and f.path_ok for f in self.families)
                and not self.notes)


def covered_path(sets: list[Any]) -> float:
    """Length [m] of the polyline through a chain's segment equilibria (local-gain sets,
    in index order) plus the reach of its last set: how far along its path a family goes."""
    ss = sorted(sets, key=lambda s: s.index)
    if not ss:
        return 0.0
    eq = [np.asarray(s.center, float)[:2] for s in ss if s.local_gain] or [
        np.asarray(ss[0].center, float)[:2]]
    length = float(sum(np.linalg.norm(b - a) for a, b in zip(eq[:-1], eq[1:], strict=True)))
    last = ss[-1]
    P = np.asarray(last.P, float)[:2, :2]
    reach = float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (P + P.T)).max(), 0.0)))
    return length + float(np.linalg.norm(np.asarray(last.center, float)[:2] - eq[-1])) + reach


def compare_designs(a: Any, b: Any, checks_a: Any, checks_b: Any) -> DesignComparison:
    """Two recordings of the same experiment, each with its own offline design."""
    rows = []
    for fam in sorted(set(a.sets) | set(b.sets)):
        sa, sb = list(a.sets.get(fam, ())), list(b.sets.get(fam, ()))
        rows.append(FamilyRow(fam, len(sa), len(sb), covered_path(sa), covered_path(sb)))
    va = {c.name: c.verdict.value for c in checks_a.certificates}
    vb = {c.name: c.verdict.value for c in checks_b.certificates}
    verdicts = tuple((n, va.get(n, "-"), vb.get(n, "-")) for n in dict.fromkeys([*va, *vb]))
    prov = tuple(
        (k, a.meta.get(k, "-"), b.meta.get(k, "-"))
        for k in sorted(set(a.meta) | set(b.meta))
        if is_provenance_key(k) and a.meta.get(k) != b.meta.get(k)
    )
    notes = tuple(f"redesigned recording: {p}" for p in checks_b.problems)
    return DesignComparison(tuple(rows), verdicts, prov, notes)
