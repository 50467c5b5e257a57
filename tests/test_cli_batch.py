"""End-to-end tests of ``fmu-moda batch`` (the command line): a batch killed
with SIGKILL and run again, bad options and studies, a foreign OUTDIR."""

import json
import os
import signal
import subprocess
import sys
import time

from pathlib import Path

import junitparser
import pytest
import xmlschema

from batch_studies import GRID, study_file

pytestmark = pytest.mark.slow


def test_a_batch_killed_part_way_computes_exactly_the_missing_cases_again(project_copy):
    study_path = study_file(project_copy, """study: killed
workflow: quarter_car_tire_deflection.yaml
vary:
  Suspension.k_s: {from: 8000, to: 32000, num: 8, scale: log}
""")
    out = project_copy / "out"
    command = [sys.executable, "-m", "fmu_moda.cli", "batch", "--quiet", "--workers", "2", str(study_path),
               "-o", str(out)]
    batch = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and batch.poll() is None:
        if len(list((out / "cases").glob("[0-9a-f]*"))) >= 2:
            break
        time.sleep(0.05)
    os.kill(batch.pid, signal.SIGKILL)
    batch.wait()
    done_before = {p.name for p in (out / "cases").iterdir() if not p.name.startswith(".")}
    assert 2 <= len(done_before) < 8
    for case in done_before:  # what is there is whole
        json.loads((out / "cases" / case / "deduction.json").read_text())
    results = project_copy / "results.xml"
    rerun = subprocess.run(command + ["--json", "--junit", str(results)], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    statuses = {row["case"]: row["status"] for row in summary["cases"]}
    assert {case for case, status in statuses.items() if status == "skipped"} == done_before
    assert sum(status == "done" for status in statuses.values()) == 8 - len(done_before)
    assert not [p for p in (out / "cases").iterdir() if p.name.startswith(".")]  # no half-written case
    # --junit: one test suite per case, the skipped ones included.
    xmlschema.XMLSchema(Path(__file__).parent / "data" / "junit.xsd").validate(str(results))
    suites = {suite.name: suite for suite in junitparser.JUnitXml.fromfile(str(results))}
    assert {name.split(":")[0] for name in suites} == {f"case {case}" for case in statuses}
    assert all(suite.tests == 1 and suite.failures == suite.errors == 0 for suite in suites.values())


@pytest.mark.parametrize("arguments, message", [
    (["--workers", "0"], "--workers 0: give at least 1 worker process"),
    (["--task-timeout", "-1"], "--task-timeout -1: give the seconds an FMU may take"),
    (["--workers", "2", "--scheduler", "tcp://localhost:1"], "give one of the two"),
])
def test_bad_options_are_one_line_and_exit_2(project_copy, arguments, message):
    study_path = study_file(project_copy, GRID)
    done = subprocess.run([sys.executable, "-m", "fmu_moda.cli", "batch", *arguments, str(study_path), "-o",
                           str(project_copy / "out")], capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("fmu-moda: error: ") and message in line


def test_a_bad_study_is_one_line_exit_2_and_runs_nothing(project_copy):
    study_path = study_file(project_copy, "study: x\nworkflow: quarter_car_tire_deflection.yaml\nvary:\n"
                                          "  Suspension.k_z: [1, 2]\n")
    done = subprocess.run([sys.executable, "-m", "fmu_moda.cli", "batch", str(study_path), "-o",
                           str(project_copy / "out")], capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and "study.yaml:4: vary.Suspension.k_z: Suspension has no parameter" in \
        done.stderr
    assert not (project_copy / "out").exists()


def test_an_outdir_with_other_files_is_refused(project_copy):
    out = project_copy / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    done = subprocess.run([sys.executable, "-m", "fmu_moda.cli", "batch", str(study_file(project_copy, GRID)), "-o",
                           str(out)], capture_output=True, text=True)
    assert done.returncode == 2 and "holds files that fmu-moda's batch did not write" in done.stderr
    assert (out / "notes.txt").read_text() == "mine" and sorted(p.name for p in out.iterdir()) == ["notes.txt"]
