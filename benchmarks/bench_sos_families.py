"""The experiment's SOS families designed serially and on 2 Dask workers, in one run.

Run: python benchmarks/bench_sos_families.py [--sets N] [--workers 2] [--out PATH]
[--scenario-guides] (defaults: the families of ``experiments/franze2015.toml``, the guide
chains T1, T2, SW21 as ``oatrace offline franze2015 --families`` designs them, 220, 209 and
236 sets; ~0.4 s per set, so ~4.5 min serial; ``--scenario-guides``: the two scenario
guides of ``SCENARIO_GUIDES`` measured before SW21; ``--sets`` shortens every family).

Prints, for each engine, the wall time of the whole design (Dask: including the start and
stop of its LocalCluster, also timed alone) and each family's finish time; the ratio
serial / parallel; that the two designs agree (largest |difference| of Q_k, P_k and the
Gram matrices); the artefact written from the parallel design (size) and its float
re-check by the recording checker (verdicts, seconds); the machine's load (``uptime``)
before and after. Target (issue 11, item 8): >= 1.8x with 2 workers, every family in
<= 5 minutes.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()


def _timed(specs, engine: str, workers: int) -> tuple[list, float, dict[str, float]]:
    from oatrace.sweep.sos_families import design_families

    t0 = time.perf_counter()
    finish: dict[str, float] = {}

    def progress(name: str, done: int, total: int) -> None:
        if done == total:
            finish[name] = time.perf_counter() - t0

    fams = design_families(specs, engine=engine, workers=workers, progress=progress)
    return fams, time.perf_counter() - t0, finish


def _diff(a: list, b: list) -> float:
    worst = 0.0
    for fa, fb in zip(a, b, strict=True):
        for s, t in zip(fa.sets, fb.sets, strict=True):
            worst = max(worst, float(np.abs(s.Q - t.Q).max()))
            if s.k:
                worst = max(worst, float(np.abs(s.P - t.P).max()))
                for g, h in zip(s.certificates, t.certificates, strict=True):
                    worst = max(worst, float(np.abs(g.gram - h.gram).max()))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=None, help="sets per family (default: guide)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="artefact (default: a temp file)")
    ap.add_argument("--scenario-guides", action="store_true",
                    help="the two scenario guides only (the measurement before SW21)")
    args = ap.parse_args()

    from oatrace.analysis.check import check_recording
    from oatrace.record import load
    from oatrace.sweep._engines import DaskEngine
    from oatrace.sweep.sos_families import experiment_specs, families_hash, write_families

    if args.scenario_guides:
        specs = experiment_specs(args.sets)
    else:
        from oatrace.cli._offline import run_specs
        from oatrace.sim import load_experiment

        root = Path(__file__).resolve().parents[1]
        specs = run_specs(load_experiment(str(root / "experiments" / "franze2015.toml")).spec,
                          args.sets)
    print(f"load before: {_uptime()}")
    print("families: " + ", ".join(f"{s.name} {len(s.trims) - 1} sets" for s in specs))  # type: ignore[arg-type]
    t0 = time.perf_counter()
    DaskEngine(args.workers).close()
    start = time.perf_counter() - t0
    print(f"Dask LocalCluster({args.workers} processes) start + stop alone: {start:.1f} s")

    serial, t_s, fin_s = _timed(specs, "serial", 1)
    print(f"serial: {t_s:.1f} s  (" + ", ".join(
        f"{f.name} done at {fin_s[f.name]:.1f} s, {f.wall_s / f.n_sets:.2f} s/set wall, "
        f"{f.cpu_s / f.n_sets:.2f} s/set CPU"
        for f in serial) + ")")
    par, t_p, fin_p = _timed(specs, "dask", args.workers)
    print(f"dask {args.workers} workers: {t_p:.1f} s incl. the cluster  (" + ", ".join(
        f"{f.name} done at {fin_p[f.name]:.1f} s, {f.wall_s / f.n_sets:.2f} s/set wall, "
        f"{f.cpu_s / f.n_sets:.2f} s/set CPU"
        for f in par) + ")")
    print(f"ratio serial / dask: {t_s / t_p:.2f}x (target >= 1.8x); without the cluster's "
          f"start/stop: {t_s / max(t_p - start, 1e-9):.2f}x")
    print(f"slowest family: serial {max(f.wall_s for f in serial):.1f} s of set time, "
          f"dask {max(fin_p.values()):.1f} s to its last set (target <= 300 s)")
    print(f"serial vs dask, largest |difference| of Q, P, Gram: {_diff(serial, par):.3g}")

    out = args.out or Path(tempfile.mkdtemp()) / "franze2015-sos-families.mcap"
    write_families(out, par, families_hash(specs))
    t0 = time.perf_counter()
    res = check_recording(load(out))
    t_c = time.perf_counter() - t0
    print(f"artefact {out}: {out.stat().st_size / 1e6:.2f} MB, "
          f"{sum(f.n_sets + 1 for f in par)} sets; float re-check {t_c:.1f} s: "
          + ", ".join(f"{c.name} {c.verdict.value}" for c in res.certificates))
    print(f"load after: {_uptime()}")


if __name__ == "__main__":
    main()
