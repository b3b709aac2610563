"""Sweeps that run: serial, the process pool and a real Dask LocalCluster (2 worker
processes on loopback); a failing run, a worker killed mid-sweep, resume after a
truncation, the design shipped once per worker."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from oatrace.sweep import (
    DaskEngine,
    Faults,
    ProcessEngine,
    SerialEngine,
    check_many,
    parse_vary,
    plan_sweep,
    run_sweep,
)

pytest.importorskip("cvxpy")


@pytest.fixture(scope="module")
def prep(small_prep):
    return small_prep


@pytest.fixture(scope="module")
def plan(small_cfg, prep):
    v = parse_vary("seed=0:3")
    return plan_sweep(small_cfg, [v], ["seed=0:3"], prep=prep, design="designed")


NAMES = ["seed=0", "seed=1", "seed=2"]


def _outcomes(d: Path) -> dict[str, dict]:
    return {p.name.removesuffix(".run.json"): json.loads(p.read_text())
            for p in d.glob("*.run.json")}


def test_a_failing_run_is_recorded_and_the_others_complete(tmp_path, plan, prep):
    res = run_sweep(plan, prep, tmp_path, SerialEngine(),
                    faults=Faults(raise_in=frozenset({"seed=1"})))
    assert res.failed == ["seed=1"]
    out = _outcomes(tmp_path)
    assert out["seed=1"]["status"] == "failed"
    assert "injected failure" in out["seed=1"]["error"]
    assert not (tmp_path / "seed=1.mcap").exists()
    assert not list(tmp_path.glob("*.part"))
    for n in ("seed=0", "seed=2"):
        assert out[n]["status"] == "ok" and out[n]["steps"] > 0
    manifest = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["name"] for r in manifest["runs"]] == NAMES
    assert manifest["runs"][2]["params"] == {"seed": 2}
    # each run's recording carries its own config and seed
    from oatrace.record import load

    rec = load(str(tmp_path / "seed=2.mcap"))
    assert rec.meta["seed"] == "2" and "seed = 2" in rec.config_toml


def test_resume_skips_whole_runs_and_redoes_truncated_and_failed(tmp_path, plan, prep):
    run_sweep(plan, prep, tmp_path, SerialEngine(),
              faults=Faults(raise_in=frozenset({"seed=1"})))
    from oatrace.record import load

    whole = tmp_path / "seed=0.mcap"
    cut = tmp_path / "seed=2.mcap"
    before = load(str(cut)).states()
    data = cut.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    mtime = whole.stat().st_mtime_ns
    res = run_sweep(plan, prep, tmp_path, SerialEngine())
    assert res.skipped == ("seed=0",)
    assert res.ran == 2 and not res.failed
    assert whole.stat().st_mtime_ns == mtime
    again = load(str(cut))  # the same run again, whole: the same states
    assert not again.problems and again.truncated_at_s is None
    pd.testing.assert_frame_equal(again.states(), before)
    assert {o["status"] for o in _outcomes(tmp_path).values()} == {"ok"}


def test_another_sweep_in_the_folder_is_refused(tmp_path, small_cfg, prep, plan):
    from oatrace.core import OatraceError

    run_sweep(plan, prep, tmp_path, SerialEngine(), faults=Faults(raise_in=frozenset(NAMES)))
    other = plan_sweep(small_cfg, [parse_vary("seed=5:6")], ["seed=5:6"], prep=prep,
                       design="designed")
    with pytest.raises(OatraceError, match="holds another sweep"):
        run_sweep(other, prep, tmp_path, SerialEngine())


def test_process_pool_retries_a_run_whose_worker_died(tmp_path, plan, prep):
    res = run_sweep(plan, prep, tmp_path, ProcessEngine(2),
                    faults=Faults(exit_once_in=frozenset({"seed=0"}),
                                  exit_in=frozenset({"seed=2"})))
    out = _outcomes(tmp_path)
    assert out["seed=0"]["status"] == "ok" and out["seed=0"]["attempts"] == 2
    assert out["seed=1"]["status"] == "ok" and out["seed=1"]["attempts"] == 1
    assert res.failed == ["seed=2"]
    assert "worker process died (exit code 3)" in out["seed=2"]["error"]
    assert out["seed=2"]["attempts"] == 2


def test_dask_local_cluster_runs_and_checks(tmp_path, plan, prep):
    pytest.importorskip("distributed")
    eng = DaskEngine(2, retries=1)
    try:
        assert len(eng.client.scheduler_info()["workers"]) == 2
        # the design's seam: DaskExecutor.map gives the results in the order of the items
        assert eng.executor.workers == 2
        assert list(eng.executor.map(abs, [-3, 1, -2, -7])) == [3, 1, 2, 7]
        res = run_sweep(plan, prep, tmp_path, eng,
                        faults=Faults(exit_once_in=frozenset({"seed=1"})))
        assert not res.failed and res.ran == 3
        out = _outcomes(tmp_path)
        assert out["seed=1"]["status"] == "ok"
        assert (tmp_path / ".seed=1.killed").exists()  # its first worker did die
        dask_checked = check_many([tmp_path], eng)
    finally:
        eng.close()
    serial = check_many([tmp_path], SerialEngine())
    assert [(r.path, [(c.name, c.verdict, c.margin) for c in r.certificates])
            for r in dask_checked] == [
        (r.path, [(c.name, c.verdict, c.margin) for c in r.certificates]) for r in serial]
    assert len(serial) == 3 and all(c.ok for r in serial for c in r.certificates)


def test_design_is_shipped_once_per_worker_not_per_run(tmp_path, plan, prep, monkeypatch):
    """The process pool sends the design to each worker once: count what goes down the
    pipes (the jobs themselves are the run's name, parameters and config text)."""
    import multiprocessing.connection as mpc

    from oatrace.sweep._sweep import Shared

    sent: list[str] = []
    orig = mpc.Connection.send

    def spy(self, obj):
        sent.append("shared" if isinstance(obj, Shared) else "other")
        return orig(self, obj)

    monkeypatch.setattr(mpc.Connection, "send", spy)
    run_sweep(plan, prep, tmp_path, ProcessEngine(2))
    assert sent.count("shared") == 2


def test_engine_choice_and_the_fallback_without_dask(monkeypatch):
    from oatrace.core import OatraceError
    from oatrace.sweep import _engines, make_engine

    assert isinstance(make_engine(None, workers=1), SerialEngine)
    assert isinstance(make_engine(None, workers=2), ProcessEngine)
    with pytest.raises(OatraceError, match="--scheduler needs --engine dask"):
        make_engine("process", scheduler="tcp://127.0.0.1:1")
    monkeypatch.setattr(_engines, "dask_available", lambda: False)
    with pytest.raises(OatraceError, match=r"pip install 'oatrace\[distributed\]'"):
        make_engine("dask", workers=2)


def test_cli_sweep_on_a_recorded_design(tmp_path, small_mcap):
    """oatrace sweep with --design-from: nothing designed, every run recorded, exit 0; a bad
    --vary key is one error line, exit 2."""
    from typer.testing import CliRunner

    from oatrace.cli import app

    small = Path(__file__).resolve().parents[1] / "data" / "small.toml"
    r = CliRunner().invoke(app, ["sweep", str(small), "--vary", "seed=0:2", "--design-from",
                                 str(small_mcap), "--engine", "serial", "--out",
                                 str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    assert f"design from {small_mcap}" in r.output
    assert "2 runs: 2 ran, 0 skipped (whole recordings), 0 failed" in r.output
    assert sorted(p.name for p in (tmp_path / "s").glob("*.mcap")) == ["seed=0.mcap",
                                                                       "seed=1.mcap"]
    bad = CliRunner().invoke(app, ["sweep", str(small), "--vary", "world.robot_radus=0.1",
                                   "--design-from", str(small_mcap)])
    assert bad.exit_code == 2
    assert bad.output.strip().splitlines() == [
        "error: --vary world.robot_radus=0.1: [world]: unknown key 'robot_radus' (did you "
        "mean 'robot_radius'?)"]
