"""The rerun view of the decentralized robust RHC (``defoort``, seed 002).

Entities (the generic sink draws the robots, trails, plans and discs):

- ``map/targets`` (static): every robot's target p_fin;
- ``map/safety`` and ``map/comm``: around every robot over time, the circle of radius
  d_safe / 2 (two robots collide when theirs overlap) and of radius d_com around robot 1
  ... every robot with an edge (a neighbour inside it is in range);
- ``map/links``: the communication edges, green when within d_com, red when broken;
- ``plots/defoort/<name>/<robot>``: the tracking error ||(e1, e2)||, the ISM surface
  ||s||, the sizes of the conflict sets.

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
    GOAL_COLOR,
    SERIES_COLORS,
    Canvas,
    FamilyView,
    Panels,
    ui,
)
from oatrace.trace import ControllerStep, Message, ModelInfo
from oatrace.trace._params import DefoortParams

LINK_OK = (40, 160, 60, 255)
LINK_BROKEN = (220, 30, 30, 255)
SAFETY = (255, 140, 0, 120)
COMM = (30, 90, 220, 60)
_CIRCLE = np.linspace(0.0, 2 * np.pi, 41)


def _circle(c: FloatArray, r: float) -> FloatArray:
    return np.column_stack([c[0] + r * np.cos(_CIRCLE), c[1] + r * np.sin(_CIRCLE)])


@dataclass
class _Buf:
    pos: dict[int, dict[str, FloatArray]] = field(default_factory=lambda: defaultdict(dict))
    series: dict[tuple[str, str], tuple[list[int], list[float]]] = field(default_factory=dict)


class DefoortView(FamilyView):
    """Targets, safety and communication circles, links in range, tracking and ISM plots."""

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
            self.canvas.static("map/targets", rr.Points2D(
                g, colors=[GOAL_COLOR], radii=ui(4.0), labels=list(msg.params.robots)))

    def step(self, t: int, msg: ControllerStep) -> None:
        d = msg.decision
        if "q_ref" not in d or "e" not in d:
            return
        q, e = np.asarray(d["q_ref"], float).ravel(), np.asarray(d["e"], float).ravel()
        th = q[2] - e[2]
        c, s = np.cos(th), np.sin(th)
        self.buf.pos[t][msg.robot] = q[:2] - np.array([c * e[0] - s * e[1], s * e[0] + c * e[1]])
        vals = {"tracking error [m]": float(np.hypot(e[0], e[1]))}
        if "s" in d:
            vals["ISM |s|"] = float(np.linalg.norm(d["s"]))
        if "coll" in d:
            vals["|collision set|"] = float(np.sum(d["coll"]))
            vals["|link set|"] = float(np.sum(d["com"]))
        for name, v in vals.items():
            ts, vs = self.buf.series.setdefault((name, msg.robot), ([], []))
            ts.append(t)
            vs.append(v)

    def flush(self) -> None:
        c, p = self.canvas, self.params
        if p is not None and self.buf.pos:
            ids = list(p.robots)
            edges = np.asarray(p.edges, dtype=np.int64).reshape(-1, 2)
            ts = sorted(self.buf.pos)
            safety: list[list[FloatArray]] = []
            comm: list[list[FloatArray]] = []
            ok: list[list[FloatArray]] = []
            broken: list[list[FloatArray]] = []
            hubs = sorted({int(x) for x in edges.ravel()})
            for t in ts:
                P = self.buf.pos[t]
                safety.append([_circle(P[r], 0.5 * p.d_safe) for r in ids if r in P])
                comm.append([_circle(P[ids[h]], p.d_com) for h in hubs if ids[h] in P])
                good: list[FloatArray] = []
                bad: list[FloatArray] = []
                for a, b in edges:
                    ra, rb = ids[int(a)], ids[int(b)]
                    if ra in P and rb in P:
                        seg = np.vstack([P[ra], P[rb]])
                        (good if np.hypot(*(P[ra] - P[rb])) <= p.d_com else bad).append(seg)
                ok.append(good)
                broken.append(bad)
            c.strips("map/safety", ts, safety, color=SAFETY, width=1.0)
            c.strips("map/comm", ts, comm, color=COMM, width=0.5)
            c.strips("map/links", ts, ok, color=LINK_OK, width=1.5)
            c.strips("map/links_broken", ts, broken, color=LINK_BROKEN, width=2.0)
        for i, ((name, robot), (tt, vv)) in enumerate(sorted(self.buf.series.items())):
            key = name.split(" [")[0].replace(" ", "_").replace("|", "")
            c.scalars(f"plots/defoort/{key}/{robot}", tt, np.asarray(vv), name=f"{name} {robot}",
                      color=SERIES_COLORS[i % len(SERIES_COLORS)])
        self.buf = _Buf()

    def panels(self) -> Panels:
        return Panels(middle=(rrb.TimeSeriesView(name="Tracking error, ISM, conflict sets",
                                                 origin="/plots/defoort"),))


__all__ = ["DefoortView"]
