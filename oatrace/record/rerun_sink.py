"""The rerun sink: typed messages -> a rerun recording (.rrd file, live viewer, web viewer).

The only module of oatrace, with its views (`oatrace.record.rerun_views`), that imports
``rerun``. It consumes the same typed messages as the MCAP sink, live during a run or
replayed from an MCAP file, so the viewer shows exactly the data that was certified.

This module is the generic part; what belongs to one controller family (its entities,
archetypes and panels) is in that family's view, chosen by the recording's family
(``RunMeta.extra["controller"]``) from `rerun_views.FAMILY_VIEWS`. A family without a
view gets the generic view only, and an ``events`` entry saying so.

Generic layout (timeline ``sim_time``, a duration from ``t_ns``; the rules every view
follows are in `rerun_views._base`):

- ``map``                                   ``ViewCoordinates.RUB``: the map is y-up [m]
- ``map/environment``                       box ``lower <= p <= upper`` (static)
- ``map/obstacles``                         the obstacles of the scenario in force, over time:
  polytopes ``{p : H p <= g}`` and discs, one strip each, labelled, coloured by scenario
- ``map/safety``                            the safety circles of those discs
- ``map/active_set``                        the set ``(family, k)`` each step claims, in the
  colour of its family's kind, when the family's view drew its outline
- ``map/trail``                             the path travelled so far (grows with time)
- ``map/robot``, ``map/prediction``, ``map/start``, ``map/goal``
- ``plots/state/<name>``, ``plots/speed``, ``plots/input/<name>`` (+ ``_lo``, ``_hi``)
- ``plots/membership/k``, ``plots/membership/target_k`` (families that claim a set index)
- ``plots/solver/solve_time_ms``, ``plots/scenario``, ``events``

With several robots the per-robot entities get a ``/<robot>`` suffix
(``map/robot/<robot>``, ``plots/input/<robot>/<name>``, ...). The layout (blueprint):
the map on the left (or the family's main panel, the map then heading the right column),
on the right one panel per unit of the inputs, the family's panels and tabs of the states
(one per unit, the family's view naming the units), speed, solver time, scenario and
events; side panels collapsed; every time series over the whole run.

Time-series messages are buffered in Python lists and sent with ``send_columns``
(one call per entity and flush) — two orders of magnitude faster than one
``log`` call per sample (``benchmarks/bench_rerun.py``). Buffers are flushed every
``flush_every`` messages and at ``close()``, so memory stays bounded on long runs.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray, OatraceError
from oatrace.record.rerun_views import Canvas, FamilyView, view_class
from oatrace.record.rerun_views._base import (
    BOUND_COLOR,
    DISC_COLOR,
    DRAW_ORDER,
    ENVIRONMENT_COLOR,
    GOAL_COLOR,
    PREDICTION_COLOR,
    ROBOT_COLOR,
    SAFETY_COLOR,
    SERIES_COLORS,
    START_COLOR,
    TIMELINE,
    TRAIL_COLOR,
    by_unit,
    circle,
    closed,
    esc,
    plane_view,
    time_series,
    times,
    trail_rows,
    ui,
)
from oatrace.sets.geometry import ELLIPSE_POINTS, ellipse_2d, polygon_2d
from oatrace.trace import (
    ControllerStep,
    EllipsoidSet,
    Event,
    Features,
    Input,
    Message,
    ModelInfo,
    PolynomialSet,
    PolytopeSet,
    Prediction,
    RecorderBase,
    RunMeta,
    ScenarioChange,
    State,
    World,
)
from oatrace.trace import palette as pal

_LEVELS = {"info": "INFO", "warning": "WARN", "warn": "WARN", "error": "ERROR", "debug": "DEBUG"}
_SPEED_NAMES = (("vx", "vy"), ("v_x", "v_y"), ("xdot", "ydot"), ("dx", "dy"), ("v",), ("speed",))


def _has_display() -> bool:
    """False on a Linux box without X11/Wayland, where the native viewer cannot start."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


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
    set_key: list[tuple[str, int]] = field(default_factory=list)
    pred_t: list[int] = field(default_factory=list)
    pred_strips: list[list[FloatArray]] = field(default_factory=list)
    trail: list[FloatArray] = field(default_factory=list)  # (rows, 2) blocks, one per flush
    trail_n: int = 0  # samples of the trail already sent
    last_set: tuple[str, int] | None = None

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
            self.set_key,
            self.pred_t,
            self.pred_strips,
        ):
            lst.clear()


_Timed = State | Input | ControllerStep | ScenarioChange | Event | Prediction | Features
"""The messages a `RerunRecorder` logs at their ``t_ns`` (the rest are static)."""


@dataclass(frozen=True)
class _Obstacles:
    """What ``map/obstacles`` and ``map/safety`` draw while one scenario is in force."""

    strips: list[FloatArray] = field(default_factory=list)
    colors: list[tuple[int, int, int, int]] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    safety: list[FloatArray] = field(default_factory=list)


class RerunRecorder(RecorderBase):
    """A Recorder writing a rerun recording; an explicit ``rr.RecordingStream``, no global.

    path: the .rrd file to write (None: no file; then spawn must be set).
    spawn: also stream to a native viewer started in a separate process (raises
    OatraceError up front on a Linux box without a display). The web viewer serves a
    written .rrd (`oatrace.record.view`): rerun's in-process servers bind every interface.
    flush_every: buffered time-series messages that trigger a ``send_columns`` flush.

    Static messages (ModelInfo, World, EllipsoidSet) are logged static; sinks are
    attached, the family's view chosen (``meta.extra["controller"]`` given to ``open``)
    and the blueprint built when the first time-series message arrives (or at close),
    once the model names are known. ``close()`` flushes and finishes the file; it is
    idempotent, and ``with RerunRecorder(...)`` closes on exceptions too.
    """

    def __init__(
        self,
        path: str | None,
        *,
        application_id: str = "oatrace",
        spawn: bool = False,
        flush_every: int = 50_000,
    ) -> None:
        if path is None and not spawn:
            raise ValueError("RerunRecorder needs a path or spawn=True")
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        if spawn and not _has_display():
            raise OatraceError(
                "no display for the native rerun viewer (DISPLAY / WAYLAND_DISPLAY unset): "
                "write the .rrd and open it elsewhere, or serve the web viewer"
            )
        self.path = None if path is None else str(path)
        self.spawn = spawn
        self.flush_every = flush_every
        self._buffered = 0
        self._rec = rr.RecordingStream(application_id)
        self._canvas = Canvas(self._rec)
        self._view = FamilyView(self._canvas)
        self._meta: RunMeta | None = None
        self._obstacles: dict[int, _Obstacles] = {}  # scenario -> what it draws
        self._pending_static: list[Message] = []
        self._robots: dict[str, _RobotBuffer] = {}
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
        if isinstance(msg, ModelInfo | World | EllipsoidSet):
            if self._committed:
                self._log_static(msg)
            else:
                self._pending_static.append(msg)
            return
        if isinstance(msg, PolytopeSet | PolynomialSet):
            return  # not drawn yet (only ellipsoid sets are); the checker reads them
        if not isinstance(msg, _Timed):
            raise TypeError(f"RerunRecorder cannot record {type(msg).__name__}")
        if not self._committed:
            self._commit()
        t = int(msg.t_ns)
        if self._t_first is None or self._t_last is None:
            self._t_first = self._t_last = t
        elif t > self._t_last:
            self._t_last = t
        self._handle(t, msg)
        self._buffered += 1
        if self._buffered >= self.flush_every:
            self._flush()

    def _handle(self, t: int, msg: _Timed) -> None:
        match msg:
            case State():
                self._on_state(t, msg)
            case Input():
                self._on_input(t, msg)
            case ControllerStep():
                self._on_step(t, msg)
            case ScenarioChange():
                self._on_scenario(t, msg)
            case Event():
                self._on_event(t, msg)
            case Prediction():
                self._on_prediction(t, msg)
            case Features():
                self._on_features(t, msg)

    def _on_state(self, t: int, msg: State) -> None:
        b = self._buf(msg.robot)
        b.state_t.append(t)
        b.state_z.append(msg.z)
        self._view.state(t, msg)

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
        idx = self._canvas.pos_index(msg.robot)
        b.pred_t.append(t)
        b.pred_strips.append([X[:, idx]] if X.shape[0] > 1 and X.shape[1] > max(idx) else [])

    def _on_features(self, t: int, msg: Features) -> None:
        self._view.features(t, msg)

    def flush(self) -> None:
        """Send everything buffered so far to the sinks; keep recording."""
        if not self._committed:
            self._commit()
        self._finish_scenarios()
        self._flush()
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

    def _on_step(self, t: int, msg: ControllerStep) -> None:
        b = self._buf(msg.robot)
        b.step_t.append(t)
        b.step_k.append(int(msg.k))
        b.step_target_k.append(int(msg.target_k))
        b.step_solve_ms.append(1e3 * float(msg.stats.solve_time_s))
        key = (msg.family, int(msg.k))
        if key != b.last_set:
            b.last_set = key
            b.set_t.append(t)
            b.set_key.append(key)
        if self._scenario is None:
            self._start_scenario(int(msg.scenario))
        self._view.step(t, msg)

    def _start_scenario(self, s: int) -> None:
        t0 = 0 if self._t_first is None else self._t_first
        self._scenario = s
        self._scen_t.append(t0)
        self._scen_v.append(s)
        self._scen_last_t = t0
        self._active_obs_t.append(t0)
        self._active_obs_s.append(s)

    def _on_scenario(self, t: int, msg: ScenarioChange) -> None:
        previous = self._scenario
        if previous is None:
            if int(msg.previous) < 0:  # the initial scenario, announced at the start
                self._start_scenario(int(msg.scenario))
                return
            previous = int(msg.previous)
            self._start_scenario(previous)
        self._scen_last_t = t
        self._scen_t += [t, t]
        self._scen_v += [previous, int(msg.scenario)]
        self._scenario = int(msg.scenario)
        self._active_obs_t.append(t)
        self._active_obs_s.append(int(msg.scenario))

    def _finish_scenarios(self) -> None:
        world = self._canvas.world
        if self._scenario is None and world is not None and world.scenarios:
            self._start_scenario(int(world.scenarios[0]))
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
        self._canvas.multi = len(self._models_in(self._pending_static)) > 1
        for m in self._pending_static:
            if isinstance(m, ModelInfo):
                self._canvas.models[m.robot] = m
        self._choose_view()
        sinks: list = []
        if self.path is not None:
            sinks.append(rr.FileSink(self.path))
        if self.spawn:
            rr.spawn(connect=False, recording=self._rec)
            sinks.append(rr.GrpcSink())
        self._rec.set_sinks(*sinks, default_blueprint=self.blueprint())
        if self._meta is not None:
            meta = self._meta
            self._rec.send_recording_name(meta.experiment or "oatrace")
            self._rec.send_property(
                "oatrace",
                rr.AnyValues(
                    drop_untyped_nones=True,
                    experiment=meta.experiment,
                    seed=str(meta.seed),
                    config_hash=meta.config_hash,
                    description=meta.description,
                    **{k: str(v) for k, v in meta.extra.items()
                       if k.isidentifier() and k != "drop_untyped_nones"},
                ),
            )
        pending, self._pending_static = self._pending_static, []
        # World and models first: sets need the position index and the family kinds.
        pending.sort(
            key=lambda m: 0 if isinstance(m, ModelInfo) else 1 if isinstance(m, World) else 2
        )
        for m in pending:
            self._log_static(m)

    def _choose_view(self) -> None:
        """The view of the recording's family; the generic one (and an event) if none."""
        family = "" if self._meta is None else str(self._meta.extra.get("controller", ""))
        cls = view_class(family)
        if cls is not None:
            self._view = cls(self._canvas)
            return
        self._event_t.append(0)
        self._event_text.append(
            f"[view] no rerun view for controller family {family!r}: generic view only"
        )
        self._event_level.append("WARN")

    @staticmethod
    def _models_in(msgs: list[Message]) -> set[str]:
        return {m.robot for m in msgs if isinstance(m, ModelInfo)}

    def _log_static(self, msg: Message) -> None:
        if isinstance(msg, ModelInfo):
            self._canvas.models[msg.robot] = msg
        elif isinstance(msg, World):
            self._log_world(msg)
        self._view.static(msg)

    def _log_world(self, msg: World) -> None:
        rec = self._rec
        self._canvas.world = msg
        rec.log("map", rr.ViewCoordinates.RUB, static=True)  # x right, y up
        lo = np.asarray(msg.lower, dtype=np.float64).reshape(-1)
        hi = np.asarray(msg.upper, dtype=np.float64).reshape(-1)
        if lo.size >= 2 and hi.size >= 2:
            box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
            rec.log(
                "map/environment",
                rr.LineStrips2D([closed(box)], colors=[ENVIRONMENT_COLOR], radii=ui(1.5),
                                draw_order=DRAW_ORDER["environment"]),
                static=True,
            )
        scenarios = list(msg.scenarios)

        def color(s: int) -> tuple[int, int, int, int]:
            i = scenarios.index(s) if s in scenarios else 0
            return pal.rgba255(pal.SCENARIO_COLORS[i % len(pal.SCENARIO_COLORS)])

        self._obstacles = {}
        for ob in msg.obstacles:
            v = polygon_2d(ob.H, ob.g, msg.lower, msg.upper)
            if v is None:
                continue
            o = self._obstacles.setdefault(int(ob.scenario), _Obstacles())
            o.strips.append(closed(v))
            o.colors.append(color(int(ob.scenario)))
            o.labels.append(ob.name)
        for d in msg.discs:
            o = self._obstacles.setdefault(int(d.scenario), _Obstacles())
            o.strips.append(circle(d.center, d.radius, ELLIPSE_POINTS))
            o.colors.append(DISC_COLOR)
            o.labels.append(d.name)
            if d.safety_radius > 0:
                o.safety.append(circle(d.center, d.safety_radius, ELLIPSE_POINTS))
        for name, p, c in (("start", msg.start, START_COLOR), ("goal", msg.goal, GOAL_COLOR)):
            p = np.asarray(p, dtype=np.float64).reshape(-1)
            if p.size >= 2:
                rec.log(
                    f"map/{name}",
                    rr.Points2D([p[:2]], colors=[c], radii=ui(5.0), labels=[name],
                                draw_order=DRAW_ORDER["markers"]),
                    static=True,
                )

    # -- flushing time series -----------------------------------------------------------

    def _names(self, robot: str, kind: str, n: int) -> list[str]:
        m = self._canvas.models.get(robot)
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
            m = self._canvas.models.get(robot)
            box = None if m is None else (m.u_lower, m.u_upper)[which]
            if box is None or np.size(box) <= i:
                return None
            col = np.full(B.shape[0], float(np.asarray(box).reshape(-1)[i]))
        return np.where(np.isfinite(col), col, np.nan) if np.isfinite(col).any() else None

    def _flush_robot(self, robot: str, b: _RobotBuffer) -> None:
        c = self._canvas
        if b.state_t:
            Z = np.vstack(b.state_z)
            base = c.path("plots/state", robot)
            for i, name in enumerate(self._names(robot, "state", Z.shape[1])):
                color = SERIES_COLORS[i % len(SERIES_COLORS)]
                c.scalars(f"{base}/{esc(name)}", b.state_t, Z[:, i], name=name, color=color)
            speed = self._speed(robot, Z)
            if speed is not None:
                entity = c.path("plots/speed", robot)
                c.scalars(entity, b.state_t, speed, name="speed", color=SERIES_COLORS[0])
            idx = c.pos_index(robot)
            if Z.shape[1] > max(idx):
                self._flush_position(robot, b, Z[:, idx])
        if b.input_t:
            U = np.vstack(b.input_u)
            LO, HI = np.vstack(b.input_lo), np.vstack(b.input_hi)
            base = c.path("plots/input", robot)
            for i, name in enumerate(self._names(robot, "input", U.shape[1])):
                color = SERIES_COLORS[i % len(SERIES_COLORS)]
                entity = f"{base}/{esc(name)}"
                c.scalars(entity, b.input_t, U[:, i], name=name, color=color)
                for which, (suffix, B) in enumerate((("_lo", LO), ("_hi", HI))):
                    col = self._bounds(robot, B, i, which)
                    if col is not None:
                        c.scalars(entity + suffix, b.input_t, col, name=name + suffix,
                                  color=(*color[:3], 150), width=1.0)
        if b.step_t:
            if self._view.membership:
                c.scalars(c.path("plots/membership/k", robot), b.step_t,
                          np.asarray(b.step_k, dtype=np.float64), name="k",
                          color=SERIES_COLORS[0], width=2.0)
                c.scalars(c.path("plots/membership/target_k", robot), b.step_t,
                          np.asarray(b.step_target_k, dtype=np.float64), name="target k",
                          color=BOUND_COLOR, width=1.0)
            c.scalars(
                c.path("plots/solver/solve_time_ms", robot),
                b.step_t,
                np.asarray(b.step_solve_ms),
                name="solve time",
                color=SERIES_COLORS[3],
            )
        if b.set_t and self._view.membership:
            outlines = [c.outlines.get(k) for k in b.set_key]
            c.strips(
                c.path("map/active_set", robot), b.set_t,
                [[] if o is None else [o] for o in outlines],
                color=c.family_color(""), width=2.5,
                colors=[[] if o is None else [c.family_color(f)]
                        for o, (f, _) in zip(outlines, b.set_key, strict=True)],
                labels=[[] if o is None else [f"{f} k={k}"]
                        for o, (f, k) in zip(outlines, b.set_key, strict=True)],
                show_labels=False, layer="active_set",
            )
        if b.pred_t:
            entity = c.path("map/prediction", robot)
            c.strips(entity, b.pred_t, b.pred_strips, color=PREDICTION_COLOR, width=1.5,
                     layer="prediction")
        b.clear()

    def _flush_position(self, robot: str, b: _RobotBuffer, P: FloatArray) -> None:
        """The robot's position [m] at the buffered states, and the trail up to each."""
        c = self._canvas
        entity = c.path("map/robot", robot)
        radius = c.world.robot_radius if c.world is not None else 0.0
        c.once(entity, rr.Points2D.from_fields(
            colors=[ROBOT_COLOR], radii=[radius] if radius > 0 else ui(5.0),
            labels=[robot] if c.multi else None, draw_order=DRAW_ORDER["robot"]))
        self._rec.send_columns(entity, indexes=[times(b.state_t)],
                               columns=rr.Points2D.columns(positions=P))
        b.trail.append(P)
        history = np.vstack(b.trail)
        b.trail = [history]
        rows = trail_rows(history, b.trail_n)
        b.trail_n = len(history)
        c.strips(c.path("map/trail", robot), b.state_t, rows, color=TRAIL_COLOR, width=1.0,
                 layer="trail")

    def _flush(self) -> None:
        self._buffered = 0
        for robot, b in self._robots.items():
            self._flush_robot(robot, b)
        self._view.flush()
        self._flush_shared()

    def _flush_shared(self) -> None:
        world = self._canvas.world
        if self._scen_t and (world is None or len(world.scenarios) > 1):
            scen = np.asarray(self._scen_v, dtype=np.float64)
            self._canvas.scalars(
                "plots/scenario",
                self._scen_t,
                scen,
                name="scenario",
                color=SERIES_COLORS[4],
                width=2.0,
            )
        if self._active_obs_t:
            drawn = [self._obstacles.get(s, _Obstacles()) for s in self._active_obs_s]
            self._canvas.strips(
                "map/obstacles", self._active_obs_t, [o.strips for o in drawn],
                color=pal.rgba255(pal.OBSTACLE_COLOR), width=2.0,
                colors=[o.colors for o in drawn], labels=[o.labels for o in drawn],
                show_labels=True, layer="obstacles",
            )
            if any(o.safety for o in self._obstacles.values()):
                self._canvas.strips("map/safety", self._active_obs_t,
                                    [o.safety for o in drawn], color=SAFETY_COLOR, width=1.5,
                                    layer="safety")
        if self._event_t:
            self._rec.send_columns(
                "events",
                indexes=[times(self._event_t)],
                columns=rr.TextLog.columns(text=self._event_text, level=self._event_level),
            )
        self._scen_t, self._scen_v, self._active_obs_t, self._active_obs_s = [], [], [], []
        self._event_t, self._event_text, self._event_level = [], [], []

    # -- blueprint ------------------------------------------------------------------------

    def _series_panels(self, kind: str, label: str) -> list[rrb.View]:
        """One panel per unit of the states (``kind="state"``) or inputs of the robots."""
        names: dict[str, list[str]] = {}
        for robot, m in self._canvas.models.items():
            for n in (m.state_names if kind == "state" else m.input_names):
                names.setdefault(n, []).append(robot)
        out: list[rrb.View] = []
        for unit, group in by_unit(list(names), self._view.unit_of):
            contents = []
            for n in group:
                for robot in names[n]:
                    e = f"/{self._canvas.path(f'plots/{kind}', robot)}/{esc(n)}"
                    contents += [e, e + "_lo", e + "_hi"] if kind == "input" else [e]
            title = f"{label if len(group) == 1 else label + 's'} {', '.join(group)} [{unit}]"
            out.append(time_series(title, f"/plots/{kind}", contents=contents))
        return out

    def blueprint(self) -> rrb.Blueprint:
        """The layout saved into the file: the map on the left, time series on the right.

        The family's view adds its panels (`Panels`) around the generic ones, and may name
        another main panel for the left column (`Panels.main`: the map then heads the right
        column) and the columns' widths (`Panels.column_shares`); the side panels
        (sources, blueprint, selection, streams) start collapsed.
        """
        world = self._canvas.world or next(
            (m for m in self._pending_static if isinstance(m, World)), None
        )
        bounds = None if world is None else (world.lower, world.upper)
        has_speed = any(
            all(c in m.state_names for c in combo)
            for m in self._canvas.models.values()
            for combo in _SPEED_NAMES
        )
        own = self._view.panels()
        inputs = self._series_panels("input", "Input")
        tabs: list[rrb.View] = [
            *self._series_panels("state", "State"),
            *([time_series("Speed [m/s]", "/plots/speed", legend=False)] if has_speed else []),
            time_series("Solver time [ms]", "/plots/solver", legend=False),
            *own.tabs,
            # a world of one scenario has nothing to show there
            *([time_series("Scenario in force [-]", "/plots/scenario", legend=False)]
              if world is None or len(world.scenarios) > 1 else []),
            rrb.TextLogView(name="Events", origin="/events"),
        ]
        the_map = plane_view("Map [m]", "/map", x="x [m]", y="y [m]", bounds=bounds)
        right: list[rrb.View | rrb.Container] = [
            *([] if own.main is None else [the_map]),
            *own.top,
            *(inputs if len(inputs) <= 1 else [rrb.Tabs(*inputs)]),
            *own.middle,
            rrb.Tabs(*tabs),
        ]
        return rrb.Blueprint(
            rrb.Horizontal(
                the_map if own.main is None else own.main,
                rrb.Vertical(*right),
                column_shares=list(own.column_shares),
            ),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline=TIMELINE),
        )


__all__ = ["ELLIPSE_POINTS", "TIMELINE", "RerunRecorder", "ellipse_2d", "polygon_2d"]
