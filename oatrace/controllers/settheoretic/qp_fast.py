"""Exact solver of the online program (seed 000 (55)-(57)) for two inputs, plain Python floats.

With d = [x; u - u_eq], x = z - c, and W = W_k, the program

    minimise alpha*gamma_z + beta*gamma_u
    s.t. d^T W^{-1} d <= gamma_z <= 1,  u^T R u <= gamma_u,  u_lower <= u <= u_upper

is, at gamma_z = q(u), gamma_u = u^T R u, the strictly convex problem in u in R^2

    minimise f(u) = alpha q(u) + beta u^T R u   s.t.  q(u) <= 1,  u in box,

    q(u) = (u - u_s)^T H (u - u_s) + l,   H = (W^{-1})_uu,
    u_s = u_eq + W_ux W_xx^{-1} x  (the selector),   l = x^T W_xx^{-1} x  (the level of z).

Candidates (the optimum is one of them, by convexity and uniqueness):
1. the unconstrained minimiser (alpha H + beta R) u = alpha H u_s, if feasible;
2. the minimiser on the ellipse q = 1 ignoring the box: u(t) = u_s + e(t),
   e(t) = -t (H + t R)^{-1} R u_s, t in (0, beta/alpha], with e^T H e increasing in t; the
   root of e^T H e = 1 - l by safeguarded Newton/bisection, if inside the box;
3. on each of the 4 box faces, the 1-D minimiser clipped to [box range ∩ ellipse slice].
The best feasible candidate is returned.
"""

from __future__ import annotations

import math

import numpy as np

from oatrace.core import FloatArray, SolveStatus

_BOX_TOL = 1e-12


class FastSet:
    """Per-set constants of the fast solver (plain floats, precomputed once per set)."""

    __slots__ = (
        "n", "c", "ueq", "Pinv", "Ks", "h11", "h12", "h22",
        "f11", "f12", "f22", "fdet", "r11", "r12", "r22",
        "alpha", "beta", "lo", "hi", "tmax",
    )  # fmt: skip

    def __init__(
        self,
        center: FloatArray,
        u_eq: FloatArray,
        W: FloatArray,
        alpha: float,
        beta: float,
        R_u: FloatArray,
        u_lower: FloatArray,
        u_upper: FloatArray,
    ) -> None:
        n = center.size
        if u_eq.size != 2:
            raise ValueError("qp_fast handles exactly two inputs")
        Wxx, Wux = W[:n, :n], W[n:, :n]
        Pinv = np.linalg.inv(Wxx)
        Pinv = 0.5 * (Pinv + Pinv.T)
        Ks = Wux @ Pinv
        S = W[n:, n:] - Ks @ Wux.T  # Schur complement; H = S^{-1}
        H = np.linalg.inv(0.5 * (S + S.T))
        H = 0.5 * (H + H.T)
        R = np.asarray(R_u, float)
        F = alpha * H + beta * R
        self.n = n
        self.c = tuple(float(v) for v in center)
        self.ueq = tuple(float(v) for v in u_eq)
        self.Pinv = tuple(tuple(float(v) for v in row) for row in Pinv)
        self.Ks = tuple(tuple(float(v) for v in row) for row in Ks)
        self.h11, self.h12, self.h22 = float(H[0, 0]), float(H[0, 1]), float(H[1, 1])
        self.f11, self.f12, self.f22 = float(F[0, 0]), float(F[0, 1]), float(F[1, 1])
        self.fdet = self.f11 * self.f22 - self.f12 * self.f12
        self.r11, self.r12, self.r22 = float(R[0, 0]), float(R[0, 1]), float(R[1, 1])
        self.alpha, self.beta = float(alpha), float(beta)
        self.lo = (float(u_lower[0]), float(u_lower[1]))
        self.hi = (float(u_upper[0]), float(u_upper[1]))
        self.tmax = self.beta / self.alpha


def level_and_selector(s: FastSet, z) -> tuple[float, float, float]:
    """(l, u_s1, u_s2): level x^T W_xx^{-1} x and selector u_eq + W_ux W_xx^{-1} x."""
    c = s.c
    x = [z[i] - c[i] for i in range(s.n)]
    lvl = 0.0
    for i, row in enumerate(s.Pinv):
        acc = 0.0
        for j, p in enumerate(row):
            acc += p * x[j]
        lvl += x[i] * acc
    k0, k1 = s.Ks
    us1 = s.ueq[0]
    us2 = s.ueq[1]
    for j in range(s.n):
        us1 += k0[j] * x[j]
        us2 += k1[j] * x[j]
    return lvl, us1, us2


def solve(
    s: FastSet, z, level_tol: float = 1e-9
) -> tuple[tuple[float, float], float, SolveStatus, int]:
    """Exact optimum of the online program: returns ((u1, u2), objective, status, iterations).

    z: state (sequence of n floats). status INFEASIBLE when the level of z exceeds 1 + level_tol.
    """
    lvl, us1, us2 = level_and_selector(s, z)
    if lvl > 1.0 + level_tol:
        return (us1, us2), math.nan, SolveStatus.INFEASIBLE, 0
    rho2 = 1.0 - lvl
    if rho2 < 0.0:
        rho2 = 0.0
    h11, h12, h22 = s.h11, s.h12, s.h22
    r11, r12, r22 = s.r11, s.r12, s.r22
    alpha, beta = s.alpha, s.beta
    lo1, lo2 = s.lo
    hi1, hi2 = s.hi

    def obj(u1: float, u2: float) -> float:
        e1 = u1 - us1
        e2 = u2 - us2
        q = h11 * e1 * e1 + 2.0 * h12 * e1 * e2 + h22 * e2 * e2 + lvl
        return alpha * q + beta * (r11 * u1 * u1 + 2.0 * r12 * u1 * u2 + r22 * u2 * u2)

    def in_box(u1: float, u2: float) -> bool:
        return lo1 - _BOX_TOL <= u1 <= hi1 + _BOX_TOL and lo2 - _BOX_TOL <= u2 <= hi2 + _BOX_TOL

    # 1. unconstrained minimiser: (alpha H + beta R) u = alpha H u_s
    b1 = alpha * (h11 * us1 + h12 * us2)
    b2 = alpha * (h12 * us1 + h22 * us2)
    u1 = (s.f22 * b1 - s.f12 * b2) / s.fdet
    u2 = (s.f11 * b2 - s.f12 * b1) / s.fdet
    e1 = u1 - us1
    e2 = u2 - us2
    qe = h11 * e1 * e1 + 2.0 * h12 * e1 * e2 + h22 * e2 * e2
    iters = 0
    if qe <= rho2:
        if in_box(u1, u2):
            return (u1, u2), obj(u1, u2), SolveStatus.OPTIMAL, 0
        # the ellipse is inactive at the ellipse-only optimum: optimum on the box boundary
    else:
        # 2. ellipse-constrained minimiser without box: root of phi(t) = e(t)^T H e(t) - rho2
        Ru1 = r11 * us1 + r12 * us2
        Ru2 = r12 * us1 + r22 * us2
        tl, th = 0.0, s.tmax
        t = th
        e1 = e2 = 0.0
        for _ in range(200):
            iters += 1
            a11 = h11 + t * r11
            a12 = h12 + t * r12
            a22 = h22 + t * r22
            det = a11 * a22 - a12 * a12
            # e = -t A^{-1} R u_s
            e1 = -t * (a22 * Ru1 - a12 * Ru2) / det
            e2 = -t * (a11 * Ru2 - a12 * Ru1) / det
            He1 = h11 * e1 + h12 * e2
            He2 = h12 * e1 + h22 * e2
            phi = e1 * He1 + e2 * He2 - rho2
            if phi > 0.0:
                th = t
            else:
                tl = t
            if abs(phi) <= 1e-15 * (1.0 + rho2) or th - tl <= 1e-16 * (1.0 + th):
                break
            # de/dt = -A^{-1} R u, u = u_s + e
            w1 = r11 * (us1 + e1) + r12 * (us2 + e2)
            w2 = r12 * (us1 + e1) + r22 * (us2 + e2)
            d1 = -(a22 * w1 - a12 * w2) / det
            d2 = -(a11 * w2 - a12 * w1) / det
            dphi = 2.0 * (He1 * d1 + He2 * d2)
            tn = t - phi / dphi if dphi > 0.0 else -1.0
            t = tn if tl < tn < th else 0.5 * (tl + th)
        u1 = us1 + e1
        u2 = us2 + e2
        if in_box(u1, u2):
            u1 = min(max(u1, lo1), hi1)
            u2 = min(max(u2, lo2), hi2)
            return (u1, u2), obj(u1, u2), SolveStatus.OPTIMAL, iters
    # 3. the four box faces
    best = None
    bestf = math.inf
    for fixed, bval in ((0, lo1), (0, hi1), (1, lo2), (1, hi2)):
        if fixed == 0:
            ei = bval - us1
            hii, hij, hjj = h11, h12, h22
            rij, rjj = r12, r22
            usj, loj, hij_box = us2, lo2, hi2
        else:
            ei = bval - us2
            hii, hij, hjj = h22, h12, h11
            rij, rjj = r12, r11
            usj, loj, hij_box = us1, lo1, hi1
        # ellipse slice in e_j: hjj e_j^2 + 2 hij ei e_j + hii ei^2 - rho2 <= 0
        disc = (hij * ei) ** 2 - hjj * (hii * ei * ei - rho2)
        if disc < 0.0:
            continue
        sq = math.sqrt(disc)
        smin = usj + (-hij * ei - sq) / hjj
        smax = usj + (-hij * ei + sq) / hjj
        a = max(smin, loj)
        b = min(smax, hij_box)
        if a > b:
            continue
        # 1-D minimiser of alpha q + beta u^T R u over s = u_j
        sstar = (alpha * (hjj * usj - hij * ei) - beta * rij * bval) / (alpha * hjj + beta * rjj)
        sv = min(max(sstar, a), b)
        uu = (bval, sv) if fixed == 0 else (sv, bval)
        fv = obj(uu[0], uu[1])
        if fv < bestf:
            bestf, best = fv, uu
    if best is None:
        return (us1, us2), math.nan, SolveStatus.INFEASIBLE, iters
    return best, bestf, SolveStatus.OPTIMAL, iters
