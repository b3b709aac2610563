"""Committed reference recordings are evidence: made from committed code, with provenance.

- every recording names the commit that made it, and that commit is in this repository's
  history with a clean source tree (git_dirty = false): a dirty reference is refused;
- every recording carries the provenance lines that explain a difference on another
  machine (versions, BLAS and its core type, CPU, OS) and declares its sample grid;
- the README quotes numbers generated from these recordings (tools/readme_numbers.py).
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import pytest

from oatrace.record import load

ROOT = Path(__file__).resolve().parents[1]
RECORDINGS = sorted((ROOT / "recordings").glob("*.mcap"))
PROVENANCE = ("oatrace_version", "python", "numpy_version", "scipy_version", "blas",
              "blas_coretype", "cpu", "os", "git_commit", "git_dirty")


@pytest.mark.parametrize("path", RECORDINGS, ids=[p.name for p in RECORDINGS])
def test_a_reference_is_made_from_committed_code(path):
    meta = load(str(path)).meta
    missing = [k for k in PROVENANCE if k not in meta]
    assert not missing, f"{path.name} lacks provenance {missing}"
    assert meta["git_dirty"] == "false", f"{path.name} was made from a dirty tree"
    for k in ("grid.dt_ns", "grid.robots", "grid.per_step"):
        assert k in meta, f"{path.name} declares no sample grid ({k})"
    if meta.get("controller", "").startswith("settheoretic") or meta.get("controller") == "sos":
        assert "cvxpy_version" in meta and "clarabel_version" in meta
    if meta.get("controller") == "vpc":
        assert "casadi_version" in meta and "ipopt_version" in meta


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                    reason="not a git clone")
@pytest.mark.parametrize("path", RECORDINGS, ids=[p.name for p in RECORDINGS])
def test_the_reference_commit_is_in_the_history(path):
    commit = load(str(path)).meta["git_commit"]
    r = subprocess.run(["git", "merge-base", "--is-ancestor", commit, "HEAD"], cwd=ROOT,
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, f"{path.name}: commit {commit[:12]} is not an ancestor of HEAD"


def test_the_readme_quotes_the_committed_recordings():
    spec = importlib.util.spec_from_file_location("readme_numbers",
                                                  ROOT / "tools" / "readme_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert mod.render(text) == text, "README.md is stale: run python tools/readme_numbers.py"
