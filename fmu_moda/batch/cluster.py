"""The Dask cluster a study runs on: the local workers it may start, the
address of an existing scheduler checked, and that scheduler reached.

:func:`check_workers` and :func:`check_scheduler` refuse a ``--workers`` or a
``--scheduler`` before anything is written or contacted; :func:`max_workers`
is the most local worker processes a machine is given. :func:`probe` has a
scheduler answer Dask's handshake within :func:`connect_timeout`, so that an
address where nothing listens, or a server that is not a Dask scheduler, is
one line and not a wait of minutes.
"""

from __future__ import annotations

import os

from ..errors import UserError
from ..workflow.yaml_source import short

#: The most worker processes ``--workers`` may start, per core. A case is
#: single-threaded: workers beyond the cores only share them, each with its
#: memory (a worker and its FMU host) and open files. Four per core leaves room
#: for FMUs that wait rather than compute; 10,000 workers on two cores spun for
#: minutes and ran out of open files.
WORKERS_PER_CORE = 4
#: Open files the client holds per local worker (measured: 10.5 with Dask
#: 2026.8, the sockets to its nanny and worker and the pipes of its process),
#: with a margin; and those kept for the rest of the client.
FILES_PER_WORKER, FILES_KEPT = 16, 256
#: The address schemes of a scheduler that ``--scheduler`` takes.
SCHEMES = ("tcp", "tls")
SCHEDULER_FORM = "tcp://HOST:PORT (or tls://HOST:PORT, or HOST:PORT), e.g. tcp://10.0.0.5:8786"


def max_workers() -> int:
    """The most local worker processes this machine is given: :data:`WORKERS_PER_CORE`
    per core, and no more than the open-file limit leaves room for."""
    most = cores() * WORKERS_PER_CORE
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
        if soft != resource.RLIM_INFINITY:
            most = min(most, max(1, (soft - FILES_KEPT) // FILES_PER_WORKER))
    except (ImportError, OSError, ValueError):  # no resource module (Windows)
        pass
    return most


def check_workers(workers: int | None) -> None:
    """Refuse a number of local worker processes below 1 or above :func:`max_workers`."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UserError(f"--workers {workers}: give at least 1 worker process")
    most = max_workers()
    if workers > most:
        raise UserError(
            f"--workers {workers}: this machine runs at most {most} worker processes "
            f"({WORKERS_PER_CORE} per core, {cores()} cores, within its open-file limit); give 1 to "
            f"{most}, or run on a cluster's workers with --scheduler"
        )


def check_scheduler(address: str | None) -> None:
    """Refuse a ``--scheduler`` that is not a Dask scheduler's address
    (:data:`SCHEDULER_FORM`), before anything is written or contacted."""
    if address is None:
        return
    import ipaddress
    import re

    def refuse(why: str) -> UserError:
        return UserError(f"--scheduler {short(address)}: {why}; give a Dask scheduler's address, {SCHEDULER_FORM}")

    if not isinstance(address, str) or not address.strip():
        raise refuse("is empty")
    scheme, separator, location = address.rpartition("://")
    if separator and scheme not in SCHEMES:
        raise refuse(f"'{short(scheme)}://' is not a scheme fmu-moda reaches a scheduler by")
    if location.startswith("["):  # IPv6: [::1]:8786
        host, bracket, tail = location[1:].partition("]")
        if not bracket:
            raise refuse("the IPv6 host has no closing ']'")
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise refuse(f"'{short(host)}' is not an IPv6 address") from None
        if not tail.startswith(":"):
            raise refuse("the port is missing")
        port = tail[1:]
    else:
        host, colon, port = location.rpartition(":")
        if not colon:
            raise refuse("the port is missing" if location else "the host and port are missing")
        if not host:
            raise refuse("the host is missing")
        if ":" in host:
            raise refuse("an IPv6 host needs brackets, e.g. tcp://[::1]:8786")
        if not re.fullmatch(r"[A-Za-z0-9_]([A-Za-z0-9_.-]*[A-Za-z0-9_])?", host):
            raise refuse(f"'{short(host)}' is not a host name or address")
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise refuse(f"'{short(port)}' is not a port (1 to 65535)")
    if scheme == "tls":
        from distributed.security import Security

        if Security().get_connection_args("client").get("ssl_context") is None:
            raise UserError(
                f"--scheduler {short(address)}: a tls:// scheduler needs Dask's TLS certificates, and "
                "none are configured; give them in Dask's configuration (distributed.comm.tls.ca-file, "
                ".client.cert, .client.key), or use tcp://"
            )


def connect_timeout() -> float:
    """Seconds a scheduler has to answer: Dask's ``distributed.comm.timeouts.connect``
    (30 s unless configured, e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``)."""
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect", "30s"), default="seconds"))


def probe(address: str, timeout: float) -> None:
    """Reach the scheduler at ``address`` and have it answer Dask's handshake
    within ``timeout`` seconds, or raise a one-line :class:`UserError`.

    ``distributed.Client(address, timeout=...)`` retries a refused connection
    until the timeout, but then waits for the scheduler's handshake without
    one: a port that accepts and stays silent held it for minutes. Here the
    whole of it is bounded."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    said = f"--scheduler {short(address)}"
    hint = (
        "start one there ('dask scheduler' prints its address), or check the address; "
        "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT sets the seconds to wait"
    )

    async def handshake():
        comm = await connect(address, timeout=timeout, **Security().get_connection_args("client"))
        await comm.close()

    try:
        asyncio.get_running_loop()
        return  # called from a running event loop (a notebook's): the Client's own timeouts apply
    except RuntimeError:
        pass
    try:
        asyncio.run(asyncio.wait_for(handshake(), timeout))
    except asyncio.TimeoutError:
        if not _accepts(address):  # Dask's retries of a refused port ran into the same deadline
            raise UserError(
                f"{said}: no Dask scheduler answered: nothing listens there (connection refused, "
                f"tried for {timeout:g} s); {hint}"
            ) from None
        raise UserError(
            f"{said}: a server there accepted the connection but did not answer as a Dask scheduler "
            f"within {timeout:g} s; {hint}"
        ) from None
    except OSError as error:
        cause = error.__cause__ or error.__context__ or error
        if isinstance(cause, asyncio.TimeoutError):
            why = f"no answer within {timeout:g} s"
        elif isinstance(cause, ConnectionRefusedError) or "refused" in str(cause).lower():
            why = f"nothing listens there (connection refused, tried for {timeout:g} s)"
        else:
            why = f"could not connect ({words(cause)})"
        raise UserError(f"{said}: no Dask scheduler answered: {why}; {hint}") from None
    except (MemoryError, Exception) as error:  # a server that speaks another protocol (HTTP): garbage frames
        raise UserError(
            f"{said}: the server there did not answer as a Dask scheduler does "
            f"({words(error)}); is it a Dask scheduler's port (8786 by default)?"
        ) from None


def _accepts(address: str) -> bool:
    """Whether a TCP connection to ``address`` (``tcp://HOST:PORT``, ``tls://…``
    or ``HOST:PORT``) is accepted within a second."""
    import socket

    host, _, port = address.split("://", 1)[-1].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=1.0):
            return True
    except (OSError, ValueError):
        return False


def resource_tracker_running() -> bool:
    """Whether multiprocessing's resource tracker runs for this process (a
    local cluster's worker processes start it where it does not)."""
    from multiprocessing import resource_tracker

    return getattr(resource_tracker._resource_tracker, "_fd", None) is not None


def stop_resource_tracker() -> None:
    """End multiprocessing's resource tracker and wait for it, once the
    processes that used it are gone: it ends by itself only after this
    process has ended, and so outlived the batch. It unlinks what they left
    registered, as it would then; the next pool starts it again."""
    from multiprocessing import resource_tracker

    stop = getattr(resource_tracker._resource_tracker, "_stop", None)  # Python 3.8 and later
    if stop is not None:
        try:
            stop()
        except (OSError, ChildProcessError):  # ended already
            pass


def words(error: BaseException) -> str:
    text = " ".join(str(error).split())[:160]
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
