"""An SOS moving chain along a guide polyline whose sets hold the robot's own states.

Why. :mod:`oatrace.controllers.sos.moving` centres set k on the trim that the Euler v-form
map sends onto set k - 1's centre. Through a turn (theta' != 0) Euler multiplies s^2 + c^2
by 1 + T^2 theta'^2 per step, so the exact trims leave the circle going backwards
(|(s, c)| 0.964 after the franze2015 corner at radius 2 m) and, past the corner, the sets
no longer contain the robot's states (which have s^2 + c^2 = 1; Psi 1.3 .. 5.6 at the
on-circle projection of the centres, ``benchmarks/results/sos-moving.md``).

The trim-rotation map. A polynomial step cannot keep the circle for every heading rate
(``oatrace.models._dynamic_unicycle``: only a FIXED rotation per step can), but each set
needs only its own: set k is designed with the map F_k = F_{phi_k}, phi_k = T theta'_c(k)
the heading step of its trim (:func:`oatrace.controllers.sos.moving.trim_rotation_polys`),

    (s, c)+ = Rot(phi) (s, c) + T (theta' - theta'_c) Rot(phi) (c, -s),
    (x, y)+ = (x, y) + T v Rot(phi / 2) (c, s),   v+, theta'+ as Euler (exact),

degree 2 like Euler (phi = 0 is Euler), bilinear terms d_v d_{s,c} and d_theta' d_{s,c}
only, so design.py's multiplier (1 + d^T R d) over (s, c) and basis apply unchanged. At
its trim F_phi turns the heading by exactly phi (Euler: by atan(T theta'), leaving the
circle), and moves the position along the chord of a circle. The trims (:func:`guide_trims`)
are then ON the circle to rounding: going back from set k - 1 to set k,
(s, c)_k = Rot(-phi_k) (s, c)_{k-1}, (x, y)_k = (x, y)_{k-1} - T v_k Rot(phi_k / 2)(c, s)_k,
so F_k(w_c(k)) = xi_c(k - 1) exactly up to rounding. The degree-3 ``vform_rotation``
(issue's idea (a)) was not used: with F of degree 3, Psi(F) has degree 6 and its top form
-s C(d)^T Q C(d) (C the cubic part of F) is negative, while (1 + d^T R d)(1 - d^T P d)
has degree 4: the top form of an SOS polynomial is non-negative, so the identity is
infeasible with this multiplier for any P, s (the argument that refuses a constant
multiplier in design.py); it would need a quartic multiplier and a cubic basis.

What is proven per set (as moving.py, F = F_k): for every w in E_k = {d^T P_k d <= 1},
F_k(w) lies in T_{k-1}, with the torque and speed limits about the trim and the range caps
along the centre's heading. F_k is a design model like Euler, not the plant's exact flow
(18): whether the robot's states follow is measured by :func:`guide_loop` on the plant
(``benchmarks/bench_sos_guide.py``), not proven.

Measured (``benchmarks/results/sos-guide.md``, radius 4 m, v0 0.25 m/s, dv 0.05): the
franze2015 scenario-1 guide, 220 sets over 26.8 m (8.2 sets/m), scenario 2, 209 sets over
25.4 m, every set certified and re-certified by the recording checker; the closed loop on
the plant from the start at rest reaches T_0 on both (184 / 173 steps), and so do 8 of 8
perturbed starts per guide; with Euler the same chains certify but the start lies in no
set. A "midpoint" variant of the map (heading step T theta' + T^2 alpha / 2, mean speed)
made the trims plant-exact but became infeasible after the corner, and was dropped.

Geometry (:func:`guide_profile`). Waypoints start .. goal; every corner (turn a) becomes n
sets of phi = a / n at the cruise speed v0, n = ceil(|a| / (T v0 / turn_radius)); the
chords of length T v0 form a regular polygon inscribed in the circle of radius
R_eff = T v0 / (2 sin(|phi| / 2)) (>= turn_radius) tangent to both legs, cut
R_eff tan(|a| / 2) from the corner. Each straight part has the ramp (dv per set, below v0)
at the goal and at the start and n_c sets at one speed v_leg <= v0 filling it exactly, so
the chain ends ON the start (at rest, heading along leg 1) and every centre lies on the
guide's straights and arcs (to rounding, rotation map).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from oatrace.controllers.sos.design import (
    IC,
    IS,
    IW,
    IX,
    IY,
    N_STATE,
    ChainOptions,
    SosSet,
    rest_centre,
)
from oatrace.controllers.sos.moving import (
    STEP_MAPS,
    MovingSet,
    Trim,
    design_trim_step,
    rotation_angle,
    trim_input,
    trims,
)
from oatrace.controllers.sos.online import (
    LoopRecord,
    Model,
    OnlineWeights,
    OutsideFamily,
    SosOnline,
    set_trim_input,
)
from oatrace.core import DesignError, FloatArray
from oatrace.models import DynamicUnicycle, plant_to_vform


@dataclass(frozen=True)
class GuideProfile:
    """The trims' speeds v_k (n + 1,) [m/s] and yaw rates theta'_k (n + 1,) [rad/s], k = 0 at
    the goal, and per corner (in path order) its turn [rad], sets and radius R_eff [m]."""

    speeds: FloatArray
    yaw_rates: FloatArray
    turns: tuple[tuple[float, int, float], ...]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def guide_profile(model: DynamicUnicycle, waypoints: npt.ArrayLike, v0: float, dv: float,
                  turn_radius: float) -> GuideProfile:
    """Speeds and yaw rates of the guide's trims, goal first (module docstring). Raises
    DesignError (one line) on bad input or a straight too short for its ramps and arcs."""
    W = np.asarray(waypoints, dtype=np.float64)
    if W.ndim != 2 or W.shape[1] != 2 or W.shape[0] < 2 or not np.all(np.isfinite(W)):
        raise DesignError(f"waypoints must be (m >= 2, 2) finite [m], got shape {W.shape}")
    if not (v0 > 0 and dv > 0 and turn_radius > 0):
        raise DesignError(f"v0, dv and turn_radius must be > 0, got {v0}, {dv}, {turn_radius}")
    T = model.dt
    seg = np.diff(W, axis=0)
    length = np.linalg.norm(seg, axis=1)
    if np.any(length <= 0):
        raise DesignError("two consecutive waypoints coincide")
    heads = np.arctan2(seg[:, 1], seg[:, 0])
    corners = []  # (turn, n sets, phi, R_eff, cut) for waypoints 1 .. m-2
    for i in range(1, W.shape[0] - 1):
        a = _wrap(float(heads[i] - heads[i - 1]))
        if abs(a) < 1e-12:
            corners.append((0.0, 0, 0.0, math.inf, 0.0))
            continue
        n = max(1, math.ceil(abs(a) / (T * v0 / turn_radius) - 1e-9))
        phi = a / n
        r_eff = T * v0 / (2.0 * math.sin(abs(phi) / 2.0))
        corners.append((a, n, phi, r_eff, r_eff * math.tan(abs(a) / 2.0)))
    ramp = [j * dv for j in range(1, math.ceil(v0 / dv - 1e-9))]
    n_legs = len(length)
    pieces: list[tuple[list[float], list[float]]] = []  # per leg, path order
    for j in range(n_legs):
        straight = float(length[j])
        straight -= corners[j - 1][4] if j > 0 else 0.0
        straight -= corners[j][4] if j < n_legs - 1 else 0.0
        ramps = (j == 0) + (j == n_legs - 1)
        cruise = straight - ramps * T * sum(ramp)
        if cruise <= 1e-9:
            raise DesignError(f"leg {j + 1}: {straight:.3g} m of straight left after the arcs "
                              f"is too short for its speed ramps ({ramps} x "
                              f"{T * sum(ramp):.3g} m)")
        n_c = max(1, math.ceil(cruise / (T * v0) - 1e-9))
        v_leg = cruise / (T * n_c)
        v = ([*ramp] if j == 0 else []) + [v_leg] * n_c + (ramp[::-1] if j == n_legs - 1
                                                            else [])
        pieces.append((v, [0.0] * len(v)))
        if j < n_legs - 1 and corners[j][1]:
            _, n, phi, _, _ = corners[j]
            pieces.append(([v0] * n, [phi / T] * n))
    # steps in path order (start -> goal); set k >= 1 covers the k-th step back from the
    # goal, and the last set is the start's rest state, on the last moving centre
    steps_v = [x for p in pieces for x in p[0]]
    steps_w = [x for p in pieces for x in p[1]]
    speeds = np.array([0.0, *steps_v[::-1], 0.0])
    yaw = np.array([0.0, *steps_w[::-1], 0.0])
    turns = tuple((c[0], c[1], c[3]) for c in corners if c[1])
    return GuideProfile(speeds, yaw, turns)


def guide_trims(model: DynamicUnicycle, waypoints: npt.ArrayLike, v0: float, dv: float,
                turn_radius: float, step_map: str = "trim_rotation") -> list[Trim]:
    """The trims w_c(0..n) of the guide waypoints (m, 2) start .. goal [m], goal's rest
    centre first (as :func:`oatrace.controllers.sos.moving.trims`): cruise v0 [m/s], ramps of
    dv [m/s per set] to rest at the goal and at the start (the last centre at the start,
    heading along leg 1, at rest), corners as arcs of radius >= turn_radius [m]
    (:func:`guide_profile`). step_map "trim_rotation": F_k(w_c(k)) = xi_c(k - 1) with set
    k's own rotation map, all centres on s^2 + c^2 = 1; "euler": moving.trims' exact Euler
    trims (off the circle in turns, the path drifts from the guide). Raises DesignError (one
    line) on bad input or a trim beyond the limits."""
    if step_map not in STEP_MAPS:
        raise DesignError(f"unknown step map {step_map!r}: one of {', '.join(STEP_MAPS)}")
    W = np.asarray(waypoints, dtype=np.float64)
    prof = guide_profile(model, W, v0, dv, turn_radius)
    goal_head = math.atan2(W[-1, 1] - W[-2, 1], W[-1, 0] - W[-2, 0])
    goal = (float(W[-1, 0]), float(W[-1, 1]))
    if step_map == "euler":
        return trims(model, prof.speeds, prof.yaw_rates, goal=goal, heading=goal_head)
    v, w = prof.speeds, prof.yaw_rates
    T = model.dt
    out = [Trim(rest_centre(goal[0], goal[1], goal_head), np.zeros(2))]
    for k in range(1, v.size):
        p = out[-1].centre
        tau = trim_input(model, p, float(v[k]), float(w[k]), k)
        cph, sph, ch, sh = rotation_angle(model, float(w[k]))
        s = p[IS] * cph - p[IC] * sph  # Rot(-phi) of (s, c)_{k-1}
        c = p[IC] * cph + p[IS] * sph
        x = p[IX] - T * v[k] * (c * ch - s * sh)
        y = p[IY] - T * v[k] * (s * ch + c * sh)
        out.append(Trim(np.array([x, y, s, c, v[k], w[k]]), tau))
    return out


TERMINAL_RADII = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
"""The T_0 radii of the moving and guide chains, (along, across, s, c, v, theta') [m, m, -, -,
m/s, rad/s] (the c radius 0.1: with 0.03 a chain collapsed at set ~145,
``benchmarks/results/sos-moving.md``)."""


def turned_terminal(radii: Sequence[float], centre: FloatArray) -> SosSet:
    """T_0: the ellipsoid with radii (6,) in (along, across, s-turn, c-turn, v, theta') about
    the rest ``centre`` (6,), turned rigidly to its heading ((x, y) and (c, s) rotated)."""
    r = np.asarray(radii, dtype=np.float64)
    if r.shape != (N_STATE,) or not np.all(r > 0):
        raise DesignError(f"terminal radii must be 6 positive numbers, got {list(radii)!r}")
    h = math.atan2(float(centre[IS]), float(centre[IC]))
    c, s = math.cos(h), math.sin(h)
    M = np.eye(N_STATE)
    M[0:2, 0:2] = [[c, -s], [s, c]]
    M[2:4, 2:4] = [[c, s], [-s, c]]
    Q = M @ np.diag(1.0 / r**2) @ M.T
    # exactly symmetric (the exact re-check of psi_1 - Q_0 refuses a rounding asymmetry)
    return SosSet(k=0, centre=np.asarray(centre, np.float64), Q=0.5 * (Q + Q.T))


def guide_chain(model: DynamicUnicycle, terminal: SosSet, waypoints: npt.ArrayLike, v0: float,
                dv: float, turn_radius: float, options: ChainOptions | None = None,
                progress: Callable[[int, int], None] | None = None,
                step_map: str = "trim_rotation") -> list[SosSet]:
    """[T_0, E_1/T_1, ..., E_n/T_n] on :func:`guide_trims` (``terminal`` centred on the
    goal's rest trim, e.g. :func:`turned_terminal`); set k designed with ``step_map``.
    progress(k, n) after each set. Raises DesignError (one line) on the first infeasible
    set."""
    path = guide_trims(model, waypoints, v0, dv, turn_radius, step_map)
    if not np.allclose(path[0].centre, terminal.centre, rtol=0, atol=1e-12):
        raise DesignError("the terminal set must be centred on the goal's rest trim")
    opts = ChainOptions() if options is None else options
    chain: list[SosSet] = [terminal]
    n = len(path) - 1
    for k, trim in enumerate(path[1:], start=1):
        chain.append(design_trim_step(model, chain[-1], trim, opts, k, step_map))
        if progress is not None:
            progress(k, n)
    return chain


def step_map_eval(model: DynamicUnicycle, S: SosSet, xi: FloatArray, tau: FloatArray
                  ) -> FloatArray:
    """Set S's design map F (its ``step_map``; Euler for a rest set) at (xi (6,), tau (2,))."""
    T, kv, kw = model.dt, model.k_v, model.k_w
    x, y, s, c, v, th = (float(a) for a in xi)
    t1, t2 = float(tau[0]), float(tau[1])
    name = getattr(S, "step_map", "euler")
    thc = float(S.centre[IW]) if name == "trim_rotation" else 0.0
    cph, sph, ch, sh = rotation_angle(model, thc)
    dth = th - thc
    return np.array([x + T * v * (c * ch - s * sh), y + T * v * (s * ch + c * sh),
                     s * cph + c * sph + T * dth * (c * cph - s * sph),
                     c * cph - s * sph - T * dth * (s * cph + c * sph),
                     v + T * kv * (t1 + t2), th + T * kw * (t1 - t2)])


def on_circle_levels(chain: Sequence[SosSet]) -> FloatArray:
    """(n + 1,) Psi_k at the on-circle projection of each centre: e^T Q_k e with
    e = ((s, c) / |(s, c)| - (s, c)) in (s, c), 0 elsewhere (> 1: T_k holds no robot state
    at its centre's position, speed and heading)."""
    out = []
    for S in chain:
        e = np.zeros(N_STATE)
        sc = S.centre[IS:IC + 1]
        e[IS:IC + 1] = sc / math.hypot(float(sc[0]), float(sc[1])) - sc
        out.append(float(e @ S.Q @ e))
    return np.array(out)


def guide_loop(chain: Sequence[SosSet], model: DynamicUnicycle, start: npt.ArrayLike,
               max_steps: int | None = None, controller: str = "online",
               weights: OnlineWeights | None = None) -> LoopRecord:
    """The closed loop ON THE PLANT (the exact flow of (18), ``DynamicUnicycle.step``) from
    the plant state ``start`` (6,) (x, y, theta, x', y', theta'): Step 10's
    k(t) = min {k : xi in T_k} (``SosOnline.locate``), then the torque of set k about its
    trim: controller "online": the exact optimum tau of (55)-(57) about (xi_c(k), tau_c(k))
    (``SosOnline.step``, ``weights``; (57) on the applied torque tau); "slice": the slice
    centre tau = tau_c(k) + K_k (xi - xi_c(k)) (the minimiser of d^T P_k d). Both put
    (xi, tau) in E_k, so the design map lands in T_{k-1}. ``predicted``: the level of
    F_k(xi, tau) in T_{k-1} (each set's own step map, ``step_map_eval``); ``landed``: of the
    plant's successor. Stops at T_0 ("terminal"), outside every set ("outside") or after
    max_steps (default 2 n + 20)."""
    if controller not in ("online", "slice"):
        raise DesignError(f"unknown controller {controller!r}: 'online' or 'slice'")
    online = SosOnline(chain, model, weights)
    q = np.asarray(start, dtype=np.float64)
    xi = plant_to_vform(q)
    n = len(chain) - 1
    limit = 2 * n + 20 if max_steps is None else max_steps
    ks: list[int] = []
    xs, qs, taus, pred, landed = [xi], [q], [], [], []
    stopped = "max_steps"
    for _ in range(limit):
        try:
            k, _level = online.locate(xi)
        except OutsideFamily:
            stopped = "outside"
            break
        ks.append(k)
        if k == 0:
            stopped = "terminal"
            break
        S = chain[k]
        if controller == "online":
            tau = online.step(xi).tau
        else:
            assert S.K is not None
            tau = np.clip(set_trim_input(S) + S.K @ (xi - S.centre), -model.tau_max,
                          model.tau_max)
        nxt_model = step_map_eval(model, S, xi, tau)
        q = model.step(q, tau, np.zeros(2))
        nxt = plant_to_vform(q)
        prev = chain[k - 1]
        em, ep = nxt_model - prev.centre, nxt - prev.centre
        pred.append(float(em @ prev.Q @ em))
        landed.append(float(ep @ prev.Q @ ep))
        taus.append(tau)
        xs.append(nxt)
        qs.append(q)
        xi = nxt
    m = len(taus)
    return LoopRecord(model=Model.PLANT, ks=np.array(ks, dtype=np.int64),
                      xi=np.array(xs).reshape(-1, N_STATE), tau=np.array(taus).reshape(m, 2),
                      predicted=np.array(pred), landed=np.array(landed), stopped=stopped,
                      plant=np.array(qs).reshape(-1, 6))


def centre_offsets(chain: Sequence[SosSet] | Sequence[Trim]) -> FloatArray:
    """(n + 1, 2) centre positions [m] of a chain or trim list (for plots and clearances)."""
    return np.array([[float(t.centre[IX]), float(t.centre[IY])] for t in chain])


__all__ = [
    "GuideProfile",
    "MovingSet",
    "centre_offsets",
    "guide_chain",
    "guide_loop",
    "guide_profile",
    "guide_trims",
    "on_circle_levels",
    "TERMINAL_RADII",
    "step_map_eval",
    "turned_terminal",
]
