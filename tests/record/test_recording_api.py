"""The Python API of a Recording: time series are methods, static things attributes;
plans in their own long-format frame; a missing series is one RecordingError line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import oatrace
from oatrace.core import Mode, OatraceError, SolverStats, SolveStatus
from oatrace.record import iter_messages, recording_from_messages
from oatrace.trace import ControllerStep, ModelInfo, State

REPO = Path(__file__).resolve().parents[2]
VPC = REPO / "recordings" / "vpc2020-omega2.mcap"
LTI = "recordings/lti-single.mcap"

SERIES = ("states", "inputs", "steps", "plans", "features", "predictions")
GLOBAL_SERIES = ("events", "scenarios")
STATIC = ("meta", "config_toml", "world", "models", "sets", "topics", "problems", "robots")


@pytest.fixture(scope="module")
def vpc() -> oatrace.Recording:
    return oatrace.load(VPC)


@pytest.fixture
def lti(monkeypatch: pytest.MonkeyPatch) -> oatrace.Recording:
    monkeypatch.chdir(REPO)
    return oatrace.load(LTI)


def test_time_series_are_methods_and_static_things_attributes(vpc) -> None:
    for name in SERIES:
        for df in (getattr(vpc, name)(), getattr(vpc, name)("robot0")):
            assert isinstance(df, pd.DataFrame) and len(df), name
            assert list(df.columns[:2]) == ["t_ns", "t"], name
            assert df["t_ns"].dtype == np.int64, name
            np.testing.assert_array_equal(df["t"], df["t_ns"] / 1e9)
    for name in GLOBAL_SERIES:
        df = getattr(vpc, name)()
        assert isinstance(df, pd.DataFrame) and list(df.columns[:2]) == ["t_ns", "t"], name
    for name in STATIC:
        assert not callable(getattr(vpc, name)), name
    assert vpc.robots == ("robot0",)
    assert isinstance(vpc.meta, dict) and isinstance(vpc.config_toml, str)
    assert "Time series are *methods*" in (oatrace.Recording.__doc__ or "")


def test_plans_are_long_format_and_steps_scalar(vpc) -> None:
    steps, plans = vpc.steps(), vpc.plans()
    n_c = vpc.models["robot0"].params.controller.N_c
    assert n_c == 15
    assert len(steps.columns) < 40
    assert not [c for c in steps.columns if "[" in c]
    assert len(plans) == len(steps) * n_c
    assert list(plans.columns) == [
        "t_ns", "t", "move", "v", "omega_r", "omega_p",
        "U_solver[v]", "U_solver[omega_r]", "U_solver[omega_p]",
        "v_lo", "omega_r_lo", "omega_p_lo", "v_hi", "omega_r_hi", "omega_p_hi",
    ]
    assert plans["move"].tolist()[: n_c + 1] == [*range(n_c), 0]
    np.testing.assert_array_equal(plans["t_ns"].unique(), steps["t_ns"])
    # the values are the logged decisions, row = move
    typed = [m for m in iter_messages(VPC).messages if isinstance(m, ControllerStep)]
    k = 7
    at = plans[plans["t_ns"] == typed[k].t_ns]
    np.testing.assert_array_equal(at[["v", "omega_r", "omega_p"]], typed[k].decision["U"])
    np.testing.assert_array_equal(at[["v_hi", "omega_r_hi", "omega_p_hi"]],
                                  typed[k].decision["upper"])
    # the one-row decisions stay in steps
    assert steps["terminal_margin"].iloc[k] == typed[k].decision["terminal_margin"][0]


def test_predictions_long_format(vpc) -> None:
    pred = vpc.predictions()
    msgs = vpc.prediction_messages["robot0"]
    assert len(pred) == sum(len(m.states) for m in msgs)
    assert list(pred.columns) == ["t_ns", "t", "move", "x", "y", "theta_r", "theta_p",
                                  "v", "omega_r", "omega_p"]
    first = pred[pred["t_ns"] == msgs[0].t_ns]
    np.testing.assert_array_equal(first[["x", "y", "theta_r", "theta_p"]], msgs[0].states)
    np.testing.assert_array_equal(first[["v", "omega_r", "omega_p"]].iloc[:-1], msgs[0].inputs)
    assert first[["v", "omega_r", "omega_p"]].iloc[-1].isna().all()


def _step(t_ns: int, decision: dict) -> ControllerStep:
    return ControllerStep(t_ns=t_ns, robot="a", mode=Mode.ONLINE_QP, family="", k=-1,
                          target_family="", target_k=-1,
                          stats=SolverStats("x", SolveStatus.OPTIMAL), decision=decision)


def test_plans_of_varying_height_and_naming() -> None:
    model = ModelInfo(robot="a", name="m", state_names=("p",), input_names=("u1", "u2"),
                      dt=0.1, u_lower=-np.ones(2), u_upper=np.ones(2), state_H=np.zeros((0, 1)),
                      state_g=np.zeros(0), position_index=(0,))
    msgs = [
        model,
        _step(0, {"U": np.arange(6.0).reshape(3, 2), "lower": -np.ones((3, 2)),
                  "Z": np.arange(9.0).reshape(3, 3), "s": np.array([1.0]),
                  "w": np.array([1.0, 2.0])}),
        _step(10, {"s": np.array([2.0])}),  # no matrix decision: no plan rows
        _step(20, {"U": np.ones((2, 2)), "col": np.array([[5.0], [6.0]])}),
    ]
    rec = recording_from_messages(msgs, {}, None)
    steps = rec.steps()
    assert list(steps.columns[-3:]) == ["s", "w[0]", "w[1]"]
    plans = rec.plans("a")
    assert list(plans.columns) == ["t_ns", "t", "move", "u1", "u2", "u1_lo", "u2_lo",
                                   "Z[0]", "Z[1]", "Z[2]", "col"]
    assert plans["t_ns"].tolist() == [0, 0, 0, 20, 20]
    assert plans["move"].tolist() == [0, 1, 2, 0, 1]
    np.testing.assert_array_equal(plans["u2"], [1.0, 3.0, 5.0, 1.0, 1.0])
    assert plans["u1_lo"].iloc[3:].isna().all() and plans["col"].iloc[:3].isna().all()
    assert plans["col"].iloc[3:].tolist() == [5.0, 6.0]


def test_a_missing_series_is_one_recording_error_line(lti) -> None:
    with pytest.raises(oatrace.RecordingError) as e:
        lti.features()
    assert str(e.value) == (
        "recordings/lti-single.mcap has no features (topics: /controller/robot0/step, "
        "/events, /robot/robot0/input, /robot/robot0/state, /world/scenario)")
    # still a KeyError / LookupError for code that probes with except KeyError
    assert isinstance(e.value, KeyError) and isinstance(e.value, LookupError)
    assert isinstance(e.value, OatraceError)
    for name in ("plans", "predictions"):
        with pytest.raises(oatrace.RecordingError, match=f"^recordings/lti-single.mcap has no "
                           f"{name} \\(topics: /controller/robot0/step, "):
            getattr(lti, name)()
    with pytest.raises(oatrace.RecordingError) as e:
        lti.states("robot9")
    assert str(e.value) == "recordings/lti-single.mcap has no robot 'robot9' (robots: robot0)"
    two = recording_from_messages(
        [State(t_ns=0, robot=r, z=np.zeros(1)) for r in ("a", "b")], {}, None)
    with pytest.raises(oatrace.RecordingError, match="several robots \\(a, b\\); pass robot="):
        two.states()
    with pytest.raises(oatrace.RecordingError, match="^the recording has no controller steps "
                       "for robot a \\(topics: /robot/a/state, /robot/b/state\\)$"):
        two.steps("a")


def test_certificates_still_see_a_missing_series_as_absent(lti) -> None:
    from oatrace.analysis.certificates._common import frame

    assert frame(lti, "features", "robot0") is None
    assert frame(lti, "states", "robot9") is None
    assert frame(lti, "states", "robot0") is not None


def test_package_exports() -> None:
    from oatrace import (  # noqa: F401 - importable
        ConfigError,
        DesignError,
        OatraceError,
        Recording,
        RecordingError,
        __version__,
        core,
        load,
    )
    from oatrace.record import reader

    assert RecordingError is core.RecordingError and issubclass(RecordingError, OatraceError)
    assert Recording is reader.Recording and load is oatrace.load
    assert set(oatrace.__all__) == {"ConfigError", "DesignError", "OatraceError", "Recording",
                                    "RecordingError", "__version__", "load"}
    names = dir(oatrace)
    assert "TYPE_CHECKING" not in names and "annotations" not in names
    assert {n for n in names if not n.startswith("__")} == set(oatrace.__all__) - {"__version__"}
    with pytest.raises(AttributeError):
        oatrace.no_such_name  # noqa: B018


def test_import_oatrace_is_light() -> None:
    code = ("import sys, oatrace; assert 'pandas' not in sys.modules; "
            "from oatrace import RecordingError; assert 'pandas' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_diff_compares_the_plans_too() -> None:
    from oatrace.analysis.diff import diff_recordings

    a = recording_from_messages([_step(0, {"U": np.zeros((3, 2))})], {}, None)
    b = recording_from_messages([_step(0, {"U": np.eye(3, 2)})], {}, None)
    assert diff_recordings(a, a) == []
    (d,) = diff_recordings(a, b)
    assert str(d) == "/controller/a/step (plans): 1 rows differ in 'U[0]', first at t=0: 0.0 vs 1.0"
