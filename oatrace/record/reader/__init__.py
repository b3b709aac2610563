"""Read an oatrace MCAP recording, robustly: one DataFrame per time-series topic.

Three houses, each readable alone:

- `oatrace.record.reader._framing` — MCAP framing and salvage: file bytes -> (channel,
  payload) calls and `ReadProblem`s. Never raises on damage it can work around (bad
  chunks are named and skipped, a cut file is read to its last whole chunk); raises
  `oatrace.core.RecordingError` only for an empty or non-MCAP file or an unknown schema
  major.
- `oatrace.record.reader._decode` — protobuf payloads of schema majors 1 and 2 -> columns
  (time series) and typed messages (model, world, sets, predictions).
- `oatrace.record.reader._fastpb` — the time-series topics decoded whole: numpy over the
  messages of one byte layout at once (the per-message protobuf decoder of `_decode` is
  its fallback and its reference, `load_per_message`).
- `oatrace.record.reader._recording` — the public `Recording` and the entry points
  `load`, `iter_messages`, `recording_from_messages`.

The layout read is the one `oatrace.record.mcap_sink.McapRecorder` writes (names shared
through `oatrace.record._layout`; the reader never imports the writer).
"""

from oatrace.record.reader._framing import ProblemKind, ReadProblem
from oatrace.record.reader._recording import (
    McapContents,
    MissingSeriesError,
    Recording,
    iter_messages,
    load,
    recording_from_messages,
)

__all__ = [
    "McapContents",
    "MissingSeriesError",
    "ProblemKind",
    "ReadProblem",
    "Recording",
    "iter_messages",
    "load",
    "recording_from_messages",
]
