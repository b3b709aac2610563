"""Sim plugin ``settheoretic-switching``: the set-theoretic MPC under switching obstacle
scenarios (seed 000 §4.3 and the on-line Steps 1-15 of §5.3), planar double integrator.

TOML tables beyond the LTI ones (`parse_lti`):

* ``[families]``: ``ring_offset`` [m] (loop of the obstacle families), ``workers`` (process
  pool size of the offline design; 1 = serial), ``guides = {"<i>" = [[x, y], ...]}`` (optional
  guide polyline start -> goal of scenario i's sequence), and ``[families.scenario]``,
  ``[families.obstacle]``, ``[families.switch]``: `SetTheoreticConfig` overrides per kind.
* ``[switching]``: ``graph = [[i, i'], ...]`` the admissible switches (Definitions 6-7),
  ``schedule = [{t = 56.0, scenario = 2}, ...]`` the requested changes, and
  ``assumption2 = "defer" | "refuse"``.

Assumption 2 (a change only happens when the robot is at least d from the new obstacles,
d recorded as ``controller.assumption2_d``) is enforced by the schedule: a requested change
whose condition fails is DEFERRED to the first later sample where it holds, with a warning
event ``scenario_deferred`` (default), or REFUSED: the run stops with a one-line error.
A schedule step that is not an edge of the graph is a config error.

Recorded for the checker (ModelInfo.extra): ``controller.eps`` (37), ``controller.eps_d``,
``controller.eps_D`` (39)-(40), ``controller.assumption2_d``, ``controller.graph`` (|E|, 2),
``controller.family.<name>`` = [kind code (0 scenario, 1 obstacle, 2 switch), scenario, j],
``controller.ring.<name>`` = [d_ij, D_ij], ``controller.unnested.<name>`` = the indices k
whose one-step set was designed without T_{k-1} in T_k (nesting infeasible there).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from oatrace.core import ConfigError, Mode, OatraceError, to_ns
from oatrace.sim._lti import _world, build_model
from oatrace.sim.experiment import (
    ExperimentConfig,
    ModelConfig,
    WorldConfig,
    check_keys,
    parse_lti,
)
from oatrace.sim.loop import (
    ROBOT,
    Prepared,
    Progress,
    RunSummary,
    designed_sets,
    disturbance,
    end_messages,
    linear_model_info,
    run_meta,
    set_message,
    step_messages,
)
from oatrace.trace import (
    EllipsoidSet,
    Event,
    ModelInfo,
    Recorder,
    ScenarioChange,
    State,
)

_KINDS = ("scenario", "obstacle", "switch")
TABLES = ("families", "switching")
"""Top-level tables read beyond the LTI ones."""
FAMILIES_KEYS = ("ring_offset", "workers", "guides", *_KINDS)
SWITCHING_KEYS = ("graph", "schedule", "assumption2")


class Assumption2Error(OatraceError):
    """A scheduled scenario change breaks Assumption 2 and the schedule refuses it."""


@dataclass(frozen=True)
class SwitchingSpec:
    """What the switching plugin reads: the LTI tables plus ``[families]``, ``[switching]``."""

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
    """"defer" or "refuse" a change that breaks Assumption 2."""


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
    sw = raw.get("switching")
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
    prev_t, cur = -1.0, lti.world.scenarios[0]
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
    if a2 not in ("defer", "refuse"):
        raise ConfigError(f"switching.assumption2 must be 'defer' or 'refuse', got {a2!r}")
    return SwitchingSpec(
        model=lti.model, world=lti.world, controller_params=lti.controller_params,
        family_params=params, ring_offset=float(ring), workers=workers, guides=guides,
        graph=tuple(graph),
        schedule=tuple(sched), assumption2=a2,
    )  # fmt: skip


def _configs(cfg: ExperimentConfig) -> tuple[Any, dict[Any, Any]]:
    from oatrace.controllers.settheoretic import SetTheoreticConfig
    from oatrace.controllers.settheoretic.families import FamilyKind

    base = SetTheoreticConfig.from_dict(cfg.controller_params)
    per = {
        FamilyKind(k): SetTheoreticConfig.from_dict({**cfg.controller_params, **v})
        for k, v in cfg.spec.family_params.items()
    }
    return base, per


def _scenarios(cfg: ExperimentConfig) -> list[Any]:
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


def prepare(
    cfg: ExperimentConfig, *, progress: Progress | None = None, workers: int | None = None
) -> Prepared:
    """Build the model and every family (FCP, a progress bar); nothing is written."""
    from oatrace.controllers.settheoretic.families import build_families

    model = build_model(cfg)
    base, per = _configs(cfg)
    w = cfg.world
    fams = build_families(
        model, goal=w.goal, start=w.start, scenarios=_scenarios(cfg), graph=cfg.spec.graph,
        env_lo=w.env_lo, env_hi=w.env_hi, robot_radius=w.robot_radius, cfg=per,
        ring_offset=cfg.spec.ring_offset, workers=workers or cfg.spec.workers, progress=progress,
        guides=cfg.spec.guides,
    )  # fmt: skip
    return Prepared(cfg=cfg, model=model, ccfg=base, design=fams, scenario=w.scenarios[0])


def families_from_sets(cfg: ExperimentConfig, sets: dict[str, list[EllipsoidSet]],
                       extra: dict[str, Any]) -> Prepared:
    """A `Prepared` rebuilt from recorded sets and ModelInfo.extra (reuse a committed design
    without recomputing it, e.g. for sweeps over switching times)."""
    from oatrace.controllers.settheoretic import Design
    from oatrace.controllers.settheoretic.families import Families, FamilyKind

    model = build_model(cfg)
    base, _ = _configs(cfg)
    kinds = {0: FamilyKind.SCENARIO, 1: FamilyKind.OBSTACLE, 2: FamilyKind.SWITCH}
    designs, kind, scen, obst, eq = {}, {}, {}, {}, {}
    names = sorted(k[len("controller.family."):] for k in extra if k.startswith(
        "controller.family."))
    order = {FamilyKind.SCENARIO: 0, FamilyKind.OBSTACLE: 1, FamilyKind.SWITCH: 2}
    names.sort(key=lambda f: (order[kinds[int(np.ravel(extra[f"controller.family.{f}"])[0])]], f))
    for f in names:
        code, i, j = (int(v) for v in np.ravel(extra[f"controller.family.{f}"]))
        ds = designed_sets(sets[f])
        ir = tuple(s.index for s in ds if s.local_gain)
        un = tuple(int(v) for v in np.ravel(extra.get(f"controller.unnested.{f}", [])))
        designs[f] = Design(sets=ds, family=f, ir=ir, guide_path=np.zeros((0, 2)),
                            n_segments=len(ir), n_unnested=len(un), unnested=un)
        kind[f], scen[f], obst[f], eq[f] = kinds[code], i, j, ds[0].center
    g = np.asarray(extra["controller.graph"]).reshape(-1, 2)
    fams = Families(
        designs=designs, kind=kind, scenario=scen, obstacle=obst, equilibria=eq,
        graph=tuple((int(a), int(b)) for a, b in g),
        eps=float(np.ravel(extra["controller.eps"])[0]),
        d=float(np.ravel(extra["controller.eps_d"])[0]),
        D=float(np.ravel(extra["controller.eps_D"])[0]),
    )  # fmt: skip
    return Prepared(cfg=cfg, model=model, ccfg=base, design=fams, scenario=cfg.world.scenarios[0])


def from_recorded(cfg: ExperimentConfig, sets: dict[str, list[EllipsoidSet]],
                  models: dict[str, ModelInfo]) -> Prepared:
    """The recorded families as a `Prepared` (``oatrace reproduce``)."""
    return families_from_sets(cfg, sets, models[ROBOT].extra)


def _a2_slack(p: np.ndarray, obstacles: list[Any], d: float) -> float:
    """min over obstacles of max_i (h_i p - g_i)/||h_i|| - d: >= 0 iff p is outside every
    obstacle inflated by d (Assumption 2, {H p <= g + d} with unit rows)."""
    worst = np.inf
    for o in obstacles:
        nrm = np.linalg.norm(o.H, axis=1)
        worst = min(worst, float(np.max((o.H @ p - o.g) / nrm)) - d)
    return worst


def run(
    prep: Prepared,
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Run the closed loop (Steps 1-15) with the scenario schedule, writing every message."""
    from oatrace.controllers.settheoretic.switching import SwitchingController

    cfg, model, ccfg, fams = prep.cfg, prep.model, prep.ccfg, prep.design
    seed = cfg.seed if seed is None else seed
    w = cfg.world
    spec = cfg.spec
    from oatrace.trace import (
        OnlineCost,
        ScenarioEdge,
        SetFamily,
        SetTheoreticParams,
        SwitchingParams,
    )

    params = SetTheoreticParams(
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
    recorder.open(run_meta(cfg, seed, dt=model.dt))
    recorder.write(linear_model_info(model, params, radius=w.robot_radius))
    recorder.write(_world(cfg))
    for dz in fams.designs.values():
        for s in dz.sets:
            recorder.write(set_message(s))
    scenario = prep.scenario
    recorder.write(ScenarioChange(t_ns=0, scenario=scenario, previous=-1))
    sizes = ", ".join(f"{f} {len(d.sets)}" for f, d in fams.designs.items())
    recorder.write(Event(
        t_ns=0, level="info", kind="design",
        text=f"{fams.n_sets} sets: {sizes}; eps = {fams.eps:.4g} m (d = {fams.d:.4g}, "
             f"D = {fams.D:.4g}); (37) {'binding' if fams.eps_binding else 'inactive'}",
    ))  # fmt: skip

    ctrl = SwitchingController(fams, model, ccfg, fail_at_steps=fail_at_steps)
    ctrl.reset(w.start, seed=seed)
    rng = np.random.default_rng(seed)
    z = np.array(w.start, dtype=float)
    n_steps = int(round(cfg.sim.duration_s / model.dt))
    hold = int(round(cfg.sim.hold_s / model.dt))
    pending = list(spec.schedule)
    deferred_logged: set[int] = set()
    seq_names = {f for f in fams.designs if fams.kind[f].code == 0}
    reached: int | None = None
    fallbacks = 0
    i = 0
    for i in range(n_steps):
        t = i * model.dt
        t_ns = to_ns(t)
        while pending and pending[0][0] <= t + 1e-9:
            t_req, new = pending[0]
            obs = [o for o in w.obstacles if o.scenario == new]
            slack = _a2_slack(z[list(model.position_index)], obs, fams.d)
            if slack >= 0:
                recorder.write(ScenarioChange(t_ns=t_ns, scenario=new, previous=scenario))
                recorder.write(Event(
                    t_ns=t_ns, level="info", kind="scenario_change",
                    text=f"O{scenario} -> O{new} (requested at t={t_req:g} s; robot "
                         f"{slack + fams.d:.3g} m from the new obstacles >= d = {fams.d:.3g})",
                ))  # fmt: skip
                scenario = new
                pending.pop(0)
                continue
            if spec.assumption2 == "refuse":
                raise Assumption2Error(
                    f"scheduled change O{scenario} -> O{new} at t={t:g} s breaks Assumption 2: "
                    f"the robot is {slack + fams.d:.3g} m from the new obstacles (< d = "
                    f"{fams.d:.3g} m)"
                )
            if len(pending) not in deferred_logged:
                deferred_logged.add(len(pending))
                recorder.write(Event(
                    t_ns=t_ns, level="warning", kind="scenario_deferred",
                    text=f"O{scenario} -> O{new} requested at t={t_req:g} s deferred: robot "
                         f"{slack + fams.d:.3g} m from the new obstacles (< d = {fams.d:.3g})",
                ))  # fmt: skip
            break
        recorder.write(State(t_ns=t_ns, robot=ROBOT, z=z.copy()))
        res = ctrl.step(t, z, scenario)
        mem = res.membership
        for msg in step_messages(t_ns, res, model, int(ctrl.curr)):
            recorder.write(msg)
        fallbacks += res.fallback
        if (reached is None and mem is not None and mem.k == 0 and mem.family in seq_names
                and res.mode is Mode.LOCAL_GAIN and not pending):
            reached = i
            recorder.write(Event(t_ns=t_ns, level="info", kind="terminal_set",
                                 text=f"entered T^{mem.family}_0 at t={t:g} s"))
        if progress is not None:
            progress(i + 1, n_steps, "run")
        wk = disturbance(rng, model, cfg.sim.disturbance)
        z = model.step(z, res.u, wk)
        if reached is not None and hold > 0 and i - reached >= hold:
            break
    t_end = (i + 1) * model.dt
    for msg in end_messages(t_end, z, i + 1):
        recorder.write(msg)
    return RunSummary(
        steps=i + 1,
        final_t=t_end,
        reached_terminal_at=None if reached is None else reached * model.dt,
        fallbacks=fallbacks,
        n_sets=fams.n_sets,
        design_time_s=float(fams.timings.get("total_s", 0.0)),
    )
