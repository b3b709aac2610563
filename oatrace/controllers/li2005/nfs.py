"""The neural-fuzzy systems of seed 003 (15), (18), (22), (23): one MISO system per element
of h, all evaluated at once.

Rule j of system k fires with mu_kj = prod_i exp(-((x_i - m_kji) / sigma_kji)^2); the output
is f_k = sum_j w_kj mu_kj / sum_j mu_kj (15). The product is formed in the log domain and
normalised by its largest term (a softmax): with the initial widths (18), sigma = range /
N_r, the raw products underflow to 0/0 for almost every input, while the ratio (15) is
well defined. The derivatives are (23) with p_kj = mu_kj / sum_j mu_kj:
dh/dw_kj = p_kj, dh/dm_kji = 2 (x_i - m_kji)(w_kj - h_k) / sigma_kji^2 p_kj,
dh/dsigma_kji = (x_i - m_kji) / sigma_kji dh/dm_kji.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oatrace.core import FloatArray


@dataclass
class NeuralFuzzy:
    """K systems of N_r rules over N_i inputs: means m (K, N_r, N_i), widths sigma (K, N_r,
    N_i), centroids w (K, N_r). ``sigma0``: the initial widths (the projection floor's scale)."""

    m: FloatArray
    sigma: FloatArray
    w: FloatArray
    sigma0: FloatArray

    @classmethod
    def initial(cls, x_lo: FloatArray, x_hi: FloatArray, h_lo: FloatArray, h_hi: FloatArray,
                n_rules: int) -> NeuralFuzzy:
        """The initialisation (18): m_kji = x_lo_i + j (x_hi_i - x_lo_i) / N_r, sigma_kji =
        (x_hi_i - x_lo_i) / N_r, w_kj = h_lo_k + j (h_hi_k - h_lo_k) / N_r, j = 1..N_r."""
        x_lo, x_hi = np.asarray(x_lo, float), np.asarray(x_hi, float)
        h_lo, h_hi = np.asarray(h_lo, float), np.asarray(h_hi, float)
        K = h_lo.size
        j = np.arange(1, n_rules + 1, dtype=float)[:, None]
        m = np.broadcast_to(x_lo + j * (x_hi - x_lo) / n_rules, (K, n_rules, x_lo.size)).copy()
        sigma = np.broadcast_to((x_hi - x_lo) / n_rules, m.shape).copy()
        w = h_lo[:, None] + j.T * (h_hi - h_lo)[:, None] / n_rules
        return cls(m=m, sigma=sigma, w=w, sigma0=sigma.copy())

    def evaluate(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(h (K,), p (K, N_r), u = (x - m) / sigma (K, N_r, N_i)) at input x (N_i,)."""
        u = (np.asarray(x, float)[None, None, :] - self.m) / self.sigma
        logit = -np.einsum("kji,kji->kj", u, u)
        logit -= logit.max(axis=1, keepdims=True)
        p = np.exp(logit)
        p /= p.sum(axis=1, keepdims=True)
        return np.einsum("kj,kj->k", self.w, p), p, u

    def adapt(self, x: FloatArray, s: FloatArray, dt: float, gammas: tuple[float, float, float],
              sigma_floor: float) -> FloatArray:
        """One explicit Euler step of (22) over dt [s] with s (K,); returns h before it.

        m' = -Gamma_m s_k dh_k/dm, sigma' = -Gamma_s s_k dh_k/dsigma, w' = -Gamma_w s_k
        dh_k/dw; sigma is then projected onto [sigma_floor sigma_0, inf).
        """
        g_m, g_s, g_w = gammas
        h, p, u = self.evaluate(x)
        coef = 2.0 * (self.w - h[:, None]) * p  # (K, N_r)
        dh_dm = coef[:, :, None] * u / self.sigma
        dh_ds = dh_dm * u
        sk = np.asarray(s, float)[:, None]
        self.w = self.w - dt * g_w * sk * p
        self.m = self.m - dt * g_m * sk[:, :, None] * dh_dm
        self.sigma = np.maximum(self.sigma - dt * g_s * sk[:, :, None] * dh_ds,
                                sigma_floor * self.sigma0)
        return h

    def norms(self) -> FloatArray:
        """(||m||_F, ||sigma||_F, ||w||_F) over every system."""
        return np.array([np.linalg.norm(self.m), np.linalg.norm(self.sigma),
                         np.linalg.norm(self.w)])
