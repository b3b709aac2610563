"""Provenance of a recording: everything that produced its data, as metadata strings.

A design of hundreds of SDPs can differ in its last bits from one CPU or BLAS build to
another; the recording must say which machine, libraries and commit made it, so that a
difference found by ``oatrace reproduce --redesign`` can be explained line by line.

Keys (all values are strings, MCAP metadata is a string map):

- ``<dist>_version`` for every installed distribution of `PRODUCING_PACKAGES` (read from
  the installed metadata: nothing is imported, so checking stays solver-free);
  ``ipopt_version`` from the IPOPT library CasADi ships;
- ``blas`` (internal API and version, e.g. ``openblas 0.3.31``), ``blas_coretype`` (the
  kernel family OpenBLAS chose, e.g. ``SkylakeX``), ``blas_threads`` — via threadpoolctl;
  ``OPENBLAS_CORETYPE`` / ``OPENBLAS_NUM_THREADS`` when set in the environment;
- ``cpu`` (model name), ``os`` (platform string), ``machine`` (architecture);
- ``git_commit`` and ``git_dirty`` (``true`` when tracked files under ``oatrace/``,
  ``experiments/`` or ``pyproject.toml`` differ from the commit, or such files are
  untracked) of the source tree the package was imported from, when it is a git work tree.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
from importlib.metadata import PackageNotFoundError, distribution, version
from pathlib import Path

import oatrace

PRODUCING_PACKAGES = (
    "numpy", "scipy", "pandas", "protobuf", "mcap", "zstandard", "cvxpy", "clarabel",
    "casadi", "nlopt", "threadpoolctl", "rerun-sdk",
)  # fmt: skip
"""Distributions whose versions are recorded when installed."""

_SOURCE_PATHS = ("oatrace", "experiments", "pyproject.toml")


def package_versions() -> dict[str, str]:
    """``{"<dist>_version": version}`` of every installed `PRODUCING_PACKAGES` entry."""
    out: dict[str, str] = {}
    for pkg in PRODUCING_PACKAGES:
        try:
            out[f"{pkg.replace('-', '_')}_version"] = version(pkg)
        except PackageNotFoundError:
            continue
    ipopt = _ipopt_version()
    if ipopt:
        out["ipopt_version"] = ipopt
    return out


def _ipopt_version() -> str | None:
    """The IPOPT version shipped inside the casadi wheel (``libipopt.so.3.14.19``)."""
    try:
        files = distribution("casadi").files or []
    except PackageNotFoundError:
        return None
    best: tuple[int, ...] | None = None
    for f in files:
        m = re.search(r"libipopt[.-](?:so\.)?(\d+)\.(\d+)\.(\d+)", f.name)
        if m:
            v = tuple(int(x) for x in m.groups())
            best = v if best is None or v > best else best
    return ".".join(map(str, best)) if best else None


def blas_info() -> dict[str, str]:
    """BLAS library, core type and thread count of the loaded numpy (threadpoolctl)."""
    out: dict[str, str] = {}
    for var in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        if os.environ.get(var):
            out[f"env_{var}"] = os.environ[var]
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        out["blas"] = "unknown (threadpoolctl not installed)"
        return out
    import numpy  # noqa: F401  (its BLAS must be loaded to be seen)

    pools = sorted((p for p in threadpool_info() if p.get("user_api") == "blas"),
                   key=lambda p: str(p.get("filepath", "")))
    if not pools:
        out["blas"] = "unknown (no BLAS pool loaded)"
        return out
    # numpy, scipy and the solvers may each load their own BLAS: list every one, in a
    # fixed order, so two recordings differ here only when the libraries do.
    def lib(p: dict) -> str:
        name = Path(str(p.get("filepath", "?"))).name
        return f"{p.get('internal_api', '?')} {p.get('version') or '?'} ({name})"

    out["blas"] = "; ".join(dict.fromkeys(lib(p) for p in pools))
    out["blas_coretype"] = "; ".join(dict.fromkeys(str(p.get("architecture") or "unknown")
                                                   for p in pools))
    out["blas_threads"] = "; ".join(dict.fromkeys(str(p.get("num_threads", "?"))
                                                  for p in pools))
    return out


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo`` on Linux, else ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def source_tree() -> Path | None:
    """The git work tree the package was imported from (an editable install), if any."""
    root = Path(oatrace.__file__).resolve().parents[1]
    return root if (root / ".git").exists() else None


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args], capture_output=True, text=True, timeout=10, check=False, cwd=root
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_state(root: Path | None = None) -> dict[str, str]:
    """``git_commit`` and ``git_dirty`` of the source tree (empty when not a git tree)."""
    root = root or source_tree()
    if root is None:
        return {}
    commit = _git(root, "rev-parse", "HEAD")
    if not commit:
        return {}
    status = _git(root, "status", "--porcelain", "--untracked-files=normal", "--",
                  *_SOURCE_PATHS)
    dirty = "unknown" if status is None else ("true" if status.strip() else "false")
    return {"git_commit": commit.strip(), "git_dirty": dirty}


def provenance() -> dict[str, str]:
    """Every provenance key of a recording (see the module docstring)."""
    out = {"oatrace_version": oatrace.__version__, "python": platform.python_version()}
    out.update(package_versions())
    out.update(blas_info())
    out["cpu"] = cpu_model()
    out["os"] = platform.platform()
    out["machine"] = platform.machine()
    out.update(git_state())
    return out


PROVENANCE_PREFIXES = (
    "oatrace_version", "python", "cpu", "os", "machine", "blas", "env_", "git_",
)  # fmt: skip
"""Metadata keys (or key prefixes) that describe provenance, not the experiment."""


def is_provenance_key(key: str) -> bool:
    return key.endswith("_version") or key.startswith(PROVENANCE_PREFIXES)
