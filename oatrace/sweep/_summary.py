"""``oatrace check DIR --engine ...``: many recordings checked in parallel, one summary.

`check_many` runs `oatrace.analysis.check.check_recording` on every recording of the
folders (on an engine of `oatrace.sweep._engines`; the per-sample evidence tables stay in
the workers). `summary_tables` turns the results into

* ``runs``: one row per (recording, certificate): verdict, margin, where, and the run's
  parameters from the sweep manifest (``sweep.json``, when the folder is a sweep), a
  parameter p as column ``p`` (a start draw's state z as ``start.z0``, ``start.z1``, ...);
* ``certificates``: one row per certificate: how many recordings hold / are violated /
  are inconclusive, the pass rate (holds / recordings checked), the worst margin and the
  recording that has it.

`write_summary` writes both as Parquet (``summary.parquet``: the certificates;
``summary-runs.parquet``: the runs) and the Markdown table ``summary.md``. This module
imports no plotting library: the figures are `oatrace.sweep._figures`.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from oatrace.analysis.check import CheckResult, check_paths
from oatrace.sweep._engines import Engine, SerialEngine


def check_one(shared: None, path: str) -> CheckResult:
    """Check one recording; the certificates without their evidence tables (small to ship)."""
    del shared
    (r,) = check_paths([path])
    return dataclasses.replace(r, certificates=tuple(
        dataclasses.replace(c, evidence=None) for c in r.certificates))


def recordings(paths: Sequence[Path]) -> list[str]:
    """The recordings of ``paths`` (a folder: its ``*.mcap``, sorted)."""
    out: list[str] = []
    for p in paths:
        out.extend(str(x) for x in sorted(p.glob("*.mcap"))) if p.is_dir() else out.append(
            str(p))
    return out


def check_many(paths: Sequence[Path], engine: Engine | None = None, *,
               on_progress: Callable[[int, int], None] | None = None) -> list[CheckResult]:
    """Every recording of ``paths`` checked on ``engine`` (default serial), in path order;
    on_progress(done, total) after each recording."""
    files = recordings(paths)
    if not files:
        return check_paths([str(p) for p in paths])  # the "no recording found" results
    engine = engine or SerialEngine()
    got: dict[int, CheckResult] = {}
    for r in engine.map_unordered(check_one, None, files):
        got[r.index] = r.value if r.value is not None else CheckResult(
            files[r.index], (), (f"could not be checked: {r.error}",))
        if on_progress is not None:
            on_progress(len(got), len(files))
    return [got[i] for i in range(len(files))]


def sweep_params(folder: Path) -> tuple[dict[str, dict[str, Any]], list[dict[str, Any]]]:
    """From a sweep folder: run name -> its parameters (scalars; a start state z becomes
    ``start.z0`` ...), and the outcomes of the runs that failed (``NAME.run.json``)."""
    m = folder / "sweep.json"
    if not m.is_file():
        return {}, []
    doc = json.loads(m.read_text(encoding="utf-8"))
    params: dict[str, dict[str, Any]] = {}
    failed: list[dict[str, Any]] = []
    for run in doc.get("runs", []):
        flat: dict[str, Any] = {}
        for k, v in run["params"].items():
            if isinstance(v, list):
                flat.update({f"{k}{i}": x for i, x in enumerate(v)})
            else:
                flat[k] = v
        params[run["name"]] = flat
        side = folder / f"{run['name']}.run.json"
        if side.is_file():
            o = json.loads(side.read_text(encoding="utf-8"))
            if o.get("status") == "failed":
                failed.append(o)
    return params, failed


def summary_tables(results: Sequence[CheckResult],
                   params: dict[str, dict[str, Any]] | None = None
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(runs, certificates): see the module docstring."""
    params = params or {}
    rows: list[dict[str, Any]] = []
    for r in results:
        stem = Path(r.path).stem
        for c in r.certificates:
            rows.append({"run": stem, "certificate": c.name, "verdict": c.verdict.value,
                         "margin": float(c.margin), "where": c.where or "",
                         "damaged": bool(r.problems), **params.get(stem, {})})
    runs = pd.DataFrame(rows)
    agg: list[dict[str, Any]] = []
    if not runs.empty:
        for name, g in runs.groupby("certificate", sort=False):
            finite = g[g["margin"].map(math.isfinite)]
            worst = finite.loc[finite["margin"].idxmin()] if len(finite) else None
            n = len(g)
            holds = int((g["verdict"] == "holds").sum())
            agg.append({
                "certificate": name, "recordings": n, "holds": holds,
                "violated": int((g["verdict"] == "violated").sum()),
                "inconclusive": int((g["verdict"] == "inconclusive").sum()),
                "pass_rate": holds / n,
                "worst_margin": math.nan if worst is None else float(worst["margin"]),
                "worst_run": "" if worst is None else str(worst["run"]),
                "worst_where": "" if worst is None else str(worst["where"]),
            })
    return runs, pd.DataFrame(agg)


def markdown(certs: pd.DataFrame, *, title: str, n_recordings: int,
             failed: Sequence[dict[str, Any]] = (), damaged: Sequence[str] = ()) -> str:
    """The Markdown summary: the certificate table, the runs that failed, damaged files."""
    lines = [f"# {title}", "",
             f"{n_recordings} recordings checked"
             + (f"; {len(failed)} runs failed before a recording was made" if failed else ""),
             ""]
    lines.append("| certificate | holds | violated | inconclusive | pass rate | worst margin "
                 "| worst run | where |")
    lines.append("|---|---:|---:|---:|---:|---:|---|---|")
    for row in certs.itertuples():
        where = str(row.worst_where).replace("|", "\\|")
        m = "" if not math.isfinite(row.worst_margin) else f"{row.worst_margin:.4g}"
        lines.append(f"| {row.certificate} | {row.holds} | {row.violated} | "
                     f"{row.inconclusive} | {row.pass_rate:.1%} | {m} | {row.worst_run} | "
                     f"{where} |")
    if failed:
        lines += ["", "Runs that failed:", ""]
        lines += [f"- {o['name']}: {o.get('error')}" for o in failed]
    if damaged:
        lines += ["", "Damaged recordings (verdicts cover the part that is whole):", ""]
        lines += [f"- {d}" for d in damaged]
    return "\n".join(lines) + "\n"


def write_summary(results: Sequence[CheckResult], out: Path, *, folder: Path | None = None
                  ) -> tuple[pd.DataFrame, pd.DataFrame, list[Path]]:
    """Write ``summary.md`` and the Parquet tables into ``out`` (a folder; a path ending in
    ``.md`` or ``.parquet`` names the summary, the others go next to it); ``folder``: the
    sweep folder whose manifest gives the parameters. Returns (runs, certificates, files);
    without pyarrow the tables are written as CSV instead."""
    params, failed = sweep_params(folder) if folder is not None else ({}, [])
    runs, certs = summary_tables(results, params)
    if out.suffix in (".md", ".parquet"):
        base, stem = out.parent, out.stem
    else:
        base, stem = out, "summary"
    base.mkdir(parents=True, exist_ok=True)
    damaged = [f"{Path(r.path).name}: {r.problems[0]}" for r in results if r.problems]
    md = base / f"{stem}.md"
    md.write_text(markdown(certs, title=f"Check summary of {folder or base}",
                           n_recordings=sum(bool(r.certificates) for r in results),
                           failed=failed, damaged=damaged), encoding="utf-8")
    files = [md]
    if importlib.util.find_spec("pyarrow") is None:
        for df, name in ((certs, stem), (runs, f"{stem}-runs")):
            df.to_csv(base / f"{name}.csv", index=False)
            files.append(base / f"{name}.csv")
    else:
        for df, name in ((certs, stem), (runs, f"{stem}-runs")):
            df.to_parquet(base / f"{name}.parquet", index=False)
            files.append(base / f"{name}.parquet")
    return runs, certs, files


__all__ = ["check_many", "check_one", "markdown", "recordings", "summary_tables",
           "sweep_params", "write_summary"]
