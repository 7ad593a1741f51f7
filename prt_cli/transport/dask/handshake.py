"""What answers at a scheduler address, checked before Dask is handed the address.

Dask's client trusts whatever answers: its reader takes the first 8 bytes of a connection as
the length of a message and allocates it, so a port speaking anything else (an HTTP server,
an SSH banner, a stray service) becomes a petabyte allocation ("out of memory"), a ValueError
from numpy, or a wait without end on a peer that drips bytes or stops in the middle of a
message — and the half-made client prints a ``Client.__del__`` traceback at exit.
:func:`verify_scheduler` opens one connection of its own and reads what answers with prt's
bounds: a whole Dask handshake and then the answer to an ``identity`` request, each message
at most :data:`MAX_MESSAGE_BYTES`, all within the timeout, read incrementally (nothing is
allocated for a length the peer merely announces). Only a peer that passes is given to Dask.

Dask's wire format over TCP (and inside TLS), as distributed writes it (``comm/tcp.py``): a
message is a little-endian u64 byte count of what follows in one piece, then that piece: a u64
frame count n, n u64 frame lengths, and the frames (frames beyond the piece follow it, their
lengths already given). A small message is one frame of msgpack. On connecting, both sides
send a handshake — a map of ``compression``, ``python``, ``pickle-protocol`` — before anything
else; then the client may send ``{"op": "identity", …}``, which a scheduler answers with a map
whose ``type`` is ``"Scheduler"`` (a worker's says ``"Worker"`` and names its scheduler).
"""

from __future__ import annotations

import socket
import struct
import sys
import time

from ...errors import ClusterError

#: The largest message prt reads from a peer before it is trusted: a handshake is ~60 bytes, a
#: scheduler's identity without its worker list ~300 (measured with distributed 2026.11).
MAX_MESSAGE_BYTES = 1 << 16
#: The most frames prt accepts in such a message (each is one u64 length ahead of it).
MAX_FRAMES = 16
#: Bytes of a peer's unexpected answer shown in the error (as text, escaped).
SHOWN_BYTES = 24


class _Refused(Exception):
    """What the peer did wrong, in words (made into a ClusterError naming the address)."""


def verify_scheduler(address: str, timeout: float, where: str | None = None) -> None:
    """Connect to ``address`` (``tcp://HOST:PORT`` or ``tls://HOST:PORT``) and check, within
    ``timeout`` seconds in all, that a Dask scheduler answers: its handshake, then its
    ``identity``. :class:`~prt_cli.errors.ClusterError` naming ``where`` (default: the
    address) otherwise — one line for each way it fails."""
    scheme, _, loc = address.partition("://")
    host, port = _host_port(loc)
    where = where or address
    deadline = time.monotonic() + timeout
    try:
        sock = _connect(host, port, deadline)
    except _Refused as exc:
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s "
                           f"({exc})") from None
    try:
        if scheme == "tls":
            sock = _tls(sock, host, deadline, where, timeout)
        peer = _Peer(sock, deadline)
        try:
            hello = peer.message()
        except TimeoutError:
            if peer.received:
                raise _Refused(f"sent only {peer.received} byte(s) in {timeout:g} s and "
                               "stopped in the middle of its first message") from None
            raise ClusterError(f"the Dask scheduler at {where} accepted the connection but "
                               f"did not answer within {timeout:g} s") from None
        protocol = hello.get("pickle-protocol") if isinstance(hello, dict) else None
        if not isinstance(protocol, int) or isinstance(protocol, bool):
            raise _Refused(f"sent a first message that is not a Dask handshake "
                           f"({_shown(hello)})")
        sock.sendall(_message({"compression": None, "python": tuple(sys.version_info)[:3],
                               "pickle-protocol": min(protocol, 5)}))
        try:
            # without its list of workers (a scheduler's identity lists them all)
            who = peer.ask({"op": "identity", "n_workers": 0, "reply": True})
            if isinstance(who, dict) and "type" not in who and "status" in who:
                who = peer.ask({"op": "identity", "reply": True})   # a worker: no argument
        except TimeoutError:
            raise _Refused(f"did not answer Dask's identity request within {timeout:g} s "
                           f"(it stopped after the handshake)") from None
        kind = who.get("type") if isinstance(who, dict) else None
        if kind in ("Worker", "Nanny"):
            boss = who.get("scheduler")
            raise ClusterError(f"{where} is a Dask {kind.lower()}, not a scheduler"
                               + (f": its scheduler is at {_text(boss)}"
                                  if isinstance(boss, str) else ""))
        if not isinstance(who, dict):
            raise _Refused(f"answered Dask's identity request with something else "
                           f"({_shown(who)})")
    except _Refused as exc:
        raise ClusterError(f"{where} does not answer as a Dask scheduler: it {exc}") from None
    except OSError as exc:
        raise ClusterError(f"{where} does not answer as a Dask scheduler: the connection "
                           f"failed ({_reason(exc)})") from None
    finally:
        sock.close()


def _host_port(loc: str) -> tuple[str, int]:
    host, _, port = loc.rpartition(":")
    return host.strip("[]"), int(port)


#: The first pause between connection attempts, doubled after each (at most 1 s): a
#: scheduler that is still starting refuses connections for a moment, as Dask's own connect
#: allows for.
RETRY_SECONDS = 0.01


def _connect(host: str, port: int, deadline: float):
    """A TCP connection to ``host:port``, tried again until the deadline (a refused
    connection, a name not resolved yet); _Refused with the last reason."""
    pause, last = RETRY_SECONDS, "the connection timed out"
    while True:
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            infos, last = [], f"cannot resolve {host!r}: {_reason(exc)}"
        for family, kind, proto, _, addr in infos:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock = socket.socket(family, kind, proto)
            try:
                sock.settimeout(left)
                sock.connect(addr)
                return sock
            except OSError as exc:
                sock.close()
                last = "the connection timed out" if isinstance(exc, TimeoutError) \
                    else _reason(exc)
        left = deadline - time.monotonic()
        if left <= 0:
            raise _Refused(last)
        time.sleep(min(pause, left))
        pause = min(2 * pause, 1.0)


def _tls(sock, host: str, deadline: float, where: str, timeout: float):
    """``sock`` wrapped in TLS with Dask's own client configuration (its ca-file, cert and key:
    docs/cluster.md), the TLS handshake within the deadline."""
    import ssl

    from distributed.security import Security

    context = Security().get_connection_args("client").get("ssl_context")
    if context is None:
        sock.close()
        raise ClusterError(f"{where}: a tls:// scheduler needs Dask's TLS configuration "
                           "(distributed.comm.tls.ca-file, .client.cert and .key; "
                           "docs/cluster.md)")
    try:
        sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        return context.wrap_socket(sock, server_hostname=host)
    except TimeoutError:
        sock.close()
        raise ClusterError(f"the Dask scheduler at {where} accepted the connection but did "
                           f"not complete the TLS handshake within {timeout:g} s") from None
    except (ssl.SSLError, OSError) as exc:
        sock.close()
        raise ClusterError(f"{where}: the TLS handshake failed ({_reason(exc)})") from None


class _Peer:
    """Reads whole Dask messages from a socket, each bounded in size, all before a deadline."""

    def __init__(self, sock, deadline: float):
        self.sock = sock
        self.deadline = deadline
        self.received = 0

    def _read(self, n: int) -> bytes:
        data = bytearray()
        while len(data) < n:
            left = self.deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(min(n - len(data), 1 << 16))
            except socket.timeout:
                raise TimeoutError from None
            if not chunk:
                if not self.received:
                    raise _Refused("closed the connection without a word")
                raise _Refused(f"closed the connection in the middle of a message "
                               f"({self.received} byte(s) in)")
            data += chunk
            self.received += len(chunk)
        return bytes(data)

    def _waiting(self, n: int) -> bytes:
        """Up to ``n`` bytes the peer has sent already (for an error's preview), hardly a
        wait (no MSG_DONTWAIT: a TLS socket takes no flags)."""
        try:
            self.sock.settimeout(0.05)
            return self.sock.recv(n)
        except (OSError, ValueError):
            return b""

    def ask(self, msg):
        """Send ``msg`` and read the answer."""
        self.sock.sendall(_message(msg))
        return self.message()

    def message(self):
        """The next message, decoded (msgpack of its first frame)."""
        import msgpack

        head = self._read(8)
        (total,) = struct.unpack("<Q", head)
        if total > MAX_MESSAGE_BYTES or total < 8:
            # text, an HTTP status line, a banner: its first 8 bytes are no length
            raise _Refused(_announced(total, head + self._waiting(SHOWN_BYTES - 8)))
        body = self._read(total)
        (count,) = struct.unpack_from("<Q", body)
        if not 1 <= count <= MAX_FRAMES or 8 * (1 + count) > total:
            raise _Refused(f"sent a message of {count:,} frames (Dask's handshake is one)")
        lengths = struct.unpack_from(f"<{count}Q", body, 8)
        start = 8 * (1 + count)
        if sum(lengths) > MAX_MESSAGE_BYTES:
            raise _Refused(f"announced {sum(lengths):,} bytes of frames (prt reads at most "
                           f"{MAX_MESSAGE_BYTES:,} from a peer it has not checked)")
        rest = start + sum(lengths) - total
        if rest > 0:
            body += self._read(rest)
        frame = body[start:start + lengths[0]]
        try:
            return msgpack.unpackb(frame, raw=False, strict_map_key=False)
        except Exception:          # msgpack's errors for bytes that are not msgpack
            raise _Refused(f"sent a message that is not msgpack ({_preview(frame)})") from None


def _message(msg) -> bytes:
    """``msg`` as Dask writes a one-frame message."""
    import msgpack

    frame = msgpack.packb(msg, use_bin_type=True)
    prelude = struct.pack("<QQ", 1, len(frame))
    return struct.pack("<Q", len(prelude) + len(frame)) + prelude + frame


def _announced(n: int, head: bytes) -> str:
    if n < 8:
        return (f"sent {_preview(head)}, which as Dask's length prefix announces a message of "
                f"{n} byte(s), too short to hold its frame count")
    return (f"sent {_preview(head)}, which as Dask's length prefix announces {n:,} bytes "
            f"(prt reads at most {MAX_MESSAGE_BYTES:,} from a peer it has not checked)")


def _preview(data: bytes) -> str:
    """The first bytes of ``data`` as a Python bytes literal (ASCII, escaped: one line)."""
    return repr(bytes(data[:SHOWN_BYTES])) + ("…" if len(data) > SHOWN_BYTES else "")


def _text(value) -> str:
    from ...errors import printable

    return printable(str(value))


def _shown(value) -> str:
    text = _text(repr(value))
    return text if len(text) <= 60 else text[:60] + "…"


def _reason(exc: BaseException) -> str:
    why = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return why[0].lower() + why[1:]
