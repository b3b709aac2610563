"""The one-box test scene several design tests share: the double integrator of the
reference (dt 0.5 s, |a| <= 0.5 m/s^2, |v| <= 0.4 m/s, |w| <= 0.005), an 8 m x 8 m
environment with the box [3, 5]^2 between the start (6, 2) and the goal (2, 6), robot
radius 0.3 m. Its unperturbed design is the session fixture ``box_free_design``
(tests/controllers/conftest.py), designed once for every test that compares against it."""

from __future__ import annotations

import numpy as np

from oatrace.controllers.settheoretic import Scene, SetTheoreticConfig
from oatrace.models import double_integrator
from oatrace.sets import Polytope

CFG = SetTheoreticConfig(
    lam=0.99, terminal_lam=0.95, saturation_tol=1e-2, position_weight=10.0, shrink=0.8
)
MODEL = double_integrator(dt=0.5, a_max=0.5, v_max=0.4, w_bound=0.005)
BOX = Polytope.box([3.0, 3.0], [5.0, 5.0])
SCENE = Scene(goal=np.array([2.0, 6.0, 0.0, 0.0]), start=np.array([6.0, 2.0, 0.0, 0.0]),
              obstacles=[BOX], env_lo=np.zeros(2), env_hi=np.array([8.0, 8.0]),
              robot_radius=0.3, obstacle_names=["box"])
