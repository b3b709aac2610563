"""Offline design of the set-theoretic MPC, LTI version (Franzè & Lucia 2015, seed 000 §4).

Sets are ellipsoids T = E(c, P) = {z : (z - c)^T P^{-1} (z - c) <= 1}. Each set is designed in
shifted coordinates x = z - c, v = u - u_eq around an equilibrium (A c + B u_eq = c).

* T_0: robust positively invariant (RPI) set of u = u_eq + K_0 (z - c) at the goal; with
  ``cfg.terminal_radius`` the largest one whose positions lie within that distance [m] of
  the goal (the ultimate bound it certifies).
* T_k, k >= 1: one-step controllable sets (W-form, SPEC 4.1 numerical notes): a W over (x, v)
  such that every (x, v) in E(0, W) and every ||w|| <= w_bound give a successor in T_{k-1};
  P_k = W_xx, the selector u = u_eq + W_ux W_xx^{-1} x. With ``cfg.nested`` (the default)
  every T_k contains T_{k-1} (W_xx >= Q_prev, T_k subset of T_{k+1} as in the paper's
  sequences): where no nested T_k exists the segment ends at T_{k-1} (``ended_early``) and a
  new equilibrium is chosen inside it; nesting is never dropped.
* OCSP with saturation (§4.2): when log det P_k stops growing, a new equilibrium c' is chosen
  in shrink * T_{N_m} and a new RPI pair there, contained in T_{N_m}, restarts the recursion.

Reconstruction (documented): the paper picks c' = argmin ||c' - z(0)|| (5b); with an obstacle
between goal and start that drives c' into the obstacle face, so c' is the point of a guide
path (shortest obstacle-free polyline start -> goal over a visibility graph of the inflated
obstacle vertices, or through the narrow corridors of the exactly inflated obstacles when that
graph does not connect, `oatrace.sets.guide`) furthest along from the goal that lies in
shrink * T_{N_m} (velocity 0).

This module is the recursion; the set conditions (numeric re-checks in `oatrace.sets.conditions`,
cvxpy constraints in `oatrace.sets.lmi`, assembled into problems in ``cvx``) and the guide path
(`oatrace.sets.guide`) are shared with other controllers.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from oatrace.controllers.settheoretic.config import SetTheoreticConfig
from oatrace.core import ConfigError, DesignError, FloatArray
from oatrace.models import LinearModel
from oatrace.sets import Ellipsoid, Polytope
from oatrace.sets.conditions import (
    best_containment_tau,
    displacement_lmi,
    lambda_min,
    one_step_lmi,
    rpi_lmi,
)
from oatrace.sets.geometry import distance_to_polygon, polygon_2d
from oatrace.sets.guide import (
    WALL,
    advance_on_path,
    furthest_on_path,
    guide_path,
    nearest_obstacle,
    path_length,
)

if TYPE_CHECKING:
    from oatrace.controllers.settheoretic.cvx import OneStepProblem

Progress = Callable[[int, int, str], None]

RHO_LEVELS = (1.0, 0.8, 0.6, 0.4, 0.2)
"""A new equilibrium is sought in rho * shrink * T_{N_m} for these rho, deepest last: when its
RPI set, or the first one-step set around it, cannot be designed, the next level is tried."""

RPI_ROOM = 1e-3
"""Relative room an RPI set leaves below the input bounds, its half-spaces and the displacement
bound (37), so that the first one-step set around it can contain it (nesting) with the LMI
margin."""

ACCEPT_LMI = 0.0
"""A solved set is accepted only when each of its LMI certificates re-checks with lambda_min
>= ACCEPT_LMI, a whole design_tol inside what the checker accepts (>= -design_tol): an
inaccurate solve that lands in between would hold on this machine and fail on another's
rounding (generated switching scene 77: a one-step W at lambda_min -1.02e-7 against 1e-7).
Such a solve is treated like a failed one (next multiplier, then the next solver)."""

NEST_ACCEPT = 0.1
"""Nesting T_{k-1} in T_k is imposed with no margin (W_xx >= Q_prev, a constraint that is
active and met by the solver to ~1e-9), so it cannot be accepted at lambda_min >= 0 like the
LMIs; it is accepted when lambda_min(W_xx - Q_prev) / max(1, max |W_xx|) (the checker's
measure) >= -NEST_ACCEPT * design_tol, nine tenths of the checker's tolerance kept for
another machine's solve (franze2015-lti had a set at -9.89e-8 against 1e-7)."""

LOW_MARGIN = 0.1
"""Fraction of the LMI margin imposed on the first one-step set around an RPI set when the
full margin admits no nested one (see grow_segment)."""


def step_length(model: LinearModel) -> float:
    """Bound L [m] on the distance the position moves in one step between two samples that
    both satisfy the state constraints (state_H z <= state_g at z and at z+), with inputs in
    their box and ||w|| <= w_bound: per position axis j an LP max |e_j^T ((A - I) z + B u)|
    (the nominal successor's constraint loosened by the disturbance), then the 2-norm of the
    per-axis bounds plus w_bound ||B_p G_w||. Double integrator: p+ - p = T (v + v+)/2, so
    L ~ sqrt(2) T v_max."""
    from scipy.optimize import linprog

    A, B, H, g = model.A, model.B, np.atleast_2d(model.state_H), np.asarray(model.state_g)
    n, m = model.n, B.shape[1]
    pi = list(model.position_index)
    Gw = model.G_w * model.w_bound
    loose = g + np.linalg.norm(H @ Gw, axis=1)
    A_ub = np.vstack([np.hstack([H, np.zeros((len(g), m))]), np.hstack([H @ A, H @ B])])
    b_ub = np.concatenate([g, loose])
    bounds = [(None, None)] * n + list(zip(model.u_lower, model.u_upper, strict=True))
    M = np.hstack([A - np.eye(n), B])
    per_axis = []
    for j in pi:
        best = 0.0
        for sign in (1.0, -1.0):
            res = linprog(-sign * M[j], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if res.status != 0:
                raise DesignError(
                    "the state constraints do not bound the distance moved in one step, so no "
                    "clearance between samples can be certified (add a speed bound)"
                )
            best = max(best, -float(res.fun))
        per_axis.append(best)
    return float(np.linalg.norm(per_axis) + np.linalg.norm(Gw[pi], 2))


def clearance_radius(model: LinearModel, robot_radius: float) -> float:
    """Distance [m] every set keeps from the obstacles: r_c = sqrt(r^2 + (L/2)^2), L =
    :func:`step_length`. Two samples at distance >= r_c from a set S joined by a segment of
    length <= L keep the whole segment at distance >= r from S (were a point of it closer
    than r to q in S, the foot of the perpendicular from q would lie on the segment and both
    ends would be > sqrt(r_c^2 - r^2) = L/2 away from it, a segment longer than L): the path
    between samples that ``obstacle_clearance`` certifies stays clear, not only the samples."""
    return float(np.hypot(robot_radius, step_length(model) / 2.0))


ROOMY = 0.5
"""Room [m] beyond the robot radius from which a refused set is blamed on the input, speed and
disturbance bounds instead of the obstacles' clearance."""


@dataclass(frozen=True)
class SetCertificate:
    """A claim about a designed set, re-checkable from ``data`` alone.

    kind "rpi": data Q, K, lam, A, B, G; LMI [[lam Q, 0, (AQ+BKQ)^T], [0, (1-lam) I, G^T],
    [AQ+BKQ, G, Q]] >= 0. kind "one_step": data W, lam, M, G, Q_prev, center_prev, u_eq;
    LMI [[lam W, 0, W M^T], [0, (1-lam) I, G^T], [M W, G, Q_prev]] >= 0 and A c + B u_eq = c.
    kind "containment": data c_inner, Q_inner, c_outer, Q_outer, tau; E(c_inner, Q_inner) is
    inside E(c_outer, Q_outer) iff [[Q_o, c_i - c_o, L_i], [., 1 - tau, 0], [., 0, tau I]] >= 0,
    L_i = chol(Q_inner). Each claim holds if lambda_min >= -tolerance.
    """

    kind: str
    data: dict[str, FloatArray]
    tolerance: float


@dataclass(frozen=True)
class DesignedSet:
    """One ellipsoid T^family_index = E(center, P) with its certificates.

    W: (n+m, n+m) extended ellipsoid over (z - c, u - u_eq); for a local-gain (IR) set
    W = [[Q, Q K^T], [K Q, K Q K^T]]. halfspaces: (q, n+1) rows [h, b] meaning h^T z <= b,
    imposed on this set (speed box, environment shrunk by the robot radius, convexified
    obstacles), labelled by halfspace_labels.
    """

    family: str
    index: int
    scenario: int
    center: FloatArray
    P: FloatArray
    u_eq: FloatArray
    local_gain: bool
    K: FloatArray | None
    W: FloatArray
    certificates: tuple[SetCertificate, ...]
    halfspaces: FloatArray
    halfspace_labels: tuple[str, ...]


class SetsExhausted(DesignError):
    """max_sets was reached before a set covered the start (or the loop closed)."""


class Stalled(DesignError):
    """A segment's sets reached no further along the guide path."""


SATURATION_FALLBACK = (3.0, 10.0)
"""Factors on ``saturation_tol`` of the designs tried, in order, when the configured one uses
up ``max_sets`` before a set covers the start, or stalls (segments end earlier: fewer one-step
sets per segment, other equilibria; generated scene settheoretic-lti 9: 600 sets used up at
1e-2, 402 sets at 3e-2)."""

SHRINK_FALLBACK = (0.8, 0.6)
"""Factors on ``shrink`` of the designs tried last, in order, when a stall is left by every
`SATURATION_FALLBACK` design: each new equilibrium deeper inside the saturated set, where the
scaled copy of it that holds the new RPI set is larger. Where the guide path turns a corner of
an obstacle, the point furthest along it inside shrink * T_{N_m} lies on the set's narrow side
(its width there bounded by the face it kept from the obstacle), and the RPI set fitted there
is too short along the path's next stretch for the one-step sets around it to grow (generated
scene settheoretic-switching 91, obstacle1_1: RPI set 0.06 m along the path at shrink 0.9,
two segments of one one-step set each, then stalled)."""


@dataclass(frozen=True)
class Design:
    """A designed family: sets ordered by index, IR indices, the guide path (N, 2), start -> goal.

    n_unnested: sets not nested in their predecessor (only without ``cfg.nested``).
    timings: wall-clock seconds, keys "total_s", "solve_s", "verify_s", "guide_s".
    """

    sets: tuple[DesignedSet, ...]
    family: str
    ir: tuple[int, ...]
    guide_path: FloatArray
    n_segments: int
    n_unnested: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    unnested: tuple[int, ...] = ()
    """Indices k of the one-step sets WITHOUT T_{k-1} in T_k (only without ``cfg.nested``:
    with it, a segment ends where no nested T_k exists, recorded in ``ended_early``)."""
    ended_early: tuple[int, ...] = ()
    """Indices of the last sets of segments ended before log det saturation because no next
    one-step set (nested, with cfg.nested) could be designed (the next equilibrium lies
    inside them)."""
    backed_off: tuple[int, ...] = ()
    """Indices of new equilibria placed again deeper inside the saturated set because the
    first one-step set around the shallower one could not be designed (`RHO_LEVELS`)."""
    low_margin: tuple[int, ...] = ()
    """Indices of first one-step sets of segments designed with LOW_MARGIN * the LMI margin
    (recorded in their certificates' ``lmi_margin``)."""
    pulled: tuple[int, ...] = ()
    """Indices of first one-step sets of a family pulled toward its T_0 (:func:`pull_to_rpi`)
    because no solve passed the acceptance (recorded ``lmi_margin`` 0)."""
    notes: tuple[str, ...] = ()
    """What a caller's fallback changed to obtain this design (recorded with the design)."""


@dataclass(frozen=True)
class Scene:
    """Where one family is designed: start, goal, obstacles and environment of one scenario."""

    goal: FloatArray
    """(n,) state of T_0's center; must be an equilibrium of the model."""
    start: FloatArray
    """(n,) state the family must cover (not used for a loop family)."""
    obstacles: Sequence[Polytope]
    """Obstacles in the plane of the model's position_index [m]."""
    env_lo: FloatArray
    """(2,) lower corner of the environment box [m]."""
    env_hi: FloatArray
    """(2,) upper corner of the environment box [m]."""
    robot_radius: float
    """Robot radius [m]: sets keep this distance from the obstacles and the box walls."""
    obstacle_names: Sequence[str] | None = None
    """Names of the obstacles in the half-space labels; "0", "1", ... if None."""
    scenario: int = 0
    """Scenario index recorded with every set."""

    def __post_init__(self) -> None:
        if self.obstacle_names is not None and len(self.obstacle_names) != len(self.obstacles):
            raise ConfigError(
                f"{len(self.obstacle_names)} obstacle names for {len(self.obstacles)} obstacles"
            )
        if not self.robot_radius >= 0:
            raise ConfigError(f"robot_radius must be >= 0 (got {self.robot_radius})")


@dataclass(frozen=True)
class DesignOptions:
    """How a family is designed; the defaults give the single-scenario design.

    The non-default values are used by the switching families (`families`).
    """

    family: str = "scenario0"
    """Name recorded with every set."""
    guide_margin: float = 1.0
    """Extra clearance [m] of the guide path's vertices beyond the robot radius."""
    path: FloatArray | None = None
    """The guide polyline (N, 2) start -> goal instead of the visibility-graph one."""
    eps: float | None = None
    """Impose the displacement bound (37) ||B (z+ - z)|| <= eps [m], z+ = A z + B u, on every
    set (``E W E^T <= eps^2 I``, E = B_p [A - I, B])."""
    terminal_outer: DesignedSet | None = None
    """T_0 is designed inside this set (an element of another family) and carries a
    containment certificate."""
    loop: bool = False
    """The path is a closed loop from the goal around an obstacle back to it: new equilibria
    advance contiguously along it and the family is complete when a saturated set reaches the
    loop's end (the obstacle families of section 4.3.1)."""


def design(
    model: LinearModel,
    scene: Scene,
    cfg: SetTheoreticConfig,
    options: DesignOptions | None = None,
    *,
    progress: Progress | None = None,
) -> Design:
    """Offline OCSP design (seed 000 §4.2) of one family T_0, T_1, ... (see the module), with
    its fallback: when the design uses up max_sets (`SetsExhausted`) or a segment stalls
    (`Stalled`), it is designed again with saturation_tol x each `SATURATION_FALLBACK` factor
    (the first that covers the start is returned, its ``notes`` say so); a stall that none of
    them removes is designed again, last, with shrink x each `SHRINK_FALLBACK` factor. Other
    refusals pass unchanged; when every fallback fails too, the first refusal is raised with
    what was tried appended (one line)."""
    try:
        return _design_once(model, scene, cfg, options, progress=progress)
    except (SetsExhausted, Stalled) as first:
        tried = []
        for f in SATURATION_FALLBACK:
            tol = cfg.saturation_tol * f
            try:
                d = _design_once(model, scene, dataclasses.replace(cfg, saturation_tol=tol),
                                 options, progress=progress)  # fmt: skip
            except DesignError as e:
                tried.append(f"{tol:g} ({_failure_kind(e, cfg.max_sets)})")
                continue
            why = _failure_kind(first, cfg.max_sets)
            note = (f"saturation_tol {cfg.saturation_tol:g} {why}; designed with saturation_tol "
                    f"{tol:g} (fallback)")
            return dataclasses.replace(d, notes=(*d.notes, note))
        refusal = f"{first}; the fallback designs with saturation_tol {', '.join(tried)}"
        if isinstance(first, Stalled):
            deeper = []
            for f in SHRINK_FALLBACK:
                shrink = cfg.shrink * f
                try:
                    d = _design_once(model, scene, dataclasses.replace(cfg, shrink=shrink),
                                     options, progress=progress)  # fmt: skip
                except DesignError as e:
                    deeper.append(f"{shrink:g} ({_failure_kind(e, cfg.max_sets)})")
                    continue
                note = (f"saturation_tol {cfg.saturation_tol:g} stalled, and so did saturation_tol "
                        f"{', '.join(tried)}; designed with shrink {shrink:g} (fallback)")
                return dataclasses.replace(d, notes=(*d.notes, note))
            refusal += f" and with shrink {', '.join(deeper)}"
        raise type(first)(f"{refusal} failed too") from None


def _failure_kind(e: DesignError, max_sets: int) -> str:
    if isinstance(e, SetsExhausted):
        return f"used up max_sets = {max_sets}"
    return "stalled" if isinstance(e, Stalled) else "refused a set"


def _design_once(
    model: LinearModel,
    scene: Scene,
    cfg: SetTheoreticConfig,
    options: DesignOptions | None = None,
    *,
    progress: Progress | None = None,
) -> Design:
    """Offline OCSP design (seed 000 §4.2) of one family T_0, T_1, ... (see the module).

    T_0 is an RPI set at the goal; one-step sets grow from it until log det P saturates; then
    a new equilibrium on the guide path inside shrink * T_{N_m} gets an RPI set contained in
    T_{N_m} and the recursion restarts, until a set covers the start (or the loop closes).
    Raises DesignError if no corridor joins start and goal, a set cannot be designed with any
    solver (one line in the scene's terms: the set, where, its clearance; never the solver's
    message), a certificate does not re-check, max_sets is reached without covering start, or
    a segment makes no progress.
    """
    t_start = time.perf_counter()
    options = options if options is not None else DesignOptions()
    d = _Designer(model, scene, cfg, options, progress)
    sets = [d.terminal_set()]
    ir = [0]
    d.report(sets, "terminal RPI set T_0")
    arc = 0.0
    covered = (not options.loop) and d.covers_start(sets[0])
    seg_arc, seg_grown = 0.0, 0
    backoff = 0  # how many shrink levels the current equilibrium was moved deeper inside
    while not covered:
        try:
            covered, grown = d.grow_segment(sets, len(ir))
        except DesignError:
            # the first one-step set around a new equilibrium failed: place that equilibrium
            # deeper inside the saturated set (next shrink level) and grow again
            if len(ir) < 2 or sets[-1].index != ir[-1] or len(sets) >= cfg.max_sets or \
                    backoff + 1 >= len(RHO_LEVELS):
                raise
            backoff += 1
            sets.pop()
            ir.pop()
            d.backed_off.append(len(sets))
            arc, grown = seg_arc, seg_grown
        else:
            if covered:
                break
            backoff, seg_arc, seg_grown = 0, arc, grown
        new = d.next_equilibrium(sets, seg_arc, seg_grown, len(ir), first_level=backoff)
        if new is None:  # the ring closed
            break
        s, arc = new
        sets.append(s)
        ir.append(s.index)
        d.report(sets, f"new equilibrium {np.round(s.center[d.pi], 3).tolist()} (T_{s.index})")
    timings = {"total_s": time.perf_counter() - t_start, "solve_s": d.t_solve,
               "verify_s": d.t_verify, "guide_s": d.t_guide}  # fmt: skip
    return Design(
        sets=tuple(sets),
        family=options.family,
        ir=tuple(ir),
        guide_path=d.path,
        n_segments=len(ir),
        n_unnested=len(d.unnested),
        timings=timings,
        unnested=tuple(d.unnested),
        ended_early=tuple(d.early),
        backed_off=tuple(d.backed_off),
        low_margin=tuple(d.low_margin),
        pulled=tuple(d.pulled),
    )


class _Designer:
    """The steps of :func:`design` and the state they share (matrices, solver problems, timers)."""

    def __init__(
        self,
        model: LinearModel,
        scene: Scene,
        cfg: SetTheoreticConfig,
        options: DesignOptions,
        progress: Progress | None,
    ) -> None:
        n = model.n
        self.model, self.cfg, self.opts, self.progress = model, cfg, options, progress
        self.goal = np.asarray(scene.goal, float)
        self.start = np.asarray(scene.start, float)
        if self.goal.shape != (n,) or self.start.shape != (n,):
            raise ConfigError(f"goal and start must be states of shape ({n},)")
        self.obstacles = list(scene.obstacles)
        self.names = (
            list(scene.obstacle_names)
            if scene.obstacle_names is not None
            else [str(i) for i in range(len(self.obstacles))]
        )
        self.env_lo = np.asarray(scene.env_lo, float)
        self.env_hi = np.asarray(scene.env_hi, float)
        self.scenario = scene.scenario
        self.robot_radius = scene.robot_radius
        self.radius = clearance_radius(model, scene.robot_radius)
        """Distance [m] kept from the obstacles: the robot radius plus the room for the motion
        between two samples (:func:`clearance_radius`); the walls keep robot_radius."""
        self.n, self.pi = n, list(model.position_index)
        self.A, self.B = model.A, model.B
        self.G = model.w_bound * model.G_w
        self.M = np.hstack([self.A, self.B])
        self.tol = cfg.design_tol
        self.margin = 100.0 * self.tol  # LMIs are imposed >= margin * I so re-checks have slack
        from oatrace.controllers.settheoretic import cvx

        self.cvx = cvx
        self.solvers = cvx.design_solvers()  # CLARABEL first; the others only once it failed
        # Recorded with every certificate: the LMI margin and the row back-off it was solved with.
        self.margins = {"lmi_margin": np.array([self.margin]), "backoff": np.array([cvx.BACKOFF])}
        self.t_solve = self.t_verify = 0.0
        tg = time.perf_counter()
        path = options.path
        if path is None:
            path = guide_path(
                self.start[self.pi], self.goal[self.pi], self.obstacles, self.env_lo,
                self.env_hi, self.radius, options.guide_margin, names=self.names,
            )  # fmt: skip
        self.path = np.asarray(path, float)
        self.path_from_goal = self.path[::-1]
        self.path_len = path_length(self.path)
        self.t_guide = time.perf_counter() - tg
        self.disp: tuple[FloatArray, float] | None = None
        if options.eps is not None:
            Bp = np.zeros((len(self.pi), n))
            Bp[np.arange(len(self.pi)), self.pi] = 1.0
            self.disp = (Bp @ np.hstack([self.A - np.eye(n), self.B]), float(options.eps))
        self._problems: dict[tuple[bytes, bool, float], OneStepProblem] = {}
        self.n_hs = 0
        self.unnested: list[int] = []
        self.early: list[int] = []
        self.backed_off: list[int] = []
        self.low_margin: list[int] = []
        """First one-step sets of segments designed with the LMI margin LOW_MARGIN * margin."""
        """Indices of new equilibria placed again deeper inside (their first one-step set
        failed at the shallower level)."""
        self.pulled: list[int] = []
        """First one-step sets of a family pulled toward its T_0 (:func:`pull_to_rpi`)."""
        """Last sets of the segments ended before saturation (a one-step set failed)."""
        self.lam_grid = [cfg.lam] + [v for v in (0.95, 0.9, 0.8, 0.7, 0.5) if v < cfg.lam]

    # ------------------------------------------------------------------ small helpers
    def report(self, sets: Sequence[DesignedSet], text: str) -> None:
        if self.progress is not None:
            self.progress(len(sets), self.cfg.max_sets, text)

    def place(self, index: int, c: FloatArray) -> str:
        """Where set ``index`` is centred, in the user's terms: "the goal (x, y)" or "the
        equilibrium (x, y)"."""
        p = c[self.pi]
        what = "the goal" if index == 0 else "the equilibrium"
        return f"{what} ({p[0]:.2f}, {p[1]:.2f})"

    def refusal(
        self, kind: str, index: int, c: FloatArray, errors: Sequence[DesignError]
    ) -> DesignError:
        """The one-line refusal of set ``index`` (of ``kind``) centred at c after the attempts
        that raised ``errors``: where, and how far its centre is from the nearest obstacle or
        wall; never a solver's own message."""
        name, dist = nearest_obstacle(c[self.pi], self.obstacles, self.names, self.env_lo,
                                      self.env_hi)  # fmt: skip
        if name == WALL:  # the walls keep the robot radius, the obstacles the clearance
            room, kept = dist - self.robot_radius, f"the robot radius {self.robot_radius:g} m"
        else:
            room = dist - self.radius
            kept = (f"the clearance {self.radius:.3g} m (robot radius {self.robot_radius:g} m "
                    f"and the motion between samples)")
        if errors and all(isinstance(e, self.cvx.SolverFailure) and e.numerical for e in errors):
            why = (f"every solver ({', '.join(self.solvers)}) failed numerically on it; it is "
                   f"{dist:.2f} m from {name}, the nearest obstacle or wall")  # fmt: skip
        elif room < 0:
            why = f"it is {dist:.4g} m from {name}, closer than {kept}"
        elif room < ROOMY:
            why = (
                f"it is {dist:.2f} m from {name}, the nearest obstacle or wall, which leaves "
                f"{room:.2f} m beyond {kept} for the set"
            )
        else:
            why = (f"it has {room:.2f} m of room beyond {kept} (nearest: {name}), but "
                   f"the input and speed bounds admit no such set against the disturbance "
                   f"bound {self.model.w_bound:g}")  # fmt: skip
        what = "terminal set" if index == 0 else kind
        return DesignError(
            f"{what} T_{index} of family {self.opts.family} infeasible at "
            f"{self.place(index, c)}: {why}"
        )

    def covered(self, sets: Sequence[DesignedSet]) -> float:
        """Arc length [m] of the guide path, from the goal, up to the furthest point inside
        any of ``sets`` (0 if none meets the path)."""
        best = 0.0
        for s in sets:
            Pinv = np.asarray(np.linalg.inv(s.P)[np.ix_(self.pi, self.pi)], dtype=np.float64)
            try:
                best = max(best, furthest_on_path(self.path_from_goal, s.center[self.pi], Pinv,
                                                  1.0)[1])
            except DesignError:
                continue
        return best

    def exhausted(self, sets: Sequence[DesignedSet]) -> SetsExhausted:
        """The refusal when max_sets is reached before a set covers the start: how long the
        guide path is and how much of it the sets cover."""
        head = f"family {self.opts.family}: the design used its {self.cfg.max_sets} sets (max_sets)"
        hint = "raise max_sets, or a larger saturation_tol for fewer sets per segment"
        if self.opts.loop:
            return SetsExhausted(f"{head} before closing the {self.path_len:.1f} m loop ({hint})")
        return SetsExhausted(
            f"{head} before reaching the start: the guide path is {self.path_len:.1f} m, the "
            f"sets cover {self.covered(sets):.1f} m of it from the goal ({hint})"
        )

    def covers_start(self, s: DesignedSet) -> bool:
        return Ellipsoid(s.center, s.P).level(self.start) <= 1.0

    def u_max_at(self, u_eq: FloatArray) -> FloatArray:
        """(m,) input room around u_eq inside the input bounds; raises if there is none."""
        um: FloatArray = np.minimum(self.model.u_upper - u_eq, u_eq - self.model.u_lower)
        if np.any(um <= 0):
            raise DesignError("the equilibrium input lies on the input bounds")
        return um

    def attempts(self, lams: Sequence[float]) -> list[tuple[str, float]]:
        """(solver, multiplier) pairs in the order a set is tried: every multiplier with
        CLARABEL, then every multiplier with each fallback solver."""
        return [(sv, lam) for sv in self.solvers for lam in dict.fromkeys(lams)]

    def one_step_problem(self, u_max: FloatArray, nested: bool,
                         margin: float | None = None) -> OneStepProblem:
        """The parameterised one-step problem for these input bounds and LMI margin (default
        ``self.margin``), built once and reused."""
        margin = self.margin if margin is None else margin
        key = (u_max.tobytes(), nested, margin)
        if key not in self._problems:
            cfg = self.cfg
            self._problems[key] = self.cvx.OneStepProblem(
                self.A, self.B, self.G, cfg.lam, u_max, self.n_hs, nested, margin=margin,
                position_index=self.model.position_index, position_weight=cfg.position_weight,
                disp=self.disp,
            )  # fmt: skip
        return self._problems[key]

    def halfspaces(self, c: FloatArray, index: int) -> tuple[FloatArray, tuple[str, ...]]:
        """(q, n+1) rows [h, b] (h^T z <= b) imposed on set ``index`` centred at c, and their
        labels: the speed box, the environment shrunk by the robot radius, and per obstacle the
        face separating it (inflated by the clearance radius ``self.radius``) from c -- or,
        where no face does (c off a corner of the face-inflated obstacle), the line at the
        clearance radius beyond the obstacle's point nearest to c, normal to it."""
        n, pi, r, r_wall = self.n, self.pi, self.radius, self.robot_radius
        rows, labels = [], []
        for h, b in zip(self.model.state_H, self.model.state_g, strict=True):
            rows.append(np.append(h, b))
            labels.append("speed")
        for j in range(len(pi)):
            e = np.zeros(n)
            e[pi[j]] = 1.0
            rows.append(np.append(e, self.env_hi[j] - r_wall))
            rows.append(np.append(-e, -(self.env_lo[j] + r_wall)))
            labels += ["env", "env"]
        p = c[pi]
        for ob, name in zip(self.obstacles, self.names, strict=True):
            marg = ob.face_margins(p, r)
            i = int(np.argmax(marg))
            h = np.zeros(n)
            if marg[i] > 0:
                h[pi] = -ob.H[i]
                rows.append(np.append(h, -(ob.g[i] + r * np.linalg.norm(ob.H, axis=1)[i])))
            else:
                pad = np.full(2, 2 * r + 1.0)
                V = polygon_2d(ob.H, ob.g, self.env_lo - pad, self.env_hi + pad)
                dist, q = distance_to_polygon(V, p) if V is not None else (0.0, p)
                if dist <= r:
                    raise DesignError(
                        f"set T_{index} of family {self.opts.family}: {self.place(index, c)} "
                        f"is {dist:.2f} m from {name}, closer than the clearance {r:.3g} m "
                        f"(robot radius {self.robot_radius:g} m and the motion between samples)"
                    )
                normal = (p - q) / dist
                h[pi] = -normal
                rows.append(np.append(h, -(normal @ q + r)))
            labels.append(f"obstacle:{name}")
        return np.array(rows), tuple(labels)

    # ------------------------------------------------------------------ RPI sets
    def rpi_set(self, index: int, c: FloatArray, Q_outer: FloatArray | None,
                radius: float | None = None) -> DesignedSet:
        """RPI pair (K, T = E(c, Q)) at the equilibrium c, inside E(c, Q_outer) if given, and
        with every position in it within ``radius`` [m] of c's if given."""
        A, B, G, tol, cfg = self.A, self.B, self.G, self.tol, self.cfg
        u_eq = self.model.equilibrium_input(c)
        hs, labels = self.halfspaces(c, index)
        um = self.u_max_at(u_eq)
        # room for the first nested one-step set around it: W = W_rpi + delta [[0, 0], [0, I]]
        # needs input, half-space and (37) slack beyond the one-step problem's
        um_rpi = um * (1.0 - RPI_ROOM)
        r_rpi = (hs[:, -1] - hs[:, :-1] @ c) * (1.0 - RPI_ROOM)
        disp = None if self.disp is None else (self.disp[0], self.disp[1] * (1.0 - RPI_ROOM))
        if np.any(hs[:, -1] - hs[:, :-1] @ c < 0):  # the centre itself is too close
            raise self.refusal("RPI set", index, c, [])
        err: DesignError | None = None
        errors: list[DesignError] = []
        for solver, lam_t in self.attempts((cfg.terminal_lam, 0.9, 0.8, 0.97)):
            # CLARABEL at cfg.terminal_lam first; other multipliers, then other solvers, when
            # the solve fails or its result does not re-check
            try:
                Q, K, dt = self.cvx.solve_rpi(
                    A, B, G, lam_t, um_rpi, hs[:, :-1], r_rpi, Q_outer,
                    margin=self.margin, disp=disp, solver=solver,
                    radius=None if radius is None else (self.pi, radius),
                )  # fmt: skip
            except DesignError as e:
                err = e
                errors.append(e)
                continue
            tv = time.perf_counter()
            err = _recheck_rpi(Q, K, lam_t, A, B, G, um, c, hs, self.disp, tol, index)
            self.t_verify += time.perf_counter() - tv
            if err is None:
                break
            errors.append(err)
        if err is not None:
            raise self.refusal("RPI set", index, c, errors) from err
        self.t_solve += dt
        KQK = K @ Q @ K.T
        W = np.block([[Q, Q @ K.T], [K @ Q, KQK]])
        data = {"Q": Q, "K": K, "lam": np.array([lam_t]), "A": A, "B": B, "G": G,
                **self.margins}  # fmt: skip
        return DesignedSet(
            self.opts.family, index, self.scenario, c.copy(), Q, u_eq, True, K, W,
            (SetCertificate("rpi", data, tol),), hs, labels,
        )  # fmt: skip

    def rpi_inside(self, index: int, c: FloatArray, outer: DesignedSet, what: str) -> DesignedSet:
        """An RPI set centred at c inside the scaled copy of ``outer`` that fits around c, with
        its containment certificate; raises DesignError naming ``what`` if that fails."""
        lvl = Ellipsoid(outer.center, outer.P).level(c)
        s = (1.0 - np.sqrt(lvl)) * (1.0 - 1e-4)
        new = self.rpi_set(index, c, s**2 * outer.P)
        tau, lmin = best_containment_tau(new.center, new.P, outer.center, outer.P)
        if lmin < ACCEPT_LMI:
            raise DesignError(f"containment of {what} fails ({lmin:.3g})")
        cont = SetCertificate(
            "containment",
            {"c_inner": new.center.copy(), "Q_inner": new.P.copy(), "c_outer": outer.center.copy(),
             "Q_outer": outer.P.copy(), "tau": np.array([tau])},
            self.tol,
        )  # fmt: skip
        return dataclasses.replace(new, certificates=(*new.certificates, cont))

    def terminal_set(self) -> DesignedSet:
        """T_0 at the goal: inside ``options.terminal_outer`` if given, else with its positions
    within ``cfg.terminal_radius`` of the goal's (the ultimate bound it certifies)."""
        outer = self.opts.terminal_outer
        if outer is None:
            # a ring's T_0 is where its loop starts and ends, not a goal with a bound claim
            radius = None if self.opts.loop else self.cfg.terminal_radius
            t0 = self.rpi_set(0, self.goal, None, radius)
        else:
            if Ellipsoid(outer.center, outer.P).level(self.goal) >= 1.0:
                raise DesignError(f"equilibrium {self.goal.tolist()} is not inside "
                                  f"T^{outer.family}_{outer.index}")  # fmt: skip
            t0 = self.rpi_inside(0, self.goal, outer, f"T_0 in T^{outer.family}_{outer.index}")
        self.n_hs = t0.halfspaces.shape[0]
        return t0

    # ------------------------------------------------------------------ one-step sets
    def grow_segment(self, sets: list[DesignedSet], segment: int) -> tuple[bool, int]:
        """Append one-step sets T_k around the last set's equilibrium until growth saturates
        (N_m) or a set covers the start; when T_k cannot be designed after at least one set
        of the segment, the segment ends at T_{k-1} (recorded in ``early``). Returns
        (covered, number of sets appended)."""
        cfg, n, tol = self.cfg, self.n, self.tol
        base = sets[-1]
        c, u_eq, hs = base.center, base.u_eq, base.halfspaces
        um = self.u_max_at(u_eq)
        problem = self.one_step_problem(um, cfg.nested)
        h_rows, r = hs[:, :-1], hs[:, -1] - hs[:, :-1] @ c
        logdet_prev = np.linalg.slogdet(base.P)[1]
        grown = 0
        while True:
            if len(sets) >= cfg.max_sets:
                raise self.exhausted(sets)
            k = len(sets)
            Q_prev = sets[-1].P
            margins = self.margins
            try:
                W, lam_k, dt, nested = self.solve_one_step(
                    problem, Q_prev, h_rows, r, um, c, hs, k, fallback=grown == 0,
                    lam_prev=float(sets[-1].certificates[0].data["lam"][0]),
                )
            except DesignError:
                if grown > 0:
                    # no T_k contains T_{k-1} (with either multiplier): T_{k-1} is saturated
                    # for the nested recursion, so the segment ends there (a smaller growth
                    # target) and the next equilibrium is chosen inside it; nesting is never
                    # dropped
                    self.early.append(k - 1)
                    return False, grown
                if not cfg.nested:
                    raise
                # around an RPI set (K, Q), W = W_rpi + delta [[0, 0], [0, I]] meets the
                # nested LMI only to lambda_min ~ 1e-5 (the RPI multiplier, delta ~ 1e-4): the
                # LMI is imposed >= LOW_MARGIN * margin I instead (still far above design_tol)
                low = LOW_MARGIN * self.margin
                try:
                    W, lam_k, dt, nested = self.solve_one_step(
                        self.one_step_problem(um, True, low), Q_prev, h_rows, r, um, c, hs, k)
                    margins = {**margins, "lmi_margin": np.array([low])}
                    self.low_margin.append(k)
                except DesignError as exc:
                    if segment > 1:  # the caller places the equilibrium deeper
                        raise
                    # the family's first segment: no other equilibrium to try
                    W, lam_k, dt = self.pulled_to_rpi(problem, sets[-1], h_rows, r, um, hs, k,
                                                      exc)
                    nested = True
                    margins = {**margins, "lmi_margin": np.array([ACCEPT_LMI])}
                    self.pulled.append(k)
            if not nested:  # only without cfg.nested: declared, never claimed
                self.unnested.append(k)
            self.t_solve += dt
            tv = time.perf_counter()
            lmin = lambda_min(one_step_lmi(W, lam_k, self.M, self.G, Q_prev))
            if lmin < ACCEPT_LMI:
                raise DesignError(f"one-step certificate of set {k} fails re-check ({lmin:.3g})")
            if np.any(np.diag(W)[n:] > um**2 * (1 + tol)):
                raise DesignError(f"one-step set {k} violates the input bounds")
            P = 0.5 * (W[:n, :n] + W[:n, :n].T)
            _check_rows(P, c, hs, tol, f"one-step set {k}")
            _check_disp(W, self.disp, tol, f"one-step set {k}")
            self.t_verify += time.perf_counter() - tv
            data = {
                "W": W, "lam": np.array([lam_k]), "M": self.M, "G": self.G, "Q_prev": Q_prev,
                "center_prev": sets[-1].center.copy(), "u_eq": u_eq.copy(), **margins,
            }  # fmt: skip
            sets.append(DesignedSet(
                self.opts.family, k, self.scenario, c.copy(), P, u_eq.copy(), False, None, W,
                (SetCertificate("one_step", data, tol),), hs, base.halfspace_labels,
            ))  # fmt: skip
            grown += 1
            logdet = np.linalg.slogdet(P)[1]
            growth = logdet - logdet_prev
            logdet_prev = logdet
            self.report(sets, f"segment {segment}: T_{k} (growth {growth:.2e})")
            if not self.opts.loop and self.covers_start(sets[-1]):
                return True, grown
            if growth < cfg.saturation_tol and grown >= cfg.min_segment_sets:
                return False, grown

    def solve_one_step(
        self,
        problem: OneStepProblem,
        Q_prev: FloatArray,
        h_rows: FloatArray,
        r: FloatArray,
        um: FloatArray,
        c: FloatArray,
        hs: FloatArray,
        k: int,
        *,
        fallback: bool = True,
        lam_prev: float | None = None,
    ) -> tuple[FloatArray, float, float, bool]:
        """W of T_k that re-checks: cfg.lam first, smaller multipliers when a solve fails or
        its result does not re-check (with cfg.nested, a W_xx that misses Q_prev by more than
        NEST_ACCEPT * the tolerance counts as not re-checking); all with CLARABEL, then with
        the fallback solvers. Without ``fallback``: CLARABEL with cfg.lam and ``lam_prev``
        (T_{k-1}'s) only. Returns (W, lam, solve time [s], nested: T_{k-1} in T_k holds
        to the tolerance); raises the refusal in the scene's terms when nothing re-checks."""
        errors: list[DesignError] = []
        if fallback:
            attempts = self.attempts(self.lam_grid)
        else:
            # W_{k-1} itself meets the nested LMI with T_{k-1}'s own multiplier: cfg.lam, then
            # that one; if neither gives a nested T_k, T_{k-1} has saturated
            lams = (self.lam_grid[0],) if lam_prev is None else (self.lam_grid[0], lam_prev)
            attempts = [(self.solvers[0], lam) for lam in dict.fromkeys(lams)]
        for solver, lam_k in attempts:
            try:
                W, dt = problem.solve(Q_prev, h_rows, r, lam_k, solver=solver)
            except DesignError as exc:
                errors.append(exc)
                continue
            bad = _recheck_one_step(W, lam_k, self.M, self.G, Q_prev, um, c, hs,
                                    self.disp, self.tol, self.n, k)  # fmt: skip
            nested = _nest_accepted(W[: self.n, : self.n], Q_prev, self.tol)
            if bad is None and self.cfg.nested and not nested:
                bad = DesignError(f"one-step set {k} does not contain set {k - 1}")
            if bad is not None:  # an inaccurate solve: try the next multiplier
                errors.append(bad)
                continue
            return W, lam_k, dt, nested
        raise self.refusal("one-step set", k, c, errors) from errors[-1]

    def pulled_to_rpi(self, problem: OneStepProblem, base: DesignedSet, h_rows: FloatArray,
                      r: FloatArray, um: FloatArray, hs: FloatArray, k: int,
                      failure: DesignError) -> tuple[FloatArray, float, float]:
        """T_1 around the family's RPI pair ``base`` when no solve re-checks: the full-margin
        solve at the RPI multiplier, pulled toward the exactly nested W_rpi + delta
        [[0, 0], [0, I]] (:func:`pull_to_rpi`). Returns (W, lam, solve time [s]); raises the
        refusal (after ``failure``) when that does not re-check either."""
        lam_t = float(base.certificates[0].data["lam"][0])
        errors = [failure]
        try:
            W, dt = problem.solve(base.P, h_rows, r, lam_t, solver=self.solvers[0])
        except DesignError as e:
            raise self.refusal("one-step set", k, base.center, [*errors, e]) from e
        Wp = pull_to_rpi(W, lam_t, base.W, base.P, self.M, self.G, self.tol)
        if Wp is None:
            bad: DesignError | None = DesignError(f"one-step set {k}: no pull toward T_0")
        else:
            bad = _recheck_one_step(Wp, lam_t, self.M, self.G, base.P, um, base.center, hs,
                                    self.disp, self.tol, self.n, k)  # fmt: skip
            if not _nest_accepted(Wp[: self.n, : self.n], base.P, self.tol):
                bad = bad or DesignError(f"one-step set {k} does not contain set {k - 1}")
        if Wp is None or bad is not None:
            raise self.refusal("one-step set", k, base.center, [*errors, *filter(None, [bad])])
        return Wp, lam_t, dt

    # ------------------------------------------------------------------ new equilibria
    def next_equilibrium(
        self, sets: list[DesignedSet], arc_prev: float, grown: int, segment: int,
        first_level: int = 0,
    ) -> tuple[DesignedSet, float] | None:
        """At saturation (N_m = last set): the new equilibrium on the guide path inside
        shrink * T_{N_m} (velocity 0) with its RPI set contained in T_{N_m}, retried deeper
        inside when its design fails. Returns (set, arc length [m] of its equilibrium along
        the path from the goal), or None when the saturated set reaches the loop's end."""
        sat = sets[-1]
        pi, n, shrink = self.pi, self.n, self.cfg.shrink
        Pinv_pos = np.asarray(np.linalg.inv(sat.P)[np.ix_(pi, pi)], dtype=np.float64)
        err: DesignError | None = None
        k = len(sets)
        for rho in [lv * shrink for lv in RHO_LEVELS[first_level:]]:
            if self.opts.loop:
                p_new, arc = advance_on_path(self.path_from_goal, arc_prev, sat.center[pi],
                                             Pinv_pos, rho)  # fmt: skip
                if arc >= self.path_len - 1e-6:
                    return None
            else:
                p_new, arc = furthest_on_path(self.path_from_goal, sat.center[pi], Pinv_pos, rho)
            if arc <= arc_prev + 1e-6 or grown == 0:
                name, dist = nearest_obstacle(sat.center[pi], self.obstacles, self.names,
                                              self.env_lo, self.env_hi)  # fmt: skip
                raise Stalled(
                    f"family {self.opts.family} stalled at {self.place(k, sat.center)}: "
                    f"segment {segment}'s sets reach no further along the guide path "
                    f"({arc_prev:.2f} m of {self.path_len:.2f} m from the goal); it is "
                    f"{dist:.2f} m from {name}, the nearest obstacle or wall"
                )
            c_new = np.zeros(n)
            c_new[pi] = p_new
            try:
                return self.rpi_inside(k, c_new, sat, f"set {k} in set {k - 1}"), arc
            except DesignError as e:  # retry deeper inside T_{N_m}
                err = e
        raise err if err is not None else DesignError("no new equilibrium")


def _check_rows(P: FloatArray, c: FloatArray, hs: FloatArray, tol: float, what: str) -> None:
    """Raise unless E(c, P) lies in every half-space row of hs to tol (relative to the rows)."""
    rhs = hs[:, -1] - hs[:, :-1] @ c
    bad = -Ellipsoid(c, P).halfspace_slack(hs)
    if np.any(rhs < 0) or np.max(bad) > tol * max(1.0, float(np.max(np.abs(rhs)))):
        raise DesignError(f"{what}: a state half-space is violated by {float(np.max(bad)):.3g}")


def _nest_accepted(Wxx: FloatArray, Q_prev: FloatArray, tol: float) -> bool:
    """T_{k-1} = E(c, Q_prev) in T_k = E(c, Wxx) to the design's acceptance (NEST_ACCEPT)."""
    scale = max(1.0, float(np.max(np.abs(Wxx))))
    return lambda_min(Wxx - Q_prev) >= -NEST_ACCEPT * tol * scale


def pull_to_rpi(W: FloatArray, lam: float, W_rpi: FloatArray, Q: FloatArray, M: FloatArray,
                G: FloatArray, tol: float) -> FloatArray | None:
    """A first one-step set around an RPI pair (K, E(c, Q)), W_rpi = [I; K] Q [I; K]^T, made
    to pass the design's acceptance: W (n+m, n+m), solved at the RPI multiplier ``lam`` with
    its LMI margin, whose nesting misses Q by a little more than NEST_ACCEPT * tol (a
    constraint imposed with no margin; generated switching scene 12: -5.7e-8), is replaced by

        W' = (1 - beta) W + beta W_a,  W_a = W_rpi + delta [[0, 0], [0, I]],

    W_a exactly nested (W_a,xx = Q) and meeting the one-step LMI at ``lam`` (as the RPI pair
    does, with the room delta in the input; delta maximises its lambda_min). Both LMIs being
    affine in W and lambda_min concave, W' meets the LMI to at least the beta-weighted mean
    of the two, its nesting slack is exactly (1 - beta) times W's, and the input, row and (37)
    constraints are convex. beta is the least that puts the nesting slack at half the
    acceptance. None if W_a or the combination does not reach lambda_min >= ACCEPT_LMI."""
    n = Q.shape[0]
    E = np.zeros_like(W_rpi)
    E[n:, n:] = np.eye(W_rpi.shape[0] - n)
    l_a, delta = max((lambda_min(one_step_lmi(W_rpi + d * E, lam, M, G, Q)), float(d))
                     for d in np.logspace(-8, -1, 36))
    if l_a < ACCEPT_LMI:
        return None
    Wxx = W[:n, :n]
    scale = max(1.0, float(np.max(np.abs(Wxx))))
    slack = lambda_min(Wxx - Q) / scale
    beta = 0.0 if slack >= 0 else max(0.0, 1.0 - 0.5 * NEST_ACCEPT * tol / -slack)
    Wp = (1.0 - beta) * W + beta * (W_rpi + delta * E)
    Wp = 0.5 * (Wp + Wp.T)
    if lambda_min(one_step_lmi(Wp, lam, M, G, Q)) < ACCEPT_LMI:
        return None
    return np.asarray(Wp, dtype=np.float64)


def _recheck_rpi(
    Q: FloatArray,
    K: FloatArray,
    lam: float,
    A: FloatArray,
    B: FloatArray,
    G: FloatArray,
    um: FloatArray,
    c: FloatArray,
    hs: FloatArray,
    disp: tuple[FloatArray, float] | None,
    tol: float,
    index: int,
) -> DesignError | None:
    """The re-checks of an RPI pair (K, E(c, Q)) (LMI, inputs, half-spaces, (37)); None if
    all hold."""
    lmin = lambda_min(rpi_lmi(Q, K, lam, A, B, G))
    if lmin < ACCEPT_LMI:
        return DesignError(f"RPI certificate of set {index} fails re-check ({lmin:.3g})")
    KQK = K @ Q @ K.T
    if np.any(np.sqrt(np.diag(KQK)) > um * (1 + tol)):
        return DesignError(f"RPI set {index} violates the input bounds")
    try:
        _check_rows(Q, c, hs, tol, f"RPI set {index}")
        _check_disp(np.block([[Q, Q @ K.T], [K @ Q, KQK]]), disp, tol, f"RPI set {index}")
    except DesignError as e:
        return e
    return None


def _recheck_one_step(
    W: FloatArray,
    lam_k: float,
    M: FloatArray,
    G: FloatArray,
    Q_prev: FloatArray,
    um: FloatArray,
    c: FloatArray,
    hs: FloatArray,
    disp: tuple[FloatArray, float] | None,
    tol: float,
    n: int,
    k: int,
) -> DesignError | None:
    """The re-checks of a one-step set (LMI, inputs, half-spaces, (37)); None if all hold."""
    lm = lambda_min(one_step_lmi(W, lam_k, M, G, Q_prev))
    if lm < ACCEPT_LMI:
        return DesignError(f"one-step certificate of set {k} fails re-check ({lm:.3g})")
    if np.any(np.diag(W)[n:] > um**2 * (1 + tol)):
        return DesignError(f"one-step set {k} violates the input bounds")
    # as strict as the checker (absolute, metres)
    if -np.min(Ellipsoid(c, W[:n, :n]).halfspace_slack(hs)) > tol:
        return DesignError(f"one-step set {k}: a state half-space is violated")
    try:
        _check_disp(W, disp, tol, f"one-step set {k}")
    except DesignError as e:
        return e
    return None


def _check_disp(
    W: FloatArray, disp: tuple[FloatArray, float] | None, tol: float, what: str
) -> None:
    """Re-check of the displacement bound (37): eps^2 I - E W E^T >= -tol."""
    if disp is None:
        return
    E, eps = disp
    lmin = lambda_min(displacement_lmi(W, E, eps))
    if lmin < -tol:
        raise DesignError(f"{what} violates the displacement bound eps={eps:g} ({lmin:.3g})")
