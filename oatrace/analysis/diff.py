"""Compare two recordings' data (``oatrace diff`` / ``oatrace reproduce``).

Wall-clock fields (solve times) are excluded: the same config and seed must give
identical recorded data otherwise (SPEC §3).
"""

from __future__ import annotations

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
    out += _sets_diff(a.sets, b.sets)  # type: ignore[attr-defined]
    if (a.config_toml or "") != (b.config_toml or ""):  # type: ignore[attr-defined]
        out.append(Difference("config.toml", "the experiment configs differ"))
    return out
