"""Configuration of the visual predictive controller (seed 001, Table I)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from oatrace.core import ConfigError

SOLVERS = ("ipopt", "slsqp", "sqp")


@dataclass(frozen=True)
class VpcConfig:
    """VPC of seed 001: cost (5), terminal constraint (8), bounds (9), obstacle constraint (10),
    trajectory improvement (section IV). Validated on construction."""

    N_p: int = 15
    """Prediction horizon N_p [steps]."""
    N_c: int = 15
    """Control horizon N_c [moves]; moves beyond N_c repeat the last one (N_c <= N_p)."""
    N_r: int = 0
    """Moves with relaxed bounds: the last N_r of the N_c moves (9)."""
    terminal: bool = False
    """Terminal constraint (8): ||S^(k+N_p) - S*|| <= delta_tc."""
    obstacle: bool = True
    """Obstacle constraint (10) along the predicted arcs and segments."""
    improve: bool = False
    """Trajectory improvement of section IV (merging + extraction with equivalent controls)."""
    delta_tc: float = 0.01
    """Terminal threshold delta_tc of (8) [image units, f = focal]."""
    delta_c: float = 0.6
    """Required distance delta_c from each obstacle point to the robot-centre path (10) [m]."""
    relax: float = 10.0
    """Relaxed bounds = relax x tight bounds on the last N_r moves (seed 001: ten times)."""
    arc_samples: int = 6
    """M: samples per predicted piece in the NLP's transcription of (10). Any path point lies
    within v T / (2 M) of a sample, so the NLP asks distance >= delta_c + v T / (2 M) at the
    samples: a conservative, exact guarantee of (10) (the checker uses the closed form)."""
    solver: str = "ipopt"
    """``ipopt`` (IPOPT through CasADi), ``slsqp`` (NLopt's LD_SLSQP, the paper's SQP solver,
    gradients from CasADi) or ``sqp`` (CasADi's sqpmethod with qrqp and L-BFGS)."""
    max_iter: int = 300
    """Iteration limit of the NLP solver (``slsqp``: NLopt's evaluation limit)."""
    tol: float = 1e-8
    """Optimality tolerance of the NLP solver (``slsqp``: relative x tolerance, relative f
    tolerance / 100, and the constraint tolerance a returned point must meet to count as
    optimal)."""
    dual_warm_start: bool = True
    """IPOPT: also warm-start the multipliers from the previous solve."""
    retry_cold: bool = False
    """IPOPT: when a multiplier-warm-started solve is not optimal, solve once more from the
    same primal start without multipliers (the statistics add both calls). The shifted
    warm start can move a relaxed move into a tight slot, where it is clipped; the previous
    multipliers then misguide IPOPT (vpc2020-omega2/3: 4 failed solves, none with this).
    Off by default: the committed recordings were made without it."""
    restarts: bool = True
    """When the solve from the shifted previous plan gives no usable plan (not optimal /
    inaccurate, or the plan fails the exact re-check), solve again cold: the shifted plan
    through a relaxed terminal constraint (10 delta_tc, then the exact problem from its
    plan), the previous plan unshifted, the fixed guesses of `restart_guesses` (straight
    ahead, detours left and right); apply the first usable plan; only when none is usable
    does the step fall back. The cause of the first failure is logged either way. Steps whose
    first solve succeeds are unchanged."""
    backoff_tc: float = 1e-3
    """Relative back-off of the terminal threshold inside the NLP (absorbs solver tolerances;
    the validation and the checker use delta_tc itself)."""
    backoff_c: float = 1e-4
    """Absolute back-off [m] of delta_c inside the NLP (same purpose)."""

    def __post_init__(self) -> None:
        for name in ("N_p", "N_c", "arc_samples", "max_iter"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ConfigError(f"controller.{name} must be a positive integer, got {v!r}")
        if not isinstance(self.N_r, int) or not 0 <= self.N_r < self.N_c:
            raise ConfigError(f"controller.N_r must satisfy 0 <= N_r < N_c, got {self.N_r!r}")
        if self.N_c > self.N_p:
            raise ConfigError(f"controller.N_c ({self.N_c}) must be <= N_p ({self.N_p})")
        if self.improve and self.N_c != self.N_p:
            raise ConfigError("controller.improve needs N_c == N_p (the improvement re-times "
                              "the N_c predicted moves)")
        for name in ("delta_tc", "delta_c", "tol"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not v > 0:
                raise ConfigError(f"controller.{name} must be > 0, got {v!r}")
        if not isinstance(self.relax, int | float) or self.relax < 1:
            raise ConfigError(f"controller.relax must be >= 1, got {self.relax!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"controller.solver must be one of {SOLVERS}, got {self.solver!r}")
        for name in ("terminal", "obstacle", "improve", "dual_warm_start", "retry_cold",
                     "restarts"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"controller.{name} must be true or false")
        if not 0 <= self.backoff_tc < 0.5 or not 0 <= self.backoff_c < 0.1:
            raise ConfigError("controller.backoff_tc must be in [0, 0.5), backoff_c in [0, 0.1)")

    @property
    def n_tight(self) -> int:
        """N_c - N_r: moves with the tight (actuator) bounds."""
        return self.N_c - self.N_r

    @staticmethod
    def from_dict(d: dict[str, Any]) -> VpcConfig:
        known = {f.name for f in fields(VpcConfig)}
        extra = set(d) - known
        if extra:
            raise ConfigError(
                f"[controller]: unknown key(s) {sorted(extra)}; known: {sorted(known)}"
            )
        return VpcConfig(**d)
