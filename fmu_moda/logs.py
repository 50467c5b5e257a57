"""The library's progress lines, through :mod:`logging` (logger ``fmu_moda``).

The library prints nothing of its own accord: a stage that has something to
say (an FMU built, a component linearised, the deduction's iterations, the
bundle written) sends it to a ``progress`` callback when its caller gives
one, and to its module's logger (a child of ``fmu_moda``) at INFO otherwise. ``fmu_moda/__init__.py``
gives the ``fmu_moda`` logger a :class:`logging.NullHandler`, so a Python
user sees these lines only where their own logging configuration puts
them (``logging.basicConfig(level=logging.INFO)`` prints them).

The command line attaches :func:`print_to_stderr`: the lines as the tool has
always printed them, one per record, control characters escaped.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator

from .errors import printable

#: The logger of the whole library; each module logs to a child of it.
LOGGER = "fmu_moda"


class _Stderr(logging.Handler):
    """Each record's message as one line on the standard error of the moment.

    ``sys.stderr`` is looked up at each line, not kept: the command line may
    reopen it (:mod:`fmu_moda.streams`) and tests capture it. A failed write
    is not swallowed as :meth:`logging.Handler.handleError` would: it reaches
    the command line, which says it as for any failed output.
    """

    def emit(self, record: logging.LogRecord) -> None:
        print(printable(record.getMessage()), file=sys.stderr, flush=True)


@contextlib.contextmanager
def print_to_stderr(quiet: bool = False, verbose: bool = False) -> Iterator[None]:
    """Print the library's log lines on stderr while the block runs.

    Parameters
    ----------
    quiet : bool, optional
        Print only warnings and errors, not the progress lines (INFO).
    verbose : bool, optional
        Print the debug lines too (DEBUG); ``quiet`` wins.
    """
    logger = logging.getLogger(LOGGER)
    shown = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    handler = _Stderr(shown)
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(min(shown, logging.INFO))
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
