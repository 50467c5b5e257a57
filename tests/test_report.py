"""The report: gates and the human summary (the whole file is checked end to
end in test_cli_deduce.py)."""

from __future__ import annotations

import copy

import pytest

from fmu_moda.bundle.report import Gates, apply_gates, evaluate_gates, said_error, summary


def pair(output, complex_error, complex_at, magnitude_error, magnitude_at, metric="complex"):
    """A pair's entry of deduction.json's frequency_response_error."""
    found = {
        "complex": {"max_relative_error": complex_error, "frequency": complex_at},
        "magnitude": {"max_relative_error": magnitude_error, "frequency": magnitude_at},
    }
    return {"input": "u", "output": output, "metric": metric, **found[metric], **found}


ERRORS = [pair("y1", 0.05, 10.0, 0.03, 12.0), pair("y2", 0.12, 80.0, 0.02, 70.0)]


def test_no_gate_set_means_nothing_to_fail():
    assert evaluate_gates(Gates(), 3, ERRORS) == []


def test_frf_gate_takes_the_worst_pair_and_the_limit_itself_passes():
    assert evaluate_gates(Gates(max_frf_error=0.12), 3, ERRORS) == [
        {"gate": "max-frf-error", "limit": 0.12, "value": 0.12, "passed": True, "metric": "complex"}
    ]
    assert evaluate_gates(Gates(max_frf_error=0.1), 3, ERRORS)[0]["passed"] is False


def test_the_frf_gate_uses_the_chosen_metric():
    # The same pairs measured by magnitude (3 % and 2 %): a gate of 10 %
    # that the complex error (12 %) fails passes, and says its metric.
    by_magnitude = [pair("y1", 0.05, 10.0, 0.03, 12.0, "magnitude"), pair("y2", 0.12, 80.0, 0.02, 70.0, "magnitude")]
    assert evaluate_gates(Gates(max_frf_error=0.1), 3, ERRORS)[0]["passed"] is False
    assert evaluate_gates(Gates(max_frf_error=0.1), 3, by_magnitude) == [
        {"gate": "max-frf-error", "limit": 0.1, "value": 0.03, "passed": True, "metric": "magnitude"}
    ]


def test_applied_gates_replace_an_earlier_runs_and_keep_the_deductions_own():
    # A report an earlier run judged with --max-frf-error 0.1 and --max-rank 2
    # (both failed), its own epsilon: auto gate met.
    own = {"gate": "epsilon-auto", "limit": 0.2, "value": 0.12, "passed": True, "metric": "complex"}
    stored = {
        "system_rank": 3,
        "frequency_response_error": ERRORS,
        "gates": evaluate_gates(Gates(max_frf_error=0.1, max_rank=2), 3, ERRORS) + [own],
        "passed": False,
    }
    before = copy.deepcopy(stored)
    assert apply_gates(stored, Gates()) == {**stored, "gates": [own], "passed": True}
    assert apply_gates(stored, Gates(max_frf_error=0.12)) == {
        **stored,
        "gates": evaluate_gates(Gates(max_frf_error=0.12), 3, ERRORS) + [own],
        "passed": True,
    }
    assert apply_gates(stored, Gates(max_rank=2))["passed"] is False
    assert stored == before  # a new report; the stored one is not changed
    failed_own = {**stored, "gates": [{**own, "passed": False}]}
    assert apply_gates(failed_own, Gates(max_rank=5))["passed"] is False  # the deduction's own gate still counts


def test_a_stored_reports_non_finite_error_fails_the_frf_gate():
    # deduction.json writes an infinite error as "inf", and NaN as "nan" (strict JSON).
    for written in ("inf", "nan", float("inf"), float("nan")):
        (gate,) = evaluate_gates(Gates(max_frf_error=0.5), 1, [pair("y1", written, 1.0, 0.0, None), ERRORS[0]])
        assert gate["passed"] is False and gate["value"] == float("inf")


def test_an_exact_error_is_said_without_a_frequency():
    assert said_error(0.0, None) == "0 (exact)"
    assert said_error(0.0, 0.0999) == "0 (exact)"  # whatever frequency an old report gives
    assert said_error(0.1128, 83.07) == "11.28 % at 83.1 rad/s"
    assert said_error("inf") == said_error(float("inf")) == "inf"


def test_rank_gate():
    assert evaluate_gates(Gates(max_rank=3), 3, [])[0]["passed"] is True
    assert evaluate_gates(Gates(max_rank=2), 3, [])[0] == {"gate": "max-rank", "limit": 2, "value": 3, "passed": False}


def test_summary_lists_ranks_errors_gates_and_the_ssp_verdict():
    report = {
        "system": "two masses",
        "algorithm": "io-moda",
        "system_rank": 1,
        "criteria": {"froi": 100.0, "alpha": 0.1, "epsilon": 0.12, "epsilon_as_written": 0.12},
        "epsilon_window": {"name": "epsilon", "interval": [0.1001, 0.5], "warnings": ["near a breakpoint"]},
        "alpha_window": {"name": "alpha", "interval": [0.05, "inf"], "warnings": []},
        "epsilon_search": None,
        "ranks": {"Lower": 1, "Upper": 0},
        "full_model": {"ranks": {"Lower": 1, "Upper": 1}},
        "chosen_variants": {"Lower": {"fmu": "lib/LowerR1.fmu"}, "Upper": {"fmu": "lib/UpperR0.fmu"}},
        "frequency_response_error": ERRORS[:1] + [pair("y3", 0.0, None, 0.0, None)],
        "gates": evaluate_gates(Gates(max_rank=0, max_frf_error=0.1), 1, ERRORS[:1]),
        "bundle": {
            "ssp": "two_masses.ssp",
            "container": None,
            "ssp_simulation": {"fmpy_master": False, "reason": "a loop diverges"},
        },
    }
    lines = summary(report, "out/two").splitlines()
    assert lines[0] == ("two masses: IO-MODA deduced system rank 1 of 2 (FROI 100 rad/s, alpha 0.1, epsilon 0.12)")
    assert lines[1] == "  Lower  rank 1 of 1  lib/LowerR1.fmu"
    assert lines[3:6] == [
        "  same ranks for epsilon in (0.1001, 0.5]",
        "  warning: near a breakpoint",
        "  same ranks for alpha in (0.05, inf)",
    ]
    # Both metrics, the gates' first; an exact pair says so, with no frequency.
    assert lines[6] == (
        "  u -> y1: largest complex error over the FROI 5.00 % at 10 rad/s; magnitude 3.00 % at 12 rad/s"
    )
    assert lines[7] == "  u -> y3: largest complex error over the FROI 0 (exact); magnitude 0 (exact)"
    assert lines[8] == "  gate max-frf-error (complex error) <= 0.1: 0.05 passed"
    assert lines[9] == "  gate max-rank <= 0: 1 FAILED"
    assert lines[10] == "  two_masses.ssp does not simulate with fmpy's SSP master: a loop diverges"
    assert lines[-1] == "  bundle: out/two"


def test_the_epsilon_search_is_a_gate_of_its_own():
    from fmu_moda.bundle.report import epsilon_search_gate
    from fmu_moda.moda.engine_data import EpsilonRow, EpsilonSearch

    rows = (EpsilonRow(0.1, 1.0, {"A": 1}, 1, 0.2), EpsilonRow(0.0, 0.1, {"A": 2}, 2, 0.08))
    assert epsilon_search_gate(None) == []
    assert epsilon_search_gate(EpsilonSearch(0.1, rows, 1)) == [
        {"gate": "epsilon-auto", "limit": 0.1, "value": 0.08, "passed": True, "metric": "complex"}
    ]
    # Unmet: the best error found is reported, and the gate fails (exit 1).
    assert epsilon_search_gate(EpsilonSearch(0.01, rows, None), "magnitude") == [
        {"gate": "epsilon-auto", "limit": 0.01, "value": 0.08, "passed": False, "metric": "magnitude"}
    ]


def test_summary_lines_are_wrapped_at_spaces_and_keep_paths_whole():
    from fmu_moda.bundle.report import SUMMARY_WIDTH, _wrapped

    path = "/a/very/long/path/" + "x" * 120 + ".fmu"
    line = "  a note: " + " ".join(["word"] * 40) + " " + path
    wrapped = _wrapped(line).split("\n")
    assert " ".join(" ".join(wrapped).split()) == " ".join(line.split())  # nothing lost
    assert all(len(part) <= SUMMARY_WIDTH for part in wrapped if path not in part)
    assert path in wrapped[-1] and all(part.startswith("      ") for part in wrapped[1:])
    assert _wrapped("  short") == "  short"


@pytest.mark.parametrize(
    ("fmu", "workflow", "shown"),
    [
        ("../fmus/a.fmu", "workflows/w.yaml", "fmus/a.fmu"),
        ("a.fmu", "w.yaml", "a.fmu"),
        ("../fmus/a.fmu", "/p/workflows/w.yaml", "/p/fmus/a.fmu"),
        ("/abs/a.fmu", "workflows/w.yaml", "/abs/a.fmu"),
        ("a.fmu", None, "a.fmu"),
    ],
)
def test_an_fmu_is_shown_relative_to_where_the_command_runs(fmu, workflow, shown):
    from fmu_moda.bundle.report import _as_from_here

    assert _as_from_here(fmu, workflow) == shown
