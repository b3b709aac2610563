"""Offline one-step set recursion of seed 000 (Proposition 2, PES) on the unicycle's v-form.

Coordinates. The design lives in the extended space of Proposition 2, w = (xi, tau) (8,),
xi = (x, y, s, c, v, theta') the v-form of :mod:`oatrace.models` (``VFORM_STATE``) and
tau = (tau1, tau2) [N m]; every set is centred on one rest equilibrium w_c = (xi_c, 0),
xi_c = (x0, y0, sin th0, cos th0, 0, 0), and the polynomials below are written in the
deviation d = w - w_c. The step is the v-form Euler map F(w) = xi + T g(xi, tau)
(``DynamicUnicycle.vform_euler``, degree 2).

Sets. E_k = {w : d^T P_k d <= 1} (8 x 8 P_k, tilted: full), and T_k = its projection on
xi, {xi : (xi - xi_c)^T Q_k (xi - xi_c) <= 1}, taken as Q_k = L_k^T P_k L_k with
L_k = [I; K_k] and K_k the selector (:func:`selector`): equal to ((P_k^{-1})_{xi xi})^{-1}
(:func:`projected_shape`) up to rounding, and xi in T_k puts (xi, K_k xi) in E_k with no
inverse, so the containment is exactly checkable from (P_k, K_k). T_0 is a given ellipsoid
(:func:`terminal_set`). Proposition 2 (46)-(47) for E_k -> T_{k-1}: every w in E_k has
F(w) in T_{k-1}, certified by

    s (1 - Psi_{k-1}(F(w))) - (1 + d^T R d) (1 - d^T P_k d) = m(d)^T G m(d),  G >= 0,

Psi_{k-1}(xi) = (1 + shrink) (xi - xi_c)^T Q_{k-1} (xi - xi_c) (the factor makes
psi_{k-1} - L^T P_{k-1} L strictly PD in exact arithmetic despite the rounding of Q_{k-1},
so {Psi_{k-1} <= 1} lies in T_{k-1}). Reading it:
the right side is >= 0 and, where d^T P d <= 1, (1 + d^T R d)(1 - d^T P d) >= 0, so
s (1 - Psi(F)) >= 0 there, with s >= 1 (the constant term of the identity). It is the
S-procedure with the polynomial multiplier (1 + d^T R d)/s of SPEC 4.1's probe.

What is proven, exactly: for the Euler v-form map F and every w in E_k, including points
off the manifold s^2 + c^2 = 1 (no equality multiplier is used, since Euler leaves the
manifold), F(w) lies in T_{k-1}. Nothing here bounds the gap between this design model and
the simulated plant (the exact flow of (18)): that is for the closed loop to handle.

Bilinearity: the multiplier times P_k is bilinear in general. It is removed by fixing the
shape R of the multiplier (a diagonal, supported on the variables that enter every
bilinear term of F: s and c for the v-form; scale ``ChainOptions.r_scale``) and putting the
free scale on the successor term instead (s above): then the identity is jointly linear in
(s, P_k, G). A constant multiplier (R = 0) is provably infeasible (SPEC 4.1: Psi(F) has
quartic terms with a negative sign and no quartic term to cancel them) and is offered only
to show that refusal.

Basis: {1, d_i, d_p d_j : p in supp R}, then Newton-polytope and diagonal pruning
(:func:`oatrace.sets.sos.sos_constraint`). Input and speed limits are exact LMIs on P_k:
|tau_i| <= tau_max and |v| <= v_max on E_k iff e^T P_k^{-1} e <= bound^2, i.e.
[[bound^2, e^T], [e, P_k]] >= 0; the heading and yaw-rate ranges are capped the same way
(``ChainOptions.caps``). T_0 is not nested in T_1 (SPEC 4.1: at rest the linearisation
has uncontrollable modes, T_0 is a target region, not an invariant set). Nesting is optional
(``ChainOptions.nest``, k >= ``nest_from``, same centre) and off by default: through the
lifted feedback graph, the graph {(xi, K_{k-1} xi) : xi in T_{k-1}} of E_{k-1}'s slice
centres (:func:`selector`) lies in E_k iff L^T P_k L <= Q_{k-1}, L = [I; K_{k-1}] (linear in
P_k), which gives T_{k-1} in T_k. It and the stronger P_k <= P_{k-1} (E_{k-1} in E_k) were
measured infeasible at k = 2: either needs F(graph of T_1) in T_1, a controlled invariance
of T_1 that the neutral lateral modes (y+ = y + T v s) do not allow strictly. Without it
the chain is nearly nested (``benchmarks/bench_sos_chain.py`` prints by how much).
Objective (SPEC second probe, made linear): the extent of rest states along the heading,
minimising q^T P_k q for the targets q (default the rest point 1 m behind, e_x: x0 - d e_x
is in E_k iff d^2 q^T P q <= 1), each normalised by its value at P_{k-1}, blended
(``w_extent``) with the mean of P_ii / P_{k-1, ii} (every direction kept relative to the
previous set). log det is not usable (not concave in P, and the identity is linear in
P, not in P^{-1}); a trace weighted by physical ranges let x dominate and collapsed every
other width within 5 sets (measured). The Gram matrices are made strictly feasible (a
second phase maximising their least eigenvalue up to ``margin_cap``) so that an exact
rational re-check can prove them.

The certificates are not re-checked here (controllers do not import analysis); the tests
and ``benchmarks/bench_sos_chain.py`` re-check every one with ``oatrace.analysis.sos``.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from oatrace.core import DesignError, FloatArray, SolveStatus
from oatrace.models import DynamicUnicycle
from oatrace.sets.poly import IntArray, Poly, monomials
from oatrace.sets.sos import (
    GramCertificate,
    PolyExpr,
    SosConstraint,
    SosProgram,
    SosResult,
    quadratic_form,
    scaled,
)

N_STATE = 6
N_EXT = 8
IX, IY, IS, IC, IV, IW, IT1, IT2 = range(8)


@dataclass(frozen=True)
class ChainOptions:
    """Options of :func:`one_step_chain`.

    r_scale: the multiplier shape R = r_scale diag over ``r_support`` (indices of w; default
    s and c); 0 gives the constant multiplier (infeasible, see module). caps: {index of w:
    bound} extra range caps |d_i| <= bound on E_k (default s and theta' 0.1, c 0.1).
    w_extent: weight of the target extents against the spread term (0.5; 0.8 as in the
    SPEC probe grows a little slower here). targets: points q (8,) in the deviation d.
    nest: impose T_{k-1} in T_k (graph form) for k >= nest_from.
    shrink: relative shrink of Psi_{k-1}. margin_cap: the Gram margin sought (second
    phase; 0 skips it); objective_slack: how far phase 2 may leave phase 1's optimum.
    keep: points q (8,) of the deviation d that every E_k contains, q^T P_k q <= 1 (a
    probe: a lateral rest offset wider than T_{k-1}'s is infeasible, measured in
    ``benchmarks/bench_sos_family.py``).
    """

    r_scale: float = 10.0
    r_support: tuple[int, ...] = (IS, IC)
    caps: tuple[tuple[int, float], ...] = ((IS, 0.1), (IC, 0.1), (IW, 0.1))
    w_extent: float = 0.5
    targets: tuple[tuple[float, ...], ...] = ((-1.0, 0, 0, 0, 0, 0, 0, 0),)
    nest: bool = False
    nest_from: int = 2
    shrink: float = 1e-6
    margin_cap: float = 1e-5
    objective_slack: float = 1e-3
    keep: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class SosSet:
    """One set of the chain.

    k: index (0 = terminal). centre: xi_c (6,). P: (8, 8) shape of E_k in the deviation of
    w = (xi, tau) (None for T_0). K: (2, 6) the selector of E_k (:func:`selector`).
    Q: (6, 6) shape of T_k, L^T P L with L = [I; K] (the projection of E_k on xi up to
    rounding: xi in T_k puts (xi, K xi) in E_k exactly, no inverse involved).
    psi_prev: (6, 6), the shape of Psi_{k-1} used in the identity ((1 + shrink) Q_{k-1}).
    s: the successor scale of the identity; R: (8, 8) multiplier shape (diagonal).
    certificates: the Gram certificates (name "step", basis exponents over d (N, 8), Gram).
    basis_size, compile_s, solve_s, wall_s: measured cost; status: solver status;
    margin: the Gram margin reached. prev_centre: the centre (6,) of Psi_{k-1} when it is
    not this set's (a re-centred chain, :func:`design_step`); None: the same centre.
    """

    k: int
    centre: FloatArray
    Q: FloatArray
    P: FloatArray | None = None
    K: FloatArray | None = None
    psi_prev: FloatArray | None = None
    s: float = math.nan
    R: FloatArray | None = None
    certificates: tuple[GramCertificate, ...] = ()
    basis_size: int = 0
    compile_s: float = 0.0
    solve_s: float = 0.0
    wall_s: float = 0.0
    status: str = ""
    margin: float = math.nan
    prev_centre: FloatArray | None = None


def rest_centre(x0: float = 0.0, y0: float = 0.0, heading: float = 0.0) -> FloatArray:
    """The v-form rest equilibrium (x0, y0, sin, cos, 0, 0) (6,) [m, m, -, -, m/s, rad/s]."""
    return np.array([x0, y0, math.sin(heading), math.cos(heading), 0.0, 0.0])


def terminal_set(radii: tuple[float, ...] = (0.1, 0.5, 0.1, 0.1, 0.1, 0.1),
                 centre: FloatArray | None = None) -> SosSet:
    """T_0: the axis-aligned ellipsoid with the given radii (6,) about a rest equilibrium
    (default the origin, heading 0)."""
    r = np.asarray(radii, dtype=np.float64)
    if r.shape != (N_STATE,) or not np.all(r > 0):
        raise DesignError(f"terminal radii must be 6 positive numbers, got {radii!r}")
    c = rest_centre() if centre is None else np.asarray(centre, dtype=np.float64)
    return SosSet(k=0, centre=c, Q=np.diag(1.0 / r**2))


def projected_shape(P: FloatArray) -> FloatArray:
    """Q = ((P^{-1})_{xi xi})^{-1} (6, 6): the projection of {d^T P d <= 1} (8-D) onto xi."""
    W = np.linalg.inv(P)
    Q = np.linalg.inv(W[:N_STATE, :N_STATE])
    return np.asarray(0.5 * (Q + Q.T), dtype=np.float64)


def selector(P: FloatArray) -> FloatArray:
    """K (2, 6), u = K (xi - xi_c): the input of E's slice centre, W_{u xi} W_{xi xi}^{-1}
    with W = P^{-1}; (xi, K xi) is in E iff xi is in its projection."""
    W = np.linalg.inv(P)
    K = np.linalg.solve(W[:N_STATE, :N_STATE], W[:N_STATE, N_STATE:]).T
    return np.asarray(K, dtype=np.float64)


def extent_along_heading(Q: FloatArray, heading: float = 0.0) -> float:
    """Largest d [m] with the rest state at distance d along the heading inside
    {(xi - xi_c)^T Q (xi - xi_c) <= 1}: 1 / sqrt(q^T Q q), q = (cos, sin, 0, 0, 0, 0)."""
    q = np.zeros(N_STATE)
    q[IX], q[IY] = math.cos(heading), math.sin(heading)
    return float(1.0 / math.sqrt(float(q @ Q @ q)))


def step_polys(model: DynamicUnicycle, centre: FloatArray) -> list[Poly]:
    """The Euler successor F(w) (6 outputs) as polynomials in the deviation d (8 vars)."""
    pm = model.vform_euler()
    wc = np.concatenate([centre, np.zeros(2)])
    ds = Poly.variables(N_EXT)
    shift = [ds[i] + float(wc[i]) for i in range(N_EXT)]
    return [Poly(pm.exponents, pm.coefficients[j]).compose(shift) for j in range(N_STATE)]


def step_basis(r_support: tuple[int, ...]) -> IntArray:
    """{1, d_i, d_p d_j : p in r_support} (before pruning), exponents (N, 8)."""
    rows = [r for r in monomials(N_EXT, 2) if r.sum() < 2 or any(r[p] for p in r_support)]
    return np.array(rows, dtype=np.int64)


def _limit_lmi(P: cp.Variable, i: int, bound: float) -> cp.Constraint:
    """|d_i| <= bound on {d^T P d <= 1}: [[bound^2, e_i^T], [e_i, P]] >= 0 (symmetric)."""
    e = np.zeros((N_EXT, 1))
    e[i, 0] = 1.0
    M = cp.bmat([[np.array([[bound**2]]), e.T], [e, P]])
    c: cp.Constraint = M >> 0
    return c


def design_step(model: DynamicUnicycle, prev: SosSet, options: ChainOptions,
                k: int, centre: FloatArray | None = None) -> SosSet:
    """E_k from T_{k-1} (see module), centred on ``centre`` (6,), a rest equilibrium
    (default T_{k-1}'s centre; another one re-centres the chain, OCSP's new equilibrium:
    Psi_{k-1} stays centred on T_{k-1}'s centre, recorded as ``prev_centre``). Raises
    DesignError if the SOS problem fails."""
    t0 = time.perf_counter()
    c_prev = prev.centre
    centre = c_prev if centre is None else np.asarray(centre, dtype=np.float64)
    F = step_polys(model, centre)
    prog, P, s, psi, R, sc = step_program(F, prev, options, k)
    cons: list[cp.Constraint] = [P >> 0, s >= 0]
    for i in (IT1, IT2):
        cons.append(_limit_lmi(P, i, model.tau_max))
    cons.append(_limit_lmi(P, IV, model.v_max))
    cons += [_limit_lmi(P, i, b) for i, b in options.caps]
    for q in options.keep:
        qv = np.asarray(q, dtype=np.float64)
        cons.append(qv @ P @ qv <= 1.0)
    if options.nest and prev.P is not None and k >= options.nest_from:
        assert prev.K is not None
        L = np.vstack([np.eye(N_STATE), prev.K])
        M = L.T @ P @ L
        cons.append(prev.Q - 0.5 * (M + M.T) >> 0)
    prog.add_constraints(cons)
    Qs = np.asarray(options.targets, dtype=np.float64).reshape(-1, N_EXT)
    res, Pv, s_value, K, Q = solve_step(
        prog, P, s, Qs, prev, options, model, k,
        f"multiplier scale {options.r_scale}, basis {sc.basis.shape[0]}")
    return SosSet(
        k=k, centre=centre, Q=0.5 * (Q + Q.T), P=Pv, K=K, psi_prev=psi, s=s_value, R=R,
        prev_centre=None if centre is c_prev else c_prev,
        certificates=res.certificates, basis_size=int(sc.basis.shape[0]),
        compile_s=res.compile_time_s, solve_s=res.stats.solve_time_s,
        wall_s=time.perf_counter() - t0, status=res.status.value, margin=res.margin,
    )


def step_program(F: list[Poly], prev: SosSet, options: ChainOptions, k: int
                 ) -> tuple[SosProgram, cp.Variable, cp.Variable, FloatArray, FloatArray,
                            SosConstraint]:
    """The SOS program of set k's identity (module docstring) for the successor F (6 polys
    in d): Psi_{k-1} = (1 + shrink) Q_{k-1} about T_{k-1}'s centre, the multiplier
    (1 + d^T R d), R = r_scale on ``r_support``. Returns (program, P (8, 8) and s variables,
    Psi's shape (6, 6), R (8, 8), the SOS constraint); raises DesignError without a basis."""
    c_prev = prev.centre
    psi = (1.0 + options.shrink) * prev.Q
    dev = [F[i] - float(c_prev[i]) for i in range(N_STATE)]
    psi_f = Poly.constant(0.0, N_EXT)
    for a in range(N_STATE):
        for b in range(N_STATE):
            if psi[a, b] != 0.0:
                psi_f = psi_f + dev[a] * dev[b] * float(psi[a, b])
    R = np.zeros((N_EXT, N_EXT))
    ds = Poly.variables(N_EXT)
    mult = Poly.constant(1.0, N_EXT)
    for p in options.r_support:
        R[p, p] = options.r_scale
        if options.r_scale:
            mult = mult + ds[p] * ds[p] * options.r_scale
    P = cp.Variable((N_EXT, N_EXT), symmetric=True, name="P")
    s = cp.Variable(name="s")
    one_minus_v = PolyExpr.from_poly(Poly.constant(1.0, N_EXT)) - quadratic_form(P, N_EXT)
    target = scaled(1.0 - psi_f, s) - one_minus_v * mult
    prog = SosProgram()
    try:
        sc = prog.add_sos(target, step_basis(options.r_support), name="step")
    except ValueError as e:
        raise DesignError(f"set {k}: SOS problem has no basis ({e})") from None
    return prog, P, s, psi, R, sc


def solve_step(prog: SosProgram, P: cp.Variable, s: cp.Variable, Qs: FloatArray,
               prev: SosSet, options: ChainOptions, model: DynamicUnicycle, k: int,
               what: str) -> tuple[SosResult, FloatArray, float, FloatArray, FloatArray]:
    """Solve one set's SOS program ``prog`` (its constraints added) with the module's
    objective, each term relative to ``prev``: the extents q^T P q of the targets Qs (t, 8)
    blended (``w_extent``) with the spread of diag(P). Returns (result, P (8, 8), s, the
    selector K (2, 6), Q = L^T P L (6, 6)); raises DesignError naming set k and ``what``."""
    if prev.P is not None:
        Pref = prev.P
    else:
        Pref = np.zeros((N_EXT, N_EXT))
        Pref[:N_STATE, :N_STATE] = prev.Q
        Pref[N_STATE:, N_STATE:] = np.eye(2) / model.tau_max**2
    ref_q = np.einsum("ti,ij,tj->t", Qs, Pref, Qs)
    extent = cp.sum(cp.hstack([q @ P @ q / r for q, r in zip(Qs, ref_q, strict=True)]))
    spread = cp.sum(cp.multiply(cp.diag(P), 1.0 / np.diag(Pref)))
    objective = (options.w_extent * extent / len(Qs)
                 + (1.0 - options.w_extent) * spread / N_EXT)
    with warnings.catch_warnings():  # an inaccurate solve is in res.status, kept per set
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        res = prog.solve(objective, maximise_margin=options.margin_cap > 0,
                         margin_cap=options.margin_cap, objective_slack=options.objective_slack)
    if res.status not in (SolveStatus.OPTIMAL, SolveStatus.INACCURATE) or P.value is None:
        why = f": {res.message}" if res.message else ""
        raise DesignError(f"set {k}: SOS problem {res.status.value}{why} ({what})")
    s_value = s.value
    if s_value is None:
        raise DesignError(f"set {k}: the solver returned no multiplier scale")
    Pv = 0.5 * (np.asarray(P.value) + np.asarray(P.value).T)
    if np.linalg.eigvalsh(Pv)[0] <= 0:
        raise DesignError(f"set {k}: the solved P is not positive definite")
    K = selector(Pv)
    L = np.vstack([np.eye(N_STATE), K])
    Q = L.T @ Pv @ L
    return res, Pv, float(s_value), K, Q


def one_step_chain(model: DynamicUnicycle, terminal: SosSet, n_sets: int,
                   options: ChainOptions | None = None) -> list[SosSet]:
    """[T_0, E_1/T_1, ..., E_n/T_n]: the one-step chain from the terminal set (module
    docstring). Raises DesignError (one line) on the first infeasible set."""
    if n_sets < 0:
        raise DesignError(f"n_sets must be >= 0, got {n_sets}")
    opts = ChainOptions() if options is None else options
    chain = [terminal]
    for k in range(1, n_sets + 1):
        chain.append(design_step(model, chain[-1], opts, k))
    return chain


__all__ = [
    "ChainOptions",
    "SosSet",
    "design_step",
    "extent_along_heading",
    "one_step_chain",
    "projected_shape",
    "rest_centre",
    "step_basis",
    "step_polys",
    "selector",
    "terminal_set",
]
