"""``oatrace view``: replay an MCAP recording through the rerun sink.

One code path to rerun (SPEC §2): the MCAP file is decoded into the same typed
messages the simulation emitted, and `RerunRecorder` turns them into the view,
so what the viewer shows is exactly what ``oatrace check`` certified.
"""

from __future__ import annotations

import time
from pathlib import Path
from urllib.parse import quote

from oatrace.core import RecordingError
from oatrace.record.reader import iter_messages
from oatrace.record.rerun_sink import RerunRecorder
from oatrace.trace import Event, Message, RunMeta, replay


def _read(mcap_path: str, *, damaged: bool = True) -> tuple[RunMeta, list[Message]]:
    """(meta, typed messages) of an MCAP recording, through `oatrace.record.reader`.

    Problems the reader worked around (truncation, corrupt chunks, ...) are appended
    as warning Events at t = 0, so the view says what it could not show; with
    ``damaged=False`` they raise `RecordingError` instead (the line `oatrace check` gives).
    """
    contents = iter_messages(mcap_path)
    if not damaged and contents.problems:
        more = len(contents.problems) - 1
        raise RecordingError(
            f"{Path(mcap_path).name}: {contents.problems[0]}"
            + (f" (+{more} more {'problem' if more == 1 else 'problems'})" if more else "")
        )
    info = contents.meta
    seed = info.get("seed", "0")
    meta = RunMeta(
        experiment=info.get("experiment", Path(mcap_path).stem),
        seed=int(seed) if seed.lstrip("-").isdigit() else 0,
        config_toml=contents.config_toml or "",
        config_hash=info.get("config_hash", ""),
        description=info.get("description", ""),
        # the family chooses the rerun view (oatrace.record.rerun_views)
        extra={"controller": info["controller"]} if "controller" in info else {},
    )
    messages = list(contents.messages)
    messages += [
        Event(t_ns=0, level="warning", kind=f"read_{p.kind}", text=p.text)
        for p in contents.problems
    ]
    return meta, messages


def view(
    mcap_path: str,
    *,
    rrd_out: str | None = None,
    spawn: bool = False,
    web: bool = False,
    damaged: bool = True,
) -> str | None:
    """Replay ``mcap_path`` into rerun; return the .rrd path written, or None.

    By default writes ``<mcap stem>.rrd`` beside the MCAP file (or at ``rrd_out``, whose
    folder is created; `oatrace view` passes ``runs/<stem>.rrd``). ``spawn`` opens the
    native viewer (and writes no file unless ``rrd_out`` is given). ``web`` serves the
    web viewer and blocks until Ctrl-C (likewise). ``damaged=False`` refuses a truncated
    or corrupt recording with a one-line `RecordingError` before anything is written;
    by default it is shown with warning events saying what is missing.
    """
    src = Path(mcap_path)
    if rrd_out is not None:
        out: str | None = str(rrd_out)
    elif spawn or web:
        out = None
    else:
        out = str(src.with_suffix(".rrd"))
    meta, messages = _read(str(src), damaged=damaged)
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
    sink = RerunRecorder(out, spawn=spawn, serve_web=web)
    if not web:
        replay(messages, meta, sink)
        return out
    with sink:  # the gRPC server lives as long as the recording: block before close
        sink.open(meta)
        for msg in messages:
            sink.write(msg)
        sink.flush()
        url = f"http://127.0.0.1:9090/?url={quote(sink.web_uri or '', safe=':/')}"
        print(f"serving {src.name} in the rerun web viewer at {url} ; Ctrl-C to stop")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return out


__all__ = ["view"]
