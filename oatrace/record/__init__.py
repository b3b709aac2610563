"""Recording sinks and readers: the only layer that imports mcap (and, lazily, rerun).

- `McapRecorder`: typed messages -> one MCAP file (protobuf, zstd chunks, CRCs).
- `load` / `iter_messages`: MCAP file -> `Recording` (DataFrames) / typed messages,
  robust to truncated and corrupted files (`ReadProblem`).
- `recording_from_messages`: in-memory messages -> the same `Recording`.
"""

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

# Slot for the rerun sink: exposed lazily through a function (e.g. ``rerun_recorder(...)``
# importing ``oatrace.record.rerun_sink.RerunRecorder`` inside), never imported here, so
# that importing oatrace.record does not import rerun.

__all__ = [
    "McapContents",
    "McapRecorder",
    "ProblemKind",
    "ReadProblem",
    "Recording",
    "iter_messages",
    "load",
    "recording_from_messages",
]
