"""Closed-loop simulation: experiment configs, the controller families, the one loop."""

from oatrace.sim.experiment import (
    ExperimentConfig,
    describe,
    list_experiments,
    load_experiment,
    parse_experiment,
)
from oatrace.sim.family import Family, Plant, Prepared, RobotStep, Schedule, StepOutput
from oatrace.sim.loop import (
    ROBOT,
    RunSummary,
    ball_disturbance,
    prepare,
    prepare_from_recorded,
    run,
    run_experiment,
    run_meta,
)
from oatrace.sim.parallel import ProcessExecutor, SerialExecutor

__all__ = [
    "ROBOT",
    "ExperimentConfig",
    "Family",
    "Plant",
    "Prepared",
    "ProcessExecutor",
    "RobotStep",
    "RunSummary",
    "Schedule",
    "SerialExecutor",
    "StepOutput",
    "ball_disturbance",
    "describe",
    "list_experiments",
    "load_experiment",
    "parse_experiment",
    "prepare",
    "prepare_from_recorded",
    "run",
    "run_experiment",
    "run_meta",
]
