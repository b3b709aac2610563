"""Conversion between the typed messages and their protobuf form, and topic naming.

Encoding is the only place that knows both sides; sinks and readers call
`encode` / `decode` and never touch field names themselves.
"""

from __future__ import annotations

import numpy as np

from oatrace.core import FloatArray, Mode, SolverStats, SolveStatus
from oatrace.trace import _messages as m
from oatrace.trace._pb import oatrace_pb2 as pb

SCHEMA_MAJOR = 1
"""Major version of the recording schema; readers refuse other majors."""


def _mat(a: FloatArray | None) -> pb.Matrix | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=np.float64)
    ndim = 1 if a.ndim <= 1 else 2
    a = np.atleast_2d(a)
    return pb.Matrix(rows=a.shape[0], cols=a.shape[1], data=a.ravel().tolist(), ndim=ndim)


def _unmat(x: pb.Matrix) -> FloatArray | None:
    if x.rows == 0 and x.cols == 0:
        return None
    a = np.asarray(x.data, dtype=np.float64)
    return a if x.ndim == 1 else a.reshape(x.rows, x.cols)


def _named(d: dict[str, FloatArray]) -> list[pb.NamedArray]:
    return [pb.NamedArray(name=k, value=_mat(v)) for k, v in d.items()]


def _unnamed(xs) -> dict[str, FloatArray]:  # noqa: ANN001 - repeated field
    out: dict[str, FloatArray] = {}
    for x in xs:
        a = _unmat(x.value)
        out[x.name] = np.zeros((0, 0)) if a is None else a
    return out


def _vec(x) -> FloatArray:  # noqa: ANN001
    return np.asarray(x, dtype=np.float64)


def _stats(s: SolverStats) -> pb.SolverStats:
    return pb.SolverStats(
        solver=s.solver,
        status=s.status.value,
        iterations=s.iterations,
        solve_time_s=s.solve_time_s,
        objective=s.objective,
        primal_residual=s.primal_residual,
        dual_residual=s.dual_residual,
    )


def _unstats(s: pb.SolverStats) -> SolverStats:
    return SolverStats(
        solver=s.solver,
        status=SolveStatus(s.status) if s.status else SolveStatus.ERROR,
        iterations=s.iterations,
        solve_time_s=s.solve_time_s,
        objective=s.objective,
        primal_residual=s.primal_residual,
        dual_residual=s.dual_residual,
    )


def _opt(msg, field: str, value) -> None:  # noqa: ANN001
    if value is not None:
        getattr(msg, field).CopyFrom(value)


def encode(msg: m.Message) -> pb.Message:  # type: ignore[name-defined]
    """Typed message -> protobuf message (with schema_version set)."""
    v = SCHEMA_MAJOR
    if isinstance(msg, m.State):
        return pb.State(schema_version=v, t_ns=msg.t_ns, robot=msg.robot, z=msg.z.tolist())
    if isinstance(msg, m.Input):
        return pb.Input(
            schema_version=v,
            t_ns=msg.t_ns,
            robot=msg.robot,
            u=msg.u.tolist(),
            lower=msg.lower.tolist(),
            upper=msg.upper.tolist(),
        )
    if isinstance(msg, m.ControllerStep):
        return pb.ControllerStep(
            schema_version=v,
            t_ns=msg.t_ns,
            robot=msg.robot,
            mode=msg.mode.value,
            family=msg.family,
            k=msg.k,
            target_family=msg.target_family,
            target_k=msg.target_k,
            stats=_stats(msg.stats),
            decision=_named(msg.decision),
            fallback=msg.fallback,
            scenario=msg.scenario,
        )
    if isinstance(msg, m.ScenarioChange):
        return pb.ScenarioChange(
            schema_version=v, t_ns=msg.t_ns, scenario=msg.scenario, previous=msg.previous
        )
    if isinstance(msg, m.Event):
        return pb.Event(
            schema_version=v,
            t_ns=msg.t_ns,
            level=msg.level,
            kind=msg.kind,
            text=msg.text,
            data=_named(msg.data),
        )
    if isinstance(msg, m.Prediction):
        out = pb.Prediction(schema_version=v, t_ns=msg.t_ns, robot=msg.robot)
        _opt(out, "states", _mat(msg.states))
        _opt(out, "inputs", _mat(msg.inputs))
        return out
    if isinstance(msg, m.EllipsoidSet):
        out = pb.EllipsoidSet(
            schema_version=v,
            family=msg.family,
            index=msg.index,
            scenario=msg.scenario,
            center=msg.center.tolist(),
            u_eq=msg.u_eq.tolist(),
            local_gain=msg.local_gain,
            certificates=[
                pb.Certificate(kind=c.kind, data=_named(c.data), tolerance=c.tolerance)
                for c in msg.certificates
            ],
            halfspace_labels=list(msg.halfspace_labels),
        )
        _opt(out, "P", _mat(msg.P))
        _opt(out, "K", _mat(msg.K))
        _opt(out, "W", _mat(msg.W))
        _opt(out, "halfspaces", _mat(msg.halfspaces))
        return out
    if isinstance(msg, m.World):
        return pb.World(
            schema_version=v,
            lower=msg.lower.tolist(),
            upper=msg.upper.tolist(),
            obstacles=[
                pb.Obstacle(scenario=o.scenario, name=o.name, H=_mat(o.H), g=o.g.tolist())
                for o in msg.obstacles
            ],
            scenarios=list(msg.scenarios),
            robot_radius=msg.robot_radius,
            start=msg.start.tolist(),
            goal=msg.goal.tolist(),
            discs=[
                pb.Disc(
                    scenario=d.scenario,
                    name=d.name,
                    center=np.asarray(d.center, float).tolist(),
                    radius=d.radius,
                    safety_radius=d.safety_radius,
                )
                for d in msg.discs
            ],
        )
    if isinstance(msg, m.Features):
        out = pb.Features(
            schema_version=v,
            t_ns=msg.t_ns,
            robot=msg.robot,
            current=msg.current.tolist(),
            desired=msg.desired.tolist(),
            depth=msg.depth.tolist(),
            camera=msg.camera.tolist(),
        )
        _opt(out, "predicted", _mat(msg.predicted))
        return out
    if isinstance(msg, m.ModelInfo):
        out = pb.ModelInfo(
            schema_version=v,
            robot=msg.robot,
            name=msg.name,
            state_names=list(msg.state_names),
            input_names=list(msg.input_names),
            dt=msg.dt,
            u_lower=msg.u_lower.tolist(),
            u_upper=msg.u_upper.tolist(),
            state_g=msg.state_g.tolist(),
            position_index=list(msg.position_index),
            w_bound=msg.w_bound,
            extra=_named(msg.extra),
        )
        _opt(out, "state_H", _mat(msg.state_H))
        _opt(out, "A", _mat(msg.A))
        _opt(out, "B", _mat(msg.B))
        _opt(out, "G_w", _mat(msg.G_w))
        return out
    raise TypeError(f"not an oatrace message: {type(msg).__name__}")


def decode(schema: str, data: bytes) -> m.Message:
    """protobuf bytes of schema ``oatrace.<Name>`` -> typed message.

    Raises ValueError on an unknown schema or an unsupported major version.
    """
    cls = _PB_BY_SCHEMA.get(schema)
    if cls is None:
        raise ValueError(f"unknown schema {schema!r}")
    x = cls.FromString(data)
    if x.schema_version != SCHEMA_MAJOR:
        raise ValueError(
            f"{schema} has schema major version {x.schema_version}; this oatrace reads "
            f"version {SCHEMA_MAJOR}"
        )
    if cls is pb.State:
        return m.State(t_ns=x.t_ns, robot=x.robot, z=_vec(x.z))
    if cls is pb.Input:
        return m.Input(
            t_ns=x.t_ns, robot=x.robot, u=_vec(x.u), lower=_vec(x.lower), upper=_vec(x.upper)
        )
    if cls is pb.ControllerStep:
        return m.ControllerStep(
            t_ns=x.t_ns,
            robot=x.robot,
            mode=Mode(x.mode),
            family=x.family,
            k=x.k,
            target_family=x.target_family,
            target_k=x.target_k,
            stats=_unstats(x.stats),
            decision=_unnamed(x.decision),
            fallback=x.fallback,
            scenario=x.scenario,
        )
    if cls is pb.ScenarioChange:
        return m.ScenarioChange(t_ns=x.t_ns, scenario=x.scenario, previous=x.previous)
    if cls is pb.Event:
        return m.Event(
            t_ns=x.t_ns, level=x.level, kind=x.kind, text=x.text, data=_unnamed(x.data)
        )
    if cls is pb.Prediction:
        return m.Prediction(
            t_ns=x.t_ns, robot=x.robot, states=_unmat(x.states), inputs=_unmat(x.inputs)
        )
    if cls is pb.EllipsoidSet:
        return m.EllipsoidSet(
            family=x.family,
            index=x.index,
            scenario=x.scenario,
            center=_vec(x.center),
            P=_unmat(x.P),
            u_eq=_vec(x.u_eq),
            local_gain=x.local_gain,
            K=_unmat(x.K),
            W=_unmat(x.W),
            certificates=tuple(
                m.CertificateData(kind=c.kind, data=_unnamed(c.data), tolerance=c.tolerance)
                for c in x.certificates
            ),
            halfspaces=_unmat(x.halfspaces),
            halfspace_labels=tuple(x.halfspace_labels),
        )
    if cls is pb.World:
        return m.World(
            lower=_vec(x.lower),
            upper=_vec(x.upper),
            obstacles=tuple(
                m.Obstacle(scenario=o.scenario, name=o.name, H=_unmat(o.H), g=_vec(o.g))
                for o in x.obstacles
            ),
            scenarios=tuple(x.scenarios),
            robot_radius=x.robot_radius,
            start=_vec(x.start),
            goal=_vec(x.goal),
            discs=tuple(
                m.Disc(
                    scenario=d.scenario,
                    name=d.name,
                    center=_vec(d.center),
                    radius=d.radius,
                    safety_radius=d.safety_radius,
                )
                for d in x.discs
            ),
        )
    if cls is pb.Features:
        pred = _unmat(x.predicted)
        return m.Features(
            t_ns=x.t_ns,
            robot=x.robot,
            current=_vec(x.current),
            desired=_vec(x.desired),
            depth=_vec(x.depth),
            camera=_vec(x.camera),
            predicted=np.zeros((0, len(x.current))) if pred is None else pred,
        )
    if cls is pb.ModelInfo:
        return m.ModelInfo(
            robot=x.robot,
            name=x.name,
            state_names=tuple(x.state_names),
            input_names=tuple(x.input_names),
            dt=x.dt,
            u_lower=_vec(x.u_lower),
            u_upper=_vec(x.u_upper),
            state_H=_unmat(x.state_H),
            state_g=_vec(x.state_g),
            position_index=tuple(x.position_index),
            A=_unmat(x.A),
            B=_unmat(x.B),
            G_w=_unmat(x.G_w),
            w_bound=x.w_bound,
            extra=_unnamed(x.extra),
        )
    raise AssertionError(schema)  # pragma: no cover - _PB_BY_SCHEMA is exhaustive


_PB_BY_TYPE: dict[type, type] = {
    m.ModelInfo: pb.ModelInfo,
    m.World: pb.World,
    m.ScenarioChange: pb.ScenarioChange,
    m.State: pb.State,
    m.Input: pb.Input,
    m.ControllerStep: pb.ControllerStep,
    m.EllipsoidSet: pb.EllipsoidSet,
    m.Event: pb.Event,
    m.Prediction: pb.Prediction,
    m.Features: pb.Features,
}
_PB_BY_SCHEMA: dict[str, type] = {c.DESCRIPTOR.full_name: c for c in _PB_BY_TYPE.values()}


def schema_name(msg: m.Message) -> str:
    """Full protobuf name of a typed message, e.g. ``oatrace.State``."""
    return _PB_BY_TYPE[type(msg)].DESCRIPTOR.full_name


def file_descriptor_set() -> bytes:
    """Serialized FileDescriptorSet of oatrace.proto (MCAP schema data for every channel)."""
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet()
    pb.DESCRIPTOR.CopyToProto(fds.file.add())
    return fds.SerializeToString()


def topic(msg: m.Message) -> str:
    """Topic of a typed message (SPEC §3)."""
    if isinstance(msg, m.State):
        return f"/robot/{msg.robot}/state"
    if isinstance(msg, m.Input):
        return f"/robot/{msg.robot}/input"
    if isinstance(msg, m.ControllerStep):
        return f"/controller/{msg.robot}/step"
    if isinstance(msg, m.Prediction):
        return f"/controller/{msg.robot}/prediction"
    if isinstance(msg, m.Features):
        return f"/robot/{msg.robot}/features"
    if isinstance(msg, m.EllipsoidSet):
        return f"/sets/{msg.family}"
    if isinstance(msg, m.World):
        return "/world/obstacles"
    if isinstance(msg, m.ScenarioChange):
        return "/world/scenario"
    if isinstance(msg, m.ModelInfo):
        return f"/robot/{msg.robot}/model"
    if isinstance(msg, m.Event):
        return "/events"
    raise TypeError(f"not an oatrace message: {type(msg).__name__}")


def log_time_ns(msg: m.Message) -> int:
    """Simulated log time of a message; static messages are logged at t = 0."""
    return int(getattr(msg, "t_ns", 0))
