"""End-to-end: every JSON document the commands write, in files and on
stdout, says what it is in one style, ``"schema": "fmu-moda.<kind>"`` and a
whole ``"schema_version"`` (docs/outputs.md lists them)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from fmu_moda import provenance

from batch_studies import study_file

pytestmark = pytest.mark.slow

TAG = re.compile(r"fmu-moda\.[a-z]+(-[a-z]+)*")
#: The kind of each JSON file, by its name.
KINDS = {
    "deduction.json": "fmu-moda.deduction",
    "model.json": "fmu-moda.model",
    ".fmu-moda-bundle.json": "fmu-moda.bundle-manifest",
    "study.json": "fmu-moda.study",
    "failure.json": "fmu-moda.failure",
    ".fmu-moda-study.json": "fmu-moda.study-manifest",
    "linear.json": "fmu-moda.linear-model",
}


def fmu_moda(*arguments) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fmu_moda.cli", *map(str, arguments)], capture_output=True, text=True)


def tag(document) -> tuple[str, int]:
    assert isinstance(document, dict), type(document)
    schema, version = document.get("schema"), document.get("schema_version")
    assert isinstance(schema, str) and TAG.fullmatch(schema), schema
    assert isinstance(version, int) and not isinstance(version, bool) and version >= 1, version
    return schema, version


def test_every_json_document_of_deduce_batch_and_linearize_has_the_one_tag_style(project_copy):
    workflows, out = project_copy / "workflows", project_copy / "out"
    deduced = fmu_moda(
        "deduce",
        workflows / "quarter_car_tire_deflection.yaml",
        workflows / "fig1_rigid_coupling.yaml",
        "-o",
        out / "bundles",
        "--no-figures",
        "--json",
    )
    assert deduced.returncode == 0, deduced.stderr
    # A study with a case that fails (a negative stiffness: an unstable system) for its failure.json.
    study = study_file(
        project_copy,
        "study: tags\nworkflow: quarter_car_tire_deflection.yaml\nvary:\n  Suspension.k_s: [15555, -15555]\n",
    )
    batch = fmu_moda("batch", study, "-o", out / "study", "--workers", "1", "--bundles", "--no-figures", "--json")
    assert batch.returncode == 3 and "A is not Hurwitz" in batch.stderr, batch.stderr
    linearized = fmu_moda(
        "linearize", project_copy / "fmus" / "fig1" / "OscillatorR1.fmu", "--format", "json", "-o", out / "linear.json"
    )
    assert linearized.returncode == 0, linearized.stderr

    files = sorted(out.rglob("*.json"))  # the manifests' dot names too
    found = {}
    for path in files:
        found.setdefault(path.name, set()).add(tag(json.loads(path.read_text())))
    assert found == {name: {(kind, 1)} for name, kind in KINDS.items()}
    # And on stdout: deduce --json of several workflows, and batch --json.
    several = json.loads(deduced.stdout)
    assert tag(several) == ("fmu-moda.deductions", 1)
    assert [tag(report) for report in several["deductions"]] == [("fmu-moda.deduction", 1)] * 2
    assert tag(json.loads(batch.stdout)) == ("fmu-moda.study", 1)
    one = fmu_moda(
        "deduce", workflows / "quarter_car_tire_deflection.yaml", "-o", out / "one", "--no-figures", "--json"
    )
    assert one.returncode == 0 and tag(json.loads(one.stdout)) == ("fmu-moda.deduction", 1)

    # A study folder whose signed list has no tag (as fmu-moda wrote it
    # before) is resumed like any other, and its list tagged again.
    listed = out / "study" / ".fmu-moda-study.json"
    provenance.write_signed(listed, provenance.read_signed(listed))
    assert "schema" not in json.loads(listed.read_text())
    again = fmu_moda("batch", study, "-o", out / "study", "--workers", "1", "--bundles", "--no-figures", "--json")
    # Not refused; and its failed case, kept from the first run, fails this one as it did that one.
    assert again.returncode == 3 and "not a study folder" not in again.stderr, again.stderr
    assert "failed: failed in an earlier run: " in again.stderr and "A is not Hurwitz" in again.stderr
    assert json.loads(again.stdout)["counts"]["done"] == 0  # nothing computed again
    assert tag(json.loads(listed.read_text())) == ("fmu-moda.study-manifest", 1)
