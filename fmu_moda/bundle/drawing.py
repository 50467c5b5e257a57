"""The bundle's figures, drawn in child processes while the rest is written.

matplotlib takes about a second to import, and each figure most of a second
to render, nearly all of it Python code that holds the interpreter's lock.
Drawn by child processes (the *drawers*), the import overlaps the deduction
and the figures overlap the SSP, the frequency-response errors and each
other. One plain ``python -c`` subprocess (multiprocessing would import the
parent's ``__main__``, which a user's script may not guard) imports
matplotlib and then forks into :data:`MAX_DRAWERS` drawers, so the import is
paid once. They start on first need or ahead by :func:`prestart` and are
kept for the rest of the run. Requests and answers are pickled over socket
pairs with multiprocessing's framing.

Each drawer computes (the Bode figure's frequency response, the pole-zero
figure's eigenvalues) with one BLAS thread: the drawers run side by side
with each other and with the parent, and OpenBLAS's default of a thread per
core in each made the 300-component chain's run with figures take 16.8 s
instead of 11.5 s on two cores.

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
import gc
import importlib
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

#: The drawers: one per figure of a bundle of one input-output pair and ε search.
MAX_DRAWERS = 4
#: How often a drawer checks that its parent is alive, in seconds.
_WATCH_SECONDS = 0.2
#: One thread in every BLAS a process loads, at any time: the drawers'
#: environment, and the command's where its own does not say (fmu_moda.cli).
ONE_BLAS_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def drawers_wanted() -> int:
    """How many drawers this machine gets: :data:`MAX_DRAWERS`, or none
    with a single core. More drawers than cores pay: forked, they cost no
    import of their own, and figures drawn side by side end when the cores'
    work is done, not when the busiest drawer's queue is (measured on two
    cores: 3 drawers 2.20 s, 2 drawers 2.55 s for the main job's 3 figures)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return 0 if cores < 2 else MAX_DRAWERS


class _Drawer:
    """The parent's handle on one drawer process."""

    def __init__(self, connection: Connection, process):
        self.connection, self.process = connection, process

    def draw(self, request: bytes) -> tuple[str, object]:
        """Have the drawer call ``figures.function`` of a pickled job
        (function, arguments, keywords): ("ok", its value) or ("error", what
        it raised). OSError or EOFError if the drawer is gone."""
        self.process.introduced()
        self.connection.send_bytes(request)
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


class _Process:
    """A drawer's process as the parent sees it, known by the PID the
    drawer sends first. The first drawer is the parent's child; the others
    are forked from it once it has imported matplotlib, so that the import
    (the larger part of a drawer's work) is paid once. The parent cannot
    wait for those: their state is read from ``/proc`` (a zombie is gone)."""

    def __init__(self, connection: Connection, child: subprocess.Popen | None):
        self._connection, self._child, self._pid = connection, child, None

    def introduced(self) -> None:
        """Read the drawer's PID, once (OSError or EOFError if it died first)."""
        if self._pid is None:
            self._pid = self._connection.recv()

    @property
    def pid(self) -> int:
        self.introduced()
        return self._pid

    def poll(self) -> int | None:
        """None while the drawer runs, else a return code (-9 where unknown)."""
        if self._child is not None:
            return self._child.poll()
        try:
            self.introduced()
        except (OSError, EOFError):
            return -signal.SIGKILL
        if os.path.isdir("/proc"):
            try:
                with open(f"/proc/{self._pid}/stat") as stat:
                    running = stat.read().rsplit(")", 1)[-1].split()[0] != "Z"
            except OSError:
                running = False
        else:  # no /proc (macOS): the first drawer reaps its forks, so no zombie remains
            try:
                os.kill(self._pid, 0)
                running = True
            except ProcessLookupError:
                running = False
            except PermissionError:
                running = True
        return None if running else -signal.SIGKILL

    def kill(self) -> None:
        if self._child is not None:
            self._child.kill()
            return
        try:
            os.kill(self.pid, signal.SIGKILL)
        except (OSError, EOFError):
            pass  # gone already

    def wait(self, timeout: float | None = None) -> int:
        if self._child is not None:
            return self._child.wait(timeout)
        import time

        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired("drawer", timeout)
            time.sleep(0.01)
        return self.poll()


def _start_drawers(count: int) -> list[_Drawer]:
    """Start one drawer process that becomes ``count`` drawers."""
    pairs = [socket.socketpair() for _ in range(count)]
    theirs = [pair[1].fileno() for pair in pairs]
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", f"from {__name__} import serve; serve({theirs!r}, {os.getpid()})"],
            pass_fds=theirs,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            env={**os.environ, **ONE_BLAS_THREAD},
            start_new_session=True,
        )  # a Ctrl-C at the terminal is the parent's, even during start-up
    finally:
        for _, end in pairs:
            end.close()
    connections = [Connection(ours.detach()) for ours, _ in pairs]
    return [
        _Drawer(connection, _Process(connection, child if k == 0 else None)) for k, connection in enumerate(connections)
    ]


_lock = threading.Lock()
#: matplotlib is not thread-safe: figures drawn in this process, one at a time.
_drawing_here = threading.Lock()
_idle: queue.SimpleQueue | None = None  # drawers free to take a figure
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
            for drawer in _start_drawers(drawers_wanted()):
                _drawers.append(drawer)
                _idle.put(drawer)
        return _idle


def kill_all() -> None:
    """SIGKILL every drawer at once (their process group), and wait a
    moment for them to go: for the signal handler, so that no drawer still
    writes a figure into the staging folder it removes."""
    for drawer in list(_drawers):
        child = drawer.process._child
        if child is None:
            continue
        try:
            os.killpg(child.pid, signal.SIGKILL)  # the first drawer and its forks: one group
        except (OSError, AttributeError):
            drawer.process.kill()
        try:
            child.wait(1.0)
        except subprocess.TimeoutExpired:
            pass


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
    :mod:`fmu_moda.bundle.figures` (or ``"bode_figure"`` of
    :mod:`fmu_moda.bundle.bode`), its positional and its keyword arguments
    (picklable). Returns at once."""
    if not jobs or not drawers_wanted() or (len(jobs) < 2 and _idle is None):
        return Drawing([_here(job) for job in jobs], None)  # no drawer started for one figure
    idle = _running_drawers()
    threads = ThreadPoolExecutor(len(_drawers), thread_name_prefix="fmu-moda-drawing")
    # Pickled now, as they are: the caller may go on computing with their
    # objects (cached properties that change them) while they are sent.
    return Drawing(
        [threads.submit(_draw, idle, job, pickle.dumps(job, pickle.HIGHEST_PROTOCOL)) for job in jobs], threads
    )


def _draw(idle: queue.SimpleQueue, job: tuple[str, tuple, dict], request: bytes):
    drawer = idle.get()
    if drawer.process.poll() is not None:  # it died after its last figure
        drawer = _replacement(drawer)
    try:
        status, value = drawer.draw(request)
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
        (drawer,) = _start_drawers(1)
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


#: Whether this process is a drawer, whose matplotlib has its default style (:func:`_prepare_drawers`).
_in_drawer = False


def _call(job: tuple[str, tuple, dict]):
    """Draw one figure, in matplotlib's default style: what a user's
    ``matplotlibrc`` or a style set in this process would change is not
    part of a figure (which :mod:`fmu_moda.bundle.figure_cache` relies on)."""
    from . import bode, figures

    function, arguments, keywords = job
    draw = getattr(bode if function == "bode_figure" else figures, function)
    if _in_drawer:
        return draw(*arguments, **keywords)
    from .figure_style import default_style

    with default_style():
        return draw(*arguments, **keywords)


def _watch(parent: int) -> None:
    import time

    while os.getppid() == parent:
        time.sleep(_WATCH_SECONDS)
    os._exit(0)  # the parent is gone: nobody waits for a figure


def serve(descriptors: list[int], parent: int) -> None:
    """The drawers' loop: import matplotlib, fork into one drawer per
    socket, and draw figures until the parent closes the socket."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _prepare_drawers()

    # The forked drawers are this process's children; the system reaps them.
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    mine = descriptors[0]
    # Python 3.12+ warns of a fork in a process with threads; the only ones
    # here can be OpenBLAS's, which it shuts down itself around a fork.
    import warnings

    warnings.filterwarnings("ignore", r".*use of fork\(\) may lead to deadlocks", DeprecationWarning)
    for descriptor in descriptors[1:]:
        if os.fork() == 0:  # no Python thread runs yet: the fork is safe
            mine, parent = descriptor, os.getppid()
            break
    for descriptor in descriptors:
        if descriptor != mine:
            os.close(descriptor)
    threading.Thread(target=_watch, args=(parent,), daemon=True).start()
    connection = Connection(mine)
    try:
        connection.send(os.getpid())
    except (EOFError, OSError):
        _end()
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
        _collect_between_figures()


def _prepare_drawers() -> None:
    """Before the drawers fork: import matplotlib (through the figures), set
    its default style (see :func:`_call`) and build its mathtext parser, once
    for all of them; then freeze what the
    import made and turn the automatic garbage collector off (see
    :func:`_collect_between_figures`)."""
    global _in_drawer
    for module in ("figures", "bode"):  # imported once here, not in each drawer
        importlib.import_module(f"{__package__}.{module}")
    from .figure_style import build_math_parser, use_default_style

    use_default_style()
    _in_drawer = True
    build_math_parser()
    gc.freeze()
    gc.disable()


def _collect_between_figures() -> None:
    """Free the last figure's reference cycles, once it has been sent.

    The drawers collect garbage here only. With the automatic collector,
    each drawer of a run with many figures (the paper's four workflows in
    one command) once collected its oldest generation, which walks every
    object matplotlib made at its import: 0.07-0.22 s each. Here the two
    young generations hold all a figure made (nothing is promoted without
    the collector), and collecting them takes 5-11 ms.
    """
    gc.collect(1)


def _end() -> None:
    # Every figure is written (atomically) by now; tearing down matplotlib's
    # modules would cost the parent half a second of waiting at its exit.
    sys.stderr.flush()
    os._exit(0)
