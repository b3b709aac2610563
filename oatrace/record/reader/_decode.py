"""Decoding: protobuf payloads (schema majors 1 and 2) -> columns and typed messages.

The time-series topics (states, inputs, controller steps, features, events, scenario
switches) are parsed straight into columns, no typed message per sample; their messages
are wire-identical in majors 1 and 2, so one generated class parses both. States,
inputs, steps and features are kept as payload spans and decoded whole by
`oatrace.record.reader._fastpb` (`_Spans`); the per-message decoder (protobuf
``FromString`` per payload into lists) is their fallback and the reference
(``Builder(fast=False)``); events and scenario switches, a few per run, use it always.
The static messages (model, world, sets) and the predictions go through
`oatrace.trace.decode`, which turns major 1's ``ModelInfo.extra`` into typed params.
`Builder` collects one recording; `Builder.finish` gives its parts.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from oatrace.core import NS_PER_S, RecordingError
from oatrace.record.reader._fastpb import Table, merge, parse
from oatrace.record.reader._framing import Handler
from oatrace.trace import (
    SCHEMAS,
    SUPPORTED_MAJORS,
    EllipsoidSet,
    Message,
    ModelInfo,
    PolynomialSet,
    PolytopeSet,
    Prediction,
    SetMessage,
    World,
    decode,
    schema_version,
)
from oatrace.trace._pb import oatrace_pb2 as pb

__all__ = ["ROBOT_TOPIC", "Builder", "Decoded", "check_version", "prediction_frame",
           "static_handler"]

_STEP_FIXED = (
    "t_ns", "t", "mode", "family", "k", "target_family", "target_k", "scenario", "fallback",
    "solver", "status", "iterations", "solve_time_s", "objective", "primal_residual",
    "dual_residual",
)
SCENARIO_COLS = ("t_ns", "t", "scenario", "previous")
EVENT_COLS = ("t_ns", "t", "level", "kind", "text")

ROBOT_TOPIC = re.compile(
    r"^/(robot|controller)/(.+)/(state|input|step|prediction|model|features)$"
)

_MAJORS = frozenset(SUPPORTED_MAJORS)
_MAJOR_A = np.array(sorted(SUPPORTED_MAJORS), dtype=np.int64)


def check_version(schema: str, v: int, topic_name: str) -> None:
    """Raise RecordingError when a message's schema major is not one this oatrace reads."""
    if v not in _MAJORS:
        majors = " and ".join(str(x) for x in SUPPORTED_MAJORS)
        raise RecordingError(
            f"{topic_name} ({schema}) has schema major version {v}; this oatrace reads "
            f"versions {majors} — use an oatrace release that supports version {v}"
        )


def empty_frame(cols: Iterable[str]) -> pd.DataFrame:
    return pd.DataFrame({c: [] for c in cols})


def _time_cols(t_ns: list[int] | np.ndarray) -> dict[str, np.ndarray]:
    a = np.asarray(t_ns, dtype=np.int64)
    return {"t_ns": a, "t": a / NS_PER_S}


def _matrix(flat: list[float] | np.ndarray, lens: list[int] | np.ndarray, width: int
            ) -> np.ndarray:
    """Concatenated rows (row i has lens[i] values) -> (len(lens), width), NaN-padded."""
    n = len(lens)
    a = np.asarray(flat, dtype=np.float64)
    if n == 0:
        return np.zeros((0, width))
    la = np.asarray(lens)
    if a.size == n * width and (width == 0 or la.min() == la.max() == width):
        return a.reshape(n, width)
    out = np.full((n, width), np.nan)
    ends = np.cumsum(lens)
    for i, (e, k) in enumerate(zip(ends, lens, strict=True)):
        k = min(k, width)
        out[i, :k] = a[e - lens[i] : e - lens[i] + k]
    return out


def _max(lens: Any, default: int) -> int:
    return int(np.max(lens)) if len(lens) else default


def _names(names: tuple[str, ...], width: int, prefix: str) -> list[str]:
    if len(names) >= width:
        return list(names[:width]) if width else list(names)
    return list(names) + [f"{prefix}{i}" for i in range(len(names), width)]


class _Spans:
    """The payloads of one time-series topic, decoded all at once by `settle`.

    Fast path (the default of `Builder`): the object is the topic's `Handler`; payloads
    are kept as spans of the decompressed chunks (`add_batch`, or one by one through
    `__call__`) and `settle` decodes them with `_fastpb.parse` into a `Table` (a payload
    of an unknown schema major raises `RecordingError` there, after the scan). The
    per-message decoder (``add``: protobuf ``FromString`` of each payload into Python
    lists, the reader before the fast path) is the fallback: it is the handler when
    ``Builder(fast=False)``, and it decodes the kept payloads when `parse` gives up (a
    topic with more than `_fastpb.MAX_LAYOUTS` byte layouts). Both give the same frame.
    """

    pb_class: Any
    schema: str

    def __init__(self, topic_name: str, robot: str) -> None:
        self.topic, self.robot = topic_name, robot
        self.t: list[int] | np.ndarray = []
        self.table: Table | None = None
        self._bufs: list[np.ndarray] = []
        self._starts: list[np.ndarray] = []
        self._ends: list[np.ndarray] = []
        self._n = 0

    def add(self, data: bytes, _t: int) -> None:
        raise NotImplementedError

    def __call__(self, data: bytes, _t: int) -> None:
        """One payload (a `Handler`), kept for `settle`."""
        buf = np.frombuffer(data, dtype=np.uint8)
        self._bufs.append(buf)
        self._starts.append(np.zeros(1, dtype=np.intp))
        self._ends.append(np.array([len(data)], dtype=np.intp))
        self._n += 1

    def add_batch(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> None:
        """Payloads buf[starts[i]:ends[i]] (uint8 buf, intp spans), kept for `settle`."""
        self._bufs.append(buf)
        self._starts.append(starts)
        self._ends.append(ends)
        self._n += len(starts)

    def settle(self) -> int:
        """Decode the kept payloads; the number of payloads that do not parse (skipped)."""
        if not self._n:
            return 0
        parts = _parts(self._bufs, self._starts, self._ends)
        self._bufs, self._starts, self._ends, self._n = [], [], [], 0
        tables = [parse(self.pb_class, *p) for p in parts]
        whole = [t for t in tables if t is not None]
        table = merge(whole) if len(whole) == len(tables) else None
        if table is None:  # too many layouts: message by message
            bad = 0
            for buf, starts, ends in parts:
                raw = buf.tobytes()
                for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
                    try:
                        self.add(raw[s:e], 0)
                    except RecordingError:
                        raise
                    except Exception:  # a payload that does not parse
                        bad += 1
            return bad
        v = table.scalar(("schema_version",), np.int64)
        wrong = np.flatnonzero(~np.isin(v, _MAJOR_A))
        if wrong.size:
            check_version(self.schema, int(v[wrong[0]]), self.topic)
        self.table = table
        self.t = table.scalar(("t_ns",), np.uint64).astype(np.int64)
        return table.bad


def _parts(bufs: list[np.ndarray], starts: list[np.ndarray], ends: list[np.ndarray]
           ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The kept spans as few (buffer, starts, ends) parts, in order: the payloads of
    consecutive small buffers (single payloads) are joined, large ones stay as they are."""
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    small: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def join() -> None:
        if not small:
            return
        if len(small) == 1:
            out.append(small[0])
        else:
            shift = np.cumsum([0] + [len(b) for b, _, _ in small[:-1]])
            out.append((np.concatenate([b for b, _, _ in small]),
                        np.concatenate([s + o for (_, s, _), o in zip(small, shift, strict=True)]),
                        np.concatenate([e + o for (_, _, e), o in zip(small, shift, strict=True)])))
        small.clear()

    for b, s, e in zip(bufs, starts, ends, strict=True):
        if len(b) > 1 << 16:
            join()
            out.append((b, s, e))
        else:
            small.append((b, s, e))
    join()
    return out


class _StateSeries(_Spans):
    pb_class = pb.State
    schema = "oatrace.State"

    def __init__(self, topic_name: str, robot: str) -> None:
        super().__init__(topic_name, robot)
        self.lens: list[int] = []
        self.z: list[float] = []  # all rows, concatenated
        self.parse = pb.State.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version not in _MAJORS:
            check_version("oatrace.State", x.schema_version, self.topic)
        self.t.append(x.t_ns)  # type: ignore[union-attr]  # lists until settled
        z = x.z
        self.lens.append(len(z))
        self.z.extend(z)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        model = models.get(self.robot)
        names = tuple(model.state_names) if model is not None else ()
        lens, flat = (self.lens, self.z) if self.table is None else self.table.ragged(("z",))
        width = _max(lens, len(names))
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        Z = _matrix(flat, lens, width)
        for j, name in enumerate(_names(names, width, "z")):
            cols[name] = Z[:, j]
        return pd.DataFrame(cols, copy=False)


class _InputSeries(_Spans):
    pb_class = pb.Input
    schema = "oatrace.Input"

    def __init__(self, topic_name: str, robot: str) -> None:
        super().__init__(topic_name, robot)
        self.flat: tuple[list[float], list[float], list[float]] = ([], [], [])  # u, lo, hi
        self.lens: tuple[list[int], list[int], list[int]] = ([], [], [])
        self.parse = pb.Input.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version not in _MAJORS:
            check_version("oatrace.Input", x.schema_version, self.topic)
        self.t.append(x.t_ns)  # type: ignore[union-attr]
        fu, fl, fh = self.flat
        nu, nl, nh = self.lens
        u, lo, hi = x.u, x.lower, x.upper
        nu.append(len(u))
        fu.extend(u)
        nl.append(len(lo))
        fl.extend(lo)
        nh.append(len(hi))
        fh.extend(hi)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        model = models.get(self.robot)
        known = tuple(model.input_names) if model is not None else ()
        lens, flat = self._ragged()
        width = _max(lens[0], len(known))
        U, L, H = (_matrix(f, n, width) for f, n in zip(flat, lens, strict=True))
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        names = _names(known, width, "u")
        for j, name in enumerate(names):
            cols[name] = U[:, j]
        for j, name in enumerate(names):
            cols[f"{name}_lo"] = L[:, j]
            cols[f"{name}_hi"] = H[:, j]
        return pd.DataFrame(cols, copy=False)

    def _ragged(self) -> tuple[tuple, tuple]:
        if self.table is None:
            return self.lens, self.flat
        r = [self.table.ragged((f,)) for f in ("u", "lower", "upper")]
        return tuple(x[0] for x in r), tuple(x[1] for x in r)


def _str_column(vals: Any) -> Any:
    """A string column: pd.array(dtype="str") of a sequence or of (codes, texts)."""
    if isinstance(vals, tuple) and len(vals) == 2 and isinstance(vals[1], np.ndarray):
        codes, texts = vals
        if not len(codes):
            return np.array([], object)
        return pd.array(texts, dtype="str").take(codes)
    return pd.array(list(vals), dtype="str") if vals else np.array([], object)


def _decision_columns(name: str, rows: int, cols: int) -> tuple[str, ...]:
    """Columns of a one-row decision value in `Recording.steps`."""
    if rows * cols == 1:
        return (name,)
    return tuple(f"{name}[{i}]" for i in range(rows * cols))


_PLAN_SUFFIX = {"lower": "_lo", "upper": "_hi"}


def _plan_columns(name: str, cols: int, inputs: tuple[str, ...]) -> tuple[str, ...]:
    """Columns of a matrix decision value (one row per move) in `Recording.plans`."""
    if cols == len(inputs) and cols:
        if name == "U":
            return inputs
        if name in _PLAN_SUFFIX:
            return tuple(f"{u}{_PLAN_SUFFIX[name]}" for u in inputs)
        return tuple(f"{name}[{u}]" for u in inputs)
    if cols == 1:
        return (name,)
    return tuple(f"{name}[{j}]" for j in range(cols))


_INT_COLS = frozenset(("k", "target_k", "scenario", "iterations"))
_FLOAT_COLS = frozenset(("solve_time_s", "objective", "primal_residual", "dual_residual"))
_PLAN_FIXED = ("t_ns", "t", "move")


class _StepSeries(_Spans):
    pb_class = pb.ControllerStep
    schema = "oatrace.ControllerStep"

    def __init__(self, topic_name: str, robot: str) -> None:
        super().__init__(topic_name, robot)
        self.rows: list[tuple] = []  # one tuple per step, in _STEP_FIXED[2:] order
        # (name, rows, cols) -> (step rows, values concatenated)
        self.decision: dict[tuple[str, int, int], tuple[Any, Any]] = {}
        self.parse = pb.ControllerStep.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version not in _MAJORS:
            check_version("oatrace.ControllerStep", x.schema_version, self.topic)
        t = self.t
        assert isinstance(t, list)
        s = x.stats
        self.rows.append((
            x.mode, x.family, x.k, x.target_family, x.target_k, x.scenario, x.fallback,
            s.solver, s.status or "error", s.iterations, s.solve_time_s, s.objective,
            s.primal_residual, s.dual_residual,
        ))
        if x.decision:
            row = len(t)
            for d in x.decision:
                v = d.value
                key = (d.name, v.rows, v.cols)
                entry = self.decision.get(key)
                if entry is None:
                    entry = self.decision[key] = ([], [])
                vals = v.data
                if len(vals) == v.rows * v.cols:
                    entry[0].append(row)
                    entry[1].extend(vals)
        t.append(x.t_ns)

    def settle(self) -> int:
        if not self._n:
            return 0
        bad = super().settle()
        if self.table is not None:
            self.decision = _decisions(self.table.repeated(("decision",)))
        return bad

    def _columns(self) -> list[Any]:
        """The _STEP_FIXED[2:] columns, from the per-message rows or the table."""
        tb = self.table
        if tb is None:
            return list(zip(*self.rows, strict=True)) if self.rows else [()] * 14
        codes, status = tb.categories(("stats", "status"))
        status[status == ""] = "error"
        return [
            tb.categories(("mode",)), tb.categories(("family",)), tb.scalar(("k",), np.int64),
            tb.categories(("target_family",)), tb.scalar(("target_k",), np.int64),
            tb.scalar(("scenario",), np.int64), tb.scalar(("fallback",), bool),
            tb.categories(("stats", "solver")), (codes, status),
            tb.scalar(("stats", "iterations"), np.int64),
            *(tb.scalar(("stats", f), np.float64) for f in
              ("solve_time_s", "objective", "primal_residual", "dual_residual")),
        ]

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        n = len(self.t)
        out: dict[str, object] = dict(_time_cols(self.t))
        columns = self._columns()
        for name, vals in zip(_STEP_FIXED[2:], columns, strict=True):
            if name in _INT_COLS:
                out[name] = np.asarray(vals, dtype=np.int64)
            elif name == "fallback":
                out[name] = np.asarray(vals, dtype=bool)
            elif name in _FLOAT_COLS:
                out[name] = np.asarray(vals, dtype=np.float64)
            else:
                out[name] = _str_column(vals)
        dec: dict[str, np.ndarray] = {}
        for (dname, r, c), (rows, flat) in self.decision.items():
            if r > 1:
                continue  # a matrix: `plan_frame`
            names = _decision_columns(dname, r, c)
            idx = np.asarray(rows, dtype=np.intp)
            block = np.asarray(flat, dtype=np.float64).reshape(len(rows), len(names))
            for j, name in enumerate(names):
                col = dec.get(name)
                if col is None:
                    col = dec[name] = np.full(n, np.nan)
                col[idx] = block[:, j]
        for name, col in dec.items():
            if name not in out:
                out[name] = col
        return pd.DataFrame(out, copy=False)

    def plan_frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame | None:
        """The decision values with more than one row, long format (None when there are none).

        A step has as many rows (``move`` 0, 1, ...) as its tallest matrix decision.
        """
        multi = [(k, v) for k, v in self.decision.items() if k[1] > 1 and len(v[0])]
        if not multi:
            return None
        moves = np.zeros(len(self.t), dtype=np.int64)
        for (_name, r, _c), (rows, _flat) in multi:
            idx = np.asarray(rows, dtype=np.intp)
            moves[idx] = np.maximum(moves[idx], r)
        total = int(moves.sum())
        start = np.cumsum(moves) - moves
        t_ns = np.repeat(np.asarray(self.t, dtype=np.int64), moves)
        out: dict[str, np.ndarray] = {
            "t_ns": t_ns, "t": t_ns / NS_PER_S,
            "move": np.arange(total, dtype=np.int64) - np.repeat(start, moves),
        }
        model = models.get(self.robot)
        inputs = tuple(model.input_names) if model is not None else ()
        for (name, r, c), (rows, flat) in multi:
            names = _plan_columns(name, c, inputs)
            idx = np.asarray(rows, dtype=np.intp)
            vals = np.asarray(flat, dtype=np.float64).reshape(len(rows) * r, c)
            pos = (start[idx][:, None] + np.arange(r)[None, :]).ravel()
            for j, col_name in enumerate(names):
                if col_name in _PLAN_FIXED:
                    continue
                col = out.get(col_name)
                if col is None:
                    col = out[col_name] = np.full(total, np.nan)
                col[pos] = vals[:, j]
        return pd.DataFrame(out, copy=False)


def _decisions(d: Table) -> dict[tuple[str, int, int], tuple[Any, Any]]:
    """The ``decision`` occurrences of a table -> (name, rows, cols) -> (step rows, values
    concatenated), keys in order of first occurrence; as `_StepSeries.add` builds it, but
    a key's rows are in order only within each layout group (the frames scatter by row,
    and a step's later occurrence of a key still comes after its earlier one)."""
    if not d.n:
        return {}
    blocks = d.blocks(("name",), (("value", "rows"), ("value", "cols")), ("value", "data"))
    if blocks is not None:  # the common case: each layout group has one key
        keys: dict[tuple[str, int, int], list[tuple[np.ndarray, np.ndarray]]] = {}
        for idx, name, (r0, c0), v in sorted(blocks, key=lambda b: int(b[0][0])):
            entries = keys.setdefault((name, r0, c0), [])
            if v.shape[1] == r0 * c0:
                entries.append((idx, v))
        out: dict[tuple[str, int, int], tuple[Any, Any]] = {}
        for key, entries in keys.items():
            if not entries:
                out[key] = (d.parent[:0], np.zeros(0))
                continue
            idx = np.concatenate([e[0] for e in entries])
            vals = np.concatenate([e[1] for e in entries])
            out[key] = (d.parent[idx], vals.ravel())
        return out
    code, names = d.categories(("name",))
    r = d.scalar(("value", "rows"), np.int64)
    c = d.scalar(("value", "cols"), np.int64)
    lens, flat = d.ragged(("value", "data"))
    offs = np.cumsum(lens) - lens
    rc = pd.factorize((r << 32) | c)[0].astype(np.int64)
    key, uniq = pd.factorize(code.astype(np.int64) * (int(rc.max()) + 1) + rc)
    first = np.unique(key, return_index=True)[1]  # codes number keys by first occurrence
    valid = lens == r * c
    out = {}
    for q, i in enumerate(first):
        sel = np.flatnonzero((key == q) & valid)
        w = int(r[i] * c[i])
        vals = flat[(offs[sel][:, None] + np.arange(w)[None, :]).ravel()]
        out[(names[code[i]], int(r[i]), int(c[i]))] = (d.parent[sel], vals)
    return out


def prediction_frame(msgs: tuple[Prediction, ...], model: ModelInfo | None) -> pd.DataFrame:
    """Predicted trajectories in long format: t_ns, t, move, states..., inputs..."""
    Zs = [np.atleast_2d(np.asarray(m.states, dtype=np.float64)) for m in msgs]
    Us = [np.atleast_2d(np.asarray(m.inputs, dtype=np.float64)) for m in msgs]
    n = max((z.shape[1] for z in Zs if z.size), default=0)
    nu = max((u.shape[1] for u in Us if u.size), default=0)
    moves = np.array([max(len(z) if z.size else 0, len(u) if u.size else 0)
                      for z, u in zip(Zs, Us, strict=True)], dtype=np.int64)
    total = int(moves.sum())
    start = np.cumsum(moves) - moves
    t_ns = np.repeat(np.array([m.t_ns for m in msgs], dtype=np.int64), moves)
    out: dict[str, np.ndarray] = {
        "t_ns": t_ns, "t": t_ns / NS_PER_S,
        "move": np.arange(total, dtype=np.int64) - np.repeat(start, moves),
    }
    zn = _names(tuple(model.state_names) if model is not None else (), n, "z")
    un = _names(tuple(model.input_names) if model is not None else (), nu, "u")
    un = [f"{u}_u" if u in zn or u in _PLAN_FIXED else u for u in un]
    for names, blocks in ((zn, Zs), (un, Us)):
        Z = np.full((total, len(names)), np.nan)
        for s, b in zip(start, blocks, strict=True):
            if b.size:
                w = min(b.shape[1], len(names))
                Z[s : s + len(b), :w] = b[:, :w]
        for j, name in enumerate(names):
            out[name] = Z[:, j]
    return pd.DataFrame(out, copy=False)


class _FeatureSeries(_Spans):
    """Image features: current, desired, depth, camera pose (fixed widths per recording)."""

    pb_class = pb.Features
    schema = "oatrace.Features"

    def __init__(self, topic_name: str, robot: str) -> None:
        super().__init__(topic_name, robot)
        self.flat: tuple[list[float], ...] = ([], [], [], [])  # current, desired, depth, camera
        self.lens: tuple[list[int], ...] = ([], [], [], [])
        self.parse = pb.Features.FromString

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version not in _MAJORS:
            check_version("oatrace.Features", x.schema_version, self.topic)
        self.t.append(x.t_ns)  # type: ignore[union-attr]
        for f, n, vals in zip(self.flat, self.lens, (x.current, x.desired, x.depth, x.camera),
                              strict=True):
            n.append(len(vals))
            f.extend(vals)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        cols: dict[str, np.ndarray] = _time_cols(self.t)
        flats: tuple[Any, ...]
        lens: tuple[Any, ...]
        if self.table is None:
            flats, lens = self.flat, self.lens
        else:
            r = [self.table.ragged((f,)) for f in ("current", "desired", "depth", "camera")]
            flats, lens = tuple(x[1] for x in r), tuple(x[0] for x in r)
        nf = _max(lens[0], 0)
        nv = (nf + 1) // 2
        names = (
            [f"{a}{j + 1}" for j in range(nv) for a in ("X", "Y")][:nf],
            [f"{a}{j + 1}_des" for j in range(nv) for a in ("X", "Y")][:nf],
            [f"depth{j + 1}" for j in range(_max(lens[2], 0))],
            ["x_c", "y_c", "theta_c"][: _max(lens[3], 0)],
        )
        for f, n, nm in zip(flats, lens, names, strict=True):
            M = _matrix(f, n, len(nm))
            for j, c in enumerate(nm):
                cols[c] = M[:, j]
        return pd.DataFrame(cols, copy=False)


class _RowSeries:
    """Small topics (scenario switches, events): one list per column."""

    def __init__(self, topic_name: str, schema: str) -> None:
        self.topic, self.schema = topic_name, schema
        self.is_event = schema == "oatrace.Event"
        self.parse = (pb.Event if self.is_event else pb.ScenarioChange).FromString
        cols = EVENT_COLS if self.is_event else SCENARIO_COLS
        self.cols: dict[str, list] = {c: [] for c in cols if c != "t"}

    def add(self, data: bytes, _t: int) -> None:
        x = self.parse(data)
        if x.schema_version not in _MAJORS:
            check_version(self.schema, x.schema_version, self.topic)
        c = self.cols
        c["t_ns"].append(x.t_ns)
        if self.is_event:
            c["level"].append(x.level)
            c["kind"].append(x.kind)
            c["text"].append(x.text)
        else:
            c["scenario"].append(x.scenario)
            c["previous"].append(x.previous)

    def frame(self, models: dict[str, ModelInfo]) -> pd.DataFrame:
        out: dict[str, object] = dict(_time_cols(self.cols["t_ns"]))
        for name, vals in self.cols.items():
            if name == "t_ns":
                continue
            if self.is_event:
                out[name] = pd.array(vals, dtype="str") if vals else np.array([], dtype=object)
            else:
                out[name] = np.asarray(vals, dtype=np.int64)
        return pd.DataFrame(out, copy=False)


_Series = _StateSeries | _InputSeries | _StepSeries | _FeatureSeries
"""A per-robot series of one schema (the keys of `_SERIES`)."""
_SERIES: dict[str, Callable[[str, str], _Series]] = {
    "oatrace.State": _StateSeries,
    "oatrace.Input": _InputSeries,
    "oatrace.ControllerStep": _StepSeries,
    "oatrace.Features": _FeatureSeries,
}


class Decoded(NamedTuple):
    """What `Builder.finish` gives: the parts of a `Recording` read from its messages."""

    models: dict[str, ModelInfo]
    world: World | None
    sets: dict[str, tuple[SetMessage, ...]]
    topics: dict[str, pd.DataFrame]
    prediction_messages: dict[str, tuple[Prediction, ...]]
    plan_frames: dict[str, pd.DataFrame]


class Builder:
    """Collects the decoded messages of one recording; `finish` gives its `Decoded` parts.

    fast: decode the time-series topics all at once (`_Spans`); False decodes every
    message on arrival (the per-message decoder, the reference of the tests).
    """

    def __init__(self, fast: bool = True) -> None:
        self.fast = fast
        self.models: dict[str, ModelInfo] = {}
        self.world: World | None = None
        self.sets: dict[str, list[SetMessage]] = {}
        self.predictions: dict[str, list[Prediction]] = {}
        self.series: dict[str, _Series | _RowSeries] = {}

    def handler(self, topic_name: str, schema: str) -> Handler | None:
        """The function that takes (payload, log_time) of a channel, None to skip it."""
        if schema in _SERIES:
            m = ROBOT_TOPIC.match(topic_name)
            robot = m.group(2) if m else topic_name
            s = self.series.get(topic_name)
            if s is None:
                s = self.series[topic_name] = _SERIES[schema](topic_name, robot)
            return s if isinstance(s, _Spans) and self.fast else s.add
        if schema in ("oatrace.Event", "oatrace.ScenarioChange"):
            s = self.series.get(topic_name)
            if s is None:
                s = self.series[topic_name] = _RowSeries(topic_name, schema)
            return s.add
        return static_handler(schema, topic_name, self._static)

    def _static(self, msg: Message) -> None:
        if isinstance(msg, ModelInfo):
            self.models[msg.robot] = msg
        elif isinstance(msg, World):
            self.world = msg
        elif isinstance(msg, Prediction):
            self.predictions.setdefault(msg.robot, []).append(msg)
        elif isinstance(msg, EllipsoidSet | PolytopeSet | PolynomialSet):
            self.sets.setdefault(msg.family, []).append(msg)

    def settle(self) -> int:
        """Decode what the time series kept; the number of payloads that do not parse."""
        return sum(s.settle() for s in self.series.values() if isinstance(s, _Spans))

    def finish(self) -> Decoded:
        """The recording's parts; a model without its own radius gets the world's."""
        self.settle()
        topics = {
            name: s.frame(self.models) for name, s in sorted(self.series.items()) if _n(s)
        }
        plans = {}
        for s in self.series.values():
            if isinstance(s, _StepSeries) and _n(s):
                p = s.plan_frame(self.models)
                if p is not None:
                    plans[s.robot] = p
        models = dict(self.models)
        if self.world is not None:
            for r, mi in models.items():
                if mi.radius is None:
                    models[r] = dataclasses.replace(mi, radius=self.world.robot_radius)
        return Decoded(
            models=models,
            world=self.world,
            sets={
                fam: tuple(sorted(v, key=lambda e: e.index))
                for fam, v in sorted(self.sets.items())
            },
            topics=topics,
            prediction_messages={r: tuple(v) for r, v in sorted(self.predictions.items())},
            plan_frames=dict(sorted(plans.items())),
        )


def static_handler(schema: str, topic_name: str, add: Callable[[Message], None]
                   ) -> Handler | None:
    """A `Handler` decoding each payload of an oatrace schema into a typed message for
    ``add`` (None for a schema this oatrace does not know). An unknown major raises
    RecordingError; any other decoding failure is the scanner's corrupt message."""
    if schema not in SCHEMAS:
        return None

    def static(data: bytes, _t: int) -> None:
        check_version(schema, schema_version(schema, data), topic_name)
        add(decode(schema, data))

    return static


def _n(s: _StateSeries | _InputSeries | _StepSeries | _FeatureSeries | _RowSeries) -> int:
    if isinstance(s, _RowSeries):
        return len(s.cols["t_ns"])
    return len(s.t)

