"""The report of a multi-family SOS recording (the switching run's format, seed 000 Figs. 2-6
and the family-length table), on a recording built in memory from the short run of
``franze2015-short.toml``: its chain recorded twice, as "T1" (scenario 1) and as the
switching family "SW21" (its centres moved 0.2 m), some steps relabelled to SW21, the
changes O1 -> O2 (requested, deferred, then made) -> O1 and a scenario-2 box."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import Collection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from oatrace.analysis import _figstyle as fs
from oatrace.analysis.report import build_figures, write_report
from oatrace.analysis.report_sos import sos_markdown
from oatrace.analysis.report_sos_switching import (
    family_kinds,
    family_lengths,
    guide_length,
    scenario_requests,
    switching_zone,
    zone_intervals,
)
from oatrace.record import McapRecorder, load, recording_from_messages
from oatrace.sim import parse_experiment
from oatrace.sim.loop import prepare, run
from oatrace.trace import (
    CertificateData,
    ControllerStep,
    Event,
    MemoryRecorder,
    Obstacle,
    PolynomialSet,
    ScenarioChange,
    World,
)

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "experiments" / "franze2015-short.toml"
SW_STEPS = range(6, 12)  # the steps relabelled to the switching family
NS = 1_000_000_000
T_DEFER, T_O2, T_O1 = 2 * NS, 3 * NS, 7 * NS  # O2 requested (deferred), made, O1 back
SHIFT = np.array([0.2, 0.0])  # SW21's centres moved in x [m]


@pytest.fixture(scope="module")
def short() -> MemoryRecorder:
    prep = prepare(parse_experiment(SHORT.read_text(), origin=str(SHORT)))
    mem = MemoryRecorder()
    with mem:
        run(prep, mem)
    return mem


def _moved(s: PolynomialSet) -> PolynomialSet:
    certs = []
    for c in s.certificates:
        d = dict(c.data)
        if "centre" in d:
            d["centre"] = np.asarray(d["centre"], dtype=float).copy()
            d["centre"][:2] += SHIFT
        certs.append(CertificateData(c.kind, d, c.tolerance))
    return dataclasses.replace(s, family="SW21", scenario=2, certificates=tuple(certs))


def _scenario(t_ns: int) -> int:
    return 2 if T_O2 <= t_ns < T_O1 else 1


def multi_family(short: MemoryRecorder) -> tuple[list, dict[str, str]]:
    """The short run rewritten as a two-family switching recording: (messages, meta)."""
    assert short.meta is not None
    out: list = []
    i_step = -1
    for m in short.messages:
        if isinstance(m, World):
            box = m.obstacles[0]
            o2 = Obstacle(2, "Ob2_1", box.H, np.array([4.5, 3.6, -3.4, -2.6]))
            m = dataclasses.replace(m, scenarios=(1, 2), obstacles=(
                dataclasses.replace(box, scenario=1, name="Ob1_1"),
                dataclasses.replace(box, scenario=2, name="Ob2_2"), o2))
        elif isinstance(m, PolynomialSet):
            out.append(dataclasses.replace(m, family="T1", scenario=1))
            m = _moved(m)
        elif isinstance(m, ControllerStep):
            i_step += 1
            fam = "SW21" if i_step in SW_STEPS else "T1"
            m = dataclasses.replace(m, family=fam, target_family=fam,
                                    scenario=_scenario(m.t_ns))
            if m.t_ns == T_DEFER:
                out.append(Event(T_DEFER, "warning", "scenario_deferred",
                                 "O1 -> O2 requested at t=2 s deferred"))
            for t, new, old in ((T_O2, 2, 1), (T_O1, 1, 2)):
                if m.t_ns == t:
                    out += [ScenarioChange(t, new, old),
                            Event(t, "info", "scenario_change", f"O{old} -> O{new}")]
        out.append(m)
    meta = {k: v for k, v in short.meta.extra.items() if not k.startswith("sos.")
            or k in ("sos.centres", "sos.residual_tol", "sos.reference_tol")}
    n = short.meta.extra["sos.sets.sos_chain"]  # the short run's one family
    meta.update({"sos.families": "T1,SW21", "sos.sets.T1": n, "sos.sets.SW21": n,
                 "sos.kind.T1": "scenario", "sos.kind.SW21": "switch",
                 "sos.scenario.T1": "1", "sos.scenario.SW21": "2"})
    return out, meta


@pytest.fixture(scope="module")
def multi(short):
    msgs, meta = multi_family(short)
    return recording_from_messages(msgs, meta, None, ())


@pytest.fixture(scope="module")
def multi_mcap(short, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """The multi-family recording written as an MCAP file (path, metadata)."""
    msgs, meta = multi_family(short)
    path = tmp_path_factory.mktemp("multi") / "multi.mcap"
    assert short.meta is not None
    with McapRecorder(str(path)) as w:
        w.open(dataclasses.replace(short.meta, extra=meta))
        for m in msgs:
            w.write(m)
    return path, meta


def test_the_grey_zone_is_the_relabelled_samples(multi):
    steps = multi.steps()
    zone = switching_zone(steps["family"], family_kinds(multi))
    assert np.flatnonzero(zone).tolist() == list(SW_STEPS)
    t = steps["t"].to_numpy()
    assert zone_intervals(t, zone, 0.5) == [(t[SW_STEPS[0]], t[SW_STEPS[-1]] + 0.5)]


def test_zone_intervals_split_at_gaps():
    t = np.arange(8) * 0.5
    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool)
    assert zone_intervals(t, mask, 0.5) == [(0.0, 1.0), (2.0, 2.5), (3.0, 4.0)]
    assert zone_intervals(t, np.zeros(8, bool), 0.5) == []
    kinds = {"T1": "scenario", "SW21": "switch"}
    assert switching_zone(["T1", "SW21", "X", "SW21"], kinds).tolist() == [
        False, True, False, True]


def test_requests_are_dated_by_their_deferral(multi, short):
    assert scenario_requests(multi, 29.5) == [(2.0, 3.0, 2), (7.0, 7.0, 1)]
    # a deferral after the last change: a request still pending at the end
    msgs, meta = multi_family(short)
    msgs = [m for m in msgs if not (isinstance(m, ScenarioChange) and m.t_ns == T_O1)]
    msgs.append(Event(9 * NS, "warning", "scenario_deferred", "O2 -> O1 deferred"))
    rec = recording_from_messages(msgs, meta, None, ())
    assert scenario_requests(rec, 29.5) == [(2.0, 3.0, 2), (9.0, 29.5, None)]


def test_the_family_table_lists_both_families_with_their_counts(multi, short):
    n = int(short.meta.extra["sos.sets.sos_chain"])
    rows = {r.name: r for r in family_lengths(multi) if r.name}
    assert set(rows) == {"T1", "SW21"}
    assert (rows["T1"].n, rows["T1"].recorded, rows["T1"].paper, rows["T1"].paper_n) == (
        n, n + 1, "T^1", 167)
    assert (rows["SW21"].n, rows["SW21"].kind, rows["SW21"].paper_n) == (n, "switch", 36)
    # the guide length is the centres' polyline; SW21 is T1 moved: the same length
    sets = [m for m in short.messages if isinstance(m, PolynomialSet)]
    c = np.array([dict(s.certificates[0].data)["centre"][:2] for s in
                  sorted(sets, key=lambda s: s.index)])
    length = float(np.sum(np.hypot(*np.diff(c, axis=0).T)))
    assert length > 1.0
    assert rows["T1"].length_m == pytest.approx(length, rel=1e-12)
    assert rows["SW21"].length_m == pytest.approx(length, rel=1e-12)
    assert rows["T1"].sets_per_m == pytest.approx(n / length)
    md = "\n".join(sos_markdown(multi))
    line = next(x for x in md.splitlines() if x.startswith("| T1 |"))
    assert f"| {n} | {n + 1} |" in line and "| T^1 | 167 |" in line
    line = next(x for x in md.splitlines() if x.startswith("| SW21 |"))
    assert "switching family" in line and "| T^SW2_1 | 36 |" in line
    # the paper's families we have no counterpart of are listed with theirs
    assert "| T^Ob1_1 | 114 |" in md and "| T^2 | 150 |" in md


def test_guide_length_of_a_polyline():
    z = np.zeros((6, 6))
    sets = {0: (np.r_[0.0, 0.0, 0, 0, 0, 0], z), 2: (np.r_[3.0, 4.0, 0, 0, 0, 0], z),
            1: (np.r_[0.0, 4.0, 0, 0, 0, 0], z)}
    assert guide_length(sets) == pytest.approx(7.0)  # 0 -> 1 -> 2 in index order
    assert guide_length({0: sets[0]}) == 0.0


def test_the_report_draws_figs_2_to_6(multi_mcap, tmp_path):
    path, meta = multi_mcap
    md = write_report(str(path), str(tmp_path / "rep"))
    names = ("fig_sos_scenario.png", "fig_sos_path.png", "fig_sos_speed.png",
             "fig_sos_inputs.png", "fig_sos_membership.png")
    for f in names:
        assert (tmp_path / "rep" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({f})" in Path(md).read_text()
    figs = build_figures(load(str(path)), str(path))
    assert sorted(figs) == sorted(names)
    # Fig. 3: one legend entry per family, with its kind and number of sets
    n = int(meta["sos.sets.T1"])
    (ax,) = figs["fig_sos_path.png"].axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"T1: scenario sequence, {n + 1} sets T_0..T_{n} (every set drawn)" in labels
    assert f"SW21: switching family, {n + 1} sets T_0..T_{n} (every set drawn)" in labels
    assert {"obstacle in O1 and O2", "obstacle in O2"} <= set(labels)
    texts = [t.get_text() for t in ax.texts]
    assert "t=3 s: O1→O2, → SW21" in texts and "t=7 s: O2→O1" in texts
    assert f"t={SW_STEPS[-1] * 0.5 + 0.5:g} s: → T1" in texts
    # Fig. 6: the grey zone and the O2 band span exactly their intervals
    a1 = figs["fig_sos_membership.png"].axes[0]
    spans = {p.get_label(): p.get_path().get_extents(p.get_patch_transform()).intervalx
             for p in a1.patches if not p.get_label().startswith("_")}
    assert spans["grey zone: on a switching family"] == pytest.approx(
        [SW_STEPS[0] * 0.5, SW_STEPS[-1] * 0.5 + 0.5])
    assert spans["O2 in force"] == pytest.approx([3.0, 7.0])
    assert spans["a requested change waits (deferred)"] == pytest.approx([2.0, 3.0])
    # Fig. 2: in force steps at 3 s and 7 s; requested at the deferral (2 s)
    a = figs["fig_sos_scenario.png"].axes[0]
    lines = {ln.get_label(): ln for ln in a.lines}
    assert lines["sc(t) in force"].get_xdata().tolist()[:3] == [0.0, 3.0, 7.0]
    assert lines["sc(t) requested"].get_xdata().tolist()[:3] == [0.0, 2.0, 7.0]
    assert lines["sc(t) requested"].get_ydata().tolist()[:3] == [1, 2, 1]
    assert lines["request deferred (not admissible yet)"].get_xdata().tolist() == [2.0]


def test_report_md_carries_the_family_table(multi, multi_mcap, tmp_path):
    md = Path(write_report(str(multi_mcap[0]), str(tmp_path / "rep"))).read_text()
    assert "\n".join(sos_markdown(multi)) in md


UNIT = re.compile(r"\[[^\[\]]+\]$")


def test_the_figures_follow_the_report_style(multi, tmp_path):
    """As tests/analysis/test_figures.py for the committed recordings: a unit on every
    axis, every labelled artist in a legend outside the data, map labels apart."""
    figs = build_figures(multi, "multi")
    for name, fig in figs.items():
        fs.save(fig, tmp_path / name)
        r = fig.canvas.get_renderer()
        for ax in fig.axes:
            assert UNIT.search(ax.get_ylabel().strip()), (name, ax.get_ylabel())
            xs = [a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax)]
            assert any(UNIT.search(x.strip()) for x in xs), (name, xs)
            labelled = {a.get_label() for a in ax.get_children()
                        if isinstance(a, Line2D | Patch | Collection) and a is not ax.patch
                        and a not in ax.spines.values() and a.get_label()
                        and not a.get_label().startswith("_")}
            if not labelled:
                continue
            leg = ax.get_legend()
            assert leg is not None and labelled <= {t.get_text() for t in leg.get_texts()}
            assert not leg.get_window_extent(r).overlaps(ax.get_window_extent(r)), name
    (ax,) = figs["fig_sos_path.png"].axes
    assert ax.get_aspect() == 1.0
    r = figs["fig_sos_path.png"].canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in ax.texts if t.get_text().strip()]
    assert len(boxes) == 5  # two box names; 3 s: O1→O2 and → SW21; 6 s: → T1; 7 s: O2→O1
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_the_reference_reports_its_three_families(tmp_path):
    path = ROOT / "recordings" / "franze2015.mcap"
    rec = load(str(path))
    figs = build_figures(rec, str(path))
    assert sorted(figs) == ["fig_sos_inputs.png", "fig_sos_membership.png",
                            "fig_sos_path.png", "fig_sos_scenario.png", "fig_sos_speed.png"]
    rows = {r.name: r for r in family_lengths(rec) if r.name}
    assert {n: (r.paper, r.paper_n) for n, r in rows.items()} == {
        "T1": ("T^1", 167), "T2": ("T^2", 150), "SW21": ("T^SW2_1", 36)}
    for name, row in rows.items():
        assert row.n == int(rec.meta[f"sos.sets.{name}"]) and row.recorded == row.n + 1
        assert math.isfinite(row.sets_per_m) and row.sets_per_m > 0

