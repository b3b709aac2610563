"""oatrace: run obstacle-avoidance controllers, record every run, re-certify it from the data.

Layers (each imports only from its left; see ARCHITECTURE.md)::

    core -> models | sets -> controllers -> trace -> sim -> record -> analysis -> cli

The package root is the Python API of the recordings: ``oatrace.load(path)`` gives a
`Recording` (time series are methods returning DataFrames, static things attributes);
every error meant for the user is an `OatraceError` (one line). ``import oatrace`` stays
light: `Recording` and the errors are imported on first use.
"""

import importlib as _importlib
import os as _os
import typing as _typing
from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("oatrace")
except _PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

if _typing.TYPE_CHECKING:
    from oatrace.core import ConfigError, DesignError, OatraceError, RecordingError
    from oatrace.record.reader import Recording

__all__ = [
    "ConfigError",
    "DesignError",
    "OatraceError",
    "Recording",
    "RecordingError",
    "__version__",
    "load",
]

_LAZY = {
    "Recording": "oatrace.record.reader",
    "OatraceError": "oatrace.core",
    "ConfigError": "oatrace.core",
    "RecordingError": "oatrace.core",
    "DesignError": "oatrace.core",
}


def load(path: "str | _os.PathLike[str]") -> "Recording":
    """Read a recording (MCAP) into a `Recording`: one DataFrame per topic, meta, config, sets.

    Raises `RecordingError` (one line) when the file is empty, not MCAP or of an unknown
    schema major version; damage it can work around is listed in ``Recording.problems``.
    """
    from oatrace.record.reader import load as _load

    return _load(path)


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'oatrace' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    dunders = [n for n in globals() if n.startswith("__") and n.endswith("__")]
    return sorted({*__all__, *dunders})
