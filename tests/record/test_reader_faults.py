"""Reader on damaged files: truncation, flipped bytes, broken record headers, bad files."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer
from test_mcap_sink import synthetic_run, write_run
from test_reader import assert_same_recording

from oatrace.core import RecordingError
from oatrace.record import ProblemKind, iter_messages, load, recording_from_messages
from oatrace.trace import Message, file_descriptor_set
from oatrace.trace._pb import oatrace_pb2 as pb

_CHUNK_DATA = 9 + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8  # record header .. compressed data


class Layout:
    """Chunk offsets of an intact file and how many oatrace messages precede each chunk."""

    def __init__(self, path: str) -> None:
        self.data = Path(path).read_bytes()
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert summary is not None
            oatrace_ids = {c.id for c in summary.channels.values()
                           if summary.schemas[c.schema_id].name.startswith("oatrace.")}
            self.chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            self.first: list[int] = []  # oatrace messages before chunk i
            n = 0
            for ci in self.chunks:
                self.first.append(n)
                f.seek(ci.chunk_start_offset + 9)
                chunk = Chunk.read(ReadDataStream(f))
                n += sum(1 for r in breakup_chunk(chunk, validate_crc=True)
                         if getattr(r, "channel_id", None) in oatrace_ids)
            self.first.append(n)

    def whole_before(self, cut: int) -> int:
        """Number of chunks entirely before byte offset ``cut``."""
        return sum(ci.chunk_start_offset + ci.chunk_length <= cut for ci in self.chunks)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, list[Message], Layout]:
    meta, msgs = synthetic_run()
    path = str(tmp_path_factory.mktemp("faults") / "run.mcap")
    write_run(path, meta, msgs)
    return path, msgs, Layout(path)


def _write(tmp_path: Path, name: str, data: bytes) -> str:
    p = tmp_path / name
    p.write_bytes(data)
    return str(p)


def _kinds(rec) -> list[str]:
    return [p.kind for p in rec.problems]


def _flip(data: bytes, at: int) -> bytes:
    b = bytearray(data)
    b[at] ^= 0xFF
    return bytes(b)


def test_cut_at_half_reads_every_whole_chunk(run, tmp_path) -> None:
    path, msgs, lay = run
    cut = len(lay.data) // 2
    rec = load(_write(tmp_path, "cut.mcap", lay.data[:cut]))
    k = lay.whole_before(cut)
    assert 0 < k < len(lay.chunks)
    trunc = [p for p in rec.problems if p.kind == ProblemKind.TRUNCATED]
    assert len(trunc) == 1 and "truncated at t=" in trunc[0].text
    assert f"last whole chunk #{k - 1}" in trunc[0].text
    assert "records lost" in trunc[0].text
    assert rec.truncated_at_s == lay.chunks[k - 1].message_end_time / 1e9
    assert f"t={rec.truncated_at_s:.9g} s" in trunc[0].text
    want = recording_from_messages(msgs[: lay.first[k]], {}, None)
    assert_same_recording(rec, want)
    assert rec.meta["experiment"] == "synthetic" and rec.config_toml is not None
    assert 0 < len(rec.states()) < 2000


def test_flipped_byte_in_chunk_data_names_the_chunk_and_reads_the_rest(
    run, tmp_path
) -> None:
    path, msgs, lay = run
    i = len(lay.chunks) // 2
    ci = lay.chunks[i]
    at = ci.chunk_start_offset + _CHUNK_DATA + ci.compressed_size // 2
    rec = load(_write(tmp_path, "flip.mcap", _flip(lay.data, at)))
    bad = [p for p in rec.problems if p.kind == ProblemKind.CORRUPT_CHUNK]
    assert _kinds(rec) == [ProblemKind.CORRUPT_CHUNK]
    t0, t1 = ci.message_start_time / 1e9, ci.message_end_time / 1e9
    assert bad[0].text.startswith(
        f"chunk #{i} at byte offset {ci.chunk_start_offset} (t={t0:.9g}..{t1:.9g} s) is corrupt: "
    )
    assert bad[0].text.endswith("; skipped")
    want = recording_from_messages(msgs[: lay.first[i]] + msgs[lay.first[i + 1]:], {}, None)
    assert_same_recording(rec, want)
    cut_there = load(_write(tmp_path, "cut_there.mcap", lay.data[:at]))
    assert len(rec.states()) > len(cut_there.states())
    assert rec.truncated_at_s is None


def test_flipped_byte_and_cut_together(run, tmp_path) -> None:
    path, msgs, lay = run
    i = len(lay.chunks) // 3
    ci = lay.chunks[i]
    data = _flip(lay.data, ci.chunk_start_offset + _CHUNK_DATA + 5)
    cut = int(len(data) * 0.8)
    k = lay.whole_before(cut)
    rec = load(_write(tmp_path, "both.mcap", data[:cut]))
    kinds = _kinds(rec)
    assert ProblemKind.CORRUPT_CHUNK in kinds and ProblemKind.TRUNCATED in kinds
    assert any(f"chunk #{i} at byte offset {ci.chunk_start_offset}" in p.text
               for p in rec.problems)
    kept = msgs[: lay.first[i]] + msgs[lay.first[i + 1] : lay.first[k]]
    assert_same_recording(rec, recording_from_messages(kept, {}, None))


def test_lost_first_chunk_in_a_cut_file_keeps_later_channels(run, tmp_path) -> None:
    # chunk #0 holds the channel records; without a summary the reader maps later
    # messages through the "oatrace.channel" metadata records written outside the chunks
    path, msgs, lay = run
    data = _flip(lay.data, lay.chunks[0].chunk_start_offset + _CHUNK_DATA + 20)
    cut = int(len(data) * 0.6)
    k = lay.whole_before(cut)
    rec = load(_write(tmp_path, "first.mcap", data[:cut]))
    assert _kinds(rec) == [ProblemKind.CORRUPT_CHUNK, ProblemKind.TRUNCATED]
    assert rec.problems[0].text.startswith("chunk #0 at byte offset")
    # the static messages (model, world, sets) were in chunk #0: columns fall back to z0..
    assert rec.models == {} and rec.world is None
    kept = msgs[lay.first[1] : lay.first[k]]
    assert_same_recording(rec, recording_from_messages(kept, {}, None))
    assert list(rec.states().columns) == ["t_ns", "t", "z0", "z1", "z2", "z3"]


@pytest.mark.parametrize("field", ["length", "opcode"])
def test_broken_chunk_header_with_summary(run, tmp_path, field) -> None:
    path, msgs, lay = run
    i = len(lay.chunks) // 2
    ci = lay.chunks[i]
    b = bytearray(lay.data)
    if field == "length":
        b[ci.chunk_start_offset + 1 : ci.chunk_start_offset + 9] = struct.pack("<Q", 2**62)
    else:
        b[ci.chunk_start_offset] = 0x00
    rec = load(_write(tmp_path, f"hdr_{field}.mcap", bytes(b)))
    assert ProblemKind.CORRUPT_RECORD in _kinds(rec)
    missing = [p for p in rec.problems if p.kind == ProblemKind.MISSING_CHUNK]
    assert len(missing) == 1 and f"chunk #{i} at byte offset {ci.chunk_start_offset}" in (
        missing[0].text)
    want = recording_from_messages(msgs[: lay.first[i]] + msgs[lay.first[i + 1]:], {}, None)
    assert_same_recording(rec, want)


def test_broken_chunk_length_without_summary_resyncs(run, tmp_path) -> None:
    path, msgs, lay = run
    i = len(lay.chunks) // 3
    ci = lay.chunks[i]
    b = bytearray(lay.data)
    # a wrong length that still lands inside the chunk (a fixed one depends on the layout)
    b[ci.chunk_start_offset + 1 : ci.chunk_start_offset + 9] = struct.pack(
        "<Q", ci.chunk_length // 2)
    cut = int(len(b) * 0.7)
    k = lay.whole_before(cut)
    rec = load(_write(tmp_path, "hdr_trunc.mcap", bytes(b[:cut])))
    assert _kinds(rec) == [ProblemKind.CORRUPT_CHUNK, ProblemKind.TRUNCATED]
    assert rec.problems[0].text.startswith(
        f"chunk #{i} at byte offset {ci.chunk_start_offset} (t=")
    kept = msgs[: lay.first[i]] + msgs[lay.first[i + 1] : lay.first[k]]
    assert_same_recording(rec, recording_from_messages(kept, {}, None))


def test_cut_before_first_chunk(run, tmp_path) -> None:
    _path, _msgs, lay = run
    rec = load(_write(tmp_path, "early.mcap", lay.data[: lay.chunks[0].chunk_start_offset + 20]))
    assert rec.topics == {} and rec.truncated_at_s == 0.0
    assert "truncated at t=0 s (no whole chunk)" in rec.problems[0].text
    assert rec.meta["seed"] == "7"  # metadata sits before the first chunk
    tiny = load(_write(tmp_path, "tiny.mcap", lay.data[:30]))
    assert tiny.meta == {} and tiny.config_toml is None
    assert {ProblemKind.TRUNCATED, ProblemKind.MISSING_META, ProblemKind.MISSING_CONFIG} <= set(
        _kinds(tiny))


def test_never_a_traceback_on_damage(run, tmp_path) -> None:
    _path, _msgs, lay = run
    rng = np.random.default_rng(0)
    size = len(lay.data)
    p = tmp_path / "fuzz.mcap"
    for cut in np.linspace(9, size, 25).astype(int):
        p.write_bytes(lay.data[:cut])
        load(str(p))
    for _ in range(25):
        b = bytearray(lay.data)
        for at in rng.integers(8, size, size=3):
            b[at] ^= int(rng.integers(1, 256))
        p.write_bytes(bytes(b[: int(rng.integers(size // 2, size + 1))]))
        try:
            load(str(p))
        except RecordingError:
            pass  # e.g. a flip that turns schema_version into another major


@pytest.mark.parametrize(
    "content, match",
    [(b"", "empty"), (b"hello, this is not mcap at all", "not an MCAP file"), (b"\x89MC", "not")],
)
def test_not_mcap_raises_one_line(tmp_path, content, match) -> None:
    path = _write(tmp_path, "bad.mcap", content)
    for reader in (load, iter_messages):
        with pytest.raises(RecordingError, match=match) as e:
            reader(path)
        assert "\n" not in str(e.value)


def test_missing_file_raises_recording_error(tmp_path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        load(str(tmp_path / "nope.mcap"))


def _bare_file(path: str, schema: str, topic: str, payload: bytes,
               metadata: dict[str, str] | None = None) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        if metadata is not None:
            w.add_metadata("oatrace", metadata)
        sid = w.register_schema(name=schema, encoding="protobuf", data=file_descriptor_set())
        cid = w.register_channel(topic=topic, message_encoding="protobuf", schema_id=sid)
        w.add_message(cid, log_time=0, data=payload, publish_time=0)
        w.finish()


def test_unknown_schema_major_version(tmp_path) -> None:
    p = str(tmp_path / "v3.mcap")
    _bare_file(p, "oatrace.State", "/robot/r0/state",
               pb.State(schema_version=3, t_ns=0, robot="r0", z=[1.0]).SerializeToString())
    with pytest.raises(RecordingError, match="version 3; this oatrace reads versions 1 and 2"):
        load(p)
    with pytest.raises(RecordingError, match="version 3"):
        iter_messages(p)
    _bare_file(p, "oatrace.ModelInfo", "/robot/r0/model",
               pb.ModelInfo(schema_version=3, robot="r0").SerializeToString())
    with pytest.raises(RecordingError, match="version 3"):
        load(p)
    _bare_file(p, "oatrace.State", "/robot/r0/state",
               pb.State(schema_version=1, t_ns=0, robot="r0", z=[1.0]).SerializeToString(),
               metadata={"schema_major": "3"})
    with pytest.raises(RecordingError, match="major version 3; this oatrace reads versions"):
        load(p)


def test_unknown_oatrace_schema_is_reported_not_fatal(tmp_path) -> None:
    p = str(tmp_path / "newtype.mcap")
    _bare_file(p, "oatrace.FutureThing", "/future", b"\x08\x01")
    rec = load(p)
    assert ProblemKind.UNKNOWN_SCHEMA in _kinds(rec)
    assert rec.topics == {}


def test_run_that_never_closed_is_readable(tmp_path) -> None:
    # a crashed process: the recorder is never closed, the file has no summary/footer
    from oatrace.record import McapRecorder

    meta, msgs = synthetic_run(1500)
    path = str(tmp_path / "crashed.mcap")
    rec = McapRecorder(path)
    try:
        rec.open(meta)
        for m in msgs:
            rec.write(m)
        got = load(path)
    finally:
        rec.close()
    assert ProblemKind.TRUNCATED in _kinds(got)
    assert got.truncated_at_s is not None and 0 < got.truncated_at_s < 15.0
    assert 0 < len(got.states()) < 1500
    assert got.meta["experiment"] == "synthetic" and got.config_toml is not None
    assert load(path).problems == ()
