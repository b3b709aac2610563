"""oatrace: run obstacle-avoidance controllers, record every run, re-certify it from the data.

Layers (each imports only from its left; see ARCHITECTURE.md)::

    core -> models | sets -> controllers -> trace -> sim -> record -> analysis -> cli
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

try:
    __version__ = version("oatrace")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

if TYPE_CHECKING:
    from oatrace.record.reader import Recording


def load(path: str) -> Recording:
    """Read a recording (MCAP) into a `Recording`: one DataFrame per topic, meta, config, sets."""
    from oatrace.record.reader import load as _load

    return _load(path)


__all__ = ["__version__", "load"]
