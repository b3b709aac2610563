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
    under input u (m,) and disturbance w. ``position_index``: the indices of the robot's
    position in z, 2 (planar) or 3 (spatial).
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

    A: (n, n), B: (n, m), G_w: (n, q). position_index: indices of the position in z (2 or 3).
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
    *, dt: float, a_max: float, v_max: float, w_bound: float, dim: int = 2
) -> LinearModel:
    """Double integrator in the plane (dim 2: z = (x, y, vx, vy), u = (ax, ay)) or in space
    (dim 3: z = (x, y, z, vx, vy, vz), u = (ax, ay, az)), exact zero-order hold.

    A = [[I, dt I], [0, I]], B = [[dt^2/2 I], [dt I]], G_w = I_{2 dim} (w in m and m/s),
    |a_i| <= a_max [m/s^2], |v_i| <= v_max [m/s] (speed box); the position is z[:dim].

    >>> double_integrator(dt=0.5, a_max=1.0, v_max=1.0, w_bound=0.0, dim=3).position_index
    (0, 1, 2)
    """
    if dt <= 0 or a_max <= 0 or v_max <= 0 or w_bound < 0:
        raise ConfigError("double integrator needs dt, a_max, v_max > 0 and w_bound >= 0")
    if dim not in (2, 3):
        raise ConfigError(f"double integrator dim must be 2 or 3, got {dim}")
    axes = ("x", "y", "z")[:dim]
    I = np.eye(dim)
    A = np.block([[I, dt * I], [np.zeros((dim, dim)), I]])
    B = np.vstack([0.5 * dt**2 * I, dt * I])
    H = np.zeros((2 * dim, 2 * dim))
    for j in range(dim):
        H[2 * j, dim + j], H[2 * j + 1, dim + j] = 1.0, -1.0
    return LinearModel(
        name="double_integrator" if dim == 2 else "double_integrator_3d",
        state_names=(*axes, *(f"v{a}" for a in axes)),
        input_names=tuple(f"a{a}" for a in axes),
        dt=dt,
        A=A,
        B=B,
        G_w=np.eye(2 * dim),
        w_bound=w_bound,
        u_lower=-a_max * np.ones(dim),
        u_upper=a_max * np.ones(dim),
        state_H=H,
        state_g=v_max * np.ones(2 * dim),
        position_index=tuple(range(dim)),
    )
