"""Configuration of the self-motion planner and the RANFC of seed 003 (section 4 values)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from oatrace.core import ConfigError

WEIGHTINGS = ("identity", "inertia")


@dataclass(frozen=True)
class Li2005Config:
    """Self-motion planner (11)-(14) and robust adaptive neural-fuzzy controller (15)-(23).

    Defaults are the paper's section-4 values; the knobs below ``k_phi`` are reconstructions
    (the paper gives no value) and say so. Validated on construction.
    """

    K_P: float = 100.0
    """K_P = diag{100}: proportional gain on s of (20)."""
    K_I: float = 10.0
    """K_I = diag{10}: integral gain on int s dt of (20)."""
    K: float = 50.0
    """K = diag{50}: gain of the robust term K sgn(s) of (20)."""
    gamma_mu: float = 0.1
    """Gamma_mu of (22) (adaptation rate of the membership means)."""
    gamma_sigma: float = 0.1
    """Gamma_sigma of (22) (of the membership widths)."""
    gamma_w: float = 0.1
    """Gamma_w of (22) (of the output centroids)."""
    Lambda: float = 2.0
    """Lambda = diag{2.0} of (16): x_s' = x_Ed' - Lambda e."""
    N_r: int = 200
    """Rules per neural-fuzzy system (15)."""
    d_c: float = 0.5
    """Cut-off distance d_c of (11) [m]: a point closer than d_c to an obstacle is critical."""
    k_phi: float = 1.0
    """k_phi of (11); 0 switches the obstacle avoidance off (the violating run)."""
    boundary_layer: float = 0.0
    """Reconstruction: 0 applies K sgn(s) as in (20); phi > 0 applies K sat(s / phi), the
    usual boundary layer that stops the numerical chattering of sgn (s is then ultimately
    bounded by about phi instead of converging)."""
    weighting: str = "identity"
    """Reconstruction: ``identity`` is the paper's Moore-Penrose J^+ with orthonormal null
    basis J_N (7); ``inertia`` uses the W-weighted inverse J^+_W = W^-1 J^T (J W^-1 J^T)^-1
    and a null basis with J_N^T W J_N = I, W = M_q(q(0)) of the nominal model (a constant,
    so the controller still knows no dynamics online). Any invertible J_E keeps (10)-(27);
    W makes the null-space coordinates' inertia about 1, which the paper's gains need to
    be stable at a sampled control period dt (with ``identity`` the wrist's null-space mode
    has K_P / M_bar ~ 10^4 1/s)."""
    posture_gain: float = 0.0
    """Reconstruction: an extra self-motion -posture_gain (q_arm - q_arm(0)) added to (13)
    (keeps the arm away from its stretched singularity); 0 is the paper's planner."""
    qsd_max: float = math.inf
    """Reconstruction: the desired self-motion q_sd' of (13) is scaled down to this norm."""
    h_margin: float = 10.0
    """Reconstruction of the bounds of (18): h in [G_bar(q0) - h_margin, G_bar(q0) +
    h_margin] per element (G_bar of the nominal model at the start) [N m]."""
    nfs_range_pos: float = 3.0
    """Reconstruction of the input bounds of (18): positions and angles of x_in range over
    their start value +- this [m, rad]."""
    nfs_range_vel: float = 3.0
    """... velocities +- this around 0 [m/s, rad/s]."""
    nfs_range_acc: float = 3.0
    """... accelerations +- this around 0 [m/s^2]."""
    sigma_floor: float = 0.1
    """Reconstruction: the widths sigma are projected onto [sigma_floor sigma_0, inf) (the
    adaptation (22) alone can drive a width through 0)."""

    def __post_init__(self) -> None:
        for f in ("K_P", "K_I", "K", "gamma_mu", "gamma_sigma", "gamma_w", "Lambda", "d_c",
                  "k_phi", "boundary_layer", "posture_gain", "h_margin", "nfs_range_pos",
                  "nfs_range_vel", "nfs_range_acc", "sigma_floor"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and v >= 0 and not math.isnan(v)):
                raise ConfigError(f"controller.{f} must be a number >= 0, got {v!r}")
        for f in ("K_P", "Lambda", "d_c", "nfs_range_pos", "nfs_range_vel", "nfs_range_acc"):
            if not getattr(self, f) > 0:
                raise ConfigError(f"controller.{f} must be > 0, got {getattr(self, f)!r}")
        if not (isinstance(self.N_r, int) and self.N_r >= 1):
            raise ConfigError(f"controller.N_r must be an integer >= 1, got {self.N_r!r}")
        if self.weighting not in WEIGHTINGS:
            raise ConfigError(f"controller.weighting {self.weighting!r} unknown; known: "
                              f"{WEIGHTINGS}")
        if not self.qsd_max > 0:
            raise ConfigError(f"controller.qsd_max must be > 0, got {self.qsd_max!r}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> Li2005Config:
        """From a ``[controller]`` table (unknown keys refused by the caller)."""
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in raw.items() if k in known}
        try:
            return cls(**kw)
        except TypeError as e:  # pragma: no cover - keys are checked before
            raise ConfigError(f"[controller]: {e}") from None
