"""The windows of ε and α: the intervals over which the deduced ranks stay the same.

A run's c/o verdicts change at the breakpoints ε = 1/ratio (Eq. 9), its
stage 2 selections at the ΔCSEs compared with α (Eq. 15). The ε window is
the run's path interval, widened by further runs just past its ends while
the ranks stay; the α window needs no further run. :func:`result` gathers a
run and its windows into the
:class:`~fmu_moda.moda.engine_data.DeductionResult`. The windows as text
are :mod:`~fmu_moda.moda.intervals`.
"""

from __future__ import annotations

import bisect
import time
from dataclasses import replace

import numpy as np

from .engine_data import Bound, Criteria, DeductionResult, Window
from .stages import Candidates, Run, run_stages


class _Path:
    """The checked candidates of a run ordered by breakpoint, so that the
    ε window's steps past one breakpoint after another are a walk along a
    list, not a pass over every candidate at each step.

    ``passing`` holds the entries that pass the c/o check in the run, by
    increasing breakpoint; ``failing`` those that fail, by decreasing
    breakpoint. Among equal breakpoints the order is the trace's
    (a stable sort), so the first of them is the one a pass over the trace
    would find first. An entry is ``(iteration index, ranks as a tuple,
    candidate)``, as in :attr:`Run.checked`.
    """

    def __init__(self, run: Run):
        self.run = run
        entries = run.checked
        passing = [entry for entry in entries if entry[2].passed]
        failing = [entry for entry in entries if not entry[2].passed]
        passing.sort(key=lambda entry: entry[2].breakpoint)
        failing.sort(key=lambda entry: -entry[2].breakpoint)
        self.passing, self.failing = passing, failing
        self.passing_breakpoints = [entry[2].breakpoint for entry in passing]
        self.failing_breakpoints = [-entry[2].breakpoint for entry in failing]  # increasing, for bisect

    def first_passing_from(self, epsilon: float) -> int:
        """Index in ``passing`` of the first entry whose breakpoint is at least ``epsilon``."""
        return bisect.bisect_left(self.passing_breakpoints, epsilon)

    def first_failing_below(self, epsilon: float) -> int:
        """Index in ``failing`` of the first entry whose breakpoint is below ``epsilon``."""
        return bisect.bisect_right(self.failing_breakpoints, -epsilon)

    def high(self, start: int = 0):
        """The passing entry of smallest breakpoint from ``passing[start]`` on, or None."""
        return self.passing[start][2] if start < len(self.passing) else None

    def low(self, start: int = 0):
        """The failing entry of largest breakpoint from ``failing[start]`` on, or None."""
        return self.failing[start][2] if start < len(self.failing) else None


def _bound(candidate, engine: Candidates) -> Bound | None:
    """A window's end at a candidate's breakpoint, labelled by its ranks."""
    if candidate is None:
        return None
    return Bound(
        candidate.breakpoint,
        engine.label(candidate.ranks),
        float(np.max(candidate.ratios)),
        ranks=dict(candidate.ranks),
    )


def epsilon_path(run: Run, engine: Candidates) -> tuple[Bound | None, Bound | None]:
    """The interval of ε over which every c/o verdict of a run, and so its
    path, stays the same: a candidate passes for ε ≤ its breakpoint
    1/ratio (Eq. 9) and fails above it. The low end is the failed
    candidate of largest breakpoint, the high end the passing one of
    smallest breakpoint."""
    path = _Path(run)
    return _bound(path.low(), engine), _bound(path.high(), engine)


def _newly_failing(path: _Path, start: int, stop: int) -> set:
    """The candidates (ranks as tuples) of ``path.passing[start:stop]``: they
    pass in the run but fail the c/o check (Eq. 9) once ε exceeds their
    breakpoints."""
    return {key for _, key, _ in path.passing[start:stop]}


def _passes_change_nothing(path: _Path, engine: Candidates, newly: list) -> bool:
    """Whether the checked candidates ``newly`` (entries of ``path.failing``),
    passing the c/o check, leave every
    selection of the run as it was: in the forward order, each is in a
    stage 1 iteration whose selection passed with a smaller ρ (Eq. 10-11
    then select it again). In the reverse order a failed candidate had a
    smaller ρ than the selection (it was checked first), and in stage 2
    (with its c/o check) or an iteration that ended stage 1 with none
    passing (Eq. 12), one that passes changes the path."""
    if not newly:
        return True
    if engine.options.order != "forward":
        return False
    selections = path.run.selections
    for k, _, candidate in newly:
        selected = selections.get(k)  # None in stage 2, and where none passed
        if selected is None or not engine.rho(candidate.ranks) > selected.rho:
            return False
    return True


#: A run just past a breakpoint steps this far, relatively, beyond it.
STEP = 1e-9


def _epsilon_window(components, engine: Candidates, criteria: Criteria, run: Run) -> Window:
    """The interval of ε with the ranks of ``run``: its path interval,
    widened by running again just past each end while the ranks stay.

    Upwards, a candidate that passed but decided no iteration (not the
    smallest ρ of stage 1's passing candidates, nor stage 2's largest
    ΔCSE) changes nothing when it fails: every iteration selects what it
    selected, from the same candidates. Downwards, in the forward order, a
    failed candidate of stage 1 that passes with a larger ρ than its
    iteration's selection changes nothing either
    (:func:`_passes_change_nothing`). Such steps need no run; the path
    interval just extends to the next breakpoint, the next entry of the
    run's candidates ordered by breakpoint (:class:`_Path`), so that the
    steps of one run cost as much together as one pass over its candidates.
    """

    def upwards(current: Run):
        # The passing candidates below the index have failed; the edge is the
        # next one, and a run is needed only where a failing one decided an
        # iteration.
        path, index = _Path(current), 0
        edge = path.high()
        while edge is not None and edge.breakpoint < 1.0:
            epsilon = min(edge.breakpoint * (1 + STEP), 1.0)
            stop = path.first_passing_from(epsilon)
            if not _newly_failing(path, index, stop) & current.deciding:
                index, edge = stop, path.high(stop)
                continue
            current = run_stages(components, engine, replace(criteria, epsilon=epsilon), ceiling=run.ranks)
            engine.counters.window_runs += 1
            if current is None or current.ranks != run.ranks:  # None: it rose above them
                break
            path, index = _Path(current), 0
            edge = path.high()
        return edge

    def downwards(current: Run):
        path, index = _Path(current), 0
        edge = path.low()
        while edge is not None:
            epsilon = edge.breakpoint * (1 - STEP)
            stop = path.first_failing_below(epsilon)
            if _passes_change_nothing(path, engine, path.failing[index:stop]):
                index, edge = stop, path.low(stop)
                continue
            current = run_stages(components, engine, replace(criteria, epsilon=epsilon), ceiling=run.ranks)
            engine.counters.window_runs += 1
            if current is None or current.ranks != run.ranks:
                break
            path, index = _Path(current), 0
            edge = path.low()
        return edge

    window = Window("epsilon", criteria.epsilon, _bound(downwards(run), engine), _bound(upwards(run), engine))
    return _with_errors(window, engine)


def _with_errors(window: Window, engine: Candidates) -> Window:
    """The window's bounds with the estimated errors of their ratios, and its warnings."""
    bounds, warnings = [], []
    for bound in (window.low, window.high):
        if bound is None:
            bounds.append(None)
            continue
        error = engine.ratio_error(bound.ranks)
        bound = replace(bound, error=error)
        bounds.append(bound)
        if abs(window.value - bound.value) <= 0.05 * window.value:
            warnings.append(
                f"epsilon {window.value:g} is within 5 % of the breakpoint {bound.value:.4g} of the "
                f"{bound.candidate}: a slightly different epsilon changes the ranks"
            )
        if abs(bound.deciding - 1.0 / window.value) <= error:
            warnings.append(
                f"the largest sigma ratio {bound.deciding:.6g} of the {bound.candidate} is within its "
                f"estimated rounding error {error:.2g} of 1/epsilon: its verdict is uncertain"
            )
    return replace(window, low=bounds[0], high=bounds[1], warnings=tuple(warnings))


def _alpha_window(run: Run, engine: Candidates, alpha: float) -> Window:
    """The interval of α with the ranks of ``run``.

    Stage 1 does not depend on α. In stage 2, α above the smallest ΔCSE
    that was chosen stops earlier, and α at or below the ΔCSE that
    converged goes on: either way a rank differs, as ranks only rise. So
    the path interval is the window; no second run is needed.
    """
    low = high = None  # the deciding candidates; labelled once, at the end
    for iteration in run.trace:
        if iteration.stage != 2 or not iteration.candidates or iteration.candidates[0].delta_cse is None:
            continue
        best = max((c for c in iteration.candidates if c.delta_cse is not None), key=lambda c: c.delta_cse)
        if iteration.chosen is not None and (high is None or best.delta_cse < high.delta_cse):
            high = best
        elif iteration.chosen is None:
            low = best
    low, high = (
        None if c is None else Bound(c.delta_cse, engine.label(c.ranks), c.delta_cse, ranks=dict(c.ranks))
        for c in (low, high)
    )
    warnings = tuple(
        f"alpha {alpha:g} is within 5 % of the breakpoint {bound.value:.4g} (the change of the "
        f"CSEs by the {bound.candidate}): a slightly different alpha changes the ranks"
        for bound in (low, high)
        if bound is not None and abs(alpha - bound.value) <= 0.05 * alpha
    )
    return Window("alpha", alpha, low, high, warnings)


def result(run: Run, engine: Candidates, criteria: Criteria, components, **extra) -> DeductionResult:
    """The result of ``run``, with its windows; the counters are the run's
    own work (``engine.counters`` must hold only that when called)."""
    options = engine.options
    counters = replace(engine.counters)
    start = time.perf_counter()
    epsilon_window = _epsilon_window(components, engine, criteria, run) if options.co_check else None
    counters.window_runs = engine.counters.window_runs
    counters.seconds_windows = time.perf_counter() - start
    return DeductionResult(
        ranks=dict(run.ranks),
        model=engine.model(run.ranks),
        critical_eigenvalues=run.cses,
        stage1_ranks=run.stage1_ranks,
        trace=run.trace,
        counters=counters,
        criteria=criteria,
        options=options,
        epsilon_window=epsilon_window,
        alpha_window=_alpha_window(run, engine, criteria.alpha),
        **extra,
    )
