"""Is ``oatrace check`` bound by decoding? (SPEC §6: checks must cost <= 2x decoding.)

Builds a synthetic recording of N samples (default 100 000; one State, ControllerStep and
Input message per sample) of the double integrator hovering inside T_0 of a small
certified family (the test scene of tests/analysis/_scene.py: T_0 RPI with its local
gain, one-step sets around it, one box obstacle), writes it with the MCAP sink, then
times side by side:

1. plain decoding: mcap reader + protobuf ``FromString`` of every message;
2. ``oatrace.record.reader.load`` (decoding into DataFrames);
3. ``check_recording`` on the loaded recording (every certificate);

and prints the ratios check / decode and (load + check) / decode.

    python benchmarks/bench_check.py [--samples 100000] [--keep out.mcap]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def build(path: str, n_samples: int) -> None:
    from oatrace.core import Mode, SolverStats
    from oatrace.record import McapRecorder
    from oatrace.trace import ControllerStep, Event, Input, RunMeta, ScenarioChange, State
    from tests.analysis import _scene as S

    sets = S.design_sets()
    A, B, _ = S.model_mats()
    mi = S.model_info()
    T0 = sets[0]
    K, c = T0.K, T0.center
    rng = np.random.default_rng(0)
    W = rng.normal(size=(n_samples, 4))
    W *= (S.W_BOUND * rng.uniform(size=n_samples) ** 0.25 / np.linalg.norm(W, axis=1))[:, None]
    Z = np.empty((n_samples + 1, 4))
    U = np.empty((n_samples, 2))
    Z[0] = c + 0.01
    Acl = A + B @ K
    for i in range(n_samples):  # z+ = A z + B u + w, u = K (z - c): stays in T_0
        U[i] = K @ (Z[i] - c)
        Z[i + 1] = c + Acl @ (Z[i] - c) + W[i]
    Pinv = np.linalg.inv(T0.P)
    D = Z[:-1] - c
    gz = np.einsum("ij,jk,ik->i", D, Pinv, D)
    gu = np.einsum("ij,ij->i", U, U)
    meta = RunMeta(experiment="bench_check", seed=0, config_toml="", config_hash="0",
                   extra={"controller": "settheoretic-lti"})
    none = SolverStats.none()
    with McapRecorder(path, foxglove=False) as rec:
        rec.open(meta)
        for m in (mi, S.world(), *sets, ScenarioChange(t_ns=0, scenario=0, previous=-1)):
            rec.write(m)
        dt_ns = int(S.DT * 1e9)
        for i in range(n_samples):
            t = i * dt_ns
            rec.write(State(t_ns=t, robot="r0", z=Z[i]))
            rec.write(ControllerStep(
                t_ns=t, robot="r0", mode=Mode.LOCAL_GAIN, family=T0.family, k=0,
                target_family=T0.family, target_k=0, stats=none,
                decision={"gamma_z": gz[i : i + 1], "gamma_u": gu[i : i + 1]},
            ))
            rec.write(Input(t_ns=t, robot="r0", u=U[i], lower=mi.u_lower, upper=mi.u_upper))
        t = n_samples * dt_ns
        rec.write(State(t_ns=t, robot="r0", z=Z[-1]))
        rec.write(Event(t_ns=t, level="info", kind="end", text="end"))


def plain_decode(path: str) -> int:
    from mcap.reader import make_reader

    from oatrace.trace._pb import oatrace_pb2 as pb

    classes = {d.full_name: getattr(pb, name)
               for name, d in pb.DESCRIPTOR.message_types_by_name.items()}
    n = 0
    with open(path, "rb") as f:
        for schema, _channel, message in make_reader(f).iter_messages():
            cls = classes.get(schema.name)
            if cls is not None:
                cls.FromString(message.data)
                n += 1
    return n


def best_of(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", default=None, help="keep the recording at this path")
    args = ap.parse_args()

    from oatrace.analysis.check import check_recording
    from oatrace.record.reader import load

    tmp = None
    path = args.keep
    if path is None:
        tmp = tempfile.TemporaryDirectory()
        path = os.path.join(tmp.name, "bench.mcap")
    t0 = time.perf_counter()
    build(path, args.samples)
    print(f"built {args.samples} samples -> {os.path.getsize(path) / 1e6:.1f} MB "
          f"in {time.perf_counter() - t0:.1f} s")

    t_dec, n_msg = best_of(lambda: plain_decode(path), args.repeat)
    t_load, rec = best_of(lambda: load(path), args.repeat)
    t_chk, res = best_of(lambda: check_recording(rec, path=path), args.repeat)
    if not res.certificates:
        raise SystemExit(f"no certificate ran: {'; '.join(res.problems)}")
    print(f"plain decode (mcap + protobuf FromString): {t_dec:8.3f} s  ({n_msg} messages, "
          f"{n_msg / t_dec / 1e3:.0f} k msg/s)")
    print(f"load() into DataFrames:                    {t_load:8.3f} s")
    print(f"check_recording (all certificates):        {t_chk:8.3f} s  "
          f"({args.samples / t_chk / 1e6:.2f} M samples/s)")
    print(f"load() + check:                            {t_load + t_chk:8.3f} s")
    print(f"ratio check / decode:          {t_chk / t_dec:6.2f}  (target <= 2)")
    print(f"ratio (load + check) / decode: {(t_load + t_chk) / t_dec:6.2f}")
    for c in res.certificates:
        print(f"  {c.name:22s} {c.verdict.value:12s} {c.reason}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
