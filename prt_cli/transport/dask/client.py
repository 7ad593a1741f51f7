"""The client's side of a bake on Dask: :func:`connect` to a running scheduler or a cluster
started here, and the calls that must never hang on a scheduler that stopped answering
(:func:`bounded`), with prt's own one-line errors (:class:`~prt_cli.errors.ClusterError`)."""


from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import re
import threading
from pathlib import Path
from typing import Iterator


from ...conventions import MAX_LOCAL_WORKERS, MAX_SCHEDULER_TIMEOUT
from ...errors import ClusterError, ParameterError

#: What to install when dask.distributed is missing (the one line the CLI prints).
INSTALL_HINT = "pip install 'prt-cli[dask]' (or: pip install 'dask[distributed]')"

#: Seconds to wait for a scheduler to answer — when connecting, and at each health check
#: during a bake — and for a cluster to have a worker. Dask's own default (30 s) is meant
#: for schedulers still starting; a bake is sent to one that runs.
SCHEDULER_TIMEOUT = 10.0

def require_distributed():
    """``import distributed``, or a :class:`ClusterError` saying what to install."""
    try:
        import distributed
    except ImportError as exc:
        raise ClusterError(f"a bake on a Dask cluster needs dask.distributed, which is not "
                           f"installed here ({exc}): {INSTALL_HINT}") from None
    return distributed


# --------------------------------------------------------------------------- the client

def _is_scheduler_file(scheduler: str) -> bool:
    """Whether ``--scheduler`` names a scheduler file rather than an address: no scheme, and
    the file exists or the text reads as a path (a folder in it, or ``.json``) — a file that
    does not exist *yet* is the normal start-up race of a scheduler about to write it."""
    if "://" in scheduler:
        return False
    p = Path(scheduler).expanduser()
    return p.exists() or "/" in scheduler or scheduler.lower().endswith(".json")


#: How often a scheduler file that is missing or half-written is looked at again.
SCHEDULER_FILE_POLL_SECONDS = 0.1
#: The most of a scheduler file prt reads: Dask writes its scheduler's identity there when it
#: starts (~300 bytes, no workers yet); a larger file is not one (nor is /dev/zero).
MAX_SCHEDULER_FILE_BYTES = 1 << 20


def _read_scheduler_file(scheduler: str, timeout: float) -> str:
    """The address in scheduler file ``scheduler``, waiting up to ``timeout`` seconds for the
    file to appear and hold a whole JSON object with an ``address`` (a scheduler writes it
    when it starts). ParameterError naming ``scheduler`` otherwise."""
    import time

    from ...paths import check_input

    path = Path(scheduler).expanduser()
    deadline = time.monotonic() + timeout
    while True:
        problem = None
        try:
            if os.path.lexists(path):
                check_input(path)            # a FIFO would block, a device stream forever
            with open(path, "rb") as fh:
                text = fh.read(MAX_SCHEDULER_FILE_BYTES + 1)
            if len(text) > MAX_SCHEDULER_FILE_BYTES:
                problem = "large"
                break
            address = json.loads(text.decode("utf-8"))["address"]
            if not isinstance(address, str) or not address.strip():
                raise TypeError(address)
            return address.strip()
        except FileNotFoundError:
            problem = "missing"
        except (OSError, ValueError, KeyError, TypeError, UnicodeError) as exc:
            problem = exc                    # (half-written: read again)
        if time.monotonic() >= deadline:
            break
        time.sleep(SCHEDULER_FILE_POLL_SECONDS)
    if problem == "missing":
        raise ParameterError("{scheduler}: no scheduler file appeared at {got} within {t:g} s "
                             "(a scheduler writes it with: dask scheduler --scheduler-file "
                             "{got})", got=scheduler, t=timeout)
    raise ParameterError("{scheduler}: {got} is not a Dask scheduler file (JSON with an "
                         "\"address\"{large})", got=scheduler,
                         large=f"; it holds over {MAX_SCHEDULER_FILE_BYTES:,} bytes"
                         if problem == "large" else "")


@contextlib.contextmanager
def quiet_dask_logs(level: int = logging.CRITICAL) -> Iterator[None]:
    """Keep Dask's own log lines off stderr for the duration: prt reports what matters (a lost
    worker, a lost scheduler) in its own words, one line each."""
    # Dask's configuration gives some of its loggers levels of their own
    # (distributed.client: warning), so each one is set, not just their parent.
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict
                               if n.startswith("distributed.")]
    before = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(level)
    try:
        yield
    finally:
        for n, lvl in before.items():
            logging.getLogger(n).setLevel(lvl)


@contextlib.contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            threads: int | None = None, *, scheduler_timeout: float = SCHEDULER_TIMEOUT):
    """A ``distributed.Client`` for one bake, closed on exit.

    scheduler : the address of a running Dask scheduler (``tcp://HOST:8786``, ``tls://…``) or
    the path of its scheduler file (``dask scheduler --scheduler-file``); workers : instead,
    start a cluster of this many worker processes on this machine, each with ``threads``
    threads (default: this machine's cores shared out, at least one); scheduler_timeout :
    seconds to wait for the scheduler, and for a first worker.

    Raises :class:`~prt_cli.errors.ParameterError` naming the parameter at fault, and
    :class:`~prt_cli.errors.ClusterError` when dask.distributed is not installed, no scheduler
    answers or it has no workers.
    """
    from ...parallel import available_cores, check_threads

    if (scheduler is None) == (workers is None):
        raise ParameterError("give either {scheduler} or {workers}, not "
                             + ("both" if scheduler is not None else "neither"))
    if (not isinstance(scheduler_timeout, (int, float))
            or not 0 < scheduler_timeout <= MAX_SCHEDULER_TIMEOUT):
        raise ParameterError("{scheduler_timeout} must be a positive number of seconds up to "
                             "{hi:g}, got {got!r}", hi=MAX_SCHEDULER_TIMEOUT,
                             got=scheduler_timeout)
    if workers is not None:
        if (isinstance(workers, bool) or int(workers) != workers
                or not 1 <= workers <= MAX_LOCAL_WORKERS):
            raise ParameterError("{workers} must be a whole number from 1 to {hi}, got {got!r}",
                                 hi=MAX_LOCAL_WORKERS, got=workers)
        workers = int(workers)
        threads = check_threads(threads) or max(1, available_cores() // workers)
    else:
        scheduler = str(scheduler).strip()
        if not scheduler:
            raise ParameterError("{scheduler} must be a Dask scheduler address such as "
                                 "tcp://HOST:8786 or a scheduler file, got ''")
    distributed = require_distributed()
    timeout = float(scheduler_timeout)
    cluster = client = None
    with quiet_dask_logs():
        try:
            if workers is not None:
                cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=threads, processes=True,
                    host="127.0.0.1", dashboard_address="127.0.0.1:0",
                    silence_logs=logging.CRITICAL)
                client = distributed.Client(cluster, timeout=timeout, set_as_default=False)
                where = "the local cluster"
            else:
                client = _client_of(distributed, scheduler, timeout)
                where = scheduler
            try:
                bounded(timeout + GRACE_SECONDS, client.wait_for_workers, 1, timeout=timeout)
            except TimeoutError:
                raise ClusterError(f"the Dask scheduler at {where} has no workers (waited "
                                   f"{timeout:g} s); start them with: dask worker "
                                   f"{client.scheduler.address}") from None
            yield client
        finally:
            _close(client, cluster, timeout)


#: Beyond a call's own timeout, how long :func:`bounded` waits before it gives up on it.
GRACE_SECONDS = 1.0


class BoundedTimeout(TimeoutError):
    """A call run by :func:`bounded` did not return in time."""


def bounded(seconds: float, fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or ``TimeoutError`` if it has not returned after ``seconds``.

    Some of Dask's blocking calls can wait forever on a scheduler that accepted the TCP
    connection but does not answer (distributed 2026.11: the handshake read of
    ``distributed.comm.connect`` has no timeout, so ``Client(address, timeout=…)`` hangs on a
    stopped scheduler). The call runs on a daemon thread, which is left behind if it hangs.
    """
    box = {}

    def run():
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    t = threading.Thread(target=run, name="prt-dask-call", daemon=True)
    t.start()
    t.join(seconds)
    if t.is_alive():
        raise BoundedTimeout(f"no answer within {seconds:g} s")
    if "error" in box:
        raise box["error"]
    return box["value"]


def _client_of(distributed, scheduler: str, timeout: float):
    from .handshake import verify_scheduler

    if _is_scheduler_file(scheduler):
        # The file's address gets the same check as one typed on the command line.
        address = _checked_address(_read_scheduler_file(scheduler, timeout))
        where = f"{address} (from {scheduler})"
    else:
        address = where = _checked_address(scheduler)
    kw = {"address": address}
    # Dask's client trusts whatever answers (handshake.py): prt checks it first, bounded.
    try:
        bounded(timeout + GRACE_SECONDS, verify_scheduler, address, timeout, where)
    except BoundedTimeout:
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s "
                           "(the connection did not complete)") from None
    try:
        return bounded(timeout + GRACE_SECONDS, _client_class(distributed), timeout=timeout,
                       set_as_default=False, **kw)
    except TimeoutError as exc:
        if isinstance(exc, BoundedTimeout):
            raise ClusterError(f"the Dask scheduler at {where} accepted the connection but "
                               f"did not answer within {timeout:g} s") from None
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s"
                           ) from None
    except OSError as exc:
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s "
                           f"({_root_cause(exc)})") from None
    except Exception as exc:        # it passed prt's check, then broke Dask's own reads
        raise ClusterError(f"the Dask scheduler at {where} broke off Dask's connection after "
                           f"its handshake ({_root_cause(exc)})") from None


@functools.lru_cache(maxsize=None)
def _client_class(distributed):
    """``distributed.Client``, except that a start that fails is closed at once, bounded and
    quietly: Dask's own ``__del__`` closes a half-made client later, waiting twice its timeout
    on the broken connection and printing "Exception ignored in Client.__del__" at exit."""

    class Client(distributed.Client):
        def start(self, **kwargs):
            try:
                return super().start(**kwargs)
            except BaseException:
                with contextlib.suppress(BaseException):
                    bounded(GRACE_SECONDS, self.close, timeout=GRACE_SECONDS / 2)
                self.status = "closed"            # what is left has nothing to close
                raise

    return Client


#: The port ``dask scheduler`` listens on unless told otherwise.
DEFAULT_PORT = 8786


def _checked_address(scheduler: str) -> str:
    """``scheduler`` as Dask parses it (``HOST`` alone gets :data:`DEFAULT_PORT`), or a
    ParameterError — before any connection is tried."""
    from distributed.comm import parse_address, registry
    from distributed.comm.addressing import parse_host_port

    def bad(why):
        return ParameterError("{scheduler} must be a Dask scheduler address such as "
                              "tcp://HOST:8786 or a scheduler file, got {got!r} ({why})",
                              got=scheduler, why=why)

    if any(c.isspace() for c in scheduler):
        raise bad("it contains a space")
    try:
        scheme, loc = parse_address(scheduler)
        registry.get_backend(scheme)
        if scheme not in SCHEMES:
            # (inproc:// is this process only; others are Dask plug-ins prt does not check)
            raise ValueError(f"prt reaches a scheduler over {' or '.join(SCHEMES)}, "
                             f"not {scheme}://")
        if loc.rsplit("]", 1)[-1].count(":") == 0:
            loc = f"{loc}:{DEFAULT_PORT}"
        host, port = parse_host_port(loc)
        _check_host(host)
        if not 1 <= int(port) <= 65535:
            raise ValueError(f"port {port} is not from 1 to 65535")
    except (ValueError, TypeError) as exc:
        raise bad(str(exc).splitlines()[0]) from None
    return f"{scheme}://{loc}"


#: The address schemes prt connects to a scheduler over (and checks what answers).
SCHEMES = ("tcp", "tls")


def _check_host(host: str) -> None:
    """ValueError unless ``host`` can be a host name or an IP address (a name that IDNA
    cannot encode — a label over 63 characters, an empty label — fails deep in the resolver
    with an internal error otherwise)."""
    import ipaddress

    if not host:
        raise ValueError("no host")
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    bad = ("its host is not a host name (labels of 1 to 63 letters, digits and hyphens "
           "between dots)")
    try:
        encoded = host.encode("idna")
    except UnicodeError:
        raise ValueError(bad) from None
    if len(encoded) > 253 or "@" in host or "/" in host:
        raise ValueError(bad)


def _root_cause(exc: BaseException) -> str:
    """The reason inside a chain of connection errors, e.g. 'connection refused'."""
    chain = []
    while exc is not None and all(exc is not e for e in chain):
        chain.append(exc)
        exc = exc.__cause__ or exc.__context__
    for e in reversed(chain):
        if isinstance(e, OSError) and e.strerror:
            return e.strerror[0].lower() + e.strerror[1:]
    for e in reversed(chain):
        text = str(e).splitlines()[0] if str(e) else ""
        for prefix in re.findall(r"in <[^>]*>: \w+: ", text):
            text = text.replace(prefix, "")
        if text:
            return text
    return type(chain[0]).__name__


def _close(client, cluster, timeout: float) -> None:
    """Close without ever hanging on a scheduler that has stopped answering."""
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            wait = min(timeout, 5.0)
            bounded(wait + GRACE_SECONDS, thing.close, timeout=wait)
        except BaseException:  # a lost scheduler: nothing left to close politely
            pass


