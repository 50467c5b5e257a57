"""Dask's own log lines during a batch: critical ones only, unless asked for."""

import logging

import pytest

import fmu_moda.batch.run as batch


@pytest.mark.parametrize("dask_logs, level", [(False, logging.CRITICAL), (True, logging.WARNING)])
def test_dask_logs_are_critical_only_unless_asked_for(monkeypatch, dask_logs, level):
    # Defect: batch printed Dask's port warning and 72 lines of scheduler
    # errors when a worker died, whose case's reason says it in one line.
    seen = {}

    def run(*arguments):
        seen["client"] = logging.getLogger("distributed").level
        seen["cluster"] = arguments[-2]  # LocalCluster's silence_logs
        return "result"

    monkeypatch.setattr(batch, "_run_study", run)
    before = logging.getLogger("distributed").level
    assert batch.run_study(None, "out", dask_logs=dask_logs) == "result"
    assert seen == {"client": level, "cluster": level}
    assert logging.getLogger("distributed").level == before  # put back after the run


@pytest.mark.parametrize("option", ["--verbose", "-v"])
def test_batch_verbose_asks_for_them(option):
    from fmu_moda.cli import build_parser

    assert build_parser().parse_args(["batch", "s.yaml", option]).verbose
    assert not build_parser().parse_args(["batch", "s.yaml"]).verbose
