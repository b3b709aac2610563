"""The SOS one-step chain with MOVING centres: every set centred on a trim state of a path.

Why. :mod:`oatrace.controllers.sos.design` centres every set on a rest equilibrium, where
the lateral mode y+ = y + T v s is neutral (v = 0): the sets only narrow sideways and the
chain covers 10-12 sets/m (``benchmarks/results/sos-family.md``). Around a moving state the
heading steers y (the linearisation is controllable laterally), and a chain whose set k is
centred one Euler step further back along the path than set k - 1 advances T v_k per set:
1 / (T v0) = 8 sets/m at T = 0.5 s, v0 = 0.25 m/s, the paper's density.

Coordinates. As design.py: w = (xi, tau) (8,), xi = (x, y, s, c, v, theta') the v-form
(``VFORM_STATE``), tau = (tau1, tau2) [N m]; set k lives in the deviation
d = w - w_c(k) from its trim w_c(k) = (xi_c(k), tau_c(k)). The trims (:func:`trims`) are
computed backwards from the goal's rest state xi_c(0) = (x_g, y_g, sin h, cos h, 0, 0) and
given speeds v_k [m/s] and yaw rates theta'_k [rad/s] (v_0 = theta'_0 = 0), so that the
Euler v-form map F (``DynamicUnicycle.vform_euler``; the model has no damping) sends the
centre of set k EXACTLY (up to float rounding) onto the centre of set k - 1:

    F(xi_c(k), tau_c(k)) = xi_c(k - 1):
    tau_c1 + tau_c2 = (v_{k-1} - v_k) / (T k_v),  tau_c1 - tau_c2 = (th'_{k-1} - th'_k) / (T k_w),
    (s, c)_k = [[1, -T th'_k], [T th'_k, 1]] (s, c)_{k-1} / (1 + T^2 th'_k^2),
    (x, y)_k = (x, y)_{k-1} - T v_k (c, s)_k.

A straight path (theta'_k = 0) keeps every centre on s^2 + c^2 = 1 and its trim input is
zero while cruising (tau_c != 0 only where the speed changes: braking onto the rest goal).
A turn (theta'_k != 0) needs centres off the circle: one Euler step multiplies s^2 + c^2 by
1 + T^2 theta'^2, so going backwards it shrinks by that factor per step (reported, not
hidden; the identity below does not need the centres on the circle).

Sets and what is proven: exactly design.py's Proposition 2 (46)-(47) identity, with F
composed with the shift w = w_c(k) + d (nonzero v_c and tau_c) and Psi_{k-1} centred on
xi_c(k - 1):

    s (1 - Psi_{k-1}(F(w_c(k) + d))) - (1 + d^T R d) (1 - d^T P_k d) = m(d)^T G m(d), G >= 0,

Psi_{k-1}(xi) = (1 + shrink) (xi - xi_c(k-1))^T Q_{k-1} (xi - xi_c(k-1)): every w in
E_k = {d^T P_k d <= 1} has F(w) in T_{k-1} (the Euler v-form, on or off the manifold; nothing
about the plant's exact flow). The limits are no longer centred at 0: |tau_c,i + d_i| <=
tau_max on E_k iff |tau_c,i| + sqrt((P_k^{-1})_ii) <= tau_max (E_k is symmetric about its
centre, so the reduced bound tau_max - |tau_c,i| is exact, not conservative), the LMI
[[b^2, e_i^T], [e_i, P_k]] >= 0 with b = tau_max - |tau_c,i|; likewise |v| <= v_max with
b = v_max - |v_c|. A trim with |tau_c,i| >= tau_max or |v_c| >= v_max is refused in one line.

Bilinearity: handled as in design.py. The multiplier shape R (diagonal over s and c, scale
``r_scale``) is fixed and the free scale s is put on the successor term, so the identity is
jointly linear in (s, P_k, G). Every bilinear term of F in d (d_v d_c, d_v d_s, d_c d_w,
d_s d_w) still contains s or c, as at rest. Objective (linear in P_k): design.py's, the
target extents (targets rotated to the centre's heading) blended with the mean of
P_ii / P_{k-1, ii} (every direction kept relative to the previous set). The range caps
(``ChainOptions.caps``) and targets are given for heading 0 and turned with the centre's
heading ((x, y) and (c, s) rotated): a cap on index i is |u^T d| <= b along the turned unit
vector u, the LMI [[b^2, u^T], [u, P_k]] >= 0.

Measured (``benchmarks/results/sos-moving.md``, same T_0 for both): at 0.25 m/s, 177 sets
cover 23.7 m (7.5 sets/m; the paper ~8 sets/m over ~22 m) and the lateral half-width grows
0.25 -> 0.395 m, against today's rest chain 40 sets over 3.5 m (11.4 sets/m, lateral
0.25 -> 0.006 m); 0.2 m/s: 9.0 sets/m over 24.4 m; 0.3 m/s: 6.4 sets/m over 22.8 m. Limits:
the c radius only shrinks (neutral, fed by T d_s d_theta'), so T_0 needs a c radius of 0.1
(with 0.03 the chain collapsed at set ~145); cruise sets hold no rest state (the speed
radius is v_max - v_c), so a robot starting from rest needs ``ramp_speeds(...,
rest_at_start=True)``; a turn's exact centres leave the circle (|(s, c)| 0.964 after
1.19 rad at radius 2 m), yet the on-circle state at each centre stays inside T_k when the
turn comes 10 sets after the goal; on the franze2015 guide, where it comes after 96 straight
sets (the c radius already shrunk), it does not (Psi 1.3 just after the corner, 5.6 at the
start): past the corner that chain is certified for Euler only, not for the robot's states.

Maps (``STEP_MAPS``): ``design_trim_step(..., step_map=...)`` proves the identity for the
Euler v-form ("euler", the default, everything above) or for the trim-rotation map
("trim_rotation", :func:`trim_rotation_polys`: the heading turned by exactly T theta'_c of
the set's own trim, degree 2; phi = 0 is Euler), which keeps the trims of a turn on the
circle: :mod:`oatrace.controllers.sos.guide` (the franze2015 guides, measured in
``benchmarks/results/sos-guide.md``). A set records the map's name (``MovingSet.step_map``).

The certificates are not re-checked here (controllers do not import analysis). A recorded
moving chain (``oatrace offline franze2015 --moving``: each set with its tau_c) is
re-certified by ``oatrace.analysis.certificates.sos_chain``: the identity about
(xi_c, tau_c) and the limits about the trim (the reduced bounds above).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np
import numpy.typing as npt

from oatrace.controllers.sos.design import (
    IC,
    IS,
    IT1,
    IT2,
    IV,
    IW,
    IX,
    IY,
    N_EXT,
    N_STATE,
    ChainOptions,
    SosSet,
    _limit_lmi,
    rest_centre,
    solve_step,
    step_program,
)
from oatrace.core import DesignError, FloatArray
from oatrace.models import DynamicUnicycle
from oatrace.sets.poly import Poly
from oatrace.sets.sos import GramCertificate


@dataclass(frozen=True)
class Trim:
    """One chain centre: xi_c (6,) [m, m, -, -, m/s, rad/s] and the trim input tau_c (2,)
    [N m] with F(xi_c, tau_c) = the previous centre."""

    centre: FloatArray
    tau: FloatArray


@dataclass(frozen=True)
class MovingSet(SosSet):
    """A set of the moving chain: :class:`SosSet` (``prev_centre`` always the centre of
    Psi_{k-1}) plus its trim input tau_c (2,) [N m]; the deviation is d = w - (centre,
    tau_c). step_map: the map F the identity proves (``STEP_MAPS``)."""

    tau_c: FloatArray = field(default_factory=lambda: np.zeros(2))
    step_map: str = "euler"


def recorded_set(k: int, data: Mapping[str, Any],
                 grams: Sequence[tuple[str, npt.ArrayLike, npt.ArrayLike]] = ()) -> SosSet:
    """Set k of a chain rebuilt from its recorded certificate data (``oatrace.trace``'s
    ``sos_terminal`` for k = 0, ``sos_one_step`` else: arrays by name, ``step_map`` as its
    character codes) and Gram certificates (name, basis (N, 8), Gram (N, N)); the Gram
    residual and polynomial are not recorded (nan, zero). Raises KeyError on missing data,
    ValueError (one line) on a ``step_map`` that is not the codes of a name in `STEP_MAPS`."""
    d = {key: np.asarray(v, dtype=np.float64) for key, v in data.items()}
    if k == 0:
        return SosSet(k=0, centre=d["centre"], Q=d["Q"])
    certs = tuple(GramCertificate(
        name, np.asarray(basis, dtype=np.int64), np.asarray(G, dtype=np.float64),
        float(np.linalg.eigvalsh(np.asarray(G, dtype=np.float64))[0]), math.nan,
        Poly(np.zeros((0, N_EXT), np.int64), np.zeros(0), n_vars=N_EXT))
        for name, basis, G in grams)
    step_map = _step_map_name(d.get("step_map"))
    return MovingSet(
        k=k, centre=d["centre"], Q=d["Q"], P=d["P"], K=d["K"], psi_prev=d["psi"],
        s=float(d["s"].ravel()[0]), R=d["R"], prev_centre=d["psi_centre"], certificates=certs,
        margin=float(d["margin"].ravel()[0]), tau_c=d.get("tau_c", np.zeros(2)),
        step_map=step_map)


def _step_map_name(codes: FloatArray | None) -> str:
    """The recorded map name (character codes; none recorded: "euler"), checked."""
    if codes is None:
        return "euler"
    c = codes.ravel()
    ok = c.size > 0 and bool(np.all(np.isfinite(c)) and np.all(c == np.round(c))
                             and np.all((c >= 32) & (c <= 126)))
    name = "".join(chr(int(x)) for x in c) if ok else "?"
    if name not in STEP_MAPS:
        raise ValueError(f"recorded step_map {name!r} is not one of {', '.join(STEP_MAPS)}")
    return name


def ramp_speeds(n: int, v_cruise: float, dv: float, rest_at_start: bool = False) -> FloatArray:
    """v_0..v_n (n + 1,) [m/s]: 0, then + dv [m/s] per set up to v_cruise (a braking ramp
    onto the rest goal when read from k = n down to 0); rest_at_start: also down to 0 at
    k = n by dv per set (set n centred at rest: the robot starts from rest)."""
    if n < 0 or not v_cruise > 0 or not dv > 0:
        raise DesignError(f"ramp needs n >= 0, v_cruise > 0, dv > 0; got {n}, {v_cruise}, {dv}")
    k = np.arange(n + 1)
    v = np.minimum(k * dv, v_cruise)
    return np.minimum(v, (n - k) * dv) if rest_at_start else v


def trim_input(model: DynamicUnicycle, prev: FloatArray, v: float, yaw_rate: float,
               k: int) -> FloatArray:
    """tau_c (2,) [N m] of set k's trim: the torque that takes (v, theta') = (v, yaw_rate)
    [m/s, rad/s] to set k - 1's (prev (6,)) in one step of v, theta' (exact in (18) and in
    every design map), tau1 + tau2 = (v_{k-1} - v) / (T k_v), tau1 - tau2 =
    (theta'_{k-1} - theta') / (T k_w). Raises DesignError (one line) when |tau_c| or |v|
    is not strictly inside the limits."""
    t_sum = (prev[IV] - v) / (model.dt * model.k_v)
    t_dif = (prev[IW] - yaw_rate) / (model.dt * model.k_w)
    tau = np.array([0.5 * (t_sum + t_dif), 0.5 * (t_sum - t_dif)])
    if np.abs(tau).max() >= model.tau_max or abs(v) >= model.v_max:
        raise DesignError(f"set {k}: trim input tau_c = ({tau[0]:.3g}, {tau[1]:.3g}) N m "
                          f"at v = {v:.3g} m/s is beyond |tau| < {model.tau_max} N m, "
                          f"|v| < {model.v_max} m/s")
    return tau


def trims(model: DynamicUnicycle, speeds: FloatArray, yaw_rates: FloatArray | None = None,
          goal: tuple[float, float] = (0.0, 0.0), heading: float = 0.0,
          on_circle: bool = False) -> list[Trim]:
    """The centres w_c(0..n) backwards from the goal's rest state (module docstring):
    speeds v_k (n + 1,) [m/s] and yaw rates theta'_k (n + 1,) [rad/s] (default 0: a straight
    path), v_0 = theta'_0 = 0. on_circle: put each turning centre's (s, c) back on the unit
    circle (then F(w_c(k)) misses xi_c(k-1) by a factor 1 + T^2 theta'_k^2 in (s, c), which
    the identity carries as a constant offset; positions and tau_c stay exact). Raises
    DesignError (one line) when a trim input or speed is beyond the limits."""
    v = np.asarray(speeds, dtype=np.float64)
    w = np.zeros_like(v) if yaw_rates is None else np.asarray(yaw_rates, dtype=np.float64)
    if v.ndim != 1 or w.shape != v.shape or v.size == 0:
        raise DesignError(f"speeds and yaw rates must be two 1-D arrays of one length, "
                          f"got {v.shape} and {w.shape}")
    if v[0] != 0.0 or w[0] != 0.0:
        raise DesignError("the goal's centre must be at rest (v_0 = theta'_0 = 0)")
    T = model.dt
    out = [Trim(rest_centre(goal[0], goal[1], heading), np.zeros(2))]
    for k in range(1, v.size):
        p = out[-1].centre
        tau = trim_input(model, p, float(v[k]), float(w[k]), k)
        a = T * w[k]
        s = (p[IS] - a * p[IC]) / (1.0 + a * a)
        c = (p[IC] + a * p[IS]) / (1.0 + a * a)
        if on_circle and a != 0.0:
            r = math.hypot(s, c)
            s, c = s / r, c / r
        x, y = p[IX] - T * v[k] * c, p[IY] - T * v[k] * s
        out.append(Trim(np.array([x, y, s, c, v[k], w[k]]), tau))
    return out


STEP_MAPS = ("euler", "trim_rotation")
"""The one-step maps a moving set can be designed with: the Euler v-form
(``DynamicUnicycle.vform_euler``) and the trim rotation (:func:`trim_rotation_polys`)."""


def trim_polys(model: DynamicUnicycle, trim: Trim, step_map: str = "euler") -> list[Poly]:
    """F(w_c + d) (6 outputs) as polynomials in the deviation d (8 vars), F the named
    ``step_map`` (``STEP_MAPS``). Raises DesignError on an unknown name."""
    if step_map == "trim_rotation":
        return trim_rotation_polys(model, trim)
    if step_map != "euler":
        raise DesignError(f"unknown step map {step_map!r}: one of {', '.join(STEP_MAPS)}")
    pm = model.vform_euler()
    wc = np.concatenate([trim.centre, trim.tau])
    ds = Poly.variables(N_EXT)
    shift = [ds[i] + float(wc[i]) for i in range(N_EXT)]
    return [Poly(pm.exponents, pm.coefficients[j]).compose(shift) for j in range(N_STATE)]


def rotation_angle(model: DynamicUnicycle, yaw_rate: float) -> tuple[float, float, float, float]:
    """(cos phi, sin phi, cos phi/2, sin phi/2) of the trim's heading step phi = T theta'_c
    [rad], computed as the recording checker does (``math.cos(dt * theta'_c)``)."""
    phi = float(model.dt) * float(yaw_rate)
    return math.cos(phi), math.sin(phi), math.cos(0.5 * phi), math.sin(0.5 * phi)


def trim_rotation_polys(model: DynamicUnicycle, trim: Trim) -> list[Poly]:
    """The trim-rotation map F_phi(w) (6 outputs) as polynomials in d = w - w_c (8 vars),
    degree 2, phi = T theta'_c the trim's own heading step (:mod:`oatrace.controllers.sos.guide`):

        (s, c)+ = Rot(phi) (s, c) + T (theta' - theta'_c) Rot(phi) (c, -s),
        (x, y)+ = (x, y) + T v Rot(phi / 2) (c, s),
        v+ = v + T k_v (tau1 + tau2),  theta'+ = theta' + T k_w (tau1 - tau2),

    Rot(a) (p, q) = (p cos a + q sin a, q cos a - p sin a) on (s, c) (the heading turned by
    +a), i.e. s+ = cos(phi) s + sin(phi) c + ...; phi = 0 is exactly the Euler map."""
    T, kv, kw = model.dt, model.k_v, model.k_w
    cp_, sp_, ch, sh = rotation_angle(model, float(trim.centre[IW]))
    wc = np.concatenate([trim.centre, trim.tau])
    ds = Poly.variables(N_EXT)
    x, y, s, c, v, th, t1, t2 = (ds[i] + float(wc[i]) for i in range(N_EXT))
    dth = ds[IW]
    return [
        x + v * (c * ch - s * sh) * T,
        y + v * (s * ch + c * sh) * T,
        s * cp_ + c * sp_ + dth * (c * cp_ - s * sp_) * T,
        c * cp_ - s * sp_ - dth * (s * cp_ + c * sp_) * T,
        v + (t1 + t2) * (T * kv),
        th + (t1 - t2) * (T * kw),
    ]


def _rotated(q: FloatArray, heading: float) -> FloatArray:
    """A deviation q (8,) given for heading 0, turned to ``heading`` ((x, y) and (c, s))."""
    r = q.copy()
    ch, sh = math.cos(heading), math.sin(heading)
    r[IX], r[IY] = ch * q[IX] - sh * q[IY], sh * q[IX] + ch * q[IY]
    r[IC], r[IS] = ch * q[IC] - sh * q[IS], sh * q[IC] + ch * q[IS]
    return r


def _direction_lmi(P: cp.Variable, u: FloatArray, bound: float) -> cp.Constraint:
    """|u^T d| <= bound on {d^T P d <= 1}: [[bound^2, u^T], [u, P]] >= 0."""
    col = u.reshape(N_EXT, 1)
    c: cp.Constraint = cp.bmat([[np.array([[bound**2]]), col.T], [col, P]]) >> 0
    return c


def design_trim_step(model: DynamicUnicycle, prev: SosSet, trim: Trim, options: ChainOptions,
                     k: int, step_map: str = "euler") -> MovingSet:
    """E_k centred on ``trim``, mapping into T_{k-1} (``prev``, Psi centred on its centre)
    under the map ``step_map`` (``STEP_MAPS``): see module. Raises DesignError (one line) on
    a trim beyond the limits or a failed solve."""
    t0 = time.perf_counter()
    tau_c, v_c = trim.tau, float(trim.centre[IV])
    bounds = [(IT1, model.tau_max - abs(float(tau_c[0]))),
              (IT2, model.tau_max - abs(float(tau_c[1]))), (IV, model.v_max - abs(v_c))]
    if min(b for _, b in bounds) <= 0:
        raise DesignError(f"set {k}: trim input tau_c = ({tau_c[0]:.3g}, {tau_c[1]:.3g}) N m, "
                          f"v_c = {v_c:.3g} m/s leaves no room inside |tau| <= "
                          f"{model.tau_max} N m, |v| <= {model.v_max} m/s")
    F = trim_polys(model, trim, step_map)
    c_prev = prev.centre
    prog, P, s, psi, R, sc = step_program(F, prev, options, k)
    cons: list[cp.Constraint] = [P >> 0, s >= 0]
    cons += [_limit_lmi(P, i, b) for i, b in bounds]
    heading = math.atan2(float(trim.centre[IS]), float(trim.centre[IC]))
    for i, cap in options.caps:
        unit = np.zeros(N_EXT)
        unit[i] = 1.0
        cons.append(_direction_lmi(P, _rotated(unit, heading), cap))
    for q in options.keep:
        qv = _rotated(np.asarray(q, dtype=np.float64), heading)
        cons.append(qv @ P @ qv <= 1.0)
    prog.add_constraints(cons)
    Qs = np.array([_rotated(np.asarray(q, dtype=np.float64), heading)
                   for q in options.targets]).reshape(-1, N_EXT)
    res, Pv, s_value, K, Q = solve_step(
        prog, P, s, Qs, prev, options, model, k,
        f"moving centre, v_c {v_c:.3g} m/s, basis {sc.basis.shape[0]}")
    return MovingSet(
        k=k, centre=trim.centre, Q=0.5 * (Q + Q.T), P=Pv, K=K, psi_prev=psi, s=s_value,
        R=R, prev_centre=c_prev, certificates=res.certificates,
        basis_size=int(sc.basis.shape[0]), compile_s=res.compile_time_s,
        solve_s=res.stats.solve_time_s, wall_s=time.perf_counter() - t0,
        status=res.status.value, margin=res.margin, tau_c=trim.tau, step_map=step_map,
    )


def moving_chain(model: DynamicUnicycle, terminal: SosSet, path: list[Trim],
                 options: ChainOptions | None = None) -> list[SosSet]:
    """[T_0, E_1/T_1, ..., E_n/T_n] on the trims path[0..n] (path[0] is T_0's centre, a rest
    state). Raises DesignError (one line) on the first infeasible set."""
    if not path or not np.allclose(path[0].centre, terminal.centre, rtol=0, atol=1e-12):
        raise DesignError("the first trim must be the terminal set's centre")
    opts = ChainOptions() if options is None else options
    chain: list[SosSet] = [terminal]
    for k, trim in enumerate(path[1:], start=1):
        chain.append(design_trim_step(model, chain[-1], trim, opts, k))
    return chain


def path_extents(S: SosSet) -> tuple[float, float, float]:
    """Half-widths of T_k's projection along its centre's heading, across it [m], and its
    heading radius (the projection on the direction (c, -s) of (s, c)) [-, ~rad]."""
    W = np.linalg.inv(S.Q)
    h = math.atan2(float(S.centre[IS]), float(S.centre[IC]))
    along = np.zeros(N_STATE)
    along[IX], along[IY] = math.cos(h), math.sin(h)
    across = np.zeros(N_STATE)
    across[IX], across[IY] = -math.sin(h), math.cos(h)
    turn = np.zeros(N_STATE)
    turn[IS], turn[IC] = math.cos(h), -math.sin(h)
    return tuple(float(math.sqrt(u @ W @ u)) for u in (along, across, turn))  # type: ignore[return-value]


__all__ = [
    "STEP_MAPS",
    "MovingSet",
    "Trim",
    "design_trim_step",
    "moving_chain",
    "path_extents",
    "ramp_speeds",
    "rotation_angle",
    "trim_input",
    "trim_polys",
    "trim_rotation_polys",
    "trims",
]
