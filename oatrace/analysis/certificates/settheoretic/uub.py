"""Uniform ultimate boundedness (SPEC §5, third bullet; seed 000 Proposition 4).

The terminal set is T_0 of the family in use at the end of the run (the family of the
last step that carries a claim). The certificate recomputes the level of every recorded
state in T_0, finds the entry time (first sample inside) and checks that every later
sample stays inside; margin = 1 - (max level after entry). The ultimate bound is the
number max ||p - p_goal||_2 over the samples after entry [m] (p_goal: World.goal, else
the centre of T_0), reported in ``values["ultimate_bound_m"]``, in the reason and in
``evidence.attrs``. Never entering T_0 is VIOLATED, or INCONCLUSIVE when the recording is
truncated (the run may have entered later).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import (
    Ellipsoid,
    check_tol,
    ellipsoids_only,
    fmt_hi,
    fmt_num,
    fmt_t,
    frame,
    is_truncated,
    robots,
    set_name,
    state_matrix,
    terminal_bound,
    vec,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import World

__all__ = ["uub"]


@ellipsoids_only
@per_sample("state", "step")
def uub(rec: Recording) -> Certificate:
    """Entry into the terminal set T_0, staying inside afterwards, and the ultimate bound."""
    name = "uub"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    if not sets:
        return inconclusive(name, "no sets recorded: no terminal set to certify UUB against")
    world = getattr(rec, "world", None)
    results: list[tuple[Certificate, pd.DataFrame]] = []
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        st = state_matrix(rec, robot)
        if steps is None or st is None:
            continue
        fams = steps["family"].astype(str).to_numpy(dtype=object)
        claimed = np.flatnonzero(fams != "")
        if not len(claimed):
            continue
        family = str(fams[claimed[-1]])
        t0 = next((s for s in sets.get(family, ()) if int(s.index) == 0), None)
        if t0 is None:
            results.append((Certificate(
                name, Verdict.VIOLATED, -np.inf, f"robot {robot}",
                f"family {family!r} used at the end has no terminal set T_0 in the recording",
            ), pd.DataFrame()))
            continue
        _t_ns, t, Z, _names = st
        level = Ellipsoid(t0.center, t0.P).level(Z)
        level = np.where(np.isnan(level), np.inf, level)
        model = (rec.models or {}).get(robot)
        pos = list(model.position_index) if model is not None and model.position_index else [0, 1]
        goal = _goal_position(world, vec(t0.center), pos)
        dist = np.linalg.norm(Z[:, pos] - goal[None, :], axis=1)
        inside = level <= 1.0 + tol
        ev = pd.DataFrame({"t": t, "robot": robot, "level": level, "inside": inside,
                           "dist_goal_m": dist, "slack": 1.0 - level})
        T0 = set_name(family, 0)
        if not inside.any():
            margin = float(1.0 - level.min())
            where = f"robot {robot} closest to {T0} at {fmt_t(t[int(np.argmin(level))])}"
            if is_truncated(rec):
                c = Certificate(name, Verdict.INCONCLUSIVE, margin, where,
                                f"never entered {T0} before the recording was cut "
                                f"(min level {fmt_num(level.min())})", ev)
            else:
                c = Certificate(name, Verdict.VIOLATED, margin, where,
                                f"never entered {T0} (min level {fmt_num(level.min())}, "
                                f"run ends at {fmt_t(t[-1])})", ev)
            results.append((c, ev))
            continue
        e = int(np.argmax(inside))
        after = level[e:]
        j = e + int(np.argmax(after))
        margin = float(1.0 - after.max())
        observed = float(dist[e:].max())
        certified = terminal_bound(t0, pos, goal)
        # The bound the data attain once settled: over the second half of the time inside.
        tail = dist[e:][t[e:] >= t[e] + 0.5 * (t[-1] - t[e])]
        tail_bound = float(tail.max())
        values = {"entry_time_s": float(t[e]), "ultimate_bound_m": certified,
                  "observed_max_m": observed, "tail_bound_m": tail_bound,
                  "max_level_after_entry": float(after.max()),
                  "time_inside_s": float(t[-1] - t[e])}
        ev.attrs.update(values)
        ev["after_entry"] = np.arange(len(ev)) >= e
        ev["ultimate_bound_m"] = certified
        bounds = (f"bound certified by {T0}: ||p - goal|| <= {fmt_hi(certified)} m; largest "
                  f"distance observed after entry {fmt_hi(observed, 4)} m")
        where = (f"robot {robot} entered {T0} at {fmt_t(t[e])}; worst level {fmt_hi(after.max())}"
                 f" at {fmt_t(t[j])}")
        if margin >= -tol:
            c = Certificate(name, Verdict.HOLDS, margin, where,
                            f"entered {T0} at {fmt_t(t[e])} and stayed inside for "
                            f"{t[-1] - t[e]:.6g} s; {bounds} ({fmt_hi(tail_bound)} m over "
                            "the last half)", ev, values)
        else:
            n_out = int(np.sum(~inside[e:]))
            c = Certificate(name, Verdict.VIOLATED, margin, where,
                            f"entered {T0} at {fmt_t(t[e])} but left it at {n_out} later samples "
                            f"(worst level {fmt_hi(after.max())}); the bound {T0} certifies does "
                            "not apply", ev, values)
        results.append((c, ev))
    if not results:
        return inconclusive(name, "no step carries a set-membership claim with recorded states")
    order = {Verdict.VIOLATED: 0, Verdict.INCONCLUSIVE: 1, Verdict.HOLDS: 2}
    worst = min(results, key=lambda r: (order[r[0].verdict], r[0].margin))[0]
    evs = [r[1] for r in results if len(r[1])]
    ev = pd.concat(evs, ignore_index=True) if evs else None
    if ev is not None:
        ev.attrs.update(worst.values)
    return Certificate(worst.name, worst.verdict, worst.margin, worst.where, worst.reason, ev,
                       worst.values)


def _goal_position(world: World | None, center: np.ndarray, pos: list[int]) -> np.ndarray:
    if world is not None:
        g = vec(world.goal)
        if g.size > max(pos):
            return g[pos]
        if g.size == len(pos):
            return g
    return center[pos]
