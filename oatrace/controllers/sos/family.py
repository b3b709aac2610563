"""A certified SOS family along a guide path: one computed chain, moved by rigid motions.

Invariance. The v-form Euler map F (``DynamicUnicycle.vform_euler``) commutes with every
planar rigid motion g = (rotation by phi, translation t): with xi = (x, y, s, c, v, theta')
and tau unchanged, g moves (x, y) -> R (x, y) + t and (c, s) -> R (c, s) (the heading turns
by phi), v, theta' and tau stay; then F(g w) = g F(w), because the position increment
T v (c, s) and the heading increment T theta' (-s, c) both turn with R. In the deviation
d = w - w_c of a set centred on w_c, g acts linearly, d' = M d with M (8, 8) orthogonal
(:meth:`RigidMotion.matrix`), and the centre moves to g w_c. So a set E_k of
:mod:`oatrace.controllers.sos.design` maps to E'_k = {d' : d'^T (M P M^T) d' <= 1}, T'_k to
M_6 Q M_6^T (M_6 the xi block), K' = K M_6^T, Psi'_{k-1} = M_6 psi M_6^T, and the
multiplier shape R' = M R M^T = R (R is r_scale on both s and c, which the rotation only
mixes). The identity of Proposition 2 in d,

    s (1 - Psi(F(w_c + d))) - (1 + d^T R d)(1 - d^T P d) = m(d)^T G m(d),

becomes, with d = M^T d', the same identity for the mapped data, with the Gram matrix
G' = A^T G A, where m(M^T d') = A m(d') (:func:`basis_map`; A is square because the pruned
basis {1, d_i, d_p d_j : p in {s, c}} is closed under the rotation: it is checked, and a
basis that is not closed is refused). G' is PD iff G is. Rotations have RATIONAL cos and
sin (a Pythagorean triple, :meth:`RigidMotion.near` approximates any angle to ~1e-6 rad),
so M, the mapped centres on the circle s^2 + c^2 = 1 and G' are exact images of the
computed ones; the re-check (tests) re-assembles each mapped identity from the mapped
numbers and the model's map, and proves it (float, and exact once).

Hand-offs. A copy's T_0, mapped, must lie in a set E_k of the copy before it (nearer the
goal); that copy then keeps E_1..E_k only. Every state of a copy reaches its T_0, one step
per set, hence the earlier copy's set, and so on to the goal's T_0. The chains narrow
sideways (the lateral mode y+ = y + T v s is neutral: measured, the lateral width of T_k
only decreases, and E_k cannot hold a rest state wider than T_{k-1}'s), so an unscaled copy
of T_0 never fits a later set: each hand-off narrows T_0 (its y and c radii) by
``FamilyOptions.sigma`` and the
next chain is designed anew from it (base chains are cached by T_0, so identical ones are
computed once). Containment of ellipsoids
{(xi - a)^T A (xi - a) <= 1} in {(xi - b)^T B (xi - b) <= 1} is certified by the S-lemma:
some lam >= 0 with

    M(lam) = [[lam A - B, -B e], [-e^T B, 1 - lam - e^T B e]] >= 0,  e = a - b,

i.e. 1 - (z + e)^T B (z + e) >= lam (1 - z^T A z) for every z (:func:`containment`); lam
maximises the least eigenvalue of S M S, S = diag(1/sqrt(A_ii), 1) (scale-free), and a
hand-off is accepted only with that margin >= ``FamilyOptions.handoff_margin``; the
(lam, margin) pair is recorded and re-checked exactly (an LDL^T of M(lam) in rationals) by
the tests.

Turns. A set's heading extent is small (the caps |d_s|, |d_c| <= 0.1 of the straight chain),
so a corner of the path is passed by a turning chain at rest: the same design with the
target a rest state at heading -phi (``FamilyOptions.turn``), rotated to the corner; the
next straight chain (the earlier leg of the path) hands off into it.

What is proven is what :mod:`oatrace.controllers.sos.design` proves, for every mapped set,
plus the containments; nothing about the plant beyond the Euler v-form.

Measured (``benchmarks/results/sos-family.md``): this does NOT reach the paper's coverage.
The unscaled T_0 lies in no later set at any shift (the lateral radius falls 0.25 -> 0.17 m
over 20 sets, and a set holding a rest state 1.05 x its predecessor's lateral radius is
infeasible), narrowed chains collapse (lateral 0.10-0.14 m: infeasible at set 7), the best
hand-off costs 16 sets/m against 10 for one chain, and the turning chain holds 0.15 rad of
heading against the guide's 1.2 rad turn. On the franze2015 guide a family stops after
2.0 m of 27.5.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np
from scipy.optimize import minimize_scalar

from oatrace.controllers.sos.design import (
    IC,
    IS,
    IW,
    IX,
    IY,
    N_EXT,
    N_STATE,
    ChainOptions,
    SosSet,
    extent_along_heading,
    one_step_chain,
    terminal_set,
)
from oatrace.core import DesignError, FloatArray
from oatrace.models import DynamicUnicycle
from oatrace.sets.poly import IntArray, Poly, gram_map, index_of
from oatrace.sets.sos import GramCertificate


@dataclass(frozen=True)
class RigidMotion:
    """g: rotate (x, y) and (c, s) by phi, cos phi = cos, sin phi = sin (rationals with
    cos^2 + sin^2 = 1 exactly), then translate (x, y) by (tx, ty) [m]."""

    cos: Fraction
    sin: Fraction
    tx: float = 0.0
    ty: float = 0.0

    def __post_init__(self) -> None:
        if self.cos**2 + self.sin**2 != 1:
            raise DesignError(f"rotation cos {self.cos}, sin {self.sin}: cos^2 + sin^2 != 1")

    @staticmethod
    def near(angle: float, tx: float = 0.0, ty: float = 0.0,
             max_denominator: int = 1000) -> RigidMotion:
        """The rational rotation nearest ``angle`` [rad] with t = tan(phi/2) = p/q,
        q <= max_denominator: cos = (q^2 - p^2)/(q^2 + p^2), sin = 2pq/(q^2 + p^2)
        (|phi - angle| ~ 1/q^2; angle wrapped to (-pi, pi])."""
        a = math.atan2(math.sin(angle), math.cos(angle))
        if abs(abs(a) - math.pi) < 1e-12:
            return RigidMotion(Fraction(-1), Fraction(0), tx, ty)
        t = Fraction(math.tan(a / 2)).limit_denominator(max_denominator)
        den = 1 + t * t
        return RigidMotion((1 - t * t) / den, 2 * t / den, tx, ty)

    @property
    def angle(self) -> float:
        """phi [rad]."""
        return math.atan2(float(self.sin), float(self.cos))

    def rotation(self) -> tuple[tuple[Fraction, ...], ...]:
        """M (8, 8) exactly (rows of Fractions): the action on d = w - w_c."""
        c, s = self.cos, self.sin
        M = [[Fraction(int(i == j)) for j in range(N_EXT)] for i in range(N_EXT)]
        M[IX][IX], M[IX][IY], M[IY][IX], M[IY][IY] = c, -s, s, c
        # (c, s) -> R (c, s): c' = cos c - sin s, s' = sin c + cos s
        M[IC][IC], M[IC][IS], M[IS][IC], M[IS][IS] = c, -s, s, c
        return tuple(tuple(r) for r in M)

    def matrix(self) -> FloatArray:
        """M (8, 8) in floats."""
        return np.array([[float(v) for v in r] for r in self.rotation()])

    def apply(self, centre: FloatArray) -> FloatArray:
        """g xi (6,) for a state xi (6,)."""
        out = self.matrix()[:N_STATE, :N_STATE] @ np.asarray(centre, dtype=np.float64)
        out[IX] += self.tx
        out[IY] += self.ty
        return np.asarray(out, dtype=np.float64)


def basis_map(basis: IntArray, M: FloatArray) -> FloatArray:
    """A (N, N) with m(M^T d') = A m(d') for the monomial basis m (exponents (N, 8)) and
    the orthogonal M (8, 8); raises DesignError if the basis is not closed under M."""
    ds = Poly.variables(N_EXT)
    sub = [sum((ds[j] * float(M[j, i]) for j in range(N_EXT) if M[j, i] != 0.0),
               Poly.zero(N_EXT)) for i in range(N_EXT)]
    A = np.zeros((basis.shape[0], basis.shape[0]))
    for r, b in enumerate(basis):
        p = Poly.monomial(b).compose(sub)
        idx = index_of(p.exponents, basis)
        if np.any(idx < 0):
            raise DesignError("the SOS basis is not closed under the rotation: cannot map "
                              "its Gram matrix")
        A[r, idx] = p.coefficients
    return A


def map_set(S: SosSet, g: RigidMotion) -> SosSet:
    """The set S moved by g (module docstring): centre g xi_c (and prev_centre), M P M^T,
    M_6 Q M_6^T, K M_6^T, M_6 psi M_6^T, R unchanged (checked), certificates with
    G' = A^T G A."""
    M = g.matrix()
    M6 = M[:N_STATE, :N_STATE]

    def sym(X: FloatArray) -> FloatArray:
        return np.asarray(0.5 * (X + X.T), dtype=np.float64)

    certs = []
    ds = Poly.variables(N_EXT)
    sub = [sum((ds[j] * float(M[j, i]) for j in range(N_EXT) if M[j, i] != 0.0),
               Poly.zero(N_EXT)) for i in range(N_EXT)]
    for c in S.certificates:
        A = basis_map(c.basis, M)
        G = sym(A.T @ c.gram @ A)
        poly = c.poly.compose(sub)
        diff = poly - gram_map(c.basis).poly(G)
        certs.append(GramCertificate(
            name=c.name, basis=c.basis, gram=G, min_eig=float(np.linalg.eigvalsh(G)[0]),
            residual=float(np.abs(diff.coefficients).max()) if diff.n_terms else 0.0,
            poly=poly))
    R = None
    if S.R is not None:
        R = sym(M @ S.R @ M.T)
        if not np.allclose(R, S.R, rtol=0, atol=1e-12 * (1 + np.abs(S.R).max())):
            raise DesignError("the multiplier shape R is not rotation invariant (unequal s, c "
                              "entries): cannot map the set")
        R = S.R
    return replace(
        S, centre=g.apply(S.centre), Q=sym(M6 @ S.Q @ M6.T),
        P=None if S.P is None else sym(M @ S.P @ M.T),
        K=None if S.K is None else np.asarray(S.K @ M6.T, dtype=np.float64),
        psi_prev=None if S.psi_prev is None else sym(M6 @ S.psi_prev @ M6.T),
        R=R, certificates=tuple(certs),
        prev_centre=None if S.prev_centre is None else g.apply(S.prev_centre),
    )


def _s_lemma(lam: float, A: FloatArray, B: FloatArray, e: FloatArray) -> FloatArray:
    Be = B @ e
    n = A.shape[0]
    M = np.empty((n + 1, n + 1))
    M[:n, :n] = lam * A - B
    M[:n, n] = M[n, :n] = -Be
    M[n, n] = 1.0 - lam - float(e @ Be)
    return M


def s_lemma_matrix(lam: float, inner: tuple[FloatArray, FloatArray],
                   outer: tuple[FloatArray, FloatArray]) -> FloatArray:
    """M(lam) (7, 7) of the module docstring for inner = (a, A), outer = (b, B) (centre (6,),
    shape (6, 6)); PSD with lam >= 0 proves inner in outer."""
    (a, A), (b, B) = inner, outer
    return _s_lemma(lam, A, B, np.asarray(a) - np.asarray(b))


def containment(inner: tuple[FloatArray, FloatArray],
                outer: tuple[FloatArray, FloatArray]) -> tuple[float, float]:
    """(lam, margin): the S-lemma multiplier maximising the least eigenvalue of S M(lam) S,
    S = diag(1/sqrt(A_ii), 1), and that eigenvalue; margin > 0 proves inner in outer."""
    (a, A), (b, B) = inner, outer
    e = np.asarray(a) - np.asarray(b)
    sc = np.append(1.0 / np.sqrt(np.diag(A)), 1.0)

    def neg(lam: float) -> float:
        return -float(np.linalg.eigvalsh(_s_lemma(lam, A, B, e) * np.outer(sc, sc))[0])

    res = minimize_scalar(neg, bounds=(0.0, 1.0), method="bounded",
                          options={"xatol": 1e-10})
    return float(res.x), -float(res.fun)


def certify_handoff(inner: SosSet, outer: SosSet, margin: float) -> tuple[float, float]:
    """(lam, margin) proving inner's ellipsoid T inside outer's (:func:`containment`);
    raises DesignError (one line) when the best S-lemma margin is below ``margin``."""
    lam, m = containment(_shape(inner), _shape(outer))
    if not m >= margin:
        raise DesignError(f"hand-off refused: set {outer.k} does not contain the next "
                          f"chain's set {inner.k} (best S-lemma margin {m:.2e} < {margin:g})")
    return lam, m


@dataclass(frozen=True)
class FamilyOptions:
    """Options of :func:`family_along_path`.

    terminal: radii (6,) of the goal's T_0 [m, m, -, -, m/s, rad/s]. straight: the straight
    chain's ChainOptions (default: target the rest point 1 m behind moving at 0.3 m/s, the
    fastest growth measured). n_straight: sets per straight base chain. sigma: every
    hand-off's T_0 is the previous T_0 with its y and c radii scaled by sigma: the chains
    narrow sideways (and in c), so an unscaled copy never fits (measured,
    ``benchmarks/bench_sos_family.py``; scaling every radius made the next chain infeasible
    at set 7).
    turn_target [rad], turn_caps, n_turn: the turning chain (at rest, target the rest state
    at heading -turn_target; caps relaxed on s, c, theta'). handoff_margin: least accepted
    S-lemma margin. max_denominator: of the rational rotations. partial: return the family
    built so far (complete False, ``stopped`` the reason; its last straight copy credited
    with its own extent along its heading, capped by the leg left) instead of raising.
    """

    terminal: tuple[float, ...] = (0.1, 0.25, 0.05, 0.03, 0.05, 0.05)
    straight: ChainOptions = field(default_factory=lambda: ChainOptions(
        targets=((-1.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0),)))
    n_straight: int = 20
    sigma: float = 0.8
    turn_caps: tuple[tuple[int, float], ...] = ((IS, 1.0), (IC, 1.0), (IW, 0.3))
    turn_target: float = 0.5
    n_turn: int = 12
    handoff_margin: float = 1e-4
    max_denominator: int = 1000
    partial: bool = False

    def turn_options(self) -> ChainOptions:
        """The turning chain's options (targets the rest state at heading -turn_target)."""
        q = (0.0, 0.0, -math.sin(self.turn_target), math.cos(self.turn_target) - 1.0,
             0.0, 0.0, 0.0, 0.0)
        return replace(self.straight, caps=self.turn_caps, targets=(q,))


@dataclass(frozen=True)
class HandOff:
    """Copy ``chain``'s lowest kept set lies in set ``into_set`` of copy ``into_chain``:
    S-lemma multiplier lam and margin (:func:`containment`)."""

    chain: int
    into_chain: int
    into_set: int
    lam: float
    margin: float


@dataclass(frozen=True)
class ChainCopy:
    """One placed chain: kind ("straight" | "turn"), the motion g of its base chain
    (designed at the origin, heading 0, from T_0 radii ``radii``), the mapped sets
    T_0..T_last it keeps, the path metres [m] it covers, the heading [rad] it turns, its leg
    and the wall time [s] its base chain took (0 when it was cached).
    """

    kind: str
    motion: RigidMotion
    radii: tuple[float, ...]
    sets: tuple[SosSet, ...]
    metres: float = 0.0
    turned: float = 0.0
    leg: int = 0
    design_s: float = 0.0

    @property
    def n_designed(self) -> int:
        """Designed sets E_1..E_last this copy uses (its T_0 lies in the copy before)."""
        return len(self.sets) - 1


@dataclass(frozen=True)
class SosFamily:
    """A family along a path (N, 2) [m] (start first): copies from the goal (index 0) back
    to the start, their hand-offs, the base chains by (kind, radii) (unmapped, T_0 first),
    design time [s] by kind, the set of the last copy holding the start rest state
    (start_set), and whether it covers the path (complete; else ``stopped`` says why)."""

    path: FloatArray
    copies: tuple[ChainCopy, ...]
    handoffs: tuple[HandOff, ...]
    base: dict[tuple[str, tuple[float, ...]], tuple[SosSet, ...]]
    design_s: dict[str, float]
    start_set: int = -1
    complete: bool = True
    stopped: str = ""

    @property
    def n_sets(self) -> int:
        """Designed sets used (every E_k of every copy; the goal's T_0 not counted)."""
        return sum(c.n_designed for c in self.copies)

    @property
    def metres(self) -> float:
        """Path length covered [m]."""
        return sum(c.metres for c in self.copies)

    def sets(self) -> list[SosSet]:
        """Every mapped set, copy by copy."""
        return [S for c in self.copies for S in c.sets]


def _shape(S: SosSet) -> tuple[FloatArray, FloatArray]:
    return S.centre, S.Q


def _level(S: SosSet, xi: FloatArray) -> float:
    e = np.asarray(xi) - S.centre
    return float(e @ S.Q @ e)


def _largest(ok: Callable[[float], bool], lo: float, hi: float, tol: float = 1e-3) -> float:
    """Largest x in [lo, hi] with ok(x), ok holding on an interval from lo (nan if not at lo)."""
    if not ok(lo):
        return math.nan
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _narrowed(Q: FloatArray, scale: float) -> FloatArray:
    """The axis-aligned T_0 shape Q (6, 6) with its y and c radii scaled by ``scale``."""
    f = np.ones(N_STATE)
    f[IY] = f[IC] = scale
    return np.asarray(Q / np.outer(f, f), dtype=np.float64)


def shift_reach(chain: tuple[SosSet, ...], j: int, scale: float, margin: float) -> float:
    """Largest D [m] with T_0 narrowed by ``scale`` (its y and c radii) and moved D back
    along the heading (heading 0 base chain) inside T_j with margin >= margin; nan if none."""
    T0, Tj = chain[0], chain[j]
    Q = _narrowed(T0.Q, scale)

    def ok(D: float) -> bool:
        a = T0.centre.copy()
        a[IX] -= D
        return containment((a, Q), _shape(Tj))[1] >= margin

    return _largest(ok, 0.0, 1.0 / math.sqrt(float(Tj.Q[IX, IX])))


def turn_reach(chain: tuple[SosSet, ...], j: int, scale: float, margin: float,
               max_denominator: int = 1000) -> float:
    """Largest phi [rad] (on rational rotations) with T_0 narrowed by ``scale`` (y and c
    radii) and turned by -phi about its centre inside T_j (margin >= margin); nan if none."""
    T0 = replace(chain[0], Q=_narrowed(chain[0].Q, scale))

    def ok(phi: float) -> bool:
        g = RigidMotion.near(-phi, max_denominator=max_denominator)
        return containment(_shape(map_set(T0, g)), _shape(chain[j]))[1] >= margin

    return _largest(ok, 0.0, 1.5)


def plan_straight(chain: tuple[SosSet, ...], scale: float, margin: float
                  ) -> tuple[int, float]:
    """(j, D): the hand-off set and spacing [m] with the fewest sets per metre j / D for a
    next T_0 scaled by ``scale``; raises DesignError if no set holds it."""
    best, rate = (0, math.nan), math.inf
    for j in range(1, len(chain)):
        D = shift_reach(chain, j, scale, margin)
        if D > 0 and j / D < rate:
            best, rate = (j, D), j / D
    if not math.isfinite(rate):
        raise DesignError(f"no set of the straight chain holds its T_0 scaled by {scale:g} "
                          "moved back: no hand-off")
    return best


def _handoff(prev: ChainCopy, new: ChainCopy, index: int, margin: float) -> HandOff:
    """The hand-off of ``new`` (its T_0) into the lowest set E_k (k >= 1) of ``prev``."""
    low, best = new.sets[0], (-math.inf, -1)
    for S in prev.sets[1:]:
        lam, m = containment(_shape(low), _shape(S))
        if m >= margin:
            return HandOff(index, index - 1, S.k, lam, m)
        best = max(best, (m, S.k))
    raise DesignError(f"hand-off {index}: no set of copy {index - 1} contains the next "
                      f"{new.kind} copy's T_0 (best S-lemma margin {best[0]:.2e} in set "
                      f"{best[1]}, need {margin:g})")


class _Builder:
    def __init__(self, model: DynamicUnicycle, opts: FamilyOptions) -> None:
        self.model, self.opts = model, opts
        self.base: dict[tuple[str, tuple[float, ...]], tuple[SosSet, ...]] = {}
        self.times: dict[str, float] = {"straight": 0.0, "turn": 0.0}
        self.copies: list[ChainCopy] = []
        self.hands: list[HandOff] = []

    def chain(self, kind: str, radii: tuple[float, ...]) -> tuple[SosSet, ...]:
        key = (kind, radii)
        if key not in self.base:
            t = time.perf_counter()
            o = self.opts
            opts, n = (o.straight, o.n_straight) if kind == "straight" else \
                (o.turn_options(), o.n_turn)
            self.base[key] = tuple(one_step_chain(self.model, terminal_set(radii), n, opts))
            self.times[kind] += time.perf_counter() - t
        return self.base[key]

    def add(self, kind: str, g: RigidMotion, radii: tuple[float, ...], leg: int) -> None:
        t = time.perf_counter()
        cached = (kind, radii) in self.base
        src = self.chain(kind, radii)
        c = ChainCopy(kind, g, radii, tuple(map_set(S, g) for S in src), leg=leg,
                      design_s=0.0 if cached else time.perf_counter() - t)
        if self.copies:
            h = _handoff(self.copies[-1], c, len(self.copies), self.opts.handoff_margin)
            prev = self.copies[-1]
            self.copies[-1] = replace(prev, sets=prev.sets[: h.into_set + 1])
            self.hands.append(h)
        self.copies.append(c)

    def credit(self, metres: float = 0.0, turned: float = 0.0, index: int = -1) -> None:
        c = self.copies[index]
        self.copies[index] = replace(c, metres=c.metres + metres, turned=c.turned + turned)


def family_along_path(model: DynamicUnicycle, path: FloatArray,
                      options: FamilyOptions | None = None) -> SosFamily:
    """A certified family covering the polyline ``path`` (N, 2) [m], start first, goal last
    (module docstring): from the goal back, straight copies spaced along each leg, turning
    copies at each corner (left turns), every copy's T_0 inside a set of the copy before
    (certified), the start rest state (heading along the first leg) in the last copy.
    Raises DesignError (one line) when a chain or a hand-off fails (unless
    ``options.partial``)."""
    opts = FamilyOptions() if options is None else options
    P = np.asarray(path, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < 2:
        raise DesignError(f"path must be (N, 2) with N >= 2, got shape {P.shape}")
    legs = np.diff(P, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    if np.any(lengths <= 0):
        raise DesignError("path has a repeated point (a leg of zero length)")
    if not 0 < opts.sigma <= 1:
        raise DesignError(f"sigma must be in (0, 1], got {opts.sigma}")
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    turns = [math.remainder(float(headings[i + 1] - headings[i]), math.tau)
             for i in range(len(legs) - 1)]
    if any(t < 0 for t in turns):
        raise DesignError("only left turns are designed (the turning chain targets "
                          "-turn_target); mirror the path")
    b = _Builder(model, opts)
    start_state = np.array([P[0, 0], P[0, 1], math.sin(headings[0]), math.cos(headings[0]),
                            0.0, 0.0])
    near = RigidMotion.near
    md, sig = opts.max_denominator, opts.sigma
    r = tuple(float(v) for v in opts.terminal)

    def scaled(radii: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(sig * v if i in (IY, IC) else v for i, v in enumerate(radii))

    start_set, stopped, left = -1, "", 0.0
    try:
        for leg in range(len(legs) - 1, -1, -1):
            th, u, L = float(headings[leg]), legs[leg] / lengths[leg], float(lengths[leg])
            end, left = P[leg + 1], L
            b.add("straight", near(th, float(end[0]), float(end[1]), md), r, leg)
            covered = 0.0
            while True:
                remaining = left = L - covered
                if leg == 0:
                    c = b.copies[-1]
                    inside = [S.k for S in c.sets[1:] if _level(S, start_state) <= 1 - 1e-6]
                    if inside:
                        b.copies[-1] = replace(c, sets=c.sets[: inside[0] + 1])
                        b.credit(remaining)
                        start_set = inside[0]
                        break
                _, D = plan_straight(b.chain("straight", r), sig, opts.handoff_margin)
                if leg > 0 and remaining <= D:  # a turning copy at the corner
                    r = scaled(r)
                    b.add("turn", near(th, float(P[leg, 0]), float(P[leg, 1]), md), r, leg)
                    b.credit(remaining, index=-2)
                    break
                r = scaled(r)
                nxt = end - u * (covered + D)
                b.add("straight", near(th, float(nxt[0]), float(nxt[1]), md), r, leg)
                b.credit(D, index=-2)
                covered += D
            if leg > 0:  # turn at P[leg] from headings[leg] back to headings[leg - 1]
                need, turned = turns[leg - 1], 0.0
                while True:
                    reach = turn_reach(b.chain("turn", r), opts.n_turn, sig,
                                       opts.handoff_margin, md)
                    if not reach > 0:
                        raise DesignError(f"the turning chain (T_0 radii {r[1]:.3g} m "
                                          "lateral) holds no turned T_0")
                    if need - turned <= reach:
                        b.credit(turned=need - turned)
                        break
                    step = 0.98 * reach
                    r = scaled(r)
                    b.add("turn", near(th - turned - step, float(P[leg, 0]),
                                       float(P[leg, 1]), md), r, leg)
                    b.credit(turned=step, index=-2)
                    turned += step
                r = scaled(r)
    except DesignError as e:
        done = sum(c.metres for c in b.copies)
        if not opts.partial:
            raise DesignError(f"after {len(b.copies)} copies, {done:.2f} m covered: {e}"
                              ) from None
        stopped = str(e)
        if b.copies and b.copies[-1].kind == "straight":  # its own reach along its heading
            c = b.copies[-1]
            reach_m = extent_along_heading(c.sets[-1].Q, c.motion.angle)
            b.credit(min(reach_m, left))
    return SosFamily(path=P, copies=tuple(b.copies), handoffs=tuple(b.hands), base=b.base,
                     design_s=b.times, start_set=start_set, complete=not stopped,
                     stopped=stopped)


__all__ = [
    "ChainCopy",
    "FamilyOptions",
    "HandOff",
    "RigidMotion",
    "SosFamily",
    "basis_map",
    "certify_handoff",
    "containment",
    "family_along_path",
    "map_set",
    "plan_straight",
    "s_lemma_matrix",
    "shift_reach",
    "turn_reach",
]
