"""Family ``settheoretic-lti``: the set-theoretic MPC of seed 000 §4, one scenario, planar
double integrator. Its hooks (`LtiFamily`) turn the controller's typed results into trace
messages; the linear plant and the polygonal world are shared with the switching family.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from oatrace.core import Executor, FloatArray, Mode
from oatrace.models import LinearModel, double_integrator
from oatrace.sim.experiment import ExperimentConfig, LtiSpec, parse_lti
from oatrace.sim.family import FixedScenario, Prepared, Progress, RobotStep, StepOutput
from oatrace.sim.loop import (
    ball_disturbance,
    designed_sets,
    linear_model_info,
    set_message,
    step_messages,
)
from oatrace.trace import (
    Event,
    Message,
    ModelInfo,
    Obstacle,
    OnlineCost,
    ScenarioChange,
    SetMessage,
    SetTheoreticParams,
    State,
    World,
)

if TYPE_CHECKING:
    from oatrace.controllers.settheoretic import Design, SetTheoreticController

def build_model(cfg: ExperimentConfig[Any]) -> LinearModel:
    """The double integrator of ``[model]``."""
    m = cfg.model
    return double_integrator(dt=m.dt, a_max=m.a_max, v_max=m.v_max, w_bound=m.w_bound)


def _world(cfg: ExperimentConfig[Any]) -> World:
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


def disturbance(rng: np.random.Generator, model: LinearModel, kind: str) -> FloatArray:
    """The next disturbance sample w of the configured kind (``uniform_ball`` or ``none``)."""
    q = model.G_w.shape[1]
    return ball_disturbance(rng, q, model.w_bound) if kind == "uniform_ball" else np.zeros(q)


@dataclass(frozen=True)
class LinearPlant:
    """z+ = A z + B u + G_w w, w drawn each step as ``[sim] disturbance`` says."""

    model: LinearModel
    z0: FloatArray
    disturbance: str

    @property
    def dt(self) -> float:
        return self.model.dt

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        return self.model.step(z, u, disturbance(rng, self.model, self.disturbance))


def linear_plant(cfg: ExperimentConfig[Any]) -> LinearPlant:
    """The double integrator of ``[model]`` started at ``world.start``."""
    return LinearPlant(build_model(cfg), np.asarray(cfg.world.start, float), cfg.sim.disturbance)


def model_messages(cfg: ExperimentConfig[Any], params: SetTheoreticParams,
                   robots: Sequence[str]) -> list[Message]:
    """One linear ModelInfo per robot (the controller's `SetTheoreticParams`) and the World."""
    info = linear_model_info(build_model(cfg), params, radius=cfg.spec.world.robot_radius)
    return [*(replace(info, robot=r) for r in robots), _world(cfg)]


def linear_step_output(step: RobotStep[Any], model: LinearModel, scenario: int,
                       arrived: bool, family: str) -> StepOutput:
    """ControllerStep + Input (+ solver_failure) of one step; arrived: the terminal_set
    event ``entered T^<family>_0``."""
    msgs = step_messages(step.t_ns, step.result, step.robot, model.u_lower, model.u_upper,
                         scenario)
    ev = None
    if arrived:
        ev = Event(t_ns=step.t_ns, level="info", kind="terminal_set",
                   text=f"entered {family}_0 at t={step.t:g} s")
    return StepOutput(tuple(msgs), ev)


@dataclass(frozen=True)
class LtiFamily:
    """Hooks of ``settheoretic-lti`` (design: the controllers' `Design`, one set sequence)."""

    name: str = "settheoretic-lti"
    per_step: tuple[str, ...] = ()

    def parse(self, raw: dict[str, Any], origin: str) -> LtiSpec:
        del origin
        return parse_lti(raw)

    def prepare(self, cfg: ExperimentConfig[LtiSpec], *, progress: Progress | None,
                executor: Executor | None) -> Design:
        """The OCSP sequence of the scenario in force at t = 0 (no executor: one chain)."""
        from oatrace.controllers.settheoretic import Scene, SetTheoreticConfig, design

        del executor
        w = cfg.spec.world
        scenario = w.scenarios[0]
        obst = [o for o in w.obstacles if o.scenario == scenario]
        scene = Scene(goal=w.goal, start=w.start, obstacles=[o.polytope for o in obst],
                      env_lo=w.env_lo, env_hi=w.env_hi, robot_radius=w.robot_radius,
                      obstacle_names=[o.name for o in obst], scenario=scenario)
        cc = SetTheoreticConfig.from_dict(cfg.spec.controller_params)
        return design(build_model(cfg), scene, cc, progress=progress)

    def from_recorded(self, cfg: ExperimentConfig[LtiSpec],
                      sets: Mapping[str, Sequence[SetMessage]],
                      models: Mapping[str, ModelInfo]) -> Design:
        """The recorded chain (``oatrace reproduce``); nothing is redesigned."""
        from oatrace.controllers.settheoretic import Design

        del cfg, models
        (family,) = sets  # one scenario, one family
        ds = designed_sets(sets[family])
        ir = tuple(s.index for s in ds if s.local_gain)
        return Design(sets=ds, family=family, ir=ir, guide_path=np.zeros((0, 2)),
                      n_segments=len(ir))

    def controllers(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
                    robots: Sequence[str], *, fail_at_steps: frozenset[int]
                    ) -> dict[str, SetTheoreticController]:
        from oatrace.controllers.settheoretic import SetTheoreticConfig, SetTheoreticController

        model = build_model(prep.cfg)
        ccfg = SetTheoreticConfig.from_dict(prep.cfg.spec.controller_params)
        return {r: SetTheoreticController(prep.design, model, ccfg, fail_at_steps=fail_at_steps)
                for r in robots}

    def plant(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
              robot: str) -> LinearPlant:
        del robot
        return linear_plant(prep.cfg)

    def params(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
               robots: Sequence[str]) -> list[Message]:
        """ModelInfo (online cost R_u, alpha, beta), World, the sets, the initial scenario and
        the design event."""
        from oatrace.controllers.settheoretic import SetTheoreticConfig

        ccfg = SetTheoreticConfig.from_dict(prep.cfg.spec.controller_params)
        dz = prep.design
        cost = OnlineCost(R_u=np.asarray(ccfg.R_u, float), alpha=ccfg.alpha, beta=ccfg.beta)
        return [
            *model_messages(prep.cfg, SetTheoreticParams(cost=cost), robots),
            *(set_message(s) for s in dz.sets),
            ScenarioChange(t_ns=0, scenario=prep.cfg.spec.world.scenarios[0], previous=-1),
            Event(t_ns=0, level="info", kind="design",
                  text=f"{len(dz.sets)} sets in {dz.n_segments} segments, IR = {list(dz.ir)}"
                       + "".join(f"; {n}" for n in dz.notes)),
        ]

    def schedule(self, prep: Prepared[LtiSpec, Design, SetTheoreticController]
                 ) -> FixedScenario:
        return FixedScenario(prep.cfg.spec.world.scenarios[0])

    def step_messages(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
                      step: RobotStep[SetTheoreticController]) -> StepOutput:
        """Arrived: the local gain of T_0 applies."""
        res, mem = step.result, step.result.membership
        arrived = mem is not None and mem.k == 0 and res.mode is Mode.LOCAL_GAIN
        return linear_step_output(step, step.controller.model, step.scenario, arrived, "T")

    def end_messages(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
                     robot: str, t_ns: int, z: FloatArray) -> list[Message]:
        del prep
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: Prepared[LtiSpec, Design, SetTheoreticController],
                 finals: Mapping[str, FloatArray]) -> str:
        del prep, finals
        return ""

    def design_summary(self, prep: Prepared[LtiSpec, Design, SetTheoreticController]
                       ) -> tuple[int, float]:
        return len(prep.design.sets), float(prep.design.timings.get("total_s", 0.0))


LTI = LtiFamily()
"""The ``settheoretic-lti`` family."""
