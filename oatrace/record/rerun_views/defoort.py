"""The rerun view of the decentralized robust RHC (``defoort``, seed 002).

Entities (the generic sink draws the robots, trails, plans and discs on the y-up map):

- ``map/targets`` (static): every robot's target p_fin, in the robot's colour;
- ``map/robots``: every robot over time, a disc in its own colour (`robot_color`) over the
  sink's robot marker, so the five robots are told apart on the map and in the plots;
- ``map/safety`` and ``map/comm``: around every robot over time, the circle of radius
  d_safe / 2 (two robots collide when theirs overlap) and of radius d_com around every
  robot with an edge (a neighbour inside it is in range), in the robot's colour;
- ``map/links``: the communication edges, green when within d_com, red when broken;
- ``plots/defoort/<name>/<robot>``: the tracking error ||(e1, e2)|| [m], the two
  components of the ISM surface s = sum_j (a_j - u_n,j) dt of (22) (s_v [m] of the speed
  channel, s_w [rad] of the turn rate: a norm of both would mix units), the sizes of the
  conflict sets [-], one panel per quantity, one curve per robot in its colour.

The decentralized RHC claims no set index (``ControllerStep.k`` means nothing): no
membership panel.

A robot's position at a step is recovered from its recorded reference and robot-frame
error (p = p_ref - R(theta)^T (e1, e2), theta = theta_ref - e3).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.record.rerun_views._base import (
    DRAW_ORDER,
    RGBA,
    Canvas,
    FamilyView,
    Panels,
    circle,
    time_series,
    times,
    ui,
)
from oatrace.trace import ControllerStep, Message, ModelInfo
from oatrace.trace import palette as pal
from oatrace.trace._params import DefoortParams

LINK_OK = pal.rgba255(pal.SERIES_COLORS[2])  # tab:green
LINK_BROKEN = pal.rgba255(pal.SERIES_COLORS[3])  # tab:red
ROBOT_COLORS: tuple[str, ...] = tuple(pal.SERIES_COLORS[i] for i in (0, 1, 4, 5, 6, 7))
"""The i-th robot's colour (tab10 without the links' green and red)."""
SERIES = {"tracking": "Tracking error ||(e1, e2)|| [m]",
          "ism_v": "ISM surface s_v (speed channel) [m]",
          "ism_w": "ISM surface s_w (turn-rate channel) [rad]",
          "coll": "Collision conflict set size [-]", "com": "Communication conflict set size [-]"}
"""Key of ``plots/defoort/<key>`` -> the panel's title (with its unit)."""


def robot_color(i: int, alpha: float = 1.0) -> RGBA:
    """The colour of the i-th robot of ``DefoortParams.robots`` (0-255 RGBA)."""
    return pal.rgba255(ROBOT_COLORS[i % len(ROBOT_COLORS)], alpha)


@dataclass
class _Buf:
    pos: dict[int, dict[str, FloatArray]] = field(default_factory=lambda: defaultdict(dict))
    series: dict[tuple[str, str], tuple[list[int], list[float]]] = field(default_factory=dict)


class DefoortView(FamilyView):
    """Targets, safety and communication circles, links in range, tracking and ISM plots."""

    membership = False

    def __init__(self, canvas: Canvas) -> None:
        super().__init__(canvas)
        self.params: DefoortParams | None = None
        self.buf = _Buf()

    def static(self, msg: Message) -> None:
        if not isinstance(msg, ModelInfo) or not isinstance(msg.params, DefoortParams):
            return
        if self.params is None:
            self.params = msg.params
            g = np.asarray(msg.params.goals, float).reshape(-1, 2)
            n = len(g)
            self.canvas.static("map/targets", rr.Points2D(
                g, colors=[robot_color(i) for i in range(n)], radii=ui(5.0),
                labels=[f"target {r}" for r in msg.params.robots][:n], show_labels=False,
                draw_order=DRAW_ORDER["markers"]))

    def step(self, t: int, msg: ControllerStep) -> None:
        d = msg.decision
        if "q_ref" not in d or "e" not in d:
            return
        q, e = np.asarray(d["q_ref"], float).ravel(), np.asarray(d["e"], float).ravel()
        th = q[2] - e[2]
        c, s = np.cos(th), np.sin(th)
        self.buf.pos[t][msg.robot] = q[:2] - np.array([c * e[0] - s * e[1], s * e[0] + c * e[1]])
        vals = {"tracking": float(np.hypot(e[0], e[1]))}
        if "s" in d:  # s = sum (a_j - u_n,j) dt of (v [m/s], w [rad/s]): [m] and [rad]
            sv = np.asarray(d["s"], float).ravel()
            vals["ism_v"], vals["ism_w"] = float(sv[0]), float(sv[1])
        if "coll" in d:
            vals["coll"] = float(np.sum(d["coll"]))
        if "com" in d:
            vals["com"] = float(np.sum(d["com"]))
        for name, v in vals.items():
            ts, vs = self.buf.series.setdefault((name, msg.robot), ([], []))
            ts.append(t)
            vs.append(v)

    def flush(self) -> None:
        c, p = self.canvas, self.params
        ids = list(p.robots) if p is not None else sorted({r for _, r in self.buf.series})
        if p is not None and self.buf.pos:
            edges = np.asarray(p.edges, dtype=np.int64).reshape(-1, 2)
            ts = sorted(self.buf.pos)
            hubs = sorted({int(x) for x in edges.ravel()})
            pos: list[FloatArray] = []
            pos_colors: list[RGBA] = []
            lengths: list[int] = []
            safety: list[list[FloatArray]] = []
            safety_c: list[list[RGBA]] = []
            comm: list[list[FloatArray]] = []
            comm_c: list[list[RGBA]] = []
            ok: list[list[FloatArray]] = []
            broken: list[list[FloatArray]] = []
            for t in ts:
                P = self.buf.pos[t]
                here = [i for i, r in enumerate(ids) if r in P]
                pos += [P[ids[i]] for i in here]
                pos_colors += [robot_color(i) for i in here]
                lengths.append(len(here))
                safety.append([circle(P[ids[i]], 0.5 * p.d_safe) for i in here])
                safety_c.append([robot_color(i, 0.8) for i in here])
                comm.append([circle(P[ids[h]], p.d_com) for h in hubs if ids[h] in P])
                comm_c.append([robot_color(h, 0.3) for h in hubs if ids[h] in P])
                good: list[FloatArray] = []
                bad: list[FloatArray] = []
                for a, b in edges:
                    ra, rb = ids[int(a)], ids[int(b)]
                    if ra in P and rb in P:
                        seg = np.vstack([P[ra], P[rb]])
                        (good if np.hypot(*(P[ra] - P[rb])) <= p.d_com else bad).append(seg)
                ok.append(good)
                broken.append(bad)
            c.once("map/robots", rr.Points2D.from_fields(radii=ui(5.0),
                                                         draw_order=DRAW_ORDER["markers"]))
            c.rec.send_columns("map/robots", indexes=[times(ts)], columns=rr.Points2D.columns(
                positions=np.asarray(pos), colors=pos_colors).partition(lengths))
            c.strips("map/safety", ts, safety, color=LINK_OK, colors=safety_c, width=1.0,
                     layer="safety")
            c.strips("map/comm", ts, comm, color=LINK_OK, colors=comm_c, width=0.5,
                     layer="sets")
            c.strips("map/links", ts, ok, color=LINK_OK, width=1.5, layer="active_set")
            c.strips("map/links_broken", ts, broken, color=LINK_BROKEN, width=2.0,
                     layer="active_set")
        for (key, robot), (tt, vv) in sorted(self.buf.series.items()):
            i = ids.index(robot) if robot in ids else 0
            c.scalars(f"plots/defoort/{key}/{robot}", tt, np.asarray(vv),
                      name=robot, color=robot_color(i))
        self.buf = _Buf()

    def panels(self) -> Panels:
        return Panels(middle=(rrb.Tabs(*(time_series(title, f"/plots/defoort/{key}")
                                         for key, title in SERIES.items())),))


__all__ = ["ROBOT_COLORS", "SERIES", "DefoortView", "robot_color"]
