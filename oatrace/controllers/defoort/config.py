"""Configuration of the decentralized robust RHC of seed 002 (SPEC 4.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from oatrace.core import ConfigError

SCHEMES = ("decentralized", "centralized")
SOLVERS = ("scipy-slsqp", "casadi-ipopt", "casadi-sqpmethod")


@dataclass(frozen=True)
class DefoortConfig:
    """Planner, tracking and constraint constants (``[controller]`` of the experiment)."""

    scheme: str = "decentralized"
    """``decentralized`` (one local problem per robot, conflict sets) or ``centralized``
    (one problem over all robots: the paper's reference)."""
    solver: str = "scipy-slsqp"
    """SQP of the planning problems (see benchmarks/bench_defoort_solvers.py)."""
    horizon_s: float = 3.0
    """Planning horizon T_p [s]."""
    update_s: float = 0.6
    """Update period T_u = t_{k+1} - t_k [s] (a multiple of the sample spacing h)."""
    n_ctrl: int = 8
    """Control points of each cubic B-spline (x(t), y(t)) (17)."""
    n_samples: int = 15
    """Constraint samples per horizon: tau_j = j h, h = T_p / n_samples, j = 0..n_samples."""
    d_safe: float = 0.4
    """Inter-robot collision distance d_safe [m] (centre to centre)."""
    d_com: float = 1.2
    """Communication range d_com [m] (SPEC 4.3: links of 1.2 m)."""
    rho: float = 0.05
    """Tracking tube rho [m]: the planner keeps every distance rho farther per robot, the
    tracking law must keep ||p - p_ref|| <= rho (certified)."""
    delta: float = 0.15
    """Compatibility bound delta [m]: a new local plan stays within delta of the plan the
    robot announced at the previous update (neighbours plan against that one)."""
    eps_v: float = 0.05
    """Tightening eps_v of the speed bound [m/s] kept for tracking (ISM authority)."""
    eps_w: float = 0.3
    """Tightening eps_w of the turn-rate bound [rad/s]."""
    k1: float = 1.0
    """Tracking gain on the longitudinal error e1 [1/s] (saturated)."""
    k2: float = 10.0
    """Tracking gain on the lateral error e2 [1/m^2 ...] (saturated)."""
    k3: float = 3.0
    """Tracking gain on the heading error e3 [1/m]."""
    w_goal: float = 1.0
    """Weight of sum_j ||p(tau_j) - p_fin||^2 h in the cost."""
    w_input: float = 0.1
    """Weight of sum_j ||p'(tau_j)||^2 h (the input term of the cost)."""
    solver_margin: float = 1e-4
    """Extra margin [m] inside every planner constraint (the solver's accuracy)."""
    max_iter: int = 100
    """SQP iteration limit."""
    goal_tol: float = 0.1
    """Arrived: ||p - p_fin|| <= goal_tol [m]."""

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ConfigError(f"controller.scheme {self.scheme!r} unknown; known: {SCHEMES}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"controller.solver {self.solver!r} unknown; known: {SOLVERS}")
        for f in ("horizon_s", "update_s", "d_safe", "d_com", "delta", "goal_tol", "k1",
                  "k2", "k3", "w_goal"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"controller.{f} must be > 0, got {v!r}")
        for f in ("rho", "eps_v", "eps_w", "w_input", "solver_margin"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"controller.{f} must be >= 0, got {v!r}")
        if self.n_ctrl < 5 or self.n_samples < self.n_ctrl:
            raise ConfigError("controller needs n_ctrl >= 5 and n_samples >= n_ctrl")
        steps = self.update_s / self.h
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(f"controller.update_s {self.update_s} must be a multiple of "
                              f"h = horizon_s / n_samples = {self.h:g}")
        if self.update_s >= self.horizon_s:
            raise ConfigError("controller.update_s must be shorter than horizon_s")
        if self.d_com <= self.d_safe:
            raise ConfigError("controller.d_com must exceed d_safe")

    @property
    def h(self) -> float:
        """Sample spacing h = T_p / n_samples [s]."""
        return self.horizon_s / self.n_samples

    @property
    def shift(self) -> int:
        """Samples per update period: T_u / h."""
        return int(round(self.update_s / self.h))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DefoortConfig:
        known = {f.name for f in fields(cls)}
        bad = [k for k in d if k not in known]
        if bad:
            raise ConfigError(f"[controller]: unknown key {bad[0]!r}")
        try:
            return cls(**d)
        except TypeError as e:
            raise ConfigError(f"[controller]: {e}") from None
