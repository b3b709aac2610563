"""The closed loop, generic part: dispatch to the controller's sim plugin, shared helpers.

Controllers know nothing of recordings; the plugin (e.g. `oatrace.sim._lti`) turns their
typed results into trace messages for a Recorder. Time is simulated (integer ns); randomness comes
from one seeded numpy Generator, so the same config and seed give the same data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from oatrace.core import FloatArray
from oatrace.sim.experiment import ExperimentConfig, plugin
from oatrace.trace import Recorder, RunMeta

ROBOT = "robot0"

Progress = Callable[[int, int, str], None]
"""progress(done, total, text): called during design and during the run."""


@dataclass(frozen=True)
class RunSummary:
    """What a run did, for the CLI's one-line report."""

    steps: int
    final_t: float
    reached_terminal_at: float | None
    fallbacks: int
    n_sets: int
    design_time_s: float


def ball_disturbance(rng: np.random.Generator, n: int, radius: float) -> FloatArray:
    """w uniform in {||w||_2 <= radius} of R^n."""
    if radius == 0.0:
        return np.zeros(n)
    d = rng.standard_normal(n)
    d /= np.linalg.norm(d)
    return d * radius * rng.random() ** (1.0 / n)


def run_meta(cfg: ExperimentConfig, seed: int) -> RunMeta:
    return RunMeta(
        experiment=cfg.name,
        seed=seed,
        config_toml=cfg.source,
        config_hash=cfg.config_hash,
        description=cfg.description,
        extra={"controller": cfg.controller},
    )


@dataclass(frozen=True)
class Prepared:
    """An experiment with its offline design done: reusable for many seeds (sweeps).

    model: the robot model; ccfg: the controller's config; design: its offline
    artefact (e.g. the ellipsoid families); scenario: the scenario in force at t = 0.
    """

    cfg: ExperimentConfig
    model: Any
    ccfg: Any
    design: Any
    scenario: int


def prepare(cfg: ExperimentConfig, *, progress: Progress | None = None) -> Prepared:
    """Build the model and run the controller's offline design (no output is written)."""
    return plugin(cfg.controller).prepare(cfg, progress=progress)


def run_experiment(
    cfg: ExperimentConfig,
    recorder: Recorder,
    *,
    seed: int | None = None,
    progress: Progress | None = None,
    fail_at_steps: frozenset[int] = frozenset(),
) -> RunSummary:
    """Design the controller, run the closed loop and write every message to ``recorder``."""
    return run_prepared(
        prepare(cfg, progress=progress),
        recorder,
        seed=seed,
        progress=progress,
        fail_at_steps=fail_at_steps,
    )


def run_prepared(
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
    return plugin(prep.cfg.controller).run(
        prep, recorder, seed=seed, progress=progress, fail_at_steps=fail_at_steps
    )
