"""Simulation speed of seed 003's mobile manipulator (issue 13, item 7): steps per second of
the full model (Pinocchio dynamics, RK4) with the RANFC controller, and where the time goes.

    python benchmarks/bench_li2005.py [--seconds 5]

Two arms in one process on the li2005-manipulator experiment, the first ``--seconds`` of
simulated time (dt = 5 ms): (a) the closed loop as `oatrace run` drives it, no sink;
(b) the same loop with the neural-fuzzy systems (`NeuralFuzzy.evaluate` / `adapt`), the
planner (`task_space`, `self_motion`) and the plant (`MobileManipulator.step`) wrapped by
timers, which gives each part's share of the loop. Prints steps/s of (a), the shares of
(b), and the ratio (b)/(a) (the timers' own overhead).

Measured here (2026-12-16, 3 s = 600 steps, 2 cores shared with seven other jobs): 177
steps/s wall, 455 steps/s CPU; shares of the loop: plant (Pinocchio CRBA/Coriolis/gravity +
RK4) 45 %, fuzzy systems 28 %, planner 20 %, the rest 7 % (timers' overhead 1.39x).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import dataclasses
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

from oatrace.controllers.li2005 import model as li_model
from oatrace.controllers.li2005 import nfs as li_nfs
from oatrace.controllers.li2005 import online as li_online
from oatrace.sim import load_experiment, prepare, run
from oatrace.trace import RecorderBase

ROOT = Path(__file__).resolve().parents[1]


class NullRecorder(RecorderBase):
    def open(self, meta: Any) -> None:
        pass

    def write(self, msg: Any) -> None:
        pass

    def close(self) -> None:
        pass


def _timed(spent: dict[str, float], label: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[label] += time.perf_counter() - t0

    return wrapper


def _loop(prep: Any) -> tuple[float, float, int]:
    c0, t0 = time.process_time(), time.perf_counter()
    summary = run(prep, NullRecorder(), seed=0)
    return time.perf_counter() - t0, time.process_time() - c0, int(summary.steps)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per arm")
    args = ap.parse_args()
    cfg = load_experiment("li2005-manipulator", search=ROOT / "experiments")
    cfg = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, duration_s=args.seconds))
    prep = prepare(cfg)

    wall_a, cpu_a, steps = _loop(prep)
    print(f"(a) closed loop, {steps} steps of {args.seconds:g} s: wall {wall_a:.2f} s, "
          f"cpu {cpu_a:.2f} s -> {steps / wall_a:.0f} steps/s wall, {steps / cpu_a:.0f} "
          "steps/s cpu")

    spent: dict[str, float] = defaultdict(float)
    patches = [
        (li_nfs.NeuralFuzzy, "evaluate", "fuzzy systems"),
        (li_nfs.NeuralFuzzy, "adapt", "fuzzy systems"),
        (li_online, "task_space", "planner"),
        (li_online, "self_motion", "planner"),
        (li_model.MobileManipulator, "step", "plant (Pinocchio + RK4)"),
    ]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, label in patches:
        setattr(owner, name, _timed(spent, label, getattr(owner, name)))
    try:
        wall_b, cpu_b, _ = _loop(prep)
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    print(f"(b) with timers: wall {wall_b:.2f} s, cpu {cpu_b:.2f} s (ratio b/a wall "
          f"{wall_b / wall_a:.2f})")
    for label, s in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"    {label:<26} {s:6.2f} s  {100 * s / wall_b:5.1f} % of the loop")
    rest = wall_b - sum(spent.values())
    print(f"    {'rest (law, loop, messages)':<26} {rest:6.2f} s  {100 * rest / wall_b:5.1f} %")


if __name__ == "__main__":
    main()
