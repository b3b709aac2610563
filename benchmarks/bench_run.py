"""Whole closed-loop run: no sink vs MCAP sink vs MCAP + rerun sinks (same design, same seed).

    python benchmarks/bench_run.py [experiment]     # default: lti-single

Prints the time of each arm and the ratios to the no-sink arm.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from oatrace.record import McapRecorder
from oatrace.sim import load_experiment, prepare, run
from oatrace.trace import FanoutRecorder, RecorderBase

ROOT = Path(__file__).resolve().parents[1]


class NullRecorder(RecorderBase):
    def open(self, meta) -> None:
        pass

    def write(self, msg) -> None:
        pass

    def close(self) -> None:
        pass


def _time(make_sink, prep, reps: int = 3) -> float:
    best = float("inf")
    for _ in range(reps):
        sink = make_sink()
        t0 = time.perf_counter()
        with sink:
            summary = run(prep, sink)
        best = min(best, time.perf_counter() - t0)
    return best, summary


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "lti-single"
    cfg = load_experiment(name, search=ROOT / "experiments")
    t0 = time.perf_counter()
    prep = prepare(cfg)
    print(f"{name}: offline design {time.perf_counter() - t0:.2f} s, {len(prep.design.sets)} sets")
    tmp = Path(tempfile.mkdtemp())
    arms = {"no sink": NullRecorder, "mcap": lambda: McapRecorder(str(tmp / "a.mcap"))}
    try:
        from oatrace.record import RerunRecorder

        arms["mcap + rerun"] = lambda: FanoutRecorder(
            [McapRecorder(str(tmp / "b.mcap")), RerunRecorder(str(tmp / "b.rrd"))]
        )
    except ImportError:
        print("rerun-sdk not installed: skipping the rerun arm")
    times = {}
    for arm, make in arms.items():
        times[arm], summary = _time(make, prep)
        print(
            f"  {arm:<14} {times[arm] * 1e3:8.1f} ms  ({summary.steps} steps, "
            f"{times[arm] / summary.steps * 1e6:.0f} us/step)"
        )
    base = times["no sink"]
    for arm, t in times.items():
        if arm != "no sink":
            print(f"run with {arm} / run with no sink: {t / base:.2f}x")


if __name__ == "__main__":
    main()
