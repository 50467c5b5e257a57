"""The gates of ``fmu-moda batch`` on a resumed study folder (the command
line): the gates given now judge every case, the cases computed before as
the cases computed now, so a resumed folder gives what a fresh one gives with
the same gates: the exit code, results.csv, study.json and the JUnit.

The study: the head acceleration at two main-spring stiffnesses, the seat's
at 35 566 N/m. At k_s = 5000 N/m the deduced system rank is 5 and the
largest complex FRF error 22 %; at k_s = 15 811 N/m the rank is 4 and the
error 255 % (the numbers of the shipped study's grid at these points), so
``--max-rank 4`` and ``--max-frf-error 0.3`` each fail one case and pass the
other, and ``--max-frf-error 0.01`` fails both.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys

import pytest

from batch_studies import study_file
from junit_checks import cases_of, read_junit

pytestmark = pytest.mark.slow

STUDY = """study: head acceleration at two main-spring stiffnesses
workflow: quarter_car_head_acceleration.yaml
vary:
  Suspension.k_s: [5000, 15811.388300841894]
  Seat.k_e: [35565.58820077846]
"""
#: The gates of the runs, by a name for each.
GATES = {
    "none": [],
    "frf 0.01": ["--max-frf-error", "0.01"],
    "frf 0.3": ["--max-frf-error", "0.3"],
    "rank 4": ["--max-rank", "4"],
}
#: What a resumed folder reports other than a fresh one: its cases are "skipped", in 0 s.
RUN_COLUMNS = ("status", "seconds")


@pytest.fixture(scope="module")
def folder(project, tmp_path_factory):
    """The workflows, FMUs and a linearisation cache of this module's own."""
    root = tmp_path_factory.mktemp("batch-gates")
    shutil.copytree(project / "workflows", root / "workflows")
    shutil.copytree(project / "fmus", root / "fmus")
    study_file(root, STUDY)
    return root


def batch(folder, outdir, gates: str) -> dict:
    """``fmu-moda batch`` with the gates ``gates`` into ``outdir``: its exit
    code, results.csv's rows, study.json, and the JUnit file's path."""
    junit = outdir.with_suffix(".xml")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "fmu_moda.cli",
            "batch",
            str(folder / "workflows" / "study.yaml"),
            "-o",
            str(outdir),
            "--workers",
            "1",
            "--no-figures",
            "--quiet",
            "--junit",
            str(junit),
            *GATES[gates],
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "FMU_MODA_CACHE": str(folder / "cache")},
        timeout=600,
    )
    assert done.returncode in (0, 1), done.stderr
    with open(outdir / "results.csv", newline="") as rows:
        results = list(csv.DictReader(rows))
    return {
        "code": done.returncode,
        "results": results,
        "study": json.loads((outdir / "study.json").read_text()),
        "junit": junit,
    }


@pytest.fixture(scope="module")
def fresh(folder):
    """A run of each set of gates in a new folder, once for the module: its
    outputs, and the folder (copied before a test resumes it)."""
    made = {}

    def run(gates: str):
        if gates not in made:
            outdir = folder / f"fresh {gates}"
            made[gates] = batch(folder, outdir, gates), outdir
        return made[gates]

    return run


def without_run_columns(rows: list[dict]) -> list[dict]:
    return [{key: value for key, value in row.items() if key not in RUN_COLUMNS} for row in rows]


def suites(junit) -> dict:
    """Each suite's counts and properties, as junitparser reads them (the timings aside)."""
    return {
        suite.name: (suite.tests, suite.failures, suite.errors, {p.name: p.value for p in suite.properties()})
        for suite in read_junit(junit)
    }


@pytest.mark.parametrize(
    "before, now",
    [
        ("none", "frf 0.01"),  # computed without gates, judged with one: every case fails now
        ("rank 4", "none"),  # computed with a gate that failed a case, judged without: all pass
        ("frf 0.3", "rank 4"),  # one gate for another: each fails a different case
    ],
)
def test_a_resumed_folder_is_judged_by_the_gates_given_now_as_a_fresh_one(folder, fresh, before, now):
    earlier, computed = fresh(before)
    resumed_folder = folder / f"{before} then {now}"
    shutil.copytree(computed, resumed_folder)
    resumed = batch(folder, resumed_folder, now)
    expected, _ = fresh(now)

    assert [row["status"] for row in resumed["results"]] == ["skipped", "skipped"]  # nothing computed again
    assert [row["status"] for row in expected["results"]] == ["done", "done"]
    assert resumed["code"] == expected["code"]
    assert without_run_columns(resumed["results"]) == without_run_columns(expected["results"])
    study, fresh_study = resumed["study"], expected["study"]
    assert study["complete"] and study["study"] == fresh_study["study"]
    assert without_run_columns(study["cases"]) == without_run_columns(fresh_study["cases"])
    assert cases_of(resumed["junit"]) == cases_of(expected["junit"])
    assert suites(resumed["junit"]) == suites(expected["junit"])
    # The verdicts themselves, as the study's numbers above make them.
    passed = {
        "none": ["true", "true"],
        "frf 0.01": ["false", "false"],
        "frf 0.3": ["true", "false"],
        "rank 4": ["false", "true"],
    }
    assert [row["passed"] for row in resumed["results"]] == passed[now]
    assert resumed["code"] == (0 if passed[now] == ["true", "true"] else 1)
    assert earlier["code"] == (0 if passed[before] == ["true", "true"] else 1)
    # The JUnit has the gate's test cases of now, and none of before.
    names = {name for _, _, name in cases_of(resumed["junit"])}
    gate_names = {"none": set(), "frf 0.01": {"max-frf-error"}, "frf 0.3": {"max-frf-error"}, "rank 4": {"max-rank"}}
    assert {name.split(":")[0] for name in names} == {"deduction"} | gate_names[now]
    # A case's folder keeps what was measured, without the gates of the run that computed it.
    for row in resumed["results"]:
        report = json.loads((resumed_folder / "cases" / row["case"] / "deduction.json").read_text())
        assert report["gates"] == [] and report["passed"] is True
