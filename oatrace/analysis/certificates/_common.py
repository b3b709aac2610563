"""Shared, independent re-computation helpers: tolerances, frames, ellipsoids, polygons.

Nothing here reuses the code that produced a run: every level ``z^T P^{-1} z``, every
polygon vertex and every distance is computed again from the recorded numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.linalg import solve_triangular

from oatrace.analysis.certificates._verdict import DEFAULT_TOL, MAX_TOL, Certificate, Verdict
from oatrace.core import FloatArray
from oatrace.trace import (
    EllipsoidSet,
    LinearDynamics,
    PolynomialSet,
    PolytopeSet,
    SetMessage,
    SetTheoreticParams,
    SwitchingParams,
    VpcParams,
)

if TYPE_CHECKING:  # pragma: no cover
    from oatrace.record.reader import Recording
    from oatrace.trace import ModelInfo, Obstacle, World

IntArray = npt.NDArray[np.int64]


# --------------------------------------------------------------------------- tolerances


def check_tol(rec: Recording) -> float:
    """Tolerance of the sample-wise checks: meta ``check_tol`` if recorded, else DEFAULT_TOL."""
    raw = (getattr(rec, "meta", None) or {}).get("check_tol")
    if raw is None:
        return DEFAULT_TOL
    try:
        t = float(raw)
    except (TypeError, ValueError):
        return DEFAULT_TOL
    if not math.isfinite(t) or t <= 0:
        return DEFAULT_TOL
    return min(t, MAX_TOL)


def cert_tol(rec: Recording, recorded: float) -> float:
    """Tolerance of one offline certificate: its recorded tolerance, clamped to MAX_TOL."""
    t = float(recorded)
    if not math.isfinite(t) or t <= 0:
        return check_tol(rec)
    return min(t, MAX_TOL)


# --------------------------------------------------------------------------- verdicts


def verdict_of(margin: float, tol: float) -> Verdict:
    """HOLDS when the worst slack is >= -tol (NaN counts as violated)."""
    if not margin >= -tol:  # also catches NaN
        return Verdict.VIOLATED
    return Verdict.HOLDS


def fmt_t(t_s: float) -> str:
    return f"t={t_s:.6g} s"


def fmt_num(x: float) -> str:
    return f"{x:.3g}"


def _directed(x: float, digits: int, rounding: str) -> str:
    from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal

    if not math.isfinite(x) or x == 0:
        return f"{x:.{digits}g}"
    exp = math.floor(math.log10(abs(x))) - (digits - 1)
    q = Decimal(repr(x)).quantize(Decimal(1).scaleb(exp),
                                  rounding=ROUND_FLOOR if rounding == "floor" else ROUND_CEILING)
    return f"{float(q):.{digits}g}"


def fmt_lo(x: float, digits: int = 3) -> str:
    """A lower bound (a worst slack, a clearance) to ``digits`` digits, never rounded up.

    >>> fmt_lo(1.2654), fmt_lo(0.124975), fmt_lo(-4.441e-16)
    ('1.26', '0.124', '-4.45e-16')
    """
    return _directed(float(x), digits, "floor")


def fmt_hi(x: float, digits: int = 3) -> str:
    """An upper bound (a worst residual, a largest distance), never rounded down.

    >>> fmt_hi(4.6149), fmt_hi(0.004994)
    ('4.62', '0.005')
    """
    return _directed(float(x), digits, "ceil")


def make(
    name: str,
    margin: float,
    tol: float,
    where: str | None,
    ok_reason: str,
    bad_reason: str,
    evidence: pd.DataFrame | None = None,
    values: dict[str, float] | None = None,
) -> Certificate:
    v = verdict_of(margin, tol)
    reason = ok_reason if v is Verdict.HOLDS else bad_reason
    return Certificate(name, v, float(margin), where, reason, evidence, dict(values or {}),
                       tol=float(tol))


# --------------------------------------------------------------------------- arrays


def vec(x: Any) -> FloatArray:
    """Recorded vector or scalar (possibly a (1, k) matrix) -> flat float64 array."""
    return np.asarray(x, dtype=np.float64).ravel()


def scalar(x: Any) -> float:
    v = vec(x)
    if v.size != 1:
        raise ValueError(f"expected a scalar, got shape {np.shape(x)}")
    return float(v[0])


def mat(x: Any) -> FloatArray:
    return np.atleast_2d(np.asarray(x, dtype=np.float64))


def lam_min(M: FloatArray) -> float:
    """Smallest eigenvalue of the symmetric part of M (exact worst case of an LMI)."""
    if not np.all(np.isfinite(M)):
        return -math.inf
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[0])


# --------------------------------------------------------------------------- recording


def robots(rec: Recording) -> list[str]:
    """Every robot with a model or a state topic."""
    names = set(getattr(rec, "models", {}) or {})
    for tp in getattr(rec, "topics", {}) or {}:
        parts = tp.split("/")
        if len(parts) == 4 and parts[1] == "robot" and parts[3] == "state":
            names.add(parts[2])
    return sorted(names)


def frame(rec: Recording, kind: str, robot: str) -> pd.DataFrame | None:
    """``rec.states(robot)`` / ``inputs`` / ``steps`` sorted by time; None when absent or empty."""
    try:
        df = getattr(rec, kind)(robot)
    except (KeyError, ValueError, LookupError):
        return None
    if df is None or len(df) == 0:
        return None
    if "t_ns" in df.columns and not df["t_ns"].is_monotonic_increasing:
        df = df.sort_values("t_ns", kind="stable")
    return df.reset_index(drop=True)


def times(df: pd.DataFrame) -> tuple[np.ndarray, FloatArray]:
    t_ns = df["t_ns"].to_numpy(dtype=np.int64)
    t = df["t"].to_numpy(dtype=np.float64) if "t" in df.columns else t_ns / 1e9
    return t_ns, t


_TIME_COLS = {"t_ns", "t", "robot", "log_time_ns"}


def state_matrix(
    rec: Recording, robot: str
) -> tuple[np.ndarray, FloatArray, FloatArray, tuple[str, ...]] | None:
    """(t_ns, t, Z (N, n), state names) of one robot, None when it has no states."""
    df = frame(rec, "states", robot)
    if df is None:
        return None
    model = (getattr(rec, "models", {}) or {}).get(robot)
    if model is not None and all(n in df.columns for n in model.state_names):
        names = tuple(model.state_names)
    else:
        names = tuple(c for c in df.columns if c not in _TIME_COLS)
    t_ns, t = times(df)
    return t_ns, t, df[list(names)].to_numpy(dtype=np.float64), names


def input_matrices(
    rec: Recording, robot: str
) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray | None, FloatArray | None,
           tuple[str, ...]] | None:
    """(t_ns, t, U, lower, upper, names) of one robot; bounds None when not recorded."""
    df = frame(rec, "inputs", robot)
    if df is None:
        return None
    model = (getattr(rec, "models", {}) or {}).get(robot)
    if model is not None and all(n in df.columns for n in model.input_names):
        names = tuple(model.input_names)
    else:
        names = tuple(
            c for c in df.columns
            if c not in _TIME_COLS and not c.endswith("_lo") and not c.endswith("_hi")
        )
    t_ns, t = times(df)
    U = df[list(names)].to_numpy(dtype=np.float64)
    lo_cols = [f"{n}_lo" for n in names]
    hi_cols = [f"{n}_hi" for n in names]
    lo = df[lo_cols].to_numpy(dtype=np.float64) if all(c in df for c in lo_cols) else None
    hi = df[hi_cols].to_numpy(dtype=np.float64) if all(c in df for c in hi_cols) else None
    return t_ns, t, U, lo, hi, names


# --------------------------------------------------------------------------- family params


def first_model(rec: Recording) -> ModelInfo | None:
    """The model of the first robot (by id), or None."""
    models = getattr(rec, "models", {}) or {}
    return models[min(models)] if models else None


def model_radius(model: ModelInfo | None, world: World | None) -> float:
    """A robot's radius [m]: its model's, else the world's (0 when neither is recorded)."""
    if model is not None and model.radius is not None:
        return float(model.radius)
    return float(world.robot_radius) if world is not None else 0.0


def robot_radius(rec: Recording, robot: str) -> float:
    """The radius [m] of robot ``robot`` (`model_radius` of its recorded model)."""
    models = getattr(rec, "models", {}) or {}
    return model_radius(models.get(robot), getattr(rec, "world", None))


def linear_dynamics(model: ModelInfo | None) -> LinearDynamics | None:
    """The recorded z+ = A z + B u + G_w w of a set-theoretic model, else None."""
    p = model.params if model is not None else None
    return p.dynamics if isinstance(p, SetTheoreticParams) else None


def set_theoretic_params(rec: Recording) -> SetTheoreticParams | None:
    """The first robot's `SetTheoreticParams`, or None (another family, or none recorded)."""
    m = first_model(rec)
    return m.params if m is not None and isinstance(m.params, SetTheoreticParams) else None


def switching_params(rec: Recording) -> SwitchingParams | None:
    """The recorded switching scheme (eps, d, D, graph, families), or None."""
    p = set_theoretic_params(rec)
    return p.switching if p is not None else None


def vpc_params(rec: Recording) -> VpcParams | None:
    """The first robot's `VpcParams`, or None."""
    m = first_model(rec)
    return m.params if m is not None and isinstance(m.params, VpcParams) else None


def is_truncated(rec: Recording) -> bool:
    return getattr(rec, "truncated_at_s", None) is not None or bool(getattr(rec, "problems", ()))


def set_name(family: str, k: int) -> str:
    return f"T^{family}_{k}"


_KIND = {EllipsoidSet: "ellipsoid", PolytopeSet: "polytope", PolynomialSet: "polynomial"}


class EllipsoidSets(NamedTuple):
    """The recorded sets split by kind, for the certificates that check ellipsoids only."""

    by_family: dict[str, tuple[EllipsoidSet, ...]]
    """family -> its ellipsoids in record order (families with none are left out)."""
    unchecked: tuple[SetMessage, ...]
    """Every set of another kind (polytope, polynomial), families sorted, record order."""

    def note(self) -> str:
        """One clause naming the sets not checked ("" when there are none)."""
        if not self.unchecked:
            return ""
        names = [f"{set_name(s.family, int(s.index))} ({_KIND[type(s)]})"
                 for s in self.unchecked[:3]]
        more = " ..." if len(self.unchecked) > 3 else ""
        return (f"{len(self.unchecked)} set(s) of a kind this certificate cannot check: "
                f"{', '.join(names)}{more}")


def ellipsoids_only(fn: Callable[[Recording], Certificate]) -> Callable[[Recording], Certificate]:
    """Decorator: a certificate whose checks read the recorded ellipsoids and relate them
    (claims of a step, nesting, levels). It sees only the ellipsoids; a set of another kind
    is evidence it cannot check, so its verdict is then at most INCONCLUSIVE (never HOLDS,
    nor a VIOLATED that may come from the set left out) and its reason names those sets."""

    @functools.wraps(fn)
    def checked(rec: Recording) -> Certificate:
        sel = ellipsoid_sets(rec)
        if not sel.unchecked:
            return fn(rec)
        ellipsoids: dict[str, tuple[SetMessage, ...]] = dict(sel.by_family)
        cert = fn(dataclasses.replace(rec, sets=ellipsoids))
        values = {**cert.values, "unchecked_sets": float(len(sel.unchecked))}
        if cert.verdict is Verdict.INCONCLUSIVE:
            return dataclasses.replace(cert, values=values, reason=f"{cert.reason}; {sel.note()}")
        return dataclasses.replace(
            cert, verdict=Verdict.INCONCLUSIVE, values=values,
            reason=f"{sel.note()}; on the ellipsoids alone {cert.verdict.value}: {cert.reason}",
        )

    return checked


def ellipsoid_sets(rec: Recording) -> EllipsoidSets:
    """``rec.sets`` split into its ellipsoids (by family) and the sets of any other kind."""
    sets: dict[str, tuple[SetMessage, ...]] = getattr(rec, "sets", {}) or {}
    by_family: dict[str, tuple[EllipsoidSet, ...]] = {}
    unchecked: list[SetMessage] = []
    for fam in sorted(sets):
        ells = tuple(s for s in sets[fam] if isinstance(s, EllipsoidSet))
        if ells:
            by_family[fam] = ells
        unchecked += [s for s in sets[fam] if not isinstance(s, EllipsoidSet)]
    return EllipsoidSets(by_family, tuple(unchecked))


def model_for_dim(rec: Recording, n: int) -> ModelInfo | None:
    """The (first) recorded model whose state dimension is n."""
    for r in sorted(getattr(rec, "models", {}) or {}):
        m = rec.models[r]
        if len(m.state_names) == n:
            return m
    return None


# --------------------------------------------------------------------------- ellipsoids


class Ellipsoid:
    """E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}, with its own Cholesky factor of P.

    ``level(Z)`` evaluates (z - c)^T P^{-1} (z - c) for each row of Z (N, n), as
    ||L^{-1} (z - c)||^2 with P = L L^T. A P that is not symmetric positive definite
    (or of the wrong shape) contains nothing: every level is +inf.
    """

    def __init__(self, center: Any, P: Any) -> None:
        self.c = vec(center)
        self.L: FloatArray | None = None
        if P is None:
            return
        P = mat(P)
        n = self.c.size
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            return
        try:
            self.L = np.linalg.cholesky(0.5 * (P + P.T))
        except np.linalg.LinAlgError:
            self.L = None

    @property
    def valid(self) -> bool:
        return self.L is not None

    def level(self, Z: FloatArray) -> FloatArray:
        Z = np.atleast_2d(Z)
        if self.L is None or Z.shape[1] != self.c.size:
            return np.full(Z.shape[0], np.inf)
        Y = solve_triangular(self.L, (Z - self.c).T, lower=True, check_finite=False)
        out = np.asarray(np.einsum("ij,ij->j", Y, Y), dtype=np.float64)
        out[~np.all(np.isfinite(Z), axis=1)] = np.inf
        return out


def terminal_bound(t0: EllipsoidSet, pos: list[int], goal: FloatArray) -> float:
    """Distance bound [m] a terminal set certifies: every position of the projection
    E(c_p, P_pp) of T_0 = E(c, P) lies within ||c_p - goal|| + sqrt(lambda_max(P_pp)) of
    the goal (exact when c_p = goal)."""
    Ppp = mat(t0.P)[np.ix_(pos, pos)]
    lam = float(np.linalg.eigvalsh(0.5 * (Ppp + Ppp.T)).max())
    return float(np.linalg.norm(vec(t0.center)[pos] - goal)) + math.sqrt(max(lam, 0.0))


# --------------------------------------------------------------------------- polygons


@dataclass(frozen=True)
class Polygon:
    """Convex polygon {p : H p <= g} with unit-normal rows and (if bounded) its vertices."""

    name: str
    scenario: int
    Hn: FloatArray  # (q, 2) unit normals
    gn: FloatArray  # (q,)
    vertices: FloatArray | None  # (v, 2) counter-clockwise, None if unbounded/empty

    @staticmethod
    def of(ob: Obstacle) -> Polygon:
        H = mat(ob.H)
        g = vec(ob.g)
        nrm = np.linalg.norm(H, axis=1)
        keep = nrm > 0
        Hn = H[keep] / nrm[keep, None]
        gn = g[keep] / nrm[keep]
        return Polygon(ob.name, int(ob.scenario), Hn, gn, _vertices(Hn, gn))

    def interior_depth(self, P: FloatArray) -> FloatArray:
        """min_i (g_i - h_i^T p) per point: > 0 inside (distance to the boundary), < 0 outside."""
        return np.asarray(np.min(self.gn[None, :] - P @ self.Hn.T, axis=1), dtype=np.float64)

    def signed_distance(self, P: FloatArray) -> FloatArray:
        """Exact signed Euclidean distance of each point (N, 2) to the polygon (< 0 inside)."""
        depth = self.interior_depth(P)
        if self.vertices is None:
            # unbounded: the largest facet violation is a lower bound of the distance
            return -depth
        a = self.vertices
        b = np.roll(self.vertices, -1, axis=0)
        outside = _point_segment_distance(P[:, None, :], a[None], b[None]).min(axis=1)
        return np.asarray(np.where(depth > 0, -depth, outside), dtype=np.float64)

    def segment_signed_distance(self, A: FloatArray, B: FloatArray) -> FloatArray:
        """Exact min over s in [0, 1] of the signed distance of A + s (B - A), per segment.

        Outside: the Euclidean distance between segment and polygon. When the segment
        enters the polygon: minus the deepest penetration along it, which is the
        maximum of the concave piecewise-linear min_i (g_i - h_i^T p(s)), attained at
        an end point or where two facet terms cross.
        """
        D = B - A
        c0 = self.gn[None, :] - A @ self.Hn.T  # (N, q): slack at s=0
        c1 = -(D @ self.Hn.T)  # (N, q): slope in s
        cands = [np.zeros(len(A)), np.ones(len(A))]
        q = self.Hn.shape[0]
        for i in range(q):
            for j in range(i + 1, q):
                den = c1[:, i] - c1[:, j]
                with np.errstate(divide="ignore", invalid="ignore"):
                    s = (c0[:, j] - c0[:, i]) / den
                s = np.where(np.isfinite(s), np.clip(s, 0.0, 1.0), 0.0)
                cands.append(s)
        S = np.stack(cands, axis=1)  # (N, c)
        vals = np.min(c0[:, None, :] + S[:, :, None] * c1[:, None, :], axis=2)
        depth = np.asarray(vals.max(axis=1), dtype=np.float64)
        if self.vertices is None:
            return -depth  # unbounded: a lower bound of the distance when outside
        a = self.vertices
        b = np.roll(self.vertices, -1, axis=0)
        d_end = np.minimum(
            _point_segment_distance(A[:, None, :], a[None], b[None]).min(axis=1),
            _point_segment_distance(B[:, None, :], a[None], b[None]).min(axis=1),
        )
        d_vert = _point_segment_distance(a[None, :, :], A[:, None, :], B[:, None, :]).min(axis=1)
        outside = np.minimum(d_end, d_vert)
        return np.asarray(np.where(depth > 0, -depth, outside), dtype=np.float64)

    def min_along(self, h: FloatArray) -> float:
        """min over the polygon of h^T p (-inf if unbounded in that direction)."""
        if self.vertices is not None:
            return float(np.min(self.vertices @ h))
        from scipy.optimize import linprog

        res = linprog(h, A_ub=self.Hn, b_ub=self.gn, bounds=[(None, None)] * 2, method="highs")
        if res.status == 3:
            return -math.inf
        if res.status != 0:
            return math.inf  # empty polygon: nothing to separate
        return float(res.fun)


def _point_segment_distance(P: FloatArray, A: FloatArray, B: FloatArray) -> FloatArray:
    """Broadcast distance from points P to segments [A, B] (last axis 2)."""
    D = B - A
    dd = np.sum(D * D, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sum((P - A) * D, axis=-1) / dd
    s = np.where(dd > 0, np.clip(s, 0.0, 1.0), 0.0)
    X = A + s[..., None] * D - P
    return np.asarray(np.sqrt(np.sum(X * X, axis=-1)), dtype=np.float64)


def _vertices(Hn: FloatArray, gn: FloatArray) -> FloatArray | None:
    """Vertices of a bounded 2-D polygon {H p <= g}, counter-clockwise; None if unbounded/empty."""
    q = Hn.shape[0]
    if q < 3:
        return None
    # bounded iff the normals positively span the plane: no direction d with H d <= 0
    ang = np.sort(np.arctan2(Hn[:, 1], Hn[:, 0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    if np.max(gaps) >= np.pi - 1e-12:
        return None
    pts = []
    for i in range(q):
        for j in range(i + 1, q):
            M = Hn[[i, j]]
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            p = np.linalg.solve(M, gn[[i, j]])
            if np.all(Hn @ p <= gn + 1e-9 * (1 + np.abs(gn))):
                pts.append(p)
    if not pts:
        return None
    V = np.unique(np.round(np.array(pts, dtype=np.float64), 12), axis=0)
    ctr = V.mean(axis=0)
    order = np.argsort(np.arctan2(V[:, 1] - ctr[1], V[:, 0] - ctr[0]))
    return np.asarray(V[order], dtype=np.float64)


def obstacles(world: World | None) -> list[Polygon]:
    if world is None:
        return []
    return [Polygon.of(o) for o in world.obstacles]


# --------------------------------------------------------------------------- scenarios


def scenario_schedule(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """(start times [ns], scenario) of each period; the first period starts at -inf.

    Before the first recorded change the scenario is the first of World.scenarios (or 0).
    """
    world = getattr(rec, "world", None)
    first = int(world.scenarios[0]) if world is not None and len(world.scenarios) else 0
    starts = [np.iinfo(np.int64).min]
    scen = [first]
    try:
        df = rec.scenarios()
    except (KeyError, ValueError, LookupError, AttributeError):
        df = None
    if df is not None and len(df):
        df = df.sort_values("t_ns", kind="stable")
        starts.extend(df["t_ns"].to_numpy(dtype=np.int64).tolist())
        scen.extend(df["scenario"].to_numpy(dtype=np.int64).tolist())
    return np.asarray(starts, dtype=np.int64), np.asarray(scen, dtype=np.int64)


def period_index(starts: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
    """Index of the scenario period in force at each time."""
    return np.searchsorted(starts, t_ns, side="right") - 1


def in_force_mask(
    scen: np.ndarray, lo: np.ndarray, hi: np.ndarray, scenario: int
) -> np.ndarray:
    """True where `scenario` is in force during some period between indices lo..hi."""
    mask = np.zeros(lo.shape, dtype=bool)
    for j in np.flatnonzero(scen == scenario):
        mask |= (lo <= j) & (j <= hi)
    return mask
