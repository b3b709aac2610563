"""Robust tracking between updates (seed 002 (21)-(22)): a saturated tracking law plus an
integral sliding-mode (ISM) term rejecting the input perturbation |dv| < eps_v, |dw| < eps_w.

Errors in the robot frame (21): with the reference q_r = (x_r, y_r, theta_r),

    e1 =  cos(theta) (x_r - x) + sin(theta) (y_r - y)
    e2 = -sin(theta) (x_r - x) + cos(theta) (y_r - y)
    e3 = wrap(theta_r - theta).

Nominal law (saturated, after Jiang et al.): with n = sqrt(1 + e1^2 + e2^2)

    v_n = v_r cos(e3) + k1 e1 / n,     w_n = w_r + v_r (k2 e2 / n + k3 sin(e3)),

so |v_n - v_r cos e3| <= k1 and |w_n - w_r| <= |v_r| (k2 + k3) whatever the error.

ISM (22), sampled: q' = G(theta) (u + d) with G^+ = [[cos, sin, 0], [0, 0, 1]]; the surface
s_k = sum_{j<k} (a_j - u_n,j) dt, a_j the velocity actually applied over step j (recovered
exactly from the measured q_j, q_{j+1}); then s_{k+1} - s_k = (u_s,k + d_k) dt and
u_s,k = -clip(s_k / dt, -K, K) with K = (eps_v, eps_w): the perturbation of the previous
step is cancelled (a perturbation held over several steps is rejected after one step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from oatrace.core import FloatArray
from oatrace.models import applied_velocity


def robot_frame_error(z: FloatArray, q_ref: FloatArray) -> FloatArray:
    """(e1, e2, e3) of (21): the reference seen from the robot."""
    dx, dy = float(q_ref[0] - z[0]), float(q_ref[1] - z[1])
    c, s = math.cos(float(z[2])), math.sin(float(z[2]))
    e3 = math.remainder(float(q_ref[2] - z[2]), 2 * math.pi)
    return np.array([c * dx + s * dy, -s * dx + c * dy, e3])


def nominal_law(e: FloatArray, v_r: float, w_r: float, k1: float, k2: float, k3: float
                ) -> FloatArray:
    """(v_n, w_n) of the saturated tracking law (module docstring)."""
    n = math.sqrt(1.0 + e[0] ** 2 + e[1] ** 2)
    return np.array([v_r * math.cos(e[2]) + k1 * e[0] / n,
                     w_r + v_r * (k2 * e[1] / n + k3 * math.sin(e[2]))])


@dataclass
class IsmTracker:
    """The sampled ISM state of one robot: s (2,), the last state and nominal input."""

    dt: float
    K: FloatArray
    s: FloatArray = field(default_factory=lambda: np.zeros(2))
    _z: FloatArray | None = None
    _u_n: FloatArray | None = None

    def reset(self) -> None:
        self.s = np.zeros(2)
        self._z = None
        self._u_n = None

    def step(self, z: FloatArray, u_n: FloatArray) -> FloatArray:
        """The ISM term u_s (2,) for the state z and this step's nominal input u_n."""
        if self._z is not None and self._u_n is not None:
            a = applied_velocity(self._z, z, self.dt)
            self.s = self.s + (a - self._u_n) * self.dt
        self._z = np.array(z, float)
        self._u_n = np.array(u_n, float)
        return np.asarray(-np.clip(self.s / self.dt, -self.K, self.K), float)
