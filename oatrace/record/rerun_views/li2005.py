"""The rerun view of the mobile modular manipulator (``li2005``, seed 003).

Entities (3-D, under ``world3d``, z up (``ViewCoordinates.RFU``), in metres):

- ``world3d/obstacles`` (the balls, `Ellipsoids3D`, in the obstacle colour) and
  ``world3d/cutoff`` (the balls grown by the cut-off distance d_c: where a point becomes
  critical, translucent), static;
- ``world3d/desired`` (the desired end-effector path x_d, in the goal colour, static: it
  is given before the run), ``world3d/end_effector`` (x at each step, in the robot colour)
  and ``world3d/trail`` (the path x travelled so far, growing with time, `trail_rows`);
- ``world3d/arm`` (the arm's frame origins as one strip per step, decision ``frames``) and
  ``world3d/platform`` (the platform box outline at its pose, decision ``platform``), when
  a recording carries them (the family view sees controller steps, not states; the
  committed run leaves them out to stay under 3 MB);
- ``plots/li2005/clearance/<ball>`` (the closest candidate point's distance to each ball
  [m]) and ``plots/li2005/sigma_min`` (the least singular value of the Jacobian [-]), one
  panel per unit.

The controller claims no set index: no membership panel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.record.rerun_views._base import (
    GOAL_COLOR,
    MAP_BACKGROUND,
    OBSTACLE_COLOR,
    ROBOT_COLOR,
    SERIES_COLORS,
    TRAIL_COLOR,
    Canvas,
    FamilyView,
    Panels,
    time_series,
    times,
    trail_rows,
    ui,
)
from oatrace.trace import ControllerStep, Message, ModelInfo
from oatrace.trace import palette as pal
from oatrace.trace._params import Li2005Params

CUTOFF_COLOR = pal.rgba255(pal.OBSTACLE_COLOR, 0.15)
DESIRED_COLOR = GOAL_COLOR


def _box_outline(lo: FloatArray, hi: FloatArray, pose: FloatArray) -> list[FloatArray]:
    """The 12 edges of the platform box (corners lo, hi in the platform frame) at pose
    (x, y, phi), as two rectangles and four verticals."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    out = []
    for z in (lo[2], hi[2]):
        ring = np.column_stack([corners, np.full(4, z)])
        ring = np.vstack([ring, ring[:1]]) @ R.T + np.array([pose[0], pose[1], 0.0])
        out.append(ring)
    for k in range(4):
        out.append(np.array([out[0][k], out[1][k]]))
    return out


@dataclass
class _Buffer:
    t: list[int] = field(default_factory=list)
    ee: list[FloatArray] = field(default_factory=list)
    desired: list[FloatArray] = field(default_factory=list)
    arm: list[FloatArray] = field(default_factory=list)
    platform: list[list[FloatArray]] = field(default_factory=list)
    clearance: list[FloatArray] = field(default_factory=list)
    sigma: list[float] = field(default_factory=list)
    all_desired: list[FloatArray] = field(default_factory=list)
    history: list[FloatArray] = field(default_factory=list)

    def clear(self) -> None:
        for lst in (self.t, self.ee, self.desired, self.arm, self.platform, self.clearance,
                    self.sigma):
            lst.clear()


class Li2005View(FamilyView):
    """Balls, cut-off spheres, arm, platform and end-effector trail in 3-D; clearances."""

    membership = False

    def __init__(self, canvas: Canvas) -> None:
        super().__init__(canvas)
        self._params: dict[str, Li2005Params] = {}
        self._robots: dict[str, _Buffer] = {}

    def static(self, msg: Message) -> None:
        if not isinstance(msg, ModelInfo) or not isinstance(msg.params, Li2005Params):
            return
        p = msg.params
        self._params[msg.robot] = p
        if not p.obstacles:
            return
        centers = np.array([np.asarray(b.center, float) for b in p.obstacles])
        radii = np.array([b.radius for b in p.obstacles])
        names = [b.name for b in p.obstacles]
        c = self.canvas
        c.static("world3d", rr.ViewCoordinates.RFU)
        c.static("world3d/obstacles", rr.Ellipsoids3D(
            centers=centers, half_sizes=np.repeat(radii[:, None], 3, axis=1),
            colors=[OBSTACLE_COLOR], labels=names, show_labels=False,
            fill_mode="solid"))
        grown = radii + float(p.controller.d_c)
        c.static("world3d/cutoff", rr.Ellipsoids3D(
            centers=centers, half_sizes=np.repeat(grown[:, None], 3, axis=1),
            colors=[CUTOFF_COLOR], labels=[f"{n} + d_c" for n in names], show_labels=False))

    def step(self, t: int, msg: ControllerStep) -> None:
        p = self._params.get(msg.robot)
        d = msg.decision
        if p is None or "x" not in d:
            return
        b = self._robots.setdefault(msg.robot, _Buffer())
        b.t.append(t)
        b.ee.append(np.asarray(d["x"], float).ravel())
        b.desired.append(np.asarray(d.get("x_d", d["x"]), float).ravel())
        frames = np.asarray(d.get("frames", np.zeros(0)), float).ravel()
        b.arm.append(frames.reshape(-1, 3))
        pose = np.asarray(d.get("platform", np.zeros(0)), float).ravel()
        g = p.geometry
        b.platform.append(_box_outline(np.asarray(g.box_lower, float),
                                       np.asarray(g.box_upper, float), pose)
                          if pose.size == 3 else [])
        n_o = len(p.obstacles)
        dist = np.asarray(d.get("distance", np.zeros(0)), float).ravel()
        b.clearance.append(dist.reshape(-1, n_o).min(axis=0) if n_o and dist.size
                           else np.full(n_o, np.nan))
        sig = d.get("sigma_min")
        b.sigma.append(float(np.asarray(sig).ravel()[0]) if sig is not None else np.nan)

    def flush(self) -> None:
        c = self.canvas
        for robot, b in self._robots.items():
            if not b.t:
                continue
            p = self._params[robot]
            idx = [times(b.t)]
            b.all_desired.extend(b.desired)
            c.static(c.path("world3d/desired", robot), rr.LineStrips3D(
                [np.array(b.all_desired)], colors=[DESIRED_COLOR], radii=ui(1.0),
                labels=["desired x_d"], show_labels=False))
            n0 = len(b.history)
            b.history.extend(b.ee)
            c.once(c.path("world3d/trail", robot),
                   rr.LineStrips3D.from_fields(colors=[TRAIL_COLOR], radii=ui(1.5)))
            rows = trail_rows(np.array(b.history), n0)
            c.rec.send_columns(c.path("world3d/trail", robot), indexes=idx,
                               columns=rr.LineStrips3D.columns(
                                   strips=[s for r in rows for s in r]).partition(
                                       [len(r) for r in rows]))
            c.once(c.path("world3d/end_effector", robot),
                   rr.Points3D.from_fields(colors=[ROBOT_COLOR], radii=ui(7.0)))
            c.rec.send_columns(c.path("world3d/end_effector", robot), indexes=idx,
                               columns=rr.Points3D.columns(positions=np.array(b.ee)))
            if any(len(a) for a in b.arm):
                c.once(c.path("world3d/arm", robot),
                       rr.LineStrips3D.from_fields(colors=[ROBOT_COLOR], radii=ui(3.0)))
                c.rec.send_columns(c.path("world3d/arm", robot), indexes=idx,
                                   columns=rr.LineStrips3D.columns(strips=b.arm).partition(
                                       [1] * len(b.arm)))
            if any(b.platform):
                flat = [s for row in b.platform for s in row]
                c.once(c.path("world3d/platform", robot),
                       rr.LineStrips3D.from_fields(colors=[ROBOT_COLOR], radii=ui(1.5)))
                c.rec.send_columns(c.path("world3d/platform", robot), indexes=idx,
                                   columns=rr.LineStrips3D.columns(strips=flat).partition(
                                       [len(row) for row in b.platform]))
            C = np.array(b.clearance)
            for j, ball in enumerate(p.obstacles):
                c.scalars(c.path(f"plots/li2005/clearance/{ball.name}", robot), b.t, C[:, j],
                          name=f"closest point to {ball.name} [m]",
                          color=SERIES_COLORS[j % len(SERIES_COLORS)])
            c.scalars(c.path("plots/li2005/sigma_min", robot), b.t, np.array(b.sigma),
                      name="sigma_min(J)", color=SERIES_COLORS[0])
            b.clear()

    def panels(self) -> Panels:
        return Panels(
            top=(rrb.Spatial3DView(name="Robot, balls and path (3-D, z up) [m]",
                                   origin="/world3d", background=MAP_BACKGROUND,
                                   line_grid=rrb.LineGrid3D(visible=True, spacing=0.5)),),
            middle=(time_series("Clearance of the closest point to each ball [m]",
                                "/plots/li2005/clearance"),
                    time_series("sigma_min(J) [-]", "/plots/li2005/sigma_min", legend=False)),
        )


__all__ = ["Li2005View"]
