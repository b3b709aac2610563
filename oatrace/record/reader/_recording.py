"""The public `Recording`: one run read back from its MCAP file or from typed messages.

`load` decodes the time-series topics straight into columns, each topic whole (the fast
path used by ``oatrace check``; `load_per_message` is the per-message decoder it is
tested against); `iter_messages` returns every oatrace message typed (for ``oatrace
view``); `recording_from_messages` builds the same `Recording` from in-memory messages,
through the same protobuf encoding and column code as `load`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

import pandas as pd

from oatrace.core import RecordingError
from oatrace.record.reader._decode import (
    EVENT_COLS,
    ROBOT_TOPIC,
    SCENARIO_COLS,
    Builder,
    Decoded,
    empty_frame,
    prediction_frame,
    static_handler,
)
from oatrace.record.reader._framing import Handler, ReadProblem, scan_file
from oatrace.trace import (
    Message,
    ModelInfo,
    Prediction,
    SetMessage,
    World,
    encode,
    log_time_ns,
    schema_name,
    topic,
)

__all__ = [
    "McapContents",
    "MissingSeriesError",
    "Recording",
    "iter_messages",
    "load",
    "recording_from_messages",
]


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
    """Robot id -> its model (names, dt, constraints, radius, family params); a model
    recorded without a radius (schema major 1) has the world's ``robot_radius``."""
    world: World | None
    """Environment and every scenario's obstacles (``/world/obstacles``)."""
    sets: dict[str, tuple[SetMessage, ...]]
    """Family -> its sets (ellipsoids today) with certificate data, sorted by index."""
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
            m = ROBOT_TOPIC.match(name)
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
        return prediction_frame(msgs, self.models.get(r))

    def events(self) -> pd.DataFrame:
        """``/events`` (an empty frame with the columns when there is none)."""
        return self.topics.get("/events", empty_frame(EVENT_COLS))

    def scenarios(self) -> pd.DataFrame:
        """``/world/scenario`` switches (an empty frame with the columns when none)."""
        return self.topics.get("/world/scenario", empty_frame(SCENARIO_COLS))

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


def load(path: str | os.PathLike[str]) -> Recording:
    """Read an MCAP recording into a `Recording` (see the module docstring for robustness).

    The time-series topics are decoded whole (`oatrace.record.reader._fastpb`); the
    frames are those of the per-message decoder (`load_per_message`).
    Raises RecordingError for an empty or non-MCAP file or an unknown schema major version.
    """
    return _load(os.fspath(path), fast=True)


def load_per_message(path: str | os.PathLike[str]) -> Recording:
    """`load` with the per-message decoder (protobuf ``FromString`` of every payload):
    the reader before the fast path, kept as its reference (tests, benchmarks)."""
    return _load(os.fspath(path), fast=False)


def _load(p: str, fast: bool) -> Recording:
    builder = Builder(fast=fast)
    scan = scan_file(p, builder.handler, builder.settle)
    return _recording(p, builder.finish(), scan.meta, scan.config, scan.problems,
                      scan.truncated_at_s)


def iter_messages(path: str | os.PathLike[str]) -> McapContents:
    """Every oatrace message of a recording as a typed message, with meta and problems.

    Foxglove visual channels are skipped. Raises like `load`.
    """
    out: list[Message] = []
    scan = scan_file(os.fspath(path), lambda t, s: static_handler(s, t, out.append))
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
    builder = Builder()
    handlers: dict[str, Handler | None] = {}
    for msg in messages:
        t = topic(msg)
        if t in handlers:
            h = handlers[t]
        else:
            h = handlers[t] = builder.handler(t, schema_name(msg))
        if h is not None:
            h(encode(msg).SerializeToString(), log_time_ns(msg))
    return _recording(None, builder.finish(), dict(meta), config_toml, list(problems), None)


def _recording(path: str | None, d: Decoded, meta: dict[str, str], config: str | None,
               problems: list[ReadProblem], truncated_at_s: float | None) -> Recording:
    return Recording(
        path=path, meta=meta, config_toml=config, models=d.models, world=d.world, sets=d.sets,
        topics=d.topics, prediction_messages=d.prediction_messages, problems=tuple(problems),
        truncated_at_s=truncated_at_s, plan_frames=d.plan_frames,
    )  # fmt: skip
