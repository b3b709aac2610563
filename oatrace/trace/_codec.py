"""Conversion between the typed messages and their protobuf form, and topic naming.

ONE generic codec, driven by the protobuf descriptors and the dataclass fields: a typed
field and a protobuf field of the same name convert by the protobuf field's type —
``Matrix`` / ``IntMatrix`` <-> numpy array (a field annotated ``| None`` decodes an empty
matrix to None), ``repeated NamedArray`` <-> ``dict[str, array]``, ``repeated double``
<-> float64 array, other repeated scalars <-> tuple, a message <-> the dataclass of the
field's annotation, a ``oneof`` <-> the member whose message has the value's class name,
an Enum-annotated string <-> the Enum, a proto3 ``optional`` scalar <-> value or None.
A family-params message's ``version`` is its class's ``VERSION``. The sets are the one
exception to "same name": each typed set class is the wrapper ``Set`` plus one ``shape``
member (`_SET_SHAPES`). A typed field with no protobuf field raises when the plan is built.

Decoding reads schema major 2 and major 1 (frozen in ``schemas/oatrace_v1.proto``): major
1's ``ModelInfo`` linear matrices and ``extra`` become typed params
(`oatrace.trace._legacy`); every other major-1 message has its typed fields by name.
Sinks and readers call `encode` / `decode` and never touch field names themselves.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from collections.abc import Callable
from typing import Any, TypeAlias

import numpy as np
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import Message as PbMessage
from google.protobuf.message_factory import GetMessageClass

from oatrace.core import FloatArray, SolveStatus
from oatrace.trace import _messages as m
from oatrace.trace import _params as p
from oatrace.trace._legacy import params_from_extra
from oatrace.trace._pb import oatrace_pb2 as pb
from oatrace.trace._pb import oatrace_v1_pb2 as pb1

SCHEMA_MAJOR = 2
"""Major version of the recording schema this oatrace writes."""
SUPPORTED_MAJORS = (1, 2)
"""Majors the reader decodes; it refuses any other."""


PbClass: TypeAlias = type[PbMessage]
"""A generated protobuf message class (``DESCRIPTOR``, ``FromString``, its constructor).
google.protobuf has no stubs here, so its members are untyped."""

_SET_SHAPES: dict[type, str] = {
    m.EllipsoidSet: "ellipsoid", m.PolytopeSet: "polytope", m.PolynomialSet: "polynomial",
}
"""Typed set class -> its member of the ``Set.shape`` oneof."""
_FLAT: tuple[type, ...] = (m.ModelInfo, m.World, m.ScenarioChange, m.State, m.Input,
                           m.ControllerStep, m.Event, m.Prediction, m.Features)
"""Typed top-level messages whose protobuf message has the class's name."""
_UNRECORDED: dict[type, enum.Enum] = {SolveStatus: SolveStatus.ERROR}
"""What an empty string decodes to for an Enum field (a status never recorded)."""

_SKIP = object()
_F = FieldDescriptor


# --------------------------------------------------------------------------- arrays


def _mat(a: FloatArray) -> pb.Matrix:
    a = np.asarray(a, dtype=np.float64)
    ndim = 1 if a.ndim <= 1 else 2
    a = np.atleast_2d(a)
    return pb.Matrix(rows=a.shape[0], cols=a.shape[1], data=a.ravel().tolist(), ndim=ndim)


def _imat(a: p.IntArray) -> pb.IntMatrix:
    a = np.asarray(a, dtype=np.int64)
    ndim = 1 if a.ndim <= 1 else 2
    a = np.atleast_2d(a)
    return pb.IntMatrix(rows=a.shape[0], cols=a.shape[1], data=a.ravel().tolist(), ndim=ndim)


def _unmat(x: pb.Matrix | pb.IntMatrix, dtype: type[np.float64] | type[np.int64],
           optional: bool) -> np.ndarray | None:
    """Matrix / IntMatrix -> array; an empty (0 x 0) one -> None when optional."""
    if x.rows == 0 and x.cols == 0:
        if optional:
            return None
        return np.zeros(0 if x.ndim == 1 else (0, 0), dtype=dtype)
    a: np.ndarray = np.asarray(x.data, dtype=dtype)
    return a if x.ndim == 1 else a.reshape(x.rows, x.cols)


def _unnamed(xs: Any) -> dict[str, FloatArray]:
    out: dict[str, FloatArray] = {}
    for x in xs:
        a = _unmat(x.value, np.float64, optional=True)
        out[x.name] = np.zeros((0, 0)) if a is None else a
    return out


# --------------------------------------------------------------------------- plans


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """(the type without None, whether None is allowed)."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional = len(args) < len(typing.get_args(hint))
        return (args[0] if len(args) == 1 else tuple(args)), optional
    return hint, False


def _element(hint: Any) -> Any:
    """X of tuple[X, ...]."""
    return typing.get_args(hint)[0]


def _is_oneof(desc: Descriptor, name: str) -> bool:
    """A real oneof (proto3 ``optional`` makes synthetic ones named ``_<field>``)."""
    return name in desc.oneofs_by_name


Encoder = Callable[[Any], Any]
Decoder = Callable[[Any], Any]


def _field_encoder(fd: FieldDescriptor, hint: Any) -> Encoder:
    base, _optional = _unwrap(hint)
    if fd.type == _F.TYPE_MESSAGE:
        name = fd.message_type.name
        if name == "Matrix":
            return _mat
        if name == "IntMatrix":
            return _imat
        if name == "NamedArray":
            return lambda d: [pb.NamedArray(name=k, value=_mat(v)) for k, v in d.items()]
        if _is_repeated(fd):
            enc = _encoder(_element(base), fd.message_type)
            return lambda xs: [enc(x) for x in xs]
        return _encoder(base, fd.message_type)
    if _is_repeated(fd):
        if fd.cpp_type in (_F.CPPTYPE_DOUBLE, _F.CPPTYPE_FLOAT):
            return lambda v: np.asarray(v, dtype=np.float64).tolist()
        if fd.cpp_type == _F.CPPTYPE_STRING:
            return list
        return lambda v: [int(e) for e in v]
    if isinstance(base, type) and issubclass(base, enum.Enum):
        return lambda v: v.value
    return _SCALAR[fd.cpp_type]


_SCALAR: dict[int, Encoder] = {
    _F.CPPTYPE_DOUBLE: float, _F.CPPTYPE_FLOAT: float, _F.CPPTYPE_BOOL: bool,
    _F.CPPTYPE_STRING: str, _F.CPPTYPE_INT32: int, _F.CPPTYPE_INT64: int,
    _F.CPPTYPE_UINT32: int, _F.CPPTYPE_UINT64: int,
}


def _is_repeated(fd: FieldDescriptor) -> bool:
    return bool(fd.is_repeated)


def _field_decoder(fd: FieldDescriptor, hint: Any) -> Decoder:
    base, optional = _unwrap(hint)
    name = fd.name
    if fd.type == _F.TYPE_MESSAGE:
        mname = fd.message_type.name
        if mname in ("Matrix", "IntMatrix"):
            dtype = np.float64 if mname == "Matrix" else np.int64
            return lambda x: _unmat(getattr(x, name), dtype, optional)
        if mname == "NamedArray":
            return lambda x: _unnamed(getattr(x, name))
        if _is_repeated(fd):
            dec = _decoder(_element(base), fd.message_type)
            return lambda x: tuple(dec(e) for e in getattr(x, name))
        dec = _decoder(base, fd.message_type)
        if optional:
            return lambda x: dec(getattr(x, name)) if x.HasField(name) else None
        return lambda x: dec(getattr(x, name))
    if _is_repeated(fd):
        if fd.cpp_type in (_F.CPPTYPE_DOUBLE, _F.CPPTYPE_FLOAT):
            return lambda x: np.asarray(getattr(x, name), dtype=np.float64)
        return lambda x: tuple(getattr(x, name))
    if isinstance(base, type) and issubclass(base, enum.Enum):
        empty = _UNRECORDED.get(base)

        def dec_enum(x: Any) -> Any:
            v = getattr(x, name)
            return empty if v == "" and empty is not None else base(v)

        return dec_enum
    if fd.has_presence:
        return lambda x: getattr(x, name) if x.HasField(name) else None
    return lambda x: getattr(x, name)


def _oneof_members(desc: Descriptor, name: str, hint: Any) -> dict[str, tuple[type, str]]:
    """Message name -> (typed class, member field) of the oneof ``name``."""
    base, _ = _unwrap(hint)
    classes = base if isinstance(base, tuple) else (base,)
    by_name = {c.__name__: c for c in classes}
    return {fd.message_type.name: (by_name[fd.message_type.name], fd.name)
            for fd in desc.oneofs_by_name[name].fields}


@functools.cache
def _encoder(cls: type, desc: Descriptor,
             member: str | None = None) -> Callable[[Any], PbMessage]:
    """typed ``cls`` -> protobuf message of descriptor ``desc``, every field by name; with
    ``member`` (a set's shape), the fields ``desc`` lacks go into that oneof member's
    message."""
    pb_cls = GetMessageClass(desc)
    mdesc = None if member is None else desc.fields_by_name[member].message_type
    hints = _hints(cls)
    outer: list[tuple[str, Encoder]] = []
    inner: list[tuple[str, Encoder]] = []
    oneofs: list[tuple[str, dict[str, tuple[Encoder, str]]]] = []
    for f in dataclasses.fields(cls):
        if _is_oneof(desc, f.name):
            members = _oneof_members(desc, f.name, hints[f.name])
            oneofs.append((f.name, {
                c.__name__: (_encoder(c, desc.fields_by_name[fname].message_type), fname)
                for c, fname in members.values()
            }))  # fmt: skip
        elif f.name in desc.fields_by_name:
            outer.append((f.name, _field_encoder(desc.fields_by_name[f.name], hints[f.name])))
        elif mdesc is not None and f.name in mdesc.fields_by_name:
            inner.append((f.name, _field_encoder(mdesc.fields_by_name[f.name], hints[f.name])))
        else:
            raise TypeError(f"{cls.__name__}.{f.name} has no field in {desc.full_name}"
                            + ("" if mdesc is None else f" nor {mdesc.full_name}"))
    fixed: dict[str, int] = {}
    if "schema_version" in desc.fields_by_name:
        fixed["schema_version"] = SCHEMA_MAJOR
    if "version" in desc.fields_by_name:
        fixed["version"] = cls.VERSION  # type: ignore[attr-defined]
    member_cls = None if mdesc is None else GetMessageClass(mdesc)

    def encode_one(obj: Any) -> PbMessage:
        kw: dict[str, Any] = dict(fixed)
        for name, enc in outer:
            v = getattr(obj, name)
            if v is not None:
                kw[name] = enc(v)
        for name, members in oneofs:
            v = getattr(obj, name)
            if v is not None:
                enc, fname = members[type(v).__name__]
                kw[fname] = enc(v)
        if member is not None and member_cls is not None:
            kw[member] = member_cls(**{n: e(v) for n, e in inner
                                       if (v := getattr(obj, n)) is not None})
        return pb_cls(**kw)

    return encode_one


@functools.cache
def _decoder(cls: type, desc: Descriptor, member: str | None = None) -> Callable[[Any], Any]:
    """protobuf message of descriptor ``desc`` -> typed ``cls``, fields by name (with
    ``member``: also from that oneof member's message). A typed field the message lacks
    (e.g. ModelInfo.radius of major 1) keeps its default."""
    mdesc = None if member is None else desc.fields_by_name[member].message_type
    hints = _hints(cls)
    outer: list[tuple[str, Decoder]] = []
    inner: list[tuple[str, Decoder]] = []
    for f in dataclasses.fields(cls):
        if _is_oneof(desc, f.name):
            members = {k: (_decoder(c, desc.fields_by_name[fname].message_type), fname)
                       for k, (c, fname) in _oneof_members(desc, f.name, hints[f.name]).items()}
            by_field = {fname: dec for dec, fname in members.values()}

            def dec_oneof(x: Any, _name: str = f.name,
                          _by: dict[str, Decoder] = by_field) -> Any:
                which = x.WhichOneof(_name)
                return None if which is None else _by[which](getattr(x, which))

            outer.append((f.name, dec_oneof))
        elif f.name in desc.fields_by_name:
            outer.append((f.name, _field_decoder(desc.fields_by_name[f.name], hints[f.name])))
        elif mdesc is not None and f.name in mdesc.fields_by_name:
            inner.append((f.name, _field_decoder(mdesc.fields_by_name[f.name], hints[f.name])))
    version = getattr(cls, "VERSION", None)
    check = version is not None and "version" in desc.fields_by_name

    def decode_one(x: Any) -> Any:
        if check and x.version != version:
            raise ValueError(f"{desc.full_name} version {x.version}; this oatrace reads "
                             f"version {version}")
        kw = {name: dec(x) for name, dec in outer}
        if member is not None:
            sub = getattr(x, member)
            kw.update((name, dec(sub)) for name, dec in inner)
        return cls(**kw)

    return decode_one


def _decode_set(x: pb.Set) -> m.SetMessage:
    which = x.WhichOneof("shape")
    if which is None:
        raise ValueError(f"oatrace.Set {x.family}/{x.index} has no shape")
    cls = next(c for c, name in _SET_SHAPES.items() if name == which)
    msg = _decoder(cls, pb.Set.DESCRIPTOR, which)(x)
    assert isinstance(msg, m.EllipsoidSet | m.PolytopeSet | m.PolynomialSet)
    return msg


# --------------------------------------------------------------------------- major 1


def _decode_model_v1(x: pb1.ModelInfo) -> m.ModelInfo:
    """A major-1 ModelInfo: its generic fields, and A, B, G_w, w_bound, extra as params."""
    base = _decoder(m.ModelInfo, pb1.ModelInfo.DESCRIPTOR)(x)
    assert isinstance(base, m.ModelInfo)
    A = _unmat(x.A, np.float64, optional=True)
    B = _unmat(x.B, np.float64, optional=True)
    dyn = None
    if A is not None and B is not None:
        dyn = p.LinearDynamics(A=A, B=B, G_w=_unmat(x.G_w, np.float64, optional=True),
                               w_bound=x.w_bound)
    return dataclasses.replace(base, params=params_from_extra(_unnamed(x.extra), dyn))


# --------------------------------------------------------------------------- public


_PB_BY_TYPE: dict[type, PbClass] = {c: getattr(pb, c.__name__) for c in _FLAT} | {
    c: pb.Set for c in _SET_SHAPES
}


def _top_level(module: types.ModuleType) -> dict[str, PbClass]:
    return {d.name: getattr(module, d.name) for d in module.DESCRIPTOR.message_types_by_name
            .values() if "schema_version" in d.fields_by_name}


_V1 = _top_level(pb1)
_V2 = _top_level(pb)
_DECODERS: dict[tuple[str, int], tuple[PbClass, Callable[[Any], m.Message]]] = {
    **{(f"oatrace.{n}", 1): (c, _decoder(getattr(m, n), c.DESCRIPTOR)) for n, c in _V1.items()
       if n != "ModelInfo"},
    ("oatrace.ModelInfo", 1): (pb1.ModelInfo, _decode_model_v1),
    **{(f"oatrace.{n}", 2): (c, _decoder(getattr(m, n), c.DESCRIPTOR)) for n, c in _V2.items()
       if n != "Set"},
    ("oatrace.Set", 2): (pb.Set, _decode_set),
}
SCHEMAS: frozenset[str] = frozenset(s for s, _ in _DECODERS)
"""Every oatrace schema name `decode` reads (any supported major)."""


def encode(msg: m.Message) -> PbMessage:
    """Typed message -> protobuf message of schema major `SCHEMA_MAJOR` (schema_version set)."""
    cls: type = type(msg)
    pb_cls = _PB_BY_TYPE.get(cls)
    if pb_cls is None:
        raise TypeError(f"not an oatrace message: {cls.__name__}")
    return _encoder(cls, pb_cls.DESCRIPTOR, _SET_SHAPES.get(cls))(msg)


def schema_version(schema: str, data: bytes) -> int:
    """The schema_version (major) of one serialized oatrace message (0 when not set).

    Raises ValueError on an unknown schema name.
    """
    for major in SUPPORTED_MAJORS:
        entry = _DECODERS.get((schema, major))
        if entry is not None:
            return int(entry[0].FromString(data).schema_version)
    raise ValueError(f"unknown schema {schema!r}")


def decode(schema: str, data: bytes) -> m.Message:
    """protobuf bytes of schema ``oatrace.<Name>`` (major 1 or 2) -> typed message.

    Raises ValueError on an unknown schema or an unsupported major version.
    """
    v = schema_version(schema, data)
    entry = _DECODERS.get((schema, v))
    if entry is None:
        majors = " and ".join(str(x) for x in SUPPORTED_MAJORS)
        raise ValueError(f"{schema} has schema major version {v}; this oatrace reads "
                         f"versions {majors}")
    cls, dec = entry
    return dec(cls.FromString(data))


def schema_name(msg: m.Message) -> str:
    """Full protobuf name of a typed message, e.g. ``oatrace.State``."""
    return str(_PB_BY_TYPE[type(msg)].DESCRIPTOR.full_name)


def file_descriptor_set() -> bytes:
    """Serialized FileDescriptorSet of oatrace.proto (MCAP schema data for every channel)."""
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet()
    pb.DESCRIPTOR.CopyToProto(fds.file.add())
    return bytes(fds.SerializeToString())


def topic(msg: m.Message) -> str:
    """Topic of a typed message (SPEC §3)."""
    if isinstance(msg, m.State):
        return f"/robot/{msg.robot}/state"
    if isinstance(msg, m.Input):
        return f"/robot/{msg.robot}/input"
    if isinstance(msg, m.ControllerStep):
        return f"/controller/{msg.robot}/step"
    if isinstance(msg, m.Prediction):
        return f"/controller/{msg.robot}/prediction"
    if isinstance(msg, m.Features):
        return f"/robot/{msg.robot}/features"
    if isinstance(msg, m.EllipsoidSet | m.PolytopeSet | m.PolynomialSet):
        return f"/sets/{msg.family}"
    if isinstance(msg, m.World):
        return "/world/obstacles"
    if isinstance(msg, m.ScenarioChange):
        return "/world/scenario"
    if isinstance(msg, m.ModelInfo):
        return f"/robot/{msg.robot}/model"
    if isinstance(msg, m.Event):
        return "/events"
    raise TypeError(f"not an oatrace message: {type(msg).__name__}")


def log_time_ns(msg: m.Message) -> int:
    """Simulated log time of a message; static messages are logged at t = 0."""
    return int(getattr(msg, "t_ns", 0))
