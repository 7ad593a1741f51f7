"""Hostile input over real sockets: the viewer's server fed raw HTTP (Host headers a
rebinding page sends, clients that hang up or stall), and ``prt bake --scheduler`` against a
small socket server that speaks anything but Dask, in its own process group. Counted with
the other classes in docs/hostile.md (tests/test_hostile.py's ``test_counts_in_docs``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_hostile import world  # noqa: F401  (the session's good inputs, a fixture)


# --------------------------------------------------------------------------- the server
# prt view --serve over real sockets: only requests addressed to the server by its own name are
# answered (a page that rebinds its DNS name to 127.0.0.1 sends its own name as Host), and a
# client that hangs up or stalls ends its connection without a word on stderr.

@pytest.fixture
def site_server(tmp_path):
    """A ViewerServer on a free port serving a folder with a small page and a 32 MB file."""
    from prt_cli.viewer import bind

    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_bytes(b"<p>the viewer</p>")
    (site / "big.bin").write_bytes(os.urandom(1 << 20) * 32)
    server = bind(site)
    server.start_thread()
    yield server
    server.shutdown()
    server.server_close()


def _raw_request(port, head: bytes, read_all=True):
    """Send ``head`` (request line and headers) over a fresh socket; the status and body."""
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(head + b"\r\n")
        data = b""
        while read_all and (chunk := s.recv(65536)):
            data += chunk
    status = int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/") else None
    return status, data.partition(b"\r\n\r\n")[2]


def _get_with_host(port, *host_lines, target=b"/"):
    head = b"GET " + target + b" HTTP/1.1\r\n" + b"".join(h + b"\r\n" for h in host_lines) + \
        b"Connection: close\r\n"
    return _raw_request(port, head)


#: Host headers of requests the server answers (PORT: its port).
GOOD_HOSTS = ["127.0.0.1:PORT", "localhost:PORT", "LocalHost:PORT"]
#: Host headers it refuses: other names (a rebinding page's own), other ports, other loopback
#: addresses it does not listen on, no Host, two, an empty one, a user-info trick.
BAD_HOSTS = [["evil.example:PORT"], ["evil.example"], ["127.0.0.1"], ["127.0.0.1:OTHER"],
             ["127.0.0.2:PORT"], ["[::1]:PORT"], ["0.0.0.0:PORT"], ["localhost.:PORT"],
             ["127.0.0.1:PORT@evil.example"], ["evil.example:PORT", "127.0.0.1:PORT"],
             ["127.0.0.1:PORT", "127.0.0.1:PORT"], [""], []]


def _host(h: str, port: int) -> bytes:
    return b"Host: " + h.replace("OTHER", str(port + 1)).replace("PORT", str(port)).encode()


@pytest.mark.parametrize("host", GOOD_HOSTS, ids=[f"server-host-answered-{h}" for h in GOOD_HOSTS])
def test_the_server_answers_its_own_names(site_server, host, capfd):
    status, body = _get_with_host(site_server.port, _host(host, site_server.port))
    assert (status, body) == (200, b"<p>the viewer</p>")
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("hosts", BAD_HOSTS,
                         ids=[f"server-host-refused-{'+'.join(h) if h != [''] else 'empty'}"
                              if h else "server-host-refused-none" for h in BAD_HOSTS])
def test_the_server_refuses_every_other_host(site_server, hosts, capfd):
    status, body = _get_with_host(site_server.port, *(_host(h, site_server.port) for h in hosts))
    assert status == 421 and b"the viewer" not in body
    status, _ = _raw_request(site_server.port,
                             b"HEAD /index.html HTTP/1.0\r\n" + b"".join(
                                 _host(h, site_server.port) + b"\r\n" for h in hosts))
    assert status == 421
    assert capfd.readouterr().err == ""


def test_an_absolute_target_must_name_the_server_too(site_server, capfd):
    """A request line with an absolute URL (a proxy's form) is answered only for our names."""
    port = site_server.port
    own = _host("127.0.0.1:PORT", port)
    assert _get_with_host(port, own, target=b"http://evil.example/")[0] == 421
    assert _get_with_host(port, own, target=b"http://localhost:%d/" % port)[0] == 200
    assert capfd.readouterr().err == ""


def _hang_up(port, request: bytes, wait_s: float, take: int):
    """Send ``request``, read ``take`` bytes, then reset the connection (SO_LINGER 0)."""
    import socket
    import struct

    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    if request:
        s.sendall(request)
    time.sleep(wait_s)
    if take:
        s.recv(take)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    s.close()


DISCONNECTS = {
    "mid-download": (b"GET /big.bin HTTP/1.1\r\nHost: 127.0.0.1:PORT\r\n\r\n", 0.3, 100),
    "after-the-response": (b"GET / HTTP/1.1\r\nHost: 127.0.0.1:PORT\r\n\r\n", 0.3, 4096),
    "mid-request-line": (b"GET /ind", 0.1, 0),
    "mid-headers": (b"GET / HTTP/1.1\r\nHost: 127.0", 0.1, 0),
    "before-a-word": (b"", 0.1, 0),
}


@pytest.mark.parametrize("name", list(DISCONNECTS),
                         ids=[f"server-client-hangs-up-{k}" for k in DISCONNECTS])
def test_a_client_that_hangs_up_ends_quietly(site_server, name, capfd):
    request, wait_s, take = DISCONNECTS[name]
    port = site_server.port
    _hang_up(port, request.replace(b"PORT", str(port).encode()), wait_s, take)
    time.sleep(0.3)                      # let the server's thread meet the reset
    assert _get_with_host(port, _host("127.0.0.1:PORT", port))[0] == 200
    err = capfd.readouterr().err
    assert err == "", err


def test_a_stalled_client_is_cut_off_after_the_idle_time(site_server, monkeypatch, capfd):
    import socket

    from prt_cli.viewer import serve

    assert 0 < serve._Handler.timeout <= 120        # a stalled client never holds a thread long
    monkeypatch.setattr(serve._Handler, "timeout", 0.5)
    with socket.create_connection(("127.0.0.1", site_server.port), timeout=10) as s:
        s.sendall(b"GET / HTTP/1.1\r\n")                # and never the rest
        t = time.monotonic()
        assert s.recv(100) == b""                        # closed by the server …
        took = time.monotonic() - t
    assert took < 5                                      # … long before the client's 10 s
    assert capfd.readouterr().err == ""


def test_prt_view_serve_refuses_other_hosts_and_stays_quiet_on_hang_ups(world, tmp_path):
    """The real command: a rebinding page's request refused, clients that hang up mid-way
    cost no line on stderr, Ctrl-C stops it with exit 0."""
    out = tmp_path / "site"
    cmd = [sys.executable, "-m", "prt_cli.cli", "view", str(world.mesh), "-t",
           str(world.transport), "-l", str(world.light), "-o", str(out), "--width", "16",
           "--height", "12", "--serve"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = None
        deadline = time.monotonic() + 60
        while port is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if " at http://127.0.0.1:" in line:
                port = int(line.split(" at ", 1)[1].split()[0].rstrip("/").rsplit(":", 1)[1])
        assert port, proc.stderr.read()
        assert _get_with_host(port, b"Host: attacker.example:%d" % port)[0] == 421
        for request, wait_s, take in DISCONNECTS.values():
            _hang_up(port, request.replace(b"/big.bin", b"/scene.prtv")
                     .replace(b"PORT", str(port).encode()), wait_s, take)
        status, body = _get_with_host(port, b"Host: localhost:%d" % port)
        assert status == 200 and b"<html" in body.lower()
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and err == "", err
    assert "stopped serving" in rest


# --------------------------------------------------------------------------- a fake scheduler
# prt bake --scheduler against a port that answers, but not as a Dask scheduler: each must be
# one line naming the address, exit 2, within the timeout, nothing written, no Client.__del__
# traceback and no process left behind.

#: The scheduler timeout these cases give prt, and what a failure may take beyond it (start-up
#: of the prt process on a loaded 2-core machine, the bounded calls' grace).
DASK_TIMEOUT_S = 1.5
DASK_MARGIN_S = 8.0


def _dask_message(msg) -> bytes:
    """``msg`` as Dask frames a one-frame message (u64 length, u64 frame count, u64 frame
    length, msgpack) — written out here, independently of prt's reader."""
    import struct

    import msgpack

    frame = msgpack.packb(msg, use_bin_type=True)
    return struct.pack("<QQQ", 16 + len(frame), 1, len(frame)) + frame


DASK_HELLO = {"compression": None, "python": [3, 11, 0], "pickle-protocol": 5}


class FakeScheduler:
    """A TCP port on 127.0.0.1 that answers every connection as ``mode`` says, on a thread."""

    def __init__(self, mode: str):
        import socket
        import threading

        self.mode = mode
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self.stop = threading.Event()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        import threading

        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.connections += 1
            threading.Thread(target=self._answer, args=(conn, self.connections),
                             daemon=True).start()

    def _answer(self, conn, nth):
        import struct

        m = self.mode
        try:
            if m == "ssh-banner":
                conn.sendall(b"SSH-2.0-OpenSSH_9.6p1 Debian\r\n")
            elif m == "http-reply":
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                conn.close()
                return
            elif m == "frame-of-2-64-bytes":
                conn.sendall(struct.pack("<Q", 2 ** 64 - 1) + b"\0" * 16)
            elif m == "drips-bytes":
                for b in _dask_message(DASK_HELLO):
                    conn.sendall(bytes([b]))
                    if self.stop.wait(0.4):
                        break
            elif m == "stops-mid-frame":
                conn.sendall(_dask_message(DASK_HELLO)[:20])
            elif m == "hangs-up-at-once":
                conn.close()
                return
            elif m == "not-msgpack":
                conn.sendall(struct.pack("<QQQ", 20, 1, 4) + b"\xc1\xc1\xc1\xc1")
            elif m == "a-million-frames":
                conn.sendall(struct.pack("<QQ", 64, 10 ** 6) + b"\0" * 56)
            elif m == "handshake-not-dask":
                conn.sendall(_dask_message({"hello": "world"}))
            elif m == "handshake-then-silence":
                conn.sendall(_dask_message(DASK_HELLO))
            elif m == "handshake-then-junk":
                conn.sendall(_dask_message(DASK_HELLO))
                conn.recv(4096)
                conn.sendall(b"\xff" * 64)
            elif m == "a-dask-worker":
                conn.sendall(_dask_message(DASK_HELLO))
                conn.recv(4096)
                conn.sendall(_dask_message({"type": "Worker", "id": "w",
                                            "scheduler": "tcp://10.0.0.5:8786"}))
            elif m == "scheduler-then-junk":
                # answers prt's check as a scheduler would, then breaks Dask's own connection
                conn.sendall(_dask_message(DASK_HELLO))
                conn.recv(4096)
                if nth == 1:
                    conn.sendall(_dask_message({"type": "Scheduler", "id": "s"}))
                else:
                    conn.sendall(struct.pack("<Q", 2 ** 63) + b"\0" * 16)
            self.stop.wait(60)
        except OSError:
            pass
        finally:
            conn.close()

    def close(self):
        self.stop.set()
        self.sock.close()


#: (mode, words the error line must hold)
FAKE_SCHEDULERS = [
    ("ssh-banner", "b'SSH-2.0-OpenSSH"), ("http-reply", "b'HTTP/1.1 400"),
    ("frame-of-2-64-bytes", "18,446,744,073,709,551,615 bytes"),
    ("drips-bytes", "stopped in the middle"), ("stops-mid-frame", "stopped in the middle"),
    ("hangs-up-at-once", "closed the connection"), ("not-msgpack", "not msgpack"),
    ("a-million-frames", "1,000,000 frames"), ("handshake-not-dask", "not a Dask handshake"),
    ("handshake-then-silence", "identity"), ("handshake-then-junk", "announces"),
    ("a-dask-worker", "its scheduler is at tcp://10.0.0.5:8786"),
    ("scheduler-then-junk", "broke off"),
]


def _processes_in_group(pgid: int) -> list:
    """PIDs of the processes still in process group ``pgid`` (Linux /proc)."""
    alive = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(entry))
    return alive


def _at_most_8_gb():
    """A regression that reads /dev/zero as a scheduler file fails, not the machine."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))


def _bake_on(world, tmp_path, scheduler, timeout=DASK_TIMEOUT_S):
    """``prt bake --scheduler`` in its own process group: (exit code, stderr, seconds)."""
    out = tmp_path / "o.prt.npz"
    out.write_bytes(b"the previous bake")
    t = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "prt_cli.cli", "bake", str(world.mesh), "-o", str(out),
         "--mode", "shadowed", "--samples", "16", "--scheduler", str(scheduler),
         "--scheduler-timeout", str(timeout)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=_at_most_8_gb)
    try:
        _, err = proc.communicate(timeout=timeout + DASK_MARGIN_S + 30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    took = time.monotonic() - t
    assert out.read_bytes() == b"the previous bake"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    assert _processes_in_group(proc.pid) == [], "a process was left behind"
    return proc.returncode, err, took


def _one_dask_line(code, err, took, needles, timeout=DASK_TIMEOUT_S):
    lines = err.splitlines()
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert code == 2 and len(lines) == 1 and lines[0].startswith("prt: "), err
    assert "internal error" not in lines[0] and "out of memory" not in lines[0], err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert took < timeout + DASK_MARGIN_S, took


@pytest.mark.parametrize("mode,needle", FAKE_SCHEDULERS,
                         ids=[f"dask-fake-scheduler-{m}" for m, _ in FAKE_SCHEDULERS])
def test_a_port_that_is_no_dask_scheduler_is_one_line_in_time(world, tmp_path, mode, needle):
    fake = FakeScheduler(mode)
    try:
        code, err, took = _bake_on(world, tmp_path, f"tcp://127.0.0.1:{fake.port}")
    finally:
        fake.close()
    _one_dask_line(code, err, took, [f"127.0.0.1:{fake.port}", needle])


#: --scheduler values that are no address a scheduler can have, refused before any connection.
BAD_ADDRESSES = [("tcp://" + "a" * 300 + ":8786", "not a host name"),
                 ("tcp://a..b:8786", "not a host name"), ("tcp://:8786", "no host"),
                 ("tcp://127.0.0.1:99999", "99999"), ("tcp://user@127.0.0.1:8786", "host"),
                 ("inproc://x", "not inproc"), ("ucx://127.0.0.1:8786", "not ucx")]


@pytest.mark.parametrize("address,needle", BAD_ADDRESSES,
                         ids=[f"dask-address-{a[:24]}" for a, _ in BAD_ADDRESSES])
def test_a_scheduler_address_that_cannot_be_is_one_line(prt, world, tmp_path, address, needle):
    out = tmp_path / "o.prt.npz"
    r = prt("bake", world.mesh, "-o", out, "--scheduler", address, "--scheduler-timeout", 1)
    lines = r.stderr.splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and "--scheduler" in lines[0], r.stderr
    assert needle in lines[0] and "internal error" not in lines[0], lines[0]
    assert not out.exists()


def test_a_scheduler_file_written_late_is_waited_for(world, tmp_path):
    """The start-up race: a scheduler writes its file a moment after prt starts (here with a
    fake's address, so that the error proves prt read the file it waited for)."""
    import threading

    fake = FakeScheduler("ssh-banner")
    sched = tmp_path / "sub" / "scheduler.json"
    sched.parent.mkdir()

    def write_late():
        time.sleep(0.5)
        sched.write_text('{"address": "tcp://127.0.0.1:')          # half-written …
        time.sleep(0.3)
        sched.write_text(json.dumps({"address": f"tcp://127.0.0.1:{fake.port}"}))

    threading.Thread(target=write_late, daemon=True).start()
    try:
        code, err, took = _bake_on(world, tmp_path, sched, timeout=6)
    finally:
        fake.close()
    _one_dask_line(code, err, took, [f"127.0.0.1:{fake.port} (from {sched})", "SSH-2.0"],
                   timeout=6)


def _scheduler_file(kind, folder: Path) -> Path:
    p = folder / "scheduler.json"
    if kind == "dev-zero":
        return Path("/dev/zero")
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "folder":
        p.mkdir()
    elif kind == "over-a-megabyte":
        p.write_text(json.dumps({"address": "tcp://127.0.0.1:1", "pad": "x" * (2 << 20)}))
    elif kind == "a-json-list":
        p.write_text('["tcp://127.0.0.1:8786"]')
    elif kind == "not-utf8":
        p.write_bytes(b'{"address": "\xff\xfe"}')
    return p


#: (kind of scheduler file, words the error line must hold)
BAD_SCHEDULER_FILES = [("dev-zero", "is a device"), ("fifo", "FIFO"), ("folder", "is a folder"),
                       ("over-a-megabyte", "over 1,048,576 bytes"),
                       ("a-json-list", "not a Dask scheduler file"),
                       ("not-utf8", "not a Dask scheduler file")]


@pytest.mark.parametrize("kind,needle", BAD_SCHEDULER_FILES,
                         ids=[f"dask-scheduler-file-{k}" for k, _ in BAD_SCHEDULER_FILES])
def test_a_scheduler_file_that_is_none_is_one_line_in_time(world, tmp_path, kind, needle):
    sub = tmp_path / "sub"
    sub.mkdir()
    p = _scheduler_file(kind, sub)
    code, err, took = _bake_on(world, tmp_path, p)
    _one_dask_line(code, err, took, [p.name, needle])


def test_tls_without_dask_tls_configuration_is_one_line(world, tmp_path, monkeypatch):
    for k in [k for k in os.environ if k.startswith("DASK_DISTRIBUTED__COMM__TLS")]:
        monkeypatch.delenv(k)
    fake = FakeScheduler("ssh-banner")
    try:
        code, err, took = _bake_on(world, tmp_path, f"tls://127.0.0.1:{fake.port}")
    finally:
        fake.close()
    _one_dask_line(code, err, took, [f"tls://127.0.0.1:{fake.port}", "TLS configuration"])


def test_a_scheduler_file_that_never_appears_is_one_line_in_time(world, tmp_path):
    sched = tmp_path / "sub" / "scheduler.json"
    sched.parent.mkdir()
    code, err, took = _bake_on(world, tmp_path, sched)
    _one_dask_line(code, err, took, [str(sched), "no scheduler file appeared"])
    assert took >= DASK_TIMEOUT_S - 0.1
