"""MCAP framing and salvage: file bytes -> (channel, payload) calls and `ReadProblem`s.

Reading never raises on damage it can work around; it collects `ReadProblem`s:

- a chunk whose compressed data or CRC is bad is named (``chunk #i at byte offset O
  (t=a..b s)``) and skipped, the rest is read;
- a record header that is unreadable (e.g. a corrupted length field) is skipped by
  resynchronising on the next chunk (from the summary's chunk index when the file has
  one, else by finding the next well-formed chunk header);
- a file cut short (a crashed run) is read up to its last whole chunk and reported
  as ``truncated at t=... s``.

It raises `oatrace.core.RecordingError` (one line) only when nothing sensible can be
read: an empty file, not an MCAP file, or a metadata schema major this oatrace does not
read. The record framing (opcode u8, length u64, little-endian) and the record classes
come from the ``mcap`` package (`mcap.records`), whose ``breakup_chunk`` logic is
reproduced in `_chunk_records` with offsets and without a Python object per message.
This module knows nothing of protobuf: a `Handler` per channel takes the payloads.

Fast path: a chunk whose records are exactly its messages, at the offsets listed by
the MessageIndex records that follow it (what `mcap.writer.Writer` writes for every
chunk without a schema or channel record), is split with numpy (the listed offsets
verified against the record lengths: the split is the one a record-by-record walk
gives) and its messages go in bulk to the handlers that have ``add_batch``. Such chunks
are handed over together (`Scanner.flush`) before anything else is read or reported,
so handlers see messages in file order. Other chunks (with definitions, without or with
an unreadable message index) are walked record by record (`_chunk_records`).
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from io import BytesIO
from typing import NamedTuple

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Metadata, Schema
from mcap.stream_reader import CRCValidationError

from oatrace.core import NS_PER_S, RecordingError
from oatrace.record._layout import (
    CONFIG_ATTACHMENT,
    ENCODING,
    RUN_METADATA,
    is_channel_metadata,
)
from oatrace.trace import SUPPORTED_MAJORS

__all__ = ["Handler", "ProblemKind", "ReadProblem", "Scan", "scan_file"]


class ProblemKind(StrEnum):
    """What went wrong while reading (compares equal to its string value)."""

    TRUNCATED = "truncated"  # the file ends inside a record (crashed run)
    CORRUPT_CHUNK = "corrupt_chunk"  # a chunk failed decompression / CRC; skipped
    CORRUPT_RECORD = "corrupt_record"  # a record header or non-chunk record is unreadable
    MISSING_CHUNK = "missing_chunk"  # the summary lists a chunk the scan could not reach
    BAD_SUMMARY = "bad_summary"  # footer or summary section unreadable
    MISSING_META = "missing_meta"  # no ``oatrace`` metadata record
    MISSING_CONFIG = "missing_config"  # no ``config.toml`` attachment
    UNKNOWN_CHANNEL = "unknown_channel"  # messages whose channel record was lost
    UNKNOWN_SCHEMA = "unknown_schema"  # an oatrace.* schema this version does not know
    CORRUPT_MESSAGE = "corrupt_message"  # a message payload that does not parse


@dataclass(frozen=True, slots=True)
class ReadProblem:
    """One problem found while reading; ``text`` is a complete sentence for the user."""

    kind: ProblemKind
    text: str

    def __str__(self) -> str:
        return self.text


Handler = Callable[[bytes, int], None]
"""Takes one message's (payload, log_time_ns) of a channel."""
HandlerFactory = Callable[[str, str], Handler | None]
"""(topic, schema name) -> the channel's `Handler`, or None to skip the channel."""


_MAGIC = b"\x89MCAP0\r\n"

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, crc
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_CHUNK_INDEX, _OP_ATTACHMENT = 0x06, 0x07, 0x08, 0x09
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_KNOWN_OPS = frozenset(range(0x01, 0x10))
_BLOCK = 32 << 20  # arena block [B]; the first is the summary's total when known
_BLOCK_MAX = 1 << 31  # a larger chunk (or a damaged size field) is read the usual way
_RESYNC_MARKS = (b"\x04\x00\x00\x00zstd", b"\x03\x00\x00\x00lz4")


def _fmt_s(t_ns: int) -> str:
    return f"{t_ns / NS_PER_S:.9g}"


def _stream(data: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(data))


class _ChunkIndex(NamedTuple):
    """The fields of an MCAP ChunkIndex record that the scan uses."""

    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    uncompressed_size: int

    @classmethod
    def read(cls, body: bytes) -> _ChunkIndex:
        """Parse a ChunkIndex record body (as `mcap.records.ChunkIndex.read`, by struct)."""
        t0, t1, offset, _length, map_len = struct.unpack_from("<QQQQI", body, 0)
        pos = 36 + map_len
        _index_len, comp_len = struct.unpack_from("<QI", body, pos)
        pos += 12
        body[pos : pos + comp_len].decode("utf-8")
        _csize, usize = struct.unpack_from("<QQ", body, pos + comp_len)
        return cls(t0, t1, offset, usize)


class _Chan(NamedTuple):
    topic: str
    schema: str
    encoding: str


@dataclass
class Scan:
    meta: dict[str, str] = field(default_factory=dict)
    config: str | None = None
    problems: list[ReadProblem] = field(default_factory=list)
    truncated_at_s: float | None = None


class _Decompressor:
    def __init__(self) -> None:
        import zstandard

        self.zstd = zstandard
        self.dctx = zstandard.ZstdDecompressor()

    def __call__(self, compression: str, data: bytes, size: int) -> bytes:
        if compression == "zstd":
            return self.dctx.decompress(data, max_output_size=size)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.decompress(data)
        if compression == "":
            return data
        raise ValueError(f"unsupported compression {compression!r}")

    def into(self, data: bytes | memoryview, out: memoryview) -> bool:
        """Decompress one zstd frame into ``out``; True iff it fills ``out`` exactly."""
        try:
            r = self.dctx.stream_reader(data)
            n, size = 0, len(out)
            while n < size:
                k = r.readinto(out[n:])
                if not k:
                    return False
                n += k
            return not r.read(1)
        except Exception:  # zstd: the caller decodes it again for the error text
            return False

    def partial(self, compression: str, data: bytes) -> bytes:
        if compression == "zstd":
            return self.dctx.decompressobj().decompress(data)
        return data if compression == "" else b""


def _parse_chunk(body: bytes | memoryview, view: bool = False
                 ) -> tuple[int, int, int, int, str, bytes | memoryview]:
    """Chunk record body -> (start, end, uncompressed size, crc, compression, data);
    ``view``: data as a view of body (no copy)."""
    start, end, usize, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = bytes(body[pos : pos + clen]).decode("utf-8")
    pos += clen
    (dlen,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + dlen > len(body):
        raise ValueError(f"chunk data length {dlen} exceeds its record")
    if view:
        return start, end, usize, crc, compression, memoryview(body)[pos : pos + dlen]
    return start, end, usize, crc, compression, body[pos : pos + dlen]


def _chunk_records(raw: bytes) -> list[tuple[int, int, int, bytes]]:
    """Uncompressed chunk data -> [(opcode, channel id, log time, payload)] (cf. breakup_chunk).

    Message records give (5, channel, log_time, data); schema/channel records give
    (op, 0, 0, body). Raises ValueError on a record that overruns the chunk.
    """
    out: list[tuple[int, int, int, bytes]] = []
    rec = _REC.unpack_from
    msg = _MSG.unpack_from
    pos, end = 0, len(raw)
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"record header cut at chunk byte {pos}")
        op, ln = rec(raw, pos)
        pos += 9
        nxt = pos + ln
        if nxt > end:
            raise ValueError(f"record of {ln} bytes overruns the chunk at chunk byte {pos - 9}")
        if op == _OP_MESSAGE:
            cid, _seq, log_time, _pub = msg(raw, pos)
            out.append((op, cid, log_time, raw[pos + 22 : nxt]))
        elif op == _OP_SCHEMA or op == _OP_CHANNEL:
            out.append((op, 0, 0, raw[pos:nxt]))
        pos = nxt
    return out


def _at(a: np.ndarray, at: np.ndarray, dtype: str) -> np.ndarray:
    """Values of ``dtype`` (little-endian) at the byte offsets ``at`` of the uint8 array a."""
    size = np.dtype(dtype).itemsize
    return np.ndarray((len(a) - size + 1,), dtype=dtype, buffer=a, strides=(1,))[at]


def _u64(a: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Little-endian u64 at the byte offsets ``at`` of the uint8 array ``a`` (at + 8 <= len)."""
    return _at(a, at, "<u8")


_MESSAGE_INDEX = struct.Struct("<BQHI")  # opcode, length, channel id, records length


def _message_index(mm: mmap.mmap, at: int, size: int) -> np.ndarray | None:
    """Sorted chunk offsets listed by the MessageIndex records from byte ``at`` on."""
    entries: list[bytes] = []
    unpack = _MESSAGE_INDEX.unpack_from
    while at + 15 <= size:
        op, ln, _cid, rlen = unpack(mm, at)
        if op != _OP_MESSAGE_INDEX:
            break
        if ln < 6 or 6 + rlen > ln or rlen % 16 or at + 9 + ln > size:
            return None
        entries.append(mm[at + 15 : at + 15 + rlen])
        at += 9 + ln
    offs = np.frombuffer(b"".join(entries), dtype="<u8")[1::2]  # (log time, offset) pairs
    return np.sort(offs) if offs.size else None


class _Pending(NamedTuple):
    """A whole chunk (CRC verified) whose records are split at the next `Scanner.flush`."""

    block: np.ndarray  # the arena block holding its uncompressed bytes
    at: int  # their offset in the block
    size: int
    index_at: int  # file offset of the MessageIndex records after the chunk
    number: int
    end_ns: int  # message end time of the chunk
    pos: int  # file offset of the chunk record
    start_ns: int  # message start time of the chunk


class _Split(NamedTuple):
    """The records of the pending chunks of one arena block (see `_split`)."""

    block: np.ndarray  # the arena block, the chunks back to back
    at: np.ndarray  # (m,) record offsets in the block, chunk by chunk
    ends: np.ndarray  # (m,) record ends (meaningful in good chunks only)
    head: np.ndarray  # (m, 16) uint8: the first 16 bytes of each record
    first: np.ndarray  # (chunks + 1,) chunk k's records are [first[k], first[k + 1])
    good: np.ndarray  # (chunks,) bool: the chunk split as listed


def _split(pending: list[_Pending], listed: list[np.ndarray | None]) -> _Split:
    """Chunks of one arena block split at their ``listed`` message offsets.

    A chunk splits as listed when its records are exactly message records at those
    offsets, each one's length leading to the next and the last to the chunk's end: the
    split a record-by-record walk gives. The record headers are gathered once (16 bytes
    each: opcode, length, channel id) and every test runs over all records at once.
    """
    a = pending[0].block  # one block, the chunks back to back
    n = len(pending)
    sizes = np.fromiter((p.size for p in pending), dtype=np.int64, count=n)
    base = np.fromiter((p.at for p in pending), dtype=np.int64, count=n)
    counts = np.fromiter((0 if x is None else x.size for x in listed), dtype=np.int64, count=n)
    first = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=first[1:])
    good = (counts > 0) & (sizes >= 31)  # a message record has 9 + 22 header bytes
    if not good.any():
        z = np.zeros(0, dtype=np.int64)
        return _Split(a, z, z, np.zeros((0, 16), np.uint8), first, good)
    rel = np.concatenate([x for x in listed if x is not None])  # u64, sorted per chunk
    fits = rel <= np.repeat(np.maximum(sizes - 31, 0).astype(np.uint64), counts)
    at = rel.view(np.int64) + np.repeat(base, counts)
    if not fits.all():  # (u64 garbage): read a harmless place, the chunk is not good
        at[~fits] = 0
    head = np.ndarray((len(a) - 15,), dtype="V16", buffer=a, strides=(1,))[at]
    head = head.view(np.uint8).reshape(len(at), 16)
    lens = np.ndarray((len(at),), dtype="<u8", buffer=head, offset=1, strides=(16,))
    ok = fits & (head[:, 0] == _OP_MESSAGE) & (lens - np.uint64(22) <= np.uint64(1 << 40))
    ends = at + 9 + lens.view(np.int64)
    has = counts > 0
    nxt = np.empty_like(at)
    nxt[:-1] = at[1:]
    nxt[first[1:][has] - 1] = (base + sizes)[has]
    ok &= ends == nxt
    ok[first[:-1][has]] &= at[first[:-1][has]] == base[has]
    if not ok.all():
        chunk = np.repeat(np.arange(n), counts)
        good &= np.bincount(chunk[~ok], minlength=n) == 0
    return _Split(a, at, ends, head, first, good)


def _count_messages(raw: bytes) -> int:
    n, pos, end = 0, 0, len(raw)
    while pos + 9 <= end:
        op, ln = _REC.unpack_from(raw, pos)
        pos += 9 + ln
        if pos > end:
            break
        n += op == _OP_MESSAGE
    return n


def scan_file(path: str, handler: HandlerFactory, settle: Callable[[], int] | None = None
              ) -> Scan:
    """Scan one MCAP file, calling ``handler``'s Handlers with every message it can reach.

    settle: called once after the last message, before the problems are summed up; it
    returns how many payloads the handlers kept for later could not decode.
    Raises RecordingError for a missing, empty or non-MCAP file or an unknown schema major.
    """
    try:
        size = os.path.getsize(path)
        f = open(path, "rb")  # closed below
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except OSError as e:
        raise RecordingError(f"{path}: cannot open ({e.strerror or e})") from None
    with f:
        if size == 0:
            raise RecordingError(f"{path} is empty (0 bytes), not an MCAP recording")
        if size < len(_MAGIC) or f.read(len(_MAGIC)) != _MAGIC:
            raise RecordingError(f"{path} is not an MCAP file (bad magic bytes)")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            return Scanner(path, mm, size, handler, settle).run()


class Scanner:
    def __init__(
        self, path: str, mm: mmap.mmap, size: int, handler: HandlerFactory,
        settle: Callable[[], int] | None = None,
    ) -> None:
        self.path, self.mm, self.size, self.make_handler = path, mm, size, handler
        self.settle = settle
        self.pending: list[_Pending] = []
        self.arena: np.ndarray | None = None  # uncompressed chunks, back to back
        self.arena_at = 0
        self.block_size = _BLOCK
        self.last_before_pending: tuple[int, int] | None = None
        self.out = Scan()
        self.schemas: dict[int, tuple[str, str]] = {}  # id -> (name, encoding)
        self.channels: dict[int, _Chan] = {}
        self.handlers: dict[int, Handler | None] = {}
        self.unknown: dict[int, int] = {}  # channel id -> messages skipped
        self.unknown_schemas: set[str] = set()
        self.bad_messages = 0
        self.chunk_index: list[_ChunkIndex] = []  # from the summary, when readable
        self.chunk_no: dict[int, int] = {}  # chunk offset -> number (from the summary)
        self.visited: set[int] = set()
        self.n_chunks = 0
        self.last_whole: tuple[int, int] | None = None  # (chunk number, end time ns)
        self.whole_messages = 0  # messages and uncompressed bytes of the chunks read
        self.whole_bytes = 0
        self.decompress = _Decompressor()

    def problem(self, kind: ProblemKind, text: str) -> None:
        self.flush()
        self.out.problems.append(ReadProblem(kind, text))

    # -- summary --------------------------------------------------------------------

    def read_summary(self) -> bool:
        """Load schemas, channels and the chunk index from the summary; False if absent."""
        mm, size = self.mm, self.size
        flen = _FOOTER.size
        if size < 2 * len(_MAGIC) + flen or mm[size - 8 : size] != _MAGIC:
            return False
        fstart = size - 8 - flen
        op, ln, sstart, _soff, crc = _FOOTER.unpack_from(mm, fstart)
        if op != _OP_FOOTER or ln != 20:
            return False
        if sstart == 0:
            return True  # a valid file without summary
        if not (8 < sstart <= fstart):
            self.problem(ProblemKind.BAD_SUMMARY, f"the footer points outside the file "
                         f"(summary start {sstart}); data section read sequentially")
            return False
        summary = mm[sstart:fstart]
        if crc != 0 and zlib.crc32(mm[fstart : fstart + 1 + 8 + 16], zlib.crc32(summary)) != crc:
            self.problem(ProblemKind.BAD_SUMMARY, "the summary section fails its CRC; "
                         "data section read sequentially without it")
            return False
        schemas: dict[int, tuple[str, str]] = {}
        channels: list[Channel] = []
        index: list[_ChunkIndex] = []
        try:
            pos = 0
            while pos < len(summary):
                op, ln = _REC.unpack_from(summary, pos)
                body = summary[pos + 9 : pos + 9 + ln]
                pos += 9 + ln
                if op == _OP_SCHEMA:
                    s = Schema.read(_stream(body))
                    schemas[s.id] = (s.name, s.encoding)
                elif op == _OP_CHANNEL:
                    channels.append(Channel.read(_stream(body)))
                elif op == _OP_CHUNK_INDEX:
                    index.append(_ChunkIndex.read(body))
        except Exception as e:  # any parse failure: ignore the summary
            self.problem(ProblemKind.BAD_SUMMARY, f"the summary section is unreadable ({e}); "
                         "data section read sequentially without it")
            return False
        self.schemas.update(schemas)
        for c in channels:
            self.add_channel(c.id, c.topic, self.schema(c.schema_id), c.message_encoding)
        index.sort(key=lambda ci: ci.chunk_start_offset)
        self.chunk_index = index
        total = sum(ci.uncompressed_size for ci in index)
        if 0 < total <= min(self.size * 64, _BLOCK_MAX):  # plausible: one block for all
            self.block_size = total
        self.chunk_no = {ci.chunk_start_offset: i for i, ci in enumerate(index)}
        return True

    def add_channel(self, cid: int, topic_name: str, schema: str, encoding: str) -> None:
        if cid in self.channels:
            return
        self.channels[cid] = _Chan(topic_name, schema, encoding)
        h: Handler | None = None
        if schema.startswith("oatrace.") and encoding == ENCODING:
            h = self.make_handler(topic_name, schema)
            if h is None and schema not in self.unknown_schemas:
                self.unknown_schemas.add(schema)
                self.problem(ProblemKind.UNKNOWN_SCHEMA, f"{topic_name} uses schema {schema}, "
                             "which this oatrace does not know; its messages are skipped")
        self.handlers[cid] = h

    def schema(self, schema_id: int) -> str:
        return self.schemas.get(schema_id, ("", ""))[0]

    # -- data section ---------------------------------------------------------------

    def run(self) -> Scan:
        complete = self.read_summary()
        mm, size = self.mm, self.size
        pos = len(_MAGIC)
        ended = False  # reached DataEnd / Footer
        while pos < size:
            if pos + 9 > size:
                self.truncated(pos, None)
                break
            op, ln = _REC.unpack_from(mm, pos)
            end = pos + 9 + ln
            if end > size or (op < 0x80 and op not in _KNOWN_OPS):
                nxt = self.resync_target(pos)
                if nxt is None:
                    self.truncated(pos, mm[pos + 9 : size] if op == _OP_CHUNK else None)
                    break
                self.problem(ProblemKind.CORRUPT_RECORD, f"unreadable record header at byte "
                             f"offset {pos} (opcode 0x{op:02x}, length {ln}); bytes {pos}.."
                             f"{nxt} skipped")
                pos = nxt
                continue
            if op == _OP_CHUNK:
                with memoryview(mm)[pos + 9 : end] as body:  # no copy; released here
                    whole = self.chunk(pos, body)
                if not whole:
                    # its length field may be the damage: go on at the next chunk found
                    nxt = self.resync_target(pos)
                    if nxt is not None and nxt != end:
                        pos = nxt
                        continue
            elif op == _OP_METADATA:
                self.flush()
                self.metadata(pos, mm[pos + 9 : end])
            elif op == _OP_ATTACHMENT:
                self.flush()
                self.attachment(pos, mm[pos + 9 : end])
            elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
                self.flush()
                self.loose(pos, op, mm[pos + 9 : end])
            elif op == _OP_DATA_END or op == _OP_FOOTER:
                ended = True
                break
            pos = end
        else:
            if not ended:  # the file ends on a record boundary, before DataEnd
                self.truncated(pos, None)
        if ended and not complete and not any(
            p.kind == ProblemKind.BAD_SUMMARY for p in self.out.problems
        ):
            self.problem(ProblemKind.BAD_SUMMARY, "the footer is missing or damaged; the data "
                         "section was read sequentially")
        self.flush()
        for ci in self.chunk_index:
            if ci.chunk_start_offset not in self.visited:
                i = self.chunk_no[ci.chunk_start_offset]
                self.problem(ProblemKind.MISSING_CHUNK, f"chunk #{i} at byte offset "
                             f"{ci.chunk_start_offset} (t={_fmt_s(ci.message_start_time)}.."
                             f"{_fmt_s(ci.message_end_time)} s) could not be read (its record "
                             "header is damaged); skipped")
        if self.settle is not None:
            self.bad_messages += self.settle()
        self.summarise()
        return self.out

    def resync_target(self, pos: int) -> int | None:
        """Offset of the next chunk after pos: from the summary, else a well-formed header."""
        for ci in self.chunk_index:
            if ci.chunk_start_offset > pos:
                return ci.chunk_start_offset
        if self.chunk_index:
            return None
        mm, size = self.mm, self.size
        best: int | None = None
        for mark in _RESYNC_MARKS:
            at = pos + 1
            while True:
                hit = mm.find(mark, at)
                if hit < 0:
                    break
                start = hit - 9 - _CHUNK_HEAD.size + 4
                at = hit + 1
                if start <= pos or mm[start] != _OP_CHUNK:
                    continue
                (ln,) = struct.unpack_from("<Q", mm, start + 1)
                clen = len(mark) - 4
                dpos = hit + len(mark)
                if dpos + 8 > size:
                    continue
                (dlen,) = struct.unpack_from("<Q", mm, dpos)
                if ln == _CHUNK_HEAD.size + clen + 8 + dlen and start + 9 + ln <= size:
                    best = start if best is None else min(best, start)
                    break
        return best

    def truncated(self, pos: int, partial: bytes | None) -> None:
        self.flush()
        lost = "no"
        if partial is not None:
            lost = "an unknown number of"
            try:
                _s, _e, usize, _c, clen = _CHUNK_HEAD.unpack_from(partial, 0)
                comp = partial[_CHUNK_HEAD.size : _CHUNK_HEAD.size + clen].decode("utf-8")
                data = partial[_CHUNK_HEAD.size + clen + 8 :]
                n = _count_messages(self.decompress.partial(comp, data))
                if n:
                    lost = f"at least {n}"
                elif self.whole_messages and usize <= 1 << 32:
                    # a zstd block cannot be decoded in part: estimate from the whole chunks
                    n = round(usize * self.whole_messages / self.whole_bytes)
                    lost = f"about {n}"
            except Exception:  # a best-effort count
                pass
        if self.last_whole is None:
            t_ns, where = 0, "no whole chunk"
        else:
            t_ns, where = self.last_whole[1], f"last whole chunk #{self.last_whole[0]}"
        self.out.truncated_at_s = t_ns / NS_PER_S
        self.problem(ProblemKind.TRUNCATED, f"truncated at t={_fmt_s(t_ns)} s ({where}); {lost} "
                     f"records lost in the cut record at byte offset {pos} (the file ends at "
                     f"{self.size} bytes)")

    def chunk(self, pos: int, body: memoryview) -> bool:
        """Read one chunk record (``body``: a view of the file, kept by nothing after the
        call); False if it is corrupt (then resynchronise after it)."""
        i = self.chunk_no.get(pos, self.n_chunks)
        self.n_chunks = i + 1
        self.visited.add(pos)
        t = ""
        try:
            parsed: tuple[int, int, int, int, str, bytes | memoryview] | None = (
                _parse_chunk(body, view=True))
        except Exception:  # named below
            parsed = None
        if parsed is not None and self.into_arena(pos, body, i, *parsed):
            return True
        try:
            if len(body) >= 16:
                start, end = struct.unpack_from("<QQ", body, 0)
                t = f" (t={_fmt_s(start)}..{_fmt_s(end)} s)"
            start, end, usize, crc, comp, data = _parse_chunk(body)
            raw = self.decompress(comp, bytes(data), usize)
            if crc != 0:
                actual = zlib.crc32(raw)
                if actual != crc:
                    raise CRCValidationError(expected=crc, actual=actual, record=None)  # type: ignore[arg-type]
            if len(raw) != usize:
                raise ValueError(f"uncompressed size {len(raw)} != recorded {usize}")
            records = _chunk_records(raw)
        except Exception as e:  # zstd, CRC, framing: name the chunk, go on
            reason = str(e) or type(e).__name__
            if isinstance(e, CRCValidationError):
                reason = f"CRC mismatch (expected {e.expected:#010x}, got {e.actual:#010x})"
            self.problem(ProblemKind.CORRUPT_CHUNK, f"chunk #{i} at byte offset {pos}{t} is "
                         f"corrupt: {reason}; skipped")
            return False
        self.flush()
        self.dispatch(records)
        self.last_whole = (i, end)
        self.whole_messages += len(records)
        self.whole_bytes += usize
        return True

    def into_arena(self, pos: int, body: bytes | memoryview, i: int, start: int, end: int,
                   usize: int, crc: int, compression: str, data: bytes | memoryview) -> bool:
        """Decompress a zstd chunk with a CRC into the arena and queue it (False: not such
        a chunk, or not whole; the caller then reads it the usual way, for the error)."""
        if crc == 0 or compression != "zstd" or usize > _BLOCK_MAX:
            return False
        block, at = self.arena, self.arena_at
        if block is None or at + usize > len(block):
            try:
                block, at = np.empty(max(usize, self.block_size), dtype=np.uint8), 0
            except MemoryError:  # e.g. a damaged size field
                return False
            self.block_size = _BLOCK
        view = memoryview(block)[at : at + usize]  # type: ignore[arg-type]
        if not self.decompress.into(data, view) or zlib.crc32(view) != crc:
            return False
        if self.pending and self.pending[-1].block is not block:
            self.flush()
        self.arena, self.arena_at = block, at + usize
        if not self.pending:
            self.last_before_pending = self.last_whole
        self.pending.append(_Pending(block, at, usize, pos + 9 + len(body), i, end, pos, start))
        self.last_whole = (i, end)
        self.whole_bytes += usize
        return True

    def loose(self, pos: int, op: int, body: bytes) -> None:
        """A schema, channel or message record outside any chunk."""
        try:
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = _MSG.unpack_from(body, 0)
                self.dispatch([(op, cid, log_time, body[22:])])
            else:
                self.definition(op, body)
        except RecordingError:
            raise
        except Exception as e:  # a damaged record: name it, go on
            self.problem(ProblemKind.CORRUPT_RECORD, f"record at byte offset {pos} (opcode "
                         f"0x{op:02x}) is unreadable ({e}); skipped")

    def definition(self, op: int, body: bytes) -> None:
        if op == _OP_SCHEMA:
            s = Schema.read(_stream(body))
            self.schemas.setdefault(s.id, (s.name, s.encoding))
        else:
            c = Channel.read(_stream(body))
            self.add_channel(c.id, c.topic, self.schema(c.schema_id), c.message_encoding)

    def dispatch(self, records: list[tuple[int, int, int, bytes]]) -> None:
        handlers = self.handlers
        for op, cid, log_time, data in records:
            if op == _OP_MESSAGE:
                try:
                    h = handlers[cid]
                except KeyError:
                    self.unknown[cid] = self.unknown.get(cid, 0) + 1
                    continue
                if h is not None:
                    try:
                        h(data, log_time)
                    except RecordingError:
                        raise
                    except Exception:  # a payload that does not parse
                        self.bad_messages += 1
            else:
                try:
                    self.definition(op, data)
                except Exception:
                    self.bad_messages += 1

    def flush(self) -> None:
        """Split the pending chunks and hand their messages over, in file order.

        Chunks that split as their MessageIndex lists go in bulk (`_bulk`); any other
        (a chunk with schema or channel records, or without a readable index) is walked
        record by record, as a chunk without CRC is at once. A CRC-verified chunk whose
        records do not frame (a writer's bug, not damage) is reported corrupt here.
        """
        if not self.pending:
            return
        pending, self.pending = self.pending, []
        listed = [_message_index(self.mm, p.index_at, self.size) for p in pending]
        sp = _split(pending, listed)
        good = sp.good
        last_ok = self.last_before_pending
        k, n = 0, len(pending)
        while k < n:
            if good[k]:
                j = k
                while j < n and good[j]:
                    j += 1
                lo, hi = int(sp.first[k]), int(sp.first[j])
                self._bulk(sp.block, sp.at[lo:hi], sp.ends[lo:hi], sp.head[lo:hi])
                self.whole_messages += int(hi - lo)
                last_ok = (pending[j - 1].number, pending[j - 1].end_ns)
                k = j
                continue
            p = pending[k]
            try:
                records = _chunk_records(p.block[p.at : p.at + p.size].tobytes())
            except ValueError as e:
                self.problem(ProblemKind.CORRUPT_CHUNK, f"chunk #{p.number} at byte offset "
                             f"{p.pos} (t={_fmt_s(p.start_ns)}..{_fmt_s(p.end_ns)} s) is "
                             f"corrupt: {e}; skipped")
                self.whole_bytes -= p.size
            else:
                self.dispatch(records)
                self.whole_messages += len(records)
                last_ok = (p.number, p.end_ns)
            k += 1
        self.last_whole = last_ok

    def _bulk(self, a: np.ndarray, at: np.ndarray, ends: np.ndarray, head: np.ndarray
              ) -> None:
        """Message records [at, ends) of a (``head``: their first 16 bytes): to
        ``add_batch`` handlers per channel, the others one by one in file order."""
        cid = np.ndarray((len(at),), dtype="<u2", buffer=head, offset=9, strides=(16,))
        starts = at + 31
        handlers = self.handlers
        bulk: dict[int, tuple[Callable[..., None], list[np.ndarray]]] = {}
        single: list[np.ndarray] = []
        by_channel = np.argsort(cid, kind="stable")  # file order within a channel
        counts = np.bincount(cid)
        stops = np.cumsum(counts)
        for c in np.flatnonzero(counts).tolist():
            sel = by_channel[stops[c] - counts[c] : stops[c]]
            if c not in handlers:
                self.unknown[c] = self.unknown.get(c, 0) + len(sel)
                continue
            h = handlers[c]
            if h is None:
                continue
            add = getattr(h, "add_batch", None)
            if add is None:
                single.append(sel)
            else:
                bulk.setdefault(id(h), (add, []))[1].append(sel)
        for add, sels in bulk.values():
            sel = np.sort(np.concatenate(sels)) if len(sels) > 1 else sels[0]
            add(a, starts[sel], ends[sel])
        if single:
            sel = np.sort(np.concatenate(single))
            log = _u64(a, at[sel] + 15)
            raw = a.data
            self.dispatch([(_OP_MESSAGE, c, t, bytes(raw[s:e])) for c, t, s, e in zip(
                cid[sel].tolist(), log.tolist(), starts[sel].tolist(), ends[sel].tolist(),
                strict=True)])

    def metadata(self, pos: int, body: bytes) -> None:
        try:
            m = Metadata.read(_stream(body))
        except Exception as e:
            self.problem(ProblemKind.CORRUPT_RECORD, f"metadata record at byte offset {pos} "
                         f"is unreadable ({e}); skipped")
            return
        if is_channel_metadata(m.name):
            d = m.metadata
            try:
                self.add_channel(int(d["id"]), d["topic"], d["schema"], d["encoding"])
            except (KeyError, ValueError):
                pass
            return
        if m.name == RUN_METADATA and not self.out.meta:
            self.out.meta = dict(m.metadata)
            major = self.out.meta.get("schema_major")
            if major is not None and not major.isdigit():
                self.problem(ProblemKind.CORRUPT_RECORD, f"metadata schema_major {major!r} is "
                             "not a number; the messages' own versions are checked instead")
            elif major is not None and int(major) not in SUPPORTED_MAJORS:
                majors = " and ".join(str(v) for v in SUPPORTED_MAJORS)
                raise RecordingError(
                    f"{self.path} was written with oatrace schema major version {major}; this "
                    f"oatrace reads versions {majors}"
                )

    def attachment(self, pos: int, body: bytes) -> None:
        try:
            if len(body) < 4:
                raise ValueError("record too short")
            (crc,) = struct.unpack_from("<I", body, len(body) - 4)
            if crc != 0 and zlib.crc32(body[:-4]) != crc:
                raise ValueError("CRC mismatch")
            a = Attachment.read(_stream(body))
            if a.name == CONFIG_ATTACHMENT and self.out.config is None:
                self.out.config = a.data.decode("utf-8")
        except Exception as e:
            self.problem(ProblemKind.CORRUPT_RECORD, f"attachment at byte offset {pos} is "
                         f"unreadable ({e}); skipped")

    def summarise(self) -> None:
        if self.unknown:
            n = sum(self.unknown.values())
            ids = ", ".join(str(c) for c in sorted(self.unknown))
            self.problem(ProblemKind.UNKNOWN_CHANNEL, f"{n} messages on channel id(s) {ids} "
                         "skipped: their channel record was in a lost part of the file")
        if self.bad_messages:
            self.problem(ProblemKind.CORRUPT_MESSAGE, f"{self.bad_messages} message payloads "
                         "do not parse; skipped")
        if not self.out.meta:
            self.problem(ProblemKind.MISSING_META, "no 'oatrace' metadata record (lost or never "
                         "written); meta is empty")
        if self.out.config is None:
            self.problem(ProblemKind.MISSING_CONFIG, "no config.toml attachment (lost or never "
                         "written); config_toml is None")

