"""Tests of the public API: the names of ``fmu_moda`` itself, ``help(fmu_moda)``,
a quick import, and a deduction from Python that prints nothing."""

import inspect
import json
import os
import pydoc
import subprocess
import sys
from pathlib import Path

import pytest

import fmu_moda
from fmu_moda import blas_threads

ROOT = Path(__file__).resolve().parent.parent
FUNCTIONS = ["load_workflow", "deduce_workflow", "write_bundle", "load_model", "linearize", "load_study", "run_study"]
CLASSES = ["WorkflowSpec", "Deduction", "LinearModel", "Study", "UserError"]


def test_all_lists_the_functions_and_classes_a_user_needs():
    assert set(fmu_moda.__all__) == {"__version__", *FUNCTIONS, *CLASSES}
    for name in FUNCTIONS:
        assert inspect.isfunction(getattr(fmu_moda, name)), name
    for name in CLASSES:
        assert inspect.isclass(getattr(fmu_moda, name)), name
    assert fmu_moda.load_workflow is __import__("fmu_moda.workflow.loader", fromlist=["x"]).load_workflow
    with pytest.raises(AttributeError, match="no attribute 'deduce'"):
        fmu_moda.__getattr__("deduce")


@pytest.mark.parametrize("name", FUNCTIONS)
def test_each_function_has_a_numpydoc_docstring_with_an_example(name):
    doc = inspect.getdoc(getattr(fmu_moda, name))
    for section in ("Parameters\n----------", "Returns\n-------", "Examples\n--------"):
        assert section in doc, (name, section)
    assert f"fmu_moda.{name}(" in doc  # the example calls it by its public name


def test_help_shows_the_api_and_the_pipeline():
    text = pydoc.render_doc(fmu_moda, renderer=pydoc.plaintext)
    for name in FUNCTIONS + CLASSES:
        assert name in text, name
    for stage in ("workflow", "moda", "pipeline", "bundle", "batch"):
        assert f"\n    {stage}\n" in text, stage


def test_import_fmu_moda_loads_none_of_the_numerics():
    # The command line imports the package first; its help and its errors
    # on bad arguments must not wait for numpy, scipy or fmpy.
    script = "import sys, fmu_moda; print(sorted(m for m in ('numpy', 'scipy', 'fmpy', 'control') if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


@pytest.mark.slow
def test_a_deduction_from_python_prints_nothing_and_logs_its_progress(tmp_path):
    # The README's main job, through the API in a fresh interpreter: stderr
    # stays empty; the lines the command line prints are log records.
    script = f"""
import json, logging
import fmu_moda
records = []
class Keep(logging.Handler):
    def emit(self, record):
        records.append((record.name, record.levelname, record.getMessage()))
logging.getLogger("fmu_moda").addHandler(Keep())
logging.getLogger("fmu_moda").setLevel(logging.INFO)
deduction = fmu_moda.deduce_workflow("workflows/quarter_car_tire_deflection.yaml")
bundle = fmu_moda.write_bundle(deduction, {str(tmp_path / "bundle")!r}, draw_figures=False)
print(json.dumps({{"ranks": deduction.ranks, "passed": bundle.passed, "records": records}}))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    said = json.loads(done.stdout)
    assert said["ranks"] == {"Tire": 1, "Suspension": 1, "Seat": 0, "LowerBody": 0, "UpperBody": 0}
    assert said["passed"]
    lines = [message for _, _, message in said["records"]]
    assert any(line.startswith("deduced ranks Tire=1 Suspension=1") for line in lines), lines
    assert any(line.startswith("wrote ") and line.endswith(".ssp") for line in lines), lines
    assert {name for name, _, _ in said["records"]} >= {"fmu_moda.pipeline.deduction", "fmu_moda.bundle.writer"}


#: A Python caller of the library, its BLAS at two threads: what the pools
#: hold inside deduce_workflow and write_bundle (read as they report progress),
#: after each returns, after one raises, and inside where the environment
#: names a thread count of its own.
BLAS_CALLER = """
import json, os, sys
import numpy, scipy.linalg  # a caller that computes itself: its BLAS is loaded
from threadpoolctl import threadpool_info, threadpool_limits
import fmu_moda

def threads():
    return sorted({pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"})

seen = {"deduce": [], "bundle": [], "asked": []}
with threadpool_limits(limits=2, user_api="blas"):  # the caller's own setting
    before = threads()
    deduction = fmu_moda.deduce_workflow(
        "workflows/quarter_car_tire_deflection.yaml", progress=lambda line: seen["deduce"].append(threads())
    )
    after_deduce = threads()
    fmu_moda.write_bundle(
        deduction, sys.argv[1], draw_figures=False, progress=lambda line: seen["bundle"].append(threads())
    )
    after_bundle = threads()
    try:
        fmu_moda.deduce_workflow("workflows/no_such_workflow.yaml", progress=lambda line: None)
    except fmu_moda.UserError:
        after_error = threads()
    os.environ["OPENBLAS_NUM_THREADS"] = "2"  # as the command, a number the environment names is kept
    fmu_moda.deduce_workflow(
        "workflows/quarter_car_tire_deflection.yaml", progress=lambda line: seen["asked"].append(threads())
    )
print(json.dumps({"before": before, "seen": seen, "after": [after_deduce, after_bundle, after_error]}))
"""


@pytest.mark.slow
def test_the_library_computes_with_one_blas_thread_and_gives_the_callers_setting_back(project, tmp_path):
    environment = {k: v for k, v in os.environ.items() if k not in blas_threads.VARIABLES}
    done = subprocess.run(
        [sys.executable, "-c", BLAS_CALLER, str(tmp_path / "bundle")],
        capture_output=True,
        text=True,
        cwd=project,
        env=environment,
    )
    assert done.returncode == 0, done.stderr
    said = json.loads(done.stdout)
    if said["before"] != [2]:
        pytest.skip(f"this machine's BLAS runs {said['before']} threads at most; the test needs 2")
    assert said["seen"]["deduce"] and said["seen"]["bundle"]
    assert all(threads == [1] for threads in said["seen"]["deduce"] + said["seen"]["bundle"])
    assert said["after"] == [[2], [2], [2]]
    assert said["seen"]["asked"] and all(threads == [2] for threads in said["seen"]["asked"])


def test_the_command_and_the_library_name_the_same_blas_variables():
    from fmu_moda.bundle.drawing import ONE_BLAS_THREAD

    assert set(ONE_BLAS_THREAD) == set(blas_threads.VARIABLES)
    assert set(ONE_BLAS_THREAD.values()) == {"1"}
