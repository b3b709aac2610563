"""Switching-time sweeps of a ``settheoretic-switching`` design (issue 9 item 0).

For a prepared design (`Prepared`, e.g. `families_from_sets` of a committed recording) this
runs schedules of one or two scenario changes requested at every sample of a grid and
certifies each run, deciding admission (the full-state test of `SwitchingSchedule`) from
the trajectory BEFORE the change: a run is identical to the run without that change up to
the change time, so

* the run with no change (one per initial scenario) gives, for every grid time t, whether a
  change requested at t is admissible (z(t) in a set of the new scenario's families, and
  the paper's (58));
* the run with one change at t1 gives the same for a second change at every t2 > t1;
* only schedules whose changes are admissible, and (to show that the checker flags them)
  the inadmissible ones with ``assumption2 = "force"``, are run in full.

Each run is certified by the ``certify`` callable the caller hands in (the simulation does
not import the checker), e.g. `oatrace.analysis.inmemory.certify_messages`: the switching
suite minus the design-only certificates (`offline_sets`, `family_sets`: they read only the
sets, which a schedule does not change).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.sim.family import Prepared
from oatrace.sim.loop import run
from oatrace.trace import MemoryRecorder, State

Schedule = tuple[tuple[float, int], ...]
"""Requested changes ((t [s], new scenario), ...), increasing in t."""


@dataclass(frozen=True)
class SweepRun:
    """One schedule's outcome: which requested changes were admissible, every verdict."""

    initial: int
    schedule: Schedule
    admissible: tuple[bool, ...]
    verdicts: dict[str, str]

    @property
    def admitted(self) -> bool:
        return all(self.admissible)

    @property
    def certified(self) -> bool:
        return all(v == "holds" for v in self.verdicts.values())


class _ReusedControllers:
    """A family whose ``controllers`` hook builds the controllers once per design and robot
    set and hands the same objects to every later run (``run`` resets them; the switching
    controllers keep no other state between runs). Every other hook is the family's own."""

    def __init__(self, family: Any) -> None:
        self._family = family
        self._cache: dict[tuple[int, tuple[str, ...], frozenset[int]], dict[str, Any]] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._family, name)

    def controllers(self, prep: Prepared[Any, Any, Any], robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, Any]:
        key = (id(prep.design), tuple(robots), frozenset(fail_at_steps))
        if key not in self._cache:
            self._cache[key] = self._family.controllers(prep, robots,
                                                        fail_at_steps=fail_at_steps)
        return self._cache[key]


def reusing_controllers(prep: Prepared[Any, Any, Any]) -> Prepared[Any, Any, Any]:
    """``prep`` whose runs share one set of controllers (built on the first run)."""
    if isinstance(prep.family, _ReusedControllers):
        return prep
    return dataclasses.replace(prep, family=_ReusedControllers(prep.family))


def with_schedule(prep: Prepared[Any, Any, Any], initial: int, schedule: Schedule, *,
                  assumption2: str = "force", duration_s: float | None = None,
                  hold_s: float | None = None) -> Prepared[Any, Any, Any]:
    """``prep`` with another initial scenario, schedule and Assumption-2 mode (and run
    length [s]); the design is shared, not copied."""
    cfg = prep.cfg
    spec = cfg.spec
    scen = (initial, *[s for s in spec.world.scenarios if s != initial])
    world = dataclasses.replace(spec.world, scenarios=scen)
    spec = dataclasses.replace(spec, world=world, schedule=tuple(schedule),
                               assumption2=assumption2)
    sim = cfg.sim
    if duration_s is not None:
        sim = dataclasses.replace(sim, duration_s=float(duration_s))
    if hold_s is not None:
        sim = dataclasses.replace(sim, hold_s=float(hold_s))
    return dataclasses.replace(prep, cfg=dataclasses.replace(cfg, spec=spec, sim=sim))


def run_messages(prep: Prepared[Any, Any, Any]) -> tuple[dict[str, str], list[Any]]:
    """(metadata, messages) of one closed-loop run of ``prep`` in memory."""
    mem = MemoryRecorder()
    with mem:
        run(prep, mem)
    assert mem.meta is not None
    return dict(mem.meta.extra), list(mem.messages)


def admissible_times(prep: Prepared[Any, Any, Any], messages: Sequence[Any], new: int,
                     after: float = -1.0) -> dict[float, bool]:
    """t [s] -> whether a change to ``new`` requested at t is admissible (the schedule's
    own test, `SwitchingSchedule.admission`) for every recorded state after ``after``."""
    sched: Any = prep.family.schedule(prep)  # a `SwitchingSchedule`
    out: dict[float, bool] = {}
    for m in messages:
        if isinstance(m, State) and m.t_ns / 1e9 > after + 1e-9:
            slack, level, _ = sched.admission(new, {m.robot: np.asarray(m.z, float)})
            t = round(m.t_ns / 1e9, 9)
            out[t] = out.get(t, True) and bool(slack >= 0 and level <= 1.0)
    return out


Certify = Callable[[dict[str, str], Sequence[Any], str, Mapping[str, Any] | None],
                   dict[str, str]]
"""(metadata, messages, config TOML, shared decoded sets or None) -> certificate name ->
verdict; e.g. `oatrace.analysis.inmemory.certify_messages` (the simulation does not import
the checker: the caller hands it in)."""


def sweep(prep: Prepared[Any, Any, Any], times: Sequence[float], certify: Certify, *,
          two_changes: bool = True,
          second_times: Callable[[float], Sequence[float]] | None = None,
          run_inadmissible: bool = True, run_inadmissible_second: bool = True,
          duration_s: float | None = None, initials: Sequence[int] | None = None,
          progress: Callable[[SweepRun], None] | None = None) -> list[SweepRun]:
    """Every schedule of one change (both directions: each initial scenario to the other)
    at each of ``times`` [s], and of two changes i -> i' at t1, i' -> i at t2 > t1
    (``second_times(t1)``, default: the ``times`` after t1) when ``two_changes``.

    Schedules whose changes are admissible (decided from the shared prefix) are run and
    certified; inadmissible ones are run with ``assumption2 = "force"`` when
    ``run_inadmissible`` (``run_inadmissible_second`` for a second change), else listed
    with no verdicts. Two-change schedules are built on admitted first changes only (after
    an inadmissible first change the state is outside the design's guarantee, and the
    one-change run already shows that the checker flags it). A time after the end of the
    run it would change is skipped (the run ended before it). initials: the initial
    scenarios to start from (default: every scenario of the world).
    """
    prep = reusing_controllers(prep)
    spec = prep.cfg.spec
    src = prep.cfg.source
    out: list[SweepRun] = []
    shared: dict[str, Any] | None = None

    def done(r: SweepRun) -> None:
        out.append(r)
        if progress is not None:
            progress(r)

    def certified(p: Prepared[Any, Any, Any]) -> tuple[dict[str, str], list[Any]]:
        meta, msgs = run_messages(p)
        return certify(meta, msgs, src, shared), msgs

    for i0 in (spec.world.scenarios if initials is None else initials):
        other = next(s for s in spec.world.scenarios if s != i0)
        base = with_schedule(prep, i0, (), duration_s=duration_s)
        meta0, msgs0 = run_messages(base)
        if shared is None:
            shared = {}
            certify(meta0, msgs0, src, shared)  # decodes the design's sets into ``shared``
        adm1 = admissible_times(base, msgs0, other)
        for t1 in times:
            ok1 = adm1.get(round(float(t1), 9))
            if ok1 is None:
                continue
            sched1: Schedule = ((float(t1), other),)
            if not ok1 and not run_inadmissible:
                done(SweepRun(i0, sched1, (False,), {}))
                continue
            v1, msgs1 = certified(with_schedule(prep, i0, sched1, duration_s=duration_s))
            done(SweepRun(i0, sched1, (ok1,), v1))
            if not (two_changes and ok1):
                continue
            adm2 = admissible_times(prep, msgs1, i0, after=float(t1))
            t2s = second_times(t1) if second_times is not None else [t for t in times
                                                                      if t > t1]
            for t2 in t2s:
                ok2 = adm2.get(round(float(t2), 9))
                if ok2 is None:
                    continue
                sched2: Schedule = ((float(t1), other), (float(t2), i0))
                if not ok2 and not run_inadmissible_second:
                    done(SweepRun(i0, sched2, (True, False), {}))
                    continue
                v2, _ = certified(with_schedule(prep, i0, sched2, duration_s=duration_s))
                done(SweepRun(i0, sched2, (True, ok2), v2))
    return out
