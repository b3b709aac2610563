"""SOS families designed serially and on Dask, cached, and re-certified (issue 11, items 4, 8, 9).

Two tiny straight families (3 and 2 sets) are designed serially and on a 2-worker Dask
LocalCluster in this run: the sets agree to float tolerance (one machine, one run; never a
comparison with committed numbers). The artefact of several families certifies with the
recording checker family by family, a tampered Gram matrix in ONE family is violated and
named; the cache is reused only when its hash matches, redesigned (one line) when not, and
a cut artefact is one error line. Item 9: one small family (10 sets) is recomputed on this
machine and certified (float and exact), and the design's back-off rejects a set whose
residual leaves no room.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from oatrace.analysis.certificates import exact_mode
from oatrace.analysis.check import check_recording
from oatrace.cli import app
from oatrace.controllers.sos import ChainOptions
from oatrace.core import DesignError, OatraceError
from oatrace.record import load
from oatrace.sweep import dask_available
from oatrace.sweep import sos_families as sf

runner = CliRunner()
GUIDE = ((20.0, 5.0), (18.0, 19.0), (5.0, 22.0))


def _specs() -> list[sf.FamilySpec]:
    return [sf.straight_spec("a", GUIDE, n_sets=3),
            sf.straight_spec("b", ((0.0, 0.0), (2.0, 0.0)), n_sets=2)]


@cache
def _serial() -> tuple[sf.Family, ...]:
    return tuple(sf.design_families(_specs(), engine="serial"))


def _verdicts(path: Path, exact: bool = False) -> dict[str, str]:
    if exact:
        with exact_mode():
            res = check_recording(load(path))
    else:
        res = check_recording(load(path))
    return {c.name: c.verdict.value for c in res.certificates}


ALL_HOLD = {"sos_chain_complete": "holds", "sos_one_step": "holds", "sos_chain_links": "holds",
            "sos_limits": "holds"}


@pytest.mark.skipif(not dask_available(), reason="needs dask.distributed")
def test_serial_and_two_dask_workers_design_the_same_sets() -> None:
    seen: list[tuple[str, int, int]] = []
    dask = sf.design_families(_specs(), engine="dask", workers=2,
                              progress=lambda n, d, t: seen.append((n, d, t)))
    serial = _serial()
    assert [f.name for f in dask] == ["a", "b"] and [f.n_sets for f in dask] == [3, 2]
    for fs, fd in zip(serial, dask, strict=True):
        for s, d in zip(fs.sets, fd.sets, strict=True):
            assert s.k == d.k
            np.testing.assert_allclose(d.Q, s.Q, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(d.centre, s.centre, rtol=0, atol=0)
            if s.k:
                np.testing.assert_allclose(d.P, s.P, rtol=1e-7, atol=1e-9)
                np.testing.assert_allclose(d.certificates[0].gram, s.certificates[0].gram,
                                           rtol=1e-6, atol=1e-9)
    # every set reported once per family, counts rising to the family's size
    for name, n in (("a", 3), ("b", 2)):
        assert [d for f, d, _ in seen if f == name] == list(range(1, n + 1))
        assert {t for f, _, t in seen if f == name} == {n}


def test_straight_specs_span_the_guide() -> None:
    L = sf.guide_length(GUIDE)
    assert L == pytest.approx(np.hypot(2, 14) + np.hypot(13, 3))
    n = sf.straight_sets(L, 0.25, 0.05)
    v = sf.ramp_speeds(n, 0.25, 0.05, rest_at_start=True)
    assert 0.5 * v.sum() >= L > 0.5 * sf.ramp_speeds(n - 1, 0.25, 0.05, True).sum()
    sp = sf.straight_spec("a", GUIDE)
    assert len(sp.trims) == n + 1 and 215 <= n <= 230
    end = sp.trims[-1].centre  # the start: L behind the goal along the last heading, at rest
    assert end[4] == 0.0 and np.hypot(end[0] - 5.0, end[1] - 22.0) == pytest.approx(
        0.5 * v.sum())
    with pytest.raises(DesignError, match="unique"):
        sf.design_families([sp, sp], engine="serial")


def test_the_hash_changes_with_every_input() -> None:
    base = sf.families_hash(_specs())
    assert sf.families_hash(_specs()) == base
    a, b = _specs()
    assert sf.families_hash([dataclasses.replace(a, radii=(0.1, 0.2, 0.1, 0.1, 0.1, 0.1)), b]) \
        != base
    assert sf.families_hash([dataclasses.replace(a, options=ChainOptions(w_extent=0.1)), b]) \
        != base
    assert sf.families_hash([sf.straight_spec("a", GUIDE, n_sets=3, dv=0.04), b]) != base
    assert sf.families_hash([b, a]) != base
    assert sf.families_hash([a, b], dataclasses.replace(sf.DynamicUnicycle(), m=2.0)) != base
    assert all(v != "absent" for v in sf._sources().values())


def test_the_hash_follows_the_design_source(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    src = tmp_path / "fake_design_mod.py"
    src.write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(sf, "HASHED_MODULES", (*sf.HASHED_MODULES, "fake_design_mod"))
    before = sf.families_hash(_specs())
    src.write_text("X = 2\n")
    assert sf.families_hash(_specs()) != before


def test_several_families_in_one_artefact_certify_and_load_back(tmp_path: Path) -> None:
    fams = _serial()
    out = tmp_path / "fam.mcap"
    sf.write_families(out, fams, "h0")
    assert _verdicts(out) == ALL_HOLD
    assert _verdicts(out, exact=True) == ALL_HOLD
    rec = load(out)
    assert rec.meta["sos.families"] == "a,b" and rec.meta["sos.sets.a"] == "3"
    digest, back = sf.load_families(out)
    assert digest == "h0" and [f.name for f in back] == ["a", "b"]
    for f, g in zip(fams, back, strict=True):
        for s, t in zip(f.sets, g.sets, strict=True):
            np.testing.assert_array_equal(s.Q, t.Q)
            if s.k:
                np.testing.assert_array_equal(s.P, t.P)
                np.testing.assert_array_equal(s.tau_c, t.tau_c)  # type: ignore[attr-defined]
    one = check_recording(rec).certificates[1]
    assert one.values["sets"] == 5 and set(one.evidence["family"]) == {"a", "b"}


def test_a_tampered_gram_in_one_family_is_violated_and_named(tmp_path: Path) -> None:
    a, b = _serial()
    S = b.sets[2]
    g = S.certificates[0]
    G = g.gram.copy()
    G[0, 0] += 1e-3  # the identity's constant coefficient no longer matches
    bad = dataclasses.replace(S, certificates=(dataclasses.replace(g, gram=G),))
    out = tmp_path / "bad.mcap"
    sf.write_families(out, [a, dataclasses.replace(b, sets=(*b.sets[:2], bad))], "h")
    res = {c.name: c for c in check_recording(load(out)).certificates}
    assert res["sos_one_step"].verdict.value == "violated"
    assert res["sos_one_step"].where == "b: set 2"
    assert "1 of 2 families violated" in res["sos_one_step"].reason
    assert res["sos_chain_links"].verdict.value == "holds"


def test_a_missing_family_count_is_inconclusive_not_holds(tmp_path: Path) -> None:
    from oatrace.analysis.certificates import sos_chain_complete

    out = tmp_path / "f.mcap"
    sf.write_families(out, _serial(), "h")
    rec = load(out)
    meta = {k: v for k, v in rec.meta.items() if k != "sos.sets.b"}
    c = sos_chain_complete(dataclasses.replace(rec, meta=meta))
    assert c.verdict.value == "inconclusive" and c.where == "b"


def test_the_cache_is_reused_only_when_its_hash_matches(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    specs = _specs()
    out = tmp_path / "cache.mcap"
    sf.write_families(out, _serial(), sf.families_hash(specs))
    said: list[str] = []

    def refuse(*a: object, **k: object) -> None:
        raise AssertionError("designed although the cache matches")

    monkeypatch.setattr(sf, "design_families", refuse)
    fams, reused = sf.ensure_families(out, specs, say=said.append, engine="serial")
    assert reused and len(said) == 1 and "reusing" in said[0]
    assert [f.n_sets for f in fams] == [3, 2]
    monkeypatch.undo()
    other = [specs[0], sf.straight_spec("b", ((0.0, 0.0), (2.0, 0.0)), n_sets=1)]
    said.clear()
    fams, reused = sf.ensure_families(out, other, say=said.append, engine="serial")
    assert not reused and [f.n_sets for f in fams] == [3, 1]
    assert len(said) == 1 and "other inputs" in said[0] and "designing" in said[0]
    assert sf.load_families(out)[0] == sf.families_hash(other)


def test_a_cut_or_foreign_artefact_is_one_error_line(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    sf.write_families(full, _serial(), "h")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    for p in (cut, junk):
        with pytest.raises(OatraceError) as e:
            sf.load_families(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)
    r = runner.invoke(app, ["offline", "franze2015", "--families", "--sets", "1",
                            "--workers", "1", "--out", str(cut)])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    errors = [ln for ln in r.output.strip().splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "corrupted or truncated" in errors[0], r.output
    assert "--redesign designs it again" in errors[0]
    r = runner.invoke(app, ["offline", "franze2015", "--families", "--sets", "1",
                            "--workers", "1", "--redesign", "--out", str(cut)])
    assert r.exit_code == 0 and "wrote" in r.output, r.output
    assert [f.n_sets for f in sf.load_families(cut)[1]] == [1, 1, 1]  # T1, T2, SW21


def test_the_cli_designs_all_families_then_reuses_them(tmp_path: Path) -> None:
    out = tmp_path / "cli.mcap"
    args = ["offline", "franze2015", "--families", "--sets", "2", "--workers", "1",
            "--out", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output and "3 families" in r.output, r.output
    assert load(out).meta["sos.families"] == "T1,T2,SW21"  # the experiment's guides
    assert _verdicts(out) == ALL_HOLD
    r = runner.invoke(app, args)
    assert r.exit_code == 0 and "reusing" in r.output and "reused" in r.output, r.output
    r = runner.invoke(app, ["offline", "franze2015", "--families", "--moving"])
    assert r.exit_code == 2 and "exclude each other" in r.output


def test_ci_recomputes_one_small_family_and_certifies_it(tmp_path: Path) -> None:
    """Item 9: designed here, on this machine, with the back-off; certified by the
    recording checker; nothing compared with a committed family."""
    spec = sf.straight_spec("ci", GUIDE, n_sets=10)
    (fam,) = sf.design_families([spec], engine="serial")
    assert fam.n_sets == 10
    assert all(s.margin >= 0.5 * spec.options.margin_cap for s in fam.sets[1:])
    out = tmp_path / "ci.mcap"
    sf.write_families(out, [fam], sf.families_hash([spec]))
    assert _verdicts(out) == ALL_HOLD
    assert _verdicts(out, exact=True) == ALL_HOLD


def test_the_back_off_rejects_a_set_without_room() -> None:
    S = _serial()[0].sets[1]
    sf.accept(S, "a")  # the designed set has room
    g = S.certificates[0]
    for bad in (dataclasses.replace(g, residual=2e-9),  # within the checker's 1e-8, not 1e-9
                dataclasses.replace(g, min_eig=5e-8)):
        with pytest.raises(DesignError, match="family a, set 1: .*another machine"):
            sf.accept(dataclasses.replace(S, certificates=(bad,)), "a")


@pytest.mark.parametrize("engine", ["serial", pytest.param("dask", marks=pytest.mark.skipif(
    not dask_available(), reason="needs dask.distributed"))])
def test_a_refused_set_stops_the_design_in_one_line(engine: str) -> None:
    # E_1 must hold a rest state 3 m aside: wider than T_0 can reach in one step
    wide = ChainOptions(w_extent=0.0, keep=((0, 3.0, 0, 0, 0, 0, 0, 0),))
    specs = [sf.straight_spec("wide", ((0.0, 0.0), (2.0, 0.0)), n_sets=3, options=wide),
             sf.straight_spec("ok", ((0.0, 0.0), (2.0, 0.0)), n_sets=2)]
    with pytest.raises(DesignError) as e:
        sf.design_families(specs, engine=engine, workers=2)
    assert str(e.value).startswith("family wide, set 1: SOS problem infeasible")
    assert "\n" not in str(e.value)


def test_trims_may_come_from_a_callable_resolved_before_any_task() -> None:
    """How a guide's trims plug in (``functools.partial(guide_trims, waypoints=...)``)."""
    made = sf.straight_spec("a", GUIDE, n_sets=3)
    calls: list[object] = []

    def source(model: sf.DynamicUnicycle) -> list[sf.Trim]:
        calls.append(model)
        return list(made.trims)

    lazy = sf.FamilySpec("a", source)
    assert sf.families_hash([lazy]) == sf.families_hash([made]) and len(calls) == 1
    (fam,) = sf.design_families([lazy], engine="serial")
    np.testing.assert_array_equal(fam.sets[-1].Q, _serial()[0].sets[-1].Q)
    with pytest.raises(DesignError, match="rest state"):
        sf.design_families([sf.FamilySpec("b", lambda m: list(made.trims)[1:])], engine="serial")


def test_the_run_reuses_its_families_artefact(tmp_path: Path) -> None:
    """Item 4: ``oatrace run NAME --families PATH`` designs the families and writes PATH,
    then a second run reuses PATH (its hash matches) and records the same data."""
    from oatrace.record.reader import load as load_rec

    short = str(Path(__file__).resolve().parents[2] / "experiments" / "franze2015-short.toml")
    art = tmp_path / "fams.mcap"
    outs = [tmp_path / "a.mcap", tmp_path / "b.mcap"]
    r = runner.invoke(app, ["run", short, "--families", str(art), "--out", str(outs[0]),
                            "--no-rrd"])
    assert r.exit_code == 0, r.output
    assert art.exists() and "reusing" not in r.output
    r = runner.invoke(app, ["run", short, "--families", str(art), "--out", str(outs[1]),
                            "--no-rrd"])
    assert r.exit_code == 0 and "reusing" in r.output, r.output
    a, b = (load_rec(str(p)) for p in outs)
    assert a.states().equals(b.states()) and a.inputs().equals(b.inputs())
    r = runner.invoke(app, ["run", "lti-single", "--families", str(art), "--out",
                            str(tmp_path / "c.mcap")])
    assert r.exit_code == 2 and "--families is for SOS runs" in r.output
