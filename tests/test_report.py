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
        "criteria": {"froi": 100.0, "alpha": 0.1, "epsilon": 0.12},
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
    assert lines[3] == "  u -> y1: largest magnitude error over the FROI 5.00 % at 10 rad/s"
    assert lines[4] == "  gate max-rank <= 0: 1 FAILED"
    assert lines[5] == "  two_masses.ssp does not simulate with fmpy's SSP master: a loop diverges"
    assert lines[-1] == "  bundle: out/two"
