"""``oatrace view --web`` (issue 15, item 5): what listens where, ports, URL, Ctrl-C, refusals.

Each test runs the real command in a subprocess and looks at the sockets with ``ss -ltnp``
(iproute2; `.ci/run` installs it): on a shared lab server nothing may listen beyond the
loopback unless ``--host`` says so.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")
if shutil.which("ss") is None:
    pytest.skip("`ss` (iproute2) is not installed: cannot see which addresses are bound",
                allow_module_level=True)

ROOT = Path(__file__).resolve().parents[2]
REC = ROOT / "recordings" / "vpc2020-omega2.mcap"
URL = re.compile(r"at (http://\S+)")


def _cli(*args: str, **kw) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", "from oatrace.cli import main; main()", "view", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, **kw)


def _children(pid: int) -> set[int]:
    """``pid`` and every process whose parent chain reaches it."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out = {pid}
    grew = True
    while grew:
        new = {p for p, pp in parent.items() if pp in out} - out
        out |= new
        grew = bool(new)
    return out


def _listening(pids: set[int]) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket the processes ``pids`` listen on (``ss -ltnp``)."""
    res = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True)
    out = []
    for line in res.stdout.splitlines():
        owners = {int(p) for p in re.findall(r"pid=(\d+)", line)}
        if owners & pids:
            local = line.split()[3]
            addr, port = local.rsplit(":", 1)
            out.append((addr.strip("[]"), int(port)))
    return out


class Served:
    """A running ``oatrace view --web``: its process, URL and the lines it printed."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.lines: list[str] = []
        end = time.monotonic() + 120
        assert proc.stdout is not None
        while time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                errs = proc.stderr.read() if proc.stderr else ""
                raise AssertionError(f"exited {proc.wait()}: {errs}")
            self.lines.append(line.rstrip("\n"))
            if line.startswith("Ctrl-C"):
                break
        m = URL.search(self.lines[0])
        assert m, self.lines
        self.url = m.group(1)
        self.port = int(re.match(r"http://[^/]+:(\d+)/", self.url).group(1))  # type: ignore[union-attr]
        self.pids = _children(proc.pid)

    def stop(self) -> tuple[int, str]:
        self.proc.send_signal(signal.SIGINT)
        out, _ = self.proc.communicate(timeout=30)
        return self.proc.returncode, out


@pytest.fixture(scope="module")
def served() -> Iterator[Served]:
    s = Served(_cli(str(REC), "--web", "--port", "0"))
    yield s
    if s.proc.poll() is None:
        s.proc.kill()
        s.proc.wait()


def test_listens_on_the_loopback_only(served):
    bound = _listening(served.pids)
    assert (("127.0.0.1", served.port)) in bound
    assert len(bound) == 2, bound  # the page + recording server, and rerun's viewer behind it
    assert all(addr == "127.0.0.1" for addr, _ in bound), bound
    assert "listening on 127.0.0.1 only" in served.lines[1]
    assert f"ssh -N -L {served.port}:127.0.0.1:{served.port}" in served.lines[1]


def test_the_url_serves_the_viewer_and_the_recording_from_one_port(served):
    assert served.url.startswith(f"http://127.0.0.1:{served.port}/?url=")
    assert "renderer=webgl" in served.url
    page = urllib.request.urlopen(f"http://127.0.0.1:{served.port}/", timeout=30).read()
    assert b"Rerun" in page and b"re_viewer" in page
    data = urllib.request.urlopen(f"http://127.0.0.1:{served.port}/{REC.stem}.rrd",
                                  timeout=30).read()
    assert data[:4] == b"RRF2" and len(data) > 10_000


def test_ctrl_c_stops_cleanly_and_frees_every_port(served):
    pids = set(served.pids)
    code, out = served.stop()
    assert code == 0 and out.rstrip().endswith("stopped")
    time.sleep(0.5)
    assert not _listening(pids)
    assert all(not Path(f"/proc/{p}").exists() or _zombie(p) for p in pids)


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_a_taken_default_port_gives_a_free_one():
    blocker = socket.socket()
    try:
        blocker.bind(("127.0.0.1", 9090))
        blocker.listen()
    except OSError:
        pass  # already taken by someone else: the same case
    try:
        s = Served(_cli(str(REC), "--web"))
        try:
            assert s.port != 9090
            assert ("127.0.0.1", s.port) in _listening(s.pids)
        finally:
            code, _ = s.stop()
        assert code == 0
    finally:
        blocker.close()


def test_a_taken_explicit_port_is_one_error_line():
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", 0))
    blocker.listen()
    port = blocker.getsockname()[1]
    try:
        p = _cli(str(REC), "--web", "--port", str(port))
        out, errs = p.communicate(timeout=120)
    finally:
        blocker.close()
    assert p.returncode == 2, (out, errs)
    assert errs.startswith(f"error: cannot listen on 127.0.0.1:{port}") and errs.count("\n") == 1


def test_host_opens_it_to_other_machines_but_rerun_stays_on_the_loopback():
    s = Served(_cli(str(REC), "--web", "--port", "0", "--host", "0.0.0.0"))
    try:
        bound = _listening(s.pids)
        assert ("0.0.0.0", s.port) in bound
        assert [a for a, p in bound if p != s.port] == ["127.0.0.1"]
        assert "anyone who can reach this machine" in s.lines[1]
    finally:
        code, _ = s.stop()
    assert code == 0


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_a_damaged_recording_is_refused_like_check(tmp_path, damage):
    bad = tmp_path / f"{damage}.mcap"
    data = REC.read_bytes()
    bad.write_bytes(data[: len(data) // 2] if damage == "truncated" else b"not an mcap")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    check = subprocess.run([sys.executable, "-c", "from oatrace.cli import main; main()",
                            "check", str(bad)], capture_output=True, text=True, env=env)
    p = _cli(str(bad), "--web", "--port", "0")
    out, errs = p.communicate(timeout=120)
    assert check.returncode == 2 and p.returncode == 2
    assert errs.splitlines()[-1] == check.stderr.splitlines()[-1]
    assert "serving" not in out


def test_host_and_port_need_web():
    p = _cli(str(REC), "--port", "9999")
    _, errs = p.communicate(timeout=60)
    assert p.returncode == 2 and "--host and --port go with --web" in errs
