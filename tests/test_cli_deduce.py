"""End-to-end tests of ``fmu-moda deduce``: the paper's workflows, the bundle,
the gates and exit codes, bad workflows, and atomic output."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import matplotlib.image
import pytest
from fmpy.ssp.ssd import read_ssd

from fmu_moda.cli import main

from junit_checks import read_junit

pytestmark = pytest.mark.slow  # builds FMUs or runs the command line end to end

#: The paper's results, ranks in the order Tire, Suspension, Seat, LowerBody, UpperBody.
PAPER = {
    "quarter_car_tire_deflection.yaml": [1, 1, 0, 0, 0],
    "quarter_car_head_acceleration.yaml": [1, 1, 1, 1, 1],
    "quarter_car_both_outputs.yaml": [1, 1, 1, 1, 1],
    "quarter_car_extended_moda.yaml": [1, 2, 1, 1, 1],
}


def run(capsys, *arguments):
    code = main([str(a) for a in arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def bundles(project, tmp_path_factory):
    """Each paper workflow deduced once through the CLI: name -> (code, out, err, folder)."""
    done = {}
    root = tmp_path_factory.mktemp("bundles")
    for name in PAPER:
        folder = root / Path(name).stem
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(["deduce", str(project / "workflows" / name), "-o", str(folder)])
        done[name] = (code, out.getvalue(), err.getvalue(), folder)
    return done


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_workflows_give_the_paper_ranks(bundles, name):
    code, out, err, folder = bundles[name]
    assert code == 0, err
    report = json.loads((folder / "deduction.json").read_text())
    assert report["schema"] == "fmu-moda.deduction" and report["schema_version"] == 1
    assert report["status"] == "complete" and report["passed"] is True
    assert list(report["ranks"]) == ["Tire", "Suspension", "Seat", "LowerBody", "UpperBody"]
    assert list(report["ranks"].values()) == PAPER[name]
    assert report["system_rank"] == sum(PAPER[name])
    assert report["criteria"]["froi"] == 100 and report["criteria"]["epsilon"] == 0.12
    assert report["trace"] and report["critical_eigenvalues"]
    # The summary on stdout, progress on stderr.
    assert f"deduced system rank {sum(PAPER[name])} of 6" in out
    assert "linearised" in err and "deducing with" in err


@pytest.mark.parametrize("name", sorted(PAPER))
def test_ssp_validates_loads_and_names_the_chosen_variants(bundles, name):
    _, _, _, folder = bundles[name]
    ssp = folder / "quarter_car_with_driver.ssp"
    system = read_ssd(str(ssp), validate=True).system
    components = {c.name: c.source for c in system.elements}
    ranks = dict(zip(["Tire", "Suspension", "Seat", "LowerBody", "UpperBody"], PAPER[name]))
    expected = {f"{c}R{r}" for c, r in ranks.items()}
    assert set(components) == set(ranks)
    assert {Path(source).stem for source in components.values()} == expected
    names = zipfile.ZipFile(ssp).namelist()
    assert {f"resources/{model}.fmu" for model in expected} <= set(names)
    assert system.connections  # the chain's wiring


def test_the_bundle_holds_the_deduced_model_as_json_and_mat(project, bundles):
    import numpy as np
    import scipy.io

    import fmu_moda

    _, _, err, folder = bundles["quarter_car_both_outputs.yaml"]
    engine = fmu_moda.deduce_workflow(project / "workflows" / "quarter_car_both_outputs.yaml").model
    data = json.loads((folder / "model.json").read_text())
    mat = scipy.io.loadmat(folder / "model.mat")
    for label in "ABCD":
        assert np.array(data[label]).tobytes() == mat[label].tobytes() == getattr(engine, label).tobytes(), label
    assert data["outputs"] == ["tire_deflection", "head_acceleration"] and mat["y0"].shape == (2, 1)
    report = json.loads((folder / "deduction.json").read_text())
    assert (report["bundle"]["model_json"], report["bundle"]["model_mat"]) == ("model.json", "model.mat")
    assert f"wrote {folder / 'model.json'} and {folder / 'model.mat'}" in err
    assert fmu_moda.load_model(folder).to_statespace().output_labels == data["outputs"]


def test_frequency_response_errors_are_recorded_per_pair(bundles):
    report = json.loads((bundles["quarter_car_both_outputs.yaml"][3] / "deduction.json").read_text())
    pairs = {(e["input"], e["output"]) for e in report["frequency_response_error"]}
    assert pairs == {("road_velocity", "tire_deflection"), ("road_velocity", "head_acceleration")}
    for error in report["frequency_response_error"]:
        assert 0 <= error["max_relative_error"] < 0.25 and 0 < error["frequency"] <= 100
        # Both metrics, the complex one the default and never below the magnitude's.
        assert error["metric"] == report["criteria"]["frf_error"] == "complex"
        assert error["max_relative_error"] == error["complex"]["max_relative_error"]
        assert error["complex"]["max_relative_error"] >= error["magnitude"]["max_relative_error"] > 0
        assert 0 < error["magnitude"]["frequency"] <= 100
    full = json.loads((bundles["quarter_car_extended_moda.yaml"][3] / "deduction.json").read_text())
    # Extended MODA deduces the full model: no error at all.
    assert all(e["max_relative_error"] < 1e-9 for e in full["frequency_response_error"])


def test_pictures_are_nonempty_pngs_of_the_expected_size(bundles):
    report = json.loads((bundles["quarter_car_both_outputs.yaml"][3] / "deduction.json").read_text())
    folder = bundles["quarter_car_both_outputs.yaml"][3]
    figures = report["bundle"]["figures"]
    files = [figures["progression"]] + [f["file"] for f in figures["pole_zero"] + figures["bode"]]
    assert len(files) == 5
    sizes = {"progression": (960, 1200), "pole_zero": (750, 1440), "bode": (1110, 1200)}
    for file in files:
        image = matplotlib.image.imread(folder / file)
        kind = Path(file).stem.split("_road")[0]
        assert image.shape[:2] == sizes[kind], file
        assert image[..., :3].std() > 0.05  # not blank


def test_gate_that_must_fail_fails_with_exit_code_1(project, tmp_path, capsys):
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    code, out, err = run(capsys, "deduce", workflow, "-o", tmp_path / "a", "--max-rank", "1")
    assert code == 1
    assert "fmu-moda: gate failed: max-rank 2 > 1" in err
    report = json.loads((tmp_path / "a" / "deduction.json").read_text())
    assert report["passed"] is False and report["gates"][0]["passed"] is False
    # The tire deflection's largest error over the FROI is several per cent.
    code, _, err = run(capsys, "deduce", workflow, "-o", tmp_path / "b", "--max-frf-error", "0.01", "--quiet")
    assert code == 1 and "gate failed: max-frf-error" in err
    code, _, _ = run(
        capsys, "deduce", workflow, "-o", tmp_path / "c", "--max-frf-error", "0.5", "--max-rank", "2", "--quiet"
    )
    assert code == 0


def test_the_windows_are_in_the_report_and_the_summary(bundles):
    code, out, _, folder = bundles["quarter_car_tire_deflection.yaml"]
    report = json.loads((folder / "deduction.json").read_text())
    window = report["epsilon_window"]
    assert f"{window['interval'][0]:.4g}" == "0.1001" and "Seat=1" in window["low"]["candidate"]
    assert report["alpha_window"]["name"] == "alpha" and report["epsilon_search"] is None
    assert "same ranks for epsilon in (0.1001, " in out


def test_epsilon_auto_from_the_command_line(project, tmp_path, capsys):
    # The tire deflection: ranks 1 1 0 0 0 miss 5 % (their error is several
    # per cent); the search goes down to the full model, whose error is 0.
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    code, out, err = run(
        capsys, "deduce", workflow, "-o", tmp_path / "a", "--epsilon", "auto", "--max-frf-error", "0.05"
    )
    assert code == 0, err
    report = json.loads((tmp_path / "a" / "deduction.json").read_text())
    search = report["epsilon_search"]
    assert search["met"] and report["criteria"]["epsilon_as_written"] == "auto"
    chosen = search["rows"][search["chosen"]]
    assert chosen["frf_error"] <= 0.05 and report["system_rank"] == chosen["system_rank"]
    assert all(row["frf_error"] > 0.05 for row in search["rows"] if row["system_rank"] < chosen["system_rank"])
    assert (tmp_path / "a" / "figures" / "epsilon.png").stat().st_size > 0
    assert "epsilon searched for a frequency-response error (complex) of at most 0.05: met" in out
    code, _, err = run(capsys, "deduce", workflow, "-o", tmp_path / "b", "--epsilon", "auto")
    assert code == 2 and "--max-frf-error" in err


def test_quiet_and_json_streams(project, tmp_path, capsys):
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    code, out, err = run(capsys, "deduce", workflow, "-o", tmp_path / "q", "--quiet")
    assert (code, out, err) == (0, "", "")
    code, out, err = run(capsys, "deduce", workflow, "-o", tmp_path / "j", "--json")
    assert code == 0 and json.loads(out)["ranks"]["Tire"] == 1


def test_the_frf_gate_uses_the_workflows_metric(project, tmp_path, capsys):
    # The head acceleration: 22.1 % off by the complex error (the default),
    # 11.3 % by magnitude. A gate of 15 % fails the first and passes the second.
    workflow = project / "workflows" / "quarter_car_head_acceleration.yaml"
    code, out, err = run(capsys, "deduce", workflow, "-o", tmp_path / "a", "--max-frf-error", "0.15", "--no-figures")
    assert code == 1 and "fmu-moda: gate failed: max-frf-error (complex error) 0.221 > 0.15" in err
    flat = " ".join(out.split())  # the summary's long lines are wrapped
    assert (
        "road_velocity -> head_acceleration: largest complex error over the FROI 22.10 % at 100 rad/s; "
        "magnitude 11.28 % at 83.1 rad/s"
    ) in flat
    assert all(len(line) <= 100 for line in out.splitlines() if " bundle: " not in line)  # a path is not cut
    assert "gate max-frf-error (complex error) <= 0.15: 0.221 FAILED" in out
    by_magnitude = tmp_path / "magnitude.yaml"
    by_magnitude.write_text(
        workflow.read_text()
        .replace("  epsilon: 0.12\n", "  epsilon: 0.12\n  frf_error: magnitude\n")
        .replace("../fmus/", f"{project / 'fmus'}/")
    )
    code, out, err = run(
        capsys, "deduce", by_magnitude, "-o", tmp_path / "b", "--max-frf-error", "0.15", "--no-figures"
    )
    assert code == 0, err
    assert "gate max-frf-error (magnitude error) <= 0.15: 0.1128 passed" in out
    report = json.loads((tmp_path / "b" / "deduction.json").read_text())
    assert report["criteria"]["frf_error"] == "magnitude" and report["gates"][0]["metric"] == "magnitude"


def test_a_bad_frf_error_metric_names_the_line_and_exits_2(project, tmp_path):
    workflow = tmp_path / "bad.yaml"
    text = (project / "workflows" / "quarter_car_tire_deflection.yaml").read_text()
    workflow.write_text(text.replace("  epsilon: 0.12\n", "  epsilon: 0.12\n  frf_error: phase\n"))
    line = next(
        n for n, line_text in enumerate(workflow.read_text().splitlines(), 1) if "frf_error: phase" in line_text
    )
    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "deduce", str(workflow), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == (
        f"fmu-moda: error: {workflow}:{line}: criteria.frf_error: the text 'phase' is not a "
        "metric of the frequency-response error; use complex or magnitude\n"
    )
    assert not (tmp_path / "out").exists()


def test_bad_workflow_names_the_line_and_exits_2(project, tmp_path):
    workflow = tmp_path / "bad.yaml"
    text = (project / "workflows" / "quarter_car_tire_deflection.yaml").read_text()
    workflow.write_text(text.replace("epsilon: 0.12", "epsilon: 2"))
    line = next(n for n, line_text in enumerate(workflow.read_text().splitlines(), 1) if "epsilon: 2" in line_text)
    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "deduce", str(workflow), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith(f"fmu-moda: error: {workflow}:{line}:")
    assert "epsilon" in result.stderr and result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_study_file_is_refused_with_the_command_that_runs_it(project, tmp_path):
    study = project / "workflows" / "quarter_car_stiffness_study.yaml"
    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "deduce", str(study), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == (
        f"fmu-moda: error: {study}: is a study file, not a workflow; run its deductions with "
        f"fmu-moda batch {study} -o OUTDIR\n"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "written, words",
    [
        (
            "1:40",
            "must be a frequency in rad/s, or {value, unit}, not the text '1:40' (1:40 is text in YAML 1.2, "
            "not the 100 of YAML 1.1; write 100 if that is meant)",
        ),
        (
            "0b1100100",
            "must be a frequency in rad/s, or {value, unit}, not the text '0b1100100' (0b1100100 is text "
            "in YAML 1.2, not the 100 of YAML 1.1; write 100 if that is meant)",
        ),
    ],
)
def test_a_yaml_1_1_number_is_text_named_at_its_line_and_exits_2(project, tmp_path, written, words):
    workflow = tmp_path / "old.yaml"
    text = (project / "workflows" / "quarter_car_tire_deflection.yaml").read_text()
    workflow.write_text(text.replace("  froi: 100 ", f"  froi: {written} "))
    line = next(
        n for n, line_text in enumerate(workflow.read_text().splitlines(), 1) if f"froi: {written}" in line_text
    )
    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "deduce", str(workflow), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == f"fmu-moda: error: {workflow}:{line}: criteria.froi: {words}\n"
    assert not (tmp_path / "out").exists()


def test_several_workflows_in_one_command_each_get_their_bundle(project, tmp_path, capsys):
    names = ["quarter_car_tire_deflection.yaml", "quarter_car_head_acceleration.yaml"]
    code, out, err = run(capsys, "deduce", *(project / "workflows" / name for name in names), "-o", tmp_path)
    assert code == 0, err
    for name in names:  # OUTDIR/<workflow name>, figures drawn by the same drawers
        folder = tmp_path / Path(name).stem
        report = json.loads((folder / "deduction.json").read_text())
        assert list(report["ranks"].values()) == PAPER[name] and report["status"] == "complete"
        assert report["workflow"].endswith(name)
        assert {Path(f).name for f in report["bundle"]["figures"]["bode"][0].values()} >= {
            "bode_road_velocity__" + ("tire_deflection.png" if "tire" in name else "head_acceleration.png")
        }
        assert (folder / "figures" / "progression.png").stat().st_size > 0
    assert out.count("deduced system rank") == 2
    assert out.index("deduced system rank 2 of 6") < out.index("deduced system rank 5 of 6")
    # Each workflow's progress starts with a line that names it.
    headers = [line for line in err.splitlines() if line.startswith("workflow ")]
    assert headers == [f"workflow {k} of 2: {project / 'workflows' / name}" for k, name in enumerate(names, 1)]
    assert err.index(headers[1]) > err.index("deducing with") and err.count("deducing with") == 2


def test_several_workflows_go_on_past_a_bad_one_and_exit_with_the_worst_code(project, tmp_path, capsys):
    tire, head = (
        project / "workflows" / name
        for name in ("quarter_car_tire_deflection.yaml", "quarter_car_head_acceleration.yaml")
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(tire.read_text().replace("epsilon: 0.12", "epsilon: 2"))
    line = next(n for n, line_text in enumerate(bad.read_text().splitlines(), 1) if "epsilon: 2" in line_text)
    results = tmp_path / "results.xml"
    code, out, err = run(
        capsys,
        "deduce",
        tire,
        bad,
        head,
        "-o",
        tmp_path / "out",
        "--no-figures",
        "--quiet",
        "--max-rank",
        "2",
        "--json",
        "--junit",
        results,
    )
    assert code == 2  # bad input (2) is worse than the head acceleration's failed gate (1)
    assert f"fmu-moda: error: {bad}:{line}:" in err and "Traceback" not in err
    assert "fmu-moda: gate failed: max-rank 5 > 2" in err and err.count("\n") == 2
    summary = json.loads(out)
    assert (summary["schema"], summary["schema_version"]) == ("fmu-moda.deductions", 1)
    reports = summary["deductions"]  # the bundles that were written, in order
    assert [report["system_rank"] for report in reports] == [2, 5]
    assert [report["passed"] for report in reports] == [True, False]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "quarter_car_head_acceleration",
        "quarter_car_tire_deflection",
    ]
    assert json.loads((tmp_path / "out" / "quarter_car_head_acceleration" / "deduction.json").read_text()) == reports[1]
    # A suite per workflow, named by its file's stem, each test case's classname its suite's.
    suites = list(read_junit(results))
    assert [(suite.name, suite.failures, suite.errors) for suite in suites] == [
        (tire.stem, 0, 0),
        ("bad", 0, 1),
        (head.stem, 1, 0),
    ]
    assert [{(case.classname, case.name) for case in suite} for suite in suites] == [
        {(tire.stem, "deduction"), (tire.stem, "max-rank")},
        {("bad", "deduction")},
        {(head.stem, "deduction"), (head.stem, "max-rank")},
    ]
    assert {p.name: p.value for p in suites[1].properties()} == {"workflow": str(bad)}
    # Without the bad one: the worst is the failed gate.
    code, _, _ = run(
        capsys, "deduce", tire, head, "-o", tmp_path / "again", "--no-figures", "--quiet", "--max-rank", "2"
    )
    assert code == 1


def test_several_workflows_of_one_name_are_refused_before_anything_runs(project, tmp_path, capsys):
    tire = project / "workflows" / "quarter_car_tire_deflection.yaml"
    (tmp_path / "copy").mkdir()
    copy = tmp_path / "copy" / tire.name
    copy.write_text(tire.read_text())
    code, out, err = run(capsys, "deduce", tire, copy, "-o", tmp_path / "out", "--quiet")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"{tire} and {copy} would both write their bundle to {tmp_path / 'out' / tire.stem}" in err
    assert not (tmp_path / "out").exists()
    # A folder that is not a bundle is that workflow's bad input, said before any FMU runs; the other runs.
    mine = tmp_path / "out" / "quarter_car_head_acceleration"
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("keep me")
    head = project / "workflows" / "quarter_car_head_acceleration.yaml"
    code, out, err = run(capsys, "deduce", head, tire, "-o", tmp_path / "out", "--no-figures")
    assert code == 2  # the line names the workflow, then the folder
    assert err.splitlines()[0].startswith(f"fmu-moda: error: {head}: {mine}: holds 'notes.txt' and is not")
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep me"
    assert (tmp_path / "out" / tire.stem / "deduction.json").is_file() and "deduced system rank 2" in out


def test_a_failed_run_leaves_the_previous_bundle_untouched(project, tmp_path, capsys, monkeypatch):
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    outdir = tmp_path / "bundle"
    assert run(capsys, "deduce", workflow, "-o", outdir, "--quiet")[0] == 0
    before = {p.relative_to(outdir): p.read_bytes() for p in outdir.rglob("*") if p.is_file()}

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    from fmu_moda.bundle import bode, drawing, figure_cache

    monkeypatch.setattr(drawing, "drawers_wanted", lambda: 0)  # drawn here, where the patch applies
    monkeypatch.setattr(figure_cache, "restore", lambda key, path: False)  # drawn, not copied from the cache
    monkeypatch.setattr(bode, "bode_figure", broken)
    code, _, err = run(capsys, "deduce", workflow, "-o", outdir, "--quiet")
    assert code == 3 and "internal error (RuntimeError: disk full)" in err
    after = {p.relative_to(outdir): p.read_bytes() for p in outdir.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]  # no partial folder left


def test_no_figures_writes_the_rest_of_the_bundle(project, tmp_path, capsys):
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    code, _, _ = run(capsys, "deduce", workflow, "-o", tmp_path / "a", "--quiet", "--no-figures")
    assert code == 0 and not (tmp_path / "a" / "figures").exists()
    report = json.loads((tmp_path / "a" / "deduction.json").read_text())
    assert report["bundle"]["figures"] == {} and list(report["ranks"].values()) == [1, 1, 0, 0, 0]
    assert report["frequency_response_error"][0]["max_relative_error"] > 0.05


def test_refuses_to_replace_a_folder_that_is_not_a_bundle(project, tmp_path, capsys):
    outdir = tmp_path / "mine"
    outdir.mkdir()
    (outdir / "notes.txt").write_text("keep me")
    code, _, err = run(
        capsys, "deduce", project / "workflows" / "quarter_car_tire_deflection.yaml", "-o", outdir, "--quiet"
    )
    assert code == 2 and "is not an fmu-moda bundle" in err
    assert (outdir / "notes.txt").read_text() == "keep me"


def test_fig1_workflow_drops_subsystem_two(project, tmp_path, capsys):
    code, _, _ = run(
        capsys, "deduce", project / "workflows" / "fig1_rigid_coupling.yaml", "-o", tmp_path / "f", "--quiet"
    )
    assert code == 0
    report = json.loads((tmp_path / "f" / "deduction.json").read_text())
    assert report["ranks"]["Subsystem1"] == 1 and report["ranks"]["Subsystem2"] == 0
    assert report["bundle"]["ssp_simulation"]["fmpy_master"] is not None


def test_container_fmu_is_written_validated_and_simulates(project, tmp_path, capsys):
    import fmpy
    import numpy as np
    from fmpy.validation import validate_fmu

    code, out, _ = run(
        capsys,
        "deduce",
        project / "workflows" / "quarter_car_head_acceleration.yaml",
        "-o",
        tmp_path / "c",
        "--container",
    )
    assert code == 0 and "container FMU: quarter_car_with_driver.fmu" in out
    container = tmp_path / "c" / "quarter_car_with_driver.fmu"
    report = json.loads((tmp_path / "c" / "deduction.json").read_text())
    assert report["bundle"]["container"]["file"] == container.name
    assert validate_fmu(str(container)) == []
    step = report["bundle"]["container"]["step_size"]
    # An explicit logger: fmpy routes FMI 2.0 log messages through one
    # process-wide proxy, which would otherwise call the logger of an FMU
    # instance that an earlier test freed.
    result = fmpy.simulate_fmu(
        str(container),
        stop_time=0.2,
        step_size=step,
        output_interval=step,
        start_values={"road_velocity": 0.1},
        logger=lambda *message: None,
    )
    # A step of road velocity: the head accelerates, then settles; the run is finite throughout.
    acceleration = result["head_acceleration"]
    assert np.all(np.isfinite(acceleration)) and np.abs(acceleration).max() > 0


def test_a_system_of_array_fmus_is_deduced_and_said_to_have_no_ssp(tmp_path, capsys):
    from test_deduction import LOOP

    from misbehaving_fmus import statespace_fmu

    statespace_fmu(tmp_path / "StateSpace.fmu")
    (tmp_path / "loop.yaml").write_text(LOOP)
    code, out, err = run(capsys, "deduce", tmp_path / "loop.yaml", "-o", tmp_path / "out")
    assert code == 0, err
    report = json.loads((tmp_path / "out" / "deduction.json").read_text())
    assert report["bundle"]["ssp"] is None and "SSP 1.0 cannot describe" in report["bundle"]["ssp_simulation"]["reason"]
    assert "no SSP: Plant has the array variables A, B, C, D" in out
    assert report["deduced_model"]["states"] == ["Plant.x[1]", "Plant.x[2]", "Ctrl.x[1]"]
    code, _, err = run(capsys, "deduce", tmp_path / "loop.yaml", "-o", tmp_path / "c", "--container")
    assert code == 2 and "--container: Plant has the array variables" in err


def test_junit_results_name_each_gate_and_replace_only_their_own_file(project, tmp_path, capsys):
    workflow = project / "workflows" / "quarter_car_tire_deflection.yaml"
    results = tmp_path / "results.xml"
    code, _, err = run(
        capsys,
        "deduce",
        workflow,
        "-o",
        tmp_path / "out",
        "--no-figures",
        "--quiet",
        "--max-frf-error",
        "0.05",
        "--junit",
        results,
    )
    assert code == 1  # the complex error 11.3 % > 5 %
    (suite,) = read_junit(results)
    # One failure for the one failed gate: the FRF gate on the one pair.
    assert (suite.name, suite.tests, suite.failures) == ("quarter_car_tire_deflection", 2, 1)
    assert {case.name: case.result[0].message if case.result else None for case in suite} == {
        "deduction": None,
        "max-frf-error: road_velocity -> tire_deflection": "max-frf-error (complex error) 0.1132 > threshold 0.05",
    }
    # A run that cannot be done replaces it with one error, so no earlier result stays behind.
    code, _, err = run(capsys, "deduce", tmp_path / "missing.yaml", "-o", tmp_path / "out2", "--junit", results)
    assert code == 2 and err.count("\n") == 1
    (case,) = next(iter(read_junit(results)))
    assert (case.classname, case.name) == ("missing", "deduction")
    assert type(case.result[0]).__name__ == "Error" and "missing.yaml: no such workflow file" in case.result[0].message
    # A file it did not write is refused before anything runs, and kept.
    foreign = tmp_path / "theirs.xml"
    foreign.write_text("<testsuites name='other tool'/>")
    code, _, err = run(capsys, "deduce", workflow, "-o", tmp_path / "out3", "--junit", foreign)
    assert code == 2 and "fmu-moda did not write it" in err and not (tmp_path / "out3").exists()
    assert foreign.read_text() == "<testsuites name='other tool'/>"


@pytest.mark.parametrize("quiet", [False, True])
def test_the_progress_lines_are_printed_in_order_and_quiet_prints_none(project, tmp_path, quiet):
    # The library logs them (fmu_moda.logs); the command line prints them,
    # its own "verified" line too, also when it runs as python -m, where
    # its module is __main__.
    workflow = project / "workflows" / "quarter_car_progressive_spring.yaml"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "fmu_moda.cli",
            "deduce",
            str(workflow),
            "-o",
            str(tmp_path / "out"),
            "--verify",
            "--no-figures",
        ]
        + ["--quiet"] * quiet,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    if quiet:
        assert result.stderr == "" and result.stdout == ""
        return
    lines = result.stderr.splitlines()
    starts = [
        "[1/11] linearised TireR0.fmu for Tire rank 0",
        "nonlinear variants",
        "deducing with IO-MODA",
        "deduced ranks Tire=1 Suspension=1 Seat=1 LowerBody=1 UpperBody=0",
        "verified against the connected FMUs: largest relative error",
        "wrote ",
    ]
    found = [next(n for n, line in enumerate(lines) if line.startswith(start)) for start in starts]
    assert found == sorted(found), lines
    assert lines[found[-1]].endswith(".ssp") and result.stdout.startswith("quarter car with driver, progressive")
