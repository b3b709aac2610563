"""Ellipsoids and polytopes used by the controllers and the config validation.

The analysis layer does not use this module: certificates recompute their own
geometry from the recorded numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oatrace.core import FloatArray


@dataclass(frozen=True)
class Ellipsoid:
    """E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}; c: (n,), P: (n, n) symmetric > 0."""

    center: FloatArray
    P: FloatArray

    def level(self, z: FloatArray) -> FloatArray:
        """(z - c)^T P^{-1} (z - c) for z: (n,) or (N, n)."""
        d = np.atleast_2d(z) - self.center
        sol = np.linalg.solve(self.P, d.T).T
        out = np.einsum("ij,ij->i", d, sol)
        return out if np.ndim(z) > 1 else out[0]

    def contains(self, z: FloatArray, tol: float = 0.0) -> bool | FloatArray:
        return self.level(z) <= 1.0 + tol


@dataclass(frozen=True)
class Polytope:
    """{p : H p <= g}; H: (q, d), g: (q,)."""

    H: FloatArray
    g: FloatArray

    @staticmethod
    def box(lo: FloatArray, hi: FloatArray) -> Polytope:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        d = lo.size
        H = np.vstack([np.eye(d), -np.eye(d)])
        return Polytope(H=H, g=np.concatenate([hi, -lo]))

    def contains(self, p: FloatArray, margin: float = 0.0) -> bool:
        """True if p lies inside the polytope inflated by ``margin`` (rows normalised)."""
        nrm = np.linalg.norm(self.H, axis=1)
        return bool(np.all(self.H @ np.asarray(p, float) <= self.g + margin * nrm))

    def vertices_2d(self) -> FloatArray:
        """(v, 2) vertices of a bounded planar polytope, counter-clockwise."""
        q = self.H.shape[0]
        pts = []
        for i in range(q):
            for j in range(i + 1, q):
                M = self.H[[i, j]]
                if abs(np.linalg.det(M)) < 1e-12:
                    continue
                p = np.linalg.solve(M, self.g[[i, j]])
                if np.all(self.H @ p <= self.g + 1e-9):
                    pts.append(p)
        P = np.unique(np.round(np.array(pts), 12), axis=0)
        c = P.mean(axis=0)
        ang = np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])
        return P[np.argsort(ang)]
