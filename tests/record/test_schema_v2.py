"""Schema major 2: typed family params and set oneof, and the major-1 reader path.

A major-1 recording (the committed ones, ``tests/data/small_v1.mcap`` written by the
major-1 writer) and its major-2 re-recording load into identical frames, models (params,
radius), world and sets; major 1's ``extra`` decodes into typed params and back exactly.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from test_reader import same

from oatrace.record import McapRecorder, iter_messages, load
from oatrace.record.reader import Recording
from oatrace.trace import (
    SCHEMA_MAJOR,
    CertificateData,
    LinearDynamics,
    ModelInfo,
    OnlineCost,
    PolynomialSet,
    PolytopeSet,
    RunMeta,
    SetTheoreticParams,
    SosCertificate,
    VpcParams,
    decode,
    encode,
    params_from_extra,
    schema_name,
    topic,
)
from oatrace.trace._legacy import extra_from_params
from oatrace.trace._pb import oatrace_pb2 as pb
from oatrace.trace._pb import oatrace_v1_pb2 as pb1

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "tests" / "data" / "small_v1.mcap"
# switching_v1.mcap: the major-1 franze2015-lti reference of commit 47f1743 (re-recorded in
# major 2 since), every message kept but the Foxglove scene and all sets beyond the first 3
# of each family (tests/data/make_switching_v1.py)
MAJOR1 = [FIXTURE, REPO / "tests" / "data" / "switching_v1.mcap",
          REPO / "recordings" / "vpc2020-omega1.mcap"]


def _rerecord(path: Path, out: Path) -> Recording:
    """Every typed message of ``path`` written again by today's writer (major 2), loaded."""
    meta, config, problems, msgs = iter_messages(path)
    assert problems == []
    keys = {"experiment", "seed", "config_hash", "description"}
    run = RunMeta(experiment=meta["experiment"], seed=int(meta["seed"]),
                  config_toml=config or "", config_hash=meta["config_hash"],
                  description=meta.get("description", ""),
                  extra={k: v for k, v in meta.items() if k not in keys})
    with McapRecorder(out) as sink:
        sink.open(run)
        for m in msgs:
            sink.write(m)
    return load(out)


def assert_same_contents(a: Recording, b: Recording) -> None:
    assert a.topics.keys() == b.topics.keys()
    for name in a.topics:
        pd.testing.assert_frame_equal(a.topics[name], b.topics[name], check_exact=True)
    assert a.plan_frames.keys() == b.plan_frames.keys()
    for r in a.plan_frames:
        pd.testing.assert_frame_equal(a.plan_frames[r], b.plan_frames[r], check_exact=True)
    assert same(a.models, b.models)
    assert same(a.world, b.world)
    assert same(a.sets, b.sets)
    assert same(a.prediction_messages, b.prediction_messages)


@pytest.mark.parametrize("path", MAJOR1, ids=lambda p: p.name)
def test_major1_and_its_major2_rerecording_load_identically(path: Path, tmp_path: Path) -> None:
    old = load(path)
    assert old.meta["schema_major"] == "1" and old.problems == ()
    new = _rerecord(path, tmp_path / "v2.mcap")
    assert new.meta["schema_major"] == str(SCHEMA_MAJOR) == "2"
    assert_same_contents(old, new)
    with open(tmp_path / "v2.mcap", "rb") as f:
        names = {s.name for s in make_reader(f).get_summary().schemas.values()}
    assert ("oatrace.Set" in names) == bool(old.sets) and "oatrace.EllipsoidSet" not in names


def _raw_model_v1(path: Path) -> pb1.ModelInfo:
    with open(path, "rb") as f:
        for _s, _c, msg in make_reader(f).iter_messages(topics=["/robot/robot0/model"]):
            return pb1.ModelInfo.FromString(msg.data)
    raise AssertionError(f"{path} has no model")


@pytest.mark.parametrize("path", MAJOR1, ids=lambda p: p.name)
def test_major1_extra_becomes_typed_params_and_reads_back_exactly(path: Path) -> None:
    raw = _raw_model_v1(path)
    want = decode("oatrace.ModelInfo", raw.SerializeToString())  # through the v1 class
    model = load(path).models["robot0"]
    extra = {x.name: np.asarray(x.value.data).reshape(
        (-1,) if x.value.ndim == 1 else (x.value.rows, x.value.cols)) for x in raw.extra}
    back = extra_from_params(model.params)
    assert list(back) == list(extra)  # every key, in major 1's order
    for k, v in extra.items():
        assert back[k].shape == v.shape and np.array_equal(back[k], v), k
    if "landmark" in extra:
        p = model.params
        assert isinstance(p, VpcParams)
        assert p.controller.N_c == 15 and p.controller.terminal is False
        assert p.landmark.shape == (4, 3) and p.obstacle_points.shape == (1, 2)
    else:
        p = model.params
        assert isinstance(p, SetTheoreticParams) and p.dynamics is not None
        assert np.array_equal(p.dynamics.A, np.asarray(raw.A.data).reshape(4, 4))
        assert p.dynamics.w_bound == raw.w_bound
        assert isinstance(p.cost, OnlineCost) and p.cost.R_u.shape == (2, 2)
        if "controller.graph" in extra:
            sw = p.switching
            assert [(e.source, e.target) for e in sw.graph] == [(1, 2), (2, 1)]
            kinds = {f.name: f.kind for f in sw.families}
            assert kinds["scenario1"] == "scenario" and kinds["obstacle1_2"] == "obstacle"
            assert kinds["switch2_1"] == "switch"
            ring = next(f for f in sw.families if f.name == "obstacle1_1")
            assert ring.d is not None and ring.D is not None and ring.obstacle == 1
        else:
            assert p.switching is None
    assert same(dataclasses.replace(want, radius=model.radius), model)
    assert model.radius == load(path).world.robot_radius


def test_reproduce_of_the_major1_fixture_runs_in_major2(tmp_path: Path) -> None:
    from oatrace.analysis.compare import compare_data
    from oatrace.sim import parse_experiment, prepare_from_recorded, run

    old = load(FIXTURE)
    cfg = parse_experiment(old.config_toml, origin="small_v1.mcap:config.toml")
    prep = prepare_from_recorded(cfg, old.sets, old.models)
    with McapRecorder(tmp_path / "r.mcap") as sink:
        run(prep, sink, seed=int(old.meta["seed"]))
    new = load(tmp_path / "r.mcap")
    assert new.meta["schema_major"] == "2"
    assert same(old.models, new.models) and same(old.sets, new.sets)
    assert same(old.world, new.world)
    assert compare_data(old, new).within_tolerance


_SHARED = ("Matrix", "NamedArray", "SolverStats", "Obstacle", "Disc", "Certificate", "World",
           "ScenarioChange", "State", "Input", "ControllerStep", "Event", "Prediction",
           "Features")


@pytest.mark.parametrize("name", _SHARED)
def test_messages_other_than_model_and_sets_are_wire_identical_in_both_majors(name: str) -> None:
    # the reader parses major-1 time series with the major-2 classes
    def shape(d: object) -> list[tuple]:
        return [(f.name, f.number, f.type, f.is_repeated,
                 f.message_type.name if f.message_type else "") for f in d.fields]

    assert shape(getattr(pb, name).DESCRIPTOR) == shape(getattr(pb1, name).DESCRIPTOR)


def _model() -> ModelInfo:
    return ModelInfo(
        robot="r0", name="m", state_names=("x", "y"), input_names=("u",), dt=0.1,
        u_lower=-np.ones(1), u_upper=np.ones(1), state_H=np.zeros((0, 2)), state_g=np.zeros(0),
        position_index=(0, 1), radius=0.25,
        params=SetTheoreticParams(dynamics=LinearDynamics(np.eye(2), np.ones((2, 1)))),
    )  # fmt: skip


def test_polytope_and_polynomial_sets_round_trip(tmp_path: Path) -> None:
    cert = CertificateData("rpi", {"margin": np.array([0.1])}, 1e-8)
    poly = PolytopeSet(family="box", index=0, scenario=0, H=np.vstack([np.eye(2), -np.eye(2)]),
                       g=np.ones(4), labels=("x+", "y+", "x-", "y-"), certificates=(cert,))
    sos = PolynomialSet(
        family="sos", index=3, scenario=1, variables=("x", "y"),
        exponents=np.array([[2, 0], [1, 1], [0, 2]]), coefficients=np.array([1.0, 0.2, 2.0]),
        level=0.5, sos=(SosCertificate("level", np.array([[1, 0], [0, 1]]), np.eye(2)),),
        certificates=(cert,),
    )  # fmt: skip
    for s in (poly, sos):
        assert schema_name(s) == "oatrace.Set" and topic(s) == f"/sets/{s.family}"
        back = decode("oatrace.Set", encode(s).SerializeToString())
        assert same(back, s)
    assert encode(sos).WhichOneof("shape") == "polynomial"
    assert decode("oatrace.Set", encode(sos).SerializeToString()).exponents.dtype == np.int64
    with McapRecorder(tmp_path / "s.mcap") as sink:
        sink.open(RunMeta(experiment="sets", seed=0, config_toml="", config_hash="x"))
        for m in (_model(), poly, sos):
            sink.write(m)
    rec = load(tmp_path / "s.mcap")
    assert same(rec.sets, {"box": (poly,), "sos": (sos,)})
    assert same(rec.models["r0"], _model())  # its own radius, not a world's


def test_family_params_version_is_checked() -> None:
    data = encode(_model())
    assert data.WhichOneof("params") == "set_theoretic"
    assert data.set_theoretic.version == SetTheoreticParams.VERSION == 1
    data.set_theoretic.version = 2
    with pytest.raises(ValueError, match="SetTheoreticParams version 2"):
        decode("oatrace.ModelInfo", data.SerializeToString())


def test_major1_extra_refuses_unknown_or_incomplete_keys() -> None:
    with pytest.raises(ValueError, match="unknown ModelInfo.extra key"):
        params_from_extra({"controller.nonsense": np.zeros(1)})
    with pytest.raises(ValueError, match="lacks 'camera.delta_rp'"):
        params_from_extra({"landmark": np.zeros((1, 3))})


def test_the_reader_does_not_import_the_writer() -> None:
    for f in (REPO / "oatrace" / "record" / "reader").glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                assert node.module and "mcap_sink" not in node.module and \
                    "rerun_sink" not in node.module, f"{f.name} imports {node.module}"
