"""Reader: MCAP -> Recording equals recording_from_messages; columns; typed path; codegen."""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_mcap_sink import synthetic_run, write_run

from oatrace.record import Recording, iter_messages, load, recording_from_messages
from oatrace.trace import (
    SCHEMA_MAJOR,
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    MemoryRecorder,
    Message,
    ModelInfo,
    ScenarioChange,
    State,
    World,
    decode,
    encode,
    schema_name,
)

REPO = Path(__file__).resolve().parents[2]


def same(a: object, b: object) -> bool:
    """Deep equality for typed messages (numpy arrays compared exactly)."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(
            same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b or (a != a and b != b)  # NaN == NaN


def roundtrip(m: Message) -> Message:
    """The message as protobuf gives it back (NamedArray vectors come back 2-D, (1, n))."""
    return decode(schema_name(m), encode(m).SerializeToString())


def assert_same_recording(got: Recording, want: Recording) -> None:
    assert got.topics.keys() == want.topics.keys()
    for name in want.topics:
        pd.testing.assert_frame_equal(got.topics[name], want.topics[name], check_exact=True)
    assert same(got.models, want.models)
    assert same(got.world, want.world)
    assert same(got.sets, want.sets)
    assert same(got.prediction_messages, want.prediction_messages)
    assert got.plan_frames.keys() == want.plan_frames.keys()
    for robot in want.plan_frames:
        pd.testing.assert_frame_equal(got.plan_frames[robot], want.plan_frames[robot],
                                      check_exact=True)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, list[Message]]:
    meta, msgs = synthetic_run()
    path = str(tmp_path_factory.mktemp("reader") / "run.mcap")
    write_run(path, meta, msgs)
    return path, msgs


def test_load_equals_recording_from_messages(run) -> None:
    path, msgs = run
    rec = load(path)
    assert rec.problems == ()
    assert rec.truncated_at_s is None
    assert rec.path == path
    want = recording_from_messages(msgs, rec.meta, rec.config_toml)
    assert_same_recording(rec, want)
    assert rec.meta["experiment"] == "synthetic"
    assert rec.config_toml is not None and "horizon = 10" in rec.config_toml


def test_memory_recorder_gives_the_same_recording(run) -> None:
    path, msgs = run
    mem = MemoryRecorder()
    with mem:
        for m in msgs:
            mem.write(m)
    assert_same_recording(load(path), recording_from_messages(mem.messages, {}, None))


def test_state_and_input_columns(run) -> None:
    path, msgs = run
    rec = load(path)
    states = [m for m in msgs if isinstance(m, State)]
    inputs = [m for m in msgs if isinstance(m, Input)]
    df = rec.states()
    assert list(df.columns) == ["t_ns", "t", "x", "y", "vx", "vy"]
    assert df["t_ns"].dtype == np.int64 and df["t"].dtype == np.float64
    np.testing.assert_array_equal(df[["x", "y", "vx", "vy"]].to_numpy(),
                                  np.array([s.z for s in states]))
    np.testing.assert_array_equal(df["t"].to_numpy(), np.array([s.t_ns for s in states]) / 1e9)
    di = rec.inputs("r0")
    assert list(di.columns) == ["t_ns", "t", "ax", "ay", "ax_lo", "ax_hi", "ay_lo", "ay_hi"]
    np.testing.assert_array_equal(di[["ax", "ay"]].to_numpy(), np.array([u.u for u in inputs]))
    assert (di["ax_lo"] == -1.0).all() and (di["ay_hi"] == 1.0).all()


def test_step_columns(run) -> None:
    path, msgs = run
    steps = [m for m in msgs if isinstance(m, ControllerStep)]
    df = load(path).steps()
    assert list(df.columns) == [
        "t_ns", "t", "mode", "family", "k", "target_family", "target_k", "scenario",
        "fallback", "solver", "status", "iterations", "solve_time_s", "objective",
        "primal_residual", "dual_residual", "u[0]", "u[1]", "gamma_z",
    ]
    assert len(df) == len(steps) == 2000
    assert list(df["mode"][:3]) == ["local_gain", "online_qp", "online_qp"]
    assert list(df["status"][:2]) == ["not_solved", "optimal"]
    assert df["k"].dtype == np.int64 and df["fallback"].dtype == bool
    assert df["fallback"].sum() == 1 and bool(df["fallback"][17])
    assert np.isnan(df["gamma_z"][0]) and df["gamma_z"][1] == steps[1].decision["gamma_z"][0]
    assert df["u[1]"][2] == steps[2].decision["u"][1]
    np.testing.assert_array_equal(df["iterations"], [s.stats.iterations for s in steps])
    np.testing.assert_array_equal(df["scenario"][998:1002], [0, 0, 1, 1])


def test_events_scenarios_sets_models(run) -> None:
    path, msgs = run
    rec = load(path)
    ev = rec.events()
    assert list(ev.columns) == ["t_ns", "t", "level", "kind", "text"]
    assert list(ev["kind"]) == ["fallback", "scenario_change", "end"]
    sc = rec.scenarios()
    assert list(sc.columns) == ["t_ns", "t", "scenario", "previous"]
    assert sc.iloc[0].to_dict() == {"t_ns": 10_000_000_000, "t": 10.0, "scenario": 1,
                                    "previous": 0}
    assert [e.index for e in rec.sets["s0"]] == [0, 1, 2, 3]
    src = {e.index: roundtrip(e) for e in msgs if isinstance(e, EllipsoidSet)}
    assert all(same(e, src[e.index]) for e in rec.sets["s0"])
    world = next(m for m in msgs if isinstance(m, World))
    model = next(m for m in msgs if isinstance(m, ModelInfo))
    assert model.radius is None  # not recorded: the reader gives the world's
    assert same(rec.models["r0"], dataclasses.replace(model, radius=world.robot_radius))
    assert same(rec.world, world)
    assert rec.robots == ("r0",)
    with pytest.raises(KeyError, match="has no robot 'nobody'"):
        rec.states("nobody")


def test_iter_messages_returns_typed_messages_in_order(run) -> None:
    path, msgs = run
    meta, config, problems, got = iter_messages(path)
    assert problems == []
    assert meta["seed"] == "7" and config is not None
    assert len(got) == len(msgs)
    assert all(same(a, roundtrip(b)) for a, b in zip(got, msgs, strict=True))


def test_empty_topics_give_empty_frames() -> None:
    rec = recording_from_messages([], {}, None)
    assert list(rec.events().columns) == ["t_ns", "t", "level", "kind", "text"]
    assert rec.scenarios().empty
    assert rec.topics == {} and rec.world is None


def test_missing_model_falls_back_to_z_names() -> None:
    msgs = [State(t_ns=i, robot="a", z=np.array([1.0, 2.0])) for i in range(3)]
    msgs += [ScenarioChange(t_ns=5, scenario=2, previous=1),
             Event(t_ns=6, level="error", kind="x", text="y")]
    rec = recording_from_messages(msgs, {}, None)
    assert list(rec.states().columns) == ["t_ns", "t", "z0", "z1"]
    assert rec.events()["level"].tolist() == ["error"]


def test_encode_roundtrip_sanity() -> None:
    # the recorder relies on encode() setting schema_version on every message
    _meta, msgs = synthetic_run(3)
    assert all(encode(m).schema_version == SCHEMA_MAJOR == 2 for m in msgs)


def test_generated_protobuf_module_matches_regeneration(tmp_path) -> None:
    if importlib.util.find_spec("grpc_tools") is None:
        pytest.skip("grpcio-tools is not installed (pip install oatrace[dev])")
    schemas = REPO / "oatrace" / "trace" / "schemas"
    subprocess.run(
        [sys.executable, "-m", "grpc_tools.protoc", f"-I{schemas}", f"--python_out={tmp_path}",
         f"--pyi_out={tmp_path}", str(schemas / "oatrace.proto"),
         str(schemas / "oatrace_v1.proto")],
        check=True, cwd=REPO, capture_output=True,
    )
    committed = REPO / "oatrace" / "trace" / "_pb"
    for name in ("oatrace_pb2.py", "oatrace_pb2.pyi", "oatrace_v1_pb2.py", "oatrace_v1_pb2.pyi"):
        assert (tmp_path / name).read_bytes() == (committed / name).read_bytes(), (
            f"{name} differs from regeneration: run grpc_tools.protoc and commit the result"
        )
