"""The one loop is generic: a family written here (a 3-D double integrator under a trivial
saturated PD law, two robots) runs through `oatrace.sim.run` with nothing of sim changed,
and its recording is complete on the declared per-robot grid."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.core import Executor, FloatArray, Mode, SolverStats, StepResult
from oatrace.models import LinearModel, double_integrator
from oatrace.sim import ExperimentConfig, Prepared, RobotStep, StepOutput, run
from oatrace.sim.experiment import SimConfig
from oatrace.sim.family import FixedScenario
from oatrace.sim.loop import step_messages
from oatrace.testing import check_controller
from oatrace.trace import Event, MemoryRecorder, Message, ModelInfo, State

MODEL = double_integrator(dt=0.5, a_max=1.0, v_max=2.0, w_bound=0.01, dim=3)
GOAL = np.array([1.0, -1.0, 2.0])


@dataclass(frozen=True)
class ToySpec:
    starts: dict[str, FloatArray]

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(self.starts)


@dataclass
class Pd:
    model: LinearModel
    goal: FloatArray

    def reset(self, z0: FloatArray, *, seed: int | None = None) -> None:
        del z0, seed

    def step(self, t: float, z: FloatArray, scenario: int) -> StepResult:
        del t, scenario
        u = -0.5 * (z[:3] - self.goal) - 1.2 * z[3:]
        return StepResult(u=np.clip(u, self.model.u_lower, self.model.u_upper),
                          mode=Mode.LOCAL_GAIN, stats=SolverStats.none())


@dataclass(frozen=True)
class Plant:
    z0: FloatArray
    dt: float = MODEL.dt

    def step(self, z: FloatArray, u: FloatArray, rng: np.random.Generator) -> FloatArray:
        return MODEL.step(z, u, MODEL.w_bound * rng.uniform(-1, 1, 6) / np.sqrt(6))


Toy = Prepared[ToySpec, None, Pd]


class ToyFamily:
    name = "toy-3d"
    per_step: tuple[str, ...] = ()

    def parse(self, raw: dict[str, Any], origin: str) -> ToySpec:
        """``robots = {id = z0}``: each robot's start (6,)."""
        del origin
        return ToySpec({r: np.asarray(z, float) for r, z in raw["robots"].items()})

    def prepare(self, cfg: ExperimentConfig[ToySpec], *, progress: Any,
                executor: Executor | None) -> None:
        return None

    def from_recorded(self, cfg: Any, sets: Any, models: Any) -> None:
        return None

    def controllers(self, prep: Toy, robots: Sequence[str], *,
                    fail_at_steps: frozenset[int]) -> dict[str, Pd]:
        return {r: Pd(MODEL, GOAL) for r in robots}

    def plant(self, prep: Toy, robot: str) -> Plant:
        return Plant(prep.cfg.spec.starts[robot])

    def params(self, prep: Toy, robots: Sequence[str]) -> list[Message]:
        return [ModelInfo(robot=r, name=MODEL.name, state_names=MODEL.state_names,
                          input_names=MODEL.input_names, dt=MODEL.dt, u_lower=MODEL.u_lower,
                          u_upper=MODEL.u_upper, state_H=MODEL.state_H, state_g=MODEL.state_g,
                          position_index=MODEL.position_index) for r in robots]

    def schedule(self, prep: Toy) -> FixedScenario:
        return FixedScenario(0)

    def step_messages(self, prep: Toy, step: RobotStep[Pd]) -> StepOutput:
        msgs = step_messages(step.t_ns, step.result, step.robot, MODEL.u_lower, MODEL.u_upper,
                             step.scenario)
        near = np.linalg.norm(step.z[:3] - GOAL) < 0.05
        return StepOutput(tuple(msgs), Event(t_ns=step.t_ns, level="info", kind="arrived",
                                             text=step.robot) if near else None)

    def end_messages(self, prep: Toy, robot: str, t_ns: int, z: FloatArray) -> list[Message]:
        return [State(t_ns=t_ns, robot=robot, z=z.copy())]

    def end_note(self, prep: Toy, finals: Mapping[str, FloatArray]) -> str:
        return ""

    def design_summary(self, prep: Toy) -> tuple[int, float]:
        return 0, 0.0


def _prep(hold_s: float = 2.0) -> Toy:
    spec = ToyFamily().parse({"robots": {"a": [0.0] * 6, "b": [3, 0, 0, 0, 0.5, 0]}}, "test")
    cfg = ExperimentConfig(name="toy", description="", seed=3, controller="toy-3d",
                           sim=SimConfig(duration_s=60.0, hold_s=hold_s), spec=spec, source="")
    return Prepared(cfg=cfg, design=None, family=ToyFamily())


def test_the_toy_family_conforms():
    check_controller(Pd(MODEL, GOAL), np.zeros(6), n_inputs=3)


def test_two_robots_in_3d_through_the_one_loop():
    from oatrace.analysis.certificates import Verdict, completeness
    from oatrace.record.reader import recording_from_messages

    mem = MemoryRecorder()
    with mem:
        summary = run(_prep(), mem)
    assert mem.meta.extra["grid.robots"] == "a,b"
    states = [m for m in mem.messages if isinstance(m, State)]
    assert {s.robot for s in states} == {"a", "b"} and all(s.z.shape == (6,) for s in states)
    arrived = [m for m in mem.messages if isinstance(m, Event) and m.kind == "arrived"]
    assert sorted(e.text for e in arrived) == ["a", "b"]  # once per robot
    ends = [m for m in mem.messages if isinstance(m, Event) and m.kind == "end"]
    assert len(ends) == 1 and ends[0].t_ns == round(summary.final_t * 1e9)
    # stopped hold_s after the last robot arrived, not at duration_s
    last = max(e.t_ns for e in arrived) / 1e9
    assert summary.reached_terminal_at == last and summary.final_t == last + 2.0 + MODEL.dt
    final = {s.robot: s.z for s in states if s.t_ns == ends[0].t_ns}
    for z in final.values():
        assert np.linalg.norm(z[:3] - GOAL) < 0.05
    rec = recording_from_messages(mem.messages, dict(mem.meta.extra), "")
    c = completeness(rec)
    assert c.verdict is Verdict.HOLDS, c.reason
    assert "2 robot(s)" in c.reason


def test_one_seed_one_run():
    def data(seed: int) -> list:
        mem = MemoryRecorder()
        with mem:
            run(_prep(), mem, seed=seed)
        return [(m.robot, m.t_ns, m.z.tolist()) for m in mem.messages if isinstance(m, State)]

    assert data(5) == data(5) and data(5) != data(6)
