"""The rerun view of visual predictive control (``vpc``, seed 001).

Entities:

- ``map/landmark`` (the landmark's (x, y); ModelInfo ``landmark``, (3,) or (n, 3) [m]),
  ``map/goal_camera`` (the camera goal pose (x, y, theta); ModelInfo ``goal.camera``);
- ``image/initial``, ``image/desired`` (static), ``image/current`` (over time) and
  ``image/predicted`` (the features along the logged plan, one strip per feature);
  the image plane shows (Y, -X): Y to the right, X (up in the camera) up;
- ``plots/vpc/<name>`` for the step decision values of `VPC_DECISIONS`.

With several robots the per-robot entities get a ``/<robot>`` suffix.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from oatrace.core import FloatArray
from oatrace.record.rerun_views._base import (
    GOAL_COLOR,
    PREDICTION_COLOR,
    SERIES_COLORS,
    Canvas,
    FamilyView,
    Panels,
    membership_panel,
    times,
    ui,
)
from oatrace.trace import ControllerStep, Features, Message, ModelInfo, VpcParams

LANDMARK_COLOR = (220, 30, 30, 255)
FEATURE_COLORS = {"current": (30, 90, 220, 255), "initial": (40, 170, 40, 255),
                  "desired": (220, 30, 30, 255)}
VPC_DECISIONS = ("feature_error", "terminal_margin", "clearance_margin", "N_m")
"""Decision values of a VPC step plotted at ``plots/vpc/<name>`` (missing: NaN)."""


def _image_points(S: FloatArray) -> FloatArray:
    """(N_v, 2) display points (Y_j, -X_j) of features S = (X_1, Y_1, ...)."""
    S = np.asarray(S, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([S[:, 1], -S[:, 0]])


@dataclass
class _Buffer:
    """Buffered image features and decision values of one robot."""

    feat_t: list[int] = field(default_factory=list)
    feat_now: list[FloatArray] = field(default_factory=list)
    feat_pred: list[list[FloatArray]] = field(default_factory=list)
    dec_t: list[int] = field(default_factory=list)
    dec: dict[str, list[float]] = field(default_factory=dict)
    feat_seen: bool = False

    def clear(self) -> None:
        """Drop the flushed rows; keep whether the static features are logged."""
        for lst in (self.feat_t, self.feat_now, self.feat_pred, self.dec_t):
            lst.clear()
        self.dec = {}


class VpcView(FamilyView):
    """Landmark and camera goal on the map, the image plane and the VPC margins."""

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
        c.static("map/landmark", rr.Points2D(L[:, :2], colors=[LANDMARK_COLOR], radii=ui(4.0)))
        g = np.asarray(p.goal_camera, dtype=np.float64).ravel()
        c.static(
            "map/goal_camera",
            rr.Arrows2D(origins=[g[:2]], vectors=[0.5 * np.array([np.cos(g[2]), np.sin(g[2])])],
                        colors=[GOAL_COLOR], labels=["goal camera"]),
        )

    def step(self, t: int, msg: ControllerStep) -> None:
        if not any(n in msg.decision for n in VPC_DECISIONS):
            return
        b = self._buf(msg.robot)
        b.dec_t.append(t)
        for n in VPC_DECISIONS:
            v = msg.decision.get(n)
            b.dec.setdefault(n, []).append(
                float(np.asarray(v).ravel()[0]) if v is not None and np.size(v) else np.nan
            )

    def features(self, t: int, msg: Features) -> None:
        c = self.canvas
        b = self._buf(msg.robot)
        if not b.feat_seen:  # initial and desired features: static, once
            b.feat_seen = True
            for kind, S in (("initial", msg.current), ("desired", msg.desired)):
                c.static(
                    c.path(f"image/{kind}", msg.robot),
                    rr.Points2D(_image_points(S), colors=[FEATURE_COLORS[kind]], radii=ui(5.0),
                                labels=[f"{kind} {j + 1}" for j in range(len(S) // 2)]),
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
        c = self.canvas
        for robot, b in self._robots.items():
            if b.feat_t:
                entity = c.path("image/current", robot)
                c.once(entity, rr.Points2D.from_fields(colors=[FEATURE_COLORS["current"]],
                                                       radii=ui(4.0)))
                c.rec.send_columns(
                    entity, indexes=[times(b.feat_t)],
                    columns=rr.Points2D.columns(positions=np.vstack(b.feat_now)).partition(
                        [len(x) for x in b.feat_now]),
                )
                c.strips(c.path("image/predicted", robot), b.feat_t, b.feat_pred,
                         color=PREDICTION_COLOR, width=1.0)
            if b.dec_t:
                for i, (n, vals) in enumerate(b.dec.items()):
                    c.scalars(c.path(f"plots/vpc/{n}", robot), b.dec_t, np.asarray(vals),
                              name=n, color=SERIES_COLORS[i % len(SERIES_COLORS)])
            b.clear()

    def panels(self) -> Panels:
        # The VPC fills ControllerStep.k with -1; its membership panel is kept as before.
        return Panels(
            top=(rrb.Spatial2DView(name="Image plane (Y, -X)", origin="/image"),),
            middle=(rrb.TimeSeriesView(name="VPC: error, margins, N_m", origin="/plots/vpc"),
                    membership_panel()),
        )


__all__ = ["VPC_DECISIONS", "VpcView"]
