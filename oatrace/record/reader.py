"""Read an oatrace MCAP recording, robustly: one DataFrame per time-series topic.

Reading never raises on damage it can work around; it collects `ReadProblem`s:

- a chunk whose compressed data or CRC is bad is named (``chunk #i at byte offset O
  (t=a..b s)``) and skipped, the rest is read;
- a record header that is unreadable (e.g. a corrupted length field) is skipped by
  resynchronising on the next chunk (from the summary's chunk index when the file has
  one, else by finding the next well-formed chunk header);
- a file cut short (a crashed run) is read up to its last whole chunk and reported
  as ``truncated at t=... s``.

It raises `oatrace.core.RecordingError` (one line) only when nothing sensible can be
read: an empty file, not an MCAP file, or an oatrace schema major version it does not
know.

The layout read is the one `oatrace.record.mcap_sink.McapRecorder` writes; the record
framing (opcode u8, length u64, little-endian) and the record classes come from the
``mcap`` package (`mcap.records`), whose ``breakup_chunk`` logic is reproduced in
`_chunk_messages` with offsets and without a Python object per message.

Two entry points share one scanner:

- `load` decodes the time-series topics straight into columns (the fast path used by
  ``oatrace check``) and returns a `Recording`;
- `iter_messages` returns every oatrace message as a typed message (for
  ``oatrace view``, which replays them through the rerun sink).

`recording_from_messages` builds the same `Recording` from in-memory typed messages
(e.g. ``MemoryRecorder.messages``), through the same column code.
"""

from __future__ import annotations

import mmap
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import StrEnum
from io import BytesIO
from typing import NamedTuple

import numpy as np
import pandas as pd
from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, ChunkIndex, Metadata, Schema
from mcap.stream_reader import CRCValidationError

from oatrace.core import NS_PER_S, RecordingError
from oatrace.record.mcap_sink import CHANNEL_METADATA
from oatrace.trace import (
    SCHEMA_MAJOR,
    EllipsoidSet,
    Message,
    ModelInfo,
    Prediction,
    World,
    decode,
    encode,
    log_time_ns,
    schema_name,
    topic,
)
from oatrace.trace._pb import oatrace_pb2 as pb

__all__ = [
    "McapContents",
    "MissingSeriesError",
    "ProblemKind",
    "ReadProblem",
    "Recording",
    "iter_messages",
    "load",
    "recording_from_messages",
]

# ---------------------------------------------------------------------------------------
# Public result types
# ---------------------------------------------------------------------------------------


class ProblemKind(StrEnum):
    """What went wrong while reading (compares equal to its string value)."""

    TRUNCATED = "truncated"  # the file ends inside a record (crashed run)
    CORRUPT_CHUNK = "corrupt_chunk"  # a chunk failed decompression / CRC; skipped
    CORRUPT_RECORD = "corrupt_record"  # a record header or non-chunk record is unreadable
    MISSING_CHUNK = "missing_chunk"  # the summary lists a chunk the scan could not reach
    BAD_SUMMARY = "bad_summary"  # footer or summary section unreadable
    MISSING_META = "missing_meta"  # no ``oatrace`` metadata record
    MISSING_CONFIG = "missing_config"  # no ``config.toml`` attachment
    UNKNOWN_CHANNEL = "unknown_channel"  # messages whose channel record was lost
    UNKNOWN_SCHEMA = "unknown_schema"  # an oatrace.* schema this version does not know
    CORRUPT_MESSAGE = "corrupt_message"  # a message payload that does not parse


@dataclass(frozen=True, slots=True)
class ReadProblem:
    """One problem found while reading; ``text`` is a complete sentence for the user."""

    kind: ProblemKind
    text: str

    def __str__(self) -> str:
        return self.text


_STATE_COLS = ("t_ns", "t")
_STEP_FIXED = (
    "t_ns", "t", "mode", "family", "k", "target_family", "target_k", "scenario", "fallback",
    "solver", "status", "iterations", "solve_time_s", "objective", "primal_residual",
    "dual_residual",
)
_SCENARIO_COLS = ("t_ns", "t", "scenario", "previous")
_EVENT_COLS = ("t_ns", "t", "level", "kind", "text")


class MissingSeriesError(RecordingError, KeyError):
    """A recording was asked for a series it does not have (no features, unknown robot...).

    A `RecordingError` (one line for the user) and, for callers that probe with
    ``except KeyError`` / ``except LookupError``, a `KeyError` too.
    """

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Recording:
    """One run as read back from its recording. Times: ``t_ns`` simulated ns, ``t`` s.

    **The rule.** Time series are *methods* that return a pandas DataFrame whose first
    columns are ``t_ns`` and ``t``; the per-robot ones take an optional ``robot`` (None =
    the only robot): ``states()``, ``inputs()``, ``steps()``, ``plans()``, ``features()``,
    ``predictions()``; the global ones take none: ``events()``, ``scenarios()``. Static
    things are *attributes*: ``meta``, ``config_toml``, ``models``, ``world``, ``sets``,
    ``topics``, ``problems``, ``robots`` (and ``path``, ``truncated_at_s``, the stores
    ``prediction_messages`` and ``plan_frames`` behind two of the methods). Asking for a
    series the recording does not have (``features()`` of a set-theoretic run, an unknown
    robot) raises `MissingSeriesError`, an `oatrace.RecordingError` (and a `KeyError`)
    with one line: ``<path> has no features (topics: ...)``; ``events()`` and
    ``scenarios()`` give an empty frame instead.

    Columns:

    - ``states()`` (``/robot/<id>/state``): t_ns, t, one column per ModelInfo.state_names
      (z0, z1, ... when the model is missing);
    - ``inputs()`` (``/robot/<id>/input``): t_ns, t, one column per input name, then
      ``<name>_lo``, ``<name>_hi`` for each (the bounds in force);
    - ``steps()`` (``/controller/<id>/step``): one row per step, scalar columns only:
      t_ns, t, mode, family, k, target_family, target_k, scenario, fallback, solver,
      status, iterations, solve_time_s, objective, primal_residual, dual_residual, then the
      one-row decision values: a scalar ``gamma_z`` as ``gamma_z``, a vector ``u`` as
      ``u[0]``, ``u[1]``, ... (NaN where a step did not record it);
    - ``plans()``: the decision values with more than one row (a plan ``U`` (N_c, m),
      per-move bounds ...) in long format, one row per step and row (``move``): t_ns, t,
      move, then for the plan ``U`` one column per input name, for ``lower`` / ``upper``
      ``<input>_lo`` / ``<input>_hi``, for any other matrix ``M`` ``M[<input>]`` (or
      ``M[j]`` when its width is not the number of inputs; NaN where a step did not
      record it);
    - ``features()`` (``/robot/<id>/features``, visual servoing): t_ns, t,
      ``X1, Y1, ..., X<Nv>, Y<Nv>`` (current features), ``X1_des, Y1_des, ...`` (desired),
      ``depth1 ..`` (known depths), ``x_c, y_c, theta_c`` (camera pose); the predicted
      feature matrices stay in the typed messages (`iter_messages`);
    - ``predictions()`` (``/controller/<id>/prediction``, NMPC, RHC): long format, t_ns, t,
      move (0..N), the predicted state names, the predicted input names (NaN at move N);
    - ``scenarios()`` (``/world/scenario``): t_ns, t, scenario, previous;
    - ``events()`` (``/events``): t_ns, t, level, kind, text.
    """

    path: str | None
    """The file read, or None for an in-memory recording."""
    meta: dict[str, str]
    """The MCAP metadata record ``oatrace`` ({} when lost)."""
    config_toml: str | None
    """The experiment config (attachment ``config.toml``), None when lost."""
    models: dict[str, ModelInfo]
    """Robot id -> its model (names, dt, constraints)."""
    world: World | None
    """Environment and every scenario's obstacles (``/world/obstacles``)."""
    sets: dict[str, tuple[EllipsoidSet, ...]]
    """Family -> its ellipsoids with certificate data, sorted by index."""
    topics: dict[str, pd.DataFrame]
    """Time-series topic -> DataFrame (the frames behind the methods, e.g.
    ``topics["/robot/robot0/state"]`` is ``states()``); only topics that have messages."""
    prediction_messages: dict[str, tuple[Prediction, ...]]
    """Robot id -> its typed predicted trajectories in time order (`predictions` as frame)."""
    problems: tuple[ReadProblem, ...] = ()
    """Everything that went wrong while reading; empty for an intact file."""
    truncated_at_s: float | None = None
    """End time [s] of the last whole chunk when the file was cut short, else None."""
    plan_frames: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False)
    """Robot id -> its `plans` frame (only robots whose steps logged a matrix decision)."""

    @property
    def robots(self) -> tuple[str, ...]:
        """Robot ids seen in models or topics, sorted."""
        ids = set(self.models)
        for name in self.topics:
            m = _ROBOT_TOPIC.match(name)
            if m:
                ids.add(m.group(2))
        ids.update(self.prediction_messages)
        return tuple(sorted(ids))

    # -- time series (methods) --------------------------------------------------------

    def states(self, robot: str | None = None) -> pd.DataFrame:
        """``/robot/<robot>/state`` (robot None = the only robot)."""
        return self._topic("/robot/{}/state", "states", robot)

    def inputs(self, robot: str | None = None) -> pd.DataFrame:
        """``/robot/<robot>/input``: applied inputs and the bounds in force."""
        return self._topic("/robot/{}/input", "inputs", robot)

    def steps(self, robot: str | None = None) -> pd.DataFrame:
        """``/controller/<robot>/step``: one row per step, scalar columns (plans: `plans`)."""
        return self._topic("/controller/{}/step", "controller steps", robot)

    def plans(self, robot: str | None = None) -> pd.DataFrame:
        """The steps' matrix decisions (plan ``U``, per-move bounds) in long format."""
        r = self._robot(robot)
        try:
            return self.plan_frames[r]
        except KeyError:
            raise self._missing("plans", r) from None

    def features(self, robot: str | None = None) -> pd.DataFrame:
        """``/robot/<robot>/features`` (visual servo image features)."""
        return self._topic("/robot/{}/features", "features", robot)

    def predictions(self, robot: str | None = None) -> pd.DataFrame:
        """``/controller/<robot>/prediction``: predicted trajectories in long format."""
        r = self._robot(robot)
        msgs = self.prediction_messages.get(r)
        if not msgs:
            raise self._missing("predictions", r)
        return _prediction_frame(msgs, self.models.get(r))

    def events(self) -> pd.DataFrame:
        """``/events`` (an empty frame with the columns when there is none)."""
        return self.topics.get("/events", _empty(_EVENT_COLS))

    def scenarios(self) -> pd.DataFrame:
        """``/world/scenario`` switches (an empty frame with the columns when none)."""
        return self.topics.get("/world/scenario", _empty(_SCENARIO_COLS))

    # -- helpers ----------------------------------------------------------------------

    def _source(self) -> str:
        return self.path if self.path is not None else "the recording"

    def _robot(self, robot: str | None) -> str:
        ids = self.robots
        if robot is not None:
            if robot not in ids:
                raise MissingSeriesError(f"{self._source()} has no robot {robot!r} (robots: "
                                         f"{', '.join(ids) or 'none'})")
            return robot
        if len(ids) == 1:
            return ids[0]
        if not ids:
            raise MissingSeriesError(f"{self._source()} has no robot (topics: "
                                     f"{self._topic_list()})")
        raise MissingSeriesError(f"{self._source()} has several robots ({', '.join(ids)}); "
                                 "pass robot=")

    def _topic_list(self) -> str:
        names = list(self.topics)
        names += [f"/controller/{r}/prediction" for r, v in self.prediction_messages.items() if v]
        return ", ".join(sorted(names)) or "none"

    def _missing(self, what: str, robot: str) -> MissingSeriesError:
        whose = f" for robot {robot}" if len(self.robots) > 1 else ""
        return MissingSeriesError(f"{self._source()} has no {what}{whose} (topics: "
                                  f"{self._topic_list()})")

    def _topic(self, pattern: str, what: str, robot: str | None) -> pd.DataFrame:
        r = self._robot(robot)
        try:
            return self.topics[pattern.format(r)]
        except KeyError:
            raise self._missing(what, r) from None


class McapContents(NamedTuple):
    """What `iter_messages` returns: ``meta, config_toml, problems, messages = ...``."""

    meta: dict[str, str]
    config_toml: str | None
    problems: list[ReadProblem]
    messages: list[Message]
    """Every oatrace message in file order (static messages first), typed."""


# ---------------------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------------------


def load(path: str | os.PathLike[str]) -> Recording:
    """Read an MCAP recording into a `Recording` (see the module docstring for robustness).

    Raises RecordingError for an empty or non-MCAP file or an unknown schema major version.
    """
    p = os.fspath(path)
    builder = _Builder()
    scan = _scan_file(p, builder.handler)
    return builder.finish(p, scan.meta, scan.config, scan.problems, scan.truncated_at_s)


def iter_messages(path: str | os.PathLike[str]) -> McapContents:
    """Every oatrace message of a recording as a typed message, with meta and problems.

    Foxglove visual channels are skipped. Raises like `load`.
    """
    out: list[Message] = []

    def handler(topic_name: str, schema: str) -> Callable[[bytes, int], None] | None:
        cls = _PB_CLASSES.get(schema)
        if cls is None:
            return None

        def add(data: bytes, _t: int) -> None:
            _check_version(schema, cls.FromString(data).schema_version, topic_name)
            out.append(decode(schema, data))

        return add

    scan = _scan_file(os.fspath(path), handler)
    return McapContents(scan.meta, scan.config, scan.problems, out)


def recording_from_messages(
    messages: Iterable[Message],
    meta: dict[str, str],
    config_toml: str | None,
    problems: Iterable[ReadProblem] = (),
) -> Recording:
    """The `Recording` of in-memory typed messages — identical to `load` of their MCAP file.

    The messages go through the same protobuf encoding and column code as `load`.
    """
    builder = _Builder()
    handlers: dict[str, Callable[[bytes, int], None] | None] = {}
    for msg in messages:
        t = topic(msg)
        if t in handlers:
            h = handlers[t]
        else:
            h = handlers[t] = builder.handler(t, schema_name(msg))
        if h is not None:
            h(encode(msg).SerializeToString(), log_time_ns(msg))
    return builder.finish(None, dict(meta), config_toml, list(problems), None)


# ---------------------------------------------------------------------------------------
# Columns: protobuf bytes -> lists -> DataFrames
# ---------------------------------------------------------------------------------------

_PB_CLASSES: dict[str, type] = {
    d.full_name: getattr(pb, name)
    for name, d in pb.DESCRIPTOR.message_types_by_name.items()
    if "schema_version" in d.fields_by_name
}
_ROBOT_TOPIC = re.compile(
    r"^/(robot|controller)/(.+)/(state|input|step|prediction|model|features)$"
)

Handler = Callable[[bytes, int], None]


def _check_version(schema: str, v: int, topic_name: str) -> None:
    if v != SCHEMA_MAJOR:
        raise RecordingError(
            f"{topic_name} ({schema}) has schema major version {v}; this oatrace reads "
            f"version {SCHEMA_MAJOR} — use an oatrace release that supports version {v}"
        )


def _empty(cols: Iterable[str]) -> pd.DataFrame:
    return pd.DataFrame({c: [] for c in cols})


def _time_cols(t_ns: list[int]) -> dict[str, np.ndarray]:
    a = np.asarray(t_ns, dtype=np.int64)
    return {"t_ns": a, "t": a / NS_PER_S}


def _matrix(flat: list[float], lens: list[int], width: int) -> np.ndarray:
    """Concatenated rows (row i has lens[i] values) -> (len(lens), width), NaN-padded."""
    n = len(lens)
    a = np.asarray(flat, dtype=np.float64)
    if n == 0:
        return np.zeros((0, width))
    if a.size == n * width and (width == 0 or min(lens) == max(lens) == width):
        return a.reshape(n, width)
    out = np.full((n, width), np.nan)
    ends = np.cumsum(lens)
    for i, (e, k) in enumerate(zip(ends, lens, strict=True)):
        k = min(k, width)
        out[i, :k] = a[e - lens[i] : e - lens[i] + k]
    return out


def _names(names: tuple[str, ...], width: int, prefix: str) -> list[str]:
    if len(names) >= width:
        return list(names[:width]) if width else list(names)
    return list(names) + [f"{prefix}{i}" for i in range(len(names), width)]


class _StateSeries:
    def __init__(self, topic_name: str, robot: str) -> None:
        self.topic, self.robot = topic_name, robot
        self.t: list[int] = []
        self.lens: list[int] = []
        self.z: list[float] = []  # all rows, concatenated
        self.parse = pb.State.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version != SCHEMA_MAJOR:
            _check_version("oatrace.State", x.schema_version, self.topic)
        self.t.append(x.t_ns)
        z = x.z
        self.lens.append(len(z))
        self.z.extend(z)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        model = models.get(self.robot)
        names = tuple(model.state_names) if model is not None else ()
        width = max(self.lens, default=len(names))
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        Z = _matrix(self.z, self.lens, width)
        for j, name in enumerate(_names(names, width, "z")):
            cols[name] = Z[:, j]
        return pd.DataFrame(cols)


class _InputSeries:
    def __init__(self, topic_name: str, robot: str) -> None:
        self.topic, self.robot = topic_name, robot
        self.t: list[int] = []
        self.flat: tuple[list[float], list[float], list[float]] = ([], [], [])  # u, lo, hi
        self.lens: tuple[list[int], list[int], list[int]] = ([], [], [])
        self.parse = pb.Input.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version != SCHEMA_MAJOR:
            _check_version("oatrace.Input", x.schema_version, self.topic)
        self.t.append(x.t_ns)
        fu, fl, fh = self.flat
        nu, nl, nh = self.lens
        u, lo, hi = x.u, x.lower, x.upper
        nu.append(len(u))
        fu.extend(u)
        nl.append(len(lo))
        fl.extend(lo)
        nh.append(len(hi))
        fh.extend(hi)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        model = models.get(self.robot)
        names = tuple(model.input_names) if model is not None else ()
        width = max(self.lens[0], default=len(names))
        U, L, H = (_matrix(f, n, width) for f, n in zip(self.flat, self.lens, strict=True))
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        names = _names(names, width, "u")
        for j, name in enumerate(names):
            cols[name] = U[:, j]
        for j, name in enumerate(names):
            cols[f"{name}_lo"] = L[:, j]
            cols[f"{name}_hi"] = H[:, j]
        return pd.DataFrame(cols)


def _decision_columns(name: str, rows: int, cols: int) -> tuple[str, ...]:
    """Columns of a one-row decision value in `Recording.steps`."""
    if rows * cols == 1:
        return (name,)
    return tuple(f"{name}[{i}]" for i in range(rows * cols))


_PLAN_SUFFIX = {"lower": "_lo", "upper": "_hi"}


def _plan_columns(name: str, cols: int, inputs: tuple[str, ...]) -> tuple[str, ...]:
    """Columns of a matrix decision value (one row per move) in `Recording.plans`."""
    if cols == len(inputs) and cols:
        if name == "U":
            return inputs
        if name in _PLAN_SUFFIX:
            return tuple(f"{u}{_PLAN_SUFFIX[name]}" for u in inputs)
        return tuple(f"{name}[{u}]" for u in inputs)
    if cols == 1:
        return (name,)
    return tuple(f"{name}[{j}]" for j in range(cols))


_INT_COLS = frozenset(("k", "target_k", "scenario", "iterations"))
_FLOAT_COLS = frozenset(("solve_time_s", "objective", "primal_residual", "dual_residual"))
_PLAN_FIXED = ("t_ns", "t", "move")


class _StepSeries:
    def __init__(self, topic_name: str, robot: str) -> None:
        self.topic, self.robot = topic_name, robot
        self.t: list[int] = []
        self.rows: list[tuple] = []  # one tuple per step, in _STEP_FIXED[2:] order
        # (name, rows, cols) -> (step rows, values concatenated)
        self.decision: dict[tuple[str, int, int], tuple[list[int], list]] = {}
        self.parse = pb.ControllerStep.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version != SCHEMA_MAJOR:
            _check_version("oatrace.ControllerStep", x.schema_version, self.topic)
        t = self.t
        s = x.stats
        self.rows.append((
            x.mode, x.family, x.k, x.target_family, x.target_k, x.scenario, x.fallback,
            s.solver, s.status or "error", s.iterations, s.solve_time_s, s.objective,
            s.primal_residual, s.dual_residual,
        ))
        if x.decision:
            row = len(t)
            for d in x.decision:
                v = d.value
                key = (d.name, v.rows, v.cols)
                entry = self.decision.get(key)
                if entry is None:
                    entry = self.decision[key] = ([], [])
                vals = v.data
                if len(vals) == v.rows * v.cols:
                    entry[0].append(row)
                    entry[1].extend(vals)
        t.append(x.t_ns)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:  # noqa: ARG002
        n = len(self.t)
        out: dict[str, object] = _time_cols(self.t)
        columns = list(zip(*self.rows, strict=True)) if self.rows else [()] * 14
        for name, vals in zip(_STEP_FIXED[2:], columns, strict=True):
            if name in _INT_COLS:
                out[name] = np.asarray(vals, dtype=np.int64)
            elif name == "fallback":
                out[name] = np.asarray(vals, dtype=bool)
            elif name in _FLOAT_COLS:
                out[name] = np.asarray(vals, dtype=np.float64)
            else:
                out[name] = pd.array(list(vals), dtype="str") if vals else np.array([], object)
        dec: dict[str, np.ndarray] = {}
        for (dname, r, c), (rows, flat) in self.decision.items():
            if r > 1:
                continue  # a matrix: `plan_frame`
            names = _decision_columns(dname, r, c)
            idx = np.asarray(rows, dtype=np.intp)
            vals = np.asarray(flat, dtype=np.float64).reshape(len(rows), len(names))
            for j, name in enumerate(names):
                col = dec.get(name)
                if col is None:
                    col = dec[name] = np.full(n, np.nan)
                col[idx] = vals[:, j]
        for name, col in dec.items():
            if name not in out:
                out[name] = col
        return pd.DataFrame(out)

    def plan_frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame | None:
        """The decision values with more than one row, long format (None when there are none).

        A step has as many rows (``move`` 0, 1, ...) as its tallest matrix decision.
        """
        multi = [(k, v) for k, v in self.decision.items() if k[1] > 1 and v[0]]
        if not multi:
            return None
        moves = np.zeros(len(self.t), dtype=np.int64)
        for (_name, r, _c), (rows, _flat) in multi:
            idx = np.asarray(rows, dtype=np.intp)
            moves[idx] = np.maximum(moves[idx], r)
        total = int(moves.sum())
        start = np.cumsum(moves) - moves
        t_ns = np.repeat(np.asarray(self.t, dtype=np.int64), moves)
        out: dict[str, np.ndarray] = {
            "t_ns": t_ns, "t": t_ns / NS_PER_S,
            "move": np.arange(total, dtype=np.int64) - np.repeat(start, moves),
        }
        model = models.get(self.robot)
        inputs = tuple(model.input_names) if model is not None else ()
        for (name, r, c), (rows, flat) in multi:
            names = _plan_columns(name, c, inputs)
            idx = np.asarray(rows, dtype=np.intp)
            vals = np.asarray(flat, dtype=np.float64).reshape(len(rows) * r, c)
            pos = (start[idx][:, None] + np.arange(r)[None, :]).ravel()
            for j, col_name in enumerate(names):
                if col_name in _PLAN_FIXED:
                    continue
                col = out.get(col_name)
                if col is None:
                    col = out[col_name] = np.full(total, np.nan)
                col[pos] = vals[:, j]
        return pd.DataFrame(out)


def _prediction_frame(msgs: tuple[Prediction, ...], model: ModelInfo | None) -> pd.DataFrame:
    """Predicted trajectories in long format: t_ns, t, move, states..., inputs..."""
    Zs = [np.atleast_2d(np.asarray(m.states, dtype=np.float64)) for m in msgs]
    Us = [np.atleast_2d(np.asarray(m.inputs, dtype=np.float64)) for m in msgs]
    n = max((z.shape[1] for z in Zs if z.size), default=0)
    nu = max((u.shape[1] for u in Us if u.size), default=0)
    moves = np.array([max(len(z) if z.size else 0, len(u) if u.size else 0)
                      for z, u in zip(Zs, Us, strict=True)], dtype=np.int64)
    total = int(moves.sum())
    start = np.cumsum(moves) - moves
    t_ns = np.repeat(np.array([m.t_ns for m in msgs], dtype=np.int64), moves)
    out: dict[str, np.ndarray] = {
        "t_ns": t_ns, "t": t_ns / NS_PER_S,
        "move": np.arange(total, dtype=np.int64) - np.repeat(start, moves),
    }
    zn = _names(tuple(model.state_names) if model is not None else (), n, "z")
    un = _names(tuple(model.input_names) if model is not None else (), nu, "u")
    un = [f"{u}_u" if u in zn or u in _PLAN_FIXED else u for u in un]
    for names, blocks in ((zn, Zs), (un, Us)):
        Z = np.full((total, len(names)), np.nan)
        for s, b in zip(start, blocks, strict=True):
            if b.size:
                w = min(b.shape[1], len(names))
                Z[s : s + len(b), :w] = b[:, :w]
        for j, name in enumerate(names):
            out[name] = Z[:, j]
    return pd.DataFrame(out)


class _FeatureSeries:
    """Image features: current, desired, depth, camera pose (fixed widths per recording)."""

    def __init__(self, topic_name: str, robot: str) -> None:
        self.topic, self.robot = topic_name, robot
        self.t: list[int] = []
        self.flat: tuple[list[float], ...] = ([], [], [], [])  # current, desired, depth, camera
        self.lens: tuple[list[int], ...] = ([], [], [], [])
        self.parse = pb.Features.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version != SCHEMA_MAJOR:
            _check_version("oatrace.Features", x.schema_version, self.topic)
        self.t.append(x.t_ns)
        for f, n, vals in zip(self.flat, self.lens, (x.current, x.desired, x.depth, x.camera),
                              strict=True):
            n.append(len(vals))
            f.extend(vals)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:  # noqa: ARG002
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        nf = max(self.lens[0], default=0)
        nv = (nf + 1) // 2
        names = (
            [f"{a}{j + 1}" for j in range(nv) for a in ("X", "Y")][:nf],
            [f"{a}{j + 1}_des" for j in range(nv) for a in ("X", "Y")][:nf],
            [f"depth{j + 1}" for j in range(max(self.lens[2], default=0))],
            ["x_c", "y_c", "theta_c"][: max(self.lens[3], default=0)],
        )
        for f, n, nm in zip(self.flat, self.lens, names, strict=True):
            M = _matrix(f, n, len(nm))
            for j, c in enumerate(nm):
                cols[c] = M[:, j]
        return pd.DataFrame(cols)


class _RowSeries:
    """Small topics (scenario switches, events): one list per column."""

    def __init__(self, topic_name: str, schema: str) -> None:
        self.topic, self.schema = topic_name, schema
        self.is_event = schema == "oatrace.Event"
        self.parse = (pb.Event if self.is_event else pb.ScenarioChange).FromString
        cols = _EVENT_COLS if self.is_event else _SCENARIO_COLS
        self.cols: dict[str, list] = {c: [] for c in cols if c != "t"}

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version != SCHEMA_MAJOR:
            _check_version(self.schema, x.schema_version, self.topic)
        c = self.cols
        c["t_ns"].append(x.t_ns)
        if self.is_event:
            c["level"].append(x.level)
            c["kind"].append(x.kind)
            c["text"].append(x.text)
        else:
            c["scenario"].append(x.scenario)
            c["previous"].append(x.previous)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:  # noqa: ARG002
        out: dict[str, object] = _time_cols(self.cols["t_ns"])
        for name, vals in self.cols.items():
            if name == "t_ns":
                continue
            if self.is_event:
                out[name] = pd.array(vals, dtype="str") if vals else np.array([], dtype=object)
            else:
                out[name] = np.asarray(vals, dtype=np.int64)
        return pd.DataFrame(out)


_SERIES = {
    "oatrace.State": _StateSeries,
    "oatrace.Input": _InputSeries,
    "oatrace.ControllerStep": _StepSeries,
    "oatrace.Features": _FeatureSeries,
}


class _Builder:
    """Collects decoded messages of one recording; `finish` makes the `Recording`."""

    def __init__(self) -> None:
        self.models: dict[str, ModelInfo] = {}
        self.world: World | None = None
        self.sets: dict[str, list[EllipsoidSet]] = {}
        self.predictions: dict[str, list[Prediction]] = {}
        self.series: dict[
            str, _StateSeries | _InputSeries | _StepSeries | _FeatureSeries | _RowSeries
        ] = {}

    def handler(self, topic_name: str, schema: str) -> Handler | None:
        """The function that takes (payload, log_time) of a channel, None to skip it."""
        if schema in _SERIES:
            m = _ROBOT_TOPIC.match(topic_name)
            robot = m.group(2) if m else topic_name
            s = self.series.get(topic_name)
            if s is None:
                s = self.series[topic_name] = _SERIES[schema](topic_name, robot)
            return s.add
        if schema in ("oatrace.Event", "oatrace.ScenarioChange"):
            s = self.series.get(topic_name)
            if s is None:
                s = self.series[topic_name] = _RowSeries(topic_name, schema)
            return s.add
        cls = _PB_CLASSES.get(schema)
        if cls is None:
            return None

        def static(data: bytes, _t: int) -> None:
            _check_version(schema, cls.FromString(data).schema_version, topic_name)
            self._static(decode(schema, data))

        return static

    def _static(self, msg: Message) -> None:
        if isinstance(msg, ModelInfo):
            self.models[msg.robot] = msg
        elif isinstance(msg, World):
            self.world = msg
        elif isinstance(msg, EllipsoidSet):
            self.sets.setdefault(msg.family, []).append(msg)
        elif isinstance(msg, Prediction):
            self.predictions.setdefault(msg.robot, []).append(msg)

    def finish(
        self,
        path: str | None,
        meta: dict[str, str],
        config: str | None,
        problems: list[ReadProblem],
        truncated_at_s: float | None,
    ) -> Recording:
        topics = {
            name: s.frame(self.models) for name, s in sorted(self.series.items()) if _n(s)
        }
        plans = {}
        for s in self.series.values():
            if isinstance(s, _StepSeries) and _n(s):
                p = s.plan_frame(self.models)
                if p is not None:
                    plans[s.robot] = p
        return Recording(
            path=path,
            meta=meta,
            config_toml=config,
            models=dict(self.models),
            world=self.world,
            sets={
                fam: tuple(sorted(v, key=lambda e: e.index))
                for fam, v in sorted(self.sets.items())
            },
            topics=topics,
            prediction_messages={r: tuple(v) for r, v in sorted(self.predictions.items())},
            problems=tuple(problems),
            truncated_at_s=truncated_at_s,
            plan_frames=dict(sorted(plans.items())),
        )


def _n(s: _StateSeries | _InputSeries | _StepSeries | _FeatureSeries | _RowSeries) -> int:
    if isinstance(s, _RowSeries):
        return len(s.cols["t_ns"])
    return len(s.t)


# ---------------------------------------------------------------------------------------
# The scanner: MCAP bytes -> (channel, payload) calls, problems
# ---------------------------------------------------------------------------------------

_MAGIC = b"\x89MCAP0\r\n"

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, crc
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_CHUNK_INDEX, _OP_ATTACHMENT = 0x06, 0x08, 0x09
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_KNOWN_OPS = frozenset(range(0x01, 0x10))
_RESYNC_MARKS = (b"\x04\x00\x00\x00zstd", b"\x03\x00\x00\x00lz4")


def _fmt_s(t_ns: int) -> str:
    return f"{t_ns / NS_PER_S:.9g}"


def _stream(data: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(data))


class _Chan(NamedTuple):
    topic: str
    schema: str
    encoding: str


@dataclass
class _Scan:
    meta: dict[str, str] = field(default_factory=dict)
    config: str | None = None
    problems: list[ReadProblem] = field(default_factory=list)
    truncated_at_s: float | None = None


class _Decompressor:
    def __init__(self) -> None:
        import zstandard

        self.zstd = zstandard
        self.dctx = zstandard.ZstdDecompressor()

    def __call__(self, compression: str, data: bytes, size: int) -> bytes:
        if compression == "zstd":
            return self.dctx.decompress(data, max_output_size=size)
        if compression == "lz4":
            import lz4.frame  # type: ignore[import-not-found]

            return lz4.frame.decompress(data)
        if compression == "":
            return data
        raise ValueError(f"unsupported compression {compression!r}")

    def partial(self, compression: str, data: bytes) -> bytes:
        if compression == "zstd":
            return self.dctx.decompressobj().decompress(data)
        return data if compression == "" else b""


def _parse_chunk(body: bytes) -> tuple[int, int, int, int, str, bytes]:
    """Chunk record body -> (start, end, uncompressed size, crc, compression, data)."""
    start, end, usize, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = body[pos : pos + clen].decode("utf-8")
    pos += clen
    (dlen,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + dlen > len(body):
        raise ValueError(f"chunk data length {dlen} exceeds its record")
    return start, end, usize, crc, compression, body[pos : pos + dlen]


def _chunk_records(raw: bytes) -> list[tuple[int, int, int, bytes]]:
    """Uncompressed chunk data -> [(opcode, channel id, log time, payload)] (cf. breakup_chunk).

    Message records give (5, channel, log_time, data); schema/channel records give
    (op, 0, 0, body). Raises ValueError on a record that overruns the chunk.
    """
    out: list[tuple[int, int, int, bytes]] = []
    rec = _REC.unpack_from
    msg = _MSG.unpack_from
    pos, end = 0, len(raw)
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"record header cut at chunk byte {pos}")
        op, ln = rec(raw, pos)
        pos += 9
        nxt = pos + ln
        if nxt > end:
            raise ValueError(f"record of {ln} bytes overruns the chunk at chunk byte {pos - 9}")
        if op == _OP_MESSAGE:
            cid, _seq, log_time, _pub = msg(raw, pos)
            out.append((op, cid, log_time, raw[pos + 22 : nxt]))
        elif op == _OP_SCHEMA or op == _OP_CHANNEL:
            out.append((op, 0, 0, raw[pos:nxt]))
        pos = nxt
    return out


def _count_messages(raw: bytes) -> int:
    n, pos, end = 0, 0, len(raw)
    while pos + 9 <= end:
        op, ln = _REC.unpack_from(raw, pos)
        pos += 9 + ln
        if pos > end:
            break
        n += op == _OP_MESSAGE
    return n


def _scan_file(path: str, handler: Callable[[str, str], Handler | None]) -> _Scan:
    try:
        size = os.path.getsize(path)
        f = open(path, "rb")  # noqa: SIM115 - closed below
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except OSError as e:
        raise RecordingError(f"{path}: cannot open ({e.strerror or e})") from None
    with f:
        if size == 0:
            raise RecordingError(f"{path} is empty (0 bytes), not an MCAP recording")
        if size < len(_MAGIC) or f.read(len(_MAGIC)) != _MAGIC:
            raise RecordingError(f"{path} is not an MCAP file (bad magic bytes)")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            return _Scanner(path, mm, size, handler).run()


class _Scanner:
    def __init__(
        self, path: str, mm: mmap.mmap, size: int, handler: Callable[[str, str], Handler | None]
    ) -> None:
        self.path, self.mm, self.size, self.make_handler = path, mm, size, handler
        self.out = _Scan()
        self.schemas: dict[int, tuple[str, str]] = {}  # id -> (name, encoding)
        self.channels: dict[int, _Chan] = {}
        self.handlers: dict[int, Handler | None] = {}
        self.unknown: dict[int, int] = {}  # channel id -> messages skipped
        self.unknown_schemas: set[str] = set()
        self.bad_messages = 0
        self.chunk_index: list[ChunkIndex] = []  # from the summary, when readable
        self.chunk_no: dict[int, int] = {}  # chunk offset -> number (from the summary)
        self.visited: set[int] = set()
        self.n_chunks = 0
        self.last_whole: tuple[int, int] | None = None  # (chunk number, end time ns)
        self.whole_messages = 0  # messages and uncompressed bytes of the chunks read
        self.whole_bytes = 0
        self.decompress = _Decompressor()

    def problem(self, kind: ProblemKind, text: str) -> None:
        self.out.problems.append(ReadProblem(kind, text))

    # -- summary --------------------------------------------------------------------

    def read_summary(self) -> bool:
        """Load schemas, channels and the chunk index from the summary; False if absent."""
        mm, size = self.mm, self.size
        flen = _FOOTER.size
        if size < 2 * len(_MAGIC) + flen or mm[size - 8 : size] != _MAGIC:
            return False
        fstart = size - 8 - flen
        op, ln, sstart, _soff, crc = _FOOTER.unpack_from(mm, fstart)
        if op != _OP_FOOTER or ln != 20:
            return False
        if sstart == 0:
            return True  # a valid file without summary
        if not (8 < sstart <= fstart):
            self.problem(ProblemKind.BAD_SUMMARY, f"the footer points outside the file "
                         f"(summary start {sstart}); data section read sequentially")
            return False
        summary = mm[sstart:fstart]
        if crc != 0 and zlib.crc32(mm[fstart : fstart + 1 + 8 + 16], zlib.crc32(summary)) != crc:
            self.problem(ProblemKind.BAD_SUMMARY, "the summary section fails its CRC; "
                         "data section read sequentially without it")
            return False
        schemas: dict[int, tuple[str, str]] = {}
        channels: list[Channel] = []
        index: list[ChunkIndex] = []
        try:
            pos = 0
            while pos < len(summary):
                op, ln = _REC.unpack_from(summary, pos)
                body = summary[pos + 9 : pos + 9 + ln]
                pos += 9 + ln
                if op == _OP_SCHEMA:
                    s = Schema.read(_stream(body))
                    schemas[s.id] = (s.name, s.encoding)
                elif op == _OP_CHANNEL:
                    channels.append(Channel.read(_stream(body)))
                elif op == _OP_CHUNK_INDEX:
                    index.append(ChunkIndex.read(_stream(body)))
        except Exception as e:  # noqa: BLE001 - any parse failure: ignore the summary
            self.problem(ProblemKind.BAD_SUMMARY, f"the summary section is unreadable ({e}); "
                         "data section read sequentially without it")
            return False
        self.schemas.update(schemas)
        for c in channels:
            self.add_channel(c.id, c.topic, self.schema(c.schema_id), c.message_encoding)
        index.sort(key=lambda ci: ci.chunk_start_offset)
        self.chunk_index = index
        self.chunk_no = {ci.chunk_start_offset: i for i, ci in enumerate(index)}
        return True

    def add_channel(self, cid: int, topic_name: str, schema: str, encoding: str) -> None:
        if cid in self.channels:
            return
        self.channels[cid] = _Chan(topic_name, schema, encoding)
        h: Handler | None = None
        if schema.startswith("oatrace.") and encoding == "protobuf":
            h = self.make_handler(topic_name, schema)
            if h is None and schema not in self.unknown_schemas:
                self.unknown_schemas.add(schema)
                self.problem(ProblemKind.UNKNOWN_SCHEMA, f"{topic_name} uses schema {schema}, "
                             "which this oatrace does not know; its messages are skipped")
        self.handlers[cid] = h

    def schema(self, schema_id: int) -> str:
        return self.schemas.get(schema_id, ("", ""))[0]

    # -- data section ---------------------------------------------------------------

    def run(self) -> _Scan:
        complete = self.read_summary()
        mm, size = self.mm, self.size
        pos = len(_MAGIC)
        ended = False  # reached DataEnd / Footer
        while pos < size:
            if pos + 9 > size:
                self.truncated(pos, None)
                break
            op, ln = _REC.unpack_from(mm, pos)
            end = pos + 9 + ln
            if end > size or (op < 0x80 and op not in _KNOWN_OPS):
                nxt = self.resync_target(pos)
                if nxt is None:
                    self.truncated(pos, mm[pos + 9 : size] if op == _OP_CHUNK else None)
                    break
                self.problem(ProblemKind.CORRUPT_RECORD, f"unreadable record header at byte "
                             f"offset {pos} (opcode 0x{op:02x}, length {ln}); bytes {pos}.."
                             f"{nxt} skipped")
                pos = nxt
                continue
            if op == _OP_CHUNK:
                if not self.chunk(pos, mm[pos + 9 : end]):
                    # its length field may be the damage: go on at the next chunk found
                    nxt = self.resync_target(pos)
                    if nxt is not None and nxt != end:
                        pos = nxt
                        continue
            elif op == _OP_METADATA:
                self.metadata(pos, mm[pos + 9 : end])
            elif op == _OP_ATTACHMENT:
                self.attachment(pos, mm[pos + 9 : end])
            elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
                self.loose(pos, op, mm[pos + 9 : end])
            elif op == _OP_DATA_END or op == _OP_FOOTER:
                ended = True
                break
            pos = end
        else:
            if not ended:  # the file ends on a record boundary, before DataEnd
                self.truncated(pos, None)
        if ended and not complete and not any(
            p.kind == ProblemKind.BAD_SUMMARY for p in self.out.problems
        ):
            self.problem(ProblemKind.BAD_SUMMARY, "the footer is missing or damaged; the data "
                         "section was read sequentially")
        for ci in self.chunk_index:
            if ci.chunk_start_offset not in self.visited:
                i = self.chunk_no[ci.chunk_start_offset]
                self.problem(ProblemKind.MISSING_CHUNK, f"chunk #{i} at byte offset "
                             f"{ci.chunk_start_offset} (t={_fmt_s(ci.message_start_time)}.."
                             f"{_fmt_s(ci.message_end_time)} s) could not be read (its record "
                             "header is damaged); skipped")
        self.summarise()
        return self.out

    def resync_target(self, pos: int) -> int | None:
        """Offset of the next chunk after pos: from the summary, else a well-formed header."""
        for ci in self.chunk_index:
            if ci.chunk_start_offset > pos:
                return ci.chunk_start_offset
        if self.chunk_index:
            return None
        mm, size = self.mm, self.size
        best: int | None = None
        for mark in _RESYNC_MARKS:
            at = pos + 1
            while True:
                hit = mm.find(mark, at)
                if hit < 0:
                    break
                start = hit - 9 - _CHUNK_HEAD.size + 4
                at = hit + 1
                if start <= pos or mm[start] != _OP_CHUNK:
                    continue
                (ln,) = struct.unpack_from("<Q", mm, start + 1)
                clen = len(mark) - 4
                dpos = hit + len(mark)
                if dpos + 8 > size:
                    continue
                (dlen,) = struct.unpack_from("<Q", mm, dpos)
                if ln == _CHUNK_HEAD.size + clen + 8 + dlen and start + 9 + ln <= size:
                    best = start if best is None else min(best, start)
                    break
        return best

    def truncated(self, pos: int, partial: bytes | None) -> None:
        lost = "no"
        if partial is not None:
            lost = "an unknown number of"
            try:
                _s, _e, usize, _c, clen = _CHUNK_HEAD.unpack_from(partial, 0)
                comp = partial[_CHUNK_HEAD.size : _CHUNK_HEAD.size + clen].decode("utf-8")
                data = partial[_CHUNK_HEAD.size + clen + 8 :]
                n = _count_messages(self.decompress.partial(comp, data))
                if n:
                    lost = f"at least {n}"
                elif self.whole_messages and usize <= 1 << 32:
                    # a zstd block cannot be decoded in part: estimate from the whole chunks
                    n = round(usize * self.whole_messages / self.whole_bytes)
                    lost = f"about {n}"
            except Exception:  # noqa: BLE001 - a best-effort count
                pass
        if self.last_whole is None:
            t_ns, where = 0, "no whole chunk"
        else:
            t_ns, where = self.last_whole[1], f"last whole chunk #{self.last_whole[0]}"
        self.out.truncated_at_s = t_ns / NS_PER_S
        self.problem(ProblemKind.TRUNCATED, f"truncated at t={_fmt_s(t_ns)} s ({where}); {lost} "
                     f"records lost in the cut record at byte offset {pos} (the file ends at "
                     f"{self.size} bytes)")

    def chunk(self, pos: int, body: bytes) -> bool:
        """Read one chunk record; False if it is corrupt (then resynchronise after it)."""
        i = self.chunk_no.get(pos, self.n_chunks)
        self.n_chunks = i + 1
        self.visited.add(pos)
        t = ""
        try:
            if len(body) >= 16:
                start, end = struct.unpack_from("<QQ", body, 0)
                t = f" (t={_fmt_s(start)}..{_fmt_s(end)} s)"
            start, end, usize, crc, comp, data = _parse_chunk(body)
            raw = self.decompress(comp, data, usize)
            if crc != 0:
                actual = zlib.crc32(raw)
                if actual != crc:
                    raise CRCValidationError(expected=crc, actual=actual, record=None)  # type: ignore[arg-type]
            if len(raw) != usize:
                raise ValueError(f"uncompressed size {len(raw)} != recorded {usize}")
            records = _chunk_records(raw)
        except Exception as e:  # noqa: BLE001 - zstd, CRC, framing: name the chunk, go on
            reason = str(e) or type(e).__name__
            if isinstance(e, CRCValidationError):
                reason = f"CRC mismatch (expected {e.expected:#010x}, got {e.actual:#010x})"
            self.problem(ProblemKind.CORRUPT_CHUNK, f"chunk #{i} at byte offset {pos}{t} is "
                         f"corrupt: {reason}; skipped")
            return False
        self.dispatch(records)
        self.last_whole = (i, end)
        self.whole_messages += len(records)
        self.whole_bytes += usize
        return True

    def loose(self, pos: int, op: int, body: bytes) -> None:
        """A schema, channel or message record outside any chunk."""
        try:
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = _MSG.unpack_from(body, 0)
                self.dispatch([(op, cid, log_time, body[22:])])
            else:
                self.definition(op, body)
        except RecordingError:
            raise
        except Exception as e:  # noqa: BLE001 - a damaged record: name it, go on
            self.problem(ProblemKind.CORRUPT_RECORD, f"record at byte offset {pos} (opcode "
                         f"0x{op:02x}) is unreadable ({e}); skipped")

    def definition(self, op: int, body: bytes) -> None:
        if op == _OP_SCHEMA:
            s = Schema.read(_stream(body))
            self.schemas.setdefault(s.id, (s.name, s.encoding))
        else:
            c = Channel.read(_stream(body))
            self.add_channel(c.id, c.topic, self.schema(c.schema_id), c.message_encoding)

    def dispatch(self, records: list[tuple[int, int, int, bytes]]) -> None:
        handlers = self.handlers
        for op, cid, log_time, data in records:
            if op == _OP_MESSAGE:
                try:
                    h = handlers[cid]
                except KeyError:
                    self.unknown[cid] = self.unknown.get(cid, 0) + 1
                    continue
                if h is not None:
                    try:
                        h(data, log_time)
                    except RecordingError:
                        raise
                    except Exception:  # noqa: BLE001 - a payload that does not parse
                        self.bad_messages += 1
            else:
                try:
                    self.definition(op, data)
                except Exception:  # noqa: BLE001
                    self.bad_messages += 1

    def metadata(self, pos: int, body: bytes) -> None:
        try:
            m = Metadata.read(_stream(body))
        except Exception as e:  # noqa: BLE001
            self.problem(ProblemKind.CORRUPT_RECORD, f"metadata record at byte offset {pos} "
                         f"is unreadable ({e}); skipped")
            return
        if m.name == CHANNEL_METADATA:
            d = m.metadata
            try:
                self.add_channel(int(d["id"]), d["topic"], d["schema"], d["encoding"])
            except (KeyError, ValueError):
                pass
            return
        if m.name == "oatrace" and not self.out.meta:
            self.out.meta = dict(m.metadata)
            major = self.out.meta.get("schema_major")
            if major is not None and not major.isdigit():
                self.problem(ProblemKind.CORRUPT_RECORD, f"metadata schema_major {major!r} is "
                             "not a number; the messages' own versions are checked instead")
            elif major is not None and major != str(SCHEMA_MAJOR):
                raise RecordingError(
                    f"{self.path} was written with oatrace schema major version {major}; this "
                    f"oatrace reads version {SCHEMA_MAJOR}"
                )

    def attachment(self, pos: int, body: bytes) -> None:
        try:
            if len(body) < 4:
                raise ValueError("record too short")
            (crc,) = struct.unpack_from("<I", body, len(body) - 4)
            if crc != 0 and zlib.crc32(body[:-4]) != crc:
                raise ValueError("CRC mismatch")
            a = Attachment.read(_stream(body))
            if a.name == "config.toml" and self.out.config is None:
                self.out.config = a.data.decode("utf-8")
        except Exception as e:  # noqa: BLE001
            self.problem(ProblemKind.CORRUPT_RECORD, f"attachment at byte offset {pos} is "
                         f"unreadable ({e}); skipped")

    def summarise(self) -> None:
        if self.unknown:
            n = sum(self.unknown.values())
            ids = ", ".join(str(c) for c in sorted(self.unknown))
            self.problem(ProblemKind.UNKNOWN_CHANNEL, f"{n} messages on channel id(s) {ids} "
                         "skipped: their channel record was in a lost part of the file")
        if self.bad_messages:
            self.problem(ProblemKind.CORRUPT_MESSAGE, f"{self.bad_messages} message payloads "
                         "do not parse; skipped")
        if not self.out.meta:
            self.problem(ProblemKind.MISSING_META, "no 'oatrace' metadata record (lost or never "
                         "written); meta is empty")
        if self.out.config is None:
            self.problem(ProblemKind.MISSING_CONFIG, "no config.toml attachment (lost or never "
                         "written); config_toml is None")
