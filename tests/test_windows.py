"""Tests of the windows of epsilon and alpha (``fmu_moda.moda.windows``): their
ends are where the deduced ranks change, and the runs they skip or stop change
nothing. The paper's cases and their helpers are ``test_engine``'s."""

import pytest

from fmu_moda.moda.assembly import connect
from fmu_moda.moda.engine import deduce
from fmu_moda.moda.engine_data import ComponentVariants, Criteria, Options

from quarter_car_models import oscillator_chain
from test_engine import CASES, HEAD, TIRE, ranks_of, run


def random_chain(size: int, seed: int):
    """The components and a plain assembler of an oscillator chain."""
    variants, wiring = oscillator_chain(size, seed)
    components = [ComponentVariants(name, 1) for name in variants]
    return components, lambda ranks: connect({name: variants[name][ranks[name]] for name in variants}, wiring)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("order", ["forward", "reverse"])
@pytest.mark.parametrize("variant", ["paper", "stage 2 c/o check", "crossing candidate not kept"])
def test_the_epsilon_window_skips_no_run_that_would_change_it(monkeypatch, seed, order, variant):
    # Upwards, a step past a candidate that passed but decided nothing needs
    # no run; downwards, nor does one past a failed candidate of stage 1
    # that passes with a larger rho than its iteration's selection
    # (windows._epsilon_window). The oracle runs at every step: each failing
    # candidate counted as deciding, and every newly passing one as
    # changing a selection.
    import fmu_moda.moda.windows as windows_module

    options = {
        "paper": Options(order=order),
        "stage 2 c/o check": Options(order=order, stage2_co_check=True),
        "crossing candidate not kept": Options(order=order, keep_crossing_candidate=False),
    }[variant]
    components, assemble = random_chain(16, seed)
    runs = {"skipping": 0, "every step": 0}
    skipped = {"up": 0, "down": 0}
    original_failing, original_passes = windows_module._newly_failing, windows_module._passes_change_nothing

    def passes_counted(path, engine, newly):
        unchanged = original_passes(path, engine, newly)
        skipped["down"] += bool(newly) and unchanged
        return unchanged

    for epsilon in (0.02, 0.12, 0.5):
        criteria = Criteria(froi=30.0, alpha=0.1, epsilon=epsilon)
        with monkeypatch.context() as patch:
            patch.setattr(windows_module, "_passes_change_nothing", passes_counted)
            skipping = deduce(components, assemble, criteria, options)
        with monkeypatch.context() as patch:
            patch.setattr(
                windows_module,
                "_newly_failing",
                lambda path, start, stop: original_failing(path, start, stop) | path.run.deciding,
            )
            patch.setattr(windows_module, "_passes_change_nothing", lambda path, engine, newly: not newly)
            every_step = deduce(components, assemble, criteria, options)
        assert skipping.to_dict()["epsilon_window"] == every_step.to_dict()["epsilon_window"]
        assert skipping.ranks == every_step.ranks
        runs["skipping"] += skipping.counters.window_runs
        runs["every step"] += every_step.counters.window_runs
    assert runs["skipping"] <= runs["every step"]
    if order == "forward":  # there the passing candidates that are not the smallest rho are skipped
        assert runs["skipping"] < runs["every step"] and skipped["down"] > 0
    else:  # a failed candidate was checked before the selection: it had a smaller rho
        assert skipped["down"] == 0


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("order", ["forward", "reverse"])
def test_a_window_run_that_rises_above_the_ranks_stops_with_the_same_window(monkeypatch, seed, order):
    # A run of the ε window stops once its baseline rises above the ranks
    # it is to confirm (ranks only rise). The oracle runs each to its end.
    import fmu_moda.moda.windows as windows_module

    components, assemble = random_chain(16, seed)
    counted = {"stopping": 0, "to the end": 0, "stopped": 0}
    original = windows_module.run_stages

    def run_counting_stops(*arguments, **keywords):
        run = original(*arguments, **keywords)
        counted["stopped"] += run is None
        return run

    for epsilon in (0.02, 0.12, 0.5):
        criteria = Criteria(froi=30.0, alpha=0.1, epsilon=epsilon)
        with monkeypatch.context() as patch:
            patch.setattr(windows_module, "run_stages", run_counting_stops)
            stopping = deduce(components, counting(assemble, counted, "stopping"), criteria, Options(order=order))
        with monkeypatch.context() as patch:
            patch.setattr(
                windows_module,
                "run_stages",
                lambda *arguments, ceiling=None, certify=False: original(*arguments, certify=certify),
            )
            to_the_end = deduce(components, counting(assemble, counted, "to the end"), criteria, Options(order=order))
        assert stopping.to_dict()["epsilon_window"] == to_the_end.to_dict()["epsilon_window"]
        assert stopping.ranks == to_the_end.ranks
        assert stopping.counters.window_runs == to_the_end.counters.window_runs
    assert counted["stopped"] > 0  # the test exercises the stop
    assert counted["stopping"] < counted["to the end"]


def counting(assemble, counted, key):
    """``assemble``, counting its calls in ``counted[key]``."""

    def counted_assemble(ranks):
        counted[key] += 1
        return assemble(ranks)

    return counted_assemble


# --------------------------------------------------------------------------- windows of epsilon and alpha


def test_epsilon_windows_of_the_paper_cases_are_its_breakpoints():
    # The tire-deflection result holds above the Seat candidate's breakpoint
    # 1/9.986 = 0.1001 (iteration 3); the head-acceleration result below
    # 1/8.075 = 0.1238. Four digits, as the report gives them.
    tire, head = run(TIRE).epsilon_window, run(HEAD).epsilon_window
    assert f"{tire.low.value:.4g}" == "0.1001" and "Seat=1, LowerBody=0" in tire.low.candidate
    assert tire.low.value == pytest.approx(1 / tire.low.deciding, rel=1e-15)
    assert f"{head.high.value:.4g}" == "0.1238"
    # 0.12 lies within 5 % of 0.1238: the report warns.
    assert any("within 5 %" in warning for warning in head.warnings)
    assert not tire.warnings


@pytest.mark.parametrize("case", CASES)
def test_the_ranks_change_just_outside_each_end_of_the_epsilon_window_and_not_inside(case):
    outputs, criteria, expected = CASES[case]
    window = run(outputs, criteria).epsilon_window
    low, high = window.interval
    # The ends are float64's breakpoints, known to their recorded errors
    # (the high ends' at most 3e-12 relative here); at an end itself the
    # deduction's verdict is decided in extended precision, which may fall
    # on either side of it, so the closed end is tested 1e-9 inside.
    assert window.high is None or window.high.error < 1e-9 * window.high.deciding
    for inside in (low * (1 + 1e-6) if low else high / 1e3, high * (1 - 1e-9)):
        assert ranks_of(run(outputs, Criteria(criteria.froi, criteria.alpha, inside))) == expected
    if window.low:
        assert ranks_of(run(outputs, Criteria(criteria.froi, criteria.alpha, low * (1 - 1e-6)))) != expected
    if window.high and high * (1 + 1e-6) <= 1:
        assert ranks_of(run(outputs, Criteria(criteria.froi, criteria.alpha, high * (1 + 1e-6)))) != expected


@pytest.mark.parametrize("case", CASES)
def test_the_ranks_change_just_outside_the_alpha_window_and_not_inside(case):
    outputs, criteria, expected = CASES[case]
    window = run(outputs, criteria).alpha_window
    low, high = window.interval
    for inside in (low * (1 + 1e-9) if low else 1e-6, min(high, 10.0)):
        assert ranks_of(run(outputs, Criteria(criteria.froi, inside, criteria.epsilon))) == expected
    if window.low:
        assert ranks_of(run(outputs, Criteria(criteria.froi, low, criteria.epsilon))) != expected
    if window.high:
        assert ranks_of(run(outputs, Criteria(criteria.froi, high * (1 + 1e-9), criteria.epsilon))) != expected


def test_the_ratio_errors_at_the_window_ends_are_estimated():
    window = run(TIRE).epsilon_window
    # The Seat candidate's ratio 9.986 is computed to about 1e-12 relative
    # (see test_controllability); its estimate is positive and that small.
    assert 0 < window.low.error < 1e-9 * window.low.deciding


def test_the_tire_deflection_window_is_open_at_1():
    assert run(TIRE).epsilon_window.describe() == "epsilon 0.12 in (0.1001, 1)"


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("epsilon", [0.02, 0.12])
def test_the_breakpoints_in_order_give_the_ends_a_pass_over_every_candidate_gives(seed, epsilon):
    # windows._Path sorts a run's checked candidates by breakpoint once, and
    # the window's steps walk it: at every threshold its next entries are
    # the candidates a pass over the whole trace finds (the first of equal
    # breakpoints in the trace's order).
    from fmu_moda.moda.engine_data import Counters
    from fmu_moda.moda.stages import Candidates, run_stages
    from fmu_moda.moda.windows import _Path

    components, assemble = random_chain(16, seed)
    engine = Candidates(assemble, 30.0, Options(), Counters())
    run = run_stages(components, engine, Criteria(froi=30.0, alpha=0.1, epsilon=epsilon))
    path = _Path(run)
    breakpoints = sorted({candidate.breakpoint for _, _, candidate in run.checked})
    assert breakpoints, "the run checks candidates"
    for threshold in [0.0] + breakpoints + [b * (1 + 1e-9) for b in breakpoints]:
        passing = [c for _, _, c in run.checked if c.passed and c.breakpoint >= threshold]
        failing = [c for _, _, c in run.checked if not c.passed and c.breakpoint < threshold]
        high = min(passing, key=lambda c: c.breakpoint) if passing else None
        low = max(failing, key=lambda c: c.breakpoint) if failing else None
        assert path.high(path.first_passing_from(threshold)) is high
        if threshold:
            assert path.low(path.first_failing_below(threshold)) is low
