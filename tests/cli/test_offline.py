"""``oatrace offline franze2015`` and ``oatrace check [--exact]`` on its artefact.

The CLI designs a small chain here (3 sets), writes it, and checks it in both modes; a
truncated artefact is read as far as it is whole (exit 2, one line, no traceback); bad
arguments are one line. The committed artefact is checked against its expected verdicts.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import pytest
from typer.testing import CliRunner

from oatrace.cli import app

ROOT = Path(__file__).resolve().parents[2]
ARTEFACT = ROOT / "recordings" / "franze2015-sos-chain.mcap"
runner = CliRunner()


@cache
def _small(tmp: str) -> Path:
    out = Path(tmp) / "chain.mcap"
    r = runner.invoke(app, ["offline", "franze2015", "--sets", "3", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "T_0 and 3 SOS sets" in r.output
    return out


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _small(str(tmp_path_factory.mktemp("offline")))


@pytest.mark.parametrize("flags", [[], ["--exact"]], ids=["float", "exact"])
def test_offline_writes_an_artefact_that_check_certifies(small: Path, flags: list[str],
                                                         tmp_path: Path) -> None:
    js = tmp_path / "v.json"
    r = runner.invoke(app, ["check", *flags, str(small), "--json", str(js)])
    assert r.exit_code == 0, r.output
    (doc,) = json.loads(js.read_text())["recordings"]
    verdicts = {c["name"]: c["verdict"] for c in doc["certificates"]}
    assert verdicts == {"sos_chain_complete": "holds", "sos_one_step": "holds",
                        "sos_chain_links": "holds", "sos_limits": "holds"}
    one = next(c for c in doc["certificates"] if c["name"] == "sos_one_step")
    assert one["values"]["exact"] == (1.0 if flags else 0.0)
    assert ("exact re-check:" in r.output) == bool(flags)


def test_a_truncated_artefact_is_read_as_far_as_whole(small: Path, tmp_path: Path) -> None:
    from oatrace.cli._offline import design_chain, write_chain

    chain, model, opts = design_chain(3)
    full = tmp_path / "small-chunks.mcap"
    write_chain(full, chain, model, opts, chunk_size=2048)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.35)])  # T_0 and E_1 survive
    for flags in ([], ["--exact"]):
        r = runner.invoke(app, ["check", *flags, str(cut)])
        assert r.exit_code == 2, r.output
        assert "Traceback" not in r.output
        errors = [ln for ln in r.output.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1 and "truncated" in errors[0], r.output
        assert "sos_chain_complete" in r.output and "inconclusive" in r.output
        assert "sos_one_step" in r.output  # the sets that are whole are checked


@pytest.mark.parametrize("args, says", [
    (["offline", "nosuch"], "no offline design for 'nosuch'"),
    (["offline", "franze2015", "--sets", "0"], "--sets must be >= 1"),
])
def test_bad_offline_arguments_are_one_line(args: list[str], says: str) -> None:
    r = runner.invoke(app, args)
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.output.strip().startswith("error:") and says in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1


def test_exact_refuses_the_engine_in_one_line(small: Path) -> None:
    r = runner.invoke(app, ["check", "--exact", "--engine", "serial", str(small.parent)])
    assert r.exit_code == 2 and "not with --engine" in r.output, r.output


@pytest.mark.skipif(not ARTEFACT.exists(), reason="no committed artefact")
def test_the_committed_artefact_matches_its_expected_verdicts(tmp_path: Path) -> None:
    expected = json.loads((ROOT / "recordings" / "expected.json").read_text())[ARTEFACT.name]
    js = tmp_path / "v.json"
    r = runner.invoke(app, ["check", str(ARTEFACT), "--json", str(js)])
    (doc,) = json.loads(js.read_text())["recordings"]
    assert {c["name"]: c["verdict"] for c in doc["certificates"]} == expected, r.output


def test_view_writes_the_artefact_without_drawing_its_sets(small: Path, tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    out = tmp_path / "chain.rrd"
    r = runner.invoke(app, ["view", str(small), "--rrd-out", str(out)])
    assert r.exit_code == 0 and "Traceback" not in r.output, r.output
    assert out.exists()
