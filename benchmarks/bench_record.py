"""Benchmark the recording layer.

1. Writing: `McapRecorder` (foxglove off / on) against the bare ``mcap.writer.Writer``
   writing the same messages, encoded the same way (``encode(msg).SerializeToString()``),
   with the same chunk size and compression. Target: ours <= 1.3x bare (foxglove off).
2. Reading: plain decoding (``StreamReader`` + protobuf ``FromString`` of every message)
   against `oatrace.record.load` (decoding into DataFrames) of the same file.

Run: ``python benchmarks/bench_record.py [--steps 20000] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from oatrace.core import NS_PER_S, Mode, SolverStats, SolveStatus
from oatrace.record import McapRecorder, load
from oatrace.trace import (
    ControllerStep,
    Input,
    ModelInfo,
    RunMeta,
    State,
    encode,
    file_descriptor_set,
    schema_name,
    topic,
)
from oatrace.trace import Message as TypedMessage
from oatrace.trace._pb import oatrace_pb2 as pb

CHUNK = 64 * 1024
META = RunMeta(experiment="bench", seed=0, config_toml="seed = 0\n", config_hash="0")


def messages(n_steps: int) -> list[TypedMessage]:
    """A model and n_steps of (State, ControllerStep, Input): 3 n_steps + 1 messages."""
    rng = np.random.default_rng(0)
    dt_ns = 10_000_000
    out: list[TypedMessage] = [
        ModelInfo(robot="r0", name="di", state_names=("x", "y", "vx", "vy"),
                  input_names=("ax", "ay"), dt=dt_ns / NS_PER_S, u_lower=-np.ones(2),
                  u_upper=np.ones(2), state_H=np.eye(4), state_g=np.ones(4),
                  position_index=(0, 1))
    ]
    lo, hi = -np.ones(2), np.ones(2)
    for j in range(n_steps):
        t = j * dt_ns
        z = rng.normal(size=4)
        u = rng.normal(size=2)
        out.append(State(t_ns=t, robot="r0", z=z))
        out.append(ControllerStep(
            t_ns=t, robot="r0", mode=Mode.ONLINE_QP, family="f", k=j % 7, target_family="f",
            target_k=j % 5,
            stats=SolverStats(solver="clarabel", status=SolveStatus.OPTIMAL, iterations=8,
                              solve_time_s=1e-3, objective=0.5, primal_residual=1e-9,
                              dual_residual=1e-9),
            decision={"u": u, "gamma_z": np.array([0.3])},
        ))
        out.append(Input(t_ns=t, robot="r0", u=u, lower=lo, upper=hi))
    return out


def best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def write_ours(path: str, msgs: list[TypedMessage], foxglove: bool) -> None:
    with McapRecorder(path, chunk_size=CHUNK, foxglove=foxglove) as rec:
        rec.open(META)
        for m in msgs:
            rec.write(m)


def routing(msgs: list[TypedMessage]) -> tuple[list[tuple[str, str]], list[int]]:
    """Channels (topic, schema) in first-use order and each message's channel id (1-based)."""
    chans: dict[tuple[str, str], int] = {}
    ids = []
    for m in msgs:
        key = (topic(m), schema_name(m))
        ids.append(chans.setdefault(key, len(chans) + 1))
    return list(chans), ids


def write_bare(path: str, msgs: list[TypedMessage], route: tuple[list, list[int]]) -> None:
    """The bare mcap Writer: routing precomputed (outside the timing), same encoding."""
    fds = file_descriptor_set()
    chans, ids = route
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=CHUNK, compression=CompressionType.ZSTD, enable_crcs=True)
        w.start()
        schemas: dict[str, int] = {}
        for t, s in chans:
            if s not in schemas:
                schemas[s] = w.register_schema(name=s, encoding="protobuf", data=fds)
            w.register_channel(topic=t, message_encoding="protobuf", schema_id=schemas[s])
        seq = [0] * (len(chans) + 1)
        for cid, m in zip(ids, msgs, strict=True):
            t = getattr(m, "t_ns", 0)
            w.add_message(cid, t, encode(m).SerializeToString(), t, seq[cid])
            seq[cid] += 1
        w.finish()


def decode_plain(path: str) -> int:
    """StreamReader over the file, protobuf FromString of every message."""
    schemas: dict[int, str] = {}
    parse: dict[int, Callable[[bytes], object]] = {}
    n = 0
    with open(path, "rb") as f:
        for r in StreamReader(f, validate_crcs=True).records:
            if isinstance(r, Message):
                fn = parse.get(r.channel_id)
                if fn is not None:
                    fn(r.data)
                    n += 1
            elif isinstance(r, Schema):
                schemas[r.id] = r.name
            elif isinstance(r, Channel):
                name = schemas.get(r.schema_id, "")
                if name.startswith("oatrace."):
                    parse[r.id] = getattr(pb, name.split(".", 1)[1]).FromString
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000, help="steps for the write test")
    ap.add_argument("--read-steps", type=int, default=35_000, help="steps for the read test")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()

    with tempfile.TemporaryDirectory() as d:
        msgs = messages(a.steps)
        n = len(msgs)
        p = os.path.join(d, "w.mcap")
        route = routing(msgs)
        t_bare = best(lambda: write_bare(p, msgs, route), a.repeat)
        size_bare = os.path.getsize(p)
        t_ours = best(lambda: write_ours(p, msgs, False), a.repeat)
        size_ours = os.path.getsize(p)
        t_fox = best(lambda: write_ours(p, msgs, True), a.repeat)
        size_fox = os.path.getsize(p)
        t_enc = best(lambda: [encode(m).SerializeToString() for m in msgs], a.repeat)
        print(f"write {n} messages (chunk {CHUNK // 1024} KiB, zstd, CRCs), best of {a.repeat}:")
        print(f"  encode only                 {t_enc:7.3f} s  {n / t_enc / 1e3:7.1f} k msg/s")
        print(f"  bare mcap Writer            {t_bare:7.3f} s  {n / t_bare / 1e3:7.1f} k msg/s"
              f"  {size_bare / 1e6:6.2f} MB")
        print(f"  McapRecorder foxglove=False {t_ours:7.3f} s  {n / t_ours / 1e3:7.1f} k msg/s"
              f"  {size_ours / 1e6:6.2f} MB")
        print(f"  McapRecorder foxglove=True  {t_fox:7.3f} s  {n / t_fox / 1e3:7.1f} k msg/s"
              f"  {size_fox / 1e6:6.2f} MB")
        print(f"mcap sink / bare writer: {t_ours / t_bare:.2f}x (target <= 1.3x)")
        print(f"mcap sink (foxglove) / bare writer: {t_fox / t_bare:.2f}x")

        msgs = messages(a.read_steps)
        n = len(msgs)
        write_ours(p, msgs, False)
        t_plain = best(lambda: decode_plain(p), a.repeat)
        t_load = best(lambda: load(p), a.repeat)
        write_ours(p, msgs, True)
        t_load_fox = best(lambda: load(p), a.repeat)
        rec = load(p)
        assert len(rec.states()) == a.read_steps and not rec.problems
        print(f"read {n} messages, best of {a.repeat}:")
        print(f"  plain StreamReader + FromString {t_plain:7.3f} s  "
              f"{n / t_plain / 1e3:7.1f} k msg/s")
        print(f"  load() -> DataFrames            {t_load:7.3f} s  {n / t_load / 1e3:7.1f} k msg/s")
        print(f"  load() of the foxglove file     {t_load_fox:7.3f} s")
        print(f"load / plain decode: {t_load / t_plain:.2f}x")


if __name__ == "__main__":
    main()
