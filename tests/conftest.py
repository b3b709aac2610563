"""Shared fixtures: one real closed-loop run of the set-theoretic controller on a small scene."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small.toml"


@pytest.fixture(scope="session")
def small_cfg():
    from oatrace.sim import load_experiment

    return load_experiment(str(SMALL))


@pytest.fixture(scope="session")
def small_prep(small_cfg):
    """The offline design of tests/data/small.toml (133 sets, ~3 s), made once: every run
    below is a fresh closed loop on it (``run`` builds new controllers each time)."""
    pytest.importorskip("cvxpy")
    from oatrace.sim import prepare

    return prepare(small_cfg)


@pytest.fixture(scope="session")
def small_run(small_prep):
    """(meta, messages, summary) of a real run on tests/data/small.toml (needs cvxpy)."""
    from oatrace.sim import run
    from oatrace.trace import MemoryRecorder

    rec = MemoryRecorder()
    with rec:
        summary = run(small_prep, rec)
    return rec.meta, list(rec.messages), summary


@pytest.fixture(scope="session")
def small_mcap(tmp_path_factory, small_prep):
    """Path of an MCAP recording of the small run (its sets: a --design-from source)."""
    from oatrace.record import McapRecorder
    from oatrace.sim import run

    path = tmp_path_factory.mktemp("rec") / "small.mcap"
    with McapRecorder(str(path)) as rec:
        run(small_prep, rec)
    return path


def pytest_sessionfinish(session, exitstatus):
    """In CI (CI=true) every dependency is installed, so any skip is unexpected: fail the run."""
    if os.environ.get("CI", "").lower() not in ("1", "true", "yes"):
        return
    tr = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = tr.stats.get("skipped", []) if tr else []
    if skipped and exitstatus == 0:
        tr.write_line(f"CI: {len(skipped)} unexpected skip(s) — failing the run", red=True)
        session.exitstatus = 1
