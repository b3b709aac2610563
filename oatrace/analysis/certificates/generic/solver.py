"""Solver statuses, judged by the policy of the recording's controller family.

A step's logged status is never trusted as a proof. Each family states, per mode, which
statuses it accepts as they are and which only when the step's re-check from the recorded
numbers holds (`StatusPolicy`, listed next to the family's suite in `SUITES`); the floor
for every family is "optimal, or re-checked": `accept` may hold only ``optimal`` and
``not_solved`` (no solver was called: the law applied is the family's to re-check),
``inaccurate`` is accepted only after a re-check, and a failed status (``infeasible``,
``error``), a fallback (mode, flag, or a ``solver_failure`` / ``fallback`` event), a mode
the policy does not name or a status outside `oatrace.core.SolveStatus` is a violation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from oatrace.analysis.certificates._common import check_tol, fmt_t, frame, robots, times
from oatrace.analysis.certificates._grid import per_sample
from oatrace.analysis.certificates._verdict import Certificate, Verdict, inconclusive
from oatrace.core import Mode, SolveStatus

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording

__all__ = ["ModeRule", "StatusPolicy", "check_solver_status", "solver_status_certificate"]

STATUSES = frozenset(s.value for s in SolveStatus)
"""Every status a step may log."""
ACCEPTABLE = frozenset({SolveStatus.OPTIMAL.value, SolveStatus.NOT_SOLVED.value})
"""The only statuses a policy may accept without a re-check."""
FAILED = frozenset({SolveStatus.INFEASIBLE.value, SolveStatus.ERROR.value})
"""Statuses that are a violation in every mode of every family."""
FALLBACK = Mode.FALLBACK.value
FAILURE_EVENTS = frozenset({"solver_failure", "fallback"})
"""Event kinds that report a failed solve or a backup law."""

Recheck = Callable[["Recording"], "pd.DataFrame | None"]
"""A family's per-step re-check from the recorded numbers: a frame with one row per
re-checked step, columns ``robot``, ``t_ns`` and ``slack`` (holds when >= -tol), or None."""


@dataclass(frozen=True)
class ModeRule:
    """The statuses a step of one mode may log.

    accept: accepted as they are (a subset of `ACCEPTABLE`). recheck: accepted only when
    the family's re-check of that step holds.
    """

    accept: frozenset[str]
    recheck: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if not self.accept <= ACCEPTABLE:
            raise ValueError(f"a policy may accept only {sorted(ACCEPTABLE)} without a "
                             f"re-check, not {sorted(self.accept - ACCEPTABLE)}")
        if self.recheck & (FAILED | self.accept) or not self.recheck <= STATUSES:
            raise ValueError(f"cannot re-check {sorted(self.recheck)}: a status is failed, "
                             "unknown or already accepted")


@dataclass(frozen=True)
class StatusPolicy:
    """One family's solver-status policy.

    name: the certificate's name. modes: every mode its steps may log (besides
    ``fallback``, always a violation) with its `ModeRule`. claims: every step that is not a
    fallback must carry a set-membership claim (``family``), so no step opts out of the
    membership checks by its labels. recheck: the family's per-step re-check (`Recheck`),
    required when some mode re-checks a status.
    """

    name: str
    modes: Mapping[str, ModeRule]
    claims: bool = False
    recheck: Recheck | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if FALLBACK in self.modes:
            raise ValueError("the fallback mode is never accepted")
        if self.recheck is None and any(r.recheck for r in self.modes.values()):
            raise ValueError(f"{self.name}: a status to re-check needs a re-check function")


def _steps(rec: Recording) -> pd.DataFrame | None:
    frames: list[pd.DataFrame] = []
    for robot in robots(rec):
        steps = frame(rec, "steps", robot)
        if steps is None:
            continue
        t_ns, t = times(steps)
        frames.append(pd.DataFrame({
            "t": t, "t_ns": t_ns, "robot": robot,
            "mode": steps["mode"].astype(str).to_numpy(dtype=object),
            "status": steps["status"].astype(str).to_numpy(dtype=object),
            "fallback": steps["fallback"].to_numpy(dtype=bool),
            "solver": steps["solver"].astype(str).to_numpy(dtype=object),
            "family": steps["family"].astype(str).to_numpy(dtype=object),
        }))
    return pd.concat(frames, ignore_index=True) if frames else None


def _recheck_margin(rec: Recording, policy: StatusPolicy, ev: pd.DataFrame) -> np.ndarray:
    """The re-check slack of every step (NaN where the family re-checked none)."""
    out = np.full(len(ev), np.nan)
    rc = policy.recheck(rec) if policy.recheck is not None else None
    if rc is not None and len(rc):
        s = pd.Series(rc["slack"].to_numpy(),
                      index=pd.MultiIndex.from_arrays([rc["robot"], rc["t_ns"]]))
        s = s[~s.index.duplicated()]
        key = pd.MultiIndex.from_arrays([ev["robot"], ev["t_ns"]])
        out = s.reindex(key).to_numpy(dtype=np.float64)
    return out


RECOVERED_EVENT = "solver_recovered"
"""Event kind of a step whose first solve failed and whose applied plan came from a
fallback solve (the VPC's restarts); counted in the reason, not a failure: the applied
solve's status and plan are checked like any other."""


def _events(rec: Recording) -> pd.DataFrame | None:
    try:
        evs = rec.events()
    except (KeyError, AttributeError):
        return None
    return evs if evs is not None and len(evs) else None


def _failure_events(rec: Recording) -> tuple[int, float | None, set[int], str]:
    """(count, first time [s], times [ns], text of the first) of the failure events."""
    evs = _events(rec)
    if evs is None:
        return 0, None, set(), ""
    kinds = evs["kind"].astype(str).to_numpy(dtype=object)
    fe = np.isin(kinds, list(FAILURE_EVENTS))
    n = int(fe.sum())
    if not n:
        return 0, None, set(), ""
    t = evs["t"].to_numpy()
    first = int(np.flatnonzero(fe)[np.argmin(t[fe])])
    return (n, float(t[first]), set(evs["t_ns"].to_numpy(dtype=np.int64)[fe].tolist()),
            str(evs["text"].iloc[first]))


def _recovered(rec: Recording) -> str:
    """"; N steps recovered by a fallback solve (first at t: text)" or ""."""
    evs = _events(rec)
    if evs is None:
        return ""
    hit = evs["kind"].astype(str).to_numpy(dtype=object) == RECOVERED_EVENT
    if not hit.any():
        return ""
    i = int(np.flatnonzero(hit)[0])
    return (f"; {int(hit.sum())} steps recovered by a fallback solve (first at "
            f"{fmt_t(float(evs['t'].iloc[i]))}: {evs['text'].iloc[i]})")


def check_solver_status(rec: Recording, policy: StatusPolicy) -> Certificate:
    """Every step's status accepted by ``policy`` (or re-checked), no fallback, no failure
    event. Margin: the worst re-check slack of the steps accepted by one (0 when none) if
    it holds; minus the number of failed steps (or failure events) if violated."""
    name = policy.name
    tol = check_tol(rec)
    ev = _steps(rec)
    if ev is None:
        return inconclusive(name, "no controller steps recorded")
    status = ev["status"].to_numpy(dtype=object)
    mode = ev["mode"].to_numpy(dtype=object)
    rules = [policy.modes.get(str(m)) for m in mode]
    accepted = np.array([r is not None and s in r.accept for r, s in zip(rules, status,
                                                                          strict=True)])
    needs_recheck = np.array([r is not None and s in r.recheck
                              for r, s in zip(rules, status, strict=True)], dtype=bool)
    recheck_ok = np.ones(len(ev), dtype=bool)
    recheck_margin = np.full(len(ev), np.nan)
    if needs_recheck.any():
        recheck_margin = _recheck_margin(rec, policy, ev)
        recheck_ok = ~needs_recheck | (recheck_margin >= -tol)
    reason = np.full(len(ev), "", dtype=object)
    reason[~np.isin(status, list(STATUSES))] = "unknown status"
    # A step must not opt out of the family's checks by its own labels.
    reason[~np.isin(mode, [*policy.modes, FALLBACK])] = "unknown mode"
    if policy.claims:
        reason[(ev["family"].to_numpy(dtype=object) == "") & (mode != FALLBACK)] = (
            "no membership claim")
    known = np.array([r is not None for r in rules]) & np.isin(status, list(STATUSES))
    reason[known & ~accepted & ~needs_recheck] = "status not accepted in this mode"
    reason[np.isin(status, list(FAILED))] = "failed status"
    reason[needs_recheck & ~recheck_ok] = "status not optimal and the re-check fails"
    reason[mode == FALLBACK] = "fallback mode"
    reason[ev["fallback"].to_numpy(dtype=bool)] = "fallback flag"
    n_events, first_event, ev_t, first_text = _failure_events(rec)
    if n_events:
        hit = np.isin(ev["t_ns"].to_numpy(dtype=np.int64), list(ev_t))
        reason[hit & (reason == "")] = "a solver_failure event at this step"
    ev["recheck_slack"] = recheck_margin
    ev["problem"] = reason
    bad = reason != ""
    n_bad = int(bad.sum())
    n_inacc = int(needs_recheck.sum())
    if n_bad == 0 and n_events == 0:
        rm = recheck_margin[needs_recheck]
        margin = float(np.min(rm)) if len(rm) else 0.0
        extra = (f"; {n_inacc} inaccurate/unsolved online steps accepted after re-check"
                 if n_inacc else "")
        return Certificate(name, Verdict.HOLDS, margin, None,
                           f"{len(ev)} steps: every status optimal or no solve needed{extra}"
                           f"{_recovered(rec)}",
                           ev, {"failures": 0.0})
    if n_bad:
        w = ev.iloc[int(np.flatnonzero(bad)[0])]
        where = (f"{fmt_t(w['t'])} robot {w['robot']}: {w['problem']} (status {w['status']}, "
                 f"mode {w['mode']})")
        first = float(w["t"])
    else:
        assert first_event is not None  # n_events > 0
        where = f"{fmt_t(first_event)}: solver_failure event"
        first = first_event
    n_fb = int(np.sum((mode == FALLBACK) | ev["fallback"].to_numpy(dtype=bool)))
    return Certificate(
        name, Verdict.VIOLATED, -float(max(n_bad, n_events)), where,
        f"{n_bad} of {len(ev)} steps failed or fell back ({n_fb} fallbacks, {n_events} failure "
        f"events); first at {fmt_t(first)}"
        + (f" ({first_text})" if first_text else "") + _recovered(rec), ev,
        {"failures": float(max(n_bad, n_events)), "first_failure_s": first},
    )


def solver_status_certificate(policy: StatusPolicy) -> Callable[[Recording], Certificate]:
    """The certificate ``(rec) -> Certificate`` named ``policy.name`` for a family's suite."""

    def certificate(rec: Recording) -> Certificate:
        return check_solver_status(rec, policy)

    certificate.__name__ = certificate.__qualname__ = policy.name
    certificate.__doc__ = (f"Solver statuses by the {policy.name} policy "
                           "(`check_solver_status`).")
    return per_sample("step")(certificate)
