"""Closed-loop simulation, disturbances, experiment configs."""

from oatrace.sim.experiment import (
    ExperimentConfig,
    describe,
    list_experiments,
    load_experiment,
    parse_experiment,
)
from oatrace.sim.loop import ROBOT, RunSummary, ball_disturbance, run_experiment, run_meta

__all__ = [
    "ROBOT",
    "ExperimentConfig",
    "RunSummary",
    "ball_disturbance",
    "describe",
    "list_experiments",
    "load_experiment",
    "parse_experiment",
    "run_experiment",
    "run_meta",
]
