"""A local, read-only HTTP server for one viewer folder (``prt view --serve``).

Bound to the loopback interface only (127.0.0.1: nothing outside this machine can reach it),
answering GET and HEAD for the regular files of that one folder — no directory listings
(``/`` is ``index.html``), no hidden files, nothing outside the folder (a symlink that leads
out of it is refused), no method that changes anything. Browsers need a server: a page opened
as a ``file://`` may not fetch its own data file.

Loopback alone does not keep other web pages out: a page from anywhere can make the browser
resolve its own host name to 127.0.0.1 (DNS rebinding) and then read this server as its own
origin. Such a request still carries the page's host name in its ``Host:`` header, so the
server answers only requests addressed to it by its own names — ``127.0.0.1:PORT`` and
``localhost:PORT`` (:func:`allowed_hosts`) — and refuses every other ``Host:`` (or none, or
two) with 421 Misdirected Request. A client that hangs up (a closed tab, a reload mid-download)
ends its connection quietly; an idle connection is closed after :data:`IDLE_SECONDS`.
"""

from __future__ import annotations

import errno
import http.server
import os
import threading
from pathlib import Path
from urllib.parse import unquote, urlsplit

from ..errors import ParameterError

HOST = "127.0.0.1"

#: Seconds a connection may stay silent (between requests, or inside one) before the server
#: closes it: a browser reuses its connections within seconds, a stalled client holds a
#: thread no longer than this.
IDLE_SECONDS = 60.0


def allowed_hosts(port: int) -> frozenset:
    """The ``Host:`` header values the server answers (lower case): its address and
    ``localhost``, with the port (and without it on port 80, as browsers send them)."""
    names = (HOST, "localhost")
    hosts = {f"{n}:{port}" for n in names}
    if port == 80:
        hosts |= set(names)
    return frozenset(hosts)

#: Content types of the site's files (module scripts must be served as JavaScript).
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8", ".css": "text/css; charset=utf-8",
    ".js": "text/javascript; charset=utf-8", ".glsl": "text/plain; charset=utf-8",
    ".vert": "text/plain; charset=utf-8", ".frag": "text/plain; charset=utf-8",
    ".json": "application/json", ".png": "image/png", ".prtv": "application/octet-stream",
}


class _Handler(http.server.BaseHTTPRequestHandler):
    """GET/HEAD of the regular files directly inside ``server.root``."""

    server_version = "prt-view"
    protocol_version = "HTTP/1.1"
    timeout = IDLE_SECONDS

    def version_string(self) -> str:
        return self.server_version                  # not the Python version behind it

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        if self.server.log is not None:
            self.server.log(f"{self.address_string()} {format % args}")

    def _resolve(self) -> Path | None:
        """The file a request names, or None: a regular file inside the root (sub-folders
        too), no hidden or parent segments, nothing a symlink leads to outside the root."""
        path = unquote(urlsplit(self.path).path)
        parts = [p for p in path.split("/") if p]
        if not parts or path.endswith("/"):
            parts.append("index.html")
        if any(p.startswith(".") or "\\" in p or "\x00" in p for p in parts):
            return None
        root = self.server.root
        try:
            real = root.joinpath(*parts).resolve(strict=True)
        except (OSError, RuntimeError, ValueError):
            return None
        if not real.is_relative_to(root.resolve()) or not real.is_file():
            return None
        return real

    def _addressed_to_us(self) -> bool:
        """Whether the request names this server in exactly one ``Host:`` header (and in its
        target, when that is an absolute URL, which a proxy would obey over the header)."""
        given = self.headers.get_all("Host") or []
        target = urlsplit(self.path).netloc
        return (len(given) == 1 and given[0].strip().lower() in self.server.hosts
                and (not target or target.lower() in self.server.hosts))

    def _send(self, head_only: bool) -> None:
        if not self._addressed_to_us():
            # 421: this server does not answer for that name (a rebinding page, a proxy)
            self.send_error(421, "Misdirected Request",
                            "this server answers only requests to its own address")
            return
        p = self._resolve()
        if p is None:
            self.send_error(404, "Not found")
            return
        try:
            f = open(p, "rb")
        except OSError:
            self.send_error(404, "Not found")
            return
        with f:
            size = os.fstat(f.fileno()).st_size
            self.send_response(200)
            self.send_header("Content-Type", CONTENT_TYPES.get(p.suffix.lower(),
                                                               "application/octet-stream"))
            self.send_header("Content-Length", str(size))
            # Re-running `prt view` into the same folder must show the new scene on reload.
            self.send_header("Cache-Control", "no-cache")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.end_headers()
            if not head_only:
                try:
                    while chunk := f.read(1 << 20):
                        self.wfile.write(chunk)
                except OSError:            # the client hung up (or stalled) mid-download
                    self.close_connection = True

    def do_GET(self) -> None:
        self._send(False)

    def do_HEAD(self) -> None:
        self._send(True)


class ViewerServer(http.server.ThreadingHTTPServer):
    """The HTTP server of one folder; ``url`` is where the page is."""

    daemon_threads = True
    allow_reuse_address = False

    def __init__(self, root, port: int = 0, log=None):
        self.root = Path(root).resolve()
        self.log = log
        super().__init__((HOST, int(port)), _Handler)
        self.hosts = allowed_hosts(self.port)

    def handle_error(self, request, client_address) -> None:
        """A connection that failed: quiet when the client hung up or stalled (socketserver
        would print a traceback), one log line for anything else."""
        import sys

        exc = sys.exc_info()[1]
        if isinstance(exc, OSError):
            return
        if self.log is not None:
            self.log(f"{client_address[0]} request failed: {type(exc).__name__}: {exc}")

    @property
    def port(self) -> int:
        return int(self.server_address[1])

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def start_thread(self) -> threading.Thread:
        """Serve on a daemon thread (tests, benchmarks); stop with :meth:`shutdown`."""
        t = threading.Thread(target=self.serve_forever, name="prt-view-server", daemon=True)
        t.start()
        return t


def check_port(port) -> int:
    """A port number 0 … 65535 (0: any free port). ParameterError naming ``port``."""
    if port is None:
        return 0
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ParameterError("{port} must be a whole number from 1 to 65535 (or 0 for any free "
                             "port), got {got!r}", got=port)
    return port


def bind(root, port=None, log=None) -> ViewerServer:
    """A :class:`ViewerServer` for ``root`` bound to 127.0.0.1:``port`` (default: a free port).

    Binding happens here, before the caller writes anything, so a port in use is refused up
    front (ParameterError naming ``port``).
    """
    port = check_port(port)
    try:
        return ViewerServer(root, port, log)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise ParameterError("{port} {got}: the port is in use on {host} (another server "
                                 "is running there); pick another or leave {port} out for a "
                                 "free one", got=port, host=HOST) from None
        if exc.errno == errno.EACCES:
            raise ParameterError("{port} {got}: permission denied (ports below 1024 need "
                                 "root); pick a port from 1024 up", got=port) from None
        raise ParameterError("{port} {got}: cannot listen on {host} ({problem})", got=port,
                             host=HOST, problem=exc.strerror or str(exc)) from None
