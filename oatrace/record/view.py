"""``oatrace view``: replay an MCAP recording through the rerun sink.

One code path to rerun (SPEC §2): the MCAP file is decoded into the same typed
messages the simulation emitted, and `RerunRecorder` turns them into the view,
so what the viewer shows is exactly what ``oatrace check`` certified.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

from oatrace.record.rerun_sink import RerunRecorder
from oatrace.trace import Message, RunMeta, replay


def _read(mcap_path: str) -> tuple[RunMeta, Iterator[Message]]:
    """(meta, typed messages) of an MCAP recording, through `oatrace.record.reader`."""
    from oatrace.record import reader

    rec = reader.read_recording(mcap_path)
    return rec.meta, iter(rec.messages)


def view(
    mcap_path: str,
    *,
    rrd_out: str | None = None,
    spawn: bool = False,
    web: bool = False,
) -> str | None:
    """Replay ``mcap_path`` into rerun; return the .rrd path written, or None.

    By default writes ``<mcap stem>.rrd`` beside the MCAP file (or at ``rrd_out``).
    ``spawn`` opens the native viewer (and writes no file unless ``rrd_out`` is
    given). ``web`` serves the web viewer and blocks until Ctrl-C (likewise).
    """
    src = Path(mcap_path)
    if rrd_out is not None:
        out: str | None = str(rrd_out)
    elif spawn or web:
        out = None
    else:
        out = str(src.with_suffix(".rrd"))
    meta, messages = _read(str(src))
    sink = RerunRecorder(out, spawn=spawn, serve_web=web)
    replay(messages, meta, sink)
    if web:
        print(f"serving the rerun web viewer for {src.name} (gRPC {sink.web_uri}); Ctrl-C to stop")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return out


__all__ = ["view"]
