"""The rerun view of visual predictive control (``vpc``, seed 001).

Entities:

- ``map/landmark`` (the landmark's points (x, y); ModelInfo ``landmark``, (3,) or (n, 3)
  [m]), ``map/goal_camera`` (an arrow along the camera goal heading theta at the goal
  (x, y); ModelInfo ``goal_camera``; the generic ``map/goal`` point carries the label);
- ``image``: the image plane, y-up, horizontal Y and vertical X (as seed 001 Fig. 5 and the
  report draw it): ``image/initial``, ``image/desired`` (static), ``image/current`` (over
  time), ``image/trajectory`` (each feature's path so far) and ``image/predicted`` (the
  features along the logged plan, one strip per feature), coloured as in the report
  (`oatrace.trace.palette.FEATURE_COLORS`);
- ``plots/vpc/<name>`` for the step decision values of `VPC_DECISIONS`.

The VPC claims no set index (``ControllerStep.k`` is -1): no membership panel. With several
robots the per-robot entities get a ``/<robot>`` suffix.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.record.rerun_views._base import (
    DRAW_ORDER,
    GOAL_COLOR,
    PREDICTION_COLOR,
    SERIES_COLORS,
    Canvas,
    FamilyView,
    Panels,
    plane_view,
    time_series,
    times,
    trail_rows,
    ui,
)
from oatrace.trace import ControllerStep, Features, Message, ModelInfo, VpcParams
from oatrace.trace import palette as pal

LANDMARK_COLOR = pal.rgba255(pal.LANDMARK_COLOR)
FEATURE_COLORS = {k: pal.rgba255(v) for k, v in pal.FEATURE_COLORS.items()}
FEATURE_TRAJECTORY_COLOR = (128, 128, 128, 255)
VPC_DECISIONS = ("feature_error", "terminal_margin", "clearance_margin", "N_m")
"""Decision values of a VPC step plotted at ``plots/vpc/<name>`` (missing: NaN)."""
NO_OBSTACLE = 1e8
"""A clearance margin at or above this is the controller's "no obstacle ahead" (1e9): NaN."""


def _image_points(S: FloatArray) -> FloatArray:
    """(N_v, 2) display points (Y_j, X_j) of features S = (X_1, Y_1, ...): Y right, X up."""
    S = np.asarray(S, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([S[:, 1], S[:, 0]])


@dataclass
class _Buffer:
    """Buffered image features and decision values of one robot."""

    feat_t: list[int] = field(default_factory=list)
    feat_now: list[FloatArray] = field(default_factory=list)
    feat_pred: list[list[FloatArray]] = field(default_factory=list)
    history: list[FloatArray] = field(default_factory=list)  # (N_v, 2) per sample, all
    sent: int = 0  # samples of the feature trajectories already sent
    dec_t: list[int] = field(default_factory=list)
    dec: dict[str, list[float]] = field(default_factory=dict)
    feat_seen: bool = False

    def clear(self) -> None:
        """Drop the flushed rows; keep the history and whether the static features are logged."""
        for lst in (self.feat_t, self.feat_now, self.feat_pred, self.dec_t):
            lst.clear()
        self.dec = {}


class VpcView(FamilyView):
    """Landmark and camera goal on the map, the image plane and the VPC margins."""

    membership = False

    def __init__(self, canvas: Canvas) -> None:
        super().__init__(canvas)
        self._robots: dict[str, _Buffer] = {}

    def _buf(self, robot: str) -> _Buffer:
        return self._robots.setdefault(robot, _Buffer())

    def static(self, msg: Message) -> None:
        if not isinstance(msg, ModelInfo):
            return
        p = msg.params
        if not isinstance(p, VpcParams):
            return
        c = self.canvas
        L = np.asarray(p.landmark, dtype=np.float64).reshape(-1, 3)
        c.static("map/landmark", rr.Points2D(L[:, :2], colors=[LANDMARK_COLOR], radii=ui(4.0),
                                             labels=["landmark"] * len(L), show_labels=False,
                                             draw_order=DRAW_ORDER["markers"]))
        g = np.asarray(p.goal_camera, dtype=np.float64).ravel()
        c.static(
            "map/goal_camera",
            rr.Arrows2D(origins=[g[:2]], vectors=[0.5 * np.array([np.cos(g[2]), np.sin(g[2])])],
                        colors=[GOAL_COLOR], labels=["goal camera pose"], show_labels=False,
                        draw_order=DRAW_ORDER["markers"]),
        )
        c.static("image", rr.ViewCoordinates.RUB)  # Y right, X up

    def step(self, t: int, msg: ControllerStep) -> None:
        if not any(n in msg.decision for n in VPC_DECISIONS):
            return
        b = self._buf(msg.robot)
        b.dec_t.append(t)
        for n in VPC_DECISIONS:
            v = msg.decision.get(n)
            x = float(np.asarray(v).ravel()[0]) if v is not None and np.size(v) else np.nan
            if n == "clearance_margin" and x >= NO_OBSTACLE:
                x = np.nan
            b.dec.setdefault(n, []).append(x)

    def features(self, t: int, msg: Features) -> None:
        c = self.canvas
        b = self._buf(msg.robot)
        if not b.feat_seen:  # initial and desired features: static, once, under the current
            b.feat_seen = True
            for kind, S in (("initial", msg.current), ("desired", msg.desired)):
                c.static(
                    c.path(f"image/{kind}", msg.robot),
                    rr.Points2D(_image_points(S), colors=[FEATURE_COLORS[kind]],
                                radii=ui(6.0 if kind == "desired" else 4.0),
                                labels=[f"{kind} {j + 1}" for j in range(len(S) // 2)],
                                show_labels=False, draw_order=DRAW_ORDER["active_set"]),
                )
        b.feat_t.append(t)
        now = _image_points(msg.current)
        b.feat_now.append(now)
        b.history.append(now)
        P = np.asarray(msg.predicted, dtype=np.float64)
        strips: list[FloatArray] = []
        if P.ndim == 2 and P.shape[0] >= 1 and P.shape[1] == len(msg.current):
            full = np.vstack([np.asarray(msg.current, np.float64)[None, :], P])
            strips = [_image_points(full[:, 2 * j : 2 * j + 2].ravel())
                      for j in range(P.shape[1] // 2)]
        b.feat_pred.append(strips)

    def flush(self) -> None:
        c = self.canvas
        for robot, b in self._robots.items():
            if b.feat_t:
                entity = c.path("image/current", robot)
                c.once(entity, rr.Points2D.from_fields(colors=[FEATURE_COLORS["current"]],
                                                       radii=ui(4.0),
                                                       draw_order=DRAW_ORDER["robot"]))
                c.rec.send_columns(
                    entity, indexes=[times(b.feat_t)],
                    columns=rr.Points2D.columns(positions=np.vstack(b.feat_now)).partition(
                        [len(x) for x in b.feat_now]),
                )
                H = np.stack(b.history)  # (samples, N_v, 2)
                per_feature = [trail_rows(H[:, j, :], b.sent) for j in range(H.shape[1])]
                rows = [[r[0] for r in row if r] for row in zip(*per_feature, strict=True)]
                b.sent = len(H)
                c.strips(c.path("image/trajectory", robot), b.feat_t, rows,
                         color=FEATURE_TRAJECTORY_COLOR, width=1.0, layer="trail")
                c.strips(c.path("image/predicted", robot), b.feat_t, b.feat_pred,
                         color=PREDICTION_COLOR, width=1.0, layer="prediction")
            if b.dec_t:
                for i, (n, vals) in enumerate(b.dec.items()):
                    c.scalars(c.path(f"plots/vpc/{n}", robot), b.dec_t, np.asarray(vals),
                              name=n, color=SERIES_COLORS[i % len(SERIES_COLORS)])
            b.clear()

    def panels(self) -> Panels:
        return Panels(
            top=(plane_view("Image plane: features (Y, X) [normalised, -]", "/image",
                            x="Y [-]", y="X [-]"),),
            middle=(rrb.Tabs(
                time_series("Feature error ‖S − S*‖, terminal margin [-]", "/plots/vpc",
                            contents=["/plots/vpc/feature_error/**",
                                      "/plots/vpc/terminal_margin/**"]),
                time_series("Clearance margin [m]", "/plots/vpc",
                            contents=["/plots/vpc/clearance_margin/**"], legend=False),
                time_series("Merged moves N_m [-]", "/plots/vpc", contents=["/plots/vpc/N_m/**"],
                            legend=False),
            ),),
        )


__all__ = ["VPC_DECISIONS", "VpcView"]
