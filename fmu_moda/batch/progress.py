"""The progress of a study's run on stderr.

:func:`progress_bar` is a ``progress`` for
:func:`~fmu_moda.batch.run.run_study`. On a terminal it is a tqdm bar of the
cases finished, with how many are done, failed and skipped, the rate and
the time left. Anywhere else (a CI log, a file) it is a plain line now and
then (:class:`_Lines`): a bar's carriage-return redraws would fill a log
with the same line. Both say the cluster is starting, and the address of
the Dask dashboard where there is one.
"""

from __future__ import annotations

import sys
import time

#: A plain line at most every this many seconds, and at each tenth of the cases.
LINE_SECONDS, LINE_FRACTION = 10.0, 0.1


def _counts(result) -> str:
    return f"{result.count('done')} done, {result.count('failed')} failed, {result.count('skipped')} skipped"


def _seconds(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


def progress_bar(total: int, terminal: bool | None = None):
    """A ``progress`` for :func:`~fmu_moda.batch.run.run_study` on stderr.

    Parameters
    ----------
    total : int
        The study's cases.
    terminal : bool, optional
        Draw a bar (True) or print plain lines (False); by default a bar
        where stderr is a terminal.
    """
    if terminal is None:
        terminal = sys.stderr.isatty()
    return _Bar(total) if terminal else _Lines(total)


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _cluster_line(result, event: str) -> str | None:
    """The line of a cluster event, or None."""
    if event == "connecting":
        return f"{result.cluster} ..."
    if event == "cluster" and result.dashboard:
        return f"Dask dashboard: {result.dashboard}"
    return None


class _Bar:
    """A tqdm bar, made at the first case event: after the cluster is up."""

    def __init__(self, total: int):
        self.total, self.bar = total, None

    def __call__(self, result, event: str) -> None:
        line = _cluster_line(result, event)
        if line:
            (self.bar.write if self.bar else _say)(line)
        if event in ("connecting", "cluster"):
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="case", file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
        self.bar.set_postfix_str(_counts(result), refresh=False)
        if event == "started":
            self.bar.update(result.count("skipped"))
        elif event == "case":
            self.bar.update(1)
        elif event == "ended":
            self.bar.close()


class _Lines:
    """Plain lines: one at the start, then at most one every :data:`LINE_SECONDS`
    or each :data:`LINE_FRACTION` of the cases, and one at the end."""

    def __init__(self, total: int, clock=time.monotonic):
        self.total, self.clock = total, clock
        self.started = self.last_time = None
        self.last_finished = 0
        self.skipped = 0

    def _line(self, result) -> str:
        finished = len(result.outcomes)
        line = f"cases {finished}/{self.total} ({_counts(result)})"
        computed = finished - self.skipped
        elapsed = self.clock() - self.started
        if computed > 0 and elapsed > 0 and finished < self.total:
            rate = computed / elapsed
            line += f", {rate:.3g} cases/s, about {_seconds((self.total - finished) / rate)} left"
        return line

    def __call__(self, result, event: str) -> None:
        line = _cluster_line(result, event)
        if line:
            _say(line)
        if event == "started":
            self.started = self.last_time = self.clock()
            self.skipped = self.last_finished = len(result.outcomes)
            _say(self._line(result))
        elif event == "case":
            finished, now = len(result.outcomes), self.clock()
            step = max(1, int(self.total * LINE_FRACTION))
            due = finished // step > self.last_finished // step or now - self.last_time >= LINE_SECONDS
            if due and finished < self.total:  # the last one is the end's line
                self.last_finished, self.last_time = finished, now
                _say(self._line(result))
        elif event == "ended":
            elapsed = self.clock() - self.started if self.started is not None else 0.0
            _say(f"cases {len(result.outcomes)}/{self.total} ({_counts(result)}) in {_seconds(elapsed)}")
