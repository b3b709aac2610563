"""``oatrace view --web`` (issue 15, item 5): what listens where, ports, URL, Ctrl-C, refusals.

Each test runs the real command in a subprocess and looks at the sockets with ``ss -ltnp``
(iproute2; `.ci/run` installs it): on a shared lab server nothing may listen beyond the
loopback unless ``--host`` says so.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.browser._served import Served, cli_view, gone, listening

pytest.importorskip("rerun", reason="rerun-sdk (the `viewer` extra) is not installed")
if shutil.which("ss") is None:
    pytest.skip("`ss` (iproute2) is not installed: cannot see which addresses are bound",
                allow_module_level=True)

ROOT = Path(__file__).resolve().parents[2]
REC = ROOT / "recordings" / "vpc2020-omega2.mcap"


@pytest.fixture(scope="module")
def served() -> Iterator[Served]:
    s = Served(str(REC), "--web", "--port", "0")
    yield s
    s.kill()


def test_listens_on_the_loopback_only(served):
    bound = listening(served.pids)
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
    assert not listening(pids)
    assert all(gone(p) for p in pids)


def test_a_taken_default_port_gives_a_free_one():
    blocker = socket.socket()
    try:
        blocker.bind(("127.0.0.1", 9090))
        blocker.listen()
    except OSError:
        pass  # already taken by someone else: the same case
    try:
        s = Served(str(REC), "--web")
        try:
            assert s.port != 9090
            assert ("127.0.0.1", s.port) in listening(s.pids)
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
        p = cli_view(str(REC), "--web", "--port", str(port))
        out, errs = p.communicate(timeout=120)
    finally:
        blocker.close()
    assert p.returncode == 2, (out, errs)
    assert errs.startswith(f"error: cannot listen on 127.0.0.1:{port}") and errs.count("\n") == 1


def test_host_opens_it_to_other_machines_but_rerun_stays_on_the_loopback():
    s = Served(str(REC), "--web", "--port", "0", "--host", "0.0.0.0")
    try:
        bound = listening(s.pids)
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
    p = cli_view(str(bad), "--web", "--port", "0")
    out, errs = p.communicate(timeout=120)
    assert check.returncode == 2 and p.returncode == 2
    assert errs.splitlines()[-1] == check.stderr.splitlines()[-1]
    assert "serving" not in out


def test_host_and_port_need_web():
    p = cli_view(str(REC), "--port", "9999")
    _, errs = p.communicate(timeout=60)
    assert p.returncode == 2 and "--host and --port go with --web" in errs
