"""Set-membership claims and their successors (SPEC §5, second bullet; seed 000 §5.3).

Each controller step at time t claims z(t) in T^family_k with k the SMALLEST index of
that family whose ellipsoid contains z(t), and promises z(t + dt) in the target set
T^family_{k'} with k' = k if T_k is a local-gain (IR, invariant) set, else k - 1.
Both are recomputed here from the recorded state and the recorded ellipsoids,
level(z) = (z - c)^T P^{-1} (z - c) <= 1 (`_common.Ellipsoid`, own Cholesky factor).

Slacks are in level units: 1 - level for "z in T" and level - 1 for "z not in T_j, j < k".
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
    fmt_lo,
    fmt_t,
    frame,
    robots,
    set_name,
    state_matrix,
    times,
)
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = ["membership_claims", "membership_successor"]


def _claims(rec: Recording, robot: str) -> dict[str, np.ndarray] | None:
    """Steps of one robot that carry a claim, joined with the state at the same time."""
    steps = frame(rec, "steps", robot)
    st = state_matrix(rec, robot)
    if steps is None or st is None:
        return None
    fam = steps["family"].astype(str).to_numpy(dtype=object)
    has = fam != ""
    if not has.any():
        return None
    steps = steps[has].reset_index(drop=True)
    s_ns, s_t = times(steps)
    z_ns, _z_t, Z, _names = st
    pos = np.searchsorted(z_ns, s_ns)
    pos_c = np.minimum(pos, len(z_ns) - 1)
    matched = (pos < len(z_ns)) & (z_ns[pos_c] == s_ns)
    return {
        "t_ns": s_ns, "t": s_t,
        "family": steps["family"].astype(str).to_numpy(dtype=object),
        "k": steps["k"].to_numpy(dtype=np.int64),
        "target_family": steps["target_family"].astype(str).to_numpy(dtype=object),
        "target_k": steps["target_k"].to_numpy(dtype=np.int64),
        "mode": steps["mode"].astype(str).to_numpy(dtype=object),
        "matched": matched, "pos": pos_c, "z_ns": z_ns, "Z": Z,
    }


@ellipsoids_only
@per_sample("state", "step")
def membership_claims(rec: Recording) -> Certificate:
    """Every claim z(t) in T^family_k holds and k is the smallest containing index."""
    name = "membership_claims"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    if not sets:
        return inconclusive(name, "no sets recorded")
    frames: list[pd.DataFrame] = []
    unmatched = 0
    for robot in robots(rec):
        c = _claims(rec, robot)
        if c is None:
            continue
        m = c["matched"]
        unmatched += int((~m).sum())
        if not m.any():
            continue
        Z = c["Z"][c["pos"][m]]
        fam, k = c["family"][m], c["k"][m]
        N = len(k)
        level_k = np.full(N, np.inf)
        smaller = np.full(N, np.inf)  # min over j < k of level_j - 1
        smaller_j = np.full(N, -1, dtype=np.int64)
        kmin = np.full(N, -1, dtype=np.int64)
        for f in np.unique(fam):
            rows = np.flatnonzero(fam == f)
            Zf, kf = Z[rows], k[rows]
            for s in sets.get(f, ()):
                j = int(s.index)
                lev = Ellipsoid(s.center, s.P).level(Zf)
                hit = kf == j
                level_k[rows[hit]] = lev[hit]
                below = kf > j
                sl = lev - 1.0
                better = below & (sl < smaller[rows])
                smaller[rows[better]] = sl[better]
                smaller_j[rows[better]] = j
                first = (kmin[rows] < 0) & (lev <= 1.0 + tol)
                kmin[rows[first]] = j
        s_in = 1.0 - level_k
        s_in = np.where(np.isnan(s_in), -np.inf, s_in)
        slack = np.minimum(s_in, smaller)
        which = np.where(s_in <= smaller, "in claimed set", "in a smaller set")
        frames.append(pd.DataFrame({
            "t": c["t"][m], "t_ns": c["t_ns"][m], "robot": robot, "family": fam, "k": k,
            "level": level_k, "k_min": kmin, "smaller_k": smaller_j, "slack": slack,
            "check": which,
        }))
    if not frames:
        return inconclusive(name, "no step carries a set-membership claim with a recorded state")
    ev = pd.concat(frames, ignore_index=True)
    i = int(np.argmin(ev["slack"].to_numpy()))
    w = ev.iloc[i]
    margin = float(w['slack'])
    bad_in = int(np.sum((1.0 - ev["level"].to_numpy()) < -tol) + np.sum(~np.isfinite(
        ev["level"].to_numpy())))
    bad_min = int(np.sum((ev["slack"].to_numpy() < -tol) & (ev["check"] == "in a smaller set")))
    claim = set_name(w['family'], int(w['k']))
    if w['check'] == "in claimed set":
        where = f"{fmt_t(w['t'])} robot {w['robot']} claim {claim} (level {fmt_hi(w['level'])})"
    elif margin >= -tol:  # z on the boundary of T_{k-1}: inside it only within tolerance
        where = (f"{fmt_t(w['t'])} robot {w['robot']} claim {claim}; z is on the boundary of "
                 f"{set_name(w['family'], int(w['smaller_k']))} (level 1 - slack "
                 f"{fmt_lo(margin)}, within the tolerance {tol:g}: k is minimal to that "
                 "tolerance)")
    else:
        where = (f"{fmt_t(w['t'])} robot {w['robot']} claim {claim} but z is in "
                 f"{set_name(w['family'], int(w['smaller_k']))}")
    note = f"; {unmatched} steps without a state at their time" if unmatched else ""
    if margin >= -tol:
        return Certificate(
            name, Verdict.HOLDS, margin, where,
            f"{len(ev)} claims recomputed: z in T_k with k minimal (worst slack "
            f"{fmt_lo(margin)}){note}", ev,
        )
    return Certificate(
        name, Verdict.VIOLATED, margin, where,
        f"{bad_in} claims with z outside the claimed set, {bad_min} with a smaller index "
        f"containing z, of {len(ev)}{note}", ev,
    )


@ellipsoids_only
@per_sample("state", "step")
def membership_successor(rec: Recording) -> Certificate:
    """The logged target is the algorithm's (k if T_k is local-gain else k-1, same family)
    and z(t + dt) lies in it.

    z(t + dt) is the state recorded at the step time plus the model's dt (the next state
    sample when dt is not recorded). A step at the family's smallest index that is not a
    local-gain set has no T_{k-1}: its rule target is the set itself (the terminal region).
    """
    name = "membership_successor"
    tol = check_tol(rec)
    sets = getattr(rec, "sets", {}) or {}
    if not sets:
        return inconclusive(name, "no sets recorded")
    by_key = {(f, int(s.index)): s for f, ss in sets.items() for s in ss}
    ells: dict[tuple[str, int], Ellipsoid] = {}
    frames: list[pd.DataFrame] = []
    no_next = 0
    for robot in robots(rec):
        c = _claims(rec, robot)
        if c is None:
            continue
        model = (rec.models or {}).get(robot)
        z_ns, Z = c["z_ns"], c["Z"]
        dt_ns = int(round(model.dt * 1e9)) if model is not None and model.dt > 0 else 0
        if dt_ns:
            want = c["t_ns"] + dt_ns
            nxt = np.searchsorted(z_ns, want)
            nxt_c = np.minimum(nxt, len(z_ns) - 1)
            has_next = (nxt < len(z_ns)) & (z_ns[nxt_c] == want)
        else:
            nxt_c = np.minimum(c["pos"] + 1, len(z_ns) - 1)
            has_next = c["matched"] & (c["pos"] + 1 < len(z_ns))
        no_next += int((~has_next).sum())
        fam, k = c["family"], c["k"]
        N = len(k)
        rule_k = np.full(N, -1, dtype=np.int64)
        for f in np.unique(fam):
            fs = sorted(sets.get(f, ()), key=lambda s: int(s.index))
            rows = np.flatnonzero(fam == f)
            if not fs:
                continue  # claimed family does not exist: no rule
            ids = np.array([int(s.index) for s in fs], dtype=np.int64)
            loc = np.array([bool(s.local_gain) for s in fs])
            kf = k[rows]
            p = np.minimum(np.searchsorted(ids, kf), len(ids) - 1)
            exists = ids[p] == kf
            stay = loc[p] | (kf == ids[0])
            rule_k[rows] = np.where(exists, np.where(stay, kf, kf - 1), -1)
        rule_ok = (c["target_family"] == fam) & (c["target_k"] == rule_k) & (rule_k >= 0)
        level = np.full(N, np.nan)
        idx = np.flatnonzero(has_next)
        Znext = Z[nxt_c[idx]]
        for key in {(fam[i], int(rule_k[i])) for i in idx}:
            s = by_key.get(key)
            rows = np.flatnonzero(
                (fam[idx] == key[0]) & (rule_k[idx] == key[1]))
            if s is None:
                level[idx[rows]] = np.inf
                continue
            e = ells.get(key)
            if e is None:
                e = ells[key] = Ellipsoid(s.center, s.P)
            level[idx[rows]] = e.level(Znext[rows])
        slack = 1.0 - level
        frames.append(pd.DataFrame({
            "t": c["t"], "t_ns": c["t_ns"], "robot": robot, "family": fam, "k": k,
            "target_family": c["target_family"], "target_k": c["target_k"],
            "rule_k": rule_k, "rule_ok": rule_ok, "has_next": has_next,
            "level_next": level, "slack": slack,
        }))
    if not frames:
        return inconclusive(name, "no step carries a set-membership claim with a recorded state")
    ev = pd.concat(frames, ignore_index=True)
    checked = ev[ev["has_next"]]
    bad_rule = ev[~ev["rule_ok"].to_numpy(dtype=bool)]
    note = f"; {no_next} steps without a successor state (end of run)" if no_next else ""
    if len(checked):
        sl = np.where(np.isnan(checked["slack"].to_numpy()), -np.inf, checked["slack"].to_numpy())
        i = int(np.argmin(sl))
        w = checked.iloc[i]
        margin = float(sl[i])
    else:
        w, margin = None, float("inf")
    if len(bad_rule):
        b = bad_rule.iloc[0]
        rule = (set_name(b['family'], int(b['rule_k'])) if b['rule_k'] >= 0
                else f"none ({set_name(b['family'], int(b['k']))} is not recorded)")
        where = (f"{fmt_t(b['t'])} robot {b['robot']} claim "
                 f"{set_name(b['family'], int(b['k']))} logs target "
                 f"{set_name(b['target_family'], int(b['target_k']))}, rule gives {rule}")
        return Certificate(
            name, Verdict.VIOLATED, min(margin, -np.inf), where,
            f"{len(bad_rule)} of {len(ev)} steps log a target other than the algorithm's rule"
            f"{note}", ev,
        )
    if w is None:
        return inconclusive(name, "no claim has a recorded successor state" + note)
    tgt = set_name(w['family'], int(w['rule_k']))
    where = (f"{fmt_t(w['t'])} robot {w['robot']} {set_name(w['family'], int(w['k']))} -> {tgt} "
             f"(level at t+dt {fmt_hi(w['level_next'])})")
    n_bad = int(np.sum(~(np.nan_to_num(checked["slack"].to_numpy(), nan=-np.inf) >= -tol)))
    if margin >= -tol:
        return Certificate(
            name, Verdict.HOLDS, margin, where,
            f"{len(checked)} successors land in the promised set (worst slack "
            f"{fmt_lo(margin)}){note}", ev,
        )
    return Certificate(
        name, Verdict.VIOLATED, margin, where,
        f"{n_bad} of {len(checked)} successors outside the promised set{note}", ev,
    )
