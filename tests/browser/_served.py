"""A running ``oatrace view --web`` in a subprocess, and what it listens on (``ss -ltnp``)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_URL = re.compile(r"at (http://\S+)")


def cli_view(*args: str) -> subprocess.Popen[str]:
    """``oatrace view ARGS`` of this checkout, its stdout and stderr piped (text)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", "from oatrace.cli import main; main()", "view", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)


def children(pid: int) -> set[int]:
    """``pid`` and every process whose parent chain reaches it (from /proc)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out = {pid}
    while True:
        new = {p for p, pp in parent.items() if pp in out} - out
        if not new:
            return out
        out |= new


def listening(pids: set[int]) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket the processes ``pids`` listen on (``ss -ltnp``)."""
    res = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True)
    out = []
    for line in res.stdout.splitlines():
        if {int(p) for p in re.findall(r"pid=(\d+)", line)} & pids:
            addr, port = line.split()[3].rsplit(":", 1)
            out.append((addr.strip("[]"), int(port)))
    return out


def gone(pid: int) -> bool:
    """True when ``pid`` no longer runs (exited, or a zombie waiting for its parent)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


class Served:
    """``oatrace view ARGS --web`` once it printed its URL: its process, URL, port, lines."""

    def __init__(self, *args: str, timeout: float = 180.0) -> None:
        self.proc = cli_view(*args)
        self.lines: list[str] = []
        assert self.proc.stdout is not None
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.proc.stdout.readline()
            if not line:
                errs = self.proc.stderr.read() if self.proc.stderr else ""
                raise AssertionError(f"oatrace view exited {self.proc.wait()}: {errs}")
            self.lines.append(line.rstrip("\n"))
            if line.startswith("Ctrl-C"):
                break
        m = _URL.search(self.lines[0])
        assert m, self.lines
        self.url = m.group(1)
        port = re.match(r"http://[^/]+:(\d+)/", self.url)
        assert port, self.url
        self.port = int(port.group(1))
        self.pids = children(self.proc.pid)

    def stop(self) -> tuple[int, str]:
        """Ctrl-C; (exit code, the rest of its stdout)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        out, _ = self.proc.communicate(timeout=30)
        return self.proc.returncode, out

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
