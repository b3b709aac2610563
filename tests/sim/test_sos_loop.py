"""The closed-loop SOS run (family ``sos``): the short config end to end (run -> record ->
check: every certificate holds), tampered copies that violate each certificate, the MCAP
file path through the CLI, and the config's one-line errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from oatrace.analysis.certificates import SUITES, Verdict
from oatrace.analysis.certificates.sos_loop import (
    sos_membership,
    sos_recast,
    sos_reference,
    sos_speed,
    sos_step_admissible,
    sos_uub,
    vform,
)
from oatrace.core import ConfigError
from oatrace.record import recording_from_messages
from oatrace.sim import parse_experiment
from oatrace.sim.loop import prepare, run
from oatrace.trace import ControllerStep, Input, MemoryRecorder, PolynomialSet, State

SHORT = Path(__file__).resolve().parents[2] / "experiments" / "franze2015-short.toml"


@pytest.fixture(scope="module")
def prep():
    return prepare(parse_experiment(SHORT.read_text(), origin=str(SHORT)))


def _record(prep, **kw) -> MemoryRecorder:
    mem = MemoryRecorder()
    with mem:
        run(prep, mem, **kw)
    return mem


@pytest.fixture(scope="module")
def short(prep) -> MemoryRecorder:
    return _record(prep)


def _rec(msgs, mem: MemoryRecorder):
    assert mem.meta is not None
    return recording_from_messages(list(msgs), dict(mem.meta.extra), None, ())


def _verdicts(rec) -> dict[str, object]:
    return {fn.__name__: fn(rec) for fn in SUITES["sos"]}


def test_the_short_run_certifies(short):
    rec = _rec(short.messages, short)
    verdicts = _verdicts(rec)
    bad = {n: (c.verdict, c.reason) for n, c in verdicts.items() if c.verdict is not Verdict.HOLDS}
    assert not bad
    # what was checked is not empty: online steps, cross-checks and the whole chain
    adm = verdicts["sos_step_admissible"]
    assert adm.values["plant_steps"] >= 10
    assert verdicts["sos_reference"].values["reference_steps"] >= 2
    assert verdicts["sos_chain_complete"].values["sets"] == len(
        [m for m in short.messages if isinstance(m, PolynomialSet)])
    assert verdicts["sos_uub"].values["ultimate_bound_m"] == pytest.approx(0.25)


def test_the_run_is_the_online_step_on_the_plant(short, prep):
    """The recorded states are the exact flow of (18) under the recorded torques, and the
    decisions are the controller's: k(t), the trim input added to (55)-(57)'s solution."""
    model = prep.cfg.spec.model
    states = [m for m in short.messages if isinstance(m, State)]
    inputs = [m for m in short.messages if isinstance(m, Input)]
    steps = [m for m in short.messages if isinstance(m, ControllerStep)]
    assert len(states) == len(inputs) + 1 == len(steps) + 1
    for a, u, b in zip(states, inputs, states[1:], strict=False):
        q = model.step(a.z[:6], u.u, np.zeros(2))
        assert np.allclose(b.z[:6], q, atol=1e-12)
    ks = [s.k for s in steps]
    n = len(prep.design.families["sos_chain"])
    assert ks[0] <= n - 1
    assert ks[-1] == 0 and min(ks) == 0
    first_terminal = ks.index(0)
    assert all(k == 0 for k in ks[first_terminal:])  # the rest law keeps it in T_0


def _replace_state(msgs, i: int, fn) -> list:
    out, n = [], -1
    for m in msgs:
        if isinstance(m, State):
            n += 1
            if n == i:
                m = dataclasses.replace(m, z=fn(m.z.copy()))
        out.append(m)
    return out


def _step_index(short, pred) -> int:
    steps = [m for m in short.messages if isinstance(m, ControllerStep)]
    return next(i for i, s in enumerate(steps) if pred(s))


def test_a_state_moved_out_of_its_set_violates_membership(short):
    i = _step_index(short, lambda s: s.k >= 5)

    def move(z):
        z[1] += 1.0  # 1 m across the path
        return z

    rec = _rec(_replace_state(short.messages, i, move), short)
    c = sos_membership(rec)
    assert c.verdict is Verdict.VIOLATED and c.margin < -0.5
    assert sos_step_admissible(rec).verdict is Verdict.VIOLATED


def test_a_missing_set_makes_membership_inconclusive(short):
    k = next(s.k for s in short.messages if isinstance(s, ControllerStep) and s.k >= 3)
    msgs = [m for m in short.messages if not (isinstance(m, PolynomialSet) and m.index == k)]
    rec = _rec(msgs, short)
    assert sos_membership(rec).verdict is Verdict.INCONCLUSIVE
    assert sos_step_admissible(rec).verdict is Verdict.INCONCLUSIVE
    assert _verdicts(rec)["sos_chain_complete"].verdict is Verdict.VIOLATED


def test_a_torque_of_046_violates_the_input_bounds(short):
    out, done = [], False
    for m in short.messages:
        if isinstance(m, Input) and not done and m.t_ns > 0:
            m = dataclasses.replace(m, u=np.array([0.46, m.u[1]]))
            done = True
        out.append(m)
    rec = _rec(out, short)
    v = _verdicts(rec)
    assert v["input_bounds"].verdict is Verdict.VIOLATED
    assert v["input_bounds"].margin == pytest.approx(-0.01, abs=1e-9)


def test_a_broken_circle_violates_the_recast_residuals(short):
    def bend(z):
        z[6:8] *= 1.0 + 1e-6
        return z

    rec = _rec(_replace_state(short.messages, 4, bend), short)
    c = sos_recast(rec)
    assert c.verdict is Verdict.VIOLATED
    assert "circle" in (c.where or "")
    assert c.values["worst_residual"] == pytest.approx(2e-6, rel=1e-3)


def test_a_lateral_velocity_violates_the_nonholonomic_residual(short):
    def slide(z):
        z[3] += 1e-3 * z[6]  # x' += nu sin(theta): lateral speed 1e-3 m/s
        z[4] -= 1e-3 * z[7]
        return z

    c = sos_recast(_rec(_replace_state(short.messages, 6, slide), short))
    assert c.verdict is Verdict.VIOLATED and "nonholonomic" in (c.where or "")


def test_a_fast_sample_violates_the_speed_bound(short):
    def fast(z):
        z[3], z[4] = 0.41 * z[7], 0.41 * z[6]
        return z

    c = sos_speed(_rec(_replace_state(short.messages, 5, fast), short))
    assert c.verdict is Verdict.VIOLATED
    assert c.values["max_speed"] == pytest.approx(0.41)


def test_leaving_t0_after_entry_violates_uub(short):
    n = len([m for m in short.messages if isinstance(m, State)])

    def away(z):
        z[0] += 0.5
        return z

    c = sos_uub(_rec(_replace_state(short.messages, n - 3, away), short))
    assert c.verdict is Verdict.VIOLATED and "left it" in c.reason


def test_a_different_reference_torque_violates_the_cross_check(short):
    out, done = [], False
    for m in short.messages:
        if isinstance(m, ControllerStep) and "tau_reference" in m.decision and not done:
            d = dict(m.decision)
            d["tau_reference"] = d["tau_reference"] + np.array([1e-4, 0.0])
            m = dataclasses.replace(m, decision=d)
            done = True
        out.append(m)
    assert done
    c = sos_reference(_rec(out, short))
    assert c.verdict is Verdict.VIOLATED and c.values["worst_gap"] == pytest.approx(1e-4, rel=1e-3)


def test_the_model_plant_gap_is_counted(short):
    """A successor moved out of T_{k-1} is counted in the reported gap, with its level."""
    steps = [m for m in short.messages if isinstance(m, ControllerStep)]
    i = _step_index(short, lambda s: s.k >= 5)
    rec0 = _rec(short.messages, short)
    base = sos_step_admissible(rec0).values["plant_left_predicted"]

    def nudge(z):
        z[0] -= 1.0 * z[7]  # 1 m back along the heading
        z[1] -= 1.0 * z[6]
        return z

    c = sos_step_admissible(_rec(_replace_state(short.messages, i + 1, nudge), short))
    assert c.values["plant_left_predicted"] == base + 1
    assert c.values["worst_plant_successor_level"] > 1.0
    assert steps[i].k >= 5


def test_a_fallback_violates_the_solver_status(prep):
    mem = _record(prep, fail_at_steps=frozenset({3}))
    v = _verdicts(_rec(mem.messages, mem))
    assert v["sos_solver_status"].verdict is Verdict.VIOLATED


def test_vform_of_recast_states():
    q = np.array([[1.0, 2.0, 0.7, 0.3 * math.cos(0.7), 0.3 * math.sin(0.7), 0.1,
                   math.sin(0.7), math.cos(0.7)]])
    assert np.allclose(vform(q), [[1.0, 2.0, math.sin(0.7), math.cos(0.7), 0.3, 0.1]])


@pytest.mark.parametrize(("old", "new", "msg"), [
    ("beta = 0.01 ", "beta = -0.01 ", "controller.beta must be >= 0"),
    ("alpha = 1.0 ", "alpha = 0.0 ", "controller.alpha must be > 0"),
    ("max_sets = 40", "max_sets = 40\nguide = []", "either waypoints"),
    ("v0 = 0.25", "v0 = 0.45", "families.v0"),
    ("max_sets = 40", "max_sets = 40\nmax_set = 3", "did you mean 'max_sets'"),
    ("waypoints = [[1.0, 1.0], [2.5, 1.0]", "waypoints = [[1.5, 1.0], [2.5, 1.0]",
     "must start at world.start"),
])
def test_config_errors_are_one_line(old, new, msg):
    src = SHORT.read_text()
    assert old in src
    with pytest.raises(ConfigError) as e:
        parse_experiment(src.replace(old, new, 1), origin="short")
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_the_franze2015_config_parses():
    cfg = parse_experiment((SHORT.parent / "franze2015.toml").read_text(), origin="franze2015")
    spec = cfg.spec
    assert spec.model.tau_max == 0.45 and spec.model.v_max == 0.4 and spec.model.dt == 0.5
    assert cfg.sim.duration_s == 120.0
    assert spec.world.start.tolist() == [20.0, 5.0] and spec.world.goal.tolist() == [5.0, 22.0]
    assert [o.name for o in spec.world.obstacles] == ["Ob1_1", "Ob1_2", "Ob2_1", "Ob2_2"]
    assert [g.name for g in spec.families.guides] == ["T1", "T2", "SW21"]
    assert spec.schedule == ((56.0, 2), (90.0, 1)) and spec.assumption2 == "defer"


def test_the_mcap_file_checks_and_reports(tmp_path, prep):
    from oatrace.analysis.check import check_recording
    from oatrace.analysis.report import write_report
    from oatrace.record import McapRecorder, load

    path = tmp_path / "short.mcap"
    with McapRecorder(str(path)) as rec:
        run(prep, rec)
    res = check_recording(load(str(path)))
    assert all(c.verdict is Verdict.HOLDS for c in res.certificates), [
        (c.name, c.reason) for c in res.certificates if c.verdict is not Verdict.HOLDS]
    md = write_report(str(path), str(tmp_path / "rep"))
    for f in ("fig_sos_path.png", "fig_sos_speed.png", "fig_sos_inputs.png",
              "fig_sos_membership.png"):
        assert (tmp_path / "rep" / f).stat().st_size > 10_000
    assert "sos_step_admissible" in Path(md).read_text()


def test_reproduce_reruns_the_recorded_chain(short, prep):
    """``oatrace reproduce``: the chain rebuilt from the recording gives the same run."""
    from oatrace.sim import prepare_from_recorded

    rec = _rec(short.messages, short)
    again = prepare_from_recorded(prep.cfg, rec.sets, rec.models)
    assert len(again.design.families["sos_chain"]) == len(prep.design.families["sos_chain"])
    mem = _record(again)
    a = [m.z for m in short.messages if isinstance(m, State)]
    b = [m.z for m in mem.messages if isinstance(m, State)]
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    sa = [m for m in short.messages if isinstance(m, PolynomialSet)]
    sb = [m for m in mem.messages if isinstance(m, PolynomialSet)]
    assert [s.index for s in sa] == [s.index for s in sb]
    assert all(np.array_equal(x.coefficients, y.coefficients) for x, y in zip(sa, sb, strict=True))


def test_reproduce_refuses_a_chain_with_a_gap(short, prep):
    from oatrace.core import OatraceError
    from oatrace.sim import prepare_from_recorded

    rec = _rec([m for m in short.messages
                if not (isinstance(m, PolynomialSet) and m.index == 3)], short)
    with pytest.raises(OatraceError, match="not the sets 0..n"):
        prepare_from_recorded(prep.cfg, rec.sets, rec.models)


def test_the_run_applies_the_program_about_the_trim_with_beta(prep, short):
    """The recorded cost is the config's (alpha 1, beta 0.01, R_u = I) and every online
    torque is SosOnline's optimum of (55)-(57) about the set's trim with that beta, recomputed
    from the recorded state; with beta = 0 the torques of the sets with tau_c != 0 differ (the
    weight acts on the applied torque, it is not a no-op, if small)."""
    from oatrace.controllers.sos.online import OnlineWeights, SosOnline, set_trim_input
    from oatrace.models import DynamicUnicycle, recast_to_vform
    from oatrace.trace import ModelInfo

    (info,) = [m for m in short.messages if isinstance(m, ModelInfo)]
    cost = info.params.cost
    assert (cost.alpha, cost.beta) == (1.0, 0.01) and np.array_equal(cost.R_u, np.eye(2))
    fam = prep.design.families["sos_chain"]
    model: DynamicUnicycle = prep.cfg.spec.model
    with_beta = SosOnline(fam, model, OnlineWeights(alpha=1.0, beta=0.01))
    no_beta = SosOnline(fam, model, OnlineWeights(alpha=1.0, beta=0.0))
    z = {m.t_ns: m.z for m in short.messages if isinstance(m, State)}
    u = {m.t_ns: m.u for m in short.messages if isinstance(m, Input)}
    steps = [m for m in short.messages if isinstance(m, ControllerStep)
             and m.mode.value == "online_qp"]
    assert len(steps) >= 10  # the short run: 20 online steps
    trim_diff = 0.0
    for cs in steps:
        xi = recast_to_vform(z[cs.t_ns])
        st = with_beta.step(xi)
        assert st.k == cs.k
        np.testing.assert_allclose(u[cs.t_ns], st.tau, rtol=0, atol=1e-12)
        if np.any(set_trim_input(fam[st.k]) != 0):
            trim_diff = max(trim_diff, float(np.max(np.abs(no_beta.step(xi).tau - st.tau))))
    # measured 9.7e-6 N m (set 23, tau_c = 0.05): beta = 0.01 is small against P_uu (~1e3),
    # yet far above the solver's agreement with the recording (1e-12)
    assert trim_diff > 1e-7


def test_the_config_default_t0_radii_are_the_design_s():
    from oatrace.controllers.sos.experiment import FamilySpec
    from oatrace.controllers.sos.guide import TERMINAL_RADII
    from oatrace.sim._sos import SosFamilies

    assert SosFamilies(guides=()).radii == TERMINAL_RADII
    assert FamilySpec(np.zeros((2, 2))).radii == TERMINAL_RADII
