"""Family ``settheoretic-switching``: the set-theoretic MPC under switching obstacle
scenarios (seed 000 §4.3 and the on-line Steps 1-15 of §5.3), planar double integrator.

TOML tables beyond the LTI ones (`parse_lti`):

* ``[families]``: ``ring_offset`` [m] (loop of the obstacle families), ``workers`` (the
  default executor of the offline design: a process pool of that size; 1 = serial),
  ``guides = {"<i>" = [[x, y], ...]}`` (optional guide polyline start -> goal of scenario
  i's sequence), and ``[families.scenario]``,
  ``[families.obstacle]``, ``[families.switch]``: `SetTheoreticConfig` overrides per kind.
* ``[switching]``: ``graph = [[i, i'], ...]`` the admissible switches (Definitions 6-7),
  ``schedule = [{t = 56.0, scenario = 2}, ...]`` the requested changes, and
  ``assumption2 = "defer" | "refuse" | "force"``.

The admission test (`SwitchingSchedule`): a change i -> i' is admissible when the robot is
at least d from the new obstacles (the paper's Assumption 2, d recorded as
``assumption2_d``) AND its full state lies in a set of a family of i' (full-state
Assumption 2, what Proposition 4 needs for a second-order model). A requested change that
fails it is DEFERRED to the first later sample where it holds, with a warning event
``scenario_deferred`` (default), REFUSED (the run stops with a one-line error) or FORCED
(made anyway and recorded as ``scenario_inadmissible``: a study of the paper's rule; the
checker's ``switching_admissible`` flags it). A schedule step that is not an edge of the
graph is a config error.

Recorded for the checker (`SwitchingParams` in the ModelInfo's `SetTheoreticParams`): eps
(37), d and D (39)-(40), the Assumption-2 distance, the graph G, and per family its kind
(scenario / obstacle / switch), scenario i, obstacle j, ring d_ij, D_ij and the indices k
whose one-step set was designed without T_{k-1} in T_k (nesting infeasible there).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import ConfigError, Executor, FloatArray, Mode, OatraceError, to_ns
from oatrace.sim._lti import build_model, linear_plant, linear_step_output, model_messages
from oatrace.sim.experiment import (
    ExperimentConfig,
    ModelConfig,
    WorldConfig,
    check_keys,
    parse_lti,
)
from oatrace.sim.family import Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import designed_sets, set_message
from oatrace.sim.parallel import executor_for
from oatrace.trace import (
    FAMILY_KINDS,
    Event,
    Message,
    ModelInfo,
    OnlineCost,
    ScenarioChange,
    ScenarioEdge,
    SetFamily,
    SetMessage,
    SetTheoreticParams,
    State,
    SwitchingParams,
)

if TYPE_CHECKING:
    from oatrace.controllers.settheoretic import SetTheoreticConfig
    from oatrace.controllers.settheoretic.families import Families
    from oatrace.controllers.settheoretic.switching import SwitchingController
    from oatrace.sim._lti import LinearPlant

_KINDS = ("scenario", "obstacle", "switch")
TABLES = ("families", "switching")
"""Top-level tables read beyond the LTI ones."""
FAMILIES_KEYS = ("ring_offset", "workers", "guides", *_KINDS)
SWITCHING_KEYS = ("graph", "schedule", "assumption2")


class Assumption2Error(OatraceError):
    """A scheduled scenario change breaks Assumption 2 and the schedule refuses it."""


@dataclass(frozen=True)
class SwitchingSpec:
    """What the switching family reads: the LTI tables plus ``[families]``, ``[switching]``."""

    model: ModelConfig
    world: WorldConfig
    controller_params: dict[str, Any]
    family_params: dict[str, dict[str, Any]]
    """Per family kind ("scenario", "obstacle", "switch"): overrides of [controller]."""
    ring_offset: float
    """Distance [m] of the obstacle families' guide loop from their obstacle (> radius)."""
    workers: int
    """Process-pool size of the offline design (1: serial)."""
    guides: dict[int, Any]
    """Optional guide polyline (N, 2) start -> goal of a scenario's sequence."""
    graph: tuple[tuple[int, int], ...]
    """Admissible switches i -> i' (Definitions 6-7)."""
    schedule: tuple[tuple[float, int], ...]
    """Requested scenario changes (t [s], new scenario), increasing in t."""
    assumption2: str
    """"defer", "refuse" or "force" a change that fails the admission test."""
    robots: tuple[str, ...] = ("robot0",)
    """Robot ids; each starts at ``world.start`` with its own controller."""


def parse_switching(sw: Any, scenarios: Sequence[int]
                    ) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[float, int], ...], str]:
    """``[switching]`` -> (graph, schedule, assumption2) (module docstring); the first of
    ``scenarios`` is in force at t = 0. One ConfigError line on bad input."""
    scen = set(scenarios)
    if not isinstance(sw, dict):
        raise ConfigError("missing [switching] table (graph, schedule)")
    check_keys("[switching]", sw, SWITCHING_KEYS)
    graph = []
    for e in sw.get("graph", []):
        if not isinstance(e, list) or len(e) != 2 or not all(isinstance(v, int) for v in e):
            raise ConfigError(f"switching.graph entries must be [i, j] scenario ids, got {e!r}")
        if not set(e) <= scen or e[0] == e[1]:
            raise ConfigError(f"switching.graph edge {e} must join two different scenarios "
                              f"of world.scenarios {sorted(scen)}")
        graph.append((int(e[0]), int(e[1])))
    if not graph:
        raise ConfigError("switching.graph must list at least one admissible switch")
    sched = []
    prev_t, cur = -1.0, scenarios[0]
    schedule = sw.get("schedule", [])
    if not isinstance(schedule, list):
        raise ConfigError("switching.schedule must be a list [{t = .., scenario = ..}, ...]")
    for i, s in enumerate(schedule):
        check_keys(f"[switching.schedule[{i}]]", s, ("t", "scenario"))
        if set(s) != {"t", "scenario"}:
            raise ConfigError(f"switching.schedule[{i}] must be {{t = .., scenario = ..}}")
        t, new = s["t"], s["scenario"]
        if not isinstance(t, int | float) or t <= prev_t or t < 0:
            raise ConfigError(f"switching.schedule[{i}].t must increase and be >= 0, got {t!r}")
        if (cur, new) not in graph:
            raise ConfigError(f"switching.schedule[{i}]: {cur} -> {new} at t={t:g} s is not an "
                              f"admissible switch of switching.graph {graph}")
        sched.append((float(t), int(new)))
        prev_t, cur = float(t), int(new)
    a2 = sw.get("assumption2", "defer")
    if a2 not in ("defer", "refuse", "force"):
        raise ConfigError(f"switching.assumption2 must be 'defer', 'refuse' or 'force', "
                          f"got {a2!r}")
    return tuple(graph), tuple(sched), a2


def parse(raw: dict[str, Any], origin: str) -> SwitchingSpec:
    from oatrace.controllers.settheoretic.config import SetTheoreticConfig

    lti = parse_lti(raw, TABLES)
    scen = set(lti.world.scenarios)
    fam = check_keys("[families]", raw.get("families", {}), FAMILIES_KEYS)
    known = [f.name for f in fields(SetTheoreticConfig)]
    params = {k: dict(check_keys(f"[families.{k}]", fam.get(k, {}), known)) for k in _KINDS}
    for k in _KINDS:  # validate now: one clear line before anything runs
        SetTheoreticConfig.from_dict({**lti.controller_params, **params[k]})
    ring = fam.get("ring_offset", 1.0)
    if not isinstance(ring, int | float) or ring <= lti.world.robot_radius:
        raise ConfigError(
            f"families.ring_offset must exceed world.robot_radius "
            f"{lti.world.robot_radius:g}, got {ring!r}"
        )
    guides: dict[int, np.ndarray] = {}
    guide_tab = check_keys("[families.guides]", fam.get("guides", {}),
                           [str(s) for s in lti.world.scenarios])
    for key, pts in guide_tab.items():
        try:
            i = int(key)
        except ValueError:
            raise ConfigError(f"families.guides keys must be scenario ids, got {key!r}") from None
        if i not in scen:
            raise ConfigError(f"families.guides.{key}: not a scenario of world.scenarios")
        g = np.asarray(pts, dtype=float)
        if g.ndim != 2 or g.shape[1] != 2 or len(g) < 2:
            raise ConfigError(f"families.guides.{key} must be a list of [x, y] points")
        if np.linalg.norm(g[0] - lti.world.start[:2]) > 1e-9 or np.linalg.norm(
                g[-1] - lti.world.goal[:2]) > 1e-9:
            raise ConfigError(f"families.guides.{key} must run from world.start to world.goal")
        guides[i] = g
    workers = fam.get("workers", 1)
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"families.workers must be an integer >= 1, got {workers!r}")
    graph, sched, a2 = parse_switching(raw.get("switching"), lti.world.scenarios)
    return SwitchingSpec(
        model=lti.model, world=lti.world, controller_params=lti.controller_params,
        family_params=params, ring_offset=float(ring), workers=workers, guides=guides,
        graph=tuple(graph),
        schedule=tuple(sched), assumption2=a2,
    )  # fmt: skip


def _configs(cfg: ExperimentConfig[SwitchingSpec]) -> tuple[Any, dict[Any, Any]]:
    from oatrace.controllers.settheoretic import SetTheoreticConfig
    from oatrace.controllers.settheoretic.families import FamilyKind

    base = SetTheoreticConfig.from_dict(cfg.controller_params)
    per = {
        FamilyKind(k): SetTheoreticConfig.from_dict({**cfg.controller_params, **v})
        for k, v in cfg.spec.family_params.items()
    }
    return base, per


def _scenarios(cfg: ExperimentConfig[SwitchingSpec]) -> list[Any]:
    from oatrace.controllers.settheoretic.families import ScenarioObstacles

    w = cfg.world
    return [
        ScenarioObstacles(
            i,
            tuple(o.name for o in w.obstacles if o.scenario == i),
            tuple(o.polytope for o in w.obstacles if o.scenario == i),
        )
        for i in w.scenarios
    ]


def families_from_sets(cfg: ExperimentConfig[SwitchingSpec],
                       sets: Mapping[str, Sequence[SetMessage]],
                       sw: SwitchingParams) -> Prepared[SwitchingSpec, Families,
                                                        SwitchingController]:
    """A `Prepared` rebuilt from recorded sets and the recorded `SwitchingParams` (reuse a
    committed design without recomputing it, e.g. for sweeps over switching times)."""
    from oatrace.controllers.settheoretic import Design
    from oatrace.controllers.settheoretic.families import Families, FamilyKind

    recorded = sorted(sw.families, key=lambda f: (FAMILY_KINDS.index(f.kind), f.name))
    designs, kind, scen, obst, eq = {}, {}, {}, {}, {}
    for f in recorded:
        ds = designed_sets(sets[f.name])
        ir = tuple(s.index for s in ds if s.local_gain)
        designs[f.name] = Design(sets=ds, family=f.name, ir=ir, guide_path=np.zeros((0, 2)),
                                 n_segments=len(ir), n_unnested=len(f.unnested),
                                 unnested=tuple(f.unnested))
        kind[f.name], scen[f.name], obst[f.name] = FamilyKind(f.kind), f.scenario, f.obstacle
        eq[f.name] = ds[0].center
    fams = Families(
        designs=designs, kind=kind, scenario=scen, obstacle=obst, equilibria=eq,
        graph=tuple((e.source, e.target) for e in sw.graph), eps=sw.eps, d=sw.d, D=sw.D,
    )  # fmt: skip
    return Prepared(cfg=cfg, design=fams, family=SWITCHING)


def _a2_slack(p: np.ndarray, obstacles: list[Any], d: float) -> float:
    """min over obstacles of max_i (h_i p - g_i)/||h_i|| - d: >= 0 iff p is outside every
    obstacle inflated by d (Assumption 2, {H p <= g + d} with unit rows)."""
    worst = np.inf
    for o in obstacles:
        nrm = np.linalg.norm(o.H, axis=1)
        worst = min(worst, float(np.max((o.H @ p - o.g) / nrm)) - d)
    return worst


def model_params(ccfg: SetTheoreticConfig, fams: Families) -> SetTheoreticParams:
    """The switching family's recorded parameters: online cost, eps / d / D, graph, families."""
    return SetTheoreticParams(
        cost=OnlineCost(R_u=np.asarray(ccfg.R_u, float), alpha=ccfg.alpha, beta=ccfg.beta),
        switching=SwitchingParams(
            eps=fams.eps, d=fams.d, D=fams.D, assumption2_d=fams.d,
            graph=tuple(ScenarioEdge(int(a), int(b)) for a, b in fams.graph),
            families=tuple(
                SetFamily(name=f, kind=fams.kind[f].value, scenario=fams.scenario[f],
                          obstacle=fams.obstacle[f], unnested=tuple(fams.designs[f].unnested),
                          d=fams.ring_d.get(f), D=fams.ring_D.get(f))
                for f in fams.designs
            ),
        ),
    )  # fmt: skip


class RequestedChanges:
    """The requested scenario changes of ``[switching] schedule``, under an admission test
    (the families' own: `admission_text`). An admissible change is made (a
    ``ScenarioChange`` and a ``scenario_change`` event with the test's numbers). An
    inadmissible one is, by ``assumption2``:

    * ``"defer"`` (default): the environment obeys Assumption 2 -- the change waits for the
      first later sample at which it is admissible (one ``scenario_deferred`` warning);
    * ``"refuse"``: the run stops with `Assumption2Error` (one line);
    * ``"force"``: the change is made anyway (to study what the paper's rule does): an
      ``scenario_inadmissible`` error event records the numbers; the checker's admission
      certificate is then violated.
    """

    def __init__(self, initial: int, requests: Sequence[tuple[float, int]],
                 assumption2: str) -> None:
        self.scenario = initial
        self.assumption2 = assumption2
        self._pending = list(requests)
        self._deferred_logged: set[int] = set()

    @property
    def pending(self) -> bool:
        return bool(self._pending)

    def admission_text(self, new: int, states: Mapping[str, FloatArray]) -> tuple[bool, str]:
        """(admissible, the test's numbers in words) of a change to scenario ``new``."""
        raise NotImplementedError

    def advance(self, t: float, states: Mapping[str, FloatArray]) -> list[Message]:
        t_ns = to_ns(t)
        out: list[Message] = []
        scenario = self.scenario
        while self._pending and self._pending[0][0] <= t + 1e-9:
            t_req, new = self._pending[0]
            ok, nums = self.admission_text(new, states)
            if ok or self.assumption2 == "force":
                out.append(ScenarioChange(t_ns=t_ns, scenario=new, previous=scenario))
                out.append(Event(
                    t_ns=t_ns, level="info" if ok else "error",
                    kind="scenario_change" if ok else "scenario_inadmissible",
                    text=f"O{scenario} -> O{new} (requested at t={t_req:g} s; "
                         f"{'admissible' if ok else 'INADMISSIBLE, forced'}: {nums})",
                ))  # fmt: skip
                scenario = new
                self._pending.pop(0)
                continue
            if self.assumption2 == "refuse":
                raise Assumption2Error(
                    f"scheduled change O{scenario} -> O{new} at t={t:g} s breaks Assumption 2: "
                    f"{nums}"
                )
            if len(self._pending) not in self._deferred_logged:
                self._deferred_logged.add(len(self._pending))
                out.append(Event(
                    t_ns=t_ns, level="warning", kind="scenario_deferred",
                    text=f"O{scenario} -> O{new} requested at t={t_req:g} s deferred: {nums}",
                ))  # fmt: skip
            break
        self.scenario = scenario
        return out


class SwitchingSchedule(RequestedChanges):
    """`RequestedChanges` of the LTI switching run. A change i -> i' due at or before t is
    ADMISSIBLE when, for every robot, (a) the position is at least d from the new obstacles
    (the paper's Assumption 2, (58), with d the design's (39)) and (b) the full state z(t)
    lies in the union of the families of i' (`Families.cover` level <= 1; full-state
    Assumption 2 of this reconstruction, the hypothesis Proposition 4's induction needs --
    README "Switching"). Under ``"force"`` the controller keeps the old scenario's
    families (Steps 1-2, curr := prec), recorded per step as the ControllerStep's scenario,
    and the checker's `switching_admissible` is violated.
    """

    def __init__(self, cfg: ExperimentConfig[SwitchingSpec], fams: Families) -> None:
        super().__init__(cfg.spec.world.scenarios[0], cfg.spec.schedule, cfg.spec.assumption2)
        self.cfg, self.fams = cfg, fams
        self.position_index = list(build_model(cfg).position_index)

    def admission(self, new: int, states: Mapping[str, FloatArray]) -> tuple[float, float, str]:
        """(position slack of (58) [m], worst full-state level over the robots, the set
        nearest the worst robot's state) of a change to scenario ``new``."""
        w, d = self.cfg.spec.world, self.fams.d
        obs = [o for o in w.obstacles if o.scenario == new]
        slack = min(_a2_slack(z[self.position_index], obs, d) for z in states.values())
        worst = max((self.fams.cover(z, new) for z in states.values()), key=lambda c: c[0])
        return slack, worst[0], f"T^{worst[1]}_{worst[2]}"

    def admission_text(self, new: int, states: Mapping[str, FloatArray]) -> tuple[bool, str]:
        d = self.fams.d
        slack, level, near = self.admission(new, states)
        return slack >= 0 and level <= 1.0, (
            f"robot {slack + d:.3g} m from the new obstacles (d = {d:.3g}); "
            f"z(t) level {level:.4g} in {near} (<= 1: in a family of O{new})")


def out_family(mem: Any) -> str:
    return f"T^{mem.family}_{mem.k}" if mem is not None else "no set"


SwitchingPrepared = Prepared["SwitchingSpec", "Families", "SwitchingController"]


@dataclass(frozen=True)
class SwitchingFamily:
    """Hooks of ``settheoretic-switching`` (design: the controllers' `Families`)."""

    name: str = "settheoretic-switching"
    per_step: tuple[str, ...] = ()

    def parse(self, raw: dict[str, Any], origin: str) -> SwitchingSpec:
        return parse(raw, origin)

    def prepare(self, cfg: ExperimentConfig[SwitchingSpec], *, progress: Progress | None,
                executor: Executor | None) -> Families:
        """Every family (FCP, a progress bar); executor: by default a process pool of
        ``[families] workers`` (serial for 1)."""
        from oatrace.controllers.settheoretic.families import build_families

        _, per = _configs(cfg)
        w = cfg.spec.world
        return build_families(
            build_model(cfg), goal=w.goal, start=w.start, scenarios=_scenarios(cfg),
            graph=cfg.spec.graph, env_lo=w.env_lo, env_hi=w.env_hi,
            robot_radius=w.robot_radius, cfg=per, ring_offset=cfg.spec.ring_offset,
            executor=executor if executor is not None else executor_for(cfg.spec.workers),
            progress=progress, guides=cfg.spec.guides,
        )  # fmt: skip

    def from_recorded(self, cfg: ExperimentConfig[SwitchingSpec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> Families:
        """The recorded families (``oatrace reproduce``), from the first robot's ModelInfo."""
        params = models[cfg.spec.robots[0]].params
        if not isinstance(params, SetTheoreticParams) or params.switching is None:
            raise OatraceError("the recording has no switching parameters (SwitchingParams)")
        return families_from_sets(cfg, sets, params.switching).design

    def controllers(self, prep: SwitchingPrepared, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, SwitchingController]:
        from oatrace.controllers.settheoretic.switching import SwitchingController

        model = build_model(prep.cfg)
        base, _ = _configs(prep.cfg)
        return {r: SwitchingController(prep.design, model, base, fail_at_steps=fail_at_steps)
                for r in robots}

    def plant(self, prep: SwitchingPrepared, robot: str) -> LinearPlant:
        del robot
        return linear_plant(prep.cfg)

    def params(self, prep: SwitchingPrepared, robots: Sequence[str]) -> list[Message]:
        """ModelInfo (`model_params`), World, every family's sets, the initial scenario and
        the design event."""
        fams = prep.design
        base, _ = _configs(prep.cfg)
        sizes = ", ".join(f"{f} {len(d.sets)}" for f, d in fams.designs.items())
        return [
            *model_messages(prep.cfg, model_params(base, fams), robots),
            *(set_message(s) for dz in fams.designs.values() for s in dz.sets),
            ScenarioChange(t_ns=0, scenario=prep.cfg.spec.world.scenarios[0], previous=-1),
            Event(
                t_ns=0, level="info", kind="design",
                text=f"{fams.n_sets} sets: {sizes}; eps = {fams.eps:.4g} m (d = {fams.d:.4g}, "
                     f"D = {fams.D:.4g}); (37) {'binding' if fams.eps_binding else 'inactive'}",
            ),
        ]  # fmt: skip

    def schedule(self, prep: SwitchingPrepared) -> SwitchingSchedule:
        return SwitchingSchedule(prep.cfg, prep.design)

    def step_messages(self, prep: SwitchingPrepared,
                      step: RobotStep[SwitchingController]) -> StepOutput:
        """Recorded scenario: the one whose families were used (``curr``). Arrived: the local
        gain of T_0 of a scenario sequence, once no requested change is pending."""
        fams, res = prep.design, step.result
        mem = res.membership
        ctrl = step.controller
        arrived = (mem is not None and mem.k == 0 and fams.kind[mem.family].value == "scenario"
                   and res.mode is Mode.LOCAL_GAIN and not step.pending)
        assert ctrl.curr is not None  # set by every step
        out = linear_step_output(step, ctrl.model, ctrl.curr, arrived,
                                 f"T^{mem.family if mem else ''}")
        if ctrl.kept_old_changed:
            ev = (Event(t_ns=step.t_ns, level="warning", kind="old_scenario_kept",
                        text=f"robot {step.robot}: z(t) in no set of the families of "
                             f"O{step.scenario} (told); Steps 1-2 keep O{ctrl.curr}'s "
                             f"families (curr := prec), not designed against the new "
                             f"obstacles")
                  if ctrl.kept_old else
                  Event(t_ns=step.t_ns, level="info", kind="scenario_joined",
                        text=f"robot {step.robot}: z(t) in {out_family(mem)}, a family of "
                             f"O{step.scenario}: curr = O{ctrl.curr}"))
            out = StepOutput((*out.messages, ev), out.arrived)
        return out

    def end_messages(self, prep: SwitchingPrepared, robot: str, t_ns: int,
                     z: FloatArray) -> list[Message]:
        del prep
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: SwitchingPrepared, finals: Mapping[str, FloatArray]) -> str:
        del prep, finals
        return ""

    def design_summary(self, prep: SwitchingPrepared) -> tuple[int, float]:
        return prep.design.n_sets, float(prep.design.timings.get("total_s", 0.0))


SWITCHING = SwitchingFamily()
"""The ``settheoretic-switching`` family."""
