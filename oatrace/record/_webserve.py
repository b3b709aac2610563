"""Serve one .rrd and the rerun web viewer from one port (``oatrace view --web``).

A lab server is shared, so nothing listens beyond the loopback unless asked: the rerun
CLI (``python -m rerun_cli --serve-web --bind 127.0.0.1``, the rerun-sdk wheel's own
binary; rerun's Python API binds every interface and has no bind option) hosts the
viewer's files on a free loopback port, and a small HTTP server on ``host:port`` (loopback
by default) answers ``/<name>.rrd`` from the file and passes every other request to the
viewer. One port then carries everything (``ssh -L 9090:127.0.0.1:9090`` is enough from
another machine), the page and the recording share an origin (no CORS), and the viewer
loads the recording over plain HTTP: a static file, no gRPC server buffering it in memory.
"""

from __future__ import annotations

import getpass
import http.client
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import IO, Any
from urllib.parse import quote, urlsplit

from oatrace.core import OatraceError

DEFAULT_PORT = 9090
"""Port of ``oatrace view --web`` when it is free (rerun's own web-viewer default)."""
LOOPBACK = ("127.0.0.1", "::1", "localhost")
_HOP = {"connection", "keep-alive", "proxy-authenticate", "proxy-authorization", "te",
        "trailer", "transfer-encoding", "upgrade"}
_CHUNK = 1 << 16


def rerun_cli() -> str:
    """The rerun CLI binary of the installed rerun-sdk wheel (``RERUN_CLI_PATH`` overrides).

    Run directly, not through ``python -m rerun_cli``: that wrapper would leave the binary
    running when it is stopped.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise OatraceError("the rerun CLI (rerun-sdk's rerun_cli) is not installed")
    here = Path(spec.origin).parent
    bundle = here / "Rerun.app" / "Contents" / "MacOS" / "Rerun"
    exe = bundle if bundle.exists() else here / ("rerun.exe" if os.name == "nt" else "rerun")
    if not exe.exists():
        raise OatraceError(f"the rerun CLI is missing from the rerun-sdk install ({exe})")
    return str(exe)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nothing listens on at ``host`` now (the OS's pick)."""
    with socket.socket(_family(host), socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, addr: tuple[str, int], rrd: Path) -> None:
        self.address_family = _family(addr[0])
        self.rrd = rrd
        self.upstream = 0  # the viewer's loopback port, set once it is chosen
        super().__init__(addr, _Handler)


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:
        """Quiet: the terminal shows the URL and errors only."""

    def do_GET(self) -> None:
        self._answer(body=True)

    def do_HEAD(self) -> None:
        self._answer(body=False)

    def _answer(self, *, body: bool) -> None:
        try:
            if urlsplit(self.path).path == "/" + self.server.rrd.name:
                self._send_file(body)
            else:
                self._proxy(body)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser went away

    def _send_file(self, body: bool) -> None:
        path = self.server.rrd
        size = path.stat().st_size
        self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(size))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        if body:
            with path.open("rb") as f:
                shutil.copyfileobj(f, self.wfile, _CHUNK)

    def _proxy(self, body: bool) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.server.upstream, timeout=60)
        try:
            headers = {k: v for k, v in self.headers.items() if k.lower() not in _HOP}
            conn.request(self.command, self.path, headers=headers)
            resp = conn.getresponse()
            data = resp.read()
        except OSError:
            self.send_error(502, "the rerun web viewer is not answering")
            return
        finally:
            conn.close()
        self.send_response(resp.status)
        for k, v in resp.getheaders():
            if k.lower() not in _HOP and k.lower() != "content-length":
                self.send_header(k, v)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        if body:
            self.wfile.write(data)


class WebViewer:
    """The rerun web viewer showing ``rrd``, served at ``host:port`` until `stop`.

    host: the address to listen on (loopback by default; ``0.0.0.0`` for every interface).
    port: the port; None: `DEFAULT_PORT`, or a free one when it is taken; 0: a free one.
    A port given explicitly and taken is an `OatraceError`. ``url`` is what a browser
    opens (WebGL renderer: headless and software-rendered browsers crash on WebGPU).
    Use as a context manager, or `start` / `stop`.
    """

    def __init__(self, rrd: str | os.PathLike[str], *, host: str = "127.0.0.1",
                 port: int | None = None) -> None:
        self.rrd = Path(rrd)
        self.host = host
        self._want = port
        self.port = 0
        self.upstream = 0
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._child: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None

    # -- addresses ----------------------------------------------------------------

    @property
    def public_host(self) -> str:
        """The host name to put in a URL: the machine's name when listening on all."""
        return socket.gethostname() if self.host in ("0.0.0.0", "::", "") else self.host

    @property
    def data_url(self) -> str:
        return f"http://{_url_host(self.public_host)}:{self.port}/{quote(self.rrd.name)}"

    @property
    def url(self) -> str:
        base = f"http://{_url_host(self.public_host)}:{self.port}/"
        return f"{base}?url={quote(self.data_url, safe='')}&renderer=webgl"

    @property
    def loopback_only(self) -> bool:
        return self.host in LOOPBACK

    def ssh_hint(self) -> str:
        """How to open the viewer from another machine."""
        try:
            user = getpass.getuser()
        except (KeyError, OSError):
            user = "you"
        return (f"from another machine: ssh -N -L {self.port}:127.0.0.1:{self.port} "
                f"{user}@{socket.gethostname()}, then open the URL there")

    # -- lifecycle ---------------------------------------------------------------

    def start(self) -> None:
        """Start the rerun viewer (loopback) and the server; raise `OatraceError` on failure."""
        server = self._bind()
        self.port = int(server.server_address[1])
        self.upstream = server.upstream = free_port()
        self._log = tempfile.TemporaryFile()
        try:
            # its own process group: stopped as a whole, whatever the terminal sends
            self._child = subprocess.Popen(
                [rerun_cli(), "--serve-web", "--bind", "127.0.0.1",
                 "--web-viewer-port", str(self.upstream), self.data_url],
                stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            self._wait_upstream(timeout=60.0)
        except BaseException:
            server.server_close()
            self._stop_child()
            raise
        self._server = server
        self._thread = threading.Thread(target=server.serve_forever, name="oatrace-web",
                                        daemon=True)
        self._thread.start()

    def _bind(self) -> _Server:
        ports = [self._want] if self._want is not None else [DEFAULT_PORT, 0]
        last: OSError | None = None
        for p in ports:
            try:
                return _Server((self.host, p), self.rrd)
            except OSError as e:
                last = e
        if self._want:
            raise OatraceError(f"cannot listen on {self.host}:{self._want}: "
                               f"{getattr(last, 'strerror', None) or last} "
                               "(pick another --port, or leave it out for a free one)")
        raise OatraceError(f"cannot listen on {self.host}: {last}")

    def _wait_upstream(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert self._child is not None
            if self._child.poll() is not None:
                raise OatraceError(f"the rerun web viewer exited ({self._child.returncode}): "
                                   f"{self._child_output() or 'no output'}")
            try:
                socket.create_connection(("127.0.0.1", self.upstream), timeout=1.0).close()
                break
            except OSError:
                time.sleep(0.1)
        else:
            raise OatraceError("the rerun web viewer did not start within "
                               f"{timeout:g} s: {self._child_output() or 'no output'}")

    def _child_output(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
        return lines[-1].strip() if lines else ""

    def alive(self) -> bool:
        """True while the viewer process runs."""
        return self._child is not None and self._child.poll() is None

    def wait(self) -> None:
        """Block until Ctrl-C (KeyboardInterrupt propagates) or the viewer process exits."""
        while self.alive():
            time.sleep(0.2)
        raise OatraceError(f"the rerun web viewer stopped: {self._child_output() or 'exited'}")

    def stop(self) -> None:
        """Stop serving and end the viewer process; idempotent."""
        server, self._server = self._server, None
        if server is not None:
            server.shutdown()
            server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._stop_child()

    def _stop_child(self) -> None:
        child, self._child = self._child, None
        if child is not None:
            for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, None)):
                try:
                    os.killpg(child.pid, sig)
                except (ProcessLookupError, PermissionError):
                    break
                try:
                    child.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> WebViewer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


__all__ = ["DEFAULT_PORT", "WebViewer", "free_port"]
