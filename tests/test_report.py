"""The report: gates and the human summary (the whole file is checked end to
end in test_cli_deduce.py)."""

from __future__ import annotations

from fmu_moda.report import Gates, evaluate_gates, summary

ERRORS = [{"input": "u", "output": "y1", "max_relative_error": 0.05, "frequency": 10.0},
          {"input": "u", "output": "y2", "max_relative_error": 0.12, "frequency": 80.0}]


def test_no_gate_set_means_nothing_to_fail():
    assert evaluate_gates(Gates(), 3, ERRORS) == []


def test_frf_gate_takes_the_worst_pair_and_the_limit_itself_passes():
    assert evaluate_gates(Gates(max_frf_error=0.12), 3, ERRORS) == [
        {"gate": "max-frf-error", "limit": 0.12, "value": 0.12, "passed": True}]
    assert evaluate_gates(Gates(max_frf_error=0.1), 3, ERRORS)[0]["passed"] is False


def test_rank_gate():
    assert evaluate_gates(Gates(max_rank=3), 3, [])[0]["passed"] is True
    assert evaluate_gates(Gates(max_rank=2), 3, [])[0] == {"gate": "max-rank", "limit": 2, "value": 3,
                                                           "passed": False}


def test_summary_lists_ranks_errors_gates_and_the_ssp_verdict():
    report = {
        "system": "two masses", "algorithm": "io-moda", "system_rank": 1,
        "criteria": {"froi": 100.0, "alpha": 0.1, "epsilon": 0.12, "epsilon_as_written": 0.12},
        "epsilon_window": {"name": "epsilon", "interval": [0.1001, 0.5], "warnings": ["near a breakpoint"]},
        "alpha_window": {"name": "alpha", "interval": [0.05, "inf"], "warnings": []},
        "epsilon_search": None,
        "ranks": {"Lower": 1, "Upper": 0},
        "full_model": {"ranks": {"Lower": 1, "Upper": 1}},
        "chosen_variants": {"Lower": {"fmu": "lib/LowerR1.fmu"}, "Upper": {"fmu": "lib/UpperR0.fmu"}},
        "frequency_response_error": ERRORS[:1],
        "gates": evaluate_gates(Gates(max_rank=0), 1, ERRORS[:1]),
        "bundle": {"ssp": "two_masses.ssp", "container": None,
                   "ssp_simulation": {"fmpy_master": False, "reason": "a loop diverges"}},
    }
    lines = summary(report, "out/two").splitlines()
    assert lines[0] == ("two masses: IO-MODA deduced system rank 1 of 2 (FROI 100 rad/s, alpha 0.1, "
                        "epsilon 0.12)")
    assert lines[1] == "  Lower  rank 1 of 1  lib/LowerR1.fmu"
    assert lines[3:6] == ["  same ranks for epsilon in (0.1001, 0.5]", "  warning: near a breakpoint",
                          "  same ranks for alpha in (0.05, inf)"]
    assert lines[6] == "  u -> y1: largest magnitude error over the FROI 5.00 % at 10 rad/s"
    assert lines[7] == "  gate max-rank <= 0: 1 FAILED"
    assert lines[8] == "  two_masses.ssp does not simulate with fmpy's SSP master: a loop diverges"
    assert lines[-1] == "  bundle: out/two"


def test_the_epsilon_search_is_a_gate_of_its_own():
    from fmu_moda.engine import EpsilonRow, EpsilonSearch
    from fmu_moda.report import epsilon_search_gate

    rows = (EpsilonRow(0.1, 1.0, {"A": 1}, 1, 0.2), EpsilonRow(0.0, 0.1, {"A": 2}, 2, 0.08))
    assert epsilon_search_gate(None) == []
    assert epsilon_search_gate(EpsilonSearch(0.1, rows, 1)) == [
        {"gate": "epsilon-auto", "limit": 0.1, "value": 0.08, "passed": True}]
    # Unmet: the best error found is reported, and the gate fails (exit 1).
    assert epsilon_search_gate(EpsilonSearch(0.01, rows, None)) == [
        {"gate": "epsilon-auto", "limit": 0.01, "value": 0.08, "passed": False}]
