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
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.diff import (
    Difference,
    column_difference,
    data_frames,
    differs,
    without_wall_clock,
)
from oatrace.record import is_provenance_key
from oatrace.trace import EllipsoidSet

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.analysis.check import CheckResult
    from oatrace.record.reader import Recording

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


def _t(d: Difference) -> float:
    """Time [s] of a difference, for ordering (one that is no time series sorts first)."""
    return -math.inf if d.t is None else d.t


def _compare_frame(topic: str, a: pd.DataFrame, b: pd.DataFrame, atol: float, rtol: float
                   ) -> tuple[Difference | None, Difference | None, float]:
    """(earliest exact difference, earliest beyond tolerance, max |a - b|) of one topic."""
    a, b = without_wall_clock(a), without_wall_clock(b)
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        d = Difference(topic, f"{len(a)} rows x {len(a.columns)} columns vs {len(b)} x "
                              f"{len(b.columns)}", -math.inf)
        return d, d, math.inf
    first: Difference | None = None
    beyond: Difference | None = None
    worst = 0.0
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        exact = differs(x, y)
        if not exact.any():
            continue
        if x.dtype.kind in "fc" and y.dtype.kind in "fc":
            err = np.abs(x - y)[exact]
            worst = max(worst, float(np.nanmax(err)) if np.isfinite(err).any() else math.inf)
        else:
            worst = math.inf
        d = column_difference(topic, a, c, exact, y)
        first = d if first is None or _t(d) < _t(first) else first
        far = differs(x, y, atol=atol, rtol=rtol)
        if far.any():
            d = column_difference(topic, a, c, far, y)
            beyond = d if beyond is None or _t(d) < _t(beyond) else beyond
    return first, beyond, worst


def compare_data(a: Recording, b: Recording, *, atol: float = DATA_ATOL, rtol: float = DATA_RTOL
                 ) -> DataComparison:
    """Every topic (and the plans) of two recordings, exactly and within tolerance."""
    fa, fb = data_frames(a), data_frames(b)
    firsts: list[Difference] = []
    beyonds: list[Difference] = []
    worst = 0.0
    for topic in sorted(set(fa) | set(fb)):
        if topic not in fa or topic not in fb:
            d = Difference(topic, "present in only one recording", -math.inf)
            firsts.append(d)
            beyonds.append(d)
            worst = math.inf
            continue
        first, beyond, w = _compare_frame(topic, fa[topic], fb[topic], atol, rtol)
        worst = max(worst, w)
        firsts += [first] if first is not None else []
        beyonds += [beyond] if beyond is not None else []
    if (a.config_toml or "") != (b.config_toml or ""):
        d = Difference("config.toml", "the experiment configs differ", -math.inf)
        firsts.append(d)
        beyonds.append(d)

    def earliest(ds: list[Difference]) -> Difference | None:
        return min(ds, key=lambda d: d.t if d.t is not None else -math.inf) if ds else None

    return DataComparison(not firsts, not beyonds, worst, earliest(firsts), earliest(beyonds),
                          tuple(firsts))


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


def covered_path(sets: list[EllipsoidSet]) -> float:
    """Length [m] of the polyline through a chain's segment equilibria (local-gain sets,
    in index order) plus the reach of its last set: how far along its path a family goes.
    ``sets``: a family's ellipsoids (`compare_designs` passes no set of another kind)."""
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


def compare_designs(a: Recording, b: Recording, checks_a: CheckResult, checks_b: CheckResult
                    ) -> DesignComparison:
    """Two recordings of the same experiment, each with its own offline design. A family's
    set counts are of every kind; its covered path is that of its ellipsoids only."""
    rows = []
    for fam in sorted(set(a.sets) | set(b.sets)):
        sa, sb = a.sets.get(fam, ()), b.sets.get(fam, ())
        ea = [s for s in sa if isinstance(s, EllipsoidSet)]
        eb = [s for s in sb if isinstance(s, EllipsoidSet)]
        rows.append(FamilyRow(fam, len(sa), len(sb), covered_path(ea), covered_path(eb)))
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
