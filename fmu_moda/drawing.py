"""The bundle's figures, drawn in child processes while the rest is written.

matplotlib takes about a second to import, and each figure most of a second
to render, nearly all of it Python code that holds the interpreter's lock.
Drawn by child processes (the *drawers*), the import overlaps the deduction
and the figures overlap the SSP, the frequency-response errors and each
other. Each drawer is a plain ``python -c`` subprocess (multiprocessing would
import the parent's ``__main__``, which a user's script may not guard), one
per core up to :data:`MAX_DRAWERS`, started on first need or ahead by
:func:`prestart` and kept for the rest of the run. Requests and answers are
pickled over socket pairs with multiprocessing's framing.

A drawer ignores Ctrl-C (the parent handles it) and ends when its parent is
gone. If one dies, its figure is drawn in this process instead. On a machine
with one core every figure is drawn here.

Examples
--------
>>> drawing = start([("bode_figure", (full, deduced, "u", "y", 100.0, path), {})])  # doctest: +SKIP
>>> ...  # write the other files
>>> drawing.wait()  # doctest: +SKIP
"""

from __future__ import annotations

import atexit
import os
import pickle
import queue
import signal
import socket
import subprocess
import sys
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from multiprocessing.connection import Connection

#: The most drawer processes; more than the figures of a bundle would idle.
MAX_DRAWERS = 4
#: How often a drawer checks that its parent is alive, in seconds.
_WATCH_SECONDS = 0.2


def drawers_wanted() -> int:
    """How many drawers this machine gets: one per core, at most
    :data:`MAX_DRAWERS`; none with a single core."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return 0 if cores < 2 else min(cores, MAX_DRAWERS)


class _Drawer:
    """The parent's handle on one drawer process."""

    def __init__(self):
        ours, theirs = socket.socketpair()
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", f"from {__name__} import serve; serve({theirs.fileno()}, {os.getpid()})"],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                start_new_session=True)  # a Ctrl-C at the terminal is the parent's, even during start-up
        finally:
            theirs.close()
        self.connection = Connection(ours.detach())

    def draw(self, function: str, arguments: tuple, keywords: dict) -> tuple[str, object]:
        """Have the drawer call ``figures.function``: ("ok", its value) or
        ("error", what it raised). OSError or EOFError if the drawer is gone."""
        self.connection.send((function, arguments, keywords))
        return self.connection.recv()

    def close(self) -> None:
        try:
            self.connection.close()
        except OSError:
            pass
        try:
            # An idle drawer ends at once; one still starting (importing
            # matplotlib) or drawing a figure nobody waits for is killed:
            # it holds nothing half-written (figures are written atomically).
            self.process.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


_lock = threading.Lock()
#: matplotlib is not thread-safe: figures drawn in this process, one at a time.
_drawing_here = threading.Lock()
_idle: queue.SimpleQueue | None = None   # drawers free to take a figure
_drawers: list[_Drawer] = []


def prestart() -> None:
    """Start the drawers now, so that their import of matplotlib overlaps
    the caller's work."""
    _running_drawers()


def _running_drawers() -> queue.SimpleQueue | None:
    global _idle
    with _lock:
        if _idle is None and drawers_wanted():
            _idle = queue.SimpleQueue()
            for _ in range(drawers_wanted()):
                drawer = _Drawer()
                _drawers.append(drawer)
                _idle.put(drawer)
        return _idle


@atexit.register
def shutdown() -> None:
    """End the drawers; they hold nothing that needs saving."""
    global _idle
    with _lock:
        for drawer in _drawers:  # all told first: they end together
            drawer.connection.close()
        for drawer in _drawers:
            drawer.close()
        _drawers.clear()
        _idle = None


class Drawing:
    """Figures being drawn; :meth:`wait` returns when all are written."""

    def __init__(self, futures: list[Future], threads: ThreadPoolExecutor | None):
        self._futures, self._threads = futures, threads

    def wait(self) -> list:
        """The figures' return values, in the order asked; the first error
        a figure raised is raised here, once every figure has ended."""
        self.settle()
        return [future.result() for future in self._futures]

    def settle(self) -> None:
        """Wait until every figure has ended, whatever its outcome."""
        for future in self._futures:
            future.exception()
        if self._threads is not None:
            self._threads.shutdown(wait=False)


def start(jobs: list[tuple[str, tuple, dict]]) -> Drawing:
    """Start drawing ``jobs``: each a name of a function of
    :mod:`fmu_moda.figures`, its positional and its keyword arguments
    (picklable). Returns at once."""
    if not jobs or not drawers_wanted() or (len(jobs) < 2 and _idle is None):
        return Drawing([_here(job) for job in jobs], None)  # no drawer started for one figure
    idle = _running_drawers()
    threads = ThreadPoolExecutor(len(_drawers), thread_name_prefix="fmu-moda-drawing")
    return Drawing([threads.submit(_draw, idle, job) for job in jobs], threads)


def _draw(idle: queue.SimpleQueue, job: tuple[str, tuple, dict]):
    drawer = idle.get()
    if drawer.process.poll() is not None:  # it died after its last figure
        drawer = _replacement(drawer)
    try:
        status, value = drawer.draw(*job)
    except (EOFError, OSError):  # the drawer died: this process draws
        drawer = _replacement(drawer)
        with _drawing_here:
            return _call(job)
    finally:
        idle.put(drawer)  # also after the figure's own error
    if status == "error":  # the figure's own error (a full disk, say): not the drawer's death
        raise value
    return value


def _replacement(dead: _Drawer) -> _Drawer:
    with _lock:
        dead.close()
        drawer = _Drawer()
        if dead in _drawers:
            _drawers[_drawers.index(dead)] = drawer
        return drawer


def _here(job) -> Future:
    future: Future = Future()
    try:
        with _drawing_here:
            future.set_result(_call(job))
    except Exception as error:
        future.set_exception(error)
    return future


def _call(job: tuple[str, tuple, dict]):
    from . import figures

    function, arguments, keywords = job
    return getattr(figures, function)(*arguments, **keywords)


def _watch(parent: int) -> None:
    import time

    while os.getppid() == parent:
        time.sleep(_WATCH_SECONDS)
    os._exit(0)  # the parent is gone: nobody waits for a figure


def serve(descriptor: int, parent: int) -> None:
    """A drawer's loop: draw figures until the parent closes the socket."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch, args=(parent,), daemon=True).start()
    from . import figures  # noqa: F401  matplotlib loads now, before the first request

    connection = Connection(descriptor)
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            _end()
        try:
            answer = ("ok", _call(job))
        except Exception as error:
            answer = ("error", error)
        try:
            try:
                connection.send(answer)
            except (pickle.PicklingError, TypeError, AttributeError) as unpicklable:
                connection.send(("error", RuntimeError(f"{answer[1]!r} (not picklable: {unpicklable})")))
        except (EOFError, OSError):
            _end()


def _end() -> None:
    # Every figure is written (atomically) by now; tearing down matplotlib's
    # modules would cost the parent half a second of waiting at its exit.
    sys.stderr.flush()
    os._exit(0)
