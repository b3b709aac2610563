"""The rerun sink: typed messages -> a rerun recording (.rrd file, live viewer, web viewer).

The only module of oatrace that imports ``rerun``. It consumes the same typed
messages as the MCAP sink, live during a run or replayed from an MCAP file, so the
viewer shows exactly the data that was certified.

Layout of the recording (timeline ``sim_time``, a duration from ``t_ns``):

- ``map/environment``                      box ``lower <= p <= upper`` (static)
- ``map/obstacles/scenario<i>/<name>``     every polytope ``{p : H p <= g}`` (static, faint)
- ``map/active_obstacles``                 the obstacles of the scenario in force (over time)
- ``map/sets/<family>/<index>``            ellipsoid boundaries ``c + chol(P_pp) [cos t, sin t]``
- ``map/active_set``                       the set ``T^family_k`` claimed at each step
- ``map/robot``, ``map/trail``, ``map/prediction``, ``map/start``, ``map/goal``
- ``plots/state/<name>``, ``plots/speed``, ``plots/input/<name>`` (+ ``_lo``, ``_hi``)
- ``plots/membership/k``, ``plots/membership/target_k`` (the paper's Fig. 6)
- ``plots/solver/solve_time_ms``, ``plots/scenario``, ``events``
- visual servoing (seed 001): ``map/discs/<name>`` (obstacle circle and safety circle),
  ``map/landmark``, ``image/current``, ``image/initial``, ``image/desired``,
  ``image/predicted`` (the features along the logged plan), ``plots/vpc/<name>`` (feature
  error, terminal and clearance margins, N_m). The image plane shows (Y, -X): Y to the
  right, X (up in the camera) up.

With several robots the per-robot entities get a ``/<robot>`` suffix
(``map/robot/<robot>``, ``plots/input/<robot>/<name>``, ...).

Time-series messages are buffered in Python lists and sent with ``send_columns``
(one call per entity and flush) — two orders of magnitude faster than one
``log`` call per sample (``benchmarks/bench_rerun.py``). Buffers are flushed every
``flush_every`` messages and at ``close()``, so memory stays bounded on long runs.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray, OatraceError
from oatrace.sets.geometry import ELLIPSE_POINTS, ellipse_2d, polygon_2d
from oatrace.trace import (
    ControllerStep,
    EllipsoidSet,
    Event,
    Features,
    Input,
    Message,
    ModelInfo,
    Prediction,
    RecorderBase,
    RunMeta,
    ScenarioChange,
    State,
    World,
)

TIMELINE = "sim_time"
"""Name of the rerun timeline: simulated time, a duration since t = 0."""

"""Number of points sampled on each ellipse boundary."""

# Colours (RGBA). Obstacles red-ish, sets blue-ish translucent, trail black.
ENVIRONMENT_COLOR = (90, 90, 90, 255)
OBSTACLE_COLOR = (210, 40, 40, 255)
INACTIVE_OBSTACLE_COLOR = (210, 40, 40, 70)
SET_COLOR = (40, 100, 230, 90)
ACTIVE_SET_COLOR = (20, 70, 220, 255)
TRAIL_COLOR = (0, 0, 0, 255)
ROBOT_COLOR = (255, 140, 0, 255)
PREDICTION_COLOR = (30, 160, 60, 255)
START_COLOR = (30, 160, 60, 255)
GOAL_COLOR = (150, 30, 180, 255)
BOUND_COLOR = (150, 150, 150, 255)
DISC_COLOR = (40, 150, 40, 255)
SAFETY_COLOR = (40, 150, 40, 120)
LANDMARK_COLOR = (220, 30, 30, 255)
FEATURE_COLORS = {"current": (30, 90, 220, 255), "initial": (40, 170, 40, 255),
                  "desired": (220, 30, 30, 255)}
VPC_DECISIONS = ("feature_error", "terminal_margin", "clearance_margin", "N_m")
SERIES_COLORS = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
)

_LEVELS = {"info": "INFO", "warning": "WARN", "warn": "WARN", "error": "ERROR", "debug": "DEBUG"}
_SPEED_NAMES = (("vx", "vy"), ("v_x", "v_y"), ("xdot", "ydot"), ("dx", "dy"), ("v",), ("speed",))


def _has_display() -> bool:
    """False on a Linux box without X11/Wayland, where the native viewer cannot start."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def _esc(part: str) -> str:
    return rr.escape_entity_path_part(str(part))


def _ui(points: float) -> rr.components.Radius:
    """A radius in UI points (independent of the map's scale)."""
    return rr.components.Radius.ui_points(points)


def _image_points(S: FloatArray) -> FloatArray:
    """(N_v, 2) display points (Y_j, -X_j) of features S = (X_1, Y_1, ...)."""
    S = np.asarray(S, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([S[:, 1], -S[:, 0]])


def _closed(v: FloatArray) -> FloatArray:
    return np.vstack([v, v[:1]])


def _times(t_ns: Sequence[int]) -> rr.TimeColumn:
    return rr.TimeColumn(
        TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]")
    )


@dataclass
class _RobotBuffer:
    """Buffered time series of one robot (flushed with send_columns)."""

    state_t: list[int] = field(default_factory=list)
    state_z: list[FloatArray] = field(default_factory=list)
    input_t: list[int] = field(default_factory=list)
    input_u: list[FloatArray] = field(default_factory=list)
    input_lo: list[FloatArray] = field(default_factory=list)
    input_hi: list[FloatArray] = field(default_factory=list)
    step_t: list[int] = field(default_factory=list)
    step_k: list[int] = field(default_factory=list)
    step_target_k: list[int] = field(default_factory=list)
    step_solve_ms: list[float] = field(default_factory=list)
    set_t: list[int] = field(default_factory=list)
    set_strips: list[list[FloatArray]] = field(default_factory=list)
    pred_t: list[int] = field(default_factory=list)
    pred_strips: list[list[FloatArray]] = field(default_factory=list)
    trail: list[FloatArray] = field(default_factory=list)  # (rows, 2) blocks, one per flush
    last_set: tuple[str, int] | None = None
    feat_t: list[int] = field(default_factory=list)
    feat_now: list[FloatArray] = field(default_factory=list)
    feat_pred: list[list[FloatArray]] = field(default_factory=list)
    dec_t: list[int] = field(default_factory=list)
    dec: dict[str, list[float]] = field(default_factory=dict)
    feat_seen: bool = False

    def clear(self) -> None:
        """Drop the flushed rows; keep the trail and the last active set."""
        for lst in (
            self.state_t,
            self.state_z,
            self.input_t,
            self.input_u,
            self.input_lo,
            self.input_hi,
            self.step_t,
            self.step_k,
            self.step_target_k,
            self.step_solve_ms,
            self.set_t,
            self.set_strips,
            self.pred_t,
            self.pred_strips,
            self.feat_t,
            self.feat_now,
            self.feat_pred,
            self.dec_t,
        ):
            lst.clear()
        self.dec = {}


class RerunRecorder(RecorderBase):
    """A Recorder writing a rerun recording; an explicit ``rr.RecordingStream``, no global.

    path: the .rrd file to write (None: no file; then spawn or serve_web must be set).
    spawn: also stream to a native viewer started in a separate process (raises
    OatraceError up front on a Linux box without a display).
    serve_web: also host a gRPC server (port 9876) and a web viewer (port 9090)
    connected to it; both live until ``close()``, so keep the process alive to
    keep serving. ``web_uri`` is the gRPC address the viewer reads from.
    flush_every: buffered time-series messages that trigger a ``send_columns`` flush.

    Static messages (ModelInfo, World, EllipsoidSet) are logged static; sinks are
    attached and the blueprint built when the first time-series message arrives
    (or at close), once the model names are known. ``close()`` flushes and
    finishes the file; it is idempotent, and ``with RerunRecorder(...)`` closes on
    exceptions too.
    """

    def __init__(
        self,
        path: str | None,
        *,
        application_id: str = "oatrace",
        spawn: bool = False,
        serve_web: bool = False,
        flush_every: int = 50_000,
    ) -> None:
        if path is None and not spawn and not serve_web:
            raise ValueError("RerunRecorder needs a path, spawn=True or serve_web=True")
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        if spawn and not _has_display():
            raise OatraceError(
                "no display for the native rerun viewer (DISPLAY / WAYLAND_DISPLAY unset): "
                "write the .rrd and open it elsewhere, or serve the web viewer"
            )
        self.path = None if path is None else str(path)
        self.spawn = spawn
        self.serve_web = serve_web
        self.flush_every = flush_every
        self._buffered = 0
        self._handlers = {
            State: self._on_state,
            Input: self._on_input,
            ControllerStep: self._on_step,
            ScenarioChange: self._on_scenario,
            Event: self._on_event,
            Prediction: self._on_prediction,
            Features: self._on_features,
        }
        self.web_uri: str | None = None
        self._rec = rr.RecordingStream(application_id)
        self._meta: RunMeta | None = None
        self._models: dict[str, ModelInfo] = {}
        self._world: World | None = None
        self._obstacle_polys: list[tuple[int, str, FloatArray]] = []  # (scenario, name, loop)
        self._set_strips: dict[tuple[str, int], FloatArray] = {}
        self._pending_static: list[Message] = []
        self._robots: dict[str, _RobotBuffer] = {}
        self._styled: set[str] = set()  # entities whose static styling is logged
        self._multi = False
        self._committed = False
        self._closed = False
        self._t_first: int | None = None
        self._t_last: int | None = None
        self._scenario: int | None = None
        self._scen_t: list[int] = []
        self._scen_v: list[int] = []
        self._scen_last_t = 0
        self._active_obs_t: list[int] = []
        self._active_obs_s: list[int] = []
        self._event_t: list[int] = []
        self._event_text: list[str] = []
        self._event_level: list[str] = []

    # -- Recorder protocol ------------------------------------------------------------

    def open(self, meta: RunMeta) -> None:
        self._meta = meta

    def write(self, msg: Message) -> None:
        if self._closed:
            raise RuntimeError("write after close")
        handler = self._handlers.get(type(msg))
        if handler is None:
            if isinstance(msg, (ModelInfo, World, EllipsoidSet)):
                if self._committed:
                    self._log_static(msg)
                else:
                    self._pending_static.append(msg)
                return
            raise TypeError(f"RerunRecorder cannot record {type(msg).__name__}")
        if not self._committed:
            self._commit()
        t = int(msg.t_ns)
        if self._t_first is None:
            self._t_first = self._t_last = t
        elif t > self._t_last:
            self._t_last = t
        handler(t, msg)
        self._buffered += 1
        if self._buffered >= self.flush_every:
            self._flush()

    def _on_state(self, t: int, msg: State) -> None:
        b = self._buf(msg.robot)
        b.state_t.append(t)
        b.state_z.append(msg.z)

    def _on_input(self, t: int, msg: Input) -> None:
        b = self._buf(msg.robot)
        b.input_t.append(t)
        b.input_u.append(msg.u)
        b.input_lo.append(msg.lower)
        b.input_hi.append(msg.upper)

    def _on_event(self, t: int, msg: Event) -> None:
        self._event_t.append(t)
        self._event_text.append(f"[{msg.kind}] {msg.text}" if msg.kind else msg.text)
        self._event_level.append(_LEVELS.get(msg.level.lower(), msg.level.upper() or "INFO"))

    def _on_prediction(self, t: int, msg: Prediction) -> None:
        b = self._buf(msg.robot)
        X = np.atleast_2d(np.asarray(msg.states, dtype=np.float64))
        idx = self._pos_index(msg.robot)
        b.pred_t.append(t)
        b.pred_strips.append([X[:, idx]] if X.shape[0] > 1 and X.shape[1] > max(idx) else [])

    def _on_features(self, t: int, msg: Features) -> None:
        b = self._buf(msg.robot)
        if not b.feat_seen:  # initial and desired features: static, once
            b.feat_seen = True
            for kind, S in (("initial", msg.current), ("desired", msg.desired)):
                self._rec.log(
                    self._path(f"image/{kind}", msg.robot),
                    rr.Points2D(_image_points(S), colors=[FEATURE_COLORS[kind]], radii=_ui(5.0),
                                labels=[f"{kind} {j + 1}" for j in range(len(S) // 2)]),
                    static=True,
                )
        b.feat_t.append(t)
        b.feat_now.append(_image_points(msg.current))
        P = np.asarray(msg.predicted, dtype=np.float64)
        strips: list[FloatArray] = []
        if P.ndim == 2 and P.shape[0] >= 1 and P.shape[1] == len(msg.current):
            full = np.vstack([np.asarray(msg.current, np.float64)[None, :], P])
            strips = [_image_points(full[:, 2 * j : 2 * j + 2].ravel())
                      for j in range(P.shape[1] // 2)]
        b.feat_pred.append(strips)

    def flush(self) -> None:
        """Send everything buffered so far (time series, trail) to the sinks; keep recording."""
        if not self._committed:
            self._commit()
        self._finish_scenarios()
        self._flush()
        for robot, b in self._robots.items():
            trail = np.vstack(b.trail) if b.trail else np.zeros((0, 2))
            if trail.shape[0] >= 2:
                self._rec.log(
                    self._path("map/trail", robot),
                    rr.LineStrips2D([trail], colors=[TRAIL_COLOR], radii=_ui(1.0)),
                    static=True,
                )
        self._rec.flush()

    def close(self) -> None:
        """Flush and finish the outputs (the .rrd footer); idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            self._rec.disconnect()

    # -- buffering helpers --------------------------------------------------------------

    def _buf(self, robot: str) -> _RobotBuffer:
        b = self._robots.get(robot)
        if b is None:
            b = self._robots[robot] = _RobotBuffer()
        return b

    def _path(self, base: str, robot: str) -> str:
        return f"{base}/{_esc(robot)}" if self._multi else base

    def _pos_index(self, robot: str) -> list[int]:
        m = self._models.get(robot)
        if m is not None and len(m.position_index) >= 2:
            return [int(m.position_index[0]), int(m.position_index[1])]
        return [0, 1]

    def _set_index(self) -> list[int]:
        """Position block of the sets: the first model's position_index, default (0, 1)."""
        return self._pos_index(next(iter(self._models))) if self._models else [0, 1]

    def _on_step(self, t: int, msg: ControllerStep) -> None:
        b = self._buf(msg.robot)
        b.step_t.append(t)
        b.step_k.append(int(msg.k))
        b.step_target_k.append(int(msg.target_k))
        b.step_solve_ms.append(1e3 * float(msg.stats.solve_time_s))
        key = (msg.family, int(msg.k))
        if key != b.last_set:
            b.last_set = key
            strip = self._set_strips.get(key)
            b.set_t.append(t)
            b.set_strips.append([] if strip is None else [strip])
        if self._scenario is None:
            self._start_scenario(int(msg.scenario))
        if any(n in msg.decision for n in VPC_DECISIONS):
            b.dec_t.append(t)
            for n in VPC_DECISIONS:
                v = msg.decision.get(n)
                b.dec.setdefault(n, []).append(
                    float(np.asarray(v).ravel()[0]) if v is not None and np.size(v) else np.nan
                )

    def _start_scenario(self, s: int) -> None:
        t0 = 0 if self._t_first is None else self._t_first
        self._scenario = s
        self._scen_t.append(t0)
        self._scen_v.append(s)
        self._scen_last_t = t0
        self._active_obs_t.append(t0)
        self._active_obs_s.append(s)

    def _on_scenario(self, t: int, msg: ScenarioChange) -> None:
        if self._scenario is None:
            self._start_scenario(int(msg.previous))
        self._scen_last_t = t
        self._scen_t += [t, t]
        self._scen_v += [self._scenario, int(msg.scenario)]
        self._scenario = int(msg.scenario)
        self._active_obs_t.append(t)
        self._active_obs_s.append(int(msg.scenario))

    def _finish_scenarios(self) -> None:
        if self._scenario is None and self._world is not None and self._world.scenarios:
            self._start_scenario(int(self._world.scenarios[0]))
        if (
            self._scenario is not None
            and self._t_last is not None
            and self._scen_last_t < self._t_last
        ):
            self._scen_t.append(self._t_last)
            self._scen_v.append(self._scenario)
            self._scen_last_t = self._t_last

    # -- static data ------------------------------------------------------------------------

    def _commit(self) -> None:
        """Attach the sinks (with the blueprint) and log the buffered static messages."""
        if self._committed:
            return
        self._committed = True
        self._multi = len(self._models_in(self._pending_static)) > 1
        for m in self._pending_static:
            if isinstance(m, ModelInfo):
                self._models[m.robot] = m
        sinks: list = []
        if self.path is not None:
            sinks.append(rr.FileSink(self.path))
        if self.spawn:
            rr.spawn(connect=False, recording=self._rec)
            sinks.append(rr.GrpcSink())
        server = None
        if self.serve_web:
            server = rr.GrpcServerSink()
            sinks.append(server)
        self._rec.set_sinks(*sinks, default_blueprint=self.blueprint())
        if server is not None:
            # the server binds every interface; a local browser connects to the loopback
            self.web_uri = server.uri.replace("://0.0.0.0:", "://127.0.0.1:")
            rr.serve_web_viewer(connect_to=self.web_uri)
        if self._meta is not None:
            meta = self._meta
            self._rec.send_recording_name(meta.experiment or "oatrace")
            self._rec.send_property(
                "oatrace",
                rr.AnyValues(
                    experiment=meta.experiment,
                    seed=str(meta.seed),
                    config_hash=meta.config_hash,
                    description=meta.description,
                    **{k: str(v) for k, v in meta.extra.items() if k.isidentifier()},
                ),
            )
        pending, self._pending_static = self._pending_static, []
        # World and models first: sets need the position index.
        pending.sort(
            key=lambda m: 0 if isinstance(m, ModelInfo) else 1 if isinstance(m, World) else 2
        )
        for m in pending:
            self._log_static(m)

    @staticmethod
    def _models_in(msgs: list[Message]) -> set[str]:
        return {m.robot for m in msgs if isinstance(m, ModelInfo)}

    def _log_static(self, msg: Message) -> None:
        rec = self._rec
        if isinstance(msg, ModelInfo):
            self._models[msg.robot] = msg
            lm = msg.extra.get("landmark")
            if lm is not None and np.size(lm) >= 3:
                L = np.asarray(lm, dtype=np.float64).reshape(-1, 3)
                rec.log(
                    "map/landmark",
                    rr.Points2D(L[:, :2], colors=[LANDMARK_COLOR], radii=_ui(4.0)),
                    static=True,
                )
            goal = msg.extra.get("goal.camera")
            if goal is not None and np.size(goal) == 3:
                g = np.asarray(goal, dtype=np.float64).ravel()
                rec.log(
                    "map/goal_camera",
                    rr.Arrows2D(origins=[g[:2]], vectors=[0.5 * np.array([np.cos(g[2]),
                                                                          np.sin(g[2])])],
                                colors=[GOAL_COLOR], labels=["goal camera"]),
                    static=True,
                )
        elif isinstance(msg, World):
            self._world = msg
            lo = np.asarray(msg.lower, dtype=np.float64).reshape(-1)
            hi = np.asarray(msg.upper, dtype=np.float64).reshape(-1)
            if lo.size >= 2 and hi.size >= 2:
                box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
                rec.log(
                    "map/environment",
                    rr.LineStrips2D([_closed(box)], colors=[ENVIRONMENT_COLOR], radii=_ui(1.5)),
                    static=True,
                )
            self._obstacle_polys = []
            for ob in msg.obstacles:
                v = polygon_2d(ob.H, ob.g, msg.lower, msg.upper)
                if v is None:
                    continue
                self._obstacle_polys.append((int(ob.scenario), ob.name, _closed(v)))
                rec.log(
                    f"map/obstacles/scenario{int(ob.scenario)}/{_esc(ob.name)}",
                    rr.LineStrips2D(
                        [_closed(v)],
                        colors=[INACTIVE_OBSTACLE_COLOR],
                        radii=_ui(1.0),
                        labels=[ob.name],
                    ),
                    static=True,
                )
            for d in msg.discs:
                c = np.asarray(d.center, dtype=np.float64).reshape(-1)[:2]
                tt = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_POINTS)
                circle = np.column_stack([np.cos(tt), np.sin(tt)])
                rec.log(
                    f"map/discs/{_esc(d.name)}/obstacle",
                    rr.LineStrips2D([c + d.radius * circle], colors=[DISC_COLOR], radii=_ui(2.0),
                                    labels=[d.name]),
                    static=True,
                )
                if d.safety_radius > 0:
                    rec.log(
                        f"map/discs/{_esc(d.name)}/safety",
                        rr.LineStrips2D([c + d.safety_radius * circle], colors=[SAFETY_COLOR],
                                        radii=_ui(1.0)),
                        static=True,
                    )
            for name, p, color in (
                ("start", msg.start, START_COLOR),
                ("goal", msg.goal, GOAL_COLOR),
            ):
                p = np.asarray(p, dtype=np.float64).reshape(-1)
                if p.size >= 2:
                    rec.log(
                        f"map/{name}",
                        rr.Points2D([p[:2]], colors=[color], radii=_ui(5.0), labels=[name]),
                        static=True,
                    )
        elif isinstance(msg, EllipsoidSet):
            key = (msg.family, int(msg.index))
            strip = ellipse_2d(msg.center, msg.P, self._set_index())
            if strip is None:
                return
            self._set_strips[key] = strip
            rec.log(
                f"map/sets/{_esc(msg.family)}/{int(msg.index)}",
                rr.LineStrips2D([strip], colors=[SET_COLOR], radii=_ui(0.75)),
                static=True,
            )

    def _obstacle_strips(self, scenario: int) -> tuple[list[FloatArray], list[str]]:
        rows = [(v, name) for s, name, v in self._obstacle_polys if s == scenario]
        return [v for v, _ in rows], [name for _, name in rows]

    # -- flushing time series -----------------------------------------------------------

    def _once(self, entity: str, archetype: rr.AsComponents) -> None:
        """Log the static styling of ``entity`` the first time it receives data."""
        if entity not in self._styled:
            self._styled.add(entity)
            self._rec.log(entity, archetype, static=True)

    def _scalars(
        self,
        entity: str,
        t: Sequence[int],
        values: FloatArray,
        *,
        name: str,
        color: Sequence[int],
        width: float = 1.5,
    ) -> None:
        self._once(entity, rr.SeriesLines(colors=[color], names=[name], widths=[width]))
        self._rec.send_columns(
            entity,
            indexes=[_times(t)],
            columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)),
        )

    def _strips(
        self,
        entity: str,
        t: Sequence[int],
        rows: Sequence[Sequence[FloatArray]],
        *,
        color: Sequence[int],
        width: float,
        labels: Sequence[Sequence[str]] | None = None,
    ) -> None:
        """One row per time: a batch of strips (possibly empty: nothing drawn then)."""
        self._once(entity, rr.LineStrips2D.from_fields(colors=[color], radii=_ui(width)))
        flat = [s for row in rows for s in row]
        lengths = [len(row) for row in rows]
        if labels is not None:
            flat_labels = [x for row in labels for x in row]
            cols = rr.LineStrips2D.columns(strips=flat, labels=flat_labels)
        else:
            cols = rr.LineStrips2D.columns(strips=flat)
        self._rec.send_columns(entity, indexes=[_times(t)], columns=cols.partition(lengths))

    def _names(self, robot: str, kind: str, n: int) -> list[str]:
        m = self._models.get(robot)
        names = list(m.state_names if kind == "state" else m.input_names) if m is not None else []
        prefix = "z" if kind == "state" else "u"
        return [names[i] if i < len(names) else f"{prefix}{i}" for i in range(n)]

    def _speed(self, robot: str, Z: FloatArray) -> FloatArray | None:
        names = self._names(robot, "state", Z.shape[1])
        for combo in _SPEED_NAMES:
            if all(c in names for c in combo):
                cols = Z[:, [names.index(c) for c in combo]]
                return np.abs(cols[:, 0]) if len(combo) == 1 else np.linalg.norm(cols, axis=1)
        return None

    def _bounds(self, robot: str, B: FloatArray, i: int, which: int) -> FloatArray | None:
        """Column i of the recorded bounds, else the model's constant bound; None if unbounded."""
        if B.ndim == 2 and B.shape[1] > i:
            col = B[:, i]
        else:
            m = self._models.get(robot)
            box = None if m is None else (m.u_lower, m.u_upper)[which]
            if box is None or np.size(box) <= i:
                return None
            col = np.full(B.shape[0], float(np.asarray(box).reshape(-1)[i]))
        return np.where(np.isfinite(col), col, np.nan) if np.isfinite(col).any() else None

    def _flush_robot(self, robot: str, b: _RobotBuffer) -> None:
        if b.state_t:
            Z = np.vstack(b.state_z)
            base = self._path("plots/state", robot)
            for i, name in enumerate(self._names(robot, "state", Z.shape[1])):
                color = SERIES_COLORS[i % len(SERIES_COLORS)]
                self._scalars(f"{base}/{_esc(name)}", b.state_t, Z[:, i], name=name, color=color)
            speed = self._speed(robot, Z)
            if speed is not None:
                entity = self._path("plots/speed", robot)
                self._scalars(entity, b.state_t, speed, name="speed", color=SERIES_COLORS[0])
            idx = self._pos_index(robot)
            if Z.shape[1] > max(idx):
                b.trail.append(Z[:, idx])
                entity = self._path("map/robot", robot)
                radius = self._world.robot_radius if self._world is not None else 0.0
                self._once(
                    entity,
                    rr.Points2D.from_fields(
                        colors=[ROBOT_COLOR],
                        radii=[radius] if radius > 0 else _ui(5.0),
                        labels=[robot] if self._multi else None,
                    ),
                )
                self._rec.send_columns(
                    entity,
                    indexes=[_times(b.state_t)],
                    columns=rr.Points2D.columns(positions=Z[:, idx]),
                )
        if b.input_t:
            U = np.vstack(b.input_u)
            LO, HI = np.vstack(b.input_lo), np.vstack(b.input_hi)
            base = self._path("plots/input", robot)
            for i, name in enumerate(self._names(robot, "input", U.shape[1])):
                color = SERIES_COLORS[i % len(SERIES_COLORS)]
                entity = f"{base}/{_esc(name)}"
                self._scalars(entity, b.input_t, U[:, i], name=name, color=color)
                for which, (suffix, B) in enumerate((("_lo", LO), ("_hi", HI))):
                    col = self._bounds(robot, B, i, which)
                    if col is not None:
                        bound_color = (*color[:3], 150)
                        self._scalars(
                            entity + suffix,
                            b.input_t,
                            col,
                            name=name + suffix,
                            color=bound_color,
                            width=1.0,
                        )
        if b.step_t:
            self._scalars(
                self._path("plots/membership/k", robot),
                b.step_t,
                np.asarray(b.step_k, dtype=np.float64),
                name="k",
                color=SERIES_COLORS[0],
                width=2.0,
            )
            self._scalars(
                self._path("plots/membership/target_k", robot),
                b.step_t,
                np.asarray(b.step_target_k, dtype=np.float64),
                name="target k",
                color=BOUND_COLOR,
                width=1.0,
            )
            self._scalars(
                self._path("plots/solver/solve_time_ms", robot),
                b.step_t,
                np.asarray(b.step_solve_ms),
                name="solve time [ms]",
                color=SERIES_COLORS[3],
            )
        if b.set_t:
            entity = self._path("map/active_set", robot)
            self._strips(entity, b.set_t, b.set_strips, color=ACTIVE_SET_COLOR, width=2.0)
        if b.pred_t:
            entity = self._path("map/prediction", robot)
            self._strips(entity, b.pred_t, b.pred_strips, color=PREDICTION_COLOR, width=1.5)
        if b.feat_t:
            entity = self._path("image/current", robot)
            self._once(entity, rr.Points2D.from_fields(colors=[FEATURE_COLORS["current"]],
                                                       radii=_ui(4.0)))
            flat = np.vstack(b.feat_now)
            self._rec.send_columns(
                entity, indexes=[_times(b.feat_t)],
                columns=rr.Points2D.columns(positions=flat).partition(
                    [len(x) for x in b.feat_now]),
            )
            self._strips(self._path("image/predicted", robot), b.feat_t, b.feat_pred,
                         color=PREDICTION_COLOR, width=1.0)
        if b.dec_t:
            for i, (n, vals) in enumerate(b.dec.items()):
                self._scalars(self._path(f"plots/vpc/{n}", robot), b.dec_t, np.asarray(vals),
                              name=n, color=SERIES_COLORS[i % len(SERIES_COLORS)])
        b.clear()

    def _flush(self) -> None:
        self._buffered = 0
        for robot, b in self._robots.items():
            self._flush_robot(robot, b)
        self._flush_shared()

    def _flush_shared(self) -> None:
        if self._scen_t:
            scen = np.asarray(self._scen_v, dtype=np.float64)
            self._scalars(
                "plots/scenario",
                self._scen_t,
                scen,
                name="scenario",
                color=SERIES_COLORS[4],
                width=2.0,
            )
        if self._active_obs_t:
            rows, labels = zip(*(self._obstacle_strips(s) for s in self._active_obs_s), strict=True)
            self._strips(
                "map/active_obstacles",
                self._active_obs_t,
                rows,
                color=OBSTACLE_COLOR,
                width=2.0,
                labels=labels,
            )
        if self._event_t:
            self._rec.send_columns(
                "events",
                indexes=[_times(self._event_t)],
                columns=rr.TextLog.columns(text=self._event_text, level=self._event_level),
            )
        self._scen_t, self._scen_v, self._active_obs_t, self._active_obs_s = [], [], [], []
        self._event_t, self._event_text, self._event_level = [], [], []

    # -- blueprint ------------------------------------------------------------------------

    def blueprint(self) -> rrb.Blueprint:
        """The layout saved into the file: the map on the left, time series on the right."""
        bounds = None
        world = self._world or next((m for m in self._pending_static if isinstance(m, World)), None)
        if world is not None:
            lo = np.asarray(world.lower, dtype=np.float64).reshape(-1)
            hi = np.asarray(world.upper, dtype=np.float64).reshape(-1)
            if lo.size >= 2 and hi.size >= 2 and np.all(np.isfinite(np.r_[lo[:2], hi[:2]])):
                pad = 0.05 * float(np.max(hi[:2] - lo[:2]))
                bounds = rrb.VisualBounds2D(
                    x_range=[lo[0] - pad, hi[0] + pad], y_range=[lo[1] - pad, hi[1] + pad]
                )
        has_speed = any(
            all(c in m.state_names for c in combo)
            for m in self._models.values()
            for combo in _SPEED_NAMES
        )
        right: list[rrb.View | rrb.Container] = [
            rrb.TimeSeriesView(name="Inputs and bounds", origin="/plots/input"),
            rrb.TimeSeriesView(name="Set membership index k (Fig. 6)", origin="/plots/membership"),
            rrb.TimeSeriesView(name="Solver time [ms]", origin="/plots/solver"),
        ]
        if has_speed:
            right.append(rrb.TimeSeriesView(name="Speed", origin="/plots/speed"))
        if any("landmark" in m.extra for m in self._models.values()):
            right.insert(0, rrb.Spatial2DView(name="Image plane (Y, -X)", origin="/image"))
            right.insert(2, rrb.TimeSeriesView(name="VPC: error, margins, N_m",
                                               origin="/plots/vpc"))
        right.append(
            rrb.Tabs(
                rrb.TimeSeriesView(name="State", origin="/plots/state"),
                rrb.TimeSeriesView(name="Scenario", origin="/plots/scenario"),
                rrb.TextLogView(name="Events", origin="/events"),
            )
        )
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial2DView(name="Map", origin="/map", visual_bounds=bounds),
                rrb.Vertical(*right),
                column_shares=[3, 2],
            ),
            rrb.TimePanel(timeline=TIMELINE),
            collapse_panels=False,
        )


__all__ = ["ELLIPSE_POINTS", "TIMELINE", "RerunRecorder", "ellipse_2d", "polygon_2d"]
