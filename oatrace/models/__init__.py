"""Robot models: dynamics, state/input names, constraints."""

from oatrace.models._linear import LinearModel, Model, double_integrator
from oatrace.models._pan_camera import (
    NUMPY_OPS,
    PanCameraRobot,
    arc_distance,
    arc_step,
    camera_pose,
    equivalent_control,
    integrate,
    pan_camera_robot,
    points_from_features,
    predict_features,
    project_local,
    project_points,
    sinc,
)
from oatrace.models._unicycle import Unicycle, applied_velocity, unicycle_step

__all__ = [
    "NUMPY_OPS",
    "LinearModel",
    "Model",
    "PanCameraRobot",
    "Unicycle",
    "arc_distance",
    "applied_velocity",
    "arc_step",
    "camera_pose",
    "double_integrator",
    "equivalent_control",
    "integrate",
    "pan_camera_robot",
    "points_from_features",
    "predict_features",
    "project_local",
    "project_points",
    "sinc",
    "unicycle_step",
]
