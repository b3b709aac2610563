"""Switching-time sweeps of a recorded switching design (issue 9 item 0).

``--scene franze`` (default) runs, on the design stored in
``recordings/franze2015-lti.mcap`` (`families_from_sets`, no redesign), every schedule of

* one change, both directions (start in O1 and change to O2; start in O2 and change to
  O1), requested at every 0.5 s sample of the run without a change;
* two changes i -> i' at t1, i' -> i at t2, for t1 every 5 s sample at which the first
  change is admissible and t2 every later 5 s sample of that run;

``--scene sos`` the same on the SOS run ``recordings/franze2015.mcap`` (its recorded
chains, `prepare_from_recorded`; the chains' design-only certificates are run once), one
change at every 0.5 s sample and two changes at every 5 s sample;

``--scene tiny`` the same on the test scene ``tests/data/switching_tiny.{toml,mcap}`` with
one change at every 0.5 s sample and two changes at every 1 s sample (t1 and t2);

admission decided from the shared prefix (`oatrace.sim.switching_sweep`); admissible
schedules run as scheduled, inadmissible ones with ``assumption2 = "force"``. Each run is
certified by the switching suite (all but the two design-only certificates, which are run
once on the design). Writes ``benchmarks/results/<scene>-sweep.json``, which
``tests/sim/test_switching_sweep.py`` re-checks.

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tools/sweep_switching.py [--scene franze|tiny]
        [--part 1|2] [--merge]

``--part i`` sweeps only the runs that start in scenario i (two processes side by side);
``--merge`` joins the two parts into the result file.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENES = {
    # name: (recording, experiment TOML, result, one-change step [s], two-change step [s])
    "franze": (ROOT / "recordings" / "franze2015-lti.mcap",
               ROOT / "experiments" / "franze2015-lti.toml",
               ROOT / "benchmarks" / "results" / "franze2015-lti-sweep.json", 0.5, 5.0),
    "sos": (ROOT / "recordings" / "franze2015.mcap",
            ROOT / "experiments" / "franze2015.toml",
            ROOT / "benchmarks" / "results" / "franze2015-sweep.json", 0.5, 5.0),
    "tiny": (ROOT / "tests" / "data" / "switching_tiny.mcap",
             ROOT / "tests" / "data" / "switching_tiny.toml",
             ROOT / "benchmarks" / "results" / "switching-tiny-sweep.json", 0.5, 1.0),
}


def design_digest(sets: dict) -> str:
    """sha256 of every recorded set's family, index and numbers (the design swept): centre
    and P of an ellipsoid, the certificate data of an SOS set."""
    import numpy as np

    h = hashlib.sha256()
    for f in sorted(sets):
        for s in sorted(sets[f], key=lambda s: int(s.index)):
            h.update(f"{f}:{int(s.index)}".encode())
            arrays = ([s.center, s.P] if hasattr(s, "P") else
                      [v for c in s.certificates for _, v in sorted(dict(c.data).items())])
            for a in arrays:
                h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    return h.hexdigest()


def _grid(step: float, t_max: float) -> list[float]:
    """step, 2 step, ... before t_max [s] (a change due at the end of the run is never made)."""
    return [round(step * i, 9) for i in range(1, int(t_max / step) + 1)
            if step * i < t_max - 1e-9]


def run_part(scene: str, initial: int | None, step2: float | None = None) -> dict:
    """Sweep the runs of ``scene`` that start in ``initial`` (None: both)."""
    from oatrace.analysis.certificates import SUITES
    from oatrace.analysis.inmemory import certify_messages
    from oatrace.record.reader import load
    from oatrace.sim import load_experiment
    from oatrace.sim._switching import families_from_sets
    from oatrace.sim.loop import prepare_from_recorded
    from oatrace.sim.switching_sweep import sweep

    rec_path, toml, _, step_1, step_2 = SCENES[scene]
    step_2 = step_2 if step2 is None else step2
    rec = load(str(rec_path))
    cfg = load_experiment(str(toml))
    certify = certify_messages
    if scene == "sos":
        prep = prepare_from_recorded(cfg, rec.sets, rec.models)
        once = ("sos_one_step", "sos_chain_links", "sos_limits")  # the sets only
        design = {c.__name__: c(rec).verdict.value for c in SUITES["sos"] if c.__name__ in once}
        if any(v != "holds" for v in design.values()):
            raise SystemExit(f"the recorded chains do not certify: {design}")

        def certify(meta, msgs, src, shared):  # type: ignore[no-redef]
            return certify_messages(meta, msgs, src, shared, skip=once)
    else:
        prep = families_from_sets(cfg, rec.sets, rec.models["robot0"].params.switching)
    times = _grid(step_1, cfg.sim.duration_s)
    coarse = set(_grid(step_2, cfg.sim.duration_s))
    rows: list[dict] = []
    t0 = time.perf_counter()

    def progress(r) -> None:
        rows.append({
            "initial": r.initial,
            "schedule": [[t, s] for t, s in r.schedule],
            "admissible": list(r.admissible),
            "not_holding": {k: v for k, v in r.verdicts.items() if v != "holds"},
            "n_certificates": len(r.verdicts),
        })
        if len(rows) % 25 == 0:
            print(f"{len(rows)} runs, {time.perf_counter() - t0:.0f} s", file=sys.stderr)

    sweep(prep, times, certify, two_changes=True,
          second_times=lambda t1: sorted(t for t in coarse if t > t1) if t1 in coarse else [],
          initials=None if initial is None else (initial,), progress=progress)
    return {"rows": rows, "wall_s": time.perf_counter() - t0,
            "design_sha256": design_digest(rec.sets),
            "recording": str(rec_path.relative_to(ROOT)),
            "step_one_change_s": step_1, "step_two_changes_s": step_2}


ROW_FIELDS = ["initial", "schedule", "admissible", "not_holding", "n_certificates"]


def write(path: Path, res: dict) -> None:
    """The result as JSON, one run per line: rows are lists in the order of ROW_FIELDS."""
    head = {k: v for k, v in res.items() if k != "rows"}
    head["row_fields"] = ROW_FIELDS
    lines = [json.dumps([r[k] for k in ROW_FIELDS], separators=(",", ":"))
             for r in res["rows"]]
    text = json.dumps(head, indent=1)[:-2] + ',\n "rows": [\n  ' + ",\n  ".join(lines)
    path.write_text(text + "\n ]\n}\n")


def read(path: Path) -> dict:
    """A result written by `write`, rows as dicts."""
    res = json.loads(path.read_text())
    if "row_fields" in res:
        res["rows"] = [dict(zip(res["row_fields"], r, strict=True)) for r in res["rows"]]
    return res


def summarize(rows: list[dict]) -> dict:
    def kind(r: dict) -> str:
        return "one" if len(r["schedule"]) == 1 else "two"

    out: dict[str, dict[str, int]] = {}
    for r in rows:
        direction = f"O{r['initial']}->O{r['schedule'][0][1]}"
        key = f"{kind(r)} change(s), start {direction}"
        s = out.setdefault(key, {"runs": 0, "admitted": 0, "admitted_certified": 0,
                                 "inadmissible": 0, "inadmissible_flagged": 0})
        s["runs"] += 1
        if all(r["admissible"]):
            s["admitted"] += 1
            s["admitted_certified"] += not r["not_holding"]
        else:
            s["inadmissible"] += 1
            s["inadmissible_flagged"] += "violated" in (
                r["not_holding"].get("switching_admissible"),
                r["not_holding"].get("sos_switching_admissible"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", choices=sorted(SCENES), default="franze")
    ap.add_argument("--part", type=int, choices=(1, 2))
    ap.add_argument("--step2", type=float, help="two-change grid [s] (default: the scene's)")
    ap.add_argument("--merge", action="store_true")
    a = ap.parse_args()
    out = SCENES[a.scene][2]
    if a.merge:
        parts = [read(out.parent / f"{a.scene}-part{i}.json") for i in (1, 2)]
        assert parts[0]["design_sha256"] == parts[1]["design_sha256"]
        rows = [r for p in parts for r in p["rows"]]
        res = {k: v for k, v in parts[0].items() if k not in ("rows", "wall_s")}
        res["wall_s"] = sum(p["wall_s"] for p in parts)
        res["summary"] = summarize(rows)
        res["rows"] = rows
        write(out, res)
        print(json.dumps(res["summary"], indent=1))
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    res = run_part(a.scene, a.part, a.step2)
    dest = out.parent / f"{a.scene}-part{a.part}.json" if a.part else out
    if not a.part:
        res["summary"] = summarize(res["rows"])
    write(dest, res)
    print(json.dumps(summarize(res["rows"]), indent=1))


if __name__ == "__main__":
    main()
