"""`disturbance_bound` on a real closed-loop run (tests/conftest.py) and tampers of it."""

from __future__ import annotations

import dataclasses

import numpy as np

from oatrace.analysis.certificates import Verdict
from oatrace.analysis.certificates._common import fmt_t
from oatrace.analysis.certificates.generic.dynamics import disturbance_bound
from oatrace.record.reader import recording_from_messages
from oatrace.trace import ModelInfo, State


def _rec(msgs):
    return recording_from_messages(msgs, {}, None)


def _replace(msgs, pred, **changes):
    out = list(msgs)
    j = next(i for i, m in enumerate(out) if pred(m))
    out[j] = dataclasses.replace(out[j], **changes)
    return out, out[j]


def test_real_run_holds(small_run):
    _meta, msgs, _ = small_run
    c = disturbance_bound(_rec(msgs))
    assert c.verdict is Verdict.HOLDS, (c.where, c.reason)
    assert c.values["max_w_norm"] <= c.values["w_bound"]
    assert c.margin > 0
    assert set(c.evidence.columns) >= {"t", "residual_norm", "w_norm", "slack"}
    assert len(c.evidence) > 10


def test_tampered_state_is_violated_at_that_step(small_run):
    _meta, msgs, _ = small_run
    states = [m for m in msgs if isinstance(m, State)]
    mid = states[len(states) // 2]
    prev = states[len(states) // 2 - 1]
    bad, _ = _replace(msgs, lambda m: m is mid, z=mid.z + np.array([0.05, 0.0, 0.0, 0.0]))
    c = disturbance_bound(_rec(bad))
    assert c.verdict is Verdict.VIOLATED, c.reason
    assert c.margin < -0.04
    # the tampered state breaks the step into it (t_prev) and the step out of it (t_mid)
    assert fmt_t(prev.t_ns / 1e9) in c.where or fmt_t(mid.t_ns / 1e9) in c.where, c.where
    ev = c.evidence
    bad_t = set(ev.loc[ev["slack"] < 0, "t_ns"].astype(int))
    assert bad_t == {prev.t_ns, mid.t_ns}


def test_tampered_w_bound_is_violated(small_run):
    _meta, msgs, _ = small_run
    info = next(m for m in msgs if isinstance(m, ModelInfo))
    dyn = dataclasses.replace(info.params.dynamics, w_bound=1e-6)
    bad, _ = _replace(msgs, lambda m: m is info,
                      params=dataclasses.replace(info.params, dynamics=dyn))
    c = disturbance_bound(_rec(bad))
    assert c.verdict is Verdict.VIOLATED, c.reason
    assert c.values["w_bound"] == 1e-6
    assert c.margin < 0


def test_model_without_a_b_is_inconclusive(small_run):
    _meta, msgs, _ = small_run
    info = next(m for m in msgs if isinstance(m, ModelInfo))
    bad, _ = _replace(msgs, lambda m: m is info,
                      params=dataclasses.replace(info.params, dynamics=None))
    c = disturbance_bound(_rec(bad))
    assert c.verdict is Verdict.INCONCLUSIVE, c.reason
