"""Online phase of the SOS set-theoretic MPC (seed 000, sections 5.2-5.3: Steps 1-15, (55)-(57)).

Coordinates are those of :mod:`oatrace.controllers.sos.design`: the v-form
xi = (x, y, s, c, v, theta') (6,) [m, m, -, -, m/s, rad/s] (``VFORM_STATE``), the input
tau = (tau1, tau2) (2,) [N m], a set's trim (xi_c, tau_c) (a rest equilibrium has tau_c = 0;
a moving chain's braking ramp or a guide chain's turning trim has tau_c != 0,
:class:`oatrace.controllers.sos.moving.MovingSet`), the deviation e = xi - xi_c,
u = tau - tau_c and d = (e, u) (8,). The plant state q = (x, y, theta, x', y',
theta') is mapped to xi exactly by :func:`oatrace.models.plant_to_vform`.

Step 10, k(t) = min {k : xi(t) in T_k}, T_k = {e^T Q_k e <= 1} (level tolerance
``LEVEL_TOL``). The index is the paper's minimum over the whole family: nothing in Steps 1-15
forbids it to grow (the design model never lets it, the plant may: :func:`closed_loop`
counts it). A state in no set is refused (:class:`OutsideFamily`, one line). k = 0 is the
terminal set: the design has no terminal controller (T_0 is a target region, design.py), so
the step reports ``Active.TERMINAL`` with the rest input tau = 0 and solves nothing.

Step 13, the online program (55)-(57). The seed's text is garbled; reconstructed (SPEC 4.1):
the paper's P_{k(t)-1} is the inverse shape of T~_{k(t)-1}, the ellipsoid of (z, u) pairs
whose successor lies in T_{k(t)-1}; in design.py's numbering that ellipsoid is
E_k = {d^T P_k d <= 1} (E_k steers into T_{k-1}), so the paper's P_{k(t)-1} is P_k^{-1}:

    minimise_{tau, gamma_z, gamma_u}  alpha gamma_z + beta gamma_u                  (55)
    s.t.  [[gamma_z, d^T], [d, P_k^{-1}]] >= 0,   d = (xi - xi_c, tau - tau_c)     (56)
          [[gamma_u, tau^T], [tau, R_u^{-1}]] >= 0                                  (57)
          gamma_z <= 1,  |tau_i| <= tau_max                       (proof of Prop. 3)

gamma_u penalises the APPLIED torque tau, not the deviation u = tau - tau_c: (55) is the
paper's input penalty (effort, the torques of Fig. 5), and its sets are about rest
equilibria where the two coincide; on a moving trim the deviation would be a different
program (it would pull tau towards tau_c, not towards 0). Both solvers take tau_c.

By Schur complements (56) is d^T P_k d <= gamma_z and (57) tau^T R_u tau <= gamma_u; both
are tight at the optimum, so (55)-(57) is the convex quadratic program in u in R^2

    minimise f(u) = alpha q(u) + beta (tau_c + u)^T R_u (tau_c + u)  s.t.  q(u) <= 1, box,
    q(u) = d^T P_k d = c0 + 2 b^T u + u^T P_uu u,  b = P_ux e,  c0 = e^T P_xx e,
    box: -tau_max - tau_c,i <= u_i <= tau_max - tau_c,i.

alpha, beta, R_u: the paper gives no values (alpha, beta in [0, 1]); :class:`OnlineWeights`
defaults to the LTI controller's alpha = 1, beta = 0.01, R_u = I. alpha > 0 makes f strictly
convex (P_uu > 0), so the optimum is unique. xi in T_k makes the program feasible: the
slice centre u_s = -P_uu^{-1} b = K_k e has q = e^T (P_xx - P_xu P_uu^{-1} P_ux) e, which is
the level e^T Q_k e (Q_k = L^T P_k L, L = [I; K_k]) to rounding; a state accepted only by the
tolerance (level in (1, 1 + LEVEL_TOL]) is given the bound gamma_z <= level instead of 1
(both solvers), i.e. the slice shrinks to its centre.

Reference solver (:class:`ReferenceLmi`): (55)-(57) literally, one cvxpy problem with
Parameters (P_k^{-1}, e, tau_c), DPP so it compiles once, solved by Clarabel at tolerance 1e-12.
Measured (tests/controllers/sos/test_online.py, 150 seeded states with 1 - level >= 1e-6):
at 1e-10 Clarabel says "optimal" with torques off the exact optimum by up to 8e-7 N m; at
1e-12 it mostly says "almost solved" (kept as ``SolveStatus.INACCURATE``), torques within
1.8e-7 N m (default weights) and 8e-7 N m (beta = 1), its objective never below the fast
one's except by its own infeasibility (gamma_z = 1 + 1e-11). Near the boundary of T_k
(1 - level < 1e-6) the slice of E_k shrinks to a point, the program has no strictly feasible
point there, and the interior-point solution is accurate only to ~5e-6 N m (measured)
whatever the tolerance. About trims with tau_c != 0 (a braking ramp and a guide chain's
corner, tests/controllers/sos/test_online_trim.py): torques within 2.2e-7 N m inside, the
fast solution a KKT point to 7.3e-13 (relative).

Fast exact solver (:func:`solve_fast`), derived here. Per set (:class:`FastSet`), simultaneous
diagonalisation: G (2, 2) with G^T P_uu G = I and G^T R_u G = diag(m) (Cholesky of P_uu, then
the eigenvectors of C^{-1} R_u C^{-T}). With u = G y, h = G^T b and w = beta G^T R_u tau_c:

    q = ||y + h||^2 + l,  l = c0 - ||h||^2  (the exact Schur level),
    beta tau^T R_u tau = sum_i c_i y_i^2 + 2 w^T y + const,  c_i = beta m_i.

Stationarity with the multiplier lambda of (56), t = alpha + lambda:
t (y + h) + c y + w = 0, i.e. y_i + h_i = a_i / (t + c_i) with a_i = c_i h_i - w_i.

1. Unconstrained minimiser of (55): t = alpha; it solves the program if q <= gamma_max
   (= 1), i.e. sum_i (a_i / (alpha + c_i))^2 <= r^2, r^2 = gamma_max - l.
2. Otherwise the ellipse (56) is active (lambda > 0): t is the root in (alpha, inf) of the
   secular equation p(t) = ||(a_i / (t + c_i))_i|| = r. 1/p(t) is concave and increasing
   in t (the classic trust-region secular function), so Newton on phi(t) = 1/p(t) - 1/r
   from t = alpha (phi < 0 there) increases monotonically to the root with quadratic
   convergence (at most ``NEWTON_MAX`` iterations; in practice 3-6). r = 0 (the state on
   the boundary of T_k) gives y = -h, the slice centre u = K_k e.
3. The box |tau_i| <= tau_max is implied by gamma_z <= 1 for the designed sets (design.py
   and moving.py impose it as an LMI on E_k, about the trim: |u_i| <= tau_max - |tau_c,i|)
   but is kept: if the solution of 1-2 leaves the box, the optimum of the convex program is
   on a box face, and the best of the four 1-D problems (tau_i fixed at +-tau_max, the other
   clipped to the face's interval inside the ellipse and the box: f is a convex parabola
   there) is the exact optimum, since the optimum is unique and every candidate is
   feasible. No feasible candidate: :class:`OnlineInfeasible`.

Steps 1-9 (:func:`select_candidate`, :class:`SosOaMpc`): the scenario in force curr and the
candidate family among the stored ones of each scenario (:class:`ScenarioFamilies`), as
printed; where the text is silent (several obstacle or switching families containing the
state) the one with the smallest k(t) is taken. IR is empty (no set carries a local gain).

Closed loops (:func:`closed_loop`): on the design model (the Euler v-form map
``vform_euler``, the map the certificates prove) every step lands in T_{k-1}; on the plant
(the exact flow of (18), ``DynamicUnicycle.step``) the successor's v-form is compared with the
predicted set, which measures the design-model/plant gap the design docstring leaves open
(``benchmarks/bench_sos_online.py``; 15-set chain, 40 starts in T_15: 10 of 199 plant steps,
5 %, left the predicted T_{k-1}, by a level excess of 0.10 median / 0.15 max, the Euler
prediction being off by up to 0.045 m in x; every run still reached T_0).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from oatrace.controllers.sos.design import N_EXT, N_STATE, SosSet
from oatrace.core import ConfigError, FloatArray, OatraceError, SolveStatus
from oatrace.models import DynamicUnicycle, PolyMap, plant_to_vform

LEVEL_TOL = 1e-9
"""Membership tolerance: xi is in T_k when e^T Q_k e <= 1 + LEVEL_TOL."""

NEWTON_MAX = 60
"""Iteration cap of the secular-equation Newton method (it converges in a handful)."""

_BOX_TOL = 1e-12


class OutsideFamily(OatraceError):
    """The state lies in no set T_k of the family (Step 10 has no k): the online step refuses."""

    def __init__(self, min_level: float, nearest: int) -> None:
        self.min_level, self.nearest = min_level, nearest
        super().__init__(f"state outside every set of the family: smallest level "
                         f"{min_level:.6g} > 1 (set {nearest})")


class OnlineInfeasible(OatraceError):
    """(55)-(57) has no solution (only possible when the box is tighter than the design's)."""


class Active(Enum):
    """Which constraint of (55)-(57) is active at the optimum."""

    INTERIOR = "interior"  # none: the unconstrained minimiser of (55)
    ELLIPSE = "ellipse"  # (56) with gamma_z = 1: the secular equation
    BOX = "box"  # a torque bound |tau_i| = tau_max
    TERMINAL = "terminal"  # k = 0: no program, rest input


@dataclass(frozen=True)
class OnlineWeights:
    """Weights of (55)/(57): alpha > 0 on gamma_z, beta >= 0 on gamma_u, R_u (2, 2) SPD
    [1/(N m)^2]. Not in the paper (alpha, beta in [0, 1]); the LTI controller's defaults."""

    alpha: float = 1.0
    beta: float = 0.01
    R_u: FloatArray = field(default_factory=lambda: np.eye(2))

    def __post_init__(self) -> None:
        R = np.asarray(self.R_u, dtype=np.float64)
        object.__setattr__(self, "R_u", R)
        if not (math.isfinite(self.alpha) and self.alpha > 0):
            raise ConfigError(f"online alpha must be > 0, got {self.alpha!r}")
        if not (math.isfinite(self.beta) and self.beta >= 0):
            raise ConfigError(f"online beta must be >= 0, got {self.beta!r}")
        if R.shape != (2, 2) or not np.allclose(R, R.T) or np.linalg.eigvalsh(R)[0] <= 0:
            raise ConfigError(f"online R_u must be a 2 x 2 symmetric positive definite matrix, "
                              f"got {R.tolist()!r}")


@dataclass(frozen=True)
class OnlineStep:
    """One online step: k = k(t); tau (2,) [N m]; gamma_z = d^T P_k d and
    gamma_u = tau^T R_u tau at tau; level = e^T Q_k e of the state; objective
    alpha gamma_z + beta gamma_u; active constraint; solver iterations and time [s]."""

    k: int
    tau: FloatArray
    gamma_z: float
    gamma_u: float
    level: float
    objective: float
    active: Active
    status: SolveStatus
    iterations: int = 0
    solve_s: float = 0.0


class FastSet:
    """Per-set constants of :func:`solve_fast` (module docstring, steps 1-3): the shape P_k
    (8, 8) of E_k, its trim (xi_c, tau_c) and the weights."""

    __slots__ = ("centre", "tau_c", "tc", "Px", "Puu", "G", "g", "c", "w", "alpha", "beta",
                 "R", "tau_max", "lo", "hi")

    def __init__(self, S: SosSet, weights: OnlineWeights, tau_max: float) -> None:
        if S.P is None:
            raise ConfigError(f"set {S.k} has no extended ellipsoid E_k (the terminal set)")
        P = 0.5 * (S.P + S.P.T)
        Puu = P[N_STATE:, N_STATE:]
        C = np.linalg.cholesky(Puu)
        Ci = np.linalg.inv(C)
        M = Ci @ weights.R_u @ Ci.T
        m, V = np.linalg.eigh(0.5 * (M + M.T))
        self.centre = np.asarray(S.centre, dtype=np.float64)
        self.tau_c = set_trim_input(S)
        self.Px = np.ascontiguousarray(P[:, :N_STATE])  # (8, 6): rows (P_xx; P_ux)
        self.Puu = Puu
        self.G = Ci.T @ V  # G^T Puu G = I, G^T R G = diag(m)
        self.g = tuple(float(x) for x in self.G.ravel())  # (G00, G01, G10, G11), plain floats
        self.c = (weights.beta * float(m[0]), weights.beta * float(m[1]))  # c_i = beta m_i
        wv = weights.beta * (self.G.T @ weights.R_u @ self.tau_c)  # beta G^T R_u tau_c
        self.w = (float(wv[0]), float(wv[1]))
        self.alpha, self.beta, self.R = float(weights.alpha), float(weights.beta), weights.R_u
        self.tau_max = float(tau_max)
        # the box |tau_i| <= tau_max in u = tau - tau_c: lo_i <= u_i <= hi_i (plain floats)
        self.lo = (-self.tau_max - float(self.tau_c[0]), -self.tau_max - float(self.tau_c[1]))
        self.hi = (self.tau_max - float(self.tau_c[0]), self.tau_max - float(self.tau_c[1]))
        self.tc = (float(self.tau_c[0]), float(self.tau_c[1]))


def set_trim_input(S: SosSet) -> FloatArray:
    """The trim input tau_c (2,) [N m] of set S (a ``MovingSet``'s ``tau_c``; 0 for a rest
    set, which has none)."""
    tc = np.asarray(getattr(S, "tau_c", np.zeros(2)), dtype=np.float64).reshape(-1)
    if tc.shape != (2,) or not np.all(np.isfinite(tc)):
        raise ConfigError(f"set {S.k}: tau_c must be 2 finite numbers, got {tc.tolist()!r}")
    return tc


def _secular(h0: float, h1: float, a0: float, a1: float, c0: float, c1: float,
             alpha: float, r: float) -> tuple[float, float, int]:
    """y(t) on the ellipse: Newton on 1/p(t) - 1/r from t = alpha (module docstring, step 2)."""
    if r <= 0.0:
        return -h0, -h1, 0
    t, it = alpha, 0
    while it < NEWTON_MAX:
        it += 1
        g0, g1 = a0 / (t + c0), a1 / (t + c1)
        p2 = g0 * g0 + g1 * g1
        p = math.sqrt(p2)
        dp = -(g0 * g0 / (t + c0) + g1 * g1 / (t + c1)) / p  # p'(t)
        step = (1.0 / p - 1.0 / r) * p2 / dp  # phi / phi', phi' = -p'/p^2
        t_new = t + step
        if not t_new > t or abs(step) <= 1e-15 * t:
            t = max(t, t_new)
            break
        t = t_new
    return a0 / (t + c0) - h0, a1 / (t + c1) - h1, it


def solve_fast(fs: FastSet, xi: FloatArray, gamma_max: float = 1.0
               ) -> tuple[FloatArray, float, Active, int]:
    """The exact optimum of (55)-(57) on E_k for the v-form state xi (6,), with the bound
    gamma_z <= gamma_max; returns (tau (2,) [N m], the APPLIED torque tau_c + u; gamma_z =
    d^T P_k d at it; the active constraint; Newton iterations). Raises OnlineInfeasible if
    the box and the slice do not meet."""
    e = xi - fs.centre
    v = fs.Px @ e
    c0 = float(v[:N_STATE] @ e)
    b = v[N_STATE:]
    b0, b1 = float(v[6]), float(v[7])
    G00, G01, G10, G11 = fs.g
    alpha = fs.alpha
    h0 = G00 * b0 + G10 * b1
    h1 = G01 * b0 + G11 * b1
    level = c0 - h0 * h0 - h1 * h1
    r2 = gamma_max - level
    r = math.sqrt(r2) if r2 > 0.0 else 0.0
    c_0, c_1 = fs.c
    w0, w1 = fs.w
    a0, a1 = c_0 * h0 - w0, c_1 * h1 - w1
    g0, g1 = a0 / (alpha + c_0), a1 / (alpha + c_1)
    it = 0
    if g0 * g0 + g1 * g1 <= r * r:
        y0, y1 = g0 - h0, g1 - h1
        active = Active.INTERIOR
    else:
        y0, y1, it = _secular(h0, h1, a0, a1, c_0, c_1, alpha, r)
        active = Active.ELLIPSE
    u0, u1 = G00 * y0 + G01 * y1, G10 * y0 + G11 * y1
    (lo0, lo1), (hi0, hi1) = fs.lo, fs.hi
    if (lo0 - _BOX_TOL <= u0 <= hi0 + _BOX_TOL
            and lo1 - _BOX_TOL <= u1 <= hi1 + _BOX_TOL):
        s0, s1 = y0 + h0, y1 + h1
        tc0, tc1 = fs.tc
        return np.array([tc0 + u0, tc1 + u1]), level + s0 * s0 + s1 * s1, active, it
    u = _box_faces(fs, c0, b, gamma_max)
    return fs.tau_c + u, _q(fs, c0, b, u), Active.BOX, it


def _box_faces(fs: FastSet, c0: float, b: FloatArray, gamma_max: float) -> FloatArray:
    """Best u = tau - tau_c of the four 1-D problems on the faces tau_i = +-tau_max (step 3)."""
    Puu, R, alpha, beta, tc = fs.Puu, fs.R, fs.alpha, fs.beta, fs.tau_c
    best, best_f = None, math.inf
    for i in (0, 1):
        j = 1 - i
        for fix in (float(fs.lo[i]), float(fs.hi[i])):
            # q on the face, as a parabola in u_j: qa uj^2 + qb uj + qc
            qa = float(Puu[j, j])
            qb = 2.0 * (float(b[j]) + float(Puu[i, j]) * fix)
            qc = c0 + 2.0 * float(b[i]) * fix + float(Puu[i, i]) * fix * fix
            disc = qb * qb - 4.0 * qa * (qc - gamma_max)
            if disc < 0.0:
                continue
            sq = math.sqrt(disc)
            lo = max(float(fs.lo[j]), (-qb - sq) / (2 * qa))
            hi = min(float(fs.hi[j]), (-qb + sq) / (2 * qa))
            if lo > hi:
                continue
            # tau^T R tau with tau_i = tc_i + fix, tau_j = tc_j + u_j: R_jj uj^2 + 2 uj rb + ...
            rb = float(R[i, j]) * (float(tc[i]) + fix) + float(R[j, j]) * float(tc[j])
            fa = alpha * qa + beta * float(R[j, j])
            fb = alpha * qb + 2.0 * beta * rb
            uj = min(max(-fb / (2.0 * fa), lo), hi)
            u = np.zeros(2)
            u[i], u[j] = fix, uj
            f = _objective(fs, c0, b, u)
            if f < best_f:
                best, best_f = u, f
    if best is None:
        raise OnlineInfeasible(f"(55)-(57) infeasible: the torque box |tau_i| <= "
                               f"{fs.tau_max:g} misses the slice of E_k at this state")
    return best


def _q(fs: FastSet, c0: float, b: FloatArray, u: FloatArray) -> float:
    """q(u) = d^T P_k d = c0 + 2 b^T u + u^T P_uu u, u = tau - tau_c."""
    return c0 + 2.0 * float(b @ u) + float(u @ fs.Puu @ u)


def _objective(fs: FastSet, c0: float, b: FloatArray, u: FloatArray) -> float:
    tau = fs.tau_c + u
    return fs.alpha * _q(fs, c0, b, u) + fs.beta * float(tau @ fs.R @ tau)


class ReferenceLmi:
    """(55)-(57) literally: one cvxpy problem with Parameters P_k^{-1} (8, 8), e (6,) and the
    trim input tau_c (2,) (DPP, compiled once for all sets), solved by Clarabel at tolerance
    ``tol``. The variable is the applied torque tau: d = (e, tau - tau_c) in (56), tau itself
    in (57) and in the box."""

    def __init__(self, weights: OnlineWeights, tau_max: float, tol: float = 1e-12) -> None:
        import cvxpy as cp

        self._cp = cp
        self.tau = cp.Variable(2, name="tau")
        self.gz = cp.Variable(name="gamma_z")
        self.gu = cp.Variable(name="gamma_u")
        self.Pinv = cp.Parameter((N_EXT, N_EXT), symmetric=True, name="Pinv")
        self.e = cp.Parameter(N_STATE, name="e")
        self.gmax = cp.Parameter(name="gamma_max")
        self.tau_c = cp.Parameter(2, name="tau_c")
        d = cp.reshape(cp.hstack([self.e, self.tau - self.tau_c]), (N_EXT, 1), order="F")
        t = cp.reshape(self.tau, (2, 1), order="F")
        Rinv = np.linalg.inv(weights.R_u)
        lmi_z = cp.bmat([[cp.reshape(self.gz, (1, 1), order="F"), d.T], [d, self.Pinv]])
        lmi_u = cp.bmat([[cp.reshape(self.gu, (1, 1), order="F"), t.T],
                         [t, 0.5 * (Rinv + Rinv.T)]])
        cons = [lmi_z >> 0, lmi_u >> 0, self.gz <= self.gmax,
                self.tau <= tau_max, self.tau >= -tau_max]
        self.problem = cp.Problem(cp.Minimize(weights.alpha * self.gz + weights.beta * self.gu),
                                  cons)
        if not self.problem.is_dpp():  # pragma: no cover - construction invariant
            raise ConfigError("the reference online problem is not DPP")
        self.opts = dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, tol_ktratio=tol,
                         max_iter=200)

    def solve(self, Pinv: FloatArray, e: FloatArray, gamma_max: float = 1.0,
              tau_c: FloatArray | None = None) -> tuple[FloatArray | None, SolveStatus, int]:
        """(applied tau (2,) [N m] or None, status, iterations) for the deviation e (6,) and
        E_k given by Pinv = P_k^{-1} (8, 8) about the trim input tau_c (2,) (default 0)."""
        cp = self._cp
        self.Pinv.value = Pinv
        self.e.value = e
        self.tau_c.value = np.zeros(2) if tau_c is None else np.asarray(tau_c, np.float64)
        self.gmax.value = gamma_max
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            try:
                self.problem.solve(solver=cp.CLARABEL, **self.opts)
            except cp.SolverError:
                return None, SolveStatus.ERROR, 0
        st = self.problem.status
        iters = int(self.problem.solver_stats.num_iters or 0)
        if st == cp.OPTIMAL:
            status = SolveStatus.OPTIMAL
        elif st == cp.OPTIMAL_INACCURATE:
            status = SolveStatus.INACCURATE
        elif st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return None, SolveStatus.INFEASIBLE, iters
        else:
            return None, SolveStatus.ERROR, iters
        assert self.tau.value is not None
        return np.array(self.tau.value, dtype=np.float64), status, iters


class SosOnline:
    """Steps 10-14 over one family [T_0, E_1/T_1, ..., E_n/T_n] (``one_step_chain``).

    weights: (55)/(57); tau_max [N m]: the box of the program (default the model's, which
    the design already implies). ``step`` uses the fast exact solver, ``step_reference`` the
    cvxpy/Clarabel LMI; both take the v-form state xi (6,) (``step_plant``: a plant state).
    """

    def __init__(self, family: Sequence[SosSet], model: DynamicUnicycle,
                 weights: OnlineWeights | None = None, tau_max: float | None = None) -> None:
        if not family:
            raise ConfigError("the online step needs a non-empty family of sets")
        for i, S in enumerate(family):
            if S.k != i:
                raise ConfigError(f"family entry {i} is set k = {S.k}: the family must be "
                                  f"[T_0, T_1, ...] in order")
            if i > 0 and S.P is None:
                raise ConfigError(f"set {i} has no extended ellipsoid E_{i}")
        self.family = list(family)
        self.model = model
        self.weights = OnlineWeights() if weights is None else weights
        self.tau_max = model.tau_max if tau_max is None else float(tau_max)
        self._centres = np.array([S.centre for S in family])
        self._Q = np.array([S.Q for S in family])
        # one shared centre (a whole rest one-step chain): the levels are one matrix-vector
        # product, Q_flat (n + 1, 36) @ vec(e e^T)
        same = bool(np.all(self._centres == self._centres[0]))
        self._shared: tuple[FloatArray, FloatArray] | None = (
            (self._centres[0], self._Q.reshape(len(family), -1)) if same else None)
        self._fast: list[FastSet | None] = [
            None if S.P is None else FastSet(S, self.weights, self.tau_max) for S in family]
        self._pinv: list[FloatArray | None] = [None if S.P is None else _sym_inv(S.P)
                                               for S in family]
        self._ref: ReferenceLmi | None = None
        R = self.weights.R_u
        self._r = (float(R[0, 0]), float(R[0, 1]), float(R[1, 1]))
        self._euler: PolyMap = model.vform_euler()

    def levels(self, xi: npt.ArrayLike) -> FloatArray:
        """(n + 1,) levels e^T Q_k e of xi (6,) in every T_k."""
        x = np.asarray(xi, dtype=np.float64)
        if self._shared is not None:
            c, Qf = self._shared
            e = x - c
            return np.asarray(Qf @ (e[:, None] * e).ravel(), dtype=np.float64)
        E = x - self._centres  # moving centres: one einsum over all sets
        return np.asarray(np.einsum("ki,kij,kj->k", E, self._Q, E), dtype=np.float64)

    def locate(self, xi: npt.ArrayLike) -> tuple[int, float]:
        """Step 10: (k(t), level) with k(t) = min {k : level_k <= 1 + LEVEL_TOL}; raises
        OutsideFamily if there is none."""
        lv = self.levels(xi)
        hit = lv <= 1.0 + LEVEL_TOL
        k = int(hit.argmax())
        if not hit[k]:
            j = int(np.argmin(lv))
            raise OutsideFamily(float(lv[j]), j)
        return k, float(lv[k])

    def step(self, xi: npt.ArrayLike, at: tuple[int, float] | None = None) -> OnlineStep:
        """Steps 10-13 with the fast exact solver; at: (k, level) of Step 10 when the caller
        has located xi already (default: `locate`)."""
        x = np.asarray(xi, dtype=np.float64)
        k, level = self.locate(x) if at is None else at
        if k == 0:
            return self._terminal(level)
        fs = self._fast[k]
        assert fs is not None
        t0 = time.perf_counter()
        tau, gz, active, it = solve_fast(fs, x, max(1.0, level))
        dt = time.perf_counter() - t0
        r00, r01, r11 = self._r
        t_0, t_1 = tau.tolist()
        gu = r00 * t_0 * t_0 + 2.0 * r01 * t_0 * t_1 + r11 * t_1 * t_1
        return OnlineStep(k=k, tau=tau, gamma_z=gz, gamma_u=gu, level=level,
                          objective=fs.alpha * gz + fs.beta * gu, active=active,
                          status=SolveStatus.OPTIMAL, iterations=it, solve_s=dt)

    def step_reference(self, xi: npt.ArrayLike, at: tuple[int, float] | None = None
                       ) -> OnlineStep:
        """Steps 10-13 with the reference LMI (55)-(57) (cvxpy + Clarabel); at: as `step`."""
        x = np.asarray(xi, dtype=np.float64)
        k, level = self.locate(x) if at is None else at
        if k == 0:
            return self._terminal(level)
        if self._ref is None:
            self._ref = ReferenceLmi(self.weights, self.tau_max)
        pinv = self._pinv[k]
        assert pinv is not None
        t0 = time.perf_counter()
        gmax = max(1.0, level)
        fs = self._fast[k]
        assert fs is not None
        tau, status, it = self._ref.solve(pinv, x - self._centres[k], gmax, fs.tau_c)
        dt = time.perf_counter() - t0
        if tau is None:
            raise OnlineInfeasible(f"reference (55)-(57) at set {k}: {status.value}")
        S = self.family[k]
        assert S.P is not None
        d = np.concatenate([x - S.centre, tau - fs.tau_c])
        gz = float(d @ S.P @ d)
        gu = float(tau @ self.weights.R_u @ tau)
        active = (Active.BOX if np.max(np.abs(tau)) >= self.tau_max - 1e-7 else
                  Active.ELLIPSE if gz >= gmax - 1e-7 else Active.INTERIOR)
        return OnlineStep(k=k, tau=tau, gamma_z=gz, gamma_u=gu, level=level,
                          objective=self.weights.alpha * gz + self.weights.beta * gu,
                          active=active, status=status, iterations=it, solve_s=dt)

    def step_plant(self, q: npt.ArrayLike, reference: bool = False) -> OnlineStep:
        """The step for a plant state q (6,) (x, y, theta, x', y', theta'), mapped exactly to
        the v-form (``plant_to_vform``)."""
        xi = plant_to_vform(q)
        return self.step_reference(xi) if reference else self.step(xi)

    def euler(self, xi: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """The design model: the Euler v-form successor F(xi, tau) (6,)."""
        w = np.concatenate([np.asarray(xi, np.float64), np.asarray(tau, np.float64)])
        return self._euler(w)

    def _terminal(self, level: float) -> OnlineStep:
        return OnlineStep(k=0, tau=np.zeros(2), gamma_z=math.nan, gamma_u=0.0, level=level,
                          objective=math.nan, active=Active.TERMINAL,
                          status=SolveStatus.NOT_SOLVED)


def _sym_inv(P: FloatArray) -> FloatArray:
    W = np.linalg.inv(0.5 * (P + P.T))
    return np.asarray(0.5 * (W + W.T), dtype=np.float64)


class Model(Enum):
    """The model a closed loop runs on."""

    DESIGN = "design"  # the Euler v-form map the certificates prove
    PLANT = "plant"  # the exact flow of (18) (DynamicUnicycle.step)


@dataclass(frozen=True)
class LoopRecord:
    """A closed loop from xi_0 until k = 0, a refusal, or ``max_steps``.

    ks (N,): k(t) at each step; xi (N + 1, 6): v-form states (plant loops: of the plant
    state, exactly); tau (N, 2) [N m]; predicted (N,): level of the design-model successor
    F(xi, tau) in T_{k-1}; landed (N,): level of the actual successor in T_{k-1} (equal to
    predicted on the design model); stopped: "terminal", "outside" (OutsideFamily) or
    "max_steps"; plant (N + 1, 6): the plant states (plant loops only).
    """

    model: Model
    ks: npt.NDArray[np.int64]
    xi: FloatArray
    tau: FloatArray
    predicted: FloatArray
    landed: FloatArray
    stopped: str
    plant: FloatArray | None = None

    @property
    def left_predicted(self) -> npt.NDArray[np.bool_]:
        """(N,) steps whose actual successor is outside T_{k-1} (level > 1 + LEVEL_TOL)."""
        return np.asarray(self.landed > 1.0 + LEVEL_TOL)

    @property
    def index_increases(self) -> int:
        """How often k(t+1) > k(t) (Step 10's minimum grew)."""
        return int(np.sum(np.diff(self.ks) > 0))


def closed_loop(online: SosOnline, start: npt.ArrayLike, model: Model = Model.DESIGN,
                max_steps: int = 200, reference: bool = False) -> LoopRecord:
    """Run Steps 10-15 from ``start``: a v-form state xi (6,) on the design model, a plant
    state q (6,) on the plant. See :class:`LoopRecord`."""
    plant = model is Model.PLANT
    q = np.asarray(start, dtype=np.float64)
    xi = plant_to_vform(q) if plant else q
    zero_w = np.zeros(2)
    ks: list[int] = []
    xs, qs, taus, pred, landed = [xi], [q], [], [], []
    stopped = "max_steps"
    for _ in range(max_steps):
        try:
            st = online.step_reference(xi) if reference else online.step(xi)
        except OutsideFamily:
            stopped = "outside"
            break
        if st.k == 0:
            stopped = "terminal"
            ks.append(0)
            break
        ks.append(st.k)
        nxt_model = online.euler(xi, st.tau)
        if plant:
            q = online.model.step(q, st.tau, zero_w)
            nxt = plant_to_vform(q)
            qs.append(q)
        else:
            nxt = nxt_model
        prev = online.family[st.k - 1]
        pred.append(_level(prev, nxt_model))
        landed.append(_level(prev, nxt))
        taus.append(st.tau)
        xs.append(nxt)
        xi = nxt
    n = len(taus)
    return LoopRecord(
        model=model, ks=np.array(ks, dtype=np.int64), xi=np.array(xs).reshape(-1, N_STATE),
        tau=np.array(taus).reshape(n, 2), predicted=np.array(pred), landed=np.array(landed),
        stopped=stopped, plant=np.array(qs).reshape(-1, 6) if plant else None)


class FamilyKind(Enum):
    """The three kinds of stored families of one scenario (seed 000, Off-line step 2)."""

    SEQUENCE = "sequence"  # {T^i_k}, the scenario's own sequence
    SWITCHING = "switching"  # {T^{SW_ij}_k}, j = 1..n_i
    OBSTACLE = "obstacle"  # {T^{Ob_ij}_k}, j = 1..n_i


@dataclass(frozen=True)
class ScenarioFamilies:
    """The stored families of one obstacle scenario O_i, each an :class:`SosOnline`."""

    sequence: SosOnline
    switching: tuple[SosOnline, ...] = ()
    obstacle: tuple[SosOnline, ...] = ()

    def contains(self, xi: FloatArray) -> bool:
        """xi in the union of every set of every family of the scenario (Step 1's test)."""
        return any(_inside(f, xi) for f in (self.sequence, *self.switching, *self.obstacle))


@dataclass(frozen=True)
class Candidate:
    """Steps 1-9: the scenario in force for the controller (curr) and the candidate family."""

    curr: int
    kind: FamilyKind
    j: int  # index among the scenario's families of that kind (0 for the sequence)
    online: SosOnline


def _inside(f: SosOnline, xi: FloatArray) -> bool:
    return bool(np.min(f.levels(xi)) <= 1.0 + LEVEL_TOL)


def _best(families: Sequence[SosOnline], xi: FloatArray) -> int | None:
    """The family (index) with the smallest k(t) containing xi; ties: the first."""
    best, best_k = None, -1
    for j, f in enumerate(families):
        try:
            k, _ = f.locate(xi)
        except OutsideFamily:
            continue
        if best is None or k < best_k:
            best, best_k = j, k
    return best


def select_candidate(scenarios: dict[int, ScenarioFamilies], xi: npt.ArrayLike, sc: int,
                     prec: int) -> Candidate:
    """Steps 1-9 of the SOS-OA-MPC algorithm (seed 000, section 5.3) for the v-form state xi.

    1-3: curr := sc(t) if xi lies in a set of scenario sc(t) (sequence, obstacle or
    switching family), else curr := prec (the old scenario is kept until the state enters a
    family of the new one). 4-6: the sequence of curr if it contains xi. 7-9: else a
    switching family of curr containing xi, else an obstacle family of curr. The text does
    not say which j when several families of one kind contain xi: here the one with the
    smallest k(t), ties to the lowest j. No family of curr contains xi: OutsideFamily."""
    x = np.asarray(xi, dtype=np.float64)
    if sc not in scenarios or prec not in scenarios:
        raise ConfigError(f"unknown scenario: sc = {sc}, prec = {prec}, known "
                          f"{sorted(scenarios)}")
    curr = sc if scenarios[sc].contains(x) else prec
    fams = scenarios[curr]
    if _inside(fams.sequence, x):
        return Candidate(curr, FamilyKind.SEQUENCE, 0, fams.sequence)
    for kind, group in ((FamilyKind.SWITCHING, fams.switching),
                        (FamilyKind.OBSTACLE, fams.obstacle)):
        j = _best(group, x)
        if j is not None:
            return Candidate(curr, kind, j, group[j])
    lv = fams.sequence.levels(x)
    raise OutsideFamily(float(np.min(lv)), int(np.argmin(lv)))


class SosOaMpc:
    """Steps 1-15 over several scenarios: ``step(xi, sc)`` selects the candidate family
    (:func:`select_candidate`), solves Steps 10-13 on it (fast or reference) and sets
    prec := curr (Step 15). The family sets carry no local gain (IR is empty: design.py has
    no terminal controller), so Step 11 never applies."""

    def __init__(self, scenarios: dict[int, ScenarioFamilies], sc0: int,
                 reference: bool = False) -> None:
        if sc0 not in scenarios:
            raise ConfigError(f"unknown initial scenario {sc0}, known {sorted(scenarios)}")
        self.scenarios, self.prec, self.reference = scenarios, sc0, reference

    def step(self, xi: npt.ArrayLike, sc: int) -> tuple[Candidate, OnlineStep]:
        cand = select_candidate(self.scenarios, xi, sc, self.prec)
        st = cand.online.step_reference(xi) if self.reference else cand.online.step(xi)
        self.prec = cand.curr
        return cand, st


def _level(S: SosSet, xi: FloatArray) -> float:
    e = xi - S.centre
    return float(e @ S.Q @ e)


__all__ = [
    "LEVEL_TOL",
    "Active",
    "Candidate",
    "FamilyKind",
    "FastSet",
    "LoopRecord",
    "Model",
    "OnlineInfeasible",
    "OnlineStep",
    "OnlineWeights",
    "OutsideFamily",
    "ReferenceLmi",
    "ScenarioFamilies",
    "SosOaMpc",
    "SosOnline",
    "closed_loop",
    "select_candidate",
    "set_trim_input",
    "solve_fast",
]
