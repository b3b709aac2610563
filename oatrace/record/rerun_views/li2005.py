"""The rerun view of the mobile modular manipulator (``li2005``, seed 003).

Layout: the 3-D view is the main panel (the left, wide column: the reader's first look is
the arm, the platform, its path and the balls); the right column holds the 2-D map of the
platform's path, the torques, the clearance and sigma_min panels and the state tabs.

Entities (3-D, under ``world3d``, z up (``ViewCoordinates.RFU``), in metres):

- ``world3d/obstacles`` (the balls, `Ellipsoids3D`, in the obstacle colour) and
  ``world3d/cutoff`` (the balls grown by the cut-off distance d_c: where a point becomes
  critical, translucent), static;
- ``world3d/desired`` (the desired end-effector path x_d, in the goal colour, static: it
  is given before the run), ``world3d/end_effector`` (x at each step, in the robot colour)
  and ``world3d/trail`` (the path x travelled so far, growing with time, `trail_rows`);
- ``world3d/arm`` (the arm's frame origins, mount .. end effector, as one strip),
  ``world3d/platform`` (the platform box outline at its pose (x_m, y_m, phi_m)) and
  ``world3d/base_trail`` (the path of O_m on the floor so far), from the recorded states
  and the recorded geometry (standard DH, `arm_points`); the trails and these are drawn
  every `FRAME_PERIOD_NS`, the end effector at every step;
- ``plots/li2005/clearance/<ball>`` (the closest candidate point's distance to each ball
  [m]) and ``plots/li2005/sigma_min`` (the least singular value of J = dx/dq [m/rad]),
  one panel per unit.

Units: every arm joint of the model is revolute (the DH variable is theta_i = q_i +
theta_offset_i; `MobileManipulator` builds them as RZ joints), so q_i is in rad, dq_i in
rad/s and tau_i in N m (`JOINT_UNITS`, `Li2005View.unit_of`). The controller claims no set
index: no membership panel.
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
    unit_of,
)
from oatrace.trace import ControllerStep, Message, ModelInfo, State
from oatrace.trace import palette as pal
from oatrace.trace._params import Li2005Params

CUTOFF_COLOR = pal.rgba255(pal.OBSTACLE_COLOR, 0.15)
DESIRED_COLOR = GOAL_COLOR
BASE_TRAIL_COLOR = pal.rgba255(pal.TRAJECTORY_COLOR, 0.6)
N_XI = 7
"""Size of the platform coordinates xi = (x_m, y_m, phi_m, phi_r, beta_r, phi_L, phi_R)
at the head of the state; the arm's q_1 .. q_n follow."""
FRAME_PERIOD_NS = 20_000_000
"""The arm, the platform and the paths are drawn at most once per 20 ms of simulated time
(50 Hz; the recording's 200 Hz quadrupled the viewer's data for no visible change)."""
JOINT_UNITS = {"revolute": ("rad", "rad/s", "N m"), "prismatic": ("m", "m/s", "N")}
"""Kind of an arm joint -> the units of its coordinate q_i, its rate dq_i and its
actuator's effort tau_i."""


def joint_kinds(p: Li2005Params) -> tuple[str, ...]:
    """The kind of each arm joint: the recorded DH rows (d_i, a_i, alpha_i, theta_offset_i)
    make theta_i = q_i + theta_offset_i the joint variable, so every joint is revolute."""
    return ("revolute",) * len(np.asarray(p.geometry.dh, float).reshape(-1, 4))


def arm_points(p: Li2005Params, zeta: FloatArray) -> FloatArray:
    """Arm frame origins (N, n + 1, 3) [m], the mount .. the end effector, of configurations
    zeta (N, 7 + n): the platform pose (x_m, y_m, phi_m), the mount, then the standard DH
    transforms Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (the checker's
    `oatrace.analysis.certificates.li2005.frames`, which the record layer may not import)."""
    g = p.geometry
    zeta = np.atleast_2d(np.asarray(zeta, float))
    N = zeta.shape[0]
    c, s = np.cos(zeta[:, 2]), np.sin(zeta[:, 2])
    T = np.zeros((N, 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    T[:, 2, 2] = T[:, 3, 3] = 1.0
    T[:, 0, 3], T[:, 1, 3] = zeta[:, 0], zeta[:, 1]
    T[:, :3, 3] += T[:, :3, :3] @ np.asarray(g.mount, float)
    pts = [T[:, :3, 3].copy()]
    for i, (d, a, alpha, off) in enumerate(np.asarray(g.dh, float).reshape(-1, 4)):
        th = zeta[:, N_XI + i] + off
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(alpha), np.sin(alpha)
        A = np.zeros((N, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3], A[:, 3, 3] = sa, ca, d, 1.0
        T = T @ A
        pts.append(T[:, :3, 3].copy())
    return np.stack(pts, axis=1)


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
    clearance: list[FloatArray] = field(default_factory=list)
    sigma: list[float] = field(default_factory=list)
    state_t: list[int] = field(default_factory=list)
    zeta: list[FloatArray] = field(default_factory=list)
    trail_t: list[int] = field(default_factory=list)
    trail_n: list[int] = field(default_factory=list)  # samples of `history` in that row
    all_desired: list[FloatArray] = field(default_factory=list)
    history: list[FloatArray] = field(default_factory=list)
    base_history: list[FloatArray] = field(default_factory=list)
    last_state_t: int | None = None
    last_trail_t: int | None = None

    def clear(self) -> None:
        for lst in (self.t, self.ee, self.desired, self.clearance, self.sigma, self.state_t,
                    self.zeta, self.trail_t, self.trail_n):
            lst.clear()


def _due(last: int | None, t: int) -> bool:
    """A new frame of the 3-D drawing at time ``t`` [ns] (`FRAME_PERIOD_NS` after ``last``)."""
    return last is None or t - last >= FRAME_PERIOD_NS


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

    def state(self, t: int, msg: State) -> None:
        p = self._params.get(msg.robot)
        if p is None:
            return
        n = N_XI + len(joint_kinds(p))
        z = np.asarray(msg.z, float).ravel()
        b = self._robots.setdefault(msg.robot, _Buffer())
        if z.size >= n and _due(b.last_state_t, t):
            b.last_state_t = t
            b.state_t.append(t)
            b.zeta.append(z[:n])

    def step(self, t: int, msg: ControllerStep) -> None:
        p = self._params.get(msg.robot)
        d = msg.decision
        if p is None or "x" not in d:
            return
        b = self._robots.setdefault(msg.robot, _Buffer())
        b.t.append(t)
        b.ee.append(np.asarray(d["x"], float).ravel())
        if _due(b.last_trail_t, t):
            b.last_trail_t = t
            b.trail_t.append(t)
            b.trail_n.append(len(b.history) + len(b.ee))
        b.desired.append(np.asarray(d.get("x_d", d["x"]), float).ravel())
        n_o = len(p.obstacles)
        dist = np.asarray(d.get("distance", np.zeros(0)), float).ravel()
        b.clearance.append(dist.reshape(-1, n_o).min(axis=0) if n_o and dist.size
                           else np.full(n_o, np.nan))
        sig = d.get("sigma_min")
        b.sigma.append(float(np.asarray(sig).ravel()[0]) if sig is not None else np.nan)

    def _flush_body(self, robot: str, b: _Buffer) -> None:
        """The arm, the platform box and the platform's path at the buffered states."""
        c, p = self.canvas, self._params[robot]
        Z = np.array(b.zeta)
        idx = [times(b.state_t)]
        c.once(c.path("world3d/arm", robot),
               rr.LineStrips3D.from_fields(colors=[ROBOT_COLOR], radii=ui(3.0)))
        c.rec.send_columns(c.path("world3d/arm", robot), indexes=idx,
                           columns=rr.LineStrips3D.columns(
                               strips=list(arm_points(p, Z))).partition([1] * len(Z)))
        g = p.geometry
        lo, hi = np.asarray(g.box_lower, float), np.asarray(g.box_upper, float)
        boxes = [_box_outline(lo, hi, z[:3]) for z in Z]
        c.once(c.path("world3d/platform", robot),
               rr.LineStrips3D.from_fields(colors=[ROBOT_COLOR], radii=ui(1.5)))
        c.rec.send_columns(c.path("world3d/platform", robot), indexes=idx,
                           columns=rr.LineStrips3D.columns(
                               strips=[e for box in boxes for e in box]).partition(
                                   [len(box) for box in boxes]))
        n0 = len(b.base_history)
        b.base_history.extend(np.column_stack([Z[:, :2], np.zeros(len(Z))]))
        rows = trail_rows(np.array(b.base_history), n0)
        c.once(c.path("world3d/base_trail", robot),
               rr.LineStrips3D.from_fields(colors=[BASE_TRAIL_COLOR], radii=ui(1.0)))
        c.rec.send_columns(c.path("world3d/base_trail", robot), indexes=idx,
                           columns=rr.LineStrips3D.columns(
                               strips=[s for r in rows for s in r]).partition(
                                   [len(r) for r in rows]))

    def flush(self) -> None:
        c = self.canvas
        for robot, b in self._robots.items():
            if b.zeta:
                self._flush_body(robot, b)
            if not b.t:
                b.clear()
                continue
            p = self._params[robot]
            idx = [times(b.t)]
            b.all_desired.extend(b.desired)
            c.static(c.path("world3d/desired", robot), rr.LineStrips3D(
                [np.array(b.all_desired)], colors=[DESIRED_COLOR], radii=ui(1.0),
                labels=["desired x_d"], show_labels=False))
            b.history.extend(b.ee)
            c.once(c.path("world3d/trail", robot),
                   rr.LineStrips3D.from_fields(colors=[TRAIL_COLOR], radii=ui(1.5)))
            H = np.array(b.history)
            rows = [trail_rows(H[:n], n - 1)[0] for n in b.trail_n]
            if rows:
                c.rec.send_columns(c.path("world3d/trail", robot),
                                   indexes=[times(b.trail_t)],
                                   columns=rr.LineStrips3D.columns(
                                       strips=[s for r in rows for s in r]).partition(
                                           [len(r) for r in rows]))
            c.once(c.path("world3d/end_effector", robot),
                   rr.Points3D.from_fields(colors=[ROBOT_COLOR], radii=ui(7.0)))
            c.rec.send_columns(c.path("world3d/end_effector", robot), indexes=idx,
                               columns=rr.Points3D.columns(positions=np.array(b.ee)))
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
            main=rrb.Spatial3DView(name="Arm, platform, paths and balls (3-D, z up) [m]",
                                   origin="/world3d", background=MAP_BACKGROUND,
                                   line_grid=rrb.LineGrid3D(visible=True, spacing=0.5)),
            column_shares=(2.0, 1.0),
            middle=(time_series("Clearance of the closest point to each ball [m]",
                                "/plots/li2005/clearance"),
                    time_series("sigma_min(J), J = dx/dq [m/rad]", "/plots/li2005/sigma_min",
                                legend=False)),
        )

    def unit_of(self, name: str) -> str:
        """q_i, dq_i and tau_i of the arm's joints by their kind (`joint_kinds`); else
        `unit_of`."""
        for m in self.canvas.models.values():
            if not isinstance(m.params, Li2005Params):
                continue
            for i, kind in enumerate(joint_kinds(m.params)):
                names = (f"q{i + 1}", f"dq{i + 1}", f"tau_{i + 1}")
                if name in names:
                    return JOINT_UNITS[kind][names.index(name)]
        return unit_of(name)


__all__ = ["JOINT_UNITS", "Li2005View", "arm_points", "joint_kinds"]
