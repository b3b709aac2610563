"""rerun: columnar ``send_columns`` (what RerunRecorder does) vs one ``log`` call per sample.

Two comparisons, both written to an .rrd file sink and timed from stream creation
until the file is flushed and closed (columnar paths: best of 3 after a warm-up;
row-by-row: one run):

1. raw: N samples x S scalar series, ``send_columns`` (one call per series) vs
   ``set_time`` + ``log(rr.Scalars)`` per sample and series;
2. sink: N typed ``State`` messages (x, y, vx, vy) through `RerunRecorder`
   (buffered, flushed with send_columns) vs a row-by-row logger of the same
   entities (4 state series, speed, robot position) per message.

Usage: ``python benchmarks/bench_rerun.py [--samples 20000] [--series 4]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from oatrace.record.rerun_sink import RerunRecorder
from oatrace.trace import ModelInfo, RunMeta, State

DT_NS = 10_000_000  # 10 ms


def _raw_columns(path: Path, t_ns: np.ndarray, values: np.ndarray) -> float:
    t0 = time.perf_counter()
    rec = rr.RecordingStream("bench_columns")
    rec.save(str(path))
    times = rr.TimeColumn("sim_time", duration=t_ns.astype("timedelta64[ns]"))
    for j in range(values.shape[1]):
        rec.send_columns(
            f"plots/s{j}", indexes=[times], columns=rr.Scalars.columns(scalars=values[:, j])
        )
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def _raw_rows(path: Path, t_ns: np.ndarray, values: np.ndarray) -> float:
    t0 = time.perf_counter()
    rec = rr.RecordingStream("bench_rows")
    rec.save(str(path))
    names = [f"plots/s{j}" for j in range(values.shape[1])]
    for i in range(values.shape[0]):
        rec.set_time("sim_time", duration=np.timedelta64(int(t_ns[i]), "ns"))
        for j, name in enumerate(names):
            rec.log(name, rr.Scalars(values[i, j]))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def _model() -> ModelInfo:
    return ModelInfo(
        robot="r0",
        name="double_integrator",
        state_names=("x", "y", "vx", "vy"),
        input_names=("ax", "ay"),
        dt=DT_NS / 1e9,
        u_lower=-np.ones(2),
        u_upper=np.ones(2),
        state_H=np.zeros((0, 4)),
        state_g=np.zeros(0),
        position_index=(0, 1),
    )


def _sink_columns(path: Path, states: list[State]) -> float:
    t0 = time.perf_counter()
    with RerunRecorder(str(path)) as sink:
        sink.open(RunMeta(experiment="bench", seed=0, config_toml="", config_hash=""))
        sink.write(_model())
        for s in states:
            sink.write(s)
    return time.perf_counter() - t0


def _sink_rows(path: Path, states: list[State]) -> float:
    t0 = time.perf_counter()
    rec = rr.RecordingStream("bench_sink_rows")
    rec.save(str(path))
    names = ("x", "y", "vx", "vy")
    for s in states:
        rec.set_time("sim_time", duration=np.timedelta64(s.t_ns, "ns"))
        for j, name in enumerate(names):
            rec.log(f"plots/state/{name}", rr.Scalars(s.z[j]))
        rec.log("plots/speed", rr.Scalars(float(np.hypot(s.z[2], s.z[3]))))
        rec.log("map/robot", rr.Points2D([s.z[:2]]))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--series", type=int, default=4)
    args = ap.parse_args()
    n, m = args.samples, args.series
    rng = np.random.default_rng(0)
    t_ns = np.arange(n, dtype=np.int64) * DT_NS
    values = rng.normal(size=(n, m))
    states = [State(t_ns=int(t_ns[i]), robot="r0", z=rng.normal(size=4)) for i in range(n)]

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # warm-up (first-call imports, arrow/pyo3 set-up), not timed
        _raw_columns(tmp / "w1.rrd", t_ns[:100], values[:100])
        _raw_rows(tmp / "w2.rrd", t_ns[:100], values[:100])
        _sink_columns(tmp / "w3.rrd", states[:100])
        # columnar paths: best of 3 (they are short and the machine is noisy)
        tc = min(_raw_columns(tmp / f"columns{i}.rrd", t_ns, values) for i in range(3))
        tr = _raw_rows(tmp / "rows.rrd", t_ns, values)
        print(
            f"raw:  {n} samples x {m} series  send_columns {tc * 1e3:8.1f} ms   "
            f"row-by-row log {tr * 1e3:8.1f} ms"
        )
        print(f"rerun send_columns vs row-by-row log: {tr / tc:.0f}x")
        sc = min(_sink_columns(tmp / f"sink{i}.rrd", states) for i in range(3))
        sr = _sink_rows(tmp / "sink_rows.rrd", states)
        print(
            f"sink: {n} State messages (6 entities)  RerunRecorder {sc * 1e3:8.1f} ms   "
            f"row-by-row log {sr * 1e3:8.1f} ms"
        )
        print(f"RerunRecorder (buffered send_columns) vs row-by-row log: {sr / sc:.0f}x")


if __name__ == "__main__":
    main()
