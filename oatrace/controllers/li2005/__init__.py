"""Obstacle avoidance of a redundant nonholonomic mobile modular manipulator by self-motion
and a robust adaptive neural-fuzzy controller (seed 003, Li & Liu 2005).

- `model`: `ManipulatorGeometry` (reconstructed platform and DH arm) and
  `MobileManipulator` (kinematics (1)-(5), Pinocchio dynamics (9), reduction (10)); the only
  module that imports pinocchio (when a model is built).
- `planner`: `task_space` (J^+, null basis, J_E of (6)-(8)), `candidate_points`,
  `self_motion` ((11)-(14)).
- `nfs`: `NeuralFuzzy` ((15), (18), (22), (23)).
- `online`: `SpatialPath` (x_d(t)) and `Li2005Controller` (the law (16)-(22)).
- `config`: `Li2005Config` (section-4 gains and the reconstructed knobs).
"""

from oatrace.controllers.li2005.config import WEIGHTINGS, Li2005Config
from oatrace.controllers.li2005.model import ManipulatorGeometry, MobileManipulator
from oatrace.controllers.li2005.nfs import NeuralFuzzy
from oatrace.controllers.li2005.online import Li2005Controller, SpatialPath
from oatrace.controllers.li2005.planner import (
    CandidatePoint,
    SelfMotion,
    TaskSpace,
    candidate_points,
    self_motion,
    task_space,
)

__all__ = [
    "WEIGHTINGS",
    "CandidatePoint",
    "Li2005Config",
    "Li2005Controller",
    "ManipulatorGeometry",
    "MobileManipulator",
    "NeuralFuzzy",
    "SelfMotion",
    "SpatialPath",
    "TaskSpace",
    "candidate_points",
    "self_motion",
    "task_space",
]
