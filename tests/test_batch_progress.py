"""Tests of a study's progress on stderr (fmu_moda.batch.progress): a bar on a
terminal, plain lines anywhere else (no carriage-return redraws in a log)."""

from dataclasses import dataclass, field

import pytest

from fmu_moda.batch import progress


@dataclass
class Outcome:
    status: str


@dataclass
class Result:
    """What the progress reads of a BatchResult."""

    outcomes: list = field(default_factory=list)
    cluster: str = "starting a local Dask cluster of 2 worker processes"
    dashboard: str | None = None

    def count(self, status):
        return sum(o.status == status for o in self.outcomes)


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def run_lines(total, skipped, seconds_per_case, dashboard=None):
    """The lines of a run of ``total`` cases, ``skipped`` of them done before,
    one case finishing every ``seconds_per_case``, the fourth failing."""
    clock, result = Clock(), Result(dashboard=dashboard)
    lines = progress._Lines(total, clock=clock)
    lines(result, "connecting")
    result.outcomes = [Outcome("skipped")] * skipped
    lines(result, "started")
    lines(result, "cluster")
    for k in range(total - skipped):
        clock.now += seconds_per_case
        result.outcomes = [*result.outcomes, Outcome("failed" if k == 3 else "done")]
        lines(result, "case")
    lines(result, "ended")


def test_plain_lines_at_each_tenth_and_at_the_end(capsys):
    run_lines(40, 0, 0.1)
    said = capsys.readouterr().err
    assert "\r" not in said and "\x1b" not in said
    lines = said.splitlines()
    assert lines[0] == "starting a local Dask cluster of 2 worker processes ..."
    assert lines[1] == "cases 0/40 (0 done, 0 failed, 0 skipped)"
    # Every 4 cases (a tenth of 40) but the last, whose line is the end's, with the time.
    assert len(lines) == 2 + 9 + 1
    assert lines[2] == "cases 4/40 (3 done, 1 failed, 0 skipped), 10 cases/s, about 4 s left"
    assert lines[-1] == "cases 40/40 (39 done, 1 failed, 0 skipped) in 4 s"


def test_a_slow_case_gets_a_line_every_ten_seconds(capsys):
    run_lines(1000, 0, 4.0)  # a tenth is 100 cases: 400 s; a line every 10 s instead
    lines = capsys.readouterr().err.splitlines()
    counted = [line for line in lines if line.startswith("cases ") and " left" in line]
    finished = [int(line.split()[1].split("/")[0]) for line in counted]
    # A line at the first case 10 s or more after the last one (every 3 cases,
    # 12 s), and at each hundredth case, which starts the 10 s again.
    assert {b - a for a, b in zip(finished, finished[1:])} <= {1, 2, 3}
    assert 1000 // 3 <= len(counted) <= 1000 // 3 + 9
    assert counted[0] == "cases 3/1000 (3 done, 0 failed, 0 skipped), 0.25 cases/s, about 66 min 28 s left"


def test_skipped_cases_do_not_count_in_the_rate(capsys):
    run_lines(20, 10, 1.0)
    lines = capsys.readouterr().err.splitlines()
    assert lines[1] == "cases 10/20 (0 done, 0 failed, 10 skipped)"
    assert lines[2] == "cases 12/20 (2 done, 0 failed, 10 skipped), 1 cases/s, about 8 s left"


def test_the_dashboard_is_said_where_there_is_one(capsys):
    run_lines(2, 0, 1.0, dashboard="http://127.0.0.1:8787/status")
    assert "Dask dashboard: http://127.0.0.1:8787/status" in capsys.readouterr().err.splitlines()


@pytest.mark.parametrize(("terminal", "kind"), [(True, progress._Bar), (False, progress._Lines)])
def test_a_bar_on_a_terminal_lines_elsewhere(monkeypatch, terminal, kind):
    monkeypatch.setattr("sys.stderr.isatty", lambda: terminal, raising=False)
    assert isinstance(progress.progress_bar(3), kind)
    assert isinstance(progress.progress_bar(3, terminal=not terminal), progress._Lines if terminal else progress._Bar)


def test_the_bar_says_the_cluster_before_it_draws(capsys):
    bar, result = progress._Bar(2), Result()
    bar(result, "connecting")
    assert capsys.readouterr().err == "starting a local Dask cluster of 2 worker processes ...\n"
    bar(result, "started")
    result.outcomes = [Outcome("done")]
    bar(result, "case")
    bar(result, "ended")
    assert "1 done, 0 failed, 0 skipped" in capsys.readouterr().err
