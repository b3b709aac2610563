"""Configs that cannot lie: every table and every key of every committed experiment is
checked, and a typo is one ConfigError line naming the file, the table and the key meant."""

from __future__ import annotations

import copy
import difflib
import json
import re
import subprocess
import sys
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from oatrace.core import ConfigError
from oatrace.sim import list_experiments, load_experiment, parse_experiment

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"
FILES = sorted(EXPERIMENTS.glob("*.toml"))


def _dump_value(v: Any) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_dump_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_dump_value(x) for x in v) + "]"
    if isinstance(v, bool | int | str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    raise TypeError(type(v))


def dump(raw: dict[str, Any]) -> str:
    """A TOML text of `raw` (every table inline; tomllib reads back the same dict)."""
    return "".join(f"{json.dumps(k)} = {_dump_value(v)}\n" for k, v in raw.items())


def walk(d: dict[str, Any], path: tuple[Any, ...] = ()):
    """(path, table) for `d` and every table below it, arrays of tables included."""
    yield path, d
    for k, v in d.items():
        if isinstance(v, dict):
            yield from walk(v, (*path, k))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                if isinstance(x, dict):
                    yield from walk(x, (*path, k, i))


def where(path: tuple[Any, ...]) -> str:
    """How the error names a table: ``[world]``, ``[world.obstacles[0]]``."""
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else p)
    return f"[{s}]"


def get(d: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        d = d[p]
    return d


def _valid_keys() -> frozenset[str]:
    """Every key some table accepts (a misspelling equal to one is skipped, conservatively
    whatever table it lands in)."""
    from oatrace.controllers.settheoretic.config import SetTheoreticConfig
    from oatrace.controllers.vpc.config import VpcConfig
    from oatrace.sim import _switching, _vpc
    from oatrace.sim import experiment as ex

    keys: set[str] = set()
    for f in FILES:
        for _, t in walk(tomllib.loads(f.read_text(encoding="utf-8"))):
            keys |= set(t)
    for cls in (ex.SimConfig, ex.ModelConfig, SetTheoreticConfig, VpcConfig,
                _vpc.VpcModelConfig, _vpc.VpcCheckConfig):
        keys |= {f.name for f in fields(cls)}
    keys |= {*ex.EXPERIMENT_KEYS, *ex.LTI_TABLES, *ex.LTI_WORLD_KEYS, *ex.OBSTACLE_KEYS,
             *_switching.TABLES, *_switching.FAMILIES_KEYS, *_switching.SWITCHING_KEYS,
             *_vpc.TABLES, *_vpc.WORLD_KEYS, *_vpc.DISC_KEYS, "experiment", "sim", "t",
             "scenario"}
    return frozenset(keys)


VALID = _valid_keys()
CASES = [
    pytest.param(f, path, id=f"{f.stem}:{where(path) if path else 'top'}")
    for f in FILES
    for path, _ in walk(tomllib.loads(f.read_text(encoding="utf-8")))
]


def misspell(key: str, op: str, i: int) -> str:
    n = len(key)
    i %= max(n, 1)
    if op == "drop":
        return key[:i] + key[i + 1:]
    if op == "duplicate":
        return key[:i] + key[i] + key[i:]
    j = min(i + 1, n - 1)  # swap letters i and i+1
    return key[:i] + key[j] + key[i + 1:j] + key[i] + key[j + 1:] if j > i else key


def suggestions(msg: str) -> list[str]:
    m = re.search(r"\(did you mean (.*)\?\)", msg)
    return re.findall(r"'([^']*)'|\[([^\]]*)\]", m.group(1)) if m else []


def test_helpers_roundtrip():
    for f in FILES:
        raw = tomllib.loads(f.read_text(encoding="utf-8"))
        assert tomllib.loads(dump(raw)) == raw
    assert where(("world", "obstacles", 2)) == "[world.obstacles[2]]"
    assert misspell("robot_radius", "drop", 9) == "robot_radus"
    assert misspell("abc", "swap", 0) == "bac" and misspell("abc", "duplicate", 2) == "abcc"


@pytest.mark.parametrize(("path_toml", "path"), CASES)
@settings(derandomize=True, max_examples=20, deadline=None, database=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(data=st.data())
def test_misspelt_key_is_refused_with_the_key_meant(path_toml, path, data):
    """Insert a misspelt copy (drop / duplicate / swap a letter) of a key of one table: the
    parse fails with one line naming the file and the table, suggesting the original key."""
    raw = tomllib.loads(path_toml.read_text(encoding="utf-8"))
    table = get(raw, path)
    key = data.draw(st.sampled_from(sorted(table)), label="key")
    op = data.draw(st.sampled_from(["drop", "duplicate", "swap"]), label="op")
    bad = misspell(key, op, data.draw(st.integers(0, 63), label="at"))
    assume(bad and bad != key and bad not in VALID and bad not in table)
    edited = copy.deepcopy(raw)
    get(edited, path)[bad] = copy.deepcopy(table[key])
    origin = f"experiments/{path_toml.name}"
    with pytest.raises(ConfigError) as e:
        parse_experiment(dump(edited), origin=origin)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{origin}: "), msg
    if path:
        assert f"{where(path)}: unknown key {bad!r}" in msg, msg
    else:
        assert f"unknown table [{bad}]" in msg, msg
    close = [a or b for a, b in suggestions(msg)]
    if close:
        assert key in close, msg
    else:  # nothing close enough: the known keys are listed instead
        assert difflib.SequenceMatcher(None, bad, key).ratio() < 0.6, msg
        assert "; known: " in msg and key in msg.split("; known: ")[1].split(", "), msg


@pytest.mark.parametrize("f", FILES, ids=lambda f: f.stem)
def test_unknown_top_level_table(f):
    text = f.read_text(encoding="utf-8").replace("[sim]", "[simm]")
    origin = f"experiments/{f.name}"
    with pytest.raises(ConfigError) as e:
        parse_experiment(text, origin=origin)
    assert str(e.value) == f"{origin}: unknown table [simm] (did you mean [sim]?)"
    with pytest.raises(ConfigError, match=r"unknown table \[zzz_extra\]; known: \["):
        parse_experiment(f.read_text(encoding="utf-8") + "\n[zzz_extra]\na = 1\n")


@pytest.mark.parametrize("name", ["lti-single", "franze2015-lti"])
def test_robot_radus_is_refused(name):
    """Before: a typo here designed and certified against robot_radius = 0."""
    text = (EXPERIMENTS / f"{name}.toml").read_text(encoding="utf-8")
    assert "robot_radius = 0.3" in text
    with pytest.raises(ConfigError) as e:
        parse_experiment(text.replace("robot_radius = 0.3", "robot_radus = 0.3"),
                         origin=f"experiments/{name}.toml")
    assert str(e.value) == (f"experiments/{name}.toml: [world]: unknown key 'robot_radus' "
                            "(did you mean 'robot_radius'?)")


def test_unknown_experiment_key_before_the_controller_default():
    text = (EXPERIMENTS / "vpc2020-omega1.toml").read_text(encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        parse_experiment(text.replace('controller = "vpc"', 'controler = "vpc"'), origin="x.toml")
    assert str(e.value) == ("x.toml: [experiment]: unknown key 'controler' "
                            "(did you mean 'controller'?)")


def test_nothing_close_lists_the_known_keys():
    text = (EXPERIMENTS / "vpc2020-omega1.toml").read_text(encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        parse_experiment(text.replace("radius = 1.0", "radius = 1.0\nqqq = 2"), origin="x.toml")
    assert str(e.value) == ("x.toml: [world.obstacles[0]]: unknown key 'qqq'; "
                            "known: center, name, radius")


@pytest.mark.parametrize("f", FILES, ids=lambda f: f.stem)
def test_every_committed_experiment_parses(f):
    cfg = parse_experiment(f.read_text(encoding="utf-8"), origin=str(f))
    assert cfg.name == f.stem


def test_parse_imports_no_solver():
    code = ("import sys; from oatrace.sim import load_experiment as l, list_experiments as ls; "
            "[l(n) for n in ls()]; "
            "print([m for m in ('cvxpy', 'casadi', 'clarabel') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"


def test_unknown_experiment_names_the_folder(tmp_path, monkeypatch):
    with pytest.raises(ConfigError) as e:
        load_experiment("foo", search=EXPERIMENTS)
    msg = str(e.value)
    assert msg.startswith(f"unknown experiment 'foo': no foo.toml in {EXPERIMENTS}; known: ")
    assert "lti-single" in msg and "\n" not in msg
    with pytest.raises(ConfigError, match=r"no foo.toml in .*nowhere \(no such folder\)"):
        load_experiment("foo", search=tmp_path / "nowhere")


def test_experiments_folder_from_the_environment(tmp_path, monkeypatch):
    (tmp_path / "mine.toml").write_text(
        (EXPERIMENTS / "lti-single.toml").read_text(encoding="utf-8").replace(
            'name = "lti-single"', 'name = "mine"'), encoding="utf-8")
    monkeypatch.chdir(tmp_path)  # no ./experiments here
    assert list_experiments() == []
    monkeypatch.setenv("OATRACE_EXPERIMENTS", str(tmp_path))
    assert list_experiments() == ["mine"]
    assert load_experiment("mine").name == "mine"
    with pytest.raises(ConfigError, match=f"no lti-single.toml in {re.escape(str(tmp_path))}"):
        load_experiment("lti-single")
    assert "lti-single" in list_experiments(EXPERIMENTS)  # search wins over the variable
