"""Family ``sos``: the SOS set-theoretic controller of seed 000 (section 5) on the dynamic
unicycle (18), closed loop (`SosFamily`; experiment ``franze2015``).

Plant: the exact flow of (18) under the torque held over T (``DynamicUnicycle.step``),
recorded in the recast coordinates z = (x, y, theta, x', y', theta', sin theta, cos theta)
(8,) of section 2.3 (`RECAST_STATE`); z7, z8 are recomputed from theta after every step
(the plant has no such states; recording them lets the checker measure (62) and (17) on
what the run carried). Controller: Steps 10-15 on the families of ``[[families.guide]]``,
each a chain [T_0, E_1/T_1, ..., E_n/T_n] (``oatrace.controllers.sos.experiment.design_family``
once per guide), sets in the v-form xi = (x, y, s, c, v, theta'), mapped from z exactly
(``recast_to_vform``).

Scenarios (``[switching]``, the LTI run's table: graph, schedule, assumption2). A set T_k of
a family may be claimed under scenario i when its route T_0 .. T_k clears O_i
(`route_limits`); the controller claims `best_claim` under the scenario in force; a
requested change is admitted when z(t) lies in such a set (`SosSchedule`), else deferred,
refused or forced (`RequestedChanges`).

The online program. ``SosOnline`` (controllers/sos/online.py) solves (55)-(57) about each
set's trim (xi_c, tau_c) (tau_c != 0 on the ramps and the turns of the guide chain):
gamma_z = d^T P_k d with d = (xi - xi_c, tau - tau_c), gamma_u = tau^T R_u tau on the
applied torque, the box |tau_i| <= tau_max; its tau is applied as it is. R_u = I (recorded
in ``OnlineCost``); alpha > 0, beta >= 0 from ``[controller]``.

k = 0 (T_0, no terminal controller in the design): the rest law tau = K_0 xi that stops
the exact plant in one sample, tau1 + tau2 = -v / (T k_v), tau1 - tau2 = -theta' / (T k_w)
((18): v and theta' are affine in t under a held torque, so both are 0 at t = T), clipped
to the box; mode ``local_gain``, no solver. A state in no set (``OutsideFamily``): the same
law as a fallback (mode ``fallback``), which the status certificate flags.

Per step the ControllerStep carries the claimed family and k(t), target_k = k - 1 (the set
the DESIGN model's successor is certified into; 0 at k = 0), the solver stats of the fast
exact solver, and decisions ``level`` (e^T Q_k e), ``gamma_z``, ``gamma_u``, ``predicted``
(level in T_{k-1} of the successor by set k's own design map, ``step_map``); every
``reference_every``-th online step is also solved by the reference LMI (cvxpy + Clarabel)
and records ``tau_reference`` (2,) and ``reference_gap`` = max_i |tau_i - tau_reference,i|
[N m]. The sets are recorded by ``oatrace.trace.sos_chain_messages`` as ``oatrace
offline`` writes them (the chain's certificates re-check them), each moving set with its
trim input ``tau_c``, its map ``step_map`` and its range caps turned with the centre's
heading (``caps_frame`` "heading").
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import (
    ConfigError,
    Executor,
    FloatArray,
    Membership,
    Mode,
    OatraceError,
    SolverStats,
    SolveStatus,
    StepResult,
)
from oatrace.models import DynamicUnicycle, plant_to_recast, recast_to_vform
from oatrace.models._dynamic_unicycle import INPUTS, RECAST_STATE
from oatrace.sim._switching import RequestedChanges
from oatrace.sim.experiment import (
    ExperimentConfig,
    WorldConfig,
    check_keys,
    check_tables,
    obstacle,
    positive,
    vec,
)
from oatrace.sim.family import Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import ROBOT
from oatrace.trace import (
    ControllerStep,
    Event,
    Input,
    Message,
    ModelInfo,
    Obstacle,
    OnlineCost,
    SetMessage,
    SetTheoreticParams,
    State,
    World,
)

if TYPE_CHECKING:
    from oatrace.controllers.sos import SosSet
    from oatrace.controllers.sos.online import SosOnline

NAME = "sos"
SET_FAMILY = "sos_chain"
"""The recorded family (topic ``/sets/sos_chain``, metadata ``sos.family``)."""
TABLES = ("model", "world", "families", "controller", "check", "switching")
MODEL_KEYS = ("dt", "tau_max", "v_max", "m", "r", "I", "R")
WORLD_KEYS = ("env_lo", "env_hi", "start", "goal", "robot_radius", "scenarios", "obstacles")
FAMILY_KEYS = ("waypoints", "guide", "v0", "dv", "turn_radius", "max_sets", "radii", "workers")
GUIDE_KEYS = ("name", "kind", "scenario", "waypoints")
GUIDE_KINDS = ("scenario", "switch")
CONTROLLER_KEYS = ("alpha", "beta", "reference_every")
CHECK_KEYS = ("residual_tol", "reference_tol")


@dataclass(frozen=True)
class SosGuide:
    """One family's guide (``[[families.guide]]``): its chain follows ``waypoints``.

    name: the recorded family (``/sets/<name>``); kind: "scenario" (the scenario's own
    sequence, the paper's T^i) or "switch" (a switching family into ``scenario``, the
    paper's SW); scenario: the scenario whose obstacles the guide was laid out to avoid
    (recorded; which scenarios may USE a family is decided from its sets: `route_limits`).
    waypoints: (p, 2) [m], world.start first, world.goal last."""

    name: str
    kind: str
    scenario: int
    waypoints: FloatArray


@dataclass(frozen=True)
class SosFamilies:
    """``[families]``: the families' design inputs (one `FamilySpec` of the seam each)."""

    guides: tuple[SosGuide, ...]
    """The families, in design order; the first is followed from the start."""
    v0: float = 0.25
    """Cruise speed of the chains' centres [m/s] (< v_max)."""
    dv: float = 0.05
    """Speed change per set on the start and goal ramps [m/s]."""
    turn_radius: float = 4.0
    """Radius of the arcs at the guides' corners [m]."""
    max_sets: int = 400
    """Refuse a family longer than this."""
    radii: tuple[float, ...] = (0.1, 0.25, 0.1, 0.1, 0.1, 0.1)
    """T_0's radii in (along, across, s, c, v, theta') [m, m, -, -, m/s, rad/s]: the
    value of ``controllers.sos.guide.TERMINAL_RADII``, written out because this config
    module loads without the solver stack (a test holds the two equal)."""
    workers: int = 2
    """Processes designing the families side by side (1: one after the other)."""


@dataclass(frozen=True)
class SosController:
    """``[controller]``: (55) weights and the reference cross-check."""

    alpha: float = 1.0
    """Weight of gamma_z in (55) (> 0)."""
    beta: float = 0.01
    """Weight of gamma_u = tau^T R_u tau in (55) (>= 0; R_u = I)."""
    reference_every: int = 25
    """Solve every n-th online step also with the reference LMI (0: never)."""


@dataclass(frozen=True)
class SosCheck:
    """``[check]``: tolerances recorded for the checker."""

    residual_tol: float = 1e-9
    """|z7^2 + z8^2 - 1|, |z4 z7 - z5 z8| [m/s] and |z7 - sin z3|, |z8 - cos z3| allowed."""
    reference_tol: float = 1e-5
    """|tau - tau_reference| allowed [N m] (the interior-point solution is ~5e-6 accurate
    near the boundary of T_k, controllers/sos/online.py)."""


@dataclass(frozen=True)
class SosSpec:
    model: DynamicUnicycle
    world: WorldConfig
    families: SosFamilies
    controller: SosController
    check: SosCheck
    graph: tuple[tuple[int, int], ...] = ()
    """Admissible switches i -> i' (``[switching] graph``)."""
    schedule: tuple[tuple[float, int], ...] = ()
    """Requested scenario changes (t [s], new scenario), increasing in t."""
    assumption2: str = "defer"
    """"defer", "refuse" or "force" a change that fails the admission test."""
    robots: tuple[str, ...] = (ROBOT,)

    @property
    def controller_params(self) -> dict[str, Any]:
        c = self.controller
        return {"alpha": c.alpha, "beta": c.beta, "reference_every": c.reference_every}


def _int(where: str, x: Any, lo: int) -> int:
    if not isinstance(x, int) or isinstance(x, bool) or x < lo:
        raise ConfigError(f"{where} must be an integer >= {lo}, got {x!r}")
    return int(x)


def parse(raw: dict[str, Any], origin: str) -> SosSpec:
    """The ``sos`` tables (module docstring); one ConfigError line on bad input."""
    del origin
    check_tables(raw, TABLES)
    mraw = check_keys("[model]", raw.get("model", {}), MODEL_KEYS)
    d = DynamicUnicycle()
    mv = {k: positive(f"model.{k}", mraw[k]) if k in mraw else float(getattr(d, k))
          for k in MODEL_KEYS}
    model = DynamicUnicycle(dt=mv["dt"], tau_max=mv["tau_max"], v_max=mv["v_max"], m=mv["m"],
                            r=mv["r"], I=mv["I"], R=mv["R"])
    w = raw.get("world")
    if not isinstance(w, dict):
        raise ConfigError("missing [world] table")
    check_keys("[world]", w, WORLD_KEYS)
    lo, hi = vec("world.env_lo", w.get("env_lo"), 2), vec("world.env_hi", w.get("env_hi"), 2)
    if np.any(lo >= hi):
        raise ConfigError("world.env_lo must be below world.env_hi")
    start, goal = vec("world.start", w.get("start"), 2), vec("world.goal", w.get("goal"), 2)
    radius = positive("world.robot_radius", w.get("robot_radius", 0.0), allow_zero=True)
    if not isinstance(w.get("obstacles", []), list):
        raise ConfigError("world.obstacles must be an array of tables [[world.obstacles]]")
    obst = tuple(obstacle(f"world.obstacles[{i}]", o) for i, o in enumerate(w.get("obstacles", [])))
    scen = w.get("scenarios", sorted({o.scenario for o in obst}) or [0])
    if not isinstance(scen, list) or not scen or not all(
            isinstance(s, int) and not isinstance(s, bool) for s in scen):
        raise ConfigError(f"world.scenarios must be a non-empty list of integers, got {scen!r}")
    unknown = sorted({o.scenario for o in obst} - set(scen))
    if unknown:
        raise ConfigError(f"world.scenarios {scen} does not list obstacle scenario(s) {unknown}")
    for nm, p in (("start", start), ("goal", goal)):
        if np.any(p < lo + radius) or np.any(p > hi - radius):
            raise ConfigError(f"world.{nm} {p.tolist()} is outside the environment box")
        for o in obst:
            if o.polytope.contains(p, margin=radius):
                raise ConfigError(f"world.{nm} {p.tolist()} is inside obstacle {o.name!r} "
                                  f"inflated by robot_radius {radius}")
    world = WorldConfig(lo, hi, start, goal, radius, obst, tuple(int(s) for s in scen))

    fraw = dict(check_keys("[families]", raw.get("families", {}), FAMILY_KEYS))
    if "waypoints" in fraw and "guide" in fraw:
        raise ConfigError("[families]: give either waypoints (one family) or "
                          "[[families.guide]] tables, not both")
    if "guide" in fraw:
        gtabs = fraw.pop("guide")
        if not isinstance(gtabs, list) or not gtabs:
            raise ConfigError("families.guide must be an array of tables [[families.guide]]")
    else:  # one family along the waypoints, for the first scenario
        gtabs = [{"name": SET_FAMILY, "kind": "scenario", "scenario": world.scenarios[0],
                  "waypoints": fraw.pop("waypoints", [start.tolist(), goal.tolist()])}]
    legacy = "guide" not in raw.get("families", {})
    guides = tuple(_guide("families" if legacy else f"families.guide[{i}]", g, world)
                   for i, g in enumerate(gtabs))
    names = [g.name for g in guides]
    if len(set(names)) != len(names):
        raise ConfigError(f"families.guide names must be unique, got {names}")
    for k in ("v0", "dv", "turn_radius"):
        if k in fraw:
            fraw[k] = positive(f"families.{k}", fraw[k])
    for k in ("max_sets", "workers"):
        if k in fraw:
            fraw[k] = _int(f"families.{k}", fraw[k], 1)
    if "radii" in fraw:
        r = vec("families.radii", fraw["radii"], 6)
        if np.any(r <= 0):
            raise ConfigError("families.radii must be 6 numbers > 0")
        fraw["radii"] = tuple(r.tolist())
    fams = SosFamilies(guides=guides, **fraw)
    if fams.v0 >= model.v_max:
        raise ConfigError(f"families.v0 {fams.v0} must be below model.v_max {model.v_max}")
    graph: tuple[tuple[int, int], ...] = ()
    schedule: tuple[tuple[float, int], ...] = ()
    a2 = "defer"
    if "switching" in raw:
        from oatrace.sim._switching import parse_switching

        graph, schedule, a2 = parse_switching(raw["switching"], world.scenarios)

    craw = dict(check_keys("[controller]", raw.get("controller", {}), CONTROLLER_KEYS))
    alpha = positive("controller.alpha", craw.get("alpha", 1.0))
    beta = positive("controller.beta", craw.get("beta", 0.01), allow_zero=True)
    every = _int("controller.reference_every", craw.get("reference_every", 25), 0)
    kraw = check_keys("[check]", raw.get("check", {}), CHECK_KEYS)
    check = SosCheck(**{k: positive(f"check.{k}", v) for k, v in kraw.items()})
    sim = raw.get("sim", {})
    if isinstance(sim, dict) and sim.get("disturbance", "none") != "none":
        raise ConfigError('sim.disturbance must be "none" for the sos family (section 6 has '
                          "no disturbance)")
    return SosSpec(model, world, fams, SosController(alpha, beta, every), check,
                   graph=graph, schedule=schedule, assumption2=a2)


def _guide(where: str, g: Any, world: WorldConfig) -> SosGuide:
    """One ``[[families.guide]]`` table (`SosGuide`); one ConfigError line on bad input."""
    if not isinstance(g, dict):
        raise ConfigError(f"{where} must be a table {{name, kind, scenario, waypoints}}")
    check_keys(f"[{where}]", g, GUIDE_KEYS)
    name = g.get("name")
    if not isinstance(name, str) or not name or not name.replace("_", "").isalnum():
        raise ConfigError(f"{where}.name must be a non-empty name of letters, digits and _, "
                          f"got {name!r}")
    kind = g.get("kind", "scenario")
    if kind not in GUIDE_KINDS:
        raise ConfigError(f"{where}.kind must be one of {GUIDE_KINDS}, got {kind!r}")
    sc = g.get("scenario", world.scenarios[0])
    if not isinstance(sc, int) or isinstance(sc, bool) or sc not in world.scenarios:
        raise ConfigError(f"{where}.scenario must be one of world.scenarios "
                          f"{list(world.scenarios)}, got {sc!r}")
    try:
        wpa = np.asarray(g.get("waypoints"), dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.waypoints must be a list of [x, y] points") from None
    if wpa.ndim != 2 or wpa.shape[1] != 2 or len(wpa) < 2 or not np.all(np.isfinite(wpa)):
        raise ConfigError(f"{where}.waypoints must be at least two [x, y] points")
    if not (np.allclose(wpa[0], world.start) and np.allclose(wpa[-1], world.goal)):
        raise ConfigError(f"{where}.waypoints must start at world.start and end at world.goal")
    out = np.any((wpa < world.env_lo) | (wpa > world.env_hi), axis=1)
    if out.any():
        raise ConfigError(f"{where}.waypoints {wpa[out][0].tolist()} is outside the "
                          "environment box")
    return SosGuide(name, str(kind), int(sc), wpa)


def family_specs(spec: SosSpec) -> dict[str, Any]:
    """name -> the seam's `FamilySpec` of each ``[[families.guide]]``, in design order."""
    from oatrace.controllers.sos.experiment import FamilySpec

    f = spec.families
    return {g.name: FamilySpec(waypoints=g.waypoints, v0=f.v0, dv=f.dv,
                               turn_radius=f.turn_radius, max_sets=f.max_sets, radii=f.radii)
            for g in f.guides}


ROUTE_MARGIN = 0.01
"""A set counts as clear of an obstacle when its (x, y) projection is at least the robot
radius plus this [m] from it (the checker recomputes the clearance with its own bounds)."""


def route_limits(family: Sequence[SosSet], world: WorldConfig) -> dict[int, int]:
    """scenario i -> K: the largest K with every set T_0 .. T_K of ``family`` clear of
    every obstacle of i (`ROUTE_MARGIN`; -1: not even T_0). A claim T_k with k <= K is
    ADMISSIBLE under i: the route the chain promises from T_k down to T_0 avoids O_i.

    Each set's (x, y) projection is the ellipse of (Q_k^{-1})_pp about its centre; its
    distance from a box is bounded below by `ellipse_separation` (separating lines)."""
    from oatrace.sets.geometry import Polytope, ellipse_separation

    C = np.array([S.centre[:2] for S in family])
    W = np.array([np.linalg.inv(S.Q)[:2, :2] for S in family])
    W = 0.5 * (W + W.transpose(0, 2, 1))
    out: dict[int, int] = {}
    for i in world.scenarios:
        clear = np.ones(len(family), dtype=bool)
        for o in world.obstacles:
            if o.scenario == i:
                V = Polytope(H=o.H, g=o.g).vertices_2d()
                clear &= ellipse_separation(C, W, V) >= world.robot_radius + ROUTE_MARGIN
        out[int(i)] = len(family) - 1 if clear.all() else int(np.argmin(clear)) - 1
    return out


@dataclass(frozen=True)
class SosDesign:
    """The families (name -> set k at position k, in design order), each family's
    `route_limits`, and the design wall time [s]."""

    families: dict[str, tuple[SosSet, ...]]
    routes: dict[str, dict[int, int]]
    design_s: float = 0.0

    @property
    def n_sets(self) -> int:
        return sum(len(f) for f in self.families.values())


def design(cfg: ExperimentConfig[SosSpec], families: Mapping[str, Sequence[SosSet]],
           design_s: float = 0.0) -> SosDesign:
    """`SosDesign` of designed (or recorded) families, with their route limits."""
    w = cfg.spec.world
    return SosDesign({n: tuple(f) for n, f in families.items()},
                     {n: route_limits(f, w) for n, f in families.items()}, design_s)


def rest_law(model: DynamicUnicycle, xi: FloatArray) -> FloatArray:
    """tau (2,) [N m] that brings v and theta' of (18) to 0 in one sample (module
    docstring), clipped to the box."""
    s = -float(xi[4]) / (model.dt * model.k_v)
    d = -float(xi[5]) / (model.dt * model.k_w)
    return np.clip(np.array([0.5 * (s + d), 0.5 * (s - d)]), -model.tau_max, model.tau_max)


@dataclass(frozen=True)
class RecastPlant:
    """The exact flow of (18) on the recast z (8,): the plant step on z[:6], then
    z7 = sin z3, z8 = cos z3."""

    model: DynamicUnicycle
    z0: FloatArray

    @property
    def dt(self) -> float:
        return self.model.dt

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        del rng
        return plant_to_recast(self.model.step(z[:6], u, np.zeros(2)))


@dataclass(frozen=True)
class Claim:
    """A set claimed for a state: family, index k, the state's level in T_k; ``admissible``:
    k is within the family's route limit for the scenario (else the nearest set found)."""

    family: str
    k: int
    level: float
    admissible: bool


def best_claim(onlines: Mapping[str, SosOnline], routes: Mapping[str, Mapping[int, int]],
               xi: FloatArray, scenario: int, prefer: str | None = None) -> Claim | None:
    """The admissible claim for the v-form state xi (6,) under ``scenario``: ``prefer``'s
    (the current family's) least k containing xi if it is admissible, else the least such
    k over all families (ties: design order). None when no admissible set contains xi: the
    nearest admissible set is then returned with admissible False (None if no family has
    an admissible set at all)."""
    from oatrace.controllers.sos.online import LEVEL_TOL

    best: Claim | None = None
    near: Claim | None = None
    order: list[str] = ([prefer] if prefer is not None and prefer in onlines else []) + [
        n for n in onlines if n != prefer]
    for name in order:
        K = routes[name].get(scenario, -1)
        if K < 0:
            continue
        lv = onlines[name].levels(xi)[: K + 1]
        hit = lv <= 1.0 + LEVEL_TOL
        if hit.any():
            k = int(hit.argmax())
            if name == prefer:
                return Claim(name, k, float(lv[k]), True)
            if best is None or k < best.k:
                best = Claim(name, k, float(lv[k]), True)
        else:
            j = int(np.argmin(lv))
            if near is None or lv[j] < near.level:
                near = Claim(name, j, float(lv[j]), False)
    return best if best is not None else near


@dataclass
class SosLoopController:
    """Steps 10-15 on several families (module docstring); `Controller` protocol.

    Each step claims `best_claim` under the scenario in force. When none is admissible
    (only after a change forced against the admission test) the current family's own
    least k is claimed regardless of its route (decision ``inadmissible`` = 1; the
    checker's route certificate then fails); a state in no set is the rest-law fallback."""

    families: Mapping[str, Sequence[SosSet]]
    routes: Mapping[str, Mapping[int, int]]
    model: DynamicUnicycle
    alpha: float
    beta: float
    reference_every: int
    fail_at_steps: frozenset[int] = frozenset()
    _online: dict[str, SosOnline] | None = None
    _current: str | None = None
    _i: int = 0
    _online_steps: int = 0

    def __post_init__(self) -> None:
        from oatrace.controllers.sos.online import OnlineWeights, SosOnline

        w = OnlineWeights(alpha=self.alpha, beta=self.beta, R_u=np.eye(2))
        self._online = {n: SosOnline(f, self.model, w) for n, f in self.families.items()}

    @property
    def onlines(self) -> dict[str, SosOnline]:
        assert self._online is not None
        return self._online

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        """A new run from z0 (8,): the current family is the first (design order) with a set
        holding z0 (the start state is built on `start_family`'s chain)."""
        del seed
        from oatrace.controllers.sos.online import LEVEL_TOL

        self._i = 0
        self._online_steps = 0
        xi = recast_to_vform(z0)
        self._current = next((n for n, o in self.onlines.items()
                              if np.min(o.levels(xi)) <= 1.0 + LEVEL_TOL), None)

    def _claim(self, xi: FloatArray, scenario: int) -> Claim | None:
        from oatrace.controllers.sos.online import LEVEL_TOL

        c = best_claim(self.onlines, self.routes, xi, scenario, self._current)
        if c is not None and c.admissible:
            return c
        if self._current is not None:  # a forced change: keep the family, flagged
            lv = self.onlines[self._current].levels(xi)
            hit = lv <= 1.0 + LEVEL_TOL
            if hit.any():
                k = int(hit.argmax())
                return Claim(self._current, k, float(lv[k]), False)
        return None

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        from oatrace.controllers.sos.guide import step_map_eval

        del t
        i, self._i = self._i, self._i + 1
        xi = recast_to_vform(z)
        c = None if i in self.fail_at_steps else self._claim(xi, scenario)
        if c is None:
            lv = min((float(np.min(o.levels(xi))) for o in self.onlines.values()),
                     default=math.inf)
            return StepResult(u=rest_law(self.model, xi), mode=Mode.FALLBACK,
                              stats=SolverStats("sos-fast", SolveStatus.ERROR),
                              decision={"level": np.array([lv])}, fallback=True)
        self._current = c.family
        on = self.onlines[c.family]
        k = c.k
        mem = Membership(c.family, k, c.family, max(k - 1, 0))
        flag = {} if c.admissible else {"inadmissible": np.array([1.0])}
        if k == 0:
            return StepResult(u=rest_law(self.model, xi), mode=Mode.LOCAL_GAIN,
                              stats=SolverStats.none(), membership=mem,
                              decision={"level": np.array([c.level]), **flag})
        st = on.step(xi, (k, c.level))  # Step 10 is the claim: xi located once
        tau = st.tau
        pred = on.family[k - 1]
        nxt = step_map_eval(self.model, on.family[k], xi, tau)
        e = nxt - pred.centre
        decision = {"level": np.array([st.level]), "gamma_z": np.array([st.gamma_z]),
                    "gamma_u": np.array([st.gamma_u]),
                    "predicted": np.array([float(e @ pred.Q @ e)]), **flag}
        self._online_steps += 1
        if self.reference_every and (self._online_steps - 1) % self.reference_every == 0:
            ref = on.step_reference(xi, (k, c.level))
            tau_ref = ref.tau
            decision["tau_reference"] = tau_ref
            decision["reference_gap"] = np.array([float(np.max(np.abs(tau - tau_ref)))])
        stats = SolverStats("sos-fast", st.status, st.iterations, st.solve_s, st.objective)
        return StepResult(u=tau, mode=Mode.ONLINE_QP, stats=stats, membership=mem,
                          decision=decision)


SosPrepared = Prepared[SosSpec, SosDesign, SosLoopController]


class SosSchedule(RequestedChanges):
    """The requested scenario changes under the SOS admission test: a change to i' at t is
    admissible when z(t) lies in an admissible set (`best_claim`: a set whose route to its
    T_0 clears O_i') of some family, for every robot (`RequestedChanges` for what happens
    otherwise)."""

    def __init__(self, prep: SosPrepared) -> None:
        from oatrace.controllers.sos.online import OnlineWeights, SosOnline

        spec = prep.cfg.spec
        super().__init__(spec.world.scenarios[0], spec.schedule, spec.assumption2)
        self.routes = prep.design.routes
        w = OnlineWeights()  # only the levels are used
        self.onlines = {n: SosOnline(f, spec.model, w) for n, f in prep.design.families.items()}

    def _claims(self, new: int, states: Mapping[str, FloatArray]) -> list[Claim | None]:
        return [best_claim(self.onlines, self.routes, recast_to_vform(z), new)
                for z in states.values()]

    def admission(self, new: int, states: Mapping[str, FloatArray]) -> tuple[float, float, str]:
        """(0 (no separate position test: an admissible set is clear of O_new), the worst
        robot's level in its nearest admissible set (inf: none), that set's name)."""
        cl = self._claims(new, states)
        worst = max(cl, key=lambda c: math.inf if c is None else c.level)
        if worst is None:
            return 0.0, math.inf, "no set"
        return 0.0, worst.level, f"{worst.family}_{worst.k}"

    def admission_text(self, new: int, states: Mapping[str, FloatArray]) -> tuple[bool, str]:
        cl = self._claims(new, states)
        ok = all(c is not None and c.admissible for c in cl)
        _, level, near = self.admission(new, states)
        return ok, (f"z(t) level {level:.4g} in {near} (<= 1 in a set whose route to T_0 "
                    f"clears O{new}: admissible)")


def recorded_family(msgs: Sequence[SetMessage], name: str = SET_FAMILY) -> list[SosSet]:
    """The chain [T_0, ..., T_n] of family ``name`` rebuilt from its recorded
    `PolynomialSet` messages (as ``oatrace.trace.sos_chain_messages`` wrote them). Raises
    OatraceError (one line) on a set of another kind, a missing index or missing data."""
    from oatrace.controllers.sos.moving import recorded_set
    from oatrace.trace import ONE_STEP_KIND, TERMINAL_KIND, PolynomialSet

    by_k: dict[int, PolynomialSet] = {}
    for msg in msgs:
        if not isinstance(msg, PolynomialSet):
            raise OatraceError(f"recorded set {msg.family}[{msg.index}] is a "
                               f"{type(msg).__name__}: an SOS chain is made of PolynomialSets")
        by_k[msg.index] = msg
    if not by_k or sorted(by_k) != list(range(len(by_k))):
        raise OatraceError(f"the recorded chain /sets/{name} is not the sets 0..n once "
                           f"each (indices {sorted(by_k)[:5]}...)")
    out: list[SosSet] = []
    for k in range(len(by_k)):
        msg = by_k[k]
        kind = TERMINAL_KIND if k == 0 else ONE_STEP_KIND
        cd = next((c for c in msg.certificates if c.kind == kind), None)
        if cd is None:
            raise OatraceError(f"recorded set {name}[{k}] has no {kind} data")
        try:
            out.append(recorded_set(k, cd.data, [(g.name, g.basis, g.gram) for g in msg.sos]))
        except KeyError as e:
            raise OatraceError(f"recorded set {name}[{k}] lacks {e.args[0]}") from None
        except ValueError as e:
            raise OatraceError(f"recorded set {name}[{k}]: {e}".splitlines()[0]) from None
    return out


def start_family(spec: SosSpec) -> str:
    """The family the robot starts on: the first scenario family of the scenario in force
    at t = 0 (world.scenarios[0]), else the first guide."""
    first = spec.world.scenarios[0]
    g = next((g for g in spec.families.guides if g.kind == "scenario" and g.scenario == first),
             spec.families.guides[0])
    return g.name


def start_state(prep: SosPrepared) -> FloatArray:
    """z(0) (8,): at rest on world.start, heading that of the start family's last set's
    centre (`start_family`)."""
    c = prep.design.families[start_family(prep.cfg.spec)][-1].centre
    th = math.atan2(float(c[2]), float(c[3]))
    p = prep.cfg.spec.world.start
    return plant_to_recast(np.array([p[0], p[1], th, 0.0, 0.0, 0.0]))


def _design_one(job: tuple[DynamicUnicycle, Any]) -> list[SosSet]:
    """One family (`design_family`), as an executor job (module-level: picklable)."""
    from oatrace.controllers.sos.experiment import design_family

    return design_family(job[0], job[1])


@dataclass(frozen=True)
class SosFamily:
    """Hooks of ``sos`` (design: the seam's families)."""

    name: str = NAME
    per_step: tuple[str, ...] = ()

    def parse(self, raw: dict[str, Any], origin: str) -> SosSpec:
        return parse(raw, origin)

    def prepare(self, cfg: ExperimentConfig[SosSpec], *, progress: Progress | None,
                executor: Executor | None) -> SosDesign:
        """``design_family(model, spec)`` for every guide -- serial inside a family (set k
        needs T_{k-1}), families side by side on ``executor`` (default: a process pool of
        ``[families] workers``) -- every set accepted with the families' back-off
        (``oatrace.trace.backoff_problem``): a set whose recorded certificate might not
        re-check is a DesignError (one line), not a run whose chain certificates fail."""
        from oatrace.controllers.sos.experiment import design_family
        from oatrace.core import DesignError
        from oatrace.sim.parallel import executor_for
        from oatrace.trace import backoff_problem

        t0 = time.perf_counter()
        specs = family_specs(cfg.spec)
        model = cfg.spec.model
        ex = executor if executor is not None else executor_for(cfg.spec.families.workers)
        fams: dict[str, list[SosSet]] = {}
        if ex.workers <= 1 or len(specs) == 1:
            for name, fs in specs.items():
                def on_set(done: int, total: int, name: str = name) -> None:
                    if progress is not None:
                        progress(done, total, f"SOS sets {name}")

                fams[name] = design_family(model, fs, on_set=on_set)
        else:
            for j, (name, fam) in enumerate(zip(specs, ex.map(
                    _design_one, [(model, fs) for fs in specs.values()]), strict=True)):
                fams[name] = fam
                if progress is not None:
                    progress(j + 1, len(specs), "SOS families")
        for name, fam in fams.items():
            why = next((w for w in map(backoff_problem, fam) if w), "")
            if why:
                raise DesignError(f"family {name}'s {why}")
        return design(cfg, fams, time.perf_counter() - t0)

    def from_recorded(self, cfg: ExperimentConfig[SosSpec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> SosDesign:
        """The recorded chains (``oatrace reproduce``), nothing redesigned: every set from
        its ``sos_terminal`` / ``sos_one_step`` data and Gram certificates."""
        del models
        return design(cfg, {g.name: recorded_family(sets.get(g.name, ()), g.name)
                            for g in cfg.spec.families.guides})

    def controllers(self, prep: SosPrepared, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, SosLoopController]:
        c = prep.cfg.spec.controller
        d = prep.design
        return {r: SosLoopController(d.families, d.routes, prep.cfg.spec.model, c.alpha,
                                     c.beta, c.reference_every, fail_at_steps) for r in robots}

    def plant(self, prep: SosPrepared, robot: str) -> RecastPlant:
        del robot
        return RecastPlant(prep.cfg.spec.model, start_state(prep))

    def meta_extra(self, prep: SosPrepared) -> dict[str, str]:
        """Metadata the sos certificates read: the families (``sos.families``, per family
        ``sos.sets.<name>`` = n, ``sos.kind.<name>``, ``sos.scenario.<name>``), the
        tolerances."""
        ck = prep.cfg.spec.check
        meta = {"sos.families": ",".join(prep.design.families), "sos.centres": "moving",
                "sos.residual_tol": repr(ck.residual_tol),
                "sos.reference_tol": repr(ck.reference_tol)}
        for g in prep.cfg.spec.families.guides:
            meta[f"sos.sets.{g.name}"] = str(len(prep.design.families[g.name]) - 1)
            meta[f"sos.kind.{g.name}"] = g.kind
            meta[f"sos.scenario.{g.name}"] = str(g.scenario)
        return meta

    def params(self, prep: SosPrepared, robots: Sequence[str]) -> list[Message]:
        """ModelInfo (recast state, torque box, online cost), World, the sets, the design
        event."""
        from oatrace.trace import sos_chain_messages

        spec = prep.cfg.spec
        m, w = spec.model, spec.world
        info = ModelInfo(
            robot=ROBOT, name="dynamic_unicycle", state_names=RECAST_STATE, input_names=INPUTS,
            dt=m.dt, u_lower=m.u_lower, u_upper=m.u_upper, state_H=np.zeros((0, 8)),
            state_g=np.zeros(0), position_index=(0, 1), radius=w.robot_radius,
            params=SetTheoreticParams(cost=OnlineCost(R_u=np.eye(2), alpha=spec.controller.alpha,
                                                      beta=spec.controller.beta)))
        world = World(lower=w.env_lo, upper=w.env_hi,
                      obstacles=tuple(Obstacle(scenario=o.scenario, name=o.name, H=o.H, g=o.g)
                                      for o in w.obstacles),
                      scenarios=w.scenarios, robot_radius=w.robot_radius,
                      start=w.start, goal=w.goal)
        sets: list[Message] = []
        specs = family_specs(spec)
        for g in spec.families.guides:
            opts = specs[g.name].options  # what the family was designed with
            fam: list[Any] = list(prep.design.families[g.name])
            sets += [replace(s, scenario=g.scenario) for s in sos_chain_messages(
                fam, m, shrink=opts.shrink, caps=opts.caps, margin_cap=opts.margin_cap,
                family=g.name)]
        sizes = ", ".join(f"{n} {len(f)}" for n, f in prep.design.families.items())
        routes = "; ".join(f"{n}: " + ", ".join(f"O{i} k <= {K}" for i, K in r.items())
                           for n, r in prep.design.routes.items())
        return [*(replace(info, robot=r) for r in robots), world, *sets,
                Event(t_ns=0, level="info", kind="design",
                      text=f"{prep.design.n_sets} SOS sets ({sizes}); admissible routes "
                           f"({routes})")]

    def schedule(self, prep: SosPrepared) -> SosSchedule:
        return SosSchedule(prep)

    def step_messages(self, prep: SosPrepared, step: RobotStep[SosLoopController]
                      ) -> StepOutput:
        res, r, t_ns = step.result, step.robot, step.t_ns
        m = prep.cfg.spec.model
        mem = res.membership
        msgs: list[Message] = [
            ControllerStep(t_ns=t_ns, robot=r, mode=res.mode,
                           family=mem.family if mem else "", k=mem.k if mem else -1,
                           target_family=mem.target_family if mem else "",
                           target_k=mem.target_k if mem else -1, stats=res.stats,
                           decision=res.decision, fallback=res.fallback,
                           scenario=step.scenario),
            Input(t_ns=t_ns, robot=r, u=res.u, lower=m.u_lower, upper=m.u_upper),
        ]
        if res.fallback:
            msgs.append(Event(t_ns=t_ns, level="error", kind="fallback",
                              text="state outside every admissible set; rest law applied"))
        arrived = None
        if mem is not None and mem.k == 0:
            arrived = Event(t_ns=t_ns, level="info", kind="terminal_set",
                            text=f"entered T^{mem.family}_0 at t={step.t:g} s")
        return StepOutput(tuple(msgs), arrived)

    def end_messages(self, prep: SosPrepared, robot: str, t_ns: int,
                     z: FloatArray) -> list[Message]:
        del prep
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: SosPrepared, finals: Mapping[str, FloatArray]) -> str:
        g = prep.cfg.spec.world.goal
        d = max(float(np.hypot(*(z[:2] - g))) for z in finals.values())
        return f"; final distance to the goal {d:.4g} m"

    def design_summary(self, prep: SosPrepared) -> tuple[int, float]:
        return prep.design.n_sets, prep.design.design_s


SOS = SosFamily()
"""The ``sos`` family."""

__all__ = ["SOS", "SosFamily", "SosSpec", "best_claim", "parse", "rest_law", "route_limits"]
