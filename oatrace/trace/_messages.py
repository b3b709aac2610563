"""Typed messages the simulation loop emits to a Recorder.

Each dataclass mirrors one protobuf message of ``schemas/oatrace.proto`` with the same
field names (the sets: the wrapper ``Set`` plus its ``shape`` member); the generic codec
(`oatrace.trace._codec`) converts between them. Arrays are float64 numpy arrays (int64
for exponents); times are simulated nanoseconds. The family parameters are in
`oatrace.trace._params`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from oatrace.core import FloatArray, Mode, SolverStats
from oatrace.trace._params import (
    IntArray,
    Params,
)


@dataclass(frozen=True, slots=True)
class ModelInfo:
    """One robot's model as recorded: names, sample time dt [s], constraints, its radius
    and the parameters of its controller family.

    State constraints: state_H z <= state_g. Input box: u_lower <= u <= u_upper.
    radius [m]: the robot's required clearance to obstacles (None: not recorded, the
    world's ``robot_radius`` applies; the reader fills it in). params: the family's typed
    parameters (`SetTheoreticParams` with the linear dynamics, `VpcParams`, or None).
    """

    robot: str
    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    dt: float
    u_lower: FloatArray
    u_upper: FloatArray
    state_H: FloatArray
    state_g: FloatArray
    position_index: tuple[int, ...]
    radius: float | None = None
    params: Params | None = None


@dataclass(frozen=True, slots=True)
class Obstacle:
    """Convex polytope {p : H p <= g} in the plane; H: (q, 2), g: (q,)."""

    scenario: int
    name: str
    H: FloatArray
    g: FloatArray


@dataclass(frozen=True, slots=True)
class Disc:
    """Disc obstacle {p : ||p - center|| <= radius}; safety_radius: clearance required from
    its centre (the safety circle, e.g. delta_c of seed 001 (10)). center: (2,)."""

    scenario: int
    name: str
    center: FloatArray
    radius: float
    safety_radius: float


@dataclass(frozen=True, slots=True)
class World:
    """Environment box lower <= p <= upper, every scenario's obstacles, start and goal.

    discs: disc obstacles (seed 001); empty for polygonal scenes. robot_radius [m]: the
    clearance every robot needs (transition: `ModelInfo.radius` is the per-robot value).
    """

    lower: FloatArray
    upper: FloatArray
    obstacles: tuple[Obstacle, ...]
    scenarios: tuple[int, ...]
    robot_radius: float
    start: FloatArray
    goal: FloatArray
    discs: tuple[Disc, ...] = ()


@dataclass(frozen=True, slots=True)
class ScenarioChange:
    t_ns: int
    scenario: int
    previous: int


@dataclass(frozen=True, slots=True)
class State:
    """z: (n,) state at simulated time t_ns."""

    t_ns: int
    robot: str
    z: FloatArray


@dataclass(frozen=True, slots=True)
class Input:
    """u: (m,) input applied over [t, t + dt); lower/upper: bounds in force."""

    t_ns: int
    robot: str
    u: FloatArray
    lower: FloatArray
    upper: FloatArray


@dataclass(frozen=True, slots=True)
class ControllerStep:
    """One controller step: mode, membership claim and promise, solver stats, decision values."""

    t_ns: int
    robot: str
    mode: Mode
    family: str
    k: int
    target_family: str
    target_k: int
    stats: SolverStats
    decision: dict[str, FloatArray] = field(default_factory=dict)
    fallback: bool = False
    scenario: int = 0


@dataclass(frozen=True, slots=True)
class CertificateData:
    """Numbers that certify one offline claim; ``kind`` says which claim.

    Kinds used by the set-theoretic controller (see oatrace.analysis.certificates):
    ``rpi``, ``one_step``, ``containment``.
    """

    kind: str
    data: dict[str, FloatArray]
    tolerance: float


@dataclass(frozen=True, slots=True)
class EllipsoidSet:
    """T^family_index = {z : (z - center)^T P^{-1} (z - center) <= 1}; P: (n, n) > 0.

    W: ((n+m), (n+m)) extended ellipsoid {(z - c, u - u_eq)^T W^{-1} (.) <= 1} whose
    projection on z is the set (W_zz = P). halfspaces: (q, n+1) rows [h, b], h^T z <= b
    imposed on the set during design (state box, environment, convexified obstacles).
    """

    family: str
    index: int
    scenario: int
    center: FloatArray
    P: FloatArray
    u_eq: FloatArray
    local_gain: bool = False
    K: FloatArray | None = None
    W: FloatArray | None = None
    certificates: tuple[CertificateData, ...] = ()
    halfspaces: FloatArray | None = None
    halfspace_labels: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class PolytopeSet:
    """T^family_index = {z : H z <= g}; H: (q, n), g: (q,), labels: one per row (or none)."""

    family: str
    index: int
    scenario: int
    H: FloatArray
    g: FloatArray
    labels: tuple[str, ...] = ()
    certificates: tuple[CertificateData, ...] = ()


@dataclass(frozen=True, slots=True)
class SosCertificate:
    """s(x) = m(x)^T gram m(x), an SOS polynomial (gram >= 0) over the monomial basis m.

    basis: (n_basis, n_vars) int exponents of m(x); gram: (n_basis, n_basis); name: the
    multiplier or claim it certifies (e.g. ``level``, ``sigma_1``).
    """

    name: str
    basis: IntArray
    gram: FloatArray


@dataclass(frozen=True, slots=True)
class PolynomialSet:
    """T^family_index = {x : p(x) <= level}, p(x) = sum_t coefficients[t] prod_i
    x_i^exponents[t, i], with the SOS certificates of what the designer proved.

    variables: names of x's coordinates (n_vars,); exponents: (n_terms, n_vars) int;
    coefficients: (n_terms,).
    """

    family: str
    index: int
    scenario: int
    variables: tuple[str, ...]
    exponents: IntArray
    coefficients: FloatArray
    level: float
    sos: tuple[SosCertificate, ...] = ()
    certificates: tuple[CertificateData, ...] = ()


SetMessage = EllipsoidSet | PolytopeSet | PolynomialSet
"""A designed set (``/sets/<family>``): one member of the ``Set.shape`` oneof."""


@dataclass(frozen=True, slots=True)
class Event:
    """A discrete event: level info|warning|error, kind (solver_failure, fallback, end, ...)."""

    t_ns: int
    level: str
    kind: str
    text: str
    data: dict[str, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Prediction:
    """Predicted trajectory at t_ns: states (N+1, n), inputs (N, m)."""

    t_ns: int
    robot: str
    states: FloatArray
    inputs: FloatArray


@dataclass(frozen=True, slots=True)
class Features:
    """Image features of a visual servo at t_ns: S = (X_1, Y_1, ..., X_Nv, Y_Nv).

    current: S(k) (2 N_v,); desired: S* (2 N_v,); depth: z_j (N_v,); camera: the camera
    pose chi_c = (x_c, y_c, theta_c) in the world (3,); predicted: (N_p, 2 N_v) features
    predicted along the logged plan (or an empty (0, 2 N_v) array).
    """

    t_ns: int
    robot: str
    current: FloatArray
    desired: FloatArray
    depth: FloatArray
    camera: FloatArray
    predicted: FloatArray


Message = (
    ModelInfo
    | World
    | ScenarioChange
    | State
    | Input
    | ControllerStep
    | EllipsoidSet
    | PolytopeSet
    | PolynomialSet
    | Event
    | Prediction
    | Features
)

STATIC_MESSAGES = (ModelInfo, World, EllipsoidSet, PolytopeSet, PolynomialSet)


@dataclass(frozen=True, slots=True)
class RunMeta:
    """Run metadata (MCAP metadata record ``oatrace``; all values strings there)."""

    experiment: str
    seed: int
    config_toml: str
    config_hash: str
    description: str = ""
    extra: dict[str, str] = field(default_factory=dict)


__all__ = [
    "STATIC_MESSAGES",
    "CertificateData",
    "ControllerStep",
    "Disc",
    "EllipsoidSet",
    "Event",
    "Features",
    "Input",
    "Message",
    "ModelInfo",
    "Obstacle",
    "PolynomialSet",
    "PolytopeSet",
    "Prediction",
    "RunMeta",
    "ScenarioChange",
    "SetMessage",
    "SosCertificate",
    "State",
    "World",
]
