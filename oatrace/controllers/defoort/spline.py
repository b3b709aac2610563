"""Cubic B-spline parametrisation of the flat outputs (x, y) (seed 002 (17)) and the
unicycle's differential flatness (16): theta = atan2(y', x'), v = ||p'||,
w = (x' y'' - y' x'') / ||p'||^2."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from oatrace.core import FloatArray

DEGREE = 3
_V_SMALL = 1e-9


def clamped_knots(n_ctrl: int, horizon_s: float) -> FloatArray:
    """Clamped uniform knot vector of a cubic spline with n_ctrl control points on [0, T_p]
    (n_ctrl + 4 knots)."""
    inner = np.linspace(0.0, horizon_s, n_ctrl - DEGREE + 1)
    return np.concatenate([np.zeros(DEGREE), inner, np.full(DEGREE, horizon_s)])


@dataclass(frozen=True)
class Basis:
    """Basis matrices at the samples tau_j = j h, j = 0..n_s: p(tau_j) = B0[j] @ C,
    p'(tau_j) = B1[j] @ C, p''(tau_j) = B2[j] @ C for control points C (n_ctrl, 2)."""

    knots: FloatArray
    tau: FloatArray
    B0: FloatArray
    B1: FloatArray
    B2: FloatArray

    @property
    def n_ctrl(self) -> int:
        return int(self.B0.shape[1])


def basis(n_ctrl: int, horizon_s: float, n_samples: int) -> Basis:
    """The `Basis` of n_ctrl control points, horizon T_p [s], n_samples + 1 samples."""
    knots = clamped_knots(n_ctrl, horizon_s)
    tau = np.linspace(0.0, horizon_s, n_samples + 1)
    eye = BSpline(knots, np.eye(n_ctrl), DEGREE, extrapolate=False)
    mats = [np.asarray(eye.derivative(d)(tau) if d else eye(tau), float) for d in range(3)]
    return Basis(knots, tau, *mats)


def evaluate(knots: FloatArray, C: FloatArray, tau: FloatArray, horizon_s: float
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(p, p', p'') at tau (k,), each (k, 2); after the horizon the plan holds its end
    (p(T_p), zero derivatives)."""
    tau = np.asarray(tau, float)
    spl = BSpline(knots, C, DEGREE, extrapolate=False)
    tc = np.clip(tau, 0.0, horizon_s)
    p = np.asarray(spl(tc), float)
    d1 = np.asarray(spl.derivative(1)(tc), float)
    d2 = np.asarray(spl.derivative(2)(tc), float)
    after = tau > horizon_s
    d1[after] = 0.0
    d2[after] = 0.0
    return p, d1, d2


def flat_to_unicycle(d1: FloatArray, d2: FloatArray, theta_prev: float
                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(theta, v, w) of the flat derivatives (k, 2) (16); where v ~ 0 the heading is
    carried from the previous sample (theta_prev before the first)."""
    v = np.hypot(d1[:, 0], d1[:, 1])
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    w = np.where(v > _V_SMALL, cross / np.maximum(v, _V_SMALL) ** 2, 0.0)
    theta = np.empty_like(v)
    prev = theta_prev
    for j in range(v.size):
        if v[j] > _V_SMALL:
            a = float(np.arctan2(d1[j, 1], d1[j, 0]))
            prev = prev + float(np.angle(np.exp(1j * (a - prev))))  # unwrapped
        theta[j] = prev
    return theta, v, w
