"""``completeness`` and the rule that a sample that could not be checked is no proof.

Each rule of the declared grid is broken once (a stretch of states gone, a duplicated or
out-of-order sample, an input missing at one step, no end event, no declaration), and a
gap in the middle of a committed recording must leave no per-sample certificate "holding".
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from oatrace.analysis.certificates import SUITES, Verdict, completeness, sos_chain_complete
from oatrace.trace import ControllerStep, Event, Input, State
from tests.analysis._scene import of_type, rec, run

ROOT = Path(__file__).resolve().parents[2]
GRID = {"grid.dt_ns": "500000000", "grid.first_step": "0", "grid.robots": "r0",
        "grid.per_step": "state,input,step"}


@pytest.fixture(scope="module")
def msgs():
    return run(steps=30)


def _drop(msgs, cls, indices):
    idx = [j for j, m in enumerate(msgs) if type(m) is cls]
    gone = {idx[i] for i in indices}
    return [m for j, m in enumerate(msgs) if j not in gone]


def test_an_intact_run_is_complete(msgs):
    c = completeness(rec(msgs, meta=GRID))
    assert c.verdict is Verdict.HOLDS, c.reason
    assert c.values["steps"] == 30
    assert "30 steps x 1 robot(s) x 3 topics" in c.reason


def test_no_declaration_is_inconclusive(msgs):
    c = completeness(rec(msgs))
    assert c.verdict is Verdict.INCONCLUSIVE
    assert "declares no sample grid" in c.reason


def test_a_stretch_of_states_missing_is_a_violation(msgs):
    c = completeness(rec(_drop(msgs, State, range(10, 16)), meta=GRID))
    assert c.verdict is Verdict.VIOLATED
    assert c.margin == -6
    assert "6 missing" in c.reason and "t=5 s" in c.where


def test_a_duplicated_sample_is_a_violation(msgs):
    i = next(j for j, m in enumerate(msgs) if type(m) is Input)
    c = completeness(rec([*msgs[: i + 1], msgs[i], *msgs[i + 1:]], meta=GRID))
    assert c.verdict is Verdict.VIOLATED and "duplicated" in c.reason


def test_an_out_of_order_sample_is_a_violation(msgs):
    idx = [j for j, m in enumerate(msgs) if type(m) is ControllerStep]
    out = list(msgs)
    out[idx[4]], out[idx[5]] = out[idx[5]], out[idx[4]]
    c = completeness(rec(out, meta=GRID))
    assert c.verdict is Verdict.VIOLATED and "out of order" in c.reason


def test_an_off_grid_sample_is_a_violation(msgs):
    st = of_type(msgs, State)[3]
    out = [dataclasses.replace(m, t_ns=m.t_ns + 100_000_000) if m is st else m for m in msgs]
    c = completeness(rec(out, meta=GRID))
    assert c.verdict is Verdict.VIOLATED
    assert "off the grid" in c.reason and "missing" in c.reason


def test_a_step_without_its_input_is_a_violation(msgs):
    c = completeness(rec(_drop(msgs, Input, [7]), meta=GRID))
    assert c.verdict is Verdict.VIOLATED and "/robot/r0/input" in c.where


def test_no_end_event_is_a_violation_unless_truncated(msgs):
    out = [m for m in msgs if not (type(m) is Event and m.kind == "end")]
    c = completeness(rec(out, meta=GRID))
    assert c.verdict is Verdict.VIOLATED and "no end-of-run event" in c.reason


def test_every_suite_starts_with_completeness():
    """A run's suite starts with the grid's completeness; an offline artefact (no samples)
    with its own count of the declared sets."""
    for name, suite in SUITES.items():
        assert suite[0] is (sos_chain_complete if name == "sos-offline" else completeness)


def _committed():
    from oatrace.record.reader import load

    out = []
    for p in sorted((ROOT / "recordings").glob("*.mcap")):
        r = load(str(p))
        if "grid.dt_ns" in r.meta and "tampered" not in p.name and r.robots:
            out.append((p.name, r))
    return out


@pytest.mark.parametrize("name", [n for n, _ in _committed()])
def test_a_gap_in_a_committed_recording_proves_nothing(name):
    """States 40..49 gone from the middle: no certificate that reads states may hold."""
    from oatrace.analysis.check import check_recording
    from oatrace.record.reader import load

    r = load(str(ROOT / "recordings" / name))
    topic = f"/robot/{r.robots[0]}/state"
    df = r.topics[topic]
    r.topics[topic] = df.drop(index=df.index[40:50]).reset_index(drop=True)
    certs = {c.name: c for c in check_recording(r).certificates}
    assert certs["completeness"].verdict is Verdict.VIOLATED
    assert certs["completeness"].margin == -10
    state_readers = [n for n, c in certs.items() if "unchecked_samples" in c.values
                     and c.values["unchecked_samples"] > 0]
    assert state_readers, "no certificate noticed the gap"
    for n in state_readers:
        assert certs[n].verdict is not Verdict.HOLDS, (n, certs[n].reason)


def test_the_shared_missing_count_follows_a_changed_topic(msgs):
    """The per-sample certificates share one count per recording; replacing a topic's frame
    afterwards must not reuse the stale count."""
    from oatrace.analysis.certificates import state_bounds

    r = rec(msgs, meta=GRID)
    assert state_bounds(r).verdict is Verdict.HOLDS
    df = r.topics["/robot/r0/state"]
    r.topics["/robot/r0/state"] = df.drop(index=df.index[5:8]).reset_index(drop=True)
    c = state_bounds(r)
    assert c.verdict is Verdict.INCONCLUSIVE and c.values["unchecked_samples"] == 3
