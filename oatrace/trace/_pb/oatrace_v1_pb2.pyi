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
    __slots__ = ("schema_version", "robot", "name", "state_names", "input_names", "dt", "u_lower", "u_upper", "state_H", "state_g", "position_index", "A", "B", "G_w", "w_bound", "extra")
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
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    G_W_FIELD_NUMBER: _ClassVar[int]
    W_BOUND_FIELD_NUMBER: _ClassVar[int]
    EXTRA_FIELD_NUMBER: _ClassVar[int]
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
    A: Matrix
    B: Matrix
    G_w: Matrix
    w_bound: float
    extra: _containers.RepeatedCompositeFieldContainer[NamedArray]
    def __init__(self, schema_version: _Optional[int] = ..., robot: _Optional[str] = ..., name: _Optional[str] = ..., state_names: _Optional[_Iterable[str]] = ..., input_names: _Optional[_Iterable[str]] = ..., dt: _Optional[float] = ..., u_lower: _Optional[_Iterable[float]] = ..., u_upper: _Optional[_Iterable[float]] = ..., state_H: _Optional[_Union[Matrix, _Mapping]] = ..., state_g: _Optional[_Iterable[float]] = ..., position_index: _Optional[_Iterable[int]] = ..., A: _Optional[_Union[Matrix, _Mapping]] = ..., B: _Optional[_Union[Matrix, _Mapping]] = ..., G_w: _Optional[_Union[Matrix, _Mapping]] = ..., w_bound: _Optional[float] = ..., extra: _Optional[_Iterable[_Union[NamedArray, _Mapping]]] = ...) -> None: ...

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

class EllipsoidSet(_message.Message):
    __slots__ = ("schema_version", "family", "index", "scenario", "center", "P", "u_eq", "local_gain", "K", "W", "certificates", "halfspaces", "halfspace_labels")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    FAMILY_FIELD_NUMBER: _ClassVar[int]
    INDEX_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    CENTER_FIELD_NUMBER: _ClassVar[int]
    P_FIELD_NUMBER: _ClassVar[int]
    U_EQ_FIELD_NUMBER: _ClassVar[int]
    LOCAL_GAIN_FIELD_NUMBER: _ClassVar[int]
    K_FIELD_NUMBER: _ClassVar[int]
    W_FIELD_NUMBER: _ClassVar[int]
    CERTIFICATES_FIELD_NUMBER: _ClassVar[int]
    HALFSPACES_FIELD_NUMBER: _ClassVar[int]
    HALFSPACE_LABELS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    family: str
    index: int
    scenario: int
    center: _containers.RepeatedScalarFieldContainer[float]
    P: Matrix
    u_eq: _containers.RepeatedScalarFieldContainer[float]
    local_gain: bool
    K: Matrix
    W: Matrix
    certificates: _containers.RepeatedCompositeFieldContainer[Certificate]
    halfspaces: Matrix
    halfspace_labels: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, schema_version: _Optional[int] = ..., family: _Optional[str] = ..., index: _Optional[int] = ..., scenario: _Optional[int] = ..., center: _Optional[_Iterable[float]] = ..., P: _Optional[_Union[Matrix, _Mapping]] = ..., u_eq: _Optional[_Iterable[float]] = ..., local_gain: _Optional[bool] = ..., K: _Optional[_Union[Matrix, _Mapping]] = ..., W: _Optional[_Union[Matrix, _Mapping]] = ..., certificates: _Optional[_Iterable[_Union[Certificate, _Mapping]]] = ..., halfspaces: _Optional[_Union[Matrix, _Mapping]] = ..., halfspace_labels: _Optional[_Iterable[str]] = ...) -> None: ...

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
