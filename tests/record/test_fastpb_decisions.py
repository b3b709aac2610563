"""Decision values of interleaved layout groups: the fast reader's `_decisions` and
`Table.repeated` against the per-message decoder.

A step may carry the same decision name twice (the per-message decoder keeps the later
value: it scatters rows in message order), and the layout groups of a topic interleave
by row (a value's varint or length changes the layout), so the rows of one key come
from several groups in no row order. The frames must still equal the reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_fast_read import assert_same, fast_series

from oatrace.record import McapRecorder, load
from oatrace.record.reader import _decode
from oatrace.record.reader._recording import load_per_message
from oatrace.trace import RunMeta
from oatrace.trace._pb import oatrace_pb2 as pb


def _step(i: int) -> pb.ControllerStep:
    """Step i: 'g' once or twice (the second value wins), 'h' a 1x1 or 2x1 value, and an
    iteration count whose varint width changes the layout every few rows."""
    g = [pb.NamedArray(name="g", value=pb.Matrix(rows=1, cols=1, data=[float(i)], ndim=1))]
    if i % 3 == 0:  # the same key again in this step
        g.append(pb.NamedArray(name="g", value=pb.Matrix(rows=1, cols=1, data=[-float(i)],
                                                         ndim=1)))
    rows = 2 if i % 4 == 1 else 1
    h = pb.NamedArray(name="h", value=pb.Matrix(rows=rows, cols=1, data=[0.5 * i] * rows,
                                                ndim=2))
    return pb.ControllerStep(
        schema_version=2, t_ns=i * 1_000_000, robot="r0", mode="online_qp",
        stats=pb.SolverStats(solver="s", status="optimal", iterations=(i % 5) * 100),
        decision=[*g, h] if i % 2 else [h, *g])


@pytest.fixture(scope="module")
def interleaved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("dec") / "interleaved.mcap"
    meta = RunMeta(experiment="interleaved", seed=0, config_toml="", config_hash="0")
    with McapRecorder(str(path), chunk_size=2048, foxglove=False) as rec:
        rec.open(meta)
        for i in range(400):
            rec._write_raw("/controller/r0/step", pb.ControllerStep, i * 1_000_000,
                           _step(i).SerializeToString())
    return path


def test_repeated_keys_in_interleaved_groups_equal_the_reference(interleaved: Path) -> None:
    got, want = load(interleaved), load_per_message(interleaved)
    assert all(fast_series(str(interleaved)).values())
    assert_same(got, want)
    steps = got.steps("r0")
    g = steps["g"].to_numpy()
    i = np.arange(400)
    np.testing.assert_array_equal(g, np.where(i % 3 == 0, -i, i).astype(float))
    assert len(got.plans("r0")) == 2 * len(i[i % 4 == 1])


def test_the_check_sees_a_lost_duplicate(interleaved: Path, monkeypatch) -> None:
    """The comparison above can fail: with the rows of every key reversed (a later
    duplicate now scattered first), the fast frame differs from the reference."""
    real = _decode._decisions

    def reversed_rows(d):  # type: ignore[no-untyped-def]
        return {k: (rows[::-1], np.asarray(flat).reshape(len(rows), -1)[::-1].ravel())
                for k, (rows, flat) in real(d).items()}

    monkeypatch.setattr(_decode, "_decisions", reversed_rows)
    got = load(interleaved)
    assert not got.steps("r0")["g"].equals(load_per_message(interleaved).steps("r0")["g"])
