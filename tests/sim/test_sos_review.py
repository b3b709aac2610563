"""The closed-loop SOS run's design and config, review of issue 11: the run's family is
accepted with the families' back-off (a set whose recorded certificate might not re-check
is one DesignError line, not a run whose chain certificates fail), and a guide waypoint
outside the environment box is refused by the config."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from oatrace.controllers.sos.design import SosSet
from oatrace.core import ConfigError, DesignError
from oatrace.sets.sos import GramCertificate
from oatrace.sim import parse_experiment
from oatrace.sim.loop import prepare
from oatrace.trace import BACKOFF, ONE_STEP_TOL, backoff_problem

SHORT = Path(__file__).resolve().parents[2] / "experiments" / "franze2015-short.toml"


def _set(residual: float, min_eig: float, k: int = 1) -> SosSet:
    g = GramCertificate("step", np.zeros((10, 8), dtype=np.int64), np.eye(10), min_eig,
                        residual, None)  # type: ignore[arg-type]
    return SosSet(k=k, centre=np.zeros(6), Q=np.eye(6), certificates=(g,))


def test_backoff_problem_names_the_set_without_room() -> None:
    assert backoff_problem(_set(1e-11, 1e-5)) == ""
    assert backoff_problem(SosSet(k=0, centre=np.zeros(6), Q=np.eye(6))) == ""
    # within the checker's ONE_STEP_TOL, but not a factor BACKOFF inside it
    for res, eig in ((2 * ONE_STEP_TOL / BACKOFF, 1e-5), (1e-12, 0.5 * BACKOFF * ONE_STEP_TOL)):
        why = backoff_problem(_set(res, eig))
        assert why.startswith("set 1: ") and "another machine" in why and "\n" not in why


def test_the_run_refuses_a_family_without_room(monkeypatch: pytest.MonkeyPatch) -> None:
    import oatrace.controllers.sos.experiment as ex

    fam = [SosSet(k=0, centre=np.zeros(6), Q=np.eye(6)), _set(1e-11, 1e-5),
           _set(2e-8, 1e-5, 2)]
    monkeypatch.setattr(ex, "design_family", lambda *a, **k: fam)
    cfg = parse_experiment(SHORT.read_text(), origin=str(SHORT))
    with pytest.raises(DesignError, match=r"^family sos_chain's set 2: Gram residual 2e-08") as e:
        prepare(cfg)
    assert "\n" not in str(e.value)
    monkeypatch.setattr(ex, "design_family", lambda *a, **k: fam[:2])
    assert len(prepare(cfg).design.families["sos_chain"]) == 2


def test_a_waypoint_outside_the_box_is_a_config_error() -> None:
    src = SHORT.read_text()
    old = "waypoints = [[1.0, 1.0], [2.5, 1.0], [2.5, 2.5]]"
    assert old in src
    with pytest.raises(ConfigError, match=r"families.waypoints \[6.0, 1.0\] is outside") as e:
        parse_experiment(src.replace(old, "waypoints = [[1.0, 1.0], [6.0, 1.0], [2.5, 2.5]]"),
                         origin="short")
    assert "\n" not in str(e.value)



def _committed_sets() -> list[object]:
    from oatrace.record import load

    rec = load(str(SHORT.parents[1] / "recordings" / "franze2015-sos-chain.mcap"))
    return sorted(rec.sets["sos_chain"], key=lambda s: s.index)[:3]


@pytest.mark.parametrize(("codes", "shown"), [
    ([float("nan")], "'?'"), ([1e20], "'?'"), ([120.0, 121.0, 122.0], "'xyz'"), ([], "'?'")])
def test_a_malformed_recorded_step_map_is_one_error_line(codes: list[float], shown: str) -> None:
    """``oatrace reproduce`` / the families cache rebuild the sets from their data: a
    step_map that is no known name is refused (it was a traceback on NaN or a huge code,
    and an unknown name was run as Euler)."""
    from oatrace.controllers.sos.moving import recorded_set
    from oatrace.core import OatraceError
    from oatrace.sim._sos import recorded_family
    from oatrace.trace._sos import name_codes

    msgs = _committed_sets()
    cd = msgs[1].certificates[0]
    good = recorded_set(1, {**cd.data, "step_map": name_codes("trim_rotation")})
    assert good.step_map == "trim_rotation"
    assert recorded_set(1, dict(cd.data)).step_map == "euler"
    bad = {**cd.data, "step_map": np.array(codes)}
    with pytest.raises(ValueError, match=re.escape(f"recorded step_map {shown} is not one of")):
        recorded_set(1, bad)
    tampered = [msgs[0], dataclasses.replace(msgs[1], certificates=(
        dataclasses.replace(cd, data=bad),)), msgs[2]]
    with pytest.raises(OatraceError,
                       match=re.escape("recorded set sos_chain[1]: recorded step_map")) as e:
        recorded_family(tampered)
    assert "\n" not in str(e.value)


@pytest.fixture(scope="module")
def short_run():  # type: ignore[no-untyped-def]
    from oatrace.trace import MemoryRecorder

    mem = MemoryRecorder()
    with mem:
        from oatrace.sim.loop import run

        run(prepare(parse_experiment(SHORT.read_text(), origin=str(SHORT))), mem)
    return mem


def test_a_claim_on_another_family_is_not_skipped(short_run) -> None:  # type: ignore[no-untyped-def]
    """A step whose ControllerStep names a family without recorded sets claims a set that
    is not recorded: inconclusive. It was skipped as 'unclaimed', so a state moved out of
    its set on a relabelled step let sos_membership and sos_step_admissible hold."""
    from oatrace.analysis.certificates import Verdict
    from oatrace.analysis.certificates.sos_loop import sos_membership, sos_step_admissible
    from oatrace.record import recording_from_messages
    from oatrace.trace import ControllerStep, State

    msgs = list(short_run.messages)
    steps = [i for i, m in enumerate(msgs) if isinstance(m, ControllerStep) and m.k >= 5]
    j = steps[0]
    t = msgs[j].t_ns
    out = []
    for i, m in enumerate(msgs):
        if i == j:
            m = dataclasses.replace(m, family="elsewhere")
        elif isinstance(m, State) and m.t_ns == t:
            z = m.z.copy()
            z[1] += 1.0  # 1 m across the path: outside its set
            m = dataclasses.replace(m, z=z)
        out.append(m)
    rec = recording_from_messages(out, dict(short_run.meta.extra), None, ())
    for fn in (sos_membership, sos_step_admissible):
        c = fn(rec)
        assert c.verdict is Verdict.INCONCLUSIVE, (fn.__name__, c.verdict, c.reason)
        assert "not recorded" in c.reason


def test_the_run_records_the_range_caps_it_designed_with(short_run) -> None:  # type: ignore[no-untyped-def]
    """The run recorded caps = () although every set was designed with the range caps
    |d_i| <= 0.1 on s, c, theta' (turned with the heading): sos_limits checked less than was
    imposed. Now the caps are recorded and a tampered cap is caught."""
    from oatrace.analysis.certificates import Verdict, sos_limits
    from oatrace.controllers.sos.experiment import FamilySpec
    from oatrace.record import recording_from_messages
    from oatrace.trace import PolynomialSet

    caps = FamilySpec(np.zeros((2, 2))).options.caps
    msgs = list(short_run.messages)
    sets = [m for m in msgs if isinstance(m, PolynomialSet) and m.index >= 1]
    for s in sets:
        d = s.certificates[0].data
        assert np.array_equal(d["caps"], np.array(caps, dtype=float))
        assert "".join(chr(int(x)) for x in d["caps_frame"]) == "heading"
    rec = recording_from_messages(msgs, dict(short_run.meta.extra), None, ())
    assert sos_limits(rec).verdict is Verdict.HOLDS
    k = sets[len(sets) // 2].index
    out = []
    for m in msgs:
        if isinstance(m, PolynomialSet) and m.index == k:
            cd = m.certificates[0]
            tight = np.array(cd.data["caps"], dtype=float)
            tight[:, 1] = 1e-3
            m = dataclasses.replace(m, certificates=(
                dataclasses.replace(cd, data={**cd.data, "caps": tight}),))
        out.append(m)
    c = sos_limits(recording_from_messages(out, dict(short_run.meta.extra), None, ()))
    assert c.verdict is Verdict.VIOLATED, c.reason
