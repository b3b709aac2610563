"""Linear robot models z+ = A z + B u + G_w w, with box inputs and polyhedral states."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from oatrace.core import ConfigError, FloatArray


@runtime_checkable
class Model(Protocol):
    """A discrete-time robot model.

    ``step(z, u, w)`` returns the successor state (n,) after one sample time dt [s]
    under input u (m,) and disturbance w.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    dt: float
    position_index: tuple[int, ...]

    def step(self, z: FloatArray, u: FloatArray, w: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class LinearModel:
    """z+ = A z + B u + G_w w; ||w||_2 <= w_bound; u_lower <= u <= u_upper; state_H z <= state_g.

    A: (n, n), B: (n, m), G_w: (n, q). position_index: indices of the planar position in z.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    dt: float
    A: FloatArray
    B: FloatArray
    G_w: FloatArray
    w_bound: float
    u_lower: FloatArray
    u_upper: FloatArray
    state_H: FloatArray
    state_g: FloatArray
    position_index: tuple[int, ...]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    def step(self, z: FloatArray, u: FloatArray, w: FloatArray) -> FloatArray:
        return self.A @ z + self.B @ u + self.G_w @ w

    def equilibrium_input(self, z_eq: FloatArray) -> FloatArray:
        """u_eq with A z_eq + B u_eq = z_eq (least squares); raises if z_eq is no equilibrium."""
        u_eq, *_ = np.linalg.lstsq(self.B, z_eq - self.A @ z_eq, rcond=None)
        if np.linalg.norm(self.A @ z_eq + self.B @ u_eq - z_eq) > 1e-9:
            raise ConfigError(f"{z_eq.tolist()} is not an equilibrium of {self.name}")
        return np.asarray(u_eq, dtype=np.float64)


def double_integrator(
    *, dt: float, a_max: float, v_max: float, w_bound: float
) -> LinearModel:
    """Planar double integrator z = (x, y, vx, vy), u = (ax, ay), exact zero-order hold.

    A = [[I, dt I], [0, I]], B = [[dt^2/2 I], [dt I]], G_w = I_4 (w in m and m/s),
    |ax|, |ay| <= a_max [m/s^2], |vx|, |vy| <= v_max [m/s] (speed box).
    """
    if dt <= 0 or a_max <= 0 or v_max <= 0 or w_bound < 0:
        raise ConfigError("double integrator needs dt, a_max, v_max > 0 and w_bound >= 0")
    I2 = np.eye(2)
    A = np.block([[I2, dt * I2], [np.zeros((2, 2)), I2]])
    B = np.vstack([0.5 * dt**2 * I2, dt * I2])
    H = np.array([[0, 0, 1, 0], [0, 0, -1, 0], [0, 0, 0, 1], [0, 0, 0, -1]], dtype=float)
    return LinearModel(
        name="double_integrator",
        state_names=("x", "y", "vx", "vy"),
        input_names=("ax", "ay"),
        dt=dt,
        A=A,
        B=B,
        G_w=np.eye(4),
        w_bound=w_bound,
        u_lower=-a_max * np.ones(2),
        u_upper=a_max * np.ones(2),
        state_H=H,
        state_g=v_max * np.ones(4),
        position_index=(0, 1),
    )
