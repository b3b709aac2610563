"""The MCAP sink: every typed message to one chunked, zstd-compressed, CRC-checked file.

Layout of a recording (SPEC §3):

- metadata record ``oatrace`` (versions, experiment, config hash, seed, ...) and the
  attachment ``config.toml`` right after the header, so even a file cut early has them;
- one schema per oatrace message type (encoding ``protobuf``, data the
  FileDescriptorSet of ``oatrace.proto``) and one channel per `topic`;
- log time = publish time = simulated ``t_ns`` (never the wall clock), a sequence
  number per channel;
- with ``foxglove=True`` also the Foxglove well-known topics ``/scene/world``,
  ``/scene/sets``, ``/robot/<id>/pose`` and ``/log``, so the file opens in Foxglove.

The file is written in place (no ``.part`` + rename): a run that crashes leaves a
file whose complete chunks (64 KiB by default) the reader recovers.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from typing import IO, Any

import numpy as np
from google.protobuf import descriptor_pb2
from mcap.writer import CompressionType, Writer

import oatrace
from oatrace.core import FloatArray
from oatrace.record._layout import CHANNEL_METADATA, CONFIG_ATTACHMENT, ENCODING, RUN_METADATA
from oatrace.record._provenance import provenance
from oatrace.sets.geometry import ellipse_2d, polygon_2d
from oatrace.trace import (
    SCHEMA_MAJOR,
    EllipsoidSet,
    Event,
    Message,
    ModelInfo,
    PbClass,
    RecorderBase,
    RunMeta,
    State,
    World,
    encode,
    file_descriptor_set,
    schema_name,
    topic,
)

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
        self._writer = self._file = None
        self._fox = None
        if f is None:
            return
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
            CHANNEL_METADATA,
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


class _FoxgloveScene:
    """Translates typed messages into Foxglove well-known messages on the visual topics."""

    def __init__(self, rec: McapRecorder) -> None:
        # Imported here: only the Foxglove path needs these classes.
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
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
        from google.protobuf.timestamp_pb2 import Timestamp

        self.rec = rec
        self.Color, self.KeyValuePair, self.LinePrimitive = Color, KeyValuePair, LinePrimitive
        self.Log, self.Point3, self.Pose, self.PoseInFrame = Log, Point3, Pose, PoseInFrame
        self.Quaternion, self.SceneEntity, self.SceneUpdate = Quaternion, SceneEntity, SceneUpdate
        self.Vector3, self.Timestamp = Vector3, Timestamp
        self.levels = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING,
                       "warn": Log.WARNING, "error": Log.ERROR, "fatal": Log.FATAL}
        self.plane: tuple[int, int] = (0, 1)  # position_index of the first ModelInfo
        self.have_model = False
        # robot -> (topic, ix, iy, yaw source: ("theta", i) | ("vel", ivx, ivy) | None)
        self.robots: dict[str, tuple[str, int, int, tuple[int, ...] | None]] = {}
        self.models: dict[str, ModelInfo] = {}

    def write(self, msg: Message) -> None:
        match msg:
            case State():
                self._state(msg)
            case Event():
                self._event(msg)
            case World():
                self._world(msg)
            case EllipsoidSet():
                self._set(msg)
            case ModelInfo():
                self._model(msg)

    # -- helpers -------------------------------------------------------------------

    def _stamp(self, t_ns: int) -> Any:  # google.protobuf Timestamp
        return self.Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)

    def _loop(self, pts: FloatArray, rgba: tuple[float, float, float, float],
              thickness: float) -> Any:
        return self.LinePrimitive(
            type=self.LinePrimitive.LINE_LOOP,
            pose=self.Pose(orientation=self.Quaternion(w=1.0)),
            thickness=thickness,
            scale_invariant=True,
            points=[self.Point3(x=float(x), y=float(y), z=0.0) for x, y in pts],
            color=self.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
        )

    def _entity(self, eid: str, lines: list, meta: dict[str, str]) -> Any:
        return self.SceneEntity(
            timestamp=self._stamp(0),
            frame_id="world",
            id=eid,
            frame_locked=True,
            metadata=[self.KeyValuePair(key=k, value=v) for k, v in meta.items()],
            lines=lines,
        )

    # -- per message type ------------------------------------------------------------

    def _model(self, msg: ModelInfo) -> None:
        self.models[msg.robot] = msg
        if not self.have_model and len(msg.position_index) >= 2:
            self.plane = (int(msg.position_index[0]), int(msg.position_index[1]))
        self.have_model = True

    def _robot(self, robot: str) -> tuple[str, int, int, tuple[int, ...] | None]:
        info = self.robots.get(robot)
        if info is None:
            model = self.models.get(robot)
            names = tuple(model.state_names) if model is not None else ()
            pi = tuple(model.position_index) if model is not None else ()
            ix, iy = (int(pi[0]), int(pi[1])) if len(pi) >= 2 else (0, 1)
            yaw: tuple[int, ...] | None = None
            if "theta" in names:
                yaw = (names.index("theta"),)
            elif "vx" in names and "vy" in names:
                yaw = (names.index("vx"), names.index("vy"))
            info = self.robots[robot] = (f"/robot/{robot}/pose", ix, iy, yaw)
        return info

    def _state(self, msg: State) -> None:
        name, ix, iy, yaw_src = self._robot(msg.robot)
        z = msg.z
        n = len(z)
        x = float(z[ix]) if ix < n else 0.0
        y = float(z[iy]) if iy < n else 0.0
        yaw = 0.0
        if yaw_src is not None and max(yaw_src) < n:
            yaw = (float(z[yaw_src[0]]) if len(yaw_src) == 1
                   else math.atan2(float(z[yaw_src[1]]), float(z[yaw_src[0]])))
        pose = self.PoseInFrame(
            timestamp=self._stamp(msg.t_ns),
            frame_id="world",
            pose=self.Pose(
                position=self.Vector3(x=x, y=y, z=0.0),
                orientation=self.Quaternion(z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw)),
            ),
        )
        self.rec._write_raw(name, self.PoseInFrame, msg.t_ns, pose.SerializeToString())

    def _event(self, msg: Event) -> None:
        log = self.Log(
            timestamp=self._stamp(msg.t_ns),
            level=self.levels.get(msg.level.lower(), self.Log.UNKNOWN),
            message=msg.text,
            name=msg.kind,
        )
        self.rec._write_raw("/log", self.Log, msg.t_ns, log.SerializeToString())

    def _world(self, msg: World) -> None:
        lo = np.asarray(msg.lower, dtype=np.float64)
        hi = np.asarray(msg.upper, dtype=np.float64)
        entities = []
        if lo.size >= 2 and hi.size >= 2:
            box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            entities.append(
                self._entity("environment", [self._loop(box, (0.6, 0.6, 0.6, 1.0), 2.0)],
                             {"kind": "environment"})
            )
            for o in msg.obstacles:
                pts = polygon_2d(o.H, o.g, lo, hi)
                lines = [] if pts is None else [self._loop(pts, (0.85, 0.2, 0.2, 1.0), 2.0)]
                entities.append(
                    self._entity(
                        f"obstacle/scenario{o.scenario}/{o.name}",
                        lines,
                        {"kind": "obstacle", "scenario": str(o.scenario), "name": o.name},
                    )
                )
        update = self.SceneUpdate(entities=entities)
        self.rec._write_raw("/scene/world", self.SceneUpdate, 0, update.SerializeToString())

    def _set(self, msg: EllipsoidSet) -> None:
        pts = None if msg.P is None else ellipse_2d(
            np.asarray(msg.center, dtype=np.float64), msg.P, self.plane, closed=False
        )
        lines = [] if pts is None else [self._loop(pts, (0.2, 0.45, 0.9, 0.8), 1.0)]
        entity = self._entity(
            f"set/{msg.family}/{msg.index}",
            lines,
            {
                "kind": "ellipsoid",
                "family": msg.family,
                "index": str(msg.index),
                "scenario": str(msg.scenario),
                "local_gain": str(msg.local_gain).lower(),
            },
        )
        update = self.SceneUpdate(entities=[entity])
        self.rec._write_raw("/scene/sets", self.SceneUpdate, 0, update.SerializeToString())
