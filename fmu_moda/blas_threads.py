"""One BLAS thread while fmu-moda computes, for the command and the library alike.

The ``fmu-moda`` command sets ``OPENBLAS_NUM_THREADS=1`` (and
``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``) before numpy loads its BLAS: the
engine's matrices are small and many, and OpenBLAS's threads spin while they
wait for work (see :func:`fmu_moda.cli.console`). A Python program that calls
the library has loaded numpy already, with a thread per core: on a chain of
300 components the bundle took 6.0-6.8 s that way, against 2.3-2.4 s with
one thread.

:func:`one_thread` (a decorator, for the library's entry points) and
:func:`limited` (the block it runs in) set BLAS's thread pools to one
thread for the call, through threadpoolctl, and give the caller's setting
back when it returns or raises. As for the command, a thread count the
environment names (other than 1) is left as it is. The pools are the
process's: while fmu-moda computes, the caller's other threads use one BLAS
thread too.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable
from contextlib import contextmanager
from typing import TypeVar

#: The variables that set BLAS's threads before it loads (as the command sets
#: them: :data:`fmu_moda.bundle.drawing.ONE_BLAS_THREAD`).
VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

_lock = threading.Lock()
#: threadpoolctl's view of the BLAS libraries loaded, made on first use (scanning
#: the process's libraries took 0.8 ms, a limit then 0.2 ms, against 1.2 ms for
#: a threadpool_limits that scans them each time).
_controller = None
#: How deep this thread is in fmu-moda's limited calls (an entry point that calls another).
_depth = threading.local()

Function = TypeVar("Function", bound=Callable)


def asked_otherwise() -> bool:
    """Whether the environment names a thread count other than one: then BLAS is left as it is."""
    return any(os.environ.get(name, "1").strip() not in ("", "1") for name in VARIABLES)


def _blas_controller():
    global _controller
    with _lock:
        if _controller is None:
            from threadpoolctl import ThreadpoolController

            _controller = ThreadpoolController()
        return _controller


@contextmanager
def limited():
    """The block runs with one BLAS thread; the caller's setting is back after it."""
    depth = getattr(_depth, "value", 0)
    if depth or asked_otherwise():
        _depth.value = depth + 1
        try:
            yield
        finally:
            _depth.value = depth
        return
    _depth.value = 1
    try:
        with _blas_controller().limit(limits=1, user_api="blas"):
            yield
    finally:
        _depth.value = 0


def one_thread(function: Function) -> Function:
    """``function`` run with one BLAS thread (:func:`limited`)."""

    @functools.wraps(function)
    def with_one_thread(*arguments, **keywords):
        with limited():
            return function(*arguments, **keywords)

    return with_one_thread
