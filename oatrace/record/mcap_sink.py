"""The MCAP sink: every typed message to one chunked, zstd-compressed, CRC-checked file.

Layout of a recording (SPEC §3):

- metadata record ``oatrace`` (versions, experiment, config hash, seed, ...) and the
  attachment ``config.toml`` right after the header, so even a file cut early has them;
- one schema per oatrace message type (encoding ``protobuf``, data the
  FileDescriptorSet of ``oatrace.proto``) and one channel per `topic`;
- log time = publish time = simulated ``t_ns`` (never the wall clock), a sequence
  number per channel;
- with ``foxglove=True`` also Foxglove well-known topics, so the file opens in Foxglove's
  3D panel (`_FoxgloveScene`): ``/scene/world`` (environment, start, goal, landmarks,
  camera goal pose), ``/scene/obstacles`` (the obstacles of the scenario in force, with
  the safety circles of discs, updated at each scenario change), ``/scene/sets/<family>``
  (one topic per family, toggled in the panel's topic list), per robot
  ``/scene/robot/<id>/active_set``, ``.../trail``, ``.../prediction``, and
  ``/robot/<id>/pose`` (heading from the model's heading state) and ``/log``. Colours
  are those of the rerun view and the report (`oatrace.trace.palette`). Recordings made
  before this layout carry ``/scene/world`` (environment and polytopes) and one
  ``/scene/sets`` topic instead.

The file is written in place (no ``.part`` + rename): a run that crashes leaves a
file whose complete chunks (64 KiB by default) the reader recovers.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np
from google.protobuf import descriptor_pb2
from mcap.writer import CompressionType, Writer

import oatrace
from oatrace.core import FloatArray
from oatrace.record._layout import (
    CHANNEL_METADATA,
    CONFIG_ATTACHMENT,
    ENCODING,
    RUN_METADATA,
    channel_metadata_name,
)
from oatrace.record._provenance import provenance
from oatrace.sets.geometry import ELLIPSE_POINTS, ellipse_2d, polygon_2d
from oatrace.trace import (
    SCHEMA_MAJOR,
    ControllerStep,
    EllipsoidSet,
    Event,
    Message,
    ModelInfo,
    PbClass,
    Prediction,
    RecorderBase,
    RunMeta,
    ScenarioChange,
    State,
    VpcParams,
    World,
    encode,
    file_descriptor_set,
    schema_name,
    topic,
)
from oatrace.trace import palette as pal

__all__ = ["CHANNEL_METADATA", "McapRecorder", "foxglove_descriptor_set", "run_metadata"]



def foxglove_descriptor_set(message_cls: PbClass) -> bytes:
    """Serialized FileDescriptorSet of a generated protobuf class and all its imports.

    Files are listed dependencies first, as MCAP protobuf readers expect.
    """
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: Any) -> None:  # a google.protobuf FileDescriptor
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_cls.DESCRIPTOR.file)
    return fds.SerializeToString()


def run_metadata(meta: RunMeta) -> dict[str, str]:
    """The string map stored as MCAP metadata ``oatrace``.

    Reproducibility keys (experiment, config_hash, seed, schema_major) plus provenance
    (`oatrace.record._provenance`: versions of everything that produced data, BLAS and
    its core type, CPU, OS, git commit and dirty flag; the wall-clock start time).
    ``meta.extra`` is added last but never overrides a key set here.
    """
    out: dict[str, str] = {
        "schema_major": str(SCHEMA_MAJOR),
        "experiment": meta.experiment,
        "config_hash": meta.config_hash,
        "seed": str(meta.seed),
        "description": meta.description,
    }
    out.update(provenance())
    # Provenance only: the wall clock never reaches a message timestamp.
    out["start_time"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    for k, v in meta.extra.items():
        out.setdefault(str(k), str(v))
    return out


class McapRecorder(RecorderBase):
    """Recorder writing an MCAP file (see the module docstring for the layout).

    ``with McapRecorder("run.mcap") as rec: rec.open(meta); rec.write(msg) ...`` — the
    file is finished (summary, footer) on ``close()``, which is idempotent and runs on
    exceptions too when used as a context manager.

    path: output file, written in place. chunk_size: uncompressed bytes per chunk [B]
    (small chunks: a crash loses at most one). foxglove: also write the Foxglove
    visual topics.
    """

    def __init__(self, path: str | os.PathLike[str], *, chunk_size: int = 64 * 1024,
                 foxglove: bool = True) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0, got {chunk_size}")
        self.path = os.fspath(path)
        self.chunk_size = int(chunk_size)
        self.foxglove = bool(foxglove)
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._closed = False
        self._fds = b""
        self._schemas: dict[str, int] = {}  # schema name -> id
        self._channels: dict[str, list[int]] = {}  # topic -> [channel id, next sequence]
        self._fox: _FoxgloveScene | None = None

    # -- lifecycle -------------------------------------------------------------------

    def open(self, meta: RunMeta) -> None:
        if self._writer is not None or self._closed:
            raise RuntimeError("McapRecorder.open() called twice")
        self._file = open(self.path, "wb")  # closed in close()
        try:
            w = Writer(
                self._file,
                chunk_size=self.chunk_size,
                compression=CompressionType.ZSTD,
                enable_crcs=True,
            )
            w.start(profile="", library=f"oatrace/{oatrace.__version__}")
            w.add_metadata(RUN_METADATA, run_metadata(meta))
            w.add_attachment(
                create_time=0,
                log_time=0,
                name=CONFIG_ATTACHMENT,
                media_type="application/toml",
                data=meta.config_toml.encode("utf-8"),
            )
        except BaseException:
            self._file.close()
            self._file = None
            raise
        self._writer = w
        self._fds = file_descriptor_set()
        if self.foxglove:
            self._fox = _FoxgloveScene(self)

    def write(self, msg: Message) -> None:
        w = self._writer
        if w is None:
            raise RuntimeError("McapRecorder.write() before open()" if not self._closed
                               else "McapRecorder.write() after close()")
        t = topic(msg)
        ch = self._channels.get(t)
        if ch is None:
            ch = self._channels[t] = [self._channel(t, schema_name(msg), self._fds), 0]
        log_time = getattr(msg, "t_ns", 0)
        w.add_message(ch[0], log_time, encode(msg).SerializeToString(), log_time, ch[1])
        ch[1] += 1
        if self._fox is not None:
            self._fox.write(msg)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        w, f = self._writer, self._file
        fox, self._fox = self._fox, None
        if f is None:
            return
        try:
            if fox is not None and w is not None:
                fox.close()
        finally:
            self._writer = self._file = None
        try:
            if w is not None:
                w.finish()
        finally:
            f.close()

    # -- helpers ---------------------------------------------------------------------

    def _channel(self, topic_name: str, schema: str, schema_data: bytes) -> int:
        assert self._writer is not None
        sid = self._schemas.get(schema)
        if sid is None:
            sid = self._schemas[schema] = self._writer.register_schema(
                name=schema, encoding=ENCODING, data=schema_data
            )
        cid = self._writer.register_channel(
            topic=topic_name, message_encoding=ENCODING, schema_id=sid
        )
        self._writer.add_metadata(
            channel_metadata_name(cid),
            {"id": str(cid), "topic": topic_name, "schema": schema, "encoding": ENCODING},
        )
        return cid

    def _write_raw(self, topic_name: str, cls: PbClass, log_time: int, data: bytes) -> None:
        """Write already-serialized bytes of the protobuf class ``cls`` on ``topic_name``."""
        assert self._writer is not None
        ch = self._channels.get(topic_name)
        if ch is None:
            name = cls.DESCRIPTOR.full_name
            fds = foxglove_descriptor_set(cls) if name not in self._schemas else b""
            ch = self._channels[topic_name] = [self._channel(topic_name, name, fds), 0]
        self._writer.add_message(ch[0], log_time, data, log_time, ch[1])
        ch[1] += 1


# -- Foxglove well-known topics -----------------------------------------------------------

HEADING_NAMES = ("theta", "theta_r", "psi", "yaw", "heading")
"""State names read as the robot's heading [rad] for its Foxglove pose (VPC: ``theta_r``);
without one, the direction of (vx, vy)."""
TRAIL_PERIOD_NS = 1_000_000_000
"""A robot's Foxglove trail is rewritten (whole) at most once per simulated second."""
TRAIL_POINTS = 500
"""Most points of one trail message: a longer path is drawn every s-th sample."""
_SET_ALPHA = (0.4, 0.08)


@dataclass
class _Robot:
    """What the Foxglove scene keeps of one robot."""

    ix: int = 0
    iy: int = 1
    heading: tuple[int, ...] | None = None  # (i,) a heading state, (ivx, ivy) a velocity
    path: list[tuple[float, float]] = field(default_factory=list)
    trail_t: int | None = None  # time of the last trail message
    trail_n: int = 0  # samples in it
    last_t: int = 0  # time of the last state
    last_set: tuple[str, int] | None = None


class _FoxgloveScene:
    """Translates typed messages into Foxglove well-known messages on the visual topics.

    Static things (world, sets) are buffered until the first timed message (or close) and
    written once at t = 0, one SceneUpdate per topic: Foxglove shows the latest message of
    a topic after a seek, so everything a topic shows at a time is in one message.
    """

    def __init__(self, rec: McapRecorder) -> None:
        # Imported here: only the Foxglove path needs these classes.
        from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
        from foxglove_schemas_protobuf.Color_pb2 import Color
        from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
        from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
        from foxglove_schemas_protobuf.Log_pb2 import Log
        from foxglove_schemas_protobuf.Point3_pb2 import Point3
        from foxglove_schemas_protobuf.Pose_pb2 import Pose
        from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
        from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
        from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
        from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
        from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
        from google.protobuf.timestamp_pb2 import Timestamp

        self.rec = rec
        self.Arrow, self.Color, self.KeyValuePair = ArrowPrimitive, Color, KeyValuePair
        self.LinePrimitive, self.Log, self.Point3, self.Pose = LinePrimitive, Log, Point3, Pose
        self.PoseInFrame, self.Quaternion, self.SceneEntity = PoseInFrame, Quaternion, SceneEntity
        self.SceneUpdate, self.Sphere, self.Text = SceneUpdate, SpherePrimitive, TextPrimitive
        self.Vector3, self.Timestamp = Vector3, Timestamp
        self.levels = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING,
                       "warn": Log.WARNING, "error": Log.ERROR, "fatal": Log.FATAL}
        self.models: dict[str, ModelInfo] = {}
        self.robots: dict[str, _Robot] = {}
        self.world: World | None = None
        self.sets: dict[str, list[EllipsoidSet]] = {}
        self.kinds: dict[str, str] = {}  # family -> kind
        self.static_done = False
        self.scenario: int | None = None

    def write(self, msg: Message) -> None:
        if isinstance(msg, ModelInfo | World | EllipsoidSet):
            if isinstance(msg, ModelInfo):
                self._model(msg)
            elif isinstance(msg, World):
                self.world = msg
            else:
                self.sets.setdefault(msg.family, []).append(msg)
            if self.static_done:  # late: its topic again, whole
                if isinstance(msg, EllipsoidSet):
                    self._family(msg.family, self.sets[msg.family])
                elif self.world is not None:
                    self._world(self.world)
            return
        if not self.static_done:
            self._static()
        match msg:
            case State():
                self._state(msg)
            case Event():
                self._event(msg)
            case ScenarioChange():
                self._obstacles(msg.t_ns, int(msg.scenario))
            case ControllerStep():
                self._step(msg)
            case Prediction():
                self._prediction(msg)

    def close(self) -> None:
        """Write what is buffered: the static scene (if no timed message came) and trails."""
        if not self.static_done:
            self._static()
        for robot, r in self.robots.items():
            if r.trail_n < len(r.path):  # the last samples since the last trail message
                self._trail(robot, r, r.last_t)

    # -- helpers -------------------------------------------------------------------

    def _stamp(self, t_ns: int) -> Any:  # google.protobuf Timestamp
        return self.Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)

    def _color(self, hex_color: str, alpha: float = 1.0) -> Any:
        r, g, b, a = pal.rgba01(hex_color, alpha)
        return self.Color(r=r, g=g, b=b, a=a)

    def _line(self, pts: FloatArray, color: str, thickness: float, *, alpha: float = 1.0,
              loop: bool = True) -> Any:
        kind = self.LinePrimitive.LINE_LOOP if loop else self.LinePrimitive.LINE_STRIP
        return self.LinePrimitive(
            type=kind,
            pose=self.Pose(orientation=self.Quaternion(w=1.0)),
            thickness=thickness,
            scale_invariant=True,
            points=[self.Point3(x=float(x), y=float(y), z=0.0) for x, y in pts],
            color=self._color(color, alpha),
        )

    def _at(self, x: float, y: float, yaw: float = 0.0) -> Any:
        return self.Pose(position=self.Vector3(x=x, y=y, z=0.0),
                         orientation=self.Quaternion(z=math.sin(0.5 * yaw),
                                                     w=math.cos(0.5 * yaw)))

    def _entity(self, eid: str, t_ns: int, meta: dict[str, str], **prims: list) -> Any:
        return self.SceneEntity(
            timestamp=self._stamp(t_ns),
            frame_id="world",
            id=eid,
            frame_locked=True,
            metadata=[self.KeyValuePair(key=k, value=v) for k, v in meta.items()],
            **prims,
        )

    def _send(self, topic_name: str, t_ns: int, entities: list) -> None:
        update = self.SceneUpdate(entities=entities)
        self.rec._write_raw(topic_name, self.SceneUpdate, t_ns, update.SerializeToString())

    # -- static scene ------------------------------------------------------------------

    def _model(self, msg: ModelInfo) -> None:
        self.models[msg.robot] = msg
        p = msg.params
        sw = getattr(p, "switching", None)
        if sw is not None:
            self.kinds.update({f.name: f.kind for f in sw.families})
        names = tuple(msg.state_names)
        pi = tuple(msg.position_index)
        r = self.robots.setdefault(msg.robot, _Robot())
        r.ix, r.iy = (int(pi[0]), int(pi[1])) if len(pi) >= 2 else (0, 1)
        r.heading = next(((names.index(n),) for n in HEADING_NAMES if n in names), None)
        if r.heading is None and "vx" in names and "vy" in names:
            r.heading = (names.index("vx"), names.index("vy"))

    def _robot(self, robot: str) -> _Robot:
        return self.robots.setdefault(robot, _Robot())

    def _plane(self) -> tuple[int, int]:
        r = next(iter(self.robots.values()), None)
        return (r.ix, r.iy) if r is not None else (0, 1)

    def _static(self) -> None:
        self.static_done = True
        w = self.world
        if w is not None:
            self._world(w)
            self._obstacles(0, int(w.scenarios[0]) if w.scenarios else 0)
        for family, sets in self.sets.items():
            self._family(family, sets)

    def _world(self, w: World) -> None:
        lo = np.asarray(w.lower, dtype=np.float64).reshape(-1)
        hi = np.asarray(w.upper, dtype=np.float64).reshape(-1)
        entities = []
        if lo.size >= 2 and hi.size >= 2:
            box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            entities.append(self._entity("environment", 0, {"kind": "environment"},
                                         lines=[self._line(box, pal.ENVIRONMENT_COLOR, 2.0)]))
        size = 0.02 * float(np.max(hi[:2] - lo[:2])) if lo.size >= 2 and hi.size >= 2 else 0.2
        for name, p, color in (("start", w.start, pal.START_COLOR),
                               ("goal", w.goal, pal.GOAL_COLOR)):
            p = np.asarray(p, dtype=np.float64).reshape(-1)
            if p.size >= 2:
                x, y = float(p[0]), float(p[1])
                entities.append(self._entity(name, 0, {"kind": name}, spheres=[self.Sphere(
                    pose=self._at(x, y), size=self.Vector3(x=size, y=size, z=size),
                    color=self._color(color))], texts=[self._label(x, y + size, name, color)]))
        for robot, m in self.models.items():
            entities += self._vpc(robot, m, size)
        self._send("/scene/world", 0, entities)

    def _label(self, x: float, y: float, text: str, color: str) -> Any:
        return self.Text(pose=self._at(x, y), billboard=True, font_size=12.0,
                         scale_invariant=True, color=self._color(color), text=text)

    def _vpc(self, robot: str, m: ModelInfo, size: float) -> list:
        """The landmark points and the camera goal pose of a visual servo (VpcParams)."""
        p = m.params
        if not isinstance(p, VpcParams):
            return []
        L = np.asarray(p.landmark, dtype=np.float64).reshape(-1, 3)
        g = np.asarray(p.goal_camera, dtype=np.float64).ravel()
        s = self.Vector3(x=0.6 * size, y=0.6 * size, z=0.6 * size)
        return [
            self._entity(f"landmark/{robot}", 0, {"kind": "landmark", "robot": robot},
                         spheres=[self.Sphere(pose=self._at(float(x), float(y)), size=s,
                                              color=self._color(pal.LANDMARK_COLOR))
                                  for x, y, _ in L]),
            self._entity(f"goal_camera/{robot}", 0, {"kind": "goal_camera", "robot": robot},
                         arrows=[self.Arrow(pose=self._at(float(g[0]), float(g[1]),
                                                          float(g[2])),
                                            shaft_length=0.4, shaft_diameter=0.04,
                                            head_length=0.15, head_diameter=0.12,
                                            color=self._color(pal.GOAL_COLOR))]),
        ]

    def _obstacles(self, t_ns: int, scenario: int) -> None:
        """The obstacles of ``scenario`` (in force from ``t_ns``), replacing the previous."""
        w = self.world
        if w is None:
            return
        self.scenario = scenario
        order = list(w.scenarios)
        color = pal.SCENARIO_COLORS[(order.index(scenario) if scenario in order else 0)
                                    % len(pal.SCENARIO_COLORS)]
        lines, texts, names = [], [], []
        for o in w.obstacles:
            if int(o.scenario) != scenario:
                continue
            pts = polygon_2d(o.H, o.g, w.lower, w.upper)
            if pts is None:
                continue
            lines.append(self._line(pts, color, 2.0))
            cx, cy = (float(v) for v in pts.mean(axis=0))
            texts.append(self._label(cx, cy, o.name, color))
            names.append(o.name)
        t = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_POINTS, endpoint=False)
        ring = np.column_stack([np.cos(t), np.sin(t)])
        for d in w.discs:
            if int(d.scenario) != scenario:
                continue
            c = np.asarray(d.center, dtype=np.float64).reshape(-1)[:2]
            lines.append(self._line(c + d.radius * ring, pal.DISC_COLOR, 2.0))
            if d.safety_radius > 0:
                lines.append(self._line(c + d.safety_radius * ring, pal.SAFETY_COLOR, 1.5))
            texts.append(self._label(float(c[0]), float(c[1]), d.name, pal.DISC_COLOR))
            names.append(d.name)
        self._send("/scene/obstacles", t_ns, [self._entity(
            "obstacles", t_ns, {"kind": "obstacles", "scenario": str(scenario),
                                "names": ",".join(names)}, lines=lines, texts=texts)])

    def _family(self, family: str, sets: list[EllipsoidSet]) -> None:
        """All the sets of one family, one line each, in its kind's colour (small k opaque)."""
        plane = self._plane()
        kind = self.kinds.get(family)
        color = pal.family_color(kind)
        ordered = sorted(sets, key=lambda s: int(s.index))
        top = max(int(ordered[-1].index), 1) if ordered else 1
        hi, lo = _SET_ALPHA
        lines = []
        for s in ordered:
            pts = None if s.P is None else ellipse_2d(
                np.asarray(s.center, dtype=np.float64), s.P, plane, closed=False)
            if pts is not None:
                lines.append(self._line(pts, color, 1.0,
                                        alpha=hi + (lo - hi) * int(s.index) / top))
        meta = {"kind": "ellipsoid", "family": family, "family_kind": kind or "",
                "sets": str(len(lines)),
                "indices": ",".join(str(int(s.index)) for s in ordered)}
        self._send(f"/scene/sets/{family}", 0,
                   [self._entity(f"sets/{family}", 0, meta, lines=lines)])

    # -- over time -------------------------------------------------------------------

    def _state(self, msg: State) -> None:
        r = self._robot(msg.robot)
        z = msg.z
        n = len(z)
        x = float(z[r.ix]) if r.ix < n else 0.0
        y = float(z[r.iy]) if r.iy < n else 0.0
        yaw = 0.0
        if r.heading is not None and max(r.heading) < n:
            yaw = (float(z[r.heading[0]]) if len(r.heading) == 1
                   else math.atan2(float(z[r.heading[1]]), float(z[r.heading[0]])))
        pose = self.PoseInFrame(timestamp=self._stamp(msg.t_ns), frame_id="world",
                                pose=self._at(x, y, yaw))
        self.rec._write_raw(f"/robot/{msg.robot}/pose", self.PoseInFrame, msg.t_ns,
                            pose.SerializeToString())
        r.path.append((x, y))
        r.last_t = msg.t_ns
        if r.trail_t is None or msg.t_ns - r.trail_t >= TRAIL_PERIOD_NS:
            self._trail(msg.robot, r, msg.t_ns)

    def _trail(self, robot: str, r: _Robot, t_ns: int) -> None:
        """The whole path of ``robot`` so far (at most `TRAIL_POINTS` points), at ``t_ns``."""
        n = len(r.path)
        stride = math.ceil(n / TRAIL_POINTS)
        pts = r.path[::stride]
        if (n - 1) % stride:
            pts.append(r.path[-1])
        r.trail_t, r.trail_n = t_ns, n
        entity = self._entity(f"trail/{robot}", t_ns, {"kind": "trail", "robot": robot,
                                                        "samples": str(n)},
                              lines=[self._line(np.asarray(pts), pal.TRAJECTORY_COLOR, 1.5,
                                                loop=False)] if n >= 2 else [])
        self._send(f"/scene/robot/{robot}/trail", t_ns, [entity])

    def _step(self, msg: ControllerStep) -> None:
        r = self._robot(msg.robot)
        key = (msg.family, int(msg.k))
        if key == r.last_set or not msg.family:
            return
        r.last_set = key
        s = next((s for s in self.sets.get(msg.family, ()) if int(s.index) == key[1]), None)
        pts = None if s is None or s.P is None else ellipse_2d(
            np.asarray(s.center, dtype=np.float64), s.P, self._plane(), closed=False)
        kind = self.kinds.get(msg.family)
        lines = [] if pts is None else [self._line(pts, pal.family_color(kind), 3.0)]
        self._send(f"/scene/robot/{msg.robot}/active_set", msg.t_ns, [self._entity(
            f"active_set/{msg.robot}", msg.t_ns,
            {"kind": "active_set", "family": msg.family, "family_kind": kind or "",
             "index": str(key[1])}, lines=lines)])

    def _prediction(self, msg: Prediction) -> None:
        r = self._robot(msg.robot)
        X = np.atleast_2d(np.asarray(msg.states, dtype=np.float64))
        lines = []
        if X.shape[0] > 1 and X.shape[1] > max(r.ix, r.iy):
            lines = [self._line(X[:, [r.ix, r.iy]], pal.PREDICTION_COLOR, 1.5, loop=False)]
        self._send(f"/scene/robot/{msg.robot}/prediction", msg.t_ns, [self._entity(
            f"prediction/{msg.robot}", msg.t_ns, {"kind": "prediction", "robot": msg.robot},
            lines=lines)])

    def _event(self, msg: Event) -> None:
        log = self.Log(
            timestamp=self._stamp(msg.t_ns),
            level=self.levels.get(msg.level.lower(), self.Log.UNKNOWN),
            message=msg.text,
            name=msg.kind,
        )
        self.rec._write_raw("/log", self.Log, msg.t_ns, log.SerializeToString())
