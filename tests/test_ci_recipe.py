"""The CI recipe of ``docs/ci.md``: the GitHub Actions job and the GitLab CI
job run the same commands, and those commands, run as written in a fresh
copy of the project and a virtual environment of its own, give what the
jobs' upload and test report pick up."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import junitparser
import pytest
import xmlschema
import yaml

pytestmark = pytest.mark.slow  # installs the project and runs the command line

REPOSITORY = Path(__file__).resolve().parents[1]
RECIPE = REPOSITORY / "docs" / "ci.md"


def _jobs() -> tuple[dict, dict]:
    github, gitlab = (yaml.safe_load(block) for block in re.findall(r"```yaml\n(.*?)```", RECIPE.read_text(), re.S))
    return github, gitlab


def test_both_jobs_install_deduce_with_the_gates_keep_the_bundle_and_publish_the_junit():
    github, gitlab = _jobs()
    steps = github["jobs"]["deduce"]["steps"]
    commands = [step["run"] for step in steps if "run" in step]
    assert commands == gitlab["deduce"]["script"]
    install, deduce = commands
    assert install == "python -m pip install ."
    assert deduce.startswith("fmu-moda deduce ") and "--junit results.xml" in deduce and "--max-frf-error" in deduce
    uses = {step["uses"].split("@")[0]: step for step in steps if "uses" in step}
    assert uses["actions/upload-artifact"]["with"]["path"] == "out/tire_deflection"
    assert uses["actions/upload-artifact"]["if"] == uses["mikepenz/action-junit-report"]["if"] == "always()"
    assert uses["mikepenz/action-junit-report"]["with"]["report_paths"] == "results.xml"
    artifacts = gitlab["deduce"]["artifacts"]
    assert artifacts["when"] == "always" and artifacts["reports"]["junit"] == "results.xml"
    assert artifacts["paths"] == ["out/tire_deflection", "results.xml"]


def test_the_jobs_commands_run_as_written(project, tmp_path):
    github, gitlab = _jobs()
    commands = gitlab["deduce"]["script"]
    # A fresh copy of the project, with the example FMUs of this session
    # already built (so the job's first run does not build them again).
    clone = tmp_path / "clone"
    clone.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", ".venv", "out", ".git", "*.fmu")
    for name in ("pyproject.toml", "README.md", "fmu_moda", "workflows", "docs"):
        source = REPOSITORY / name
        (
            shutil.copytree(source, clone / name, ignore=ignore)
            if source.is_dir()
            else shutil.copy2(source, clone / name)
        )
    shutil.copytree(project / "fmus", clone / "fmus")
    # Its own virtual environment, which finds the installed dependencies
    # through a .pth file: `pip install .` then installs fmu-moda alone.
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    environment = {
        **os.environ,
        "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}",
        "VIRTUAL_ENV": str(venv),
        "PYTHONPATH": "",
    }
    for command in commands:
        done = subprocess.run(["bash", "-c", command], cwd=clone, env=environment, capture_output=True, text=True)
        assert done.returncode == 0, (command, done.stdout[-2000:], done.stderr[-2000:])
    assert (venv / "bin" / "fmu-moda").exists()  # the job's fmu-moda is the one it installed

    # What the upload and the test report pick up.
    for path in gitlab["deduce"]["artifacts"]["paths"]:
        assert (clone / path).exists(), path
    bundle = clone / "out" / "tire_deflection"
    report = json.loads((bundle / "deduction.json").read_text())
    assert report["passed"] and list(report["ranks"].values()) == [1, 1, 0, 0, 0]
    assert (bundle / "report.html").stat().st_size > 100_000  # the page with its figures
    results = clone / "results.xml"
    xmlschema.XMLSchema(Path(__file__).parent / "data" / "junit.xsd").validate(str(results))
    (suite,) = junitparser.JUnitXml.fromfile(str(results))
    assert suite.name == "quarter_car_tire_deflection"
    assert sorted(case.name for case in suite) == ["deduction", "max-frf-error: road_velocity -> tire_deflection"]
    assert suite.failures == suite.errors == 0
