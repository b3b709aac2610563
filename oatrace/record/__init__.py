"""Recording sinks and readers: the only layer that imports mcap (and, lazily, rerun).

- `McapRecorder`: typed messages -> one MCAP file (protobuf, zstd chunks, CRCs).
- `load` / `iter_messages`: MCAP file -> `Recording` (DataFrames) / typed messages,
  robust to truncated and corrupted files (`ReadProblem`).
- `recording_from_messages`: in-memory messages -> the same `Recording`.
- `provenance`: the metadata lines saying what produced a recording's data.
"""

from oatrace.record._provenance import is_provenance_key, provenance
from oatrace.record.mcap_sink import McapRecorder
from oatrace.record.reader import (
    McapContents,
    ProblemKind,
    ReadProblem,
    Recording,
    iter_messages,
    load,
    recording_from_messages,
)


def __getattr__(name: str) -> object:
    """``RerunRecorder`` is imported on first use only: importing oatrace.record (and so
    ``oatrace check``) never imports rerun. Raises ImportError without rerun-sdk."""
    if name == "RerunRecorder":
        from oatrace.record.rerun_sink import RerunRecorder

        return RerunRecorder
    raise AttributeError(f"module 'oatrace.record' has no attribute {name!r}")


__all__ = [
    "McapContents",
    "McapRecorder",
    "ProblemKind",
    "ReadProblem",
    "Recording",
    "RerunRecorder",
    "is_provenance_key",
    "iter_messages",
    "load",
    "provenance",
    "recording_from_messages",
]
