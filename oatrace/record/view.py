"""``oatrace view``: replay an MCAP recording through the rerun sink.

One code path to rerun (SPEC §2): the MCAP file is decoded into the same typed
messages the simulation emitted, and `RerunRecorder` turns them into the view,
so what the viewer shows is exactly what ``oatrace check`` certified.
"""

from __future__ import annotations

import signal
import tempfile
from collections.abc import Callable
from pathlib import Path

from oatrace.core import RecordingError
from oatrace.record._webserve import WebViewer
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
    host: str = "127.0.0.1",
    port: int | None = None,
    damaged: bool = True,
    say: Callable[[str], None] = print,
) -> str | None:
    """Replay ``mcap_path`` into rerun; return the .rrd path written, or None.

    By default writes ``<mcap stem>.rrd`` beside the MCAP file (or at ``rrd_out``, whose
    folder is created; `oatrace view` passes ``runs/<stem>.rrd``). ``spawn`` opens the
    native viewer (and writes no file unless ``rrd_out`` is given). ``web`` writes the .rrd
    (at ``rrd_out``, else in a temporary folder removed afterwards), serves it with the web
    viewer on ``host:port`` (loopback by default; see `WebViewer` for the port rules),
    tells ``say`` the URL, and blocks until Ctrl-C, after which it stops the servers and
    returns. ``damaged=False`` refuses a truncated or corrupt recording with a one-line
    `RecordingError` before anything is written or served; by default it is shown with
    warning events saying what is missing.
    """
    src = Path(mcap_path)
    meta, messages = _read(str(src), damaged=damaged)
    if web:
        with tempfile.TemporaryDirectory(prefix="oatrace-view-") as tmp:
            out = str(rrd_out) if rrd_out is not None else str(Path(tmp) / f"{src.stem}.rrd")
            _serve(out, src.name, lambda: _write(out, meta, messages), host=host, port=port,
                   say=say)
        return None if rrd_out is None else out
    if rrd_out is not None:
        out_path: str | None = str(rrd_out)
    elif spawn:
        out_path = None
    else:
        out_path = str(src.with_suffix(".rrd"))
    if out_path is not None:
        Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    replay(messages, meta, RerunRecorder(out_path, spawn=spawn))
    return out_path


def _write(out: str, meta: RunMeta, messages: list[Message]) -> None:
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    replay(messages, meta, RerunRecorder(out))


def _serve(rrd: str, name: str, write: Callable[[], None], *, host: str, port: int | None,
           say: Callable[[str], None]) -> None:
    """Serve ``rrd`` (made by ``write`` once the port is bound: a taken port fails before
    any work) in the web viewer until Ctrl-C (SIGINT or SIGTERM)."""
    viewer = WebViewer(rrd, host=host, port=port)
    # Ctrl-C and `kill` stop it, also when started in the background (SIGINT ignored there)
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, signal.default_int_handler)
        except ValueError:  # not the main thread: the caller's handlers stay
            break
    try:
        with viewer:
            write()
            say(f"serving {name} in the rerun web viewer at {viewer.url}")
            if viewer.loopback_only:
                say(f"listening on {host} only; {viewer.ssh_hint()}")
            else:
                say(f"listening on {host}:{viewer.port}: anyone who can reach this machine "
                    "can open it")
            say("Ctrl-C to stop")
            try:
                viewer.wait()
            except KeyboardInterrupt:
                say("stopped")
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


__all__ = ["view"]
