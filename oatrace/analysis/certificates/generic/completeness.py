"""``completeness``: the recording carries every sample its declared grid promises.

Missing evidence is never proof. The grid is declared in the metadata (see `_grid`): this
certificate recomputes, from the recorded times alone, the number of steps N from the end
event and, for every robot and per-step topic, the samples missing from the grid, the
duplicated ones, those out of order in the file and those off the grid. Each such sample is
one unit of negative margin. A recording that declares no grid is inconclusive; a file cut
short (no end event, the reader reports truncation) is inconclusive here and exit 2 in the
CLI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import fmt_t, is_truncated
from oatrace.analysis.certificates._grid import declared, end_times, grid_tolerance_ns, problems
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

NAME = "completeness"


def completeness(rec: Recording) -> Certificate:
    grid = declared(getattr(rec, "meta", None) or {})
    if isinstance(grid, str):
        return inconclusive(NAME, grid)
    ends = end_times(rec)
    if len(ends) == 0:
        if is_truncated(rec):
            return inconclusive(NAME, "the file is cut short: no end-of-run event to close "
                                "the grid (the part that is whole is checked elsewhere)")
        return Certificate(NAME, Verdict.VIOLATED, -1.0, None,
                           "no end-of-run event: the run's last samples may be missing")
    t_end = int(ends.max())
    N, rows = problems(rec, grid, t_end)
    if len(ends) > 1:
        rows += [("*", "/events", "duplicate end event", int(t)) for t in np.sort(ends)[1:]]
    if abs(t_end - N * grid.dt_ns) > grid_tolerance_ns(grid.dt_ns) or N <= grid.first:
        rows.append(("*", "/events", "end event off the grid", t_end))
    n_steps = N - grid.first
    shape = f"{n_steps} steps x {len(grid.robots)} robot(s) x {len(grid.kinds)} topics"
    evidence = pd.DataFrame(rows, columns=["robot", "topic", "problem", "t_ns"])
    if not rows:
        return Certificate(
            NAME, Verdict.HOLDS, 0.0, None,
            f"{shape} on the {grid.dt_ns / 1e9:g} s grid, every sample present once and in "
            f"order, end event at t={t_end / 1e9:g} s",
            evidence, {"steps": float(n_steps), "unchecked_samples": 0.0},
        )
    evidence = evidence.sort_values("t_ns", kind="stable").reset_index(drop=True)
    bad = evidence.iloc[0]
    counts = ", ".join(f"{n} {p}" for p, n in evidence["problem"].value_counts().items())
    return Certificate(
        NAME, Verdict.VIOLATED, -float(len(evidence)),
        f"{fmt_t(bad.t_ns / 1e9)}, {bad.robot}, {bad.topic}",
        f"{len(evidence)} samples break the declared grid of {shape} ({counts}); first: "
        f"{bad.problem} at {fmt_t(bad.t_ns / 1e9)} on {bad.topic}",
        evidence, {"steps": float(n_steps), "unchecked_samples": float(len(evidence))},
    )
