"""End-to-end tests of the ``fmu-moda`` command line: export, linearize, info."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmu_moda.cli import main
from fmu_moda.moda.linear_model import LinearModel

import quarter_car_models as oracle

REPOSITORY = Path(__file__).resolve().parents[1]


def run(capsys, *arguments):
    code = main([str(a) for a in arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_export_one_model(tmp_path, capsys):
    output = tmp_path / "out" / "Tire.fmu"
    code, out, err = run(capsys, "export", REPOSITORY / "fmus/quarter_car/Tire.mo", "--model", "TireR1", "-o", output)
    assert code == 0 and err == ""
    assert out.strip() == f"{output}: FMI 2.0 ME+CS, 2 states, 3 inputs, 4 outputs, 4 parameters"  # k_t c_t m_us g
    assert "modelDescription.xml" in zipfile.ZipFile(output).namelist()


def test_export_fmi3(tmp_path, capsys):
    output = tmp_path / "Tire3.fmu"
    code, out, _ = run(
        capsys,
        "export",
        REPOSITORY / "fmus/quarter_car/Tire.mo",
        "--model",
        "TireR1",
        "-o",
        output,
        "--fmi-version",
        "3.0",
    )
    assert code == 0 and "FMI 3.0" in out
    assert b'fmiVersion="3.0"' in zipfile.ZipFile(output).read("modelDescription.xml")


def test_export_folder_reports_progress_and_skips_what_is_current(tmp_path, capsys):
    folder = tmp_path / "lib"
    folder.mkdir()
    (folder / "Oscillator.mo").write_text((REPOSITORY / "fmus/fig1/Oscillator.mo").read_text())
    code, out, err = run(capsys, "export", folder)
    assert code == 0
    assert "OscillatorR0: exporting" in err and "[2/2] OscillatorR" in err and ": built" in err
    assert out.strip() == f"2 models in {folder}: 2 built, 0 up to date"
    code, out, err = run(capsys, "export", folder)
    assert out.strip() == f"2 models in {folder}: 0 built, 2 up to date"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("model M\n  Real x\nend M;\n", ":2: Modelica error in model M: unexpected `x`"),
        ("model M\n  Real x(start=1);\nequation\n  der(x) = if x > 0 then -x else x;\nend M;\n", ":4: an event"),
    ],
)
def test_export_errors_are_one_line_with_exit_code_2(tmp_path, capsys, text, expected):
    source = tmp_path / "M.mo"
    source.write_text(text)
    code, out, err = run(capsys, "export", source, "--model", "M", "-o", tmp_path / "M.fmu")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"fmu-moda: error: {source}") and expected in err
    assert not (tmp_path / "M.fmu").exists()


def test_export_without_model_names_the_models(capsys):
    code, _, err = run(capsys, "export", REPOSITORY / "fmus/quarter_car/Suspension.mo")
    assert code == 2
    assert "--model NAME (the file defines SuspensionR0, SuspensionR1, SuspensionR2)" in err


def test_bad_input_prints_no_traceback_from_the_installed_command(tmp_path):
    not_a_zip = tmp_path / "broken.fmu"
    not_a_zip.write_text("hello")
    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "linearize", str(not_a_zip)], capture_output=True, text=True
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"fmu-moda: error: {not_a_zip}")


def test_linearize_json_has_named_matrices(example_fmus, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("FMU_MODA_CACHE", str(tmp_path / "cache"))
    code, out, _ = run(capsys, "linearize", example_fmus["TireR1"], "--format", "json", "--param", "k_t=1000")
    assert code == 0
    data = json.loads(out)
    assert {"A", "B", "C", "D", "states", "inputs", "outputs"} <= set(data)
    model = LinearModel.from_dict(data)
    expected = oracle.compliant(1000.0, oracle.QUARTER_CAR["c_t"], oracle.QUARTER_CAR["m_us"], deflection=True)
    # Exact Jacobians in double precision: agreement to rounding.
    for name in "ABCD":
        np.testing.assert_allclose(getattr(model, name), getattr(expected, name), rtol=1e-12, atol=1e-12)
    assert data["states"] == ["delta", "v"] and data["operating_point"]["time"] == 0.0


def test_linearize_npz_and_text_to_files(example_fmus, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("FMU_MODA_CACHE", str(tmp_path / "cache"))
    npz = tmp_path / "tire.npz"
    assert run(capsys, "linearize", example_fmus["TireR1"], "--format", "npz", "-o", npz)[0] == 0
    model = LinearModel.from_npz(npz)
    assert model.states == ("delta", "v") and model.output_units[-1] == "m"
    text = tmp_path / "tire.txt"
    assert run(capsys, "linearize", example_fmus["TireR1"], "-o", text)[0] == 0
    assert "A (dx/dt by x)" in text.read_text()
    code, _, err = run(capsys, "linearize", example_fmus["TireR1"], "--format", "npz")
    assert code == 2 and "-o FILE.npz" in err


def test_info_lists_interfaces_and_directional_derivatives(example_fmus, capsys):
    code, out, _ = run(capsys, "info", example_fmus["SuspensionR2"])
    assert code == 0
    assert "Model Exchange, Co-Simulation" in out and "k_b" in out and "delta_s" in out
    assert "Directional Derivatives  Model Exchange: yes" in out


def test_an_fmus_warning_is_said_once_as_a_line_of_fmu_moda(tmp_path, capsys):
    # The archive stores its model description twice: every read warns.
    description = (REPOSITORY / "tests" / "c_fmus" / "dahlquist.xml").read_bytes()
    fmu = tmp_path / "twice.fmu"
    with pytest.warns(UserWarning), zipfile.ZipFile(fmu, "w") as archive:  # zipfile warns of the duplicate
        archive.writestr("modelDescription.xml", description)
        archive.writestr("modelDescription.xml", description)
    for _ in range(2):  # and so in a second run of the same process
        code, out, err = run(capsys, "info", fmu)
        assert code == 0 and "Model Name               Dahlquist" in out
        assert err == (
            f"fmu-moda: warning: {fmu}: the archive stores modelDescription.xml twice with the same content; "
            "fmu-moda uses one copy\n"
        )


@pytest.mark.parametrize("command, code", [(["schema"], 0), (["linearize", "no-such.fmu"], 2)])
def test_the_installed_command_exits_with_the_commands_code_after_its_exit_handlers(tmp_path, command, code):
    # console() freezes the garbage collector before the exit (the last
    # collections cost a tenth of a warm run); the exit code and the exit
    # handlers (the FMU host's, the drawers') must not change with it.
    script = (
        "import atexit, sys; from fmu_moda import cli; "
        "atexit.register(lambda: print('exit handler ran', file=sys.stderr)); "
        f"sys.argv = ['fmu-moda', *{command!r}]; cli.console()"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == code
    assert result.stderr.endswith("exit handler ran\n")
    assert json.loads(result.stdout)["$schema"] if code == 0 else "fmu-moda: error:" in result.stderr


def test_the_installed_fmu_moda_command_is_console():
    from importlib.metadata import entry_points

    (script,) = [entry for entry in entry_points(group="console_scripts") if entry.name == "fmu-moda"]
    assert script.value == "fmu_moda.cli:console"


@pytest.mark.parametrize("given, used", [(None, "1"), ("3", "3")])
def test_the_installed_command_uses_one_blas_thread_unless_the_environment_says(tmp_path, given, used):
    import os

    # The exit handlers say the variable and what numpy's BLAS runs, numpy
    # loaded after console() set the variable (as the commands load it).
    script = (
        "import atexit, os, sys; from fmu_moda import cli; "
        "atexit.register(lambda: print(os.environ['OPENBLAS_NUM_THREADS'], file=sys.stderr)); "
        "atexit.register(lambda: __import__('numpy') and print(*sorted({i['num_threads'] for i in "
        "__import__('threadpoolctl').threadpool_info() if i['internal_api'] == 'openblas'}), "
        "file=sys.stderr)); "
        "sys.argv = ['fmu-moda', 'linearize', 'no-such.fmu']; cli.console()"
    )
    environment = {key: value for key, value in os.environ.items() if key != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        environment["OPENBLAS_NUM_THREADS"] = given
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, env=environment
    )
    said = result.stderr.splitlines()  # the handlers run last first
    assert result.returncode == 2 and said[-1] == used
    if given is None:
        assert said[-2] == "1"  # numpy's OpenBLAS runs one thread


def test_an_unknown_option_is_echoed_with_its_control_characters_escaped():
    # Defect: argparse echoed an unknown option raw, ESC sequences and all.
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", "schema", "--\x1b[2Jwipe"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and "\x1b" not in result.stderr
    assert "unrecognized arguments: --\\x1b[2Jwipe" in result.stderr


@pytest.mark.parametrize("arguments", [[], ["deduce"], ["deduce", "w.yaml", "--bogus"], ["export", "--fmi-version"]])
def test_a_command_line_mistake_is_one_line(arguments):
    # Defect: argparse's errors took 2 to 6 lines (its usage first).
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", *arguments], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("fmu-moda")
    assert "error: " in result.stderr and "--help)" in result.stderr


@pytest.mark.parametrize(
    "command, option, value, words",
    [
        ("deduce", "--max-frf-error", "-0.1", "--max-frf-error -0.1: give a non-negative relative error, e.g. 0.1"),
        ("deduce", "--max-frf-error", "nan", "--max-frf-error nan: give a non-negative relative error, e.g. 0.1"),
        ("deduce", "--max-rank", "-1", "--max-rank -1: give a non-negative system rank"),
        ("batch", "--max-frf-error", "-0.1", "--max-frf-error -0.1: give a non-negative relative error, e.g. 0.1"),
        ("batch", "--max-rank", "-1", "--max-rank -1: give a non-negative system rank"),
    ],
)
def test_a_negative_gate_is_one_line_and_exit_2_before_anything_runs(tmp_path, capsys, command, option, value, words):
    code, out, err = run(capsys, command, tmp_path / "none.yaml", option, value, "-o", tmp_path / "out")
    assert code == 2 and out == "" and err == f"fmu-moda: error: {words}\n"
    assert not (tmp_path / "out").exists()


COMMANDS = {
    "export": ["fmus/fig1/Oscillator.mo"],
    "linearize": ["x.fmu"],
    "deduce": ["w.yaml"],
    "batch": ["s.yaml"],
    "schema": [],
    "info": ["x.fmu"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_takes_quiet_and_verbose_short_and_long(command):
    from fmu_moda.cli import build_parser

    parser = build_parser()
    for options, quiet, verbose in [([], False, False), (["-q"], True, False), (["--quiet"], True, False)] + [
        (["-v"], False, True),
        (["--verbose"], False, True),
    ]:
        arguments = parser.parse_args([command, *COMMANDS[command], *options])
        assert (arguments.quiet, arguments.verbose) == (quiet, verbose), options
    assert set(COMMANDS) == set(parser._subparsers._group_actions[0].choices)  # every command is here


def test_quiet_and_verbose_together_are_one_line_exit_2():
    done = subprocess.run(
        [Path(sys.executable).with_name("fmu-moda"), "info", "x.fmu", "-q", "-v"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "not allowed with argument" in done.stderr


def test_export_quiet_prints_no_progress(tmp_path, capsys):
    folder = tmp_path / "lib"
    folder.mkdir()
    (folder / "Oscillator.mo").write_text((REPOSITORY / "fmus/fig1/Oscillator.mo").read_text())
    code, out, err = run(capsys, "export", folder, "-q")
    assert code == 0 and err == "" and out.strip() == f"2 models in {folder}: 2 built, 0 up to date"
