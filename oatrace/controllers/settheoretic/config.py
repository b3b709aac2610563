"""Configuration of the set-theoretic ellipsoidal MPC (Franzè & Lucia 2015, LTI version)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from oatrace.core import ConfigError, FloatArray

_SOLVERS = ("fast", "cvxpy")


def _identity2() -> FloatArray:
    return np.eye(2)


@dataclass(frozen=True)
class SetTheoreticConfig:
    """Offline design and online parameters of the set-theoretic controller (seed 000, §4-5)."""

    lam: float = 0.95
    """S-procedure multiplier lambda in (0, 1) of the one-step LMI (dimensionless)."""

    max_sets: int = 400
    """Upper bound on the number of sets of one family (T_0 included); DesignError if reached."""

    saturation_tol: float = 1e-3
    """Growth saturates (N_m) when log det P_k - log det P_{k-1} (= relative growth of det P_k,
    dimensionless) falls below this value."""

    min_segment_sets: int = 1
    """Saturation is declared only after this many one-step sets in the segment (>= 1)."""

    shrink: float = 0.8
    """rho in (0, 1): the next equilibrium is chosen inside rho * T_{N_m} (scaled about its
    center), dimensionless."""

    alpha: float = 1.0
    """Weight of gamma_z (set-level term) in the online cost alpha*gamma_z + beta*gamma_u; > 0."""

    beta: float = 0.01
    """Weight of gamma_u (input-energy term u^T R_u u) in the online cost; >= 0."""

    R_u: FloatArray = field(default_factory=_identity2)
    """(m, m) symmetric positive definite input weight of gamma_u >= u^T R_u u [1/(m/s^2)^2]."""

    terminal_lam: float = 0.9
    """S-procedure multiplier in (0, 1) of the RPI (terminal / local pair) LMI (dimensionless)."""

    design_tol: float = 1e-7
    """Tolerance recorded with each certificate: an LMI holds if lambda_min >= -design_tol."""

    nested: bool = True
    """Impose T_{k-1} subset of T_k (W_xx >= Q_prev) in the one-step recursion."""

    position_weight: float = 0.0
    """Extra weight w >= 0 of the position volume: the one-step sets maximise
    log det W_xx + w log det W_pp (pp = position block); 0 is the SPEC's W-form objective."""

    terminal_radius: float | None = None
    """Ultimate bound [m] T_0 is designed for: every position in T_0 lies within this distance
    of the goal (T_0's position semi-axes <= terminal_radius); None: the largest RPI set."""

    solver: str = "fast"
    """Online solver: "fast" (exact closed-form QP, qp_fast) or "cvxpy" (LMI (56)-(57))."""

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SetTheoreticConfig:
        """Build from a TOML ``[controller]`` table; unknown keys are one clear error."""
        known = {f.name for f in fields(cls)}
        extra = sorted(set(d) - known)
        if extra:
            raise ConfigError(f"[controller]: unknown key(s) {extra}; known: {sorted(known)}")
        try:
            return cls(**d)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"[controller]: {e}") from None

    def __post_init__(self) -> None:
        R = np.asarray(self.R_u, dtype=float)
        object.__setattr__(self, "R_u", R)
        if not 0.0 < self.lam < 1.0:
            raise ConfigError(f"controller.lam must lie in (0, 1), got {self.lam}")
        if not 0.0 < self.terminal_lam < 1.0:
            raise ConfigError(
                f"controller.terminal_lam must lie in (0, 1), got {self.terminal_lam}"
            )
        if int(self.max_sets) != self.max_sets or self.max_sets < 2:
            raise ConfigError(f"controller.max_sets must be an integer >= 2, got {self.max_sets}")
        if not self.saturation_tol > 0.0:
            raise ConfigError(f"controller.saturation_tol must be > 0, got {self.saturation_tol}")
        if int(self.min_segment_sets) != self.min_segment_sets or self.min_segment_sets < 1:
            raise ConfigError(
                f"controller.min_segment_sets must be an integer >= 1, got {self.min_segment_sets}"
            )
        if not 0.0 < self.shrink < 1.0:
            raise ConfigError(f"controller.shrink must lie in (0, 1), got {self.shrink}")
        if not self.alpha > 0.0:
            raise ConfigError(f"controller.alpha must be > 0, got {self.alpha}")
        if not self.beta >= 0.0:
            raise ConfigError(f"controller.beta must be >= 0, got {self.beta}")
        if R.ndim != 2 or R.shape[0] != R.shape[1]:
            raise ConfigError(f"controller.R_u must be a square matrix, got shape {R.shape}")
        if not np.allclose(R, R.T, atol=1e-12) or np.linalg.eigvalsh(0.5 * (R + R.T))[0] <= 0:
            raise ConfigError("controller.R_u must be symmetric positive definite")
        if not self.design_tol > 0.0:
            raise ConfigError(f"controller.design_tol must be > 0, got {self.design_tol}")
        if not self.position_weight >= 0.0:
            raise ConfigError(
                f"controller.position_weight must be >= 0, got {self.position_weight}"
            )
        if self.terminal_radius is not None and not self.terminal_radius > 0.0:
            raise ConfigError(
                f"controller.terminal_radius must be > 0, got {self.terminal_radius}"
            )
        if self.solver not in _SOLVERS:
            raise ConfigError(f"controller.solver must be one of {_SOLVERS}, got {self.solver!r}")
