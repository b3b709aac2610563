"""Online step of the set-theoretic MPC (seed 000, Steps 10-14 of §5.3; Prop. 3, (55)-(57)).

k(t) = min k with z(t) in T_k (level <= 1 + 1e-9). If k is in IR (local gain):
u = u_eq + K (z - c), successor promised in the same set (invariance). Otherwise the online
program in the extended ellipsoid of T_k,

    minimise alpha*gamma_z + beta*gamma_u
    s.t. [z - c; u - u_eq]^T W_k^{-1} [z - c; u - u_eq] <= gamma_z <= 1,
         u^T R_u u <= gamma_u,  u_lower <= u <= u_upper,

whose feasibility is guaranteed by z in T_k (the selector u_eq + W_ux W_xx^{-1} (z - c) has
gamma_z = level <= 1); the successor is promised in T_{k-1}.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from oatrace.controllers.settheoretic import qp_fast
from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.controllers.settheoretic.design import Design
from oatrace.core import FloatArray, Membership, Mode, SolverStats, SolveStatus, StepResult
from oatrace.models import LinearModel

if TYPE_CHECKING:
    from oatrace.controllers.settheoretic import cvx

LEVEL_TOL = 1e-9


class SetTheoreticController:
    """Single-scenario controller over a :class:`Design` (``scenario`` is recorded, not used).

    fail_at_steps: test hook -- the online solve is reported as failed at these step counts
    (0-based, counted since ``reset``), which exercises the fallback law.
    """

    def __init__(
        self,
        design: Design,
        model: LinearModel,
        cfg: SetTheoreticConfig,
        *,
        fail_at_steps: frozenset[int] = frozenset(),
    ) -> None:
        self.design, self.model, self.cfg = design, model, cfg
        self.fail_at_steps = frozenset(fail_at_steps)
        self.family = design.family
        sets = design.sets
        n = model.n
        self._centers = np.array([s.center for s in sets])
        self._Pinv = np.array([np.linalg.inv(s.P) for s in sets])
        self._Pinv = 0.5 * (self._Pinv + self._Pinv.transpose(0, 2, 1))
        self._local = [s.local_gain for s in sets]
        # selector gains u_s = u_eq + S_k (z - c): W_ux W_xx^{-1} (= K for IR sets)
        self._sel = [s.W[n:, :n] @ np.linalg.inv(s.W[:n, :n]) for s in sets]
        self._fast: list[qp_fast.FastSet | None] = [
            None
            if s.local_gain
            else qp_fast.FastSet(
                s.center, s.u_eq, s.W, cfg.alpha, cfg.beta, cfg.R_u, model.u_lower, model.u_upper
            )
            for s in sets
        ]
        self._lmi: cvx.LmiOnline | None = None
        self._lmi_data: dict[int, cvx.OnlineData] = {}
        if cfg.solver == "cvxpy":
            from oatrace.controllers.settheoretic import cvx

            self._lmi = cvx.LmiOnline(
                n, model.m, cfg.alpha, cfg.beta, cfg.R_u, model.u_lower, model.u_upper
            )
        self._steps = 0

    # ----------------------------------------------------------------- helpers
    def levels(self, z: FloatArray) -> FloatArray:
        """(N,) levels (z - c_k)^T P_k^{-1} (z - c_k) of every set."""
        d = np.asarray(z, float) - self._centers
        return np.einsum("ij,ijk,ik->i", d, self._Pinv, d)

    def locate(self, z: FloatArray) -> int | None:
        """k(t) = min k with z in T_k, or None."""
        inside = self.levels(z) <= 1.0 + LEVEL_TOL
        return int(np.argmax(inside)) if inside.any() else None

    def selector(self, k: int, z: FloatArray) -> FloatArray:
        s = self.design.sets[k]
        return s.u_eq + self._sel[k] @ (np.asarray(z, float) - s.center)

    def _clip(self, u: FloatArray) -> FloatArray:
        return np.clip(u, self.model.u_lower, self.model.u_upper)

    def _gammas(self, k: int, z: FloatArray, u: FloatArray) -> dict[str, FloatArray]:
        s = self.design.sets[k]
        n = self.model.n
        d = np.concatenate([np.asarray(z, float) - s.center, u - s.u_eq])
        if s.local_gain:
            gz = float((d[:n]) @ self._Pinv[k] @ d[:n])
        else:
            gz = float(d @ np.linalg.solve(s.W, d))
        gu = float(u @ self.cfg.R_u @ u)
        return {"gamma_z": np.array([gz]), "gamma_u": np.array([gu])}

    # ----------------------------------------------------------------- protocol
    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        """Start a run (deterministic: ``seed`` is accepted for the protocol and unused)."""
        del z0, seed
        self._steps = 0

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        del t, scenario
        step_no = self._steps
        self._steps += 1
        z = np.asarray(z, float)
        lv = self.levels(z)
        inside = lv <= 1.0 + LEVEL_TOL
        if not inside.any():
            k = int(np.argmin(lv))
            u = self._clip(self.selector(k, z))
            return StepResult(
                u=u,
                mode=Mode.FALLBACK,
                stats=SolverStats("none", SolveStatus.ERROR),
                membership=None,
                fallback=True,
            )
        k = int(np.argmax(inside))
        s = self.design.sets[k]
        if self._local[k]:
            assert s.K is not None, "a local-gain set carries its gain K"
            u = self._clip(s.u_eq + s.K @ (z - s.center))
            return StepResult(
                u=u,
                mode=Mode.LOCAL_GAIN,
                stats=SolverStats.none(),
                membership=Membership(self.family, k, self.family, k),
                decision=self._gammas(k, z, u),
            )
        membership = Membership(self.family, k, self.family, k - 1)
        u, stats = self._solve(k, z, step_no)
        if not stats.status.ok and stats.status is not SolveStatus.INACCURATE:
            u = self._clip(self.selector(k, z))
            return StepResult(
                u=u, mode=Mode.FALLBACK, stats=stats, membership=membership,
                decision=self._gammas(k, z, u), fallback=True,
            )  # fmt: skip
        return StepResult(
            u=u, mode=Mode.ONLINE_QP, stats=stats, membership=membership,
            decision=self._gammas(k, z, u),
        )  # fmt: skip

    def _solve(self, k: int, z: FloatArray, step_no: int) -> tuple[FloatArray, SolverStats]:
        forced = step_no in self.fail_at_steps
        if self._lmi is None:
            fast = self._fast[k]
            assert fast is not None, "the online program runs on one-step sets only"
            t0 = time.perf_counter()
            try:
                if forced:
                    raise RuntimeError("forced solver failure (fail_at_steps)")
                (u1, u2), obj, status, iters = qp_fast.solve(fast, z.tolist())
            except Exception:
                return np.full(2, np.nan), SolverStats(
                    "settheoretic-fast", SolveStatus.ERROR, 0, time.perf_counter() - t0
                )
            dt = time.perf_counter() - t0
            return np.array([u1, u2]), SolverStats("settheoretic-fast", status, iters, dt, obj)
        from oatrace.controllers.settheoretic import cvx

        data = self._lmi_data.get(k)
        if data is None:
            s = self.design.sets[k]
            data = self._lmi_data[k] = cvx.online_data(s.center, s.u_eq, s.W)
        if forced:
            return np.full(self.model.m, np.nan), SolverStats("cvxpy-clarabel", SolveStatus.ERROR)
        u, _gz, _gu, stats = self._lmi.solve(data, z)
        if stats.status in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE):
            u = self._clip(u)
        return u, stats
