"""On-line algorithm of the switching scheme (seed 000 §5.3, Steps 1-15; LTI form of §4.3).

At each t, with sc(t) the scenario the robot is told (Assumption 1) and prec the scenario
used at t - 1 (sc(0) at the start):

1-3.  curr := sc(t) if z(t) lies in a set of ANY family of sc(t) (its sequence T^sc, its
      obstacle families Ob^sc_j or its switching families SW^sc_j), else curr := prec;
4-6.  if z(t) is in a set of T^curr, the candidate family is T^curr;
7.    else if z(t) is in a set of some SW^curr_j, the candidate is that SW family;
8.    else the candidate is the obstacle family Ob^curr_j containing z(t);
      (several SW (or Ob) families contain z: the one with the smallest k(t), then the
      first in name order -- our deterministic reading of "for some j");
10-14. k(t) := min k with z(t) in T^cand_k; local gain if k in IR^cand, else the online
      program (55)-(57) of that set -- the SAME program for every family
      (`SetTheoreticController`), promising z(t+1) in T^cand_{k-1} (or T_k in IR);
15.   apply u(t); prec := curr.

Told a change i -> i' while z(t) lies in no set of i' (an inadmissible change: the full-state
Assumption 2 fails -- the simulation defers such changes unless ``assumption2 = "force"``),
Steps 1-2 keep curr := prec: the robot follows the old scenario's families, which were not
designed against the new obstacles. The controller does exactly that (the paper's rule),
and says so: ``kept_old`` is True on such steps (the simulation records an
``old_scenario_kept`` warning when it starts and ``scenario_joined`` when z(t) enters a
family of the told scenario), and each step records curr as its scenario.

If no family of curr contains z(t) (never, when Proposition 4's hypotheses hold), the
nearest set's selector is applied, clipped, and the step is flagged as a fallback.
"""

from __future__ import annotations

import numpy as np

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.controllers.settheoretic.families import Families, FamilyKind
from oatrace.controllers.settheoretic.online import SetTheoreticController
from oatrace.core import FloatArray, SolverStats, SolveStatus, StepResult
from oatrace.models import LinearModel


class SwitchingController:
    """Controller over all families (`Families`); ``step`` implements Steps 1-15.

    After each step ``curr`` is the scenario whose families were used (record it as the
    step's scenario) and ``candidate`` the family name (or None on a fallback).
    """

    def __init__(
        self,
        families: Families,
        model: LinearModel,
        cfg: SetTheoreticConfig,
        *,
        fail_at_steps: frozenset[int] = frozenset(),
    ) -> None:
        self.families, self.model, self.cfg = families, model, cfg
        self.fail_at_steps = frozenset(fail_at_steps)
        self.ctrl = {
            name: SetTheoreticController(dz, model, cfg) for name, dz in families.designs.items()
        }
        self.prec: int | None = None
        self.curr: int | None = None
        self.candidate: str | None = None
        self.kept_old = False
        """This step kept the previous scenario's families (z in no set of the told one)."""
        self.kept_old_changed = False
        """``kept_old`` differs from the previous step's."""
        self._steps = 0

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        """Start a run (deterministic; ``seed`` is accepted for the protocol and unused)."""
        del z0, seed
        self.prec = self.curr = None
        self.candidate = None
        self.kept_old = self.kept_old_changed = False
        self._steps = 0
        for c in self.ctrl.values():
            c.reset(np.zeros(self.model.n))

    def _k(self, name: str, z: FloatArray) -> int | None:
        return self.ctrl[name].locate(z)

    def _best(self, names: list[str], z: FloatArray) -> str | None:
        best = None
        for name in sorted(names):
            k = self._k(name, z)
            if k is not None and (best is None or k < best[0]):
                best = (k, name)
        return None if best is None else best[1]

    def choose(self, z: FloatArray, scenario: int) -> tuple[int, str | None]:
        """Steps 1-9: (curr, candidate family) for state z under the told scenario."""
        fam = self.families
        prec = scenario if self.prec is None else self.prec
        in_sc = any(self._k(f, z) is not None for f in fam.designs if fam.scenario[f] == scenario)
        curr = scenario if in_sc else prec
        seq = fam.of(FamilyKind.SCENARIO, curr)
        if seq and self._k(seq[0], z) is not None:
            return curr, seq[0]
        sw = self._best(fam.of(FamilyKind.SWITCH, curr), z)
        if sw is not None:
            return curr, sw
        return curr, self._best(fam.of(FamilyKind.OBSTACLE, curr), z)

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        z = np.asarray(z, float)
        step_no = self._steps
        self._steps += 1
        curr, cand = self.choose(z, scenario)
        self.curr, self.candidate = curr, cand
        self.kept_old_changed = (curr != scenario) != self.kept_old
        self.kept_old = curr != scenario
        self.prec = curr
        if cand is None:
            best = min(self.ctrl, key=lambda f: float(np.min(self.ctrl[f].levels(z))))
            c = self.ctrl[best]
            k = int(np.argmin(c.levels(z)))
            u = np.clip(c.selector(k, z), self.model.u_lower, self.model.u_upper)
            return StepResult(
                u=u, mode=c_mode_fallback(), stats=SolverStats("none", SolveStatus.ERROR),
                membership=None, fallback=True,
            )  # fmt: skip
        c = self.ctrl[cand]
        if step_no in self.fail_at_steps:
            c.fail_at_steps = frozenset({c._steps})
        try:
            return c.step(t, z, curr)
        finally:
            c.fail_at_steps = frozenset()


def c_mode_fallback():
    from oatrace.core import Mode

    return Mode.FALLBACK
