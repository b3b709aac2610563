"""The dynamic unicycle of seed 000 (Franzè & Lucia 2015, eq. (18)) and its polynomial recast.

Plant (18), torque-driven differential drive, state q, q' = (x, y, theta, x', y', theta')
[m, m, rad, m/s, m/s, rad/s], input tau = (tau1, tau2) [N m] on the two wheels:

    x''     = -y' theta' + cos(theta) (tau1 + tau2) / (m r)
    y''     =  x' theta' + sin(theta) (tau1 + tau2) / (m r)                       (18)
    theta'' =  R (tau1 - tau2) / (I r)

(the extracted text lost the minus sign of x''; the sign is fixed by physics: (18) must keep
the nonholonomic constraint (17) x' sin(theta) - y' cos(theta) = 0, and it does only with
-y' theta'). m mass [kg], I yaw inertia [kg m^2], R the torque's moment arm ("length") [m],
r wheel radius [m].

Exact solution with tau held over the sample time T (zero-order hold). With the forward
speed v = x' cos + y' sin and the lateral speed nu = x' sin - y' cos, (18) is
v' = a = (tau1 + tau2)/(m r), nu' = 0, theta'' = alpha = R (tau1 - tau2)/(I r), so
theta(t) = theta0 + w0 t + alpha t^2/2, v(t) = v0 + a t, nu constant, and
(x', y') = v (cos, sin) + nu (sin, -cos); the positions are the integrals of (x', y'),
computed by Gauss-Legendre quadrature with `QUADRATURE_NODES` nodes (the integrand is entire
and its phase moves by |w0| T + |alpha| T^2/2 rad, so 20 nodes reach rounding; the tests
compare with RK4 of the printed (18) at 4,000 substeps). This is chosen over a fine RK4
substep because it keeps nu exactly constant: the plant's nonholonomic residual is the
initial one to rounding, at any step length.

Recast (section 2.3, (62)): z = (x, y, theta, x', y', theta', sin theta, cos theta), 8 states,
with the equalities z7^2 + z8^2 = 1 (62) and z4 z7 - z5 z8 = 0 (17). The printed (63),
z4 z8 - z5 z7 = 0, says x' cos(theta) = y' sin(theta) (velocity normal to the heading);
that is a typo: (17) is z4 z7 - z5 z8 = 0, implemented here. The paper's design model is
the forward-Euler step z+ = z + T f(z, tau) with T = 0.5 s (section 6).

Reduced "v-form" (SPEC 4.1, SOS probe): xi = (x, y, s, c, v, theta'), 6 states, with
s = sin theta, c = cos theta, v = x' c + y' s:

    x' = v c,  y' = v s,  s' = c theta',  c' = -s theta',  v' = a,  theta'' = alpha.

It drops theta (kept only modulo 2 pi, by (s, c)) and the lateral speed nu = x' s - y' c,
which (17) sets to 0. The maps are exact on the manifold {s^2 + c^2 = 1, nu = 0}:
recast -> v-form keeps (x, y, s, c, theta') and v; v-form -> recast rebuilds x' = v c,
y' = v s and theta = atan2(s, c) unwrapped to the branch nearest a reference angle. Only
the equality s^2 + c^2 = 1 remains.

Euler leaves the manifold, and no polynomial step can keep it: one Euler step multiplies
s^2 + c^2 by (1 + T^2 theta'^2), and (17)'s residual becomes
nu (1 + T^2 theta'^2) + T^2 a theta' (s^2 + c^2). A step that keeps s^2 + c^2 = 1 must
act on the circle as F(e^{i theta}) = f_k e^{i k theta} with |f_k| = 1 (a Laurent
polynomial of unit modulus on the circle is a monomial); for the heading to follow
theta' this is k = 1 and f_1 = e^{i phi(theta', ...)}, and a polynomial f_1 with |f_1| = 1
for all real arguments is constant. So a polynomial re-discretisation on the manifold
exists only for a fixed rotation per step. This module gives Euler (the paper's, degree 2)
and a degree-3 rotation step of the v-form (`DynamicUnicycle.vform_rotation`) whose circle
drift per step is phi^4/4 instead of T^2 theta'^2, phi the heading increment;
`manifold_residuals` measures both.

Polynomial maps are returned as `PolyMap`: exponents (T, n) over named variables and one
coefficient row per output, so an SOS design can compose them. Variables of the discrete
maps are the extended vector (z, tau) of Proposition 2.

Parameters (the paper gives none of m, I, R, r; section 6 gives T, the torque and speed
limits): see `DynamicUnicycle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from oatrace.core import ConfigError, FloatArray

IntArray = npt.NDArray[np.int64]

QUADRATURE_NODES = 20
"""Gauss-Legendre nodes for the position integrals of the exact plant step."""

PLANT_STATE = ("x", "y", "theta", "xdot", "ydot", "thetadot")
RECAST_STATE = (*PLANT_STATE, "sin_theta", "cos_theta")
VFORM_STATE = ("x", "y", "sin_theta", "cos_theta", "v", "thetadot")
INPUTS = ("tau1", "tau2")


@dataclass(frozen=True)
class PolyMap:
    """A polynomial map R^n -> R^p, out_j(xi) = sum_t C[j, t] prod_i xi_i^E[t, i].

    variables: the n names of xi; exponents E: (T, n) non-negative integers, one row per
    monomial, rows distinct; outputs: the p names; coefficients C: (p, T).
    """

    variables: tuple[str, ...]
    exponents: IntArray
    outputs: tuple[str, ...]
    coefficients: FloatArray

    def __post_init__(self) -> None:
        T, n = self.exponents.shape
        if n != len(self.variables) or self.coefficients.shape != (len(self.outputs), T):
            raise ConfigError(f"PolyMap shapes disagree: exponents {self.exponents.shape}, "
                              f"coefficients {self.coefficients.shape}, "
                              f"{len(self.variables)} variables, {len(self.outputs)} outputs")

    @property
    def degree(self) -> int:
        return int(self.exponents.sum(axis=1).max(initial=0))

    def __call__(self, xi: npt.ArrayLike) -> FloatArray:
        """Evaluate at xi (..., n) -> (..., p)."""
        pts = np.asarray(xi, dtype=np.float64)
        mono = np.prod(pts[..., None, :] ** self.exponents, axis=-1)
        return np.asarray(mono @ self.coefficients.T, dtype=np.float64)


Term = tuple[float, dict[str, int]]


def _mul(a: list[Term], b: list[Term]) -> list[Term]:
    """Product of two polynomials given as term lists."""
    out: list[Term] = []
    for ca, pa in a:
        for cb, pb in b:
            powers = dict(pa)
            for v, k in pb.items():
                powers[v] = powers.get(v, 0) + k
            out.append((ca * cb, powers))
    return out


def _scale(a: list[Term], k: float) -> list[Term]:
    return [(k * c, p) for c, p in a]


def _polymap(variables: tuple[str, ...], rows: dict[str, list[Term]]) -> PolyMap:
    """Build a `PolyMap` from terms (coefficient, {variable: power}) per output; like
    monomials are summed, zero coefficients kept out."""
    index = {v: i for i, v in enumerate(variables)}
    acc: dict[str, dict[tuple[int, ...], float]] = {}
    for out, terms in rows.items():
        d = acc.setdefault(out, {})
        for coef, powers in terms:
            exps = [0] * len(variables)
            for v, p in powers.items():
                exps[index[v]] += p
            key = tuple(exps)
            d[key] = d.get(key, 0.0) + float(coef)
    monos = sorted({e for d in acc.values() for e, c in d.items() if c != 0.0})
    col = {e: t for t, e in enumerate(monos)}
    C = np.zeros((len(rows), len(monos)))
    for j, out in enumerate(rows):
        for key, c in acc[out].items():
            if c != 0.0:
                C[j, col[key]] = c
    E = np.array(monos, dtype=np.int64).reshape(len(monos), len(variables))
    return PolyMap(variables, E, tuple(rows), C)


@dataclass(frozen=True)
class DynamicUnicycle:
    """The dynamic unicycle (18) as the simulated plant, with its recast design models.

    Plant state (x, y, theta, x', y', theta') [m, m, rad, m/s, m/s, rad/s]; input
    (tau1, tau2) [N m]; disturbance w (2,) [N m] added to the torques (section 6 has none:
    pass zeros). Defaults and their sources:

    - dt = 0.5 s: the paper's sampling time T (section 6, Euler step).
    - tau_max = 0.45 N m: the paper's (64)-(65), |tau_i| <= 0.45.
    - v_max = 0.4 m/s: the paper's (66), x'^2 + y'^2 <= 0.16.
    - m = 5 kg, r = 0.1 m, I = 0.5 kg m^2, R = 0.3 m: not in the paper; the values SPEC 4.1's
      SOS probe used (a plausible small robot), kept so the designs agree. With them one
      step of full torque changes v by T * 2 tau_max/(m r) = 0.9 m/s and theta' by
      T * 2 R tau_max/(I r) = 2.7 rad/s: the speed limit, not the torque, binds.
    - radius: the robot's clearance radius [m] for the recording (None: the world's
      ``robot_radius`` applies).
    """

    dt: float = 0.5
    tau_max: float = 0.45
    v_max: float = 0.4
    m: float = 5.0
    r: float = 0.1
    I: float = 0.5
    R: float = 0.3
    radius: float | None = None
    name: str = "dynamic_unicycle"
    state_names: tuple[str, ...] = PLANT_STATE
    input_names: tuple[str, ...] = INPUTS
    position_index: tuple[int, ...] = (0, 1)

    def __post_init__(self) -> None:
        for f in ("dt", "tau_max", "v_max", "m", "r", "I", "R"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"dynamic unicycle {f} must be a finite number > 0, got {v!r}")
        if self.radius is not None and not self.radius >= 0:
            raise ConfigError(f"dynamic unicycle radius must be >= 0, got {self.radius!r}")

    # --- constants of (18) ------------------------------------------------------------
    @property
    def k_v(self) -> float:
        """a = k_v (tau1 + tau2): forward acceleration per N m, 1/(m r) [1/(kg m)]."""
        return 1.0 / (self.m * self.r)

    @property
    def k_w(self) -> float:
        """alpha = k_w (tau1 - tau2): yaw acceleration per N m, R/(I r) [1/(kg m^2)]."""
        return self.R / (self.I * self.r)

    @property
    def u_lower(self) -> FloatArray:
        return np.full(2, -self.tau_max)

    @property
    def u_upper(self) -> FloatArray:
        return np.full(2, self.tau_max)

    @property
    def state_H(self) -> FloatArray:
        """No linear state rows: the speed bound (66) is quadratic, see `constraints`."""
        return np.zeros((0, 6))

    @property
    def state_g(self) -> FloatArray:
        return np.zeros(0)

    # --- the plant ----------------------------------------------------------------------
    def rhs(self, z: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """(18) as printed (trigonometric): dq/dt for plant states z (..., 6), tau (..., 2)."""
        z, tau = np.asarray(z, np.float64), np.asarray(tau, np.float64)
        th, xd, yd, wd = z[..., 2], z[..., 3], z[..., 4], z[..., 5]
        a = self.k_v * (tau[..., 0] + tau[..., 1])
        alpha = self.k_w * (tau[..., 0] - tau[..., 1])
        return np.stack([xd, yd, wd, -yd * wd + np.cos(th) * a, xd * wd + np.sin(th) * a,
                         np.zeros_like(th) + alpha], axis=-1)

    def step(self, z: FloatArray, u: FloatArray, w: FloatArray) -> FloatArray:
        """Exact successor of the plant state z (6,) after dt under tau = u + w held (2,)."""
        return self.flow(z, np.asarray(u, np.float64) + np.asarray(w, np.float64), self.dt)

    def flow(self, z: npt.ArrayLike, tau: npt.ArrayLike, t: float) -> FloatArray:
        """Exact solution of (18) at time t [s] from z (6,) under constant tau (2,) (module
        docstring: closed form for theta, theta', v, nu; quadrature for x, y)."""
        x0, y0, th0, xd0, yd0, w0 = (float(q) for q in np.asarray(z, np.float64))
        t1, t2 = (float(q) for q in np.asarray(tau, np.float64))
        a, alpha = self.k_v * (t1 + t2), self.k_w * (t1 - t2)
        s0, c0 = math.sin(th0), math.cos(th0)
        v0, nu = xd0 * c0 + yd0 * s0, xd0 * s0 - yd0 * c0

        def vel(tt: FloatArray | float) -> tuple[FloatArray, FloatArray]:
            th = th0 + w0 * tt + 0.5 * alpha * np.square(tt)
            v = v0 + a * np.asarray(tt)
            return v * np.cos(th) + nu * np.sin(th), v * np.sin(th) - nu * np.cos(th)

        nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
        tt = 0.5 * t * (nodes + 1.0)
        vx, vy = vel(tt)
        xd1, yd1 = vel(t)
        return np.array([x0 + 0.5 * t * float(weights @ vx), y0 + 0.5 * t * float(weights @ vy),
                         th0 + w0 * t + 0.5 * alpha * t * t, float(xd1), float(yd1),
                         w0 + alpha * t])

    def euler_trig(self, z: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """Forward Euler of the printed (18): z + T rhs(z, tau), plant states (..., 6)."""
        z = np.asarray(z, np.float64)
        return np.asarray(z + self.dt * self.rhs(z, tau), dtype=np.float64)

    # --- polynomial design models (recast, section 2.3) ---------------------------------
    def recast_field(self) -> PolyMap:
        """The continuous-time recast dz/dt = f(z, tau): 8 states + 2 inputs -> 8 rates."""
        return _polymap((*RECAST_STATE, *INPUTS), self._recast_rates())

    def recast_euler(self) -> PolyMap:
        """The paper's design model: z+ = z + T f(z, tau) (section 6), (z, tau) -> z+."""
        return _polymap((*RECAST_STATE, *INPUTS), self._euler(RECAST_STATE, self._recast_rates()))

    def vform_field(self) -> PolyMap:
        """The continuous-time v-form d xi/dt: 6 states + 2 inputs -> 6 rates."""
        return _polymap((*VFORM_STATE, *INPUTS), self._vform_rates())

    def vform_euler(self) -> PolyMap:
        """Forward Euler of the v-form, xi+ = xi + T g(xi, tau): (xi, tau) -> xi+."""
        return _polymap((*VFORM_STATE, *INPUTS), self._euler(VFORM_STATE, self._vform_rates()))

    def vform_rotation(self) -> PolyMap:
        """A polynomial rotation step of the v-form, closer to the plant than Euler, degree 3.

        With the exact heading increment phi = T theta' + T^2 alpha / 2 and the mean speed
        vbar = v + T a / 2 (both linear in (xi, tau)):

            s+ = p s + q c,  c+ = p c - q s,  p = 1 - phi^2/2,  q = phi,
            x+ = x + T vbar (c - s phi/2),  y+ = y + T vbar (s + c phi/2),
            v+ = v + T a,  theta'+ = theta' + T alpha   (exact).

        (p, q) is e^{i phi} to second order, so s^2 + c^2 is multiplied by
        p^2 + q^2 = 1 + phi^4/4 per step (Euler: 1 + T^2 theta'^2); the chord direction is
        cos/sin(theta + phi/2) to first order in phi. Polynomial, hence not exactly on the
        circle (module docstring)."""
        T, kv, kw = self.dt, self.k_v, self.k_w
        phi: list[Term] = [(T, {"thetadot": 1}), (0.5 * T * T * kw, {"tau1": 1}),
                           (-0.5 * T * T * kw, {"tau2": 1})]
        vbar: list[Term] = [(1.0, {"v": 1}), (0.5 * T * kv, {"tau1": 1}),
                            (0.5 * T * kv, {"tau2": 1})]
        s_, c_ = [(1.0, {"sin_theta": 1})], [(1.0, {"cos_theta": 1})]
        p = [(1.0, {}), *_scale(_mul(phi, phi), -0.5)]
        rows = {
            "x": [(1.0, {"x": 1}), *_scale(_mul(vbar, [*c_, *_scale(_mul(s_, phi), -0.5)]), T)],
            "y": [(1.0, {"y": 1}), *_scale(_mul(vbar, [*s_, *_scale(_mul(c_, phi), 0.5)]), T)],
            "sin_theta": [*_mul(p, s_), *_mul(phi, c_)],
            "cos_theta": [*_mul(p, c_), *_scale(_mul(phi, s_), -1.0)],
            "v": [(1.0, {"v": 1}), (T * kv, {"tau1": 1}), (T * kv, {"tau2": 1})],
            "thetadot": [(1.0, {"thetadot": 1}), (T * kw, {"tau1": 1}), (-T * kw, {"tau2": 1})],
        }
        return _polymap((*VFORM_STATE, *INPUTS), rows)

    def _recast_rates(self) -> dict[str, list[Term]]:
        kv, kw = self.k_v, self.k_w
        return {
            "x": [(1.0, {"xdot": 1})],
            "y": [(1.0, {"ydot": 1})],
            "theta": [(1.0, {"thetadot": 1})],
            "xdot": [(-1.0, {"ydot": 1, "thetadot": 1}), (kv, {"cos_theta": 1, "tau1": 1}),
                     (kv, {"cos_theta": 1, "tau2": 1})],
            "ydot": [(1.0, {"xdot": 1, "thetadot": 1}), (kv, {"sin_theta": 1, "tau1": 1}),
                     (kv, {"sin_theta": 1, "tau2": 1})],
            "thetadot": [(kw, {"tau1": 1}), (-kw, {"tau2": 1})],
            "sin_theta": [(1.0, {"cos_theta": 1, "thetadot": 1})],
            "cos_theta": [(-1.0, {"sin_theta": 1, "thetadot": 1})],
        }

    def _vform_rates(self) -> dict[str, list[Term]]:
        kv, kw = self.k_v, self.k_w
        return {
            "x": [(1.0, {"v": 1, "cos_theta": 1})],
            "y": [(1.0, {"v": 1, "sin_theta": 1})],
            "sin_theta": [(1.0, {"cos_theta": 1, "thetadot": 1})],
            "cos_theta": [(-1.0, {"sin_theta": 1, "thetadot": 1})],
            "v": [(kv, {"tau1": 1}), (kv, {"tau2": 1})],
            "thetadot": [(kw, {"tau1": 1}), (-kw, {"tau2": 1})],
        }

    def _euler(self, names: tuple[str, ...], rates: dict[str, list[Term]]) -> dict[str, list[Term]]:
        return {n: [(1.0, {n: 1}), *((self.dt * c, p) for c, p in rates[n])] for n in names}

    # --- constraints in the recast state ------------------------------------------------
    def constraints(self, form: str = "recast") -> PolyMap:
        """g(z, tau) >= 0 componentwise, the paper's (64)-(66) as polynomials of the recast
        (z, tau) (``form="recast"``) or of the v-form (xi, tau) (``form="vform"``):
        tau_max -+ tau_i >= 0 (four rows), and v_max^2 - x'^2 - y'^2 >= 0 (recast) or
        v_max^2 - v^2 >= 0 (v-form; equal on (17), where x'^2 + y'^2 = v^2 + nu^2 = v^2)."""
        names = _form(form)
        t, vm2 = self.tau_max, self.v_max**2
        rows: dict[str, list[Term]] = {
            "tau1_upper": [(t, {}), (-1.0, {"tau1": 1})],
            "tau1_lower": [(t, {}), (1.0, {"tau1": 1})],
            "tau2_upper": [(t, {}), (-1.0, {"tau2": 1})],
            "tau2_lower": [(t, {}), (1.0, {"tau2": 1})],
        }
        rows["speed"] = ([(vm2, {}), (-1.0, {"xdot": 2}), (-1.0, {"ydot": 2})]
                         if form == "recast" else [(vm2, {}), (-1.0, {"v": 2})])
        return _polymap((*names, *INPUTS), rows)

    def equalities(self, form: str = "recast") -> PolyMap:
        """h(z) = 0 on the manifold: z7^2 + z8^2 - 1 (62) and, for the recast, (17) written
        as physics demands, z4 z7 - z5 z8 (not the printed (63)); the v-form keeps only the
        circle (nu = 0 is built into it)."""
        names = _form(form)
        rows: dict[str, list[Term]] = {
            "circle": [(1.0, {"sin_theta": 2}), (1.0, {"cos_theta": 2}), (-1.0, {})]}
        if form == "recast":
            rows["nonholonomic"] = [(1.0, {"xdot": 1, "sin_theta": 1}),
                                    (-1.0, {"ydot": 1, "cos_theta": 1})]
        return _polymap(names, rows)


def _form(form: str) -> tuple[str, ...]:
    if form == "recast":
        return RECAST_STATE
    if form == "vform":
        return VFORM_STATE
    raise ConfigError(f"unknown state form {form!r}: 'recast' or 'vform'")


# --- exact maps between the plant, recast and v-form states --------------------------------
def plant_to_recast(q: npt.ArrayLike) -> FloatArray:
    """(x, y, theta, x', y', theta') (..., 6) -> the recast z (..., 8): appends sin, cos."""
    q = np.asarray(q, np.float64)
    return np.concatenate([q, np.sin(q[..., 2:3]), np.cos(q[..., 2:3])], axis=-1)


def recast_to_plant(z: npt.ArrayLike) -> FloatArray:
    """Recast z (..., 8) -> plant state (..., 6): drops z7, z8 (= sin z3, cos z3 on (62))."""
    return np.asarray(z, np.float64)[..., :6].copy()


def recast_to_vform(z: npt.ArrayLike) -> FloatArray:
    """Recast z (..., 8) -> v-form (x, y, s, c, v, theta') (..., 6) with v = x' c + y' s.

    Drops theta (kept modulo 2 pi by (s, c)) and nu = x' s - y' c (zero by (17)); exact on
    the manifold, where x' = v c and y' = v s."""
    z = np.asarray(z, np.float64)
    s, c = z[..., 6], z[..., 7]
    v = z[..., 3] * c + z[..., 4] * s
    return np.stack([z[..., 0], z[..., 1], s, c, v, z[..., 5]], axis=-1)


def vform_to_recast(xi: npt.ArrayLike, theta_ref: npt.ArrayLike = 0.0) -> FloatArray:
    """v-form xi (..., 6) -> recast z (..., 8): x' = v c, y' = v s, theta = atan2(s, c) on the
    branch nearest theta_ref [rad] (broadcast); (s, c) kept as given."""
    xi = np.asarray(xi, np.float64)
    s, c, v = xi[..., 2], xi[..., 3], xi[..., 4]
    th = np.arctan2(s, c)
    ref = np.asarray(theta_ref, np.float64)
    th = th + 2.0 * np.pi * np.round((ref - th) / (2.0 * np.pi))
    return np.stack([xi[..., 0], xi[..., 1], th, v * c, v * s, xi[..., 5], s, c], axis=-1)


def plant_to_vform(q: npt.ArrayLike) -> FloatArray:
    """Plant state (..., 6) -> v-form (..., 6)."""
    return recast_to_vform(plant_to_recast(q))


def vform_to_plant(xi: npt.ArrayLike, theta_ref: npt.ArrayLike = 0.0) -> FloatArray:
    """v-form (..., 6) -> plant state (..., 6), theta on the branch nearest theta_ref."""
    return recast_to_plant(vform_to_recast(xi, theta_ref))


def manifold_residuals(z: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(z7^2 + z8^2 - 1, z4 z7 - z5 z8) of recast states z (..., 8): the circle (62) and the
    nonholonomic constraint (17) [m/s]; both 0 on the manifold."""
    z = np.asarray(z, np.float64)
    return (np.square(z[..., 6]) + np.square(z[..., 7]) - 1.0,
            z[..., 3] * z[..., 6] - z[..., 4] * z[..., 7])


def nonholonomic_residual(q: npt.ArrayLike) -> FloatArray:
    """(17) on plant states q (..., 6): x' sin(theta) - y' cos(theta) [m/s]."""
    q = np.asarray(q, np.float64)
    return np.asarray(q[..., 3] * np.sin(q[..., 2]) - q[..., 4] * np.cos(q[..., 2]))


__all__ = [
    "INPUTS",
    "PLANT_STATE",
    "RECAST_STATE",
    "VFORM_STATE",
    "DynamicUnicycle",
    "PolyMap",
    "manifold_residuals",
    "nonholonomic_residual",
    "plant_to_recast",
    "plant_to_vform",
    "recast_to_plant",
    "recast_to_vform",
    "vform_to_plant",
    "vform_to_recast",
]
