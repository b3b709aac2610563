"""Whole-topic protobuf decoding with numpy: all messages of one byte layout at once.

Every sample of a topic (``State``, ``Input``, ``ControllerStep``, ``Features``) is a small
protobuf message whose *byte layout* (which fields are present, in which order, with which
varint and length widths) is the same for nearly every sample: only the values differ.
`parse` exploits that:

1. the payloads are grouped by length;
2. one message of a group (the representative) is walked by `_walk`, a strict protobuf
   parser that gives its *layout*: the offset and width of every value, and the
   *structural* bytes (tags, length prefixes, the continuation bits of varints);
3. every other message of the same length whose structural bytes are the same has the
   same layout (the walk's every decision depends on them only), so all of them are
   decoded at once by numpy: doubles and fixed64 viewed from their bytes, varints summed
   from their 7-bit groups, strings deduplicated (`numpy.unique`) before UTF-8 decoding;
4. the messages left over start step 2 again with a new representative.

The walk accepts a strict subset of the protobuf encoding: known fields only, each
singular field and each packed repeated field at most once, single-byte tags, the wire
type of the schema, packed repeated doubles, varints of at most 10 bytes. A message
outside that subset (unknown fields, unpacked or split repeated fields, a duplicated
field merged by protobuf, invalid UTF-8...) is parsed by protobuf itself, stripped of
unknown fields and re-serialised: that canonical form is what the walk reads, so values
are protobuf's own. A payload protobuf rejects is dropped and counted (`Table.bad`), as
the per-message decoder does. Only when a topic has more than `MAX_LAYOUTS` layouts does
`parse` give up (None): the caller then decodes message by message.

Proto3 semantics: a field absent from a layout has its default (0, 0.0, "", empty),
which is how protobuf omits defaults; a submessage absent or empty gives its defaults.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
import pandas as pd
from google.protobuf.descriptor import Descriptor, FieldDescriptor

__all__ = ["MAX_LAYOUTS", "Table", "parse", "spec_of"]

MAX_LAYOUTS = 256
"""Layouts tried per topic before `parse` gives up (a topic of all-different messages)."""

Path = tuple[str | int, ...]
"""A value's place: field names, with the occurrence number after a repeated message."""

_VARINT = {
    FieldDescriptor.TYPE_UINT32: "u32", FieldDescriptor.TYPE_INT32: "i32",
    FieldDescriptor.TYPE_BOOL: "bool", FieldDescriptor.TYPE_UINT64: "u64",
    FieldDescriptor.TYPE_INT64: "i64",
}  # fmt: skip


@dataclass(frozen=True)
class _Field:
    name: str
    kind: str  # u32 i32 bool u64 i64 | fixed64 double | str pdbl | msg rmsg
    wire: int
    sub: dict[int, _Field] | None = None


_SPECS: dict[str, dict[int, _Field]] = {}


def spec_of(desc: Descriptor) -> dict[int, _Field]:
    """Field number -> how the walk reads it; fields of unsupported types are left out
    (a message that has one is then outside the subset and goes through protobuf)."""
    spec = _SPECS.get(desc.full_name)
    if spec is not None:
        return spec
    spec = _SPECS[desc.full_name] = {}
    for f in desc.fields:
        repeated = f.is_repeated
        t = f.type
        if t == FieldDescriptor.TYPE_MESSAGE:
            spec[f.number] = _Field(f.name, "rmsg" if repeated else "msg", 2,
                                    spec_of(f.message_type))
        elif repeated:
            if t == FieldDescriptor.TYPE_DOUBLE:
                spec[f.number] = _Field(f.name, "pdbl", 2)
        elif t in _VARINT:
            spec[f.number] = _Field(f.name, _VARINT[t], 0)
        elif t == FieldDescriptor.TYPE_FIXED64:
            spec[f.number] = _Field(f.name, "fixed64", 1)
        elif t == FieldDescriptor.TYPE_DOUBLE:
            spec[f.number] = _Field(f.name, "double", 1)
        elif t == FieldDescriptor.TYPE_STRING:
            spec[f.number] = _Field(f.name, "str", 2)
    return spec


@dataclass
class _Layout:
    leaves: list[tuple[Path, str, int, int]]  # (path, kind, offset, width in bytes)
    counts: dict[Path, int]  # repeated message path -> occurrences
    mask: np.ndarray  # (words,) u64: the structural bits of each byte of the message,
    val: np.ndarray  # 0xFF (tags, lengths) or 0x80 (varints' continuation, strings' high bit)
    text: np.ndarray | None = None  # (words,) u64: 0xFF on the string bytes (None: none)


class _Reject(Exception):
    pass


def _varint(b: bytes, pos: int, end: int) -> tuple[int, int]:
    v, shift, start = 0, 0, pos
    while True:
        if pos >= end or pos - start >= 10:
            raise _Reject
        c = b[pos]
        v |= (c & 0x7F) << shift
        shift += 7
        pos += 1
        if c < 0x80:
            return v, pos


def _walk(b: bytes, pos: int, end: int, spec: dict[int, _Field], path: Path,
          out: _Layout, struct: list[tuple[int, int, int]]) -> None:
    """Walk one message b[pos:end] (strict subset, see the module docstring)."""
    seen: set[int] = set()
    while pos < end:
        tag = b[pos]
        f = spec.get(tag >> 3) if tag < 0x80 else None
        if f is None or f.wire != tag & 7:
            raise _Reject
        if f.kind != "rmsg":
            if tag in seen:
                raise _Reject
            seen.add(tag)
        struct.append((pos, 0xFF, tag))
        pos += 1
        here = (*path, f.name)
        if f.wire == 0:
            start = pos
            _v, pos = _varint(b, pos, end)
            if pos - start == 10 and b[pos - 1] > 1:
                raise _Reject
            struct.extend((i, 0x80, b[i] & 0x80) for i in range(start, pos))
            out.leaves.append((here, f.kind, start, pos - start))
        elif f.wire == 1:
            if pos + 8 > end:
                raise _Reject
            out.leaves.append((here, f.kind, pos, 8))
            pos += 8
        else:
            start = pos
            n, pos = _varint(b, pos, end)
            struct.extend((i, 0xFF, b[i]) for i in range(start, pos))
            stop = pos + n
            if stop > end:
                raise _Reject
            if f.kind == "str":
                struct.extend((i, 0x80, b[i] & 0x80) for i in range(pos, stop))
                out.leaves.append((here, "str", pos, n))
            elif f.kind == "pdbl":
                if n % 8:
                    raise _Reject
                out.leaves.append((here, "pdbl", pos, n))
            elif f.kind == "msg":
                assert f.sub is not None
                _walk(b, pos, stop, f.sub, here, out, struct)
            else:
                assert f.sub is not None
                j = out.counts.get(here, 0)
                out.counts[here] = j + 1
                _walk(b, pos, stop, f.sub, (*here, j), out, struct)
            pos = stop
    if pos != end:
        raise _Reject


def layout_of(payload: bytes, spec: dict[int, _Field]) -> _Layout | None:
    """The layout of one payload, or None when it is outside the accepted subset."""
    width = _words(len(payload)) * 8
    mask, val = np.zeros(width, np.uint8), np.zeros(width, np.uint8)
    out = _Layout([], {}, mask.view("<u8"), val.view("<u8"))
    struct: list[tuple[int, int, int]] = []
    try:
        _walk(payload, 0, len(payload), spec, (), out, struct)
    except _Reject:
        return None
    if struct:
        a = np.array(struct, dtype=np.int64)
        mask[a[:, 0]] = a[:, 1]
        val[a[:, 0]] = a[:, 2]
    text = np.zeros(width, np.uint8)
    for _path, kind, off, nb in out.leaves:
        if kind == "str":
            text[off : off + nb] = 0xFF
    t64 = text.view("<u8")
    if t64.any():
        out.text = t64
    return out


def _words(length: int) -> int:
    """u64 words of a gathered row of ``length`` bytes (at least one)."""
    return max(1, -(-length // 8))


@dataclass
class _Group:
    idx: np.ndarray  # message numbers (rows of the table), ascending
    leaves: dict[Path, Any]  # path -> (m,) values, (m, k) packed doubles, or `_Raw` text
    counts: dict[Path, int]

    @property
    def rows(self) -> np.ndarray | slice:
        """idx, as a slice when it is a run (assigning to a slice is cheaper)."""
        i = self.idx
        if len(i) and int(i[-1]) - int(i[0]) + 1 == len(i):
            return slice(int(i[0]), int(i[-1]) + 1)
        return i


def _varint_values(G: np.ndarray) -> np.ndarray:
    v = np.zeros(G.shape[0], dtype=np.uint64)
    for i in range(G.shape[1]):
        v |= (G[:, i] & 0x7F).astype(np.uint64) << np.uint64(7 * i)
    return v


def _convert(kind: str, v: np.ndarray) -> np.ndarray:
    if kind == "u32":
        return (v & np.uint64(0xFFFFFFFF)).astype(np.int64)
    if kind == "i32":
        return (v & np.uint64(0xFFFFFFFF)).astype(np.uint32).view(np.int32).astype(np.int64)
    if kind == "bool":
        return v != 0
    if kind == "i64":
        return v.view(np.int64)
    return v


def _view(M: np.ndarray, off: int, dtype: str, k: int) -> np.ndarray:
    """(m, k) values of ``dtype`` (8 bytes) from byte ``off`` of each row of M (no copy)."""
    return np.ndarray((M.shape[0], k), dtype=dtype, buffer=M, offset=off,
                      strides=(M.strides[0], 8))


class _Raw:
    """ASCII bytes [off, off + nb) of the rows of M (a string field), decoded only when
    the table is asked for them."""

    __slots__ = ("M", "_same", "nb", "off")

    def __init__(self, M: np.ndarray, off: int, nb: int) -> None:
        self.M, self.off, self.nb = M, off, nb
        self._same: bool | None = None

    @property
    def G(self) -> np.ndarray:
        return self.M[:, self.off : self.off + self.nb]

    def same(self) -> bool:
        """Every row holds the same text."""
        if self._same is None:
            self._same = self.nb == 0 or _same_text(self.M.view("<u8"), self.off, self.nb)
        return self._same

    def __len__(self) -> int:
        return len(self.M)

    def __getitem__(self, rows: np.ndarray) -> _Raw:
        return _Raw(self.M[rows], self.off, self.nb)


def _same_text(M64: np.ndarray, off: int, nb: int) -> bool:
    """Whether bytes [off, off + nb) are the same in every row (M64: rows as u64 words)."""
    w0, w1 = off // 8, (off + nb - 1) // 8 + 1
    mask = np.zeros((w1 - w0) * 8, dtype=np.uint8)
    mask[off - 8 * w0 : off - 8 * w0 + nb] = 0xFF
    m = mask.view("<u8")
    W = M64[:, w0:w1]
    return not ((W ^ W[0]) & m).any()


_BLOCK = 4096  # rows per block of a whole-array test: its temporaries stay in cache


def _all_rows(A: np.ndarray, test: Callable[[np.ndarray], np.ndarray]) -> bool:
    """Whether ``test`` (rows -> bool array) holds everywhere, block by block of rows."""
    return all(test(A[i : i + _BLOCK]).all() for i in range(0, len(A), _BLOCK))


def _matches(B: np.ndarray, mask: np.ndarray, val: np.ndarray) -> np.ndarray:
    return (B & mask) == val


def _same_as(B: np.ndarray, row: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return ((B ^ row) & mask) == 0


def _decode_group(M: np.ndarray, lay: _Layout, same: bool | None = None
                  ) -> tuple[dict[Path, Any], np.ndarray]:
    """Values of m messages of one layout (M: (m, length) bytes, C order) and which are
    valid (a string that is not UTF-8, a 10-byte varint beyond 64 bits).

    same: whether every string field holds one text in all rows (None: find out).
    A one-byte varint (< 128) is left as a uint8 view: its value in every integer kind,
    cast where the table is asked for it (`Table.scalar`).
    """
    m = M.shape[0]
    ok = np.ones(m, dtype=bool)
    leaves: dict[Path, Any] = {}
    if same is None:
        same = lay.text is not None and _all_rows(
            M.view("<u8"), partial(_same_as, row=M.view("<u8")[0], mask=lay.text))
    for path, kind, off, nb in lay.leaves:
        G = M[:, off : off + nb]
        if kind == "fixed64":
            leaves[path] = _view(M, off, "<u8", 1)[:, 0]
        elif kind == "double":
            leaves[path] = _view(M, off, "<f8", 1)[:, 0]
        elif kind == "pdbl":
            leaves[path] = _view(M, off, "<f8", nb // 8)
        elif kind == "str":  # high bits are structural: all rows ASCII iff the first is
            if nb and (G[0] >= 0x80).any():  # not ASCII: decode now to know it is UTF-8
                leaves[path] = _strings(G, ok)
            else:
                leaves[path] = r = _Raw(M, off, nb)
                if same:
                    r._same = True
        elif nb == 1:  # < 128: the same value for every varint kind
            leaves[path] = G[:, 0]
        else:
            if nb == 10:
                ok &= G[:, 9] <= 1
            leaves[path] = _convert(kind, _varint_values(G))
    return leaves, ok


def _distinct(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of G (m, nb) uint8 -> (index of one row per distinct value, (m,) codes)."""
    m, nb = G.shape
    w = -(-nb // 8)
    W = np.zeros((m, w * 8), dtype=np.uint8)
    W[:, :nb] = G
    words = W.view("<u8")
    if w == 1:
        codes, _ = pd.factorize(words[:, 0])
    else:  # hash the words, then check that equal hashes are equal rows
        mix = np.array([0x9E3779B97F4A7C15 * (2 * i + 1) & 0xFFFFFFFFFFFFFFFF
                        for i in range(w)], dtype=np.uint64)
        codes, _ = pd.factorize((words * mix).sum(axis=1, dtype=np.uint64))
        rep = np.unique(codes, return_index=True)[1]
        if not (words == words[rep[codes]]).all():
            _, rep, codes = np.unique(words, axis=0, return_index=True, return_inverse=True)
            return rep, codes.ravel()
    rep = np.unique(codes, return_index=True)[1]
    return rep, codes


def _strings(G: np.ndarray, ok: np.ndarray | None = None) -> np.ndarray:
    """(m,) object array of the UTF-8 strings in the rows of G; rows that are not valid
    UTF-8 are cleared in ``ok`` (and given "")."""
    m, nb = G.shape
    out = np.empty(m, dtype=object)
    if nb == 0 or m == 0:
        out[:] = ""
        return out
    rep, codes = _distinct(G)
    texts = np.empty(len(rep), dtype=object)
    bad = np.zeros(len(rep), dtype=bool)
    for i, r in enumerate(rep):
        try:
            texts[i] = G[r].tobytes().decode("utf-8")
        except UnicodeDecodeError:
            texts[i], bad[i] = "", True
    out[:] = texts[codes]
    if ok is not None and bad.any():
        ok &= ~bad[codes]
    return out


def _rows(a: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(m, width) copy of the ``width`` bytes of a from each start (all inside a)."""
    every = np.ndarray((len(a) - width + 1,), dtype=f"V{width}", buffer=a, strides=(1,))
    return every[starts].view(np.uint8).reshape(len(starts), width)


def _gather(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(m, width) bytes from each start (C order; zeros past the end of buf)."""
    inside = starts + width <= len(buf)
    if inside.all():
        return _rows(buf, starts, width)
    out = np.zeros((len(starts), width), dtype=np.uint8)
    if inside.any():
        out[inside] = _rows(buf, starts[inside], width)
    s = starts[~inside]
    lo = int(s.min())
    tail = np.concatenate([buf[lo:], np.zeros(width, dtype=np.uint8)])
    out[~inside] = _rows(tail, s - lo, width)
    return out


def _groups(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, spec: dict[int, _Field]
            ) -> tuple[list[_Group], np.ndarray] | None:
    """Layout groups of the messages [starts, ends) of buf, and the messages left over
    (outside the subset or with an invalid value). None: more than MAX_LAYOUTS layouts."""
    lengths = ends - starts
    if len(lengths) and lengths.min() == lengths.max():  # one length: no sort
        parts = [np.arange(len(lengths))]
    else:
        order = np.argsort(lengths, kind="stable")
        parts = np.split(order, np.flatnonzero(np.diff(lengths[order])) + 1)
    groups: list[_Group] = []
    left: list[np.ndarray] = []
    tries = 0
    for members in parts:
        if not members.size:
            continue
        L = int(lengths[members[0]])
        M = _gather(buf, starts[members], _words(L) * 8)
        M64 = M.view("<u8")
        rest = np.arange(members.size)
        while rest.size:
            tries += 1
            if tries > MAX_LAYOUTS:
                return None
            r = rest[0]
            lay = layout_of(M[r, :L].tobytes(), spec)
            if lay is None:
                left.append(members[rest[:1]])
                rest = rest[1:]
                continue
            S = M64 if rest.size == len(M) else M64[rest]
            same: bool | None = None  # every string field one text in all rows
            if _all_rows(S, partial(_same_as, row=M64[r],  # the usual case: one pass
                                    mask=lay.mask if lay.text is None else lay.mask | lay.text)):
                sel, rest, same = rest, rest[:0], lay.text is not None
            elif _all_rows(S, partial(_matches, mask=lay.mask, val=lay.val)):
                sel, rest = rest, rest[:0]
            else:
                match = ((S & lay.mask) == lay.val).all(axis=1)
                sel = rest[match]
                rest = rest[~match]
            leaves, ok = _decode_group(M if sel.size == len(M) else M[sel], lay, same)
            if not ok.all():
                left.append(members[sel[~ok]])
                leaves = {p: v[ok] for p, v in leaves.items()}
                sel = sel[ok]
            if sel.size:
                groups.append(_Group(members[sel], leaves, lay.counts))
    rest_idx = np.concatenate(left) if left else np.zeros(0, dtype=np.intp)
    return groups, np.sort(rest_idx)


@dataclass
class Table:
    """The decoded values of n messages (rows), by path; absent values are defaults.

    ``bad``: payloads protobuf itself rejects (dropped: not rows). For the occurrences of
    a repeated message (`repeated`), ``parent`` and ``pos`` give each row's message and
    its place in it.
    """

    n: int
    groups: list[_Group]
    bad: int = 0
    parent: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    pos: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def _with(self, path: Path) -> Iterator[tuple[_Group, np.ndarray]]:
        for g in self.groups:
            a = g.leaves.get(path)
            if a is not None:
                yield g, a

    def scalar(self, path: Path, dtype: Any) -> np.ndarray:
        """(n,) values of a varint, fixed64 or double field (0 where absent)."""
        out = np.zeros(self.n, dtype=dtype)
        for g, a in self._with(path):
            out[g.rows] = a
        return out

    def strings(self, path: Path) -> np.ndarray:
        """(n,) object array of str ("" where absent)."""
        codes, texts = self.categories(path)
        return texts[codes]

    def categories(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        """A string field as (n,) codes into an object array of its distinct texts."""
        codes = np.zeros(self.n, dtype=np.intp)
        known: dict[str, int] = {"": 0}
        for g, a in self._with(path):
            if isinstance(a, _Raw):
                if a.same():
                    texts, c = [a.G[0].tobytes().decode("ascii")], np.zeros(len(a), np.intp)
                else:
                    rep, c = _distinct(a.G)
                    texts = [a.G[r].tobytes().decode("ascii") for r in rep]
            else:
                texts_a, c = np.unique(a, return_inverse=True)
                texts = list(texts_a)
            at = np.array([known.setdefault(t, len(known)) for t in texts], dtype=np.intp)
            codes[g.idx] = at[c.ravel()]
        out = np.empty(len(known), dtype=object)
        out[:] = list(known)
        return codes, out

    def ragged(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        """A packed repeated double: (n,) lengths and the values concatenated in row order."""
        lens = np.zeros(self.n, dtype=np.int64)
        widths = set()
        for g, a in self._with(path):
            lens[g.idx] = a.shape[1]
            widths.add(a.shape[1])
        if len(widths) == 1 and sum(len(g.idx) for g, _ in self._with(path)) == self.n:
            k = widths.pop()
            Z = np.empty((self.n, k), dtype=np.float64)
            for g, a in self._with(path):
                Z[g.rows] = a
            return lens, Z.ravel()
        offs = np.cumsum(lens) - lens
        flat = np.empty(int(lens.sum()), dtype=np.float64)
        for g, a in self._with(path):
            k = a.shape[1]
            if k:
                flat[(offs[g.idx][:, None] + np.arange(k)[None, :]).ravel()] = a.ravel()
        return lens, flat

    def blocks(self, text: Path, ints: tuple[Path, ...], values: Path
               ) -> list[tuple[np.ndarray, str, tuple[int, ...], np.ndarray]] | None:
        """Per layout group whose ``text`` and ``ints`` fields are one value in every row:
        (rows, text, ints, (m, k) packed doubles of ``values``); None when a group is not
        like that (then read the fields with `categories`, `scalar`, `ragged`)."""
        out = []
        for g in self.groups:
            t = g.leaves.get(text)
            if isinstance(t, _Raw) and t.same():
                txt = t.G[0].tobytes().decode("ascii")
            elif t is None:
                txt = ""
            else:
                return None
            nums = []
            for p in ints:
                a = g.leaves.get(p)
                if a is None:
                    nums.append(0)
                    continue
                if a.min() != a.max():
                    return None
                nums.append(int(a[0]))
            v = g.leaves.get(values)
            if v is None:
                v = np.zeros((len(g.idx), 0))
            out.append((g.idx, txt, tuple(nums), v))
        return out

    def repeated(self, path: Path) -> Table:
        """The occurrences of a repeated message field, as a table in (message, place) order."""
        subs: list[tuple[np.ndarray, int, dict[Path, np.ndarray], dict[Path, int]]] = []
        k = len(path)
        for g in self.groups:
            for j in range(g.counts.get(path, 0)):
                pre = (*path, j)
                leaves = {p[k + 1 :]: v for p, v in g.leaves.items() if p[: k + 1] == pre}
                counts = {p[k + 1 :]: c for p, c in g.counts.items() if p[: k + 1] == pre}
                subs.append((g.idx, j, leaves, counts))
        if not subs:
            return Table(0, [])
        # occurrence j of message p is row start[p] + j: (message, place) order, no sort
        cnt = np.zeros(self.n, dtype=np.int64)
        for g in self.groups:
            cnt[g.idx] = g.counts.get(path, 0)
        start = np.cumsum(cnt) - cnt
        total = int(cnt.sum())
        parent = np.empty(total, dtype=np.int64)
        pos = np.empty(total, dtype=np.int64)
        groups = []
        for idx, j, leaves, counts in subs:
            rank = start[idx] + j
            parent[rank] = idx
            pos[rank] = j
            groups.append(_Group(rank, leaves, counts))
        return Table(total, groups, 0, parent, pos)


def parse(pb_class: Any, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
          ) -> Table | None:
    """Decode the messages buf[starts[i]:ends[i]] of the generated class ``pb_class``.

    buf: uint8 array; starts, ends: (N,) intp. Rows are the messages protobuf accepts, in
    order. None when the topic has more than `MAX_LAYOUTS` layouts (decode it otherwise).
    """
    spec = spec_of(pb_class.DESCRIPTOR)
    found = _groups(buf, starts, ends, spec)
    if found is None:
        return None
    groups, left = found
    n = len(starts)
    alive = np.ones(n, dtype=bool)
    if left.size:
        canon: list[bytes] = []
        keep: list[int] = []
        for i in left:
            try:
                msg = pb_class.FromString(buf[starts[i] : ends[i]].tobytes())
            except Exception:  # protobuf rejects it: a corrupt message
                alive[i] = False
                continue
            msg.DiscardUnknownFields()
            canon.append(msg.SerializeToString())
            keep.append(int(i))
        if canon:
            cbuf = np.frombuffer(b"".join(canon), dtype=np.uint8)
            lens = np.array([len(c) for c in canon], dtype=np.intp)
            cends = np.cumsum(lens)
            again = _groups(cbuf, cends - lens, cends, spec)
            if again is None or again[1].size:
                return None
            kept = np.asarray(keep, dtype=np.intp)
            for g in again[0]:
                groups.append(_Group(kept[g.idx], g.leaves, g.counts))
    bad = int(n - alive.sum())
    if bad:
        row = np.cumsum(alive) - 1
        groups = [_Group(row[g.idx], g.leaves, g.counts) for g in groups]
    return Table(n - bad, groups, bad)


def merge(tables: list[Table]) -> Table:
    """The tables of consecutive parts of one topic as one table (rows in order)."""
    if len(tables) == 1:
        return tables[0]
    groups: list[_Group] = []
    at = 0
    for t in tables:
        groups.extend(_Group(g.idx + at, g.leaves, g.counts) for g in t.groups)
        at += t.n
    return Table(at, groups, sum(t.bad for t in tables))
