"""The offline design has margins: a perturbation no test was tuned for still certifies.

A chain of hundreds of SDPs is not bit-reproducible across CPUs and BLAS builds (the same
experiment gave 398 sets on one machine and 463 on another), so nothing here compares a
design bit for bit. Instead the design is run under perturbations of the kind another
machine brings — another BLAS thread count, a start moved by 1e-9 m — and every
certificate of the resulting run must hold, with the set count within the tolerance that
``oatrace reproduce --redesign`` states.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cvxpy")

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.check import check_recording
from oatrace.analysis.compare import COUNT_RTOL
from oatrace.record.reader import recording_from_messages
from oatrace.sim import load_experiment, run_experiment
from oatrace.trace import MemoryRecorder

ROOT = Path(__file__).resolve().parents[2]


def _run(cfg):
    mem = MemoryRecorder()
    with mem:
        summary = run_experiment(cfg, mem)
    return summary, recording_from_messages(mem.messages, dict(mem.meta.extra), cfg.source)


def _assert_all_hold(rec):
    res = check_recording(rec)
    assert not res.problems, res.problems
    bad = [(c.name, c.verdict.value, c.reason) for c in res.certificates
           if c.verdict is not Verdict.HOLDS]
    assert not bad, bad


@pytest.fixture(scope="module")
def reference():
    import oatrace.record.reader as reader

    rec = reader.load(str(ROOT / "recordings" / "lti-single.mcap"))
    return sum(len(v) for v in rec.sets.values())


@pytest.mark.parametrize("perturbation", ["blas-2-threads", "start+1e-9"])
def test_the_lti_design_certifies_under_perturbation(perturbation, reference):
    import dataclasses

    from threadpoolctl import threadpool_limits

    cfg = load_experiment(str(ROOT / "experiments" / "lti-single.toml"))
    if perturbation == "start+1e-9":
        world = dataclasses.replace(cfg.world, start=cfg.world.start + np.array([1e-9, 0, 0, 0]))
        cfg = dataclasses.replace(cfg, spec=dataclasses.replace(cfg.spec, world=world))
        summary, rec = _run(cfg)
    else:
        with threadpool_limits(limits=2, user_api="blas"):
            summary, rec = _run(cfg)
    _assert_all_hold(rec)
    assert summary.reached_terminal_at is not None
    assert abs(summary.n_sets - reference) <= COUNT_RTOL * reference, (summary.n_sets, reference)
