from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Matrix(_message.Message):
    __slots__ = ("rows", "cols", "data", "ndim")
    ROWS_FIELD_NUMBER: _ClassVar[int]
    COLS_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    NDIM_FIELD_NUMBER: _ClassVar[int]
    rows: int
    cols: int
    data: _containers.RepeatedScalarFieldContainer[float]
    ndim: int
    def __init__(self, rows: _Optional[int] = ..., cols: _Optional[int] = ..., data: _Optional[_Iterable[float]] = ..., ndim: _Optional[int] = ...) -> None: ...

class IntMatrix(_message.Message):
    __slots__ = ("rows", "cols", "data", "ndim")
    ROWS_FIELD_NUMBER: _ClassVar[int]
    COLS_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    NDIM_FIELD_NUMBER: _ClassVar[int]
    rows: int
    cols: int
    data: _containers.RepeatedScalarFieldContainer[int]
    ndim: int
    def __init__(self, rows: _Optional[int] = ..., cols: _Optional[int] = ..., data: _Optional[_Iterable[int]] = ..., ndim: _Optional[int] = ...) -> None: ...

class NamedArray(_message.Message):
    __slots__ = ("name", "value")
    NAME_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    name: str
    value: Matrix
    def __init__(self, name: _Optional[str] = ..., value: _Optional[_Union[Matrix, _Mapping]] = ...) -> None: ...

class SolverStats(_message.Message):
    __slots__ = ("solver", "status", "iterations", "solve_time_s", "objective", "primal_residual", "dual_residual")
    SOLVER_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_S_FIELD_NUMBER: _ClassVar[int]
    OBJECTIVE_FIELD_NUMBER: _ClassVar[int]
    PRIMAL_RESIDUAL_FIELD_NUMBER: _ClassVar[int]
    DUAL_RESIDUAL_FIELD_NUMBER: _ClassVar[int]
    solver: str
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    primal_residual: float
    dual_residual: float
    def __init__(self, solver: _Optional[str] = ..., status: _Optional[str] = ..., iterations: _Optional[int] = ..., solve_time_s: _Optional[float] = ..., objective: _Optional[float] = ..., primal_residual: _Optional[float] = ..., dual_residual: _Optional[float] = ...) -> None: ...

class ModelInfo(_message.Message):
    __slots__ = ("schema_version", "robot", "name", "state_names", "input_names", "dt", "u_lower", "u_upper", "state_H", "state_g", "position_index", "radius", "set_theoretic", "vpc", "defoort", "li2005")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    STATE_NAMES_FIELD_NUMBER: _ClassVar[int]
    INPUT_NAMES_FIELD_NUMBER: _ClassVar[int]
    DT_FIELD_NUMBER: _ClassVar[int]
    U_LOWER_FIELD_NUMBER: _ClassVar[int]
    U_UPPER_FIELD_NUMBER: _ClassVar[int]
    STATE_H_FIELD_NUMBER: _ClassVar[int]
    STATE_G_FIELD_NUMBER: _ClassVar[int]
    POSITION_INDEX_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    SET_THEORETIC_FIELD_NUMBER: _ClassVar[int]
    VPC_FIELD_NUMBER: _ClassVar[int]
    DEFOORT_FIELD_NUMBER: _ClassVar[int]
    LI2005_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    robot: str
    name: str
    state_names: _containers.RepeatedScalarFieldContainer[str]
    input_names: _containers.RepeatedScalarFieldContainer[str]
    dt: float
    u_lower: _containers.RepeatedScalarFieldContainer[float]
    u_upper: _containers.RepeatedScalarFieldContainer[float]
    state_H: Matrix
    state_g: _containers.RepeatedScalarFieldContainer[float]
    position_index: _containers.RepeatedScalarFieldContainer[int]
    radius: float
    set_theoretic: SetTheoreticParams
    vpc: VpcParams
    defoort: DefoortParams
    li2005: Li2005Params
    def __init__(self, schema_version: _Optional[int] = ..., robot: _Optional[str] = ..., name: _Optional[str] = ..., state_names: _Optional[_Iterable[str]] = ..., input_names: _Optional[_Iterable[str]] = ..., dt: _Optional[float] = ..., u_lower: _Optional[_Iterable[float]] = ..., u_upper: _Optional[_Iterable[float]] = ..., state_H: _Optional[_Union[Matrix, _Mapping]] = ..., state_g: _Optional[_Iterable[float]] = ..., position_index: _Optional[_Iterable[int]] = ..., radius: _Optional[float] = ..., set_theoretic: _Optional[_Union[SetTheoreticParams, _Mapping]] = ..., vpc: _Optional[_Union[VpcParams, _Mapping]] = ..., defoort: _Optional[_Union[DefoortParams, _Mapping]] = ..., li2005: _Optional[_Union[Li2005Params, _Mapping]] = ...) -> None: ...

class LinearDynamics(_message.Message):
    __slots__ = ("A", "B", "G_w", "w_bound")
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    G_W_FIELD_NUMBER: _ClassVar[int]
    W_BOUND_FIELD_NUMBER: _ClassVar[int]
    A: Matrix
    B: Matrix
    G_w: Matrix
    w_bound: float
    def __init__(self, A: _Optional[_Union[Matrix, _Mapping]] = ..., B: _Optional[_Union[Matrix, _Mapping]] = ..., G_w: _Optional[_Union[Matrix, _Mapping]] = ..., w_bound: _Optional[float] = ...) -> None: ...

class OnlineCost(_message.Message):
    __slots__ = ("R_u", "alpha", "beta")
    R_U_FIELD_NUMBER: _ClassVar[int]
    ALPHA_FIELD_NUMBER: _ClassVar[int]
    BETA_FIELD_NUMBER: _ClassVar[int]
    R_u: Matrix
    alpha: float
    beta: float
    def __init__(self, R_u: _Optional[_Union[Matrix, _Mapping]] = ..., alpha: _Optional[float] = ..., beta: _Optional[float] = ...) -> None: ...

class SetFamily(_message.Message):
    __slots__ = ("name", "kind", "scenario", "obstacle", "unnested", "d", "D")
    NAME_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_FIELD_NUMBER: _ClassVar[int]
    UNNESTED_FIELD_NUMBER: _ClassVar[int]
    D_FIELD_NUMBER: _ClassVar[int]
    D_FIELD_NUMBER: _ClassVar[int]
    name: str
    kind: str
    scenario: int
    obstacle: int
    unnested: _containers.RepeatedScalarFieldContainer[int]
    d: float
    D: float
    def __init__(self, name: _Optional[str] = ..., kind: _Optional[str] = ..., scenario: _Optional[int] = ..., obstacle: _Optional[int] = ..., unnested: _Optional[_Iterable[int]] = ..., d: _Optional[float] = ..., D: _Optional[float] = ...) -> None: ...

class ScenarioEdge(_message.Message):
    __slots__ = ("source", "target")
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    source: int
    target: int
    def __init__(self, source: _Optional[int] = ..., target: _Optional[int] = ...) -> None: ...

class SwitchingParams(_message.Message):
    __slots__ = ("eps", "d", "D", "assumption2_d", "graph", "families")
    EPS_FIELD_NUMBER: _ClassVar[int]
    D_FIELD_NUMBER: _ClassVar[int]
    D_FIELD_NUMBER: _ClassVar[int]
    ASSUMPTION2_D_FIELD_NUMBER: _ClassVar[int]
    GRAPH_FIELD_NUMBER: _ClassVar[int]
    FAMILIES_FIELD_NUMBER: _ClassVar[int]
    eps: float
    d: float
    D: float
    assumption2_d: float
    graph: _containers.RepeatedCompositeFieldContainer[ScenarioEdge]
    families: _containers.RepeatedCompositeFieldContainer[SetFamily]
    def __init__(self, eps: _Optional[float] = ..., d: _Optional[float] = ..., D: _Optional[float] = ..., assumption2_d: _Optional[float] = ..., graph: _Optional[_Iterable[_Union[ScenarioEdge, _Mapping]]] = ..., families: _Optional[_Iterable[_Union[SetFamily, _Mapping]]] = ...) -> None: ...

class SetTheoreticParams(_message.Message):
    __slots__ = ("version", "dynamics", "cost", "switching")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    DYNAMICS_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    SWITCHING_FIELD_NUMBER: _ClassVar[int]
    version: int
    dynamics: LinearDynamics
    cost: OnlineCost
    switching: SwitchingParams
    def __init__(self, version: _Optional[int] = ..., dynamics: _Optional[_Union[LinearDynamics, _Mapping]] = ..., cost: _Optional[_Union[OnlineCost, _Mapping]] = ..., switching: _Optional[_Union[SwitchingParams, _Mapping]] = ...) -> None: ...

class PanCamera(_message.Message):
    __slots__ = ("delta_rp", "focal", "height")
    DELTA_RP_FIELD_NUMBER: _ClassVar[int]
    FOCAL_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    delta_rp: float
    focal: float
    height: float
    def __init__(self, delta_rp: _Optional[float] = ..., focal: _Optional[float] = ..., height: _Optional[float] = ...) -> None: ...

class VpcControllerParams(_message.Message):
    __slots__ = ("N_p", "N_c", "N_r", "terminal", "obstacle", "improve", "delta_tc", "delta_c", "relax", "lower", "upper")
    N_P_FIELD_NUMBER: _ClassVar[int]
    N_C_FIELD_NUMBER: _ClassVar[int]
    N_R_FIELD_NUMBER: _ClassVar[int]
    TERMINAL_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_FIELD_NUMBER: _ClassVar[int]
    IMPROVE_FIELD_NUMBER: _ClassVar[int]
    DELTA_TC_FIELD_NUMBER: _ClassVar[int]
    DELTA_C_FIELD_NUMBER: _ClassVar[int]
    RELAX_FIELD_NUMBER: _ClassVar[int]
    LOWER_FIELD_NUMBER: _ClassVar[int]
    UPPER_FIELD_NUMBER: _ClassVar[int]
    N_p: int
    N_c: int
    N_r: int
    terminal: bool
    obstacle: bool
    improve: bool
    delta_tc: float
    delta_c: float
    relax: float
    lower: Matrix
    upper: Matrix
    def __init__(self, N_p: _Optional[int] = ..., N_c: _Optional[int] = ..., N_r: _Optional[int] = ..., terminal: _Optional[bool] = ..., obstacle: _Optional[bool] = ..., improve: _Optional[bool] = ..., delta_tc: _Optional[float] = ..., delta_c: _Optional[float] = ..., relax: _Optional[float] = ..., lower: _Optional[_Union[Matrix, _Mapping]] = ..., upper: _Optional[_Union[Matrix, _Mapping]] = ...) -> None: ...

class VpcCheckParams(_message.Message):
    __slots__ = ("converge_tol", "stuck_window_s", "stuck_progress")
    CONVERGE_TOL_FIELD_NUMBER: _ClassVar[int]
    STUCK_WINDOW_S_FIELD_NUMBER: _ClassVar[int]
    STUCK_PROGRESS_FIELD_NUMBER: _ClassVar[int]
    converge_tol: float
    stuck_window_s: float
    stuck_progress: float
    def __init__(self, converge_tol: _Optional[float] = ..., stuck_window_s: _Optional[float] = ..., stuck_progress: _Optional[float] = ...) -> None: ...

class VpcParams(_message.Message):
    __slots__ = ("version", "camera", "landmark", "goal_camera", "goal_features", "obstacle_points", "controller", "check")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    LANDMARK_FIELD_NUMBER: _ClassVar[int]
    GOAL_CAMERA_FIELD_NUMBER: _ClassVar[int]
    GOAL_FEATURES_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_POINTS_FIELD_NUMBER: _ClassVar[int]
    CONTROLLER_FIELD_NUMBER: _ClassVar[int]
    CHECK_FIELD_NUMBER: _ClassVar[int]
    version: int
    camera: PanCamera
    landmark: Matrix
    goal_camera: _containers.RepeatedScalarFieldContainer[float]
    goal_features: _containers.RepeatedScalarFieldContainer[float]
    obstacle_points: Matrix
    controller: VpcControllerParams
    check: VpcCheckParams
    def __init__(self, version: _Optional[int] = ..., camera: _Optional[_Union[PanCamera, _Mapping]] = ..., landmark: _Optional[_Union[Matrix, _Mapping]] = ..., goal_camera: _Optional[_Iterable[float]] = ..., goal_features: _Optional[_Iterable[float]] = ..., obstacle_points: _Optional[_Union[Matrix, _Mapping]] = ..., controller: _Optional[_Union[VpcControllerParams, _Mapping]] = ..., check: _Optional[_Union[VpcCheckParams, _Mapping]] = ...) -> None: ...

class Obstacle(_message.Message):
    __slots__ = ("scenario", "name", "H", "g")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    H_FIELD_NUMBER: _ClassVar[int]
    G_FIELD_NUMBER: _ClassVar[int]
    scenario: int
    name: str
    H: Matrix
    g: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, scenario: _Optional[int] = ..., name: _Optional[str] = ..., H: _Optional[_Union[Matrix, _Mapping]] = ..., g: _Optional[_Iterable[float]] = ...) -> None: ...

class Disc(_message.Message):
    __slots__ = ("scenario", "name", "center", "radius", "safety_radius")
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    CENTER_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    SAFETY_RADIUS_FIELD_NUMBER: _ClassVar[int]
    scenario: int
    name: str
    center: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    safety_radius: float
    def __init__(self, scenario: _Optional[int] = ..., name: _Optional[str] = ..., center: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ..., safety_radius: _Optional[float] = ...) -> None: ...

class World(_message.Message):
    __slots__ = ("schema_version", "lower", "upper", "obstacles", "scenarios", "robot_radius", "start", "goal", "discs")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    LOWER_FIELD_NUMBER: _ClassVar[int]
    UPPER_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    SCENARIOS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_RADIUS_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    DISCS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    lower: _containers.RepeatedScalarFieldContainer[float]
    upper: _containers.RepeatedScalarFieldContainer[float]
    obstacles: _containers.RepeatedCompositeFieldContainer[Obstacle]
    scenarios: _containers.RepeatedScalarFieldContainer[int]
    robot_radius: float
    start: _containers.RepeatedScalarFieldContainer[float]
    goal: _containers.RepeatedScalarFieldContainer[float]
    discs: _containers.RepeatedCompositeFieldContainer[Disc]
    def __init__(self, schema_version: _Optional[int] = ..., lower: _Optional[_Iterable[float]] = ..., upper: _Optional[_Iterable[float]] = ..., obstacles: _Optional[_Iterable[_Union[Obstacle, _Mapping]]] = ..., scenarios: _Optional[_Iterable[int]] = ..., robot_radius: _Optional[float] = ..., start: _Optional[_Iterable[float]] = ..., goal: _Optional[_Iterable[float]] = ..., discs: _Optional[_Iterable[_Union[Disc, _Mapping]]] = ...) -> None: ...

class ScenarioChange(_message.Message):
    __slots__ = ("schema_version", "t_ns", "scenario", "previous")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    PREVIOUS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    scenario: int
    previous: int
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., scenario: _Optional[int] = ..., previous: _Optional[int] = ...) -> None: ...

class State(_message.Message):
    __slots__ = ("schema_version", "t_ns", "robot", "z")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    robot: str
    z: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., robot: _Optional[str] = ..., z: _Optional[_Iterable[float]] = ...) -> None: ...

class Input(_message.Message):
    __slots__ = ("schema_version", "t_ns", "robot", "u", "lower", "upper")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    U_FIELD_NUMBER: _ClassVar[int]
    LOWER_FIELD_NUMBER: _ClassVar[int]
    UPPER_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    robot: str
    u: _containers.RepeatedScalarFieldContainer[float]
    lower: _containers.RepeatedScalarFieldContainer[float]
    upper: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., robot: _Optional[str] = ..., u: _Optional[_Iterable[float]] = ..., lower: _Optional[_Iterable[float]] = ..., upper: _Optional[_Iterable[float]] = ...) -> None: ...

class ControllerStep(_message.Message):
    __slots__ = ("schema_version", "t_ns", "robot", "mode", "family", "k", "target_family", "target_k", "stats", "decision", "fallback", "scenario")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    FAMILY_FIELD_NUMBER: _ClassVar[int]
    K_FIELD_NUMBER: _ClassVar[int]
    TARGET_FAMILY_FIELD_NUMBER: _ClassVar[int]
    TARGET_K_FIELD_NUMBER: _ClassVar[int]
    STATS_FIELD_NUMBER: _ClassVar[int]
    DECISION_FIELD_NUMBER: _ClassVar[int]
    FALLBACK_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    robot: str
    mode: str
    family: str
    k: int
    target_family: str
    target_k: int
    stats: SolverStats
    decision: _containers.RepeatedCompositeFieldContainer[NamedArray]
    fallback: bool
    scenario: int
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., robot: _Optional[str] = ..., mode: _Optional[str] = ..., family: _Optional[str] = ..., k: _Optional[int] = ..., target_family: _Optional[str] = ..., target_k: _Optional[int] = ..., stats: _Optional[_Union[SolverStats, _Mapping]] = ..., decision: _Optional[_Iterable[_Union[NamedArray, _Mapping]]] = ..., fallback: _Optional[bool] = ..., scenario: _Optional[int] = ...) -> None: ...

class Certificate(_message.Message):
    __slots__ = ("kind", "data", "tolerance")
    KIND_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    kind: str
    data: _containers.RepeatedCompositeFieldContainer[NamedArray]
    tolerance: float
    def __init__(self, kind: _Optional[str] = ..., data: _Optional[_Iterable[_Union[NamedArray, _Mapping]]] = ..., tolerance: _Optional[float] = ...) -> None: ...

class Set(_message.Message):
    __slots__ = ("schema_version", "family", "index", "scenario", "certificates", "ellipsoid", "polytope", "polynomial")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    FAMILY_FIELD_NUMBER: _ClassVar[int]
    INDEX_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    CERTIFICATES_FIELD_NUMBER: _ClassVar[int]
    ELLIPSOID_FIELD_NUMBER: _ClassVar[int]
    POLYTOPE_FIELD_NUMBER: _ClassVar[int]
    POLYNOMIAL_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    family: str
    index: int
    scenario: int
    certificates: _containers.RepeatedCompositeFieldContainer[Certificate]
    ellipsoid: Ellipsoid
    polytope: Polytope
    polynomial: PolynomialSublevelSet
    def __init__(self, schema_version: _Optional[int] = ..., family: _Optional[str] = ..., index: _Optional[int] = ..., scenario: _Optional[int] = ..., certificates: _Optional[_Iterable[_Union[Certificate, _Mapping]]] = ..., ellipsoid: _Optional[_Union[Ellipsoid, _Mapping]] = ..., polytope: _Optional[_Union[Polytope, _Mapping]] = ..., polynomial: _Optional[_Union[PolynomialSublevelSet, _Mapping]] = ...) -> None: ...

class Ellipsoid(_message.Message):
    __slots__ = ("center", "P", "u_eq", "local_gain", "K", "W", "halfspaces", "halfspace_labels")
    CENTER_FIELD_NUMBER: _ClassVar[int]
    P_FIELD_NUMBER: _ClassVar[int]
    U_EQ_FIELD_NUMBER: _ClassVar[int]
    LOCAL_GAIN_FIELD_NUMBER: _ClassVar[int]
    K_FIELD_NUMBER: _ClassVar[int]
    W_FIELD_NUMBER: _ClassVar[int]
    HALFSPACES_FIELD_NUMBER: _ClassVar[int]
    HALFSPACE_LABELS_FIELD_NUMBER: _ClassVar[int]
    center: _containers.RepeatedScalarFieldContainer[float]
    P: Matrix
    u_eq: _containers.RepeatedScalarFieldContainer[float]
    local_gain: bool
    K: Matrix
    W: Matrix
    halfspaces: Matrix
    halfspace_labels: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, center: _Optional[_Iterable[float]] = ..., P: _Optional[_Union[Matrix, _Mapping]] = ..., u_eq: _Optional[_Iterable[float]] = ..., local_gain: _Optional[bool] = ..., K: _Optional[_Union[Matrix, _Mapping]] = ..., W: _Optional[_Union[Matrix, _Mapping]] = ..., halfspaces: _Optional[_Union[Matrix, _Mapping]] = ..., halfspace_labels: _Optional[_Iterable[str]] = ...) -> None: ...

class Polytope(_message.Message):
    __slots__ = ("H", "g", "labels")
    H_FIELD_NUMBER: _ClassVar[int]
    G_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    H: Matrix
    g: _containers.RepeatedScalarFieldContainer[float]
    labels: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, H: _Optional[_Union[Matrix, _Mapping]] = ..., g: _Optional[_Iterable[float]] = ..., labels: _Optional[_Iterable[str]] = ...) -> None: ...

class SosCertificate(_message.Message):
    __slots__ = ("name", "basis", "gram")
    NAME_FIELD_NUMBER: _ClassVar[int]
    BASIS_FIELD_NUMBER: _ClassVar[int]
    GRAM_FIELD_NUMBER: _ClassVar[int]
    name: str
    basis: IntMatrix
    gram: Matrix
    def __init__(self, name: _Optional[str] = ..., basis: _Optional[_Union[IntMatrix, _Mapping]] = ..., gram: _Optional[_Union[Matrix, _Mapping]] = ...) -> None: ...

class PolynomialSublevelSet(_message.Message):
    __slots__ = ("variables", "exponents", "coefficients", "level", "sos")
    VARIABLES_FIELD_NUMBER: _ClassVar[int]
    EXPONENTS_FIELD_NUMBER: _ClassVar[int]
    COEFFICIENTS_FIELD_NUMBER: _ClassVar[int]
    LEVEL_FIELD_NUMBER: _ClassVar[int]
    SOS_FIELD_NUMBER: _ClassVar[int]
    variables: _containers.RepeatedScalarFieldContainer[str]
    exponents: IntMatrix
    coefficients: _containers.RepeatedScalarFieldContainer[float]
    level: float
    sos: _containers.RepeatedCompositeFieldContainer[SosCertificate]
    def __init__(self, variables: _Optional[_Iterable[str]] = ..., exponents: _Optional[_Union[IntMatrix, _Mapping]] = ..., coefficients: _Optional[_Iterable[float]] = ..., level: _Optional[float] = ..., sos: _Optional[_Iterable[_Union[SosCertificate, _Mapping]]] = ...) -> None: ...

class Event(_message.Message):
    __slots__ = ("schema_version", "t_ns", "level", "kind", "text", "data")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    LEVEL_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    level: str
    kind: str
    text: str
    data: _containers.RepeatedCompositeFieldContainer[NamedArray]
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., level: _Optional[str] = ..., kind: _Optional[str] = ..., text: _Optional[str] = ..., data: _Optional[_Iterable[_Union[NamedArray, _Mapping]]] = ...) -> None: ...

class Prediction(_message.Message):
    __slots__ = ("schema_version", "t_ns", "robot", "states", "inputs")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    STATES_FIELD_NUMBER: _ClassVar[int]
    INPUTS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    robot: str
    states: Matrix
    inputs: Matrix
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., robot: _Optional[str] = ..., states: _Optional[_Union[Matrix, _Mapping]] = ..., inputs: _Optional[_Union[Matrix, _Mapping]] = ...) -> None: ...

class Features(_message.Message):
    __slots__ = ("schema_version", "t_ns", "robot", "current", "desired", "depth", "camera", "predicted")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    T_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    CURRENT_FIELD_NUMBER: _ClassVar[int]
    DESIRED_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    PREDICTED_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    t_ns: int
    robot: str
    current: _containers.RepeatedScalarFieldContainer[float]
    desired: _containers.RepeatedScalarFieldContainer[float]
    depth: _containers.RepeatedScalarFieldContainer[float]
    camera: _containers.RepeatedScalarFieldContainer[float]
    predicted: Matrix
    def __init__(self, schema_version: _Optional[int] = ..., t_ns: _Optional[int] = ..., robot: _Optional[str] = ..., current: _Optional[_Iterable[float]] = ..., desired: _Optional[_Iterable[float]] = ..., depth: _Optional[_Iterable[float]] = ..., camera: _Optional[_Iterable[float]] = ..., predicted: _Optional[_Union[Matrix, _Mapping]] = ...) -> None: ...

class DefoortParams(_message.Message):
    __slots__ = ("version", "scheme", "robots", "goals", "edges", "v_max", "w_max", "eps_v", "eps_w", "perturb_v", "perturb_w", "d_safe", "d_com", "rho", "delta", "horizon_s", "update_s", "n_samples", "knots", "solver_margin", "goal_tol", "settle_s")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    SCHEME_FIELD_NUMBER: _ClassVar[int]
    ROBOTS_FIELD_NUMBER: _ClassVar[int]
    GOALS_FIELD_NUMBER: _ClassVar[int]
    EDGES_FIELD_NUMBER: _ClassVar[int]
    V_MAX_FIELD_NUMBER: _ClassVar[int]
    W_MAX_FIELD_NUMBER: _ClassVar[int]
    EPS_V_FIELD_NUMBER: _ClassVar[int]
    EPS_W_FIELD_NUMBER: _ClassVar[int]
    PERTURB_V_FIELD_NUMBER: _ClassVar[int]
    PERTURB_W_FIELD_NUMBER: _ClassVar[int]
    D_SAFE_FIELD_NUMBER: _ClassVar[int]
    D_COM_FIELD_NUMBER: _ClassVar[int]
    RHO_FIELD_NUMBER: _ClassVar[int]
    DELTA_FIELD_NUMBER: _ClassVar[int]
    HORIZON_S_FIELD_NUMBER: _ClassVar[int]
    UPDATE_S_FIELD_NUMBER: _ClassVar[int]
    N_SAMPLES_FIELD_NUMBER: _ClassVar[int]
    KNOTS_FIELD_NUMBER: _ClassVar[int]
    SOLVER_MARGIN_FIELD_NUMBER: _ClassVar[int]
    GOAL_TOL_FIELD_NUMBER: _ClassVar[int]
    SETTLE_S_FIELD_NUMBER: _ClassVar[int]
    version: int
    scheme: str
    robots: _containers.RepeatedScalarFieldContainer[str]
    goals: Matrix
    edges: IntMatrix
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
    knots: _containers.RepeatedScalarFieldContainer[float]
    solver_margin: float
    goal_tol: float
    settle_s: float
    def __init__(self, version: _Optional[int] = ..., scheme: _Optional[str] = ..., robots: _Optional[_Iterable[str]] = ..., goals: _Optional[_Union[Matrix, _Mapping]] = ..., edges: _Optional[_Union[IntMatrix, _Mapping]] = ..., v_max: _Optional[float] = ..., w_max: _Optional[float] = ..., eps_v: _Optional[float] = ..., eps_w: _Optional[float] = ..., perturb_v: _Optional[float] = ..., perturb_w: _Optional[float] = ..., d_safe: _Optional[float] = ..., d_com: _Optional[float] = ..., rho: _Optional[float] = ..., delta: _Optional[float] = ..., horizon_s: _Optional[float] = ..., update_s: _Optional[float] = ..., n_samples: _Optional[int] = ..., knots: _Optional[_Iterable[float]] = ..., solver_margin: _Optional[float] = ..., goal_tol: _Optional[float] = ..., settle_s: _Optional[float] = ...) -> None: ...

class Li2005Geometry(_message.Message):
    __slots__ = ("d_m", "r_f", "l_r", "d_r", "r_r", "box_lower", "box_upper", "mount", "dh", "link_radius")
    D_M_FIELD_NUMBER: _ClassVar[int]
    R_F_FIELD_NUMBER: _ClassVar[int]
    L_R_FIELD_NUMBER: _ClassVar[int]
    D_R_FIELD_NUMBER: _ClassVar[int]
    R_R_FIELD_NUMBER: _ClassVar[int]
    BOX_LOWER_FIELD_NUMBER: _ClassVar[int]
    BOX_UPPER_FIELD_NUMBER: _ClassVar[int]
    MOUNT_FIELD_NUMBER: _ClassVar[int]
    DH_FIELD_NUMBER: _ClassVar[int]
    LINK_RADIUS_FIELD_NUMBER: _ClassVar[int]
    d_m: float
    r_f: float
    l_r: float
    d_r: float
    r_r: float
    box_lower: _containers.RepeatedScalarFieldContainer[float]
    box_upper: _containers.RepeatedScalarFieldContainer[float]
    mount: _containers.RepeatedScalarFieldContainer[float]
    dh: Matrix
    link_radius: float
    def __init__(self, d_m: _Optional[float] = ..., r_f: _Optional[float] = ..., l_r: _Optional[float] = ..., d_r: _Optional[float] = ..., r_r: _Optional[float] = ..., box_lower: _Optional[_Iterable[float]] = ..., box_upper: _Optional[_Iterable[float]] = ..., mount: _Optional[_Iterable[float]] = ..., dh: _Optional[_Union[Matrix, _Mapping]] = ..., link_radius: _Optional[float] = ...) -> None: ...

class Li2005Ball(_message.Message):
    __slots__ = ("name", "center", "radius")
    NAME_FIELD_NUMBER: _ClassVar[int]
    CENTER_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    name: str
    center: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    def __init__(self, name: _Optional[str] = ..., center: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ...) -> None: ...

class Li2005ControllerParams(_message.Message):
    __slots__ = ("K_P", "K_I", "K", "gamma_mu", "gamma_sigma", "gamma_w", "Lambda", "N_r", "d_c", "k_phi", "boundary_layer", "weighting", "posture_gain", "qsd_max", "h_lower", "h_upper", "x_in_lower", "x_in_upper")
    K_P_FIELD_NUMBER: _ClassVar[int]
    K_I_FIELD_NUMBER: _ClassVar[int]
    K_FIELD_NUMBER: _ClassVar[int]
    GAMMA_MU_FIELD_NUMBER: _ClassVar[int]
    GAMMA_SIGMA_FIELD_NUMBER: _ClassVar[int]
    GAMMA_W_FIELD_NUMBER: _ClassVar[int]
    LAMBDA_FIELD_NUMBER: _ClassVar[int]
    N_R_FIELD_NUMBER: _ClassVar[int]
    D_C_FIELD_NUMBER: _ClassVar[int]
    K_PHI_FIELD_NUMBER: _ClassVar[int]
    BOUNDARY_LAYER_FIELD_NUMBER: _ClassVar[int]
    WEIGHTING_FIELD_NUMBER: _ClassVar[int]
    POSTURE_GAIN_FIELD_NUMBER: _ClassVar[int]
    QSD_MAX_FIELD_NUMBER: _ClassVar[int]
    H_LOWER_FIELD_NUMBER: _ClassVar[int]
    H_UPPER_FIELD_NUMBER: _ClassVar[int]
    X_IN_LOWER_FIELD_NUMBER: _ClassVar[int]
    X_IN_UPPER_FIELD_NUMBER: _ClassVar[int]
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
    h_lower: _containers.RepeatedScalarFieldContainer[float]
    h_upper: _containers.RepeatedScalarFieldContainer[float]
    x_in_lower: _containers.RepeatedScalarFieldContainer[float]
    x_in_upper: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, K_P: _Optional[float] = ..., K_I: _Optional[float] = ..., K: _Optional[float] = ..., gamma_mu: _Optional[float] = ..., gamma_sigma: _Optional[float] = ..., gamma_w: _Optional[float] = ..., Lambda: _Optional[float] = ..., N_r: _Optional[int] = ..., d_c: _Optional[float] = ..., k_phi: _Optional[float] = ..., boundary_layer: _Optional[float] = ..., weighting: _Optional[str] = ..., posture_gain: _Optional[float] = ..., qsd_max: _Optional[float] = ..., h_lower: _Optional[_Iterable[float]] = ..., h_upper: _Optional[_Iterable[float]] = ..., x_in_lower: _Optional[_Iterable[float]] = ..., x_in_upper: _Optional[_Iterable[float]] = ...) -> None: ...

class Li2005CheckParams(_message.Message):
    __slots__ = ("track_tol", "settle_s", "sigma_min", "constraint_tol")
    TRACK_TOL_FIELD_NUMBER: _ClassVar[int]
    SETTLE_S_FIELD_NUMBER: _ClassVar[int]
    SIGMA_MIN_FIELD_NUMBER: _ClassVar[int]
    CONSTRAINT_TOL_FIELD_NUMBER: _ClassVar[int]
    track_tol: float
    settle_s: float
    sigma_min: float
    constraint_tol: float
    def __init__(self, track_tol: _Optional[float] = ..., settle_s: _Optional[float] = ..., sigma_min: _Optional[float] = ..., constraint_tol: _Optional[float] = ...) -> None: ...

class Li2005Params(_message.Message):
    __slots__ = ("version", "geometry", "obstacles", "controller", "check", "candidate_labels", "tau_max")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    GEOMETRY_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    CONTROLLER_FIELD_NUMBER: _ClassVar[int]
    CHECK_FIELD_NUMBER: _ClassVar[int]
    CANDIDATE_LABELS_FIELD_NUMBER: _ClassVar[int]
    TAU_MAX_FIELD_NUMBER: _ClassVar[int]
    version: int
    geometry: Li2005Geometry
    obstacles: _containers.RepeatedCompositeFieldContainer[Li2005Ball]
    controller: Li2005ControllerParams
    check: Li2005CheckParams
    candidate_labels: _containers.RepeatedScalarFieldContainer[str]
    tau_max: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, version: _Optional[int] = ..., geometry: _Optional[_Union[Li2005Geometry, _Mapping]] = ..., obstacles: _Optional[_Iterable[_Union[Li2005Ball, _Mapping]]] = ..., controller: _Optional[_Union[Li2005ControllerParams, _Mapping]] = ..., check: _Optional[_Union[Li2005CheckParams, _Mapping]] = ..., candidate_labels: _Optional[_Iterable[str]] = ..., tau_max: _Optional[_Iterable[float]] = ...) -> None: ...
