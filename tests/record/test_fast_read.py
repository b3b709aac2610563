"""The fast reader (whole-topic decoding) against the per-message decoder and protobuf.

- every committed recording and the major-1 fixture: every frame the `Recording` exposes
  equals the per-message decoder's, exactly, and the fast path is what decoded them;
- `_fastpb.parse` equals protobuf's own parse on random messages (NaN, inf, -0.0, huge
  and tiny magnitudes, empty repeated fields, omitted defaults, negative varints,
  unicode) and on non-canonical or broken encodings (unknown fields, duplicated fields,
  unpacked repeated doubles, overlong varints, random bytes);
- damaged files (cut, flipped byte) and a corrupt payload: same frames and problems;
- the fallback (too many layouts) gives the same frames.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from google.protobuf.descriptor import FieldDescriptor as FD
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_reader import same

from oatrace.core import Mode, SolverStats, SolveStatus
from oatrace.record import McapRecorder, ProblemKind, load
from oatrace.record.reader import _fastpb
from oatrace.record.reader._decode import Builder, _Spans
from oatrace.record.reader._framing import scan_file
from oatrace.record.reader._recording import load_per_message
from oatrace.trace import ControllerStep, Event, Input, RunMeta, State
from oatrace.trace._pb import oatrace_pb2 as pb

ROOT = Path(__file__).resolve().parents[2]
RECORDINGS = sorted((ROOT / "recordings").glob("*.mcap")) + [ROOT / "tests/data/small_v1.mcap"]


def assert_same(got, want) -> None:
    """Every frame and static part of two recordings is identical."""
    assert got.problems == want.problems
    assert got.truncated_at_s == want.truncated_at_s
    assert list(got.topics) == list(want.topics)
    for name in want.topics:
        pd.testing.assert_frame_equal(got.topics[name], want.topics[name], check_exact=True)
    assert list(got.plan_frames) == list(want.plan_frames)
    for r in want.plan_frames:
        pd.testing.assert_frame_equal(got.plans(r), want.plans(r), check_exact=True)
    assert got.robots == want.robots
    for r in want.robots:
        for series in ("states", "inputs", "steps", "features", "predictions"):
            try:
                w = getattr(want, series)(r)
            except KeyError:
                with pytest.raises(KeyError):
                    getattr(got, series)(r)
                continue
            pd.testing.assert_frame_equal(getattr(got, series)(r), w, check_exact=True)
    pd.testing.assert_frame_equal(got.events(), want.events(), check_exact=True)
    pd.testing.assert_frame_equal(got.scenarios(), want.scenarios(), check_exact=True)
    assert same(got.models, want.models) and same(got.world, want.world)
    assert same(got.sets, want.sets)
    assert same(got.prediction_messages, want.prediction_messages)
    assert got.meta == want.meta and got.config_toml == want.config_toml


def fast_series(path: str) -> dict[str, bool]:
    """Topic -> whether the fast parser (not the per-message fallback) decoded it."""
    b = Builder()
    scan_file(path, b.handler, b.settle)
    return {t: s.table is not None for t, s in b.series.items() if isinstance(s, _Spans)}


@pytest.mark.parametrize("path", RECORDINGS, ids=lambda p: p.name)
def test_committed_recordings_equal_the_per_message_decoder(path: Path) -> None:
    got, want = load(path), load_per_message(path)
    assert_same(got, want)
    if got.meta.get("controller") == "sos-offline":  # an offline artefact: sets, no series
        assert got.sets and not got.robots
        return
    decoded = fast_series(str(path))
    assert decoded and all(decoded.values()), decoded
    assert len(got.states(got.robots[0])) > 10


# -- the parser against protobuf ---------------------------------------------------------

_DOUBLES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, -2.2e-308, 1e-300, 1.7976931348623157e308, -1e308,
                     float("nan"), float("inf"), float("-inf")]),
)
_VEC = st.lists(_DOUBLES, max_size=4)
_I32 = st.one_of(st.integers(-(2**31), 2**31 - 1), st.sampled_from([0, -1, 1, 127, 128]))
_U32 = st.one_of(st.integers(0, 2**32 - 1), st.sampled_from([0, 1, 2, 127, 128]))
_U64 = st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([0, 1, 10**9, 2**63]))
_TEXT = st.one_of(st.sampled_from(["", "r0", "optimal", "local_gain"]), st.text(max_size=6))


def _matrix(draw: st.DrawFn) -> pb.Matrix:
    data = draw(_VEC)
    rows = draw(st.sampled_from([0, 1, len(data), 2]))
    cols = draw(st.sampled_from([0, 1, len(data), 3]))
    return pb.Matrix(rows=rows, cols=cols, data=data, ndim=draw(st.sampled_from([0, 1, 2])))


@st.composite
def _message(draw: st.DrawFn, kind: str) -> pb.Message:  # type: ignore[name-defined]
    head = {"schema_version": draw(_U32), "t_ns": draw(_U64), "robot": draw(_TEXT)}
    if kind == "State":
        return pb.State(**head, z=draw(_VEC))
    if kind == "Input":
        return pb.Input(**head, u=draw(_VEC), lower=draw(_VEC), upper=draw(_VEC))
    if kind == "Features":
        return pb.Features(**head, current=draw(_VEC), desired=draw(_VEC), depth=draw(_VEC),
                           camera=draw(_VEC), predicted=_matrix(draw))
    m = pb.ControllerStep(
        **head, mode=draw(_TEXT), family=draw(_TEXT), k=draw(_I32),
        target_family=draw(_TEXT), target_k=draw(_I32), fallback=draw(st.booleans()),
        scenario=draw(_I32),
    )
    if draw(st.booleans()):
        m.stats.CopyFrom(pb.SolverStats(
            solver=draw(_TEXT), status=draw(_TEXT), iterations=draw(_U32),
            solve_time_s=draw(_DOUBLES), objective=draw(_DOUBLES),
            primal_residual=draw(_DOUBLES), dual_residual=draw(_DOUBLES)))
    for _ in range(draw(st.integers(0, 3))):
        m.decision.add(name=draw(_TEXT)).value.CopyFrom(_matrix(draw))
    return m


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b, v = v & 0x7F, v >> 7
        out.append(b | (0x80 if v else 0))
        if not v:
            return bytes(out)


@st.composite
def _payload(draw: st.DrawFn, kind: str) -> bytes:
    """A serialized message, canonical or re-encoded in a way protobuf still reads (or not)."""
    m = draw(_message(kind))
    data = m.SerializeToString()
    how = draw(st.sampled_from(["canonical"] * 6 + ["unknown", "unknown16", "duplicate",
                                "overlong", "unpacked", "garbage", "cut"]))
    if how == "unknown":  # field 15, varint: kept by protobuf as an unknown field
        return data + b"\x78" + _varint(draw(_U64))
    if how == "unknown16":  # field 16: a two-byte tag
        return b"\x80\x01" + _varint(draw(_U32)) + data
    if how == "duplicate":  # schema_version again: the last one wins
        return data + b"\x08" + _varint(draw(_U32))
    if how == "overlong":  # schema_version with a padded varint, then the rest
        return b"\x08" + bytes([0x80 | (m.schema_version & 0x7F), 0x80, 0x00]) + data
    if how == "unpacked" and kind == "State":  # z as unpacked doubles (field 4, wire 1)
        z = b"".join(b"\x21" + struct.pack("<d", x) for x in m.z)
        return pb.State(schema_version=m.schema_version, t_ns=m.t_ns,
                        robot=m.robot).SerializeToString() + z
    if how == "garbage":
        return draw(st.binary(max_size=40))
    if how == "cut" and data:
        return data[: draw(st.integers(0, len(data) - 1))]
    return data


def _bits(values: list[float] | np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def check_table(t: _fastpb.Table, msgs: list, desc, path: tuple = ()) -> None:
    """Every field of protobuf's parse of ``msgs`` is in the table, bit for bit."""
    assert t.n == len(msgs)
    for f in desc.fields:
        p = (*path, f.name)
        vals = [getattr(m, f.name) for m in msgs]
        if f.type == FD.TYPE_MESSAGE and f.is_repeated:
            sub = t.repeated(p)
            occ = [(i, j, x) for i, v in enumerate(vals) for j, x in enumerate(v)]
            assert sub.parent.tolist() == [i for i, _, _ in occ]
            assert sub.pos.tolist() == [j for _, j, _ in occ]
            check_table(sub, [x for _, _, x in occ], f.message_type)
        elif f.type == FD.TYPE_MESSAGE:
            check_table(t, vals, f.message_type, p)
        elif f.is_repeated:
            assert f.type == FD.TYPE_DOUBLE
            lens, flat = t.ragged(p)
            assert lens.tolist() == [len(v) for v in vals]
            np.testing.assert_array_equal(_bits(flat), _bits([x for v in vals for x in v]))
        elif f.type == FD.TYPE_STRING:
            assert t.strings(p).tolist() == vals
        elif f.type == FD.TYPE_DOUBLE:
            np.testing.assert_array_equal(_bits(t.scalar(p, np.float64)), _bits(vals))
        elif f.type == FD.TYPE_BOOL:
            assert t.scalar(p, bool).tolist() == vals
        elif f.type in (FD.TYPE_FIXED64, FD.TYPE_UINT64):
            assert t.scalar(p, np.uint64).tolist() == vals
        else:
            assert t.scalar(p, np.int64).tolist() == vals, p


@pytest.mark.parametrize("kind", ["State", "Input", "ControllerStep", "Features"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_parser_equals_protobuf(kind: str, data: st.DataObject) -> None:
    payloads = data.draw(st.lists(_payload(kind), min_size=1, max_size=12))
    payloads = payloads * data.draw(st.integers(1, 3))  # layout groups of several messages
    cls = getattr(pb, kind)
    parsed = []
    for p in payloads:
        try:
            parsed.append(cls.FromString(p))
        except Exception:  # protobuf rejects it: the parser must drop it too
            pass
    pad = data.draw(st.integers(0, 3))  # payloads at odd offsets of a larger buffer
    buf = np.frombuffer(b"\xff" * pad + b"".join(payloads), dtype=np.uint8)
    lens = np.array([len(p) for p in payloads], dtype=np.intp)
    ends = np.cumsum(lens) + pad
    table = _fastpb.parse(cls, buf, ends - lens, ends)
    assert table is not None
    assert table.bad == len(payloads) - len(parsed)
    check_table(table, parsed, cls.DESCRIPTOR)


def test_parser_gives_up_past_max_layouts(monkeypatch) -> None:
    msgs = [pb.State(schema_version=2, t_ns=i, robot="r" * i, z=[1.0] * i) for i in range(5)]
    payloads = [m.SerializeToString() for m in msgs]
    buf = np.frombuffer(b"".join(payloads), dtype=np.uint8)
    lens = np.array([len(p) for p in payloads], dtype=np.intp)
    ends = np.cumsum(lens)
    assert _fastpb.parse(pb.State, buf, ends - lens, ends) is not None
    monkeypatch.setattr(_fastpb, "MAX_LAYOUTS", 3)
    assert _fastpb.parse(pb.State, buf, ends - lens, ends) is None


# -- recordings: varied values, damage, the fallback ---------------------------------------


def varied_run(path: str, n: int, seed: int = 3, chunk_size: int = 4096) -> None:
    """n steps with values that change the byte layout: zeros (omitted), NaN, inf, -0.0,
    negative ints, other modes and solvers, steps with and without decisions, a plan."""
    rng = np.random.default_rng(seed)
    specials = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e308, 5e-324, 1.0])
    meta = RunMeta(experiment="varied", seed=seed, config_toml="", config_hash="0")
    with McapRecorder(path, chunk_size=chunk_size, foxglove=False) as rec:
        rec.open(meta)
        for i in range(n):
            t = i * 50_000_000
            z = rng.normal(size=4)
            z[rng.random(4) < 0.2] = rng.choice(specials)
            rec.write(State(t_ns=t, robot="r0", z=z))
            rec.write(Input(t_ns=t, robot="r0", u=rng.normal(size=2) * (i % 2),
                            lower=np.array([-1.0, -1.0]), upper=np.array([1.0, 1.0])))
            stats = (SolverStats.none() if i % 3 else SolverStats(
                solver="clarabel", status=rng.choice(list(SolveStatus)),
                iterations=int(rng.integers(0, 300)), solve_time_s=float(rng.random()),
                objective=float(rng.choice(specials)), primal_residual=0.0,
                dual_residual=float(rng.random())))
            decision: dict[str, np.ndarray] = {}
            if i % 4:
                decision["gamma_z"] = np.array([rng.choice(specials)])
            if i % 5 == 0:
                decision["U"] = rng.normal(size=(3, 2))
            if i % 13 == 0:  # no status (the reader says "error"), one raw decision
                rec._write_raw("/controller/r0/step", pb.ControllerStep, t, pb.ControllerStep(
                    schema_version=2, t_ns=t, robot="r0", mode="online_qp",
                    stats=pb.SolverStats(solver="x", iterations=i),
                    decision=[pb.NamedArray(name="gamma_z", value=pb.Matrix(
                        rows=1, cols=1, data=[float(i)], ndim=1))],
                ).SerializeToString())
                continue
            rec.write(ControllerStep(
                t_ns=t, robot="r0", mode=Mode.LOCAL_GAIN if i % 7 else Mode.ONLINE_QP,
                family="scenario0" if i % 2 else f"obstacle{i % 3}", k=int(rng.integers(-2, 20)),
                target_family="scenario0", target_k=int(rng.integers(0, 3)), stats=stats,
                decision=decision, fallback=bool(i % 11 == 0), scenario=int(i % 3) - 1))
        rec.write(Event(t_ns=n * 50_000_000, level="info", kind="end", text="end"))


@pytest.fixture(scope="module")
def varied(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fast") / "varied.mcap"
    varied_run(str(path), 1500)
    return path


def test_varied_recording_equals_the_per_message_decoder(varied: Path) -> None:
    got = load(varied)
    assert got.problems == ()
    assert_same(got, load_per_message(varied))
    assert all(fast_series(str(varied)).values())
    assert len(got.plans()) == 3 * len([i for i in range(0, 1500, 5) if i % 13])


@pytest.mark.parametrize("cut", [0.31, 0.5, 0.77, 0.999])
def test_truncated_recording_fast_path(varied: Path, tmp_path: Path, cut: float) -> None:
    data = varied.read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(len(data) * cut)])
    got = load(p)
    if cut < 0.9:  # in the data section (else only the summary is lost)
        assert ProblemKind.TRUNCATED in [x.kind for x in got.problems]
        assert got.truncated_at_s is not None and 0 < len(got.states()) < 1500
    assert got.problems
    assert_same(got, load_per_message(p))
    assert all(fast_series(str(p)).values())


def test_flipped_byte_fast_path(varied: Path, tmp_path: Path) -> None:
    data = bytearray(varied.read_bytes())
    for at in (len(data) // 3, len(data) // 2):
        data[at] ^= 0x55
    p = tmp_path / "flipped.mcap"
    p.write_bytes(bytes(data))
    got = load(p)
    assert got.problems  # a corrupt chunk (or record) named, the rest read
    assert_same(got, load_per_message(p))


def test_corrupt_payload_is_counted_like_the_per_message_decoder(tmp_path: Path) -> None:
    p = tmp_path / "badpayload.mcap"
    meta = RunMeta(experiment="bad", seed=0, config_toml="", config_hash="0")
    with McapRecorder(p, foxglove=False) as rec:
        rec.open(meta)
        for i in range(200):
            rec.write(State(t_ns=i, robot="r0", z=np.array([float(i), 1.0])))
            if i % 50 == 7:  # a length prefix beyond the message: protobuf rejects it
                rec._write_raw("/robot/r0/state", pb.State, i, b"\x08\x02\x22\x40\x00")
    got = load(p)
    assert [x.kind for x in got.problems] == [ProblemKind.CORRUPT_MESSAGE]
    assert "4 message payloads do not parse" in got.problems[0].text
    assert len(got.states()) == 200
    assert_same(got, load_per_message(p))


def test_fallback_decoder_gives_the_same_frames(varied: Path, monkeypatch) -> None:
    monkeypatch.setattr(_fastpb, "MAX_LAYOUTS", 0)
    assert not any(fast_series(str(varied)).values())
    assert_same(load(varied), load_per_message(varied))
