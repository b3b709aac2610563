"""The rerun sink: a synthetic run -> .rrd, verified by the rerun CLI and read back."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")

from oatrace.core import Mode, SolverStats, SolveStatus  # noqa: E402
from oatrace.record.rerun_sink import RerunRecorder, ellipse_2d, polygon_2d  # noqa: E402
from oatrace.trace import (  # noqa: E402
    ControllerStep,
    EllipsoidSet,
    Event,
    Input,
    Message,
    ModelInfo,
    Obstacle,
    Prediction,
    RunMeta,
    ScenarioChange,
    State,
    World,
)

N_STEPS = 500
DT_NS = 100_000_000  # 0.1 s
SWITCH = 250
N_SETS = 4


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    H = np.vstack([np.eye(2), -np.eye(2)])
    return H, np.concatenate([np.asarray(hi, float), -np.asarray(lo, float)])


def _meta() -> RunMeta:
    return RunMeta(experiment="synthetic", seed=7, config_toml="dt = 0.1\n", config_hash="abc",
                   extra={"controller": "settheoretic-lti"})


def synthetic_run() -> list[Message]:
    """ModelInfo, World (2 scenarios), sets, then N_STEPS of State/Input/ControllerStep."""
    msgs: list[Message] = [
        ModelInfo(
            robot="r0",
            name="double_integrator",
            state_names=("x", "y", "vx", "vy"),
            input_names=("ax", "ay"),
            dt=0.1,
            u_lower=np.array([-1.0, -1.0]),
            u_upper=np.array([1.0, 1.0]),
            state_H=np.zeros((0, 4)),
            state_g=np.zeros(0),
            position_index=(0, 1),
        )
    ]
    obstacles = [
        Obstacle(0, "block", *_box([2, 2], [3, 4])),
        Obstacle(1, "block", *_box([2, 2], [3, 4])),
        # a triangle x >= 5, y >= 1, x + y <= 8 (rows not axis-aligned)
        Obstacle(1, "wedge", np.array([[-1.0, 0], [0, -1], [1, 1]]), np.array([-5.0, -1, 8])),
    ]
    msgs.append(
        World(
            lower=np.array([-1.0, -1.0]),
            upper=np.array([10.0, 8.0]),
            obstacles=tuple(obstacles),
            scenarios=(0, 1),
            robot_radius=0.2,
            start=np.array([0.0, 0.0]),
            goal=np.array([9.0, 7.0]),
        )
    )
    for i in range(N_SETS):
        s = 1.0 + i
        msgs.append(
            EllipsoidSet(
                family="scen0",
                index=i,
                scenario=0,
                center=np.array([9.0, 7.0, 0.0, 0.0]),
                P=np.diag([s * s, 0.5 * s * s, 1.0, 1.0]),
                u_eq=np.zeros(2),
            )
        )
    t = np.arange(N_STEPS) * DT_NS
    rng = np.random.default_rng(0)
    for j in range(N_STEPS):
        a = j / N_STEPS
        z = np.array([9.0 * a, 7.0 * a * a, 0.9, 1.4 * a])
        msgs.append(State(t_ns=int(t[j]), robot="r0", z=z))
        u = np.clip(rng.normal(size=2) * 0.5, -1, 1)
        msgs.append(Input(t_ns=int(t[j]), robot="r0", u=u, lower=-np.ones(2), upper=np.ones(2)))
        k = N_SETS - 1 - min(N_SETS - 1, j * N_SETS // N_STEPS)
        msgs.append(
            ControllerStep(
                t_ns=int(t[j]),
                robot="r0",
                mode=Mode.ONLINE_QP,
                family="scen0",
                k=k,
                target_family="scen0",
                target_k=max(k - 1, 0),
                stats=SolverStats(solver="box_qp", status=SolveStatus.OPTIMAL, solve_time_s=4e-6),
                scenario=0 if j < SWITCH else 1,
            )
        )
        if j % 100 == 0:
            X = np.column_stack(
                [np.linspace(z[0], z[0] + 1, 11), np.full(11, z[1]), np.zeros((11, 2))]
            )
            msgs.append(Prediction(t_ns=int(t[j]), robot="r0", states=X, inputs=np.zeros((10, 2))))
        if j == SWITCH:
            msgs.append(ScenarioChange(t_ns=int(t[j]), scenario=1, previous=0))
            msgs.append(Event(t_ns=int(t[j]), level="info", kind="scenario", text="0 -> 1"))
    msgs.append(Event(t_ns=int(t[10]), level="warning", kind="solver", text="inaccurate"))
    msgs.append(Event(t_ns=int(t[-1]), level="info", kind="end", text="end of run"))
    return msgs


def rerun_cli() -> list[str]:
    """The `rerun` CLI that ships in the rerun-sdk wheel (next to python, on PATH, or -m)."""
    exe = Path(sys.executable).with_name("rerun")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def _write(path: Path, msgs: list[Message], **kw) -> Path:
    with RerunRecorder(str(path), **kw) as sink:
        sink.open(_meta())
        for m in msgs:
            sink.write(m)
    return path


@pytest.fixture(scope="module")
def rrd(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("rrd") / "synthetic.rrd", synthetic_run())


def _chunks(path: Path, *, blueprint: bool = False) -> list:
    reader = rr.chunk.RrdReader(str(path))
    store = reader.blueprints()[0] if blueprint else None
    return list(reader.stream(store=store))


def _rows(path: Path) -> Counter:
    """Temporal rows per entity path (summed over chunks)."""
    out: Counter = Counter()
    for c in _chunks(path):
        if not c.is_static:
            out[c.entity_path] += c.num_rows
    return out


def _entities(path: Path) -> set[str]:
    return {c.entity_path for c in _chunks(path)}


def test_rrd_verify_passes(rrd):
    res = subprocess.run([*rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "verified without error" in res.stdout + res.stderr


def test_rrd_print_lists_the_entities(rrd):
    res = subprocess.run([*rerun_cli(), "rrd", "print", str(rrd)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for path in (
        "/map/obstacles",
        "/map/sets/scen0",
        "/plots/input/ax",
        "/plots/membership/k",
    ):
        assert path in res.stdout


def test_expected_entities(rrd):
    ents = _entities(rrd)
    expected = {
        "/map",
        "/map/environment",
        "/map/obstacles",
        "/map/robot",
        "/map/trail",
        "/map/prediction",
        "/map/active_set",
        "/map/sets/scen0",
        "/map/start",
        "/map/goal",
        "/plots/state/x",
        "/plots/state/vy",
        "/plots/speed",
        "/plots/input/ax",
        "/plots/input/ay",
        "/plots/input/ax_lo",
        "/plots/input/ay_hi",
        "/plots/membership/k",
        "/plots/membership/target_k",
        "/plots/solver/solve_time_ms",
        "/plots/scenario",
        "/events",
    }
    assert expected <= ents, sorted(expected - ents)
    # one entity per family and one for the obstacles, never one per set or obstacle
    assert not any(e.startswith(("/map/sets/scen0/", "/map/obstacles/")) for e in ents)


def test_row_counts(rrd):
    rows = _rows(rrd)
    for e in (
        "/plots/membership/k",
        "/plots/solver/solve_time_ms",
        "/plots/input/ax",
        "/plots/input/ax_hi",
        "/plots/state/x",
        "/plots/speed",
        "/map/robot",
        "/map/trail",  # the trail grows: one row per state
    ):
        assert rows[e] == N_STEPS, e
    assert rows["/events"] == 3
    assert rows["/map/prediction"] == N_STEPS // 100
    # the active set is logged when (family, k) changes: N_SETS distinct values in a row
    assert rows["/map/active_set"] == N_SETS
    # obstacles at t0 and at the switch; scenario: start, jump (2 rows), end
    assert rows["/map/obstacles"] == 2
    assert rows["/plots/scenario"] == 4
    static = {c.entity_path for c in _chunks(rrd) if c.is_static}
    assert {"/map/environment", "/map/sets/scen0", "/map"} <= static


def _temporal(rrd, entity: str):
    [chunk] = [c for c in _chunks(rrd) if c.entity_path == entity and not c.is_static]
    return chunk.to_record_batch()


def test_the_trail_grows_with_time(rrd):
    strips = _temporal(rrd, "/map/trail").column("LineStrips2D:strips").to_pylist()
    lengths = [len(row[0]) if row else 0 for row in strips]
    assert lengths[:3] == [0, 2, 3] and lengths[-1] == N_STEPS
    assert lengths == sorted(lengths)


def test_sets_are_one_batch_coloured_by_index(rrd):
    [chunk] = [c for c in _chunks(rrd) if c.entity_path == "/map/sets/scen0"]
    b = chunk.to_record_batch()
    assert len(b.column("LineStrips2D:strips").to_pylist()[0]) == N_SETS
    colors = b.column("LineStrips2D:colors").to_pylist()[0]
    alphas = [c & 0xFF for c in colors]
    assert len(set(colors)) == N_SETS and alphas == sorted(alphas, reverse=True)
    assert b.column("LineStrips2D:labels").to_pylist()[0] == [f"scen0 k={i}" for i in
                                                               range(N_SETS)]


def test_the_map_is_y_up(rrd):
    [chunk] = [c for c in _chunks(rrd) if c.entity_path == "/map"]
    names = chunk.to_record_batch().schema.names
    assert any("ViewCoordinates" in n for n in names), names


def test_time_is_sim_time(rrd):
    [chunk] = [
        c for c in _chunks(rrd) if c.entity_path == "/plots/membership/k" and not c.is_static
    ]
    assert "sim_time" in chunk.timeline_names
    batch = chunk.to_record_batch()
    t = batch.column("sim_time").to_numpy()
    assert t[0] == np.timedelta64(0, "ns")
    assert t[-1] == np.timedelta64((N_STEPS - 1) * DT_NS, "ns")
    k = np.concatenate(batch.column("Scalars:scalars").to_pylist())
    assert k[0] == N_SETS - 1 and k[-1] == 0


def test_obstacles_follow_the_scenario(rrd):
    b = _temporal(rrd, "/map/obstacles")
    strips = b.column("LineStrips2D:strips").to_pylist()
    assert [len(row) for row in strips] == [1, 2]  # scenario 0: block; scenario 1: block + wedge
    assert b.column("LineStrips2D:labels").to_pylist() == [["block"], ["block", "wedge"]]
    # coloured by scenario (palette), and no static colour shadows the per-strip ones
    colors = b.column("LineStrips2D:colors").to_pylist()
    assert colors[0][0] != colors[1][0] and colors[1][0] == colors[1][1]
    static = [c for c in _chunks(rrd) if c.entity_path == "/map/obstacles" and c.is_static]
    assert all("LineStrips2D:colors" not in c.to_record_batch().schema.names for c in static)


def test_blueprint_is_embedded(rrd):
    reader = rr.chunk.RrdReader(str(rrd))
    assert len(reader.blueprints()) == 1
    assert reader.blueprints()[0].application_id == reader.recordings()[0].application_id
    bp = _chunks(rrd, blueprint=True)
    paths = {c.entity_path for c in bp}
    assert "/viewport" in paths
    assert sum(p.startswith("/view/") and p.count("/") == 2 for p in paths) >= 5


def test_close_is_idempotent_and_runs_on_exception(tmp_path):
    path = tmp_path / "crash.rrd"
    msgs = synthetic_run()
    with pytest.raises(RuntimeError, match="boom"), RerunRecorder(str(path)) as sink:
        sink.open(_meta())
        for m in msgs[:200]:
            sink.write(m)
        raise RuntimeError("boom")
    sink.close()
    with pytest.raises(RuntimeError, match="write after close"):
        sink.write(msgs[-1])
    res = subprocess.run([*rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "/map/obstacles" in _entities(path)


def test_periodic_flush_splits_but_keeps_every_row(tmp_path):
    path = _write(tmp_path / "small_batches.rrd", synthetic_run(), flush_every=64)
    rows = _rows(path)
    assert rows["/plots/membership/k"] == N_STEPS
    assert rows["/map/active_set"] == N_SETS  # change detection spans flushes
    n_chunks = sum(
        c.entity_path == "/plots/membership/k" and not c.is_static for c in _chunks(path)
    )
    assert n_chunks >= 2


def test_replay_from_mcap(tmp_path):
    pytest.importorskip("mcap")
    from oatrace.record.mcap_sink import McapRecorder
    from oatrace.record.view import view

    mcap = tmp_path / "run.mcap"
    with McapRecorder(str(mcap)) as sink:
        sink.open(_meta())
        for m in synthetic_run():
            sink.write(m)
    out = view(str(mcap))
    assert out == str(tmp_path / "run.rrd")
    assert _rows(Path(out))["/plots/membership/k"] == N_STEPS
    other = view(str(mcap), rrd_out=str(tmp_path / "elsewhere.rrd"))
    assert other == str(tmp_path / "elsewhere.rrd") and Path(other).exists()


def test_replay_of_a_truncated_mcap_says_so(tmp_path):
    pytest.importorskip("mcap")
    from oatrace.record.mcap_sink import McapRecorder
    from oatrace.record.view import view

    mcap = tmp_path / "cut.mcap"
    with McapRecorder(str(mcap), chunk_size=4096) as sink:
        sink.open(_meta())
        for m in synthetic_run():
            sink.write(m)
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    out = Path(view(str(mcap)))
    res = subprocess.run([*rerun_cli(), "rrd", "verify", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = _rows(out)
    assert 0 < rows["/plots/membership/k"] < N_STEPS
    [events] = [c for c in _chunks(out) if c.entity_path == "/events"]
    texts = [x for row in events.to_record_batch().column("TextLog:text").to_pylist() for x in row]
    assert any("truncated" in x for x in texts), texts


def test_spawn_without_a_display_is_one_clear_error(monkeypatch):
    from oatrace.core import OatraceError

    monkeypatch.setattr(sys, "platform", "linux")
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(OatraceError, match="no display"):
        RerunRecorder(None, spawn=True)


def test_needs_an_output():
    with pytest.raises(ValueError, match="path"):
        RerunRecorder(None)


def test_polygon_and_ellipse_geometry():
    tri = polygon_2d(np.array([[-1.0, 0], [0, -1], [1, 1]]), np.array([-5.0, -1, 8]))
    assert tri is not None and tri.shape == (3, 2)
    assert {tuple(np.round(v, 9)) for v in tri} == {(5.0, 1.0), (7.0, 1.0), (5.0, 3.0)}
    # an unbounded half-plane is drawn clipped to the environment box
    wall = polygon_2d(
        np.array([[1.0, 0.0]]), np.array([0.0]), np.array([-1.0, -1]), np.array([1.0, 1])
    )
    assert wall is not None and wall.shape == (4, 2) and wall[:, 0].max() == pytest.approx(0.0)
    assert polygon_2d(np.array([[1.0, 0.0]]), np.array([0.0])) is None
    e = ellipse_2d(np.array([1.0, 2.0, 0.0]), np.diag([4.0, 1.0, 9.0]), (0, 1))
    assert e is not None and e.shape == (64, 2)
    L = np.linalg.cholesky(np.diag([4.0, 1.0]))
    q = np.einsum(
        "ij,ij->i",
        np.linalg.solve(L, (e - [1.0, 2.0]).T).T,
        np.linalg.solve(L, (e - [1.0, 2.0]).T).T,
    )
    np.testing.assert_allclose(q, 1.0)  # every sample lies on the boundary
    assert ellipse_2d(np.zeros(2), np.zeros((2, 2))) is None
