"""``oatrace offline franze2015 --moving``: a chain with moving centres, written and checked.

The CLI designs 6 moving sets here (a straight line braking onto the goal at 0.25 m/s),
writes them and ``oatrace check`` certifies them float and ``--exact``; bad speeds are one
line (a v0 the limits leave no room for fails in the design, not with a traceback).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import pytest
from typer.testing import CliRunner

from oatrace.cli import app
from oatrace.record import load

runner = CliRunner()


@cache
def _moving(tmp: str) -> Path:
    out = Path(tmp) / "moving.mcap"
    r = runner.invoke(app, ["offline", "franze2015", "--moving", "--v0", "0.25", "--sets", "6",
                            "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "T_0 and 6 SOS sets" in r.output
    return out


@pytest.fixture(scope="module")
def moving(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _moving(str(tmp_path_factory.mktemp("offline-moving")))


@pytest.mark.parametrize("flags", [[], ["--exact"]], ids=["float", "exact"])
def test_offline_moving_writes_a_chain_that_check_certifies(moving: Path, flags: list[str],
                                                            tmp_path: Path) -> None:
    js = tmp_path / "v.json"
    r = runner.invoke(app, ["check", *flags, str(moving), "--json", str(js)])
    assert r.exit_code == 0, r.output
    (doc,) = json.loads(js.read_text())["recordings"]
    verdicts = {c["name"]: c["verdict"] for c in doc["certificates"]}
    assert verdicts == {"sos_chain_complete": "holds", "sos_one_step": "holds",
                        "sos_chain_links": "holds", "sos_limits": "holds"}
    one = next(c for c in doc["certificates"] if c["name"] == "sos_one_step")
    assert one["values"]["exact"] == (1.0 if flags else 0.0) and one["values"]["sets"] == 6


def test_the_moving_artefact_records_its_trims(moving: Path) -> None:
    rec = load(moving)
    assert rec.meta["sos.centres"] == "moving" and rec.meta["sos.v0"] == "0.25"
    sets = sorted(rec.sets["sos_chain"], key=lambda m: m.index)
    v = [float(m.certificates[0].data["centre"][4]) for m in sets[1:]]
    assert v == pytest.approx([0.2, 0.25, 0.25, 0.25, 0.25, 0.25])
    assert all("tau_c" in m.certificates[0].data for m in sets[1:])


@pytest.mark.parametrize("v0, says", [("0", "--v0 must be a speed > 0"),
                                      ("nan", "--v0 must be a speed > 0"),
                                      ("0.45", "beyond")])
def test_bad_moving_speeds_are_one_line(v0: str, says: str, tmp_path: Path) -> None:
    r = runner.invoke(app, ["offline", "franze2015", "--moving", "--v0", v0, "--sets", "2",
                            "--out", str(tmp_path / "x.mcap")])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.output.strip().startswith("error:") and says in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1
