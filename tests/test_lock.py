"""requirements/lock.txt: exact pins covering every direct dependency, within pyproject's ranges."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement  # packaging: a dependency of pytest
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([A-Za-z0-9.+!_-]+)$")


def _pins() -> dict[str, str]:
    pins: dict[str, str] = {}
    for n, raw in enumerate(LOCK.read_text(encoding="utf-8").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = PIN.match(line)
        assert m, f"lock.txt:{n}: not `name==version`: {raw!r}"
        name = canonicalize_name(m.group(1))
        assert name not in pins, f"lock.txt:{n}: {name} pinned twice"
        Version(m.group(2))  # a valid version
        pins[name] = m.group(2)
    return pins


def _direct_requirements() -> list[Requirement]:
    """Core + every extra + dev, without the self-references (``oatrace[...]``)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in project.get("optional-dependencies", {}).values():
        reqs += [Requirement(r) for r in extra]
    return [r for r in reqs if canonicalize_name(r.name) != canonicalize_name(project["name"])]


def test_header_says_what_it_is_for():
    text = "\n".join(ln for ln in LOCK.read_text(encoding="utf-8").splitlines()
                     if ln.startswith("#"))
    assert "pip install -e '.[all]' -c requirements/lock.txt" in text
    assert re.search(r"\b20\d\d-\d\d-\d\d\b", text), "generation date"
    assert re.search(r"Python 3\.\d+", text), "Python version"


def test_every_line_is_an_exact_pin_and_oatrace_is_not_pinned():
    pins = _pins()
    assert len(pins) > 20
    assert "oatrace" not in pins


def test_every_direct_dependency_is_pinned_within_its_specifier():
    pins = _pins()
    for req in _direct_requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"{req} (pyproject.toml) is not pinned in requirements/lock.txt"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"lock pins {name}=={pins[name]}, outside pyproject's {req}"
        )
