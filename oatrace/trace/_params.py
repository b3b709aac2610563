"""Typed controller-family parameters recorded in `ModelInfo.params` (one message per family).

Each dataclass mirrors the protobuf message of the same name in ``schemas/oatrace.proto``
(same field names); `oatrace.trace._codec` converts them generically. A family's top-level
message (`SetTheoreticParams`, `VpcParams`) carries a ``VERSION``: the codec writes it and
refuses to read another, so one family's parameters can evolve without a schema major.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from oatrace.core import FloatArray

IntArray = npt.NDArray[np.int64]

FAMILY_KINDS = ("scenario", "obstacle", "switch")
"""`SetFamily.kind` values (seed 000 section 4.3); major 1 stored them as codes 0, 1, 2."""


@dataclass(frozen=True, slots=True)
class LinearDynamics:
    """z+ = A z + B u + G_w w with ||w||_2 <= w_bound; A: (n, n), B: (n, m), G_w: (n, q)
    (None: no disturbance input)."""

    A: FloatArray
    B: FloatArray
    G_w: FloatArray | None = None
    w_bound: float = 0.0


@dataclass(frozen=True, slots=True)
class OnlineCost:
    """Online cost alpha gamma_z + beta gamma_u with input weight R_u: (m, m) (seed 000 (55))."""

    R_u: FloatArray
    alpha: float
    beta: float


@dataclass(frozen=True, slots=True)
class SetFamily:
    """One ellipsoid family of the switching scheme, its sets on ``/sets/<name>``.

    kind: one of `FAMILY_KINDS`; scenario: i; obstacle: j (1-based position of the obstacle
    in scenario i, 0 for a scenario family); unnested: the indices k whose one-step set was
    designed without T_{k-1} in T_k; d, D: d_ij, D_ij [m] of an obstacle family (else None).
    """

    name: str
    kind: str
    scenario: int
    obstacle: int
    unnested: tuple[int, ...] = ()
    d: float | None = None
    D: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAMILY_KINDS:
            raise ValueError(f"family {self.name!r}: kind {self.kind!r} not in {FAMILY_KINDS}")


@dataclass(frozen=True, slots=True)
class ScenarioEdge:
    """An admissible scenario switch source -> target (seed 000 Definitions 6-7)."""

    source: int
    target: int


@dataclass(frozen=True, slots=True)
class SwitchingParams:
    """Bounds and families of the switching scheme. eps: (37), d: (39), D: (40),
    assumption2_d: the Assumption-2 distance, all [m]; families in design order."""

    eps: float
    d: float
    D: float
    assumption2_d: float
    graph: tuple[ScenarioEdge, ...]
    families: tuple[SetFamily, ...]


@dataclass(frozen=True, slots=True)
class SetTheoreticParams:
    """Parameters of the set-theoretic controllers (settheoretic-lti, -switching).

    dynamics: the linear model; cost: the online cost (None when not recorded);
    switching: the switching scheme (None for one scenario).
    """

    VERSION: ClassVar[int] = 1

    dynamics: LinearDynamics | None = None
    cost: OnlineCost | None = None
    switching: SwitchingParams | None = None


@dataclass(frozen=True, slots=True)
class PanCamera:
    """Pan camera of the visual servo: delta_rp [m] robot centre -> pan axis, focal (image
    units), height [m]."""

    delta_rp: float
    focal: float
    height: float


@dataclass(frozen=True, slots=True)
class VpcControllerParams:
    """The VPC's knobs (seed 001): horizons N_p, N_c, relaxed moves N_r; terminal (8) (None:
    not recorded), obstacle (10) and improvement (section IV) switches; tolerances delta_tc,
    delta_c [m]; relax factor; per-move input bounds lower, upper: (N_c, m)."""

    N_p: int
    N_c: int
    N_r: int
    terminal: bool | None
    obstacle: bool
    improve: bool
    delta_tc: float
    delta_c: float
    relax: float
    lower: FloatArray
    upper: FloatArray


@dataclass(frozen=True, slots=True)
class VpcCheckParams:
    """What the checker calls converged (final ||S - S*|| <= converge_tol) and stuck (the
    error fell by less than stuck_progress over the last stuck_window_s [s])."""

    converge_tol: float
    stuck_window_s: float
    stuck_progress: float


@dataclass(frozen=True, slots=True)
class VpcParams:
    """Parameters of the visual predictive controller (seed 001).

    landmark: (N_v, 3) world points; goal_camera: (3,) pose (x_c, y_c, theta_c);
    goal_features: S* (2 N_v,); obstacle_points: (k, 2) centres of the obstacle constraint.
    """

    VERSION: ClassVar[int] = 1

    camera: PanCamera
    landmark: FloatArray
    goal_camera: FloatArray
    goal_features: FloatArray
    obstacle_points: FloatArray
    controller: VpcControllerParams
    check: VpcCheckParams


@dataclass(frozen=True, slots=True)
class DefoortParams:
    """Constants of the decentralized robust RHC of seed 002 (SPEC 4.3), per robot.

    robots: ids in the order of the recorded conflict-set vectors; goals: (N, 2) [m];
    edges: (E, 2) int indices of the communication graph; bounds v_max [m/s], w_max
    [rad/s]; plan bounds v_max - eps_v, w_max - eps_w; perturbation bounds perturb_v,
    perturb_w; d_safe, d_com, rho (tracking tube), delta (compatibility), radius via
    ModelInfo; horizon_s T_p, update_s T_u [s]; n_samples; knots of the cubic B-spline;
    solver_margin [m]; goal_tol [m]; settle_s [s].
    """

    VERSION: ClassVar[int] = 1

    scheme: str
    robots: tuple[str, ...]
    goals: FloatArray
    edges: IntArray
    v_max: float
    w_max: float
    eps_v: float
    eps_w: float
    perturb_v: float
    perturb_w: float
    d_safe: float
    d_com: float
    rho: float
    delta: float
    horizon_s: float
    update_s: float
    n_samples: int
    knots: FloatArray
    solver_margin: float
    goal_tol: float
    settle_s: float


@dataclass(frozen=True, slots=True)
class Li2005Geometry:
    """Platform and arm of seed 003 [m]: wheel track d_m, wheel radius r_f, castor pivot
    l_r behind the axle, trail d_r, castor radius r_r (eq. (1)-(4)); the body box (3,) in
    the platform frame; the arm base ``mount`` (3,); ``dh`` (n, 4) standard DH rows
    (d, a, alpha, theta_offset); the links' capsule radius."""

    d_m: float
    r_f: float
    l_r: float
    d_r: float
    r_r: float
    box_lower: FloatArray
    box_upper: FloatArray
    mount: FloatArray
    dh: FloatArray
    link_radius: float


@dataclass(frozen=True, slots=True)
class Li2005Ball:
    """A ball obstacle: centre (3,) and radius [m]."""

    name: str
    center: FloatArray
    radius: float


@dataclass(frozen=True, slots=True)
class Li2005ControllerParams:
    """Planner (11)-(14) and RANFC (15)-(23) constants (see `Li2005Config`); h_lower/upper
    (n + 2,) and x_in_lower/upper (N_i,): the bounds of the initialisation (18)."""

    K_P: float
    K_I: float
    K: float
    gamma_mu: float
    gamma_sigma: float
    gamma_w: float
    Lambda: float
    N_r: int
    d_c: float
    k_phi: float
    boundary_layer: float
    weighting: str
    posture_gain: float
    qsd_max: float
    h_lower: FloatArray
    h_upper: FloatArray
    x_in_lower: FloatArray
    x_in_upper: FloatArray


@dataclass(frozen=True, slots=True)
class Li2005CheckParams:
    """What the checker requires: ||x - x_d|| <= track_tol over the last settle_s [s];
    sigma_min(J) >= sigma_min; nonholonomic residuals <= constraint_tol."""

    track_tol: float
    settle_s: float
    sigma_min: float
    constraint_tol: float


@dataclass(frozen=True, slots=True)
class Li2005Params:
    """Parameters of the mobile modular manipulator family (seed 003): geometry, ball
    obstacles, controller constants, check thresholds, the candidate critical points'
    labels (the order of the recorded ``distance`` / ``critical``, point-major, obstacle
    fastest) and the actuator limits tau_max (n + 2,) [N m]."""

    VERSION: ClassVar[int] = 1

    geometry: Li2005Geometry
    obstacles: tuple[Li2005Ball, ...]
    controller: Li2005ControllerParams
    check: Li2005CheckParams
    candidate_labels: tuple[str, ...]
    tau_max: FloatArray


Params = SetTheoreticParams | VpcParams | DefoortParams | Li2005Params
"""The family parameters a `ModelInfo` can carry (the ``params`` oneof)."""

__all__ = [
    "FAMILY_KINDS",
    "DefoortParams",
    "IntArray",
    "Li2005Ball",
    "Li2005CheckParams",
    "Li2005ControllerParams",
    "Li2005Geometry",
    "Li2005Params",
    "LinearDynamics",
    "OnlineCost",
    "PanCamera",
    "Params",
    "ScenarioEdge",
    "SetFamily",
    "SetTheoreticParams",
    "SwitchingParams",
    "VpcCheckParams",
    "VpcControllerParams",
    "VpcParams",
]
