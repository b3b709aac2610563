"""Kinematic unicycle with a bounded input perturbation (seed 002, SPEC 4.3).

    x' = (v + dv) cos(theta),  y' = (v + dv) sin(theta),  theta' = w + dw,

|v| <= v_max, |w| <= w_max for the commanded input u = (v, w); the perturbation
w_d = (dv, dw) with |dv| <= eps_v, |dw| <= eps_w is drawn by the simulation. Inputs are held
over the sample time dt, so the successor is exact (an arc, or a segment when w + dw = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oatrace.core import ConfigError, FloatArray

_EPS_W = 1e-12


def unicycle_step(z: FloatArray, v: float, w: float, dt: float) -> FloatArray:
    """Exact successor of z = (x, y, theta) under (v, w) held over dt [s]."""
    x, y, th = float(z[0]), float(z[1]), float(z[2])
    if abs(w) < _EPS_W:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])
    th1 = th + w * dt
    r = v / w
    return np.array([x + r * (math.sin(th1) - math.sin(th)),
                     y - r * (math.cos(th1) - math.cos(th)), th1])


def applied_velocity(z: FloatArray, z1: FloatArray, dt: float) -> FloatArray:
    """The (v, w) held over dt that moved z to z1 (inverse of `unicycle_step`): w from the
    heading change, v from the chord length 2 (v / w) sin(w dt / 2) signed by the direction."""
    dth = float(z1[2] - z[2])
    d = np.asarray(z1[:2], float) - np.asarray(z[:2], float)
    mid = float(z[2]) + 0.5 * dth
    chord = float(d[0] * math.cos(mid) + d[1] * math.sin(mid))
    half = 0.5 * dth
    scale = 1.0 if abs(half) < 1e-9 else half / math.sin(half)
    return np.array([chord * scale / dt, dth / dt])


@dataclass(frozen=True)
class Unicycle:
    """z = (x, y, theta) [m, m, rad], u = (v, w) [m/s, rad/s], disturbance w = (dv, dw).

    dt: sample time [s]; v_max, w_max: input bounds; eps_v, eps_w: perturbation bounds.
    """

    dt: float
    v_max: float
    w_max: float
    eps_v: float = 0.0
    eps_w: float = 0.0
    name: str = "unicycle"
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("v", "w")
    position_index: tuple[int, ...] = (0, 1)

    def __post_init__(self) -> None:
        for f in ("dt", "v_max", "w_max"):
            if not getattr(self, f) > 0:
                raise ConfigError(f"unicycle {f} must be > 0, got {getattr(self, f)!r}")
        if not (0 <= self.eps_v < self.v_max and 0 <= self.eps_w < self.w_max):
            raise ConfigError("unicycle perturbation bounds need 0 <= eps_v < v_max and "
                              "0 <= eps_w < w_max")

    @property
    def u_lower(self) -> FloatArray:
        return np.array([-self.v_max, -self.w_max])

    @property
    def u_upper(self) -> FloatArray:
        return np.array([self.v_max, self.w_max])

    def step(self, z: FloatArray, u: FloatArray, w: FloatArray) -> FloatArray:
        """z+ after dt under the commanded u (2,) and the perturbation w = (dv, dw) (2,)."""
        return unicycle_step(z, float(u[0] + w[0]), float(u[1] + w[1]), self.dt)


__all__ = ["Unicycle", "applied_velocity", "unicycle_step"]
