"""Closed-loop simulation, disturbances, experiment configs."""

from oatrace.sim.experiment import (
    ExperimentConfig,
    describe,
    list_experiments,
    load_experiment,
    parse_experiment,
)
from oatrace.sim.loop import (
    ROBOT,
    Prepared,
    RunSummary,
    ball_disturbance,
    prepare,
    prepare_from_recorded,
    run_experiment,
    run_meta,
    run_prepared,
)

__all__ = [
    "ROBOT",
    "ExperimentConfig",
    "Prepared",
    "RunSummary",
    "ball_disturbance",
    "describe",
    "list_experiments",
    "load_experiment",
    "parse_experiment",
    "prepare",
    "prepare_from_recorded",
    "run_experiment",
    "run_meta",
    "run_prepared",
]
