"""McapRecorder: file layout, metadata, attachment, Foxglove channels, lifecycle.

`synthetic_run` is shared with the reader tests (imported from this module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcap.reader import make_reader

import oatrace
from oatrace.core import NS_PER_S, Mode, SolverStats, SolveStatus
from oatrace.record import McapRecorder
from oatrace.trace import (
    SCHEMA_MAJOR,
    CertificateData,
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    LinearDynamics,
    Message,
    ModelInfo,
    Obstacle,
    RunMeta,
    ScenarioChange,
    SetTheoreticParams,
    State,
    World,
    decode,
)

DT = 0.01
CONFIG = 'experiment = "synthetic"\nseed = 7\n[controller]\nhorizon = 10\n'


def synthetic_run(n_steps: int = 2000, seed: int = 7) -> tuple[RunMeta, list[Message]]:
    """A double-integrator run: model, world, 4 sets, n_steps of State/Input/Step, events."""
    rng = np.random.default_rng(seed)
    model = ModelInfo(
        robot="r0",
        name="double_integrator",
        state_names=("x", "y", "vx", "vy"),
        input_names=("ax", "ay"),
        dt=DT,
        u_lower=np.array([-1.0, -1.0]),
        u_upper=np.array([1.0, 1.0]),
        state_H=np.vstack([np.eye(4), -np.eye(4)]),
        state_g=np.full(8, 10.0),
        position_index=(0, 1),
        params=SetTheoreticParams(dynamics=LinearDynamics(
            A=np.eye(4) + DT * np.eye(4, k=2),
            B=np.vstack([0.5 * DT**2 * np.eye(2), DT * np.eye(2)]),
            G_w=np.eye(4),
            w_bound=0.01,
        )),
    )
    world = World(
        lower=np.array([-10.0, -10.0]),
        upper=np.array([10.0, 10.0]),
        obstacles=(
            Obstacle(scenario=0, name="box", H=np.vstack([np.eye(2), -np.eye(2)]),
                     g=np.array([2.0, 1.0, -1.0, 1.0])),
        ),
        scenarios=(0, 1),
        robot_radius=0.2,
        start=np.array([-5.0, -5.0, 0.0, 0.0]),
        goal=np.array([5.0, 5.0, 0.0, 0.0]),
    )
    sets = []
    for i in range(4):
        P = np.diag([4.0 - i, 3.0 - 0.5 * i, 1.0, 1.0])
        sets.append(
            EllipsoidSet(
                family="s0",
                index=3 - i,  # written out of order: the reader sorts by index
                scenario=0,
                center=np.array([float(i), float(i), 0.0, 0.0]),
                P=P,
                u_eq=np.zeros(2),
                local_gain=(i == 0),
                K=-np.ones((2, 4)) if i == 0 else None,
                W=np.eye(6),
                certificates=(
                    CertificateData(kind="one_step", data={"lam": np.array([0.5]),
                                                           "M": rng.normal(size=(3, 3))},
                                    tolerance=1e-7),
                ),
                halfspaces=np.array([[1.0, 0.0, 0.0, 0.0, 9.0]]),
                halfspace_labels=("box",),
            )
        )
    msgs: list[Message] = [model, world, *sets]
    z = np.array([-5.0, -5.0, 0.0, 0.0])
    scenario = 0
    for j in range(n_steps):
        t_ns = j * int(DT * NS_PER_S)
        if j == n_steps // 2:
            msgs.append(ScenarioChange(t_ns=t_ns, scenario=1, previous=0))
            msgs.append(Event(t_ns=t_ns, level="info", kind="scenario_change",
                              text="scenario 0 -> 1", data={"scenario": np.array([1.0])}))
            scenario = 1
        u = np.clip(rng.normal(size=2), -1.0, 1.0)
        msgs.append(State(t_ns=t_ns, robot="r0", z=z.copy()))
        solved = j % 3 != 0
        decision = {"u": u.copy(), "gamma_z": np.array([rng.random()])} if solved else {}
        msgs.append(
            ControllerStep(
                t_ns=t_ns,
                robot="r0",
                mode=Mode.ONLINE_QP if solved else Mode.LOCAL_GAIN,
                family="s0",
                k=j % 4,
                target_family="s0",
                target_k=max(j % 4 - 1, 0),
                stats=SolverStats(solver="clarabel", status=SolveStatus.OPTIMAL, iterations=j % 9,
                                  solve_time_s=1e-3 * rng.random(), objective=rng.random(),
                                  primal_residual=1e-9, dual_residual=2e-9)
                if solved else SolverStats.none(),
                decision=decision,
                fallback=(j == 17),
                scenario=scenario,
            )
        )
        msgs.append(Input(t_ns=t_ns, robot="r0", u=u, lower=-np.ones(2), upper=np.ones(2)))
        if j == 17:
            msgs.append(Event(t_ns=t_ns, level="warning", kind="fallback", text="fallback used"))
        dyn = model.params.dynamics
        z = dyn.A @ z + dyn.B @ u
    msgs.append(Event(t_ns=n_steps * int(DT * NS_PER_S), level="info", kind="end", text="done"))
    meta = RunMeta(experiment="synthetic", seed=seed, config_toml=CONFIG, config_hash="abc123",
                   description="synthetic test run", extra={"controller": "set_theoretic"})
    return meta, msgs


def write_run(path: str, meta: RunMeta, msgs: list[Message], **kw: object) -> None:
    with McapRecorder(path, **kw) as rec:  # type: ignore[arg-type]
        rec.open(meta)
        for m in msgs:
            rec.write(m)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, RunMeta, list[Message]]:
    meta, msgs = synthetic_run()
    path = str(tmp_path_factory.mktemp("sink") / "run.mcap")
    write_run(path, meta, msgs)
    return path, meta, msgs


def test_file_opens_with_make_reader_and_has_zstd_chunks(run_file) -> None:
    path, _meta, msgs = run_file
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert len(summary.chunk_indexes) > 3  # 64 KiB chunks
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        schemas = {s.name: s for s in summary.schemas.values()}
        for name in ("oatrace.State", "oatrace.Input", "oatrace.ControllerStep",
                     "oatrace.ModelInfo", "oatrace.World", "oatrace.Set",
                     "oatrace.Event", "oatrace.ScenarioChange"):
            assert schemas[name].encoding == "protobuf"
        topics = {c.topic: c for c in summary.channels.values()}
        assert topics["/robot/r0/state"].message_encoding == "protobuf"
        stats = summary.statistics
        assert stats is not None
        by_topic = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
        assert by_topic["/robot/r0/state"] == sum(isinstance(m, State) for m in msgs)
        assert by_topic["/sets/s0"] == 4


def test_times_are_simulated_and_sequences_per_channel(run_file) -> None:
    path, _meta, msgs = run_file
    states = [m for m in msgs if isinstance(m, State)]
    with open(path, "rb") as f:
        got = [(s, c, m) for s, c, m in make_reader(f).iter_messages(topics=["/robot/r0/state"])]
    assert [m.log_time for _s, _c, m in got] == [s.t_ns for s in states]
    assert all(m.publish_time == m.log_time for _s, _c, m in got)
    assert [m.sequence for _s, _c, m in got] == list(range(len(states)))
    assert decode("oatrace.State", got[5][2].data).t_ns == states[5].t_ns


def test_metadata_and_config_attachment(run_file) -> None:
    path, meta, _msgs = run_file
    with open(path, "rb") as f:
        reader = make_reader(f)
        md = {m.name: m.metadata for m in reader.iter_metadata()}
        atts = {a.name: a for a in reader.iter_attachments()}
    info = md["oatrace"]
    assert info["oatrace_version"] == oatrace.__version__
    assert info["experiment"] == "synthetic"
    assert info["seed"] == "7"
    assert info["config_hash"] == "abc123"
    assert info["schema_major"] == str(SCHEMA_MAJOR)
    assert info["description"] == "synthetic test run"
    assert info["controller"] == "set_theoretic"
    for key in ("python", "numpy_version", "protobuf_version", "mcap_version", "start_time"):
        assert info[key]
    assert all(isinstance(v, str) for v in info.values())
    assert atts["config.toml"].media_type == "application/toml"
    assert atts["config.toml"].data.decode() == meta.config_toml


def test_foxglove_channels(run_file) -> None:
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from google.protobuf import descriptor_pb2

    path, _meta, msgs = run_file
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        chans = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        assert chans["/scene/world"].name == "foxglove.SceneUpdate"
        assert chans["/scene/obstacles"].name == "foxglove.SceneUpdate"
        assert chans["/scene/sets/s0"].name == "foxglove.SceneUpdate"  # one topic per family
        assert chans["/robot/r0/pose"].name == "foxglove.PoseInFrame"
        assert chans["/log"].name == "foxglove.Log"
        fds = descriptor_pb2.FileDescriptorSet.FromString(chans["/scene/world"].data)
        files = [fd.name for fd in fds.file]
        assert files[-1] == "foxglove/SceneUpdate.proto"
        assert "google/protobuf/timestamp.proto" in files  # dependencies included

        def decoded(t: str) -> list:
            return [SceneUpdate.FromString(m.data) for _s, _c, m in reader.iter_messages(
                topics=[t])]

        world, obstacles, sets = (decoded(t) for t in ("/scene/world", "/scene/obstacles",
                                                        "/scene/sets/s0"))
        poses = [PoseInFrame.FromString(m.data)
                 for _s, _c, m in reader.iter_messages(topics=["/robot/r0/pose"])]
    assert len(world) == 1
    assert {e.id for e in world[0].entities} == {"environment", "start", "goal"}
    [box] = obstacles[0].entities
    assert box.id == "obstacles"
    assert {kv.key: kv.value for kv in box.metadata}["scenario"] == "0"
    pts = sorted((p.x, p.y) for p in box.lines[0].points)
    assert pts == [(1.0, -1.0), (1.0, 1.0), (2.0, -1.0), (2.0, 1.0)]
    assert box.lines[0].type == box.lines[0].LINE_LOOP
    assert len(sets) == 1  # the family's sets in one message, ordered by index
    [fam] = sets[0].entities
    assert fam.id == "sets/s0" and len(fam.lines) == 4
    assert {kv.key: kv.value for kv in fam.metadata}["indices"] == "0,1,2,3"
    ell = fam.lines[3]  # index 3
    assert len(ell.points) == 64
    # first point: c + chol(P_pp) [1, 0] = (0 + 2, 0)
    assert (ell.points[0].x, ell.points[0].y) == pytest.approx((2.0, 0.0))
    states = [m for m in msgs if isinstance(m, State)]
    assert len(poses) == len(states)
    assert poses[0].frame_id == "world"
    s = states[10]
    assert poses[10].pose.position.x == pytest.approx(s.z[0])
    yaw = math.atan2(s.z[3], s.z[2])
    q = poses[10].pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(yaw)


def test_foxglove_false_writes_only_oatrace_topics(tmp_path) -> None:
    meta, msgs = synthetic_run(50)
    path = str(tmp_path / "plain.mcap")
    write_run(path, meta, msgs, foxglove=False)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert all(s.name.startswith("oatrace.") for s in summary.schemas.values())
    assert all(not c.topic.startswith(("/scene", "/log")) for c in summary.channels.values())


def test_close_is_idempotent_and_exit_closes_on_exception(tmp_path) -> None:
    meta, msgs = synthetic_run(30)
    path = str(tmp_path / "crash.mcap")
    with pytest.raises(RuntimeError, match="boom"):
        with McapRecorder(path) as rec:
            rec.open(meta)
            for m in msgs:
                rec.write(m)
            raise RuntimeError("boom")
    rec.close()  # second close: no-op
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()  # finished: summary and footer present
    assert summary is not None and summary.statistics.message_count > 0
    with pytest.raises(RuntimeError, match="after close"):
        rec.write(msgs[0])


def test_write_before_open_and_close_without_open(tmp_path) -> None:
    rec = McapRecorder(str(tmp_path / "never.mcap"))
    with pytest.raises(RuntimeError, match="before open"):
        rec.write(synthetic_run(1)[1][0])
    rec.close()
    rec.close()
