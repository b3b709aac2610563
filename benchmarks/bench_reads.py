"""Fast reads: today's `load` against the reader before the fast path, in one run.

Builds the synthetic recording of ``bench_check.py`` (N samples, default 100 000: one
State, ControllerStep and Input per sample, written by the real MCAP sink), checks that
the fast `load` and the per-message decoder give identical frames, then times, each in
a fresh interpreter (imports and one warm-up load excluded; the best of ``--inner``
loads), interleaved, best of ``--repeat`` interpreters; CPU time is the process's, wall
time is noisier on a shared machine:

1. ``load`` of the reader *before* the fast path: the oatrace tree of ``--before``
   (default: the parent of the commit that added ``_fastpb.py``), from ``git archive``;
2. ``load`` of this tree (the fast path);
3. ``load_per_message`` of this tree (the per-message decoder kept as the fallback);
4. zstd decompression + CRC of every chunk alone (the floor of any reader);
5. ``oatrace check FILE`` (load, every certificate, the table) with the before and the
   current tree.

and prints messages/s and the ratios.

    python benchmarks/bench_reads.py [--samples 100000] [--repeat 3] [--inner 3]
                                     [--keep out.mcap]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tarfile
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

_LOAD = """
import sys, time
from oatrace.record.reader import {fn} as load
p = sys.argv[1]
load(p)
wall = cpu = float("inf")
for _ in range(int(sys.argv[2])):
    t0, c0 = time.perf_counter(), time.process_time()
    load(p)
    wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
print(wall, cpu)
"""
_PER_MESSAGE = _LOAD.replace("from oatrace.record.reader import {fn} as load",
                             "from oatrace.record.reader._recording import {fn} as load")
_CHECK = """
import contextlib, io, sys, time
from oatrace.cli import app
out = io.StringIO()
t0, c0 = time.perf_counter(), time.process_time()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
    try:
        app(["check", sys.argv[1]])
    except SystemExit as e:
        code = e.code
print(time.perf_counter() - t0, time.process_time() - c0, code)
"""


def before_tree(rev: str | None, into: str) -> str:
    """Extract the oatrace package of ``rev`` (default: before the fast path) into ``into``."""
    if rev is None:
        added = subprocess.run(
            ["git", "log", "--format=%H", "--diff-filter=A", "--",
             "oatrace/record/reader/_fastpb.py"],
            cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
        if not added:
            raise SystemExit("cannot find the commit that added _fastpb.py; pass --before")
        rev = f"{added[-1]}^"
    tar = os.path.join(into, "before.tar")
    subprocess.run(["git", "archive", "-o", tar, rev, "oatrace"], cwd=ROOT, check=True)
    with tarfile.open(tar) as t:
        t.extractall(into, filter="data")
    sha = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.strip()
    return sha


def timed(code: str, tree: str, path: str, *args: str) -> list[str]:
    env = dict(os.environ, PYTHONPATH=tree, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", code, path, *args], env=env,
                         capture_output=True, text=True, check=True, cwd=tree).stdout.split()
    return out


def decompress_only(path: str) -> float:
    """Seconds to decompress and CRC every chunk (mcap + zstandard), nothing decoded."""
    import zstandard
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk

    dctx = zstandard.ZstdDecompressor()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        chunks = []
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset + 9)
            chunks.append(Chunk.read(ReadDataStream(f)))
    t0 = time.perf_counter()
    for c in chunks:
        zlib.crc32(dctx.decompress(c.data, max_output_size=c.uncompressed_size))
    return time.perf_counter() - t0


def message_count(path: str) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return int(summary.statistics.message_count)


def same(a: Any, b: Any) -> None:
    import pandas as pd

    assert list(a.topics) == list(b.topics) and list(a.plan_frames) == list(b.plan_frames)
    for k in a.topics:
        pd.testing.assert_frame_equal(a.topics[k], b.topics[k], check_exact=True)
    for k in a.plan_frames:
        pd.testing.assert_frame_equal(a.plan_frames[k], b.plan_frames[k], check_exact=True)
    assert a.problems == b.problems


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3, help="fresh interpreters per reader")
    ap.add_argument("--inner", type=int, default=3,
                    help="timed loads per interpreter (after the warm-up; the best is kept)")
    ap.add_argument("--before", default=None, help="git revision of the 'before' reader")
    ap.add_argument("--keep", default=None, help="keep the recording at this path")
    args = ap.parse_args()

    from bench_check import build

    from oatrace.record.reader import load
    from oatrace.record.reader._recording import load_per_message

    tmp = tempfile.TemporaryDirectory()
    path = args.keep or os.path.join(tmp.name, "bench.mcap")
    if not os.path.exists(path):
        t0 = time.perf_counter()
        build(path, args.samples)
        print(f"built {args.samples} samples in {time.perf_counter() - t0:.1f} s")
    n_msg = message_count(path)
    print(f"{path}: {os.path.getsize(path) / 1e6:.1f} MB, {n_msg} messages")
    old_tree = os.path.join(tmp.name, "before")
    os.makedirs(old_tree)
    sha = before_tree(args.before, old_tree)
    same(load_per_message(path), load(path))
    print("fast load == per-message decoder (assert_frame_equal, check_exact)")

    load0 = os.getloadavg()[0]
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    codes: set[str] = set()

    def keep(name: str, out: list[str]) -> None:
        wall[name] = min(wall.get(name, float("inf")), float(out[0]))
        cpu[name] = min(cpu.get(name, float("inf")), float(out[1]))

    for _ in range(args.repeat):
        inner = str(args.inner)
        keep("before", timed(_LOAD.format(fn="load"), old_tree, path, inner))
        keep("fast", timed(_LOAD.format(fn="load"), str(ROOT), path, inner))
        keep("per-message", timed(_PER_MESSAGE.format(fn="load_per_message"), str(ROOT), path,
                                  inner))
        t = decompress_only(path)
        keep("decompress", [str(t), str(t)])
    for _ in range(max(1, args.repeat - 1)):
        for name, tree in (("check before", old_tree), ("check fast", str(ROOT))):
            out = timed(_CHECK, tree, path)
            keep(name, out)
            codes.add(f"{name.split()[1]} exit {out[2]}")

    def line(label: str, name: str) -> None:
        print(f"{label:44s} wall {wall[name]:7.3f} s ({n_msg / wall[name] / 1e3:5.0f} k msg/s)"
              f"   cpu {cpu[name]:7.3f} s ({n_msg / cpu[name] / 1e3:5.0f} k msg/s)")

    line(f"load, before the fast path ({sha}):", "before")
    line("load, fast path:", "fast")
    line("load_per_message (the fallback decoder):", "per-message")
    print(f"{'zstd decompression + CRC only:':44s} wall {wall['decompress']:7.3f} s")
    print(f"load speed-up (target >= 10x): wall {wall['before'] / wall['fast']:.1f}x, "
          f"cpu {cpu['before'] / cpu['fast']:.1f}x; fast load / decompression: "
          f"{wall['fast'] / wall['decompress']:.1f}x")
    line("oatrace check, before:", "check before")
    line("oatrace check, fast path:", "check fast")
    print(f"oatrace check speed-up: wall {wall['check before'] / wall['check fast']:.1f}x, "
          f"cpu {cpu['check before'] / cpu['check fast']:.1f}x ({', '.join(sorted(codes))})")
    print(f"machine load average (1 min): {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} cores)")
    tmp.cleanup()


if __name__ == "__main__":
    main()
