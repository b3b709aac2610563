"""Sim plugin of the set-theoretic LTI controller (seed 000 section 4, one scenario).

Turns the controller's typed results into trace messages for a Recorder.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from oatrace.core import Mode, to_ns
from oatrace.models import LinearModel, double_integrator
from oatrace.sim.experiment import ExperimentConfig, LtiSpec, parse_lti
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
    Obstacle,
    Recorder,
    ScenarioChange,
    State,
    World,
)


def parse(raw: dict[str, Any], origin: str) -> LtiSpec:
    return parse_lti(raw)


def build_model(cfg: ExperimentConfig) -> LinearModel:
    m = cfg.model
    return double_integrator(dt=m.dt, a_max=m.a_max, v_max=m.v_max, w_bound=m.w_bound)


def _world(cfg: ExperimentConfig) -> World:
    w = cfg.world
    return World(
        lower=w.env_lo,
        upper=w.env_hi,
        obstacles=tuple(
            Obstacle(scenario=o.scenario, name=o.name, H=o.H, g=o.g) for o in w.obstacles
        ),
        scenarios=w.scenarios,
        robot_radius=w.robot_radius,
        start=w.start,
        goal=w.goal,
    )


def prepare(cfg: ExperimentConfig, *, progress: Progress | None = None) -> Prepared:
    """Build the model and run the controller's offline design (no output is written)."""
    from oatrace.controllers.settheoretic import SetTheoreticConfig
    from oatrace.controllers.settheoretic import design_kw as design

    model = build_model(cfg)
    ccfg = SetTheoreticConfig.from_dict(cfg.controller_params)
    w = cfg.world
    scenario = w.scenarios[0]
    obst = [o for o in w.obstacles if o.scenario == scenario]
    dz = design(
        model,
        goal=w.goal,
        start=w.start,
        obstacles=[o.polytope for o in obst],
        obstacle_names=[o.name for o in obst],
        env_lo=w.env_lo,
        env_hi=w.env_hi,
        robot_radius=w.robot_radius,
        cfg=ccfg,
        scenario=scenario,
        progress=progress,
    )
    return Prepared(cfg=cfg, model=model, ccfg=ccfg, design=dz, scenario=scenario)


def from_recorded(cfg: ExperimentConfig, sets: dict[str, list[EllipsoidSet]],
                  models: dict[str, ModelInfo]) -> Prepared:  # noqa: ARG001
    """The recorded chain as a `Prepared` (``oatrace reproduce``); nothing is redesigned."""
    from oatrace.controllers.settheoretic import Design, SetTheoreticConfig

    scenario = cfg.world.scenarios[0]
    (family,) = sets  # one scenario, one family
    ds = designed_sets(sets[family])
    ir = tuple(s.index for s in ds if s.local_gain)
    dz = Design(sets=ds, family=family, ir=ir, guide_path=np.zeros((0, 2)), n_segments=len(ir))
    ccfg = SetTheoreticConfig.from_dict(cfg.controller_params)
    return Prepared(cfg=cfg, model=build_model(cfg), ccfg=ccfg, design=dz, scenario=scenario)


def run(
    prep: Prepared,
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Run the closed loop of a prepared experiment, writing every message to ``recorder``.

    The recorder is opened here and closed by the caller (use it as a context manager).
    ``fail_at_steps`` forces solver failures at those steps (fault tests).
    """
    from oatrace.controllers.settheoretic import SetTheoreticController

    cfg, model, ccfg, dz, scenario = prep.cfg, prep.model, prep.ccfg, prep.design, prep.scenario
    seed = cfg.seed if seed is None else seed
    w = cfg.world
    recorder.open(run_meta(cfg, seed, dt=model.dt))
    recorder.write(
        linear_model_info(
            model,
            {
                "controller.R_u": np.asarray(ccfg.R_u, float),
                "controller.alpha": np.array([ccfg.alpha]),
                "controller.beta": np.array([ccfg.beta]),
            },
        )
    )
    recorder.write(_world(cfg))
    for s in dz.sets:
        recorder.write(set_message(s))
    recorder.write(ScenarioChange(t_ns=0, scenario=scenario, previous=-1))
    recorder.write(
        Event(
            t_ns=0,
            level="info",
            kind="design",
            text=f"{len(dz.sets)} sets in {dz.n_segments} segments, IR = {list(dz.ir)}",
        )
    )

    ctrl = SetTheoreticController(dz, model, ccfg, fail_at_steps=fail_at_steps)
    ctrl.reset(w.start, seed=seed)
    rng = np.random.default_rng(seed)
    z = np.array(w.start, dtype=float)
    n_steps = int(round(cfg.sim.duration_s / model.dt))
    hold = int(round(cfg.sim.hold_s / model.dt))
    reached: int | None = None
    fallbacks = 0
    i = 0
    for i in range(n_steps):
        t = i * model.dt
        t_ns = to_ns(t)
        recorder.write(State(t_ns=t_ns, robot=ROBOT, z=z.copy()))
        res = ctrl.step(t, z, scenario)
        mem = res.membership
        for msg in step_messages(t_ns, res, model, scenario):
            recorder.write(msg)
        fallbacks += res.fallback
        if reached is None and mem is not None and mem.k == 0 and res.mode is Mode.LOCAL_GAIN:
            reached = i
            recorder.write(
                Event(
                    t_ns=t_ns, level="info", kind="terminal_set", text=f"entered T_0 at t={t:g} s"
                )
            )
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
        n_sets=len(dz.sets),
        design_time_s=float(dz.timings.get("total_s", 0.0)),
    )
