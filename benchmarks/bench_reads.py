"""Fast reads: `load` with the per-message decoder against the whole-topic one, same run.

Builds the synthetic recording of ``bench_check.py`` (N samples, default 100 000: one
State, ControllerStep and Input per sample, written by the real MCAP sink), then times,
interleaved and best of ``--repeat``:

1. ``load`` with the per-message decoder (``Builder(fast=False)``: protobuf
   ``FromString`` of every payload, the reader before the fast path);
2. ``load`` as shipped (MessageIndex-guided chunk split, `_fastpb` layout groups);
3. zstd decompression + CRC of every chunk alone (the floor of any reader);
4. ``oatrace check FILE`` in-process (load + every certificate + the table) with each
   decoder.

It checks that both loads give identical frames, and prints messages/s and the ratios.

    python benchmarks/bench_reads.py [--samples 100000] [--repeat 3] [--keep out.mcap]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


@contextlib.contextmanager
def per_message_decoder() -> Iterator[None]:
    """`load` (and so ``oatrace check``) with the per-message decoder, for the 'before'."""
    import functools

    from oatrace.record.reader import _recording
    from oatrace.record.reader._decode import Builder

    saved = _recording.Builder
    _recording.Builder = functools.partial(Builder, fast=False)  # type: ignore[misc]
    try:
        yield
    finally:
        _recording.Builder = saved  # type: ignore[misc]


def load_old(path: str) -> Any:
    from oatrace.record.reader import load

    with per_message_decoder():
        return load(path)


def decompress_only(path: str) -> int:
    """Every chunk decompressed and CRC-checked (mcap + zstandard), nothing decoded."""
    import zstandard
    from mcap.reader import make_reader
    from mcap.records import Chunk

    dctx = zstandard.ZstdDecompressor()
    n = 0
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset + 9)
            from mcap.data_stream import ReadDataStream

            c = Chunk.read(ReadDataStream(f))
            raw = dctx.decompress(c.data, max_output_size=c.uncompressed_size)
            zlib.crc32(raw)
            n += len(raw)
    return n


def cli_check(path: str) -> int:
    from oatrace.cli import app

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            app(["check", path])
        except SystemExit as e:
            return int(e.code or 0)
    return 0


def message_count(path: str) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return int(summary.statistics.message_count)


def interleaved(fns: list[Callable[[], Any]], repeat: int) -> list[float]:
    """Best time of each function, run in turn ``repeat`` times (fair under a noisy load)."""
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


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
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", default=None, help="keep the recording at this path")
    args = ap.parse_args()

    from bench_check import build

    from oatrace.record.reader import load

    tmp = None
    path = args.keep
    if path is None:
        tmp = tempfile.TemporaryDirectory()
        path = os.path.join(tmp.name, "bench.mcap")
    if not os.path.exists(path):
        t0 = time.perf_counter()
        build(path, args.samples)
        print(f"built {args.samples} samples in {time.perf_counter() - t0:.1f} s")
    n_msg = message_count(path)
    print(f"{path}: {os.path.getsize(path) / 1e6:.1f} MB, {n_msg} messages")

    same(load_old(path), load(path))
    print("per-message and fast load give identical frames (assert_frame_equal, exact)")

    t_old, t_new, t_raw = interleaved(
        [lambda: load_old(path), lambda: load(path), lambda: decompress_only(path)],
        args.repeat)
    print(f"load, per-message decoder: {t_old:7.3f} s  {n_msg / t_old / 1e3:8.0f} k msg/s")
    print(f"load, fast path:           {t_new:7.3f} s  {n_msg / t_new / 1e3:8.0f} k msg/s")
    print(f"decompress + CRC only:     {t_raw:7.3f} s  {n_msg / t_raw / 1e3:8.0f} k msg/s")
    print(f"load speed-up: {t_old / t_new:.1f}x (target >= 10x); fast load / decompress: "
          f"{t_new / t_raw:.1f}")

    codes: list[int] = []

    def check_old() -> None:
        with per_message_decoder():
            codes.append(cli_check(path))

    def check_new() -> None:
        codes.append(cli_check(path))

    c_old, c_new = interleaved([check_old, check_new], max(1, args.repeat - 1))
    if len(set(codes)) != 1:
        raise SystemExit(f"oatrace check exit codes differ between decoders: {codes}")
    print(f"oatrace check (load + certificates), per-message decoder: {c_old:7.3f} s")
    print(f"oatrace check (load + certificates), fast path:           {c_new:7.3f} s  "
          f"({c_old / c_new:.1f}x, exit {codes[0]})")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
