"""End-to-end: fmu-moda run by a hostile or unlucky user never loses a user's
file, never shows a traceback, reads within bounds and ends cleanly on a
signal. Each case is one that once failed."""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from fmu_moda import atomic
from fmu_moda.bundle.outdir import MANIFEST_FILE
from fmu_moda.cli import main

from misbehaving_fmus import MARKER_VARIABLE, misbehaving

pytestmark = pytest.mark.slow  # builds FMUs or runs the command line end to end

REPOSITORY = Path(__file__).resolve().parents[1]
WORKFLOW = "quarter_car_tire_deflection.yaml"


def run(*arguments) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main([str(a) for a in arguments])
    return code, out.getvalue(), err.getvalue()


def cli(*arguments, **keywords) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fmu_moda.cli", *map(str, arguments)],
        capture_output=True,
        text=True,
        timeout=600,
        **keywords,
    )


def one_line_error(code: int, err: str, expected_code: int = 2) -> str:
    assert code == expected_code, err
    assert err.startswith("fmu-moda: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def snapshot(folder: Path) -> dict:
    """Every file below ``folder`` with its bytes, and every folder."""
    return {
        p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))
    }


def dead_tag() -> str:
    child = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return atomic.tag().replace(f"-{os.getpid()}-", f"-{int(child.stdout)}-")


@pytest.fixture(scope="module")
def made_bundle(project, tmp_path_factory):
    """One real bundle of the tire deflection, made by a run that found the
    debris of a killed run beside its OUTDIR: (bundle, debris left after)."""
    root = tmp_path_factory.mktemp("made")
    debris = root / f".bundle.{dead_tag()}.abcd.partial"
    debris.mkdir()
    (debris / "figures").mkdir()
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", root / "bundle", "--quiet")
    assert code == 0, err
    return root / "bundle", sorted(p.name for p in root.iterdir() if p.name != "bundle")


@pytest.fixture
def bundle(made_bundle, tmp_path) -> Path:
    """A copy of the real bundle, free to change."""
    return Path(shutil.copytree(made_bundle[0], tmp_path / "bundle", symlinks=True))


def test_a_bundle_lists_its_files_and_the_next_run_removes_debris_of_killed_runs(made_bundle):
    folder, debris = made_bundle
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    written = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()} - {MANIFEST_FILE}
    assert set(manifest["files"]) == written and "deduction.json" in written
    assert debris == []


# --------------------------------------------------------------------------- 1. a user's files are never lost


def test_a_folder_with_a_deduction_json_and_other_files_is_refused_before_any_fmu_runs(project, tmp_path, monkeypatch):
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / ".ssh").mkdir()
    (home / "docs" / "thesis.txt").write_text("four years")
    (home / ".ssh" / "id_rsa").write_text("-----BEGIN KEY-----")
    (home / "deduction.json").write_text("{}")
    before = snapshot(home)

    import fmu_moda.pipeline.deduction

    def no_deduction(*arguments, **keywords):
        raise AssertionError("the deduction ran before the output folder was checked")

    monkeypatch.setattr(fmu_moda.pipeline.deduction, "deduce_workflow", no_deduction)
    code, out, err = run("deduce", project / "workflows" / WORKFLOW, "-o", home)
    one_line_error(code, err)
    assert "holds '.ssh' and is not an fmu-moda bundle" in err and "choose another output folder with -o" in err
    assert snapshot(home) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]


def test_a_file_added_to_a_bundle_stops_the_next_run_from_replacing_it(project, bundle):
    (bundle / "NOTES.md").write_text("my review of the supplier's model")
    before = snapshot(bundle)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", bundle, "--quiet")
    one_line_error(code, err)
    assert "holds 'NOTES.md', which fmu-moda did not write" in err
    assert snapshot(bundle) == before


def test_an_edited_report_is_not_overwritten(project, bundle):
    report = bundle / "deduction.json"
    report.write_text(report.read_text().replace('"passed": true', '"passed": true, "reviewed": "yes"'))
    before = snapshot(bundle)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", bundle, "--quiet")
    one_line_error(code, err)
    assert "holds 'deduction.json', changed since fmu-moda wrote it" in err
    assert snapshot(bundle) == before


def test_dot_inside_a_bundle_is_refused(project, bundle, monkeypatch):
    before = snapshot(bundle)
    monkeypatch.chdir(bundle)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", ".")
    one_line_error(code, err)
    assert ".: is the current folder" in err
    assert snapshot(bundle) == before  # no '..XXXX.old' folder inside


def test_a_file_that_appears_while_the_run_writes_is_kept(project, bundle, monkeypatch):
    # The check before the run passes; then the user adds a file; the
    # replaced folder is checked again once it is moved aside, and put back.
    import fmu_moda.bundle.writer as bundle_module

    real = bundle_module.write_manifest

    def add_a_file_then_finish(folder):
        (bundle / "late.txt").write_text("written during the run")
        return real(folder)

    monkeypatch.setattr(bundle_module, "write_manifest", add_a_file_then_finish)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", bundle, "--quiet")
    one_line_error(code, err)
    assert "holds 'late.txt', which fmu-moda did not write (while this run was writing)" in err
    assert (bundle / "late.txt").read_text() == "written during the run"
    assert sorted(p.name for p in bundle.parent.iterdir()) == ["bundle"]


def test_a_replaced_bundle_is_the_new_one_whole(project, bundle):
    (bundle / "figures" / "progression.png").unlink()  # the user may remove what fmu-moda wrote
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", bundle, "--quiet")
    assert code == 0, err
    assert (bundle / "figures" / "progression.png").is_file()
    assert sorted(p.name for p in bundle.parent.iterdir()) == ["bundle"]


# --------------------------------------------------------------------------- 2. no traceback, ever


def _namespace_with(mount_options: str, size: str, command: list[str]) -> subprocess.CompletedProcess | None:
    """Run ``command`` in a mount namespace of its own where ``$FOLDER`` is a
    small tmpfs; None where this machine cannot make one."""
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-rm", "true"], capture_output=True)
    if probe.returncode != 0:
        return None
    script = f'mount -t tmpfs -o size={size},{mount_options} tmpfs "$FOLDER" || exit 99; exec "$@"'
    return subprocess.run(
        ["unshare", "-rm", "sh", "-c", script, "sh", *command],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "FOLDER": command[-1].rsplit("/", 1)[0]},
    )


def test_a_read_only_output_folder_is_one_line_before_any_fmu_runs(project, tmp_path):
    (tmp_path / "ro").mkdir()
    result = _namespace_with(
        "ro",
        "1m",
        [
            sys.executable,
            "-m",
            "fmu_moda.cli",
            "deduce",
            str(project / "workflows" / WORKFLOW),
            "-o",
            str(tmp_path / "ro" / "out"),
        ],
    )
    if result is None or result.returncode == 99:
        pytest.skip("no mount namespace on this machine")
    one_line_error(result.returncode, result.stderr)
    assert "cannot write in" in result.stderr and "read-only" in result.stderr
    assert "linearised" not in result.stderr


def test_a_full_disk_is_one_line_and_leaves_nothing_half_written(project, tmp_path):
    (tmp_path / "small").mkdir()
    result = _namespace_with(
        "rw",
        "200k",
        [
            sys.executable,
            "-m",
            "fmu_moda.cli",
            "deduce",
            "--quiet",
            str(project / "workflows" / WORKFLOW),
            "-o",
            str(tmp_path / "small" / "out"),
        ],
    )
    if result is None or result.returncode == 99:
        pytest.skip("no mount namespace on this machine")
    one_line_error(result.returncode, result.stderr)
    assert "no space left on the device" in result.stderr
    # The tmpfs is gone with its namespace; what matters is what the run
    # said and that it stopped with the line, which the next test checks in
    # a folder that stays.


def test_a_failed_write_of_a_bundle_leaves_no_folder_and_no_partial(project, tmp_path, monkeypatch):
    import errno

    import fmu_moda.bundle.bode

    def disk_full(*arguments, **keywords):
        raise OSError(errno.ENOSPC, "No space left on device", str(arguments[-1]))

    from fmu_moda.bundle import drawing, figure_cache

    monkeypatch.setattr(drawing, "drawers_wanted", lambda: 0)  # drawn here, where the patch applies
    monkeypatch.setattr(figure_cache, "restore", lambda key, path: False)  # drawn, not copied from the cache
    monkeypatch.setattr(fmu_moda.bundle.bode, "bode_figure", disk_full)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", tmp_path / "out", "--quiet")
    one_line_error(code, err)
    assert "no space left on the device" in err
    assert list(tmp_path.iterdir()) == []


def test_a_deeply_nested_workflow_is_one_line(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text("system: x\ncriteria: " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = run("deduce", path, "-o", tmp_path / "out")
    one_line_error(code, err)
    assert f"{path}:2: the YAML is nested more than 40 levels deep" in err


def test_a_closed_output_pipe_is_one_line(project):
    fmu = project / "fmus" / "quarter_car" / "TireR1.fmu"
    process = subprocess.Popen(
        [sys.executable, "-m", "fmu_moda.cli", "linearize", str(fmu), "--format", "json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    process.stdout.close()  # as `| head` does once it has read enough
    err = process.stderr.read()
    process.wait(timeout=600)
    one_line_error(process.returncode, err)
    assert "broken pipe" in err


def test_an_unexpected_failure_is_one_line_with_the_way_to_the_traceback(project, tmp_path, monkeypatch):
    import fmu_moda.pipeline.deduction

    def bug(*arguments, **keywords):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(fmu_moda.pipeline.deduction, "deduce_workflow", bug)
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", tmp_path / "out")
    one_line_error(code, err, expected_code=3)
    assert "internal error (ZeroDivisionError: division by zero)" in err and "FMU_MODA_DEBUG=1" in err
    monkeypatch.setenv("FMU_MODA_DEBUG", "1")
    code, _, err = run("deduce", project / "workflows" / WORKFLOW, "-o", tmp_path / "out")
    assert (
        code == 3
        and "Traceback" in err
        and err.endswith(
            "division by zero); this is a bug in fmu-moda: run "
            "again with FMU_MODA_DEBUG=1 to see the traceback, "
            "and report it\n"
        )
    )


# --------------------------------------------------------------------------- 3. and 4. bounded reads, no secrets


@pytest.mark.parametrize(
    "target, expected",
    [
        ("/dev/zero", "/dev/zero: is not a regular file"),
        ("/etc", "/etc: is a folder"),
    ],
)
def test_devices_and_folders_are_not_read(target, expected, tmp_path):
    code, _, err = run("deduce", target, "-o", tmp_path / "out")
    one_line_error(code, err)
    assert expected in err and not (tmp_path / "out").exists()


def test_a_password_file_is_not_echoed(tmp_path):
    secret = tmp_path / "shadow"
    secret.write_text("root:$y$j9T$SALTSALT$HASHHASHHASH:19700:0:99999:7:::\nbin:*:19700:0:99999:7:::\n")
    passwd = tmp_path / "passwd"
    passwd.write_text("root:x:0:0:root:/root:/bin/bash\nalice:x:1000:1000:Alice Secret:/home/alice:/bin/sh\n")
    for path in (secret, passwd):
        code, _, err = run("deduce", path, "-o", tmp_path / "out")
        one_line_error(code, err)
        assert "is not a YAML workflow" in err
        assert "HASH" not in err and "Alice" not in err and "root:" not in err


def test_a_billion_laughs_under_algorithm_is_refused_in_bounded_memory(tmp_path):
    lines = ['lol: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 10)]
    path = tmp_path / "laughs.yaml"
    path.write_text("system: x\nalgorithm:\n" + "".join(f"  {line}\n" for line in lines))
    # In a child limited to 2 GiB of address space: an expansion would run out of it.
    limit = "import resource; resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30)); "
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            limit + "import sys; from fmu_moda.cli import main; sys.exit(main(sys.argv[1:]))",
            "deduce",
            str(path),
            "-o",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    one_line_error(result.returncode, result.stderr)
    assert "stands for more than 100,000 values" in result.stderr


def test_a_huge_workflow_is_refused_without_parsing(tmp_path):
    path = tmp_path / "huge.yaml"
    with open(path, "w") as stream:
        stream.write("system: x\ncomponents:\n")
        for k in range(60_000):
            stream.write(f"  - {{name: C{k}, variants: [c.fmu]}}\n")
    code, _, err = run("deduce", path, "-o", tmp_path / "out")
    one_line_error(code, err)
    assert "is larger than 1,048,576 bytes" in err


# --------------------------------------------------------------------------- 5. signals during vendor code


@pytest.fixture(scope="module")
def hanging_fmu(project, tmp_path_factory) -> Path:
    """TireR1 whose fmi2GetDerivatives never returns, compiled on first use."""
    folder = tmp_path_factory.mktemp("hanging")
    return misbehaving(project / "fmus" / "quarter_car" / "TireR1.fmu", folder / "TireR1.fmu", "hang")


def _start_and_signal(command: list[str], tmp_path: Path, number: int) -> tuple[subprocess.Popen, str]:
    """Start ``command``, wait until it is inside the hanging FMU call, send
    the signal; return the finished process and its stderr."""
    marker = tmp_path / "inside-the-fmu"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    environment = {**os.environ, MARKER_VARIABLE: str(marker), "TMPDIR": str(scratch)}
    process = subprocess.Popen(
        [sys.executable, "-m", "fmu_moda.cli", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=environment,
    )
    deadline = time.monotonic() + 600  # a bound for a broken build, not a timing
    while not marker.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the FMU call was never reached"
        time.sleep(0.05)
    process.send_signal(number)
    _, err = process.communicate(timeout=600)
    assert list(scratch.iterdir()) == []  # every scratch folder removed
    return process, err


@pytest.mark.parametrize(
    "number, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_a_signal_ends_a_hanging_fmu_call_cleanly(hanging_fmu, tmp_path, number, code, word):
    output = tmp_path / "model.json"
    process, err = _start_and_signal(
        ["linearize", str(hanging_fmu), "--format", "json", "-o", str(output)], tmp_path, number
    )
    assert process.returncode == code, err
    assert err.count("\n") == 1 and word in err and "Traceback" not in err
    assert not output.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["inside-the-fmu", "tmp"]


def test_ctrl_c_during_a_deduction_keeps_the_previous_bundle(project, bundle, hanging_fmu, tmp_path):
    text = (project / "workflows" / WORKFLOW).read_text()
    text = text.replace("../fmus/quarter_car/TireR1.fmu", str(hanging_fmu))
    text = text.replace("../fmus/", f"{project}/fmus/")
    workflow = tmp_path / "hanging.yaml"
    workflow.write_text(text)
    before = snapshot(bundle)
    process, err = _start_and_signal(["deduce", str(workflow), "-o", str(bundle)], tmp_path, signal.SIGINT)
    assert process.returncode == 130, err
    assert "interrupted" in err.splitlines()[-1] and "Traceback" not in err
    assert snapshot(bundle) == before
    assert [p.name for p in bundle.parent.iterdir() if p.name.startswith(".bundle")] == []


def test_ctrl_c_during_the_second_workflow_keeps_the_first_ones_bundle(project, hanging_fmu, tmp_path):
    # The interrupt ends the command (it is no workflow's failure to go on
    # from); the bundle already written stays whole, the second leaves nothing.
    text = (project / "workflows" / WORKFLOW).read_text()
    hanging = tmp_path / "hanging.yaml"
    hanging.write_text(
        text.replace("../fmus/quarter_car/TireR1.fmu", str(hanging_fmu)).replace("../fmus/", f"{project}/fmus/")
    )
    out = tmp_path / "out"
    process, err = _start_and_signal(
        ["deduce", "--no-figures", str(project / "workflows" / WORKFLOW), str(hanging), "-o", str(out)],
        tmp_path,
        signal.SIGINT,
    )
    assert process.returncode == 130, err
    assert "interrupted" in err.splitlines()[-1] and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == [Path(WORKFLOW).stem]
    first = out / Path(WORKFLOW).stem
    assert (first / MANIFEST_FILE).is_file() and json.loads((first / "deduction.json").read_text())["passed"]


# --------------------------------------------------------------------------- 8. the smaller things


def test_help_version_and_a_folder_that_is_not_an_fmu(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    description = capsys.readouterr().out.split("\n\n")[1]
    assert description.startswith("Deduce the simplest physically meaningful linear model")
    assert description.rstrip().endswith("(IO-MODA).")
    with pytest.raises(SystemExit) as exited:
        main(["--version"])
    assert exited.value.code == 0
    from fmu_moda.version import __version__

    assert capsys.readouterr().out == f"fmu-moda {__version__}\n"
    code, _, err = run("linearize", Path(__file__).parent)
    one_line_error(code, err)
    assert "is a folder but not an FMU" in err


def test_the_readme_says_what_the_messages_say(monkeypatch):
    readme = (REPOSITORY / "README.md").read_text()
    from fmu_moda.bundle import container
    from fmu_moda.errors import UserError

    monkeypatch.setitem(sys.modules, "fmu_manipulation_toolbox.container", None)  # the extra not installed
    with pytest.raises(UserError) as missing:
        container._toolbox()
    assert "pip install -e '.[container]'" in str(missing.value) and "pip install -e '.[container]'" in readme
    for fact in ("FMU_MODA_CACHE", "FMU_MODA_DEBUG", "| 130 |", "| 2 |", "| 3 |", "1 MiB", MANIFEST_FILE):
        assert fact in readme, fact


# --------------------------------------------------------------------------- 9. single output files: -o, --junit


def _vendor_fmu(example: Path, path: Path) -> Path:
    """An FMU of another tool: the example's files, zipped again by that tool."""
    import zipfile

    with zipfile.ZipFile(example) as source, zipfile.ZipFile(path, "w") as target:
        for name in source.namelist():
            data = source.read(name)
            if name == "modelDescription.xml":
                data = data.replace(b'generationTool="fmu-moda', b'generationTool="Vendor tool, not fmu-moda')
            target.writestr(name, data)
    return path


def _make_target(kind: str, path: Path, example_fmu: Path) -> Path:
    import stat

    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("only root can make a device node (os.mknod)")
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    elif kind == "link to /dev/null":
        path.symlink_to(os.devnull)
    elif kind == "vendor FMU":
        _vendor_fmu(example_fmu, path)
    elif kind == "workflow":
        shutil.copy(REPOSITORY / "workflows" / WORKFLOW, path)
    elif kind == "folder":
        path.mkdir()
        (path / "mine.txt").write_text("kept")
    return path


def _identity(path: Path) -> tuple:
    import stat

    status = os.lstat(path)
    return (
        status.st_ino,
        stat.S_IFMT(status.st_mode),
        status.st_rdev,
        path.read_bytes()
        if stat.S_ISREG(status.st_mode)
        else os.readlink(path)
        if stat.S_ISLNK(status.st_mode)
        else sorted(p.name for p in path.iterdir())
        if stat.S_ISDIR(status.st_mode)
        else None,
    )


TARGETS = {
    "fifo": "is a named pipe (FIFO), not a file",
    "device": "is a character device, not a file",
    "link to /dev/null": f"is a symbolic link to {os.devnull}, which is a character device",
    "vendor FMU": "exists and fmu-moda did not write it; fmu-moda does not overwrite it",
    "workflow": "exists and fmu-moda did not write it; fmu-moda does not overwrite it",
    "folder": "is a folder; give a file name such as",
}


def _command(name: str, example_fmus, tmp_path: Path) -> list:
    if name == "export":  # a copy of the source, so that nothing is written beside the project's
        source = Path(shutil.copy(REPOSITORY / "fmus" / "quarter_car" / "Tire.mo", tmp_path / "Tire.mo"))
        return ["export", source, "--model", "TireR1"]
    return ["linearize", example_fmus["TireR1"], "--format", "json"]


@pytest.mark.parametrize("kind", list(TARGETS))
@pytest.mark.parametrize("command", ["linearize", "export"])
def test_o_never_replaces_a_device_a_fifo_a_folder_or_a_users_file(example_fmus, tmp_path, command, kind):
    folder = tmp_path / "here"
    folder.mkdir()
    target = _make_target(kind, folder / "target", example_fmus["TireR1"])
    before = _identity(target)
    code, out, err = run(*_command(command, example_fmus, tmp_path), "-o", target)
    one_line_error(code, err)
    assert err.startswith(f"fmu-moda: error: -o {target}: {TARGETS[kind]}"), err
    assert out == "" and _identity(target) == before
    assert sorted(p.name for p in folder.iterdir()) == ["target"]  # no temporary file left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Tire.mo", "here"][command == "linearize" :]


@pytest.mark.parametrize("command", ["linearize", "export"])
def test_o_empty_is_one_line_and_writes_nothing(example_fmus, tmp_path, monkeypatch, command):
    monkeypatch.chdir(tmp_path)
    arguments = _command(command, example_fmus, tmp_path)
    listing = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(*arguments, "-o", "")
    one_line_error(code, err)
    assert "-o '': the path is empty; give the name of the file to write" in err and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == listing


@pytest.mark.parametrize(
    "arguments",
    [
        ["deduce", REPOSITORY / "workflows" / WORKFLOW, "--junit", ""],
        ["deduce", REPOSITORY / "workflows" / WORKFLOW, "-o", ""],
        ["batch", "study.yaml", "--junit", ""],
    ],
)
def test_deduce_and_batch_with_an_empty_path_are_one_line(tmp_path, monkeypatch, arguments):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(*arguments)
    one_line_error(code, err)
    assert "'': the path is empty" in err and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["fifo", "device", "link to /dev/null"])
def test_junit_never_replaces_a_device_or_a_fifo(project, tmp_path, kind):
    target = _make_target(kind, tmp_path / "results.xml", project / "fmus" / "quarter_car" / "TireR1.fmu")
    before = _identity(target)
    code, _, err = run(
        "deduce", project / "workflows" / WORKFLOW, "-o", tmp_path / "out", "--junit", target, "--quiet", "--no-figures"
    )
    one_line_error(code, err)
    assert err.startswith(f"fmu-moda: error: --junit {target}: {TARGETS[kind]}"), err
    assert _identity(target) == before and sorted(p.name for p in tmp_path.iterdir()) == ["results.xml"]


def test_o_replaces_what_fmu_moda_wrote_there_in_every_format(example_fmus, tmp_path):
    import numpy as np

    output = tmp_path / "tire.out"
    for form in ("json", "text", "npz", "json"):  # each run replaces the one before, whatever its format
        code, _, err = run("linearize", example_fmus["TireR1"], "--format", form, "-o", output)
        assert code == 0, err
    assert json.loads(output.read_text())["tool"]["command"] == "linearize"
    (tmp_path / "latest").symlink_to(output)  # a link to one is followed, and kept
    code, _, err = run("linearize", example_fmus["TireR1"], "--format", "npz", "-o", tmp_path / "latest")
    assert code == 0, err
    assert (tmp_path / "latest").is_symlink() and np.load(output)["A"].shape == (2, 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest", "tire.out"]


def test_export_replaces_an_fmu_it_exported_itself(tmp_path):
    source = Path(shutil.copy(REPOSITORY / "fmus" / "fig1" / "Oscillator.mo", tmp_path / "Oscillator.mo"))
    output = tmp_path / "Oscillator.fmu"
    for _ in range(2):
        code, _, err = run("export", source, "--model", "OscillatorR1", "-o", output)
        assert code == 0, err
    os.truncate(output, 100)  # changed since: no longer the exporter's
    before = _identity(output)
    code, _, err = run("export", source, "--model", "OscillatorR1", "-o", output)
    one_line_error(code, err)
    assert _identity(output) == before
    code, _, err = run("export", source, "--model", "OscillatorR1")  # the default path, beside the source
    assert code == 0, err
    (tmp_path / "OscillatorR1.fmu").write_bytes(b"the supplier's")
    code, _, err = run("export", source, "--model", "OscillatorR1")
    one_line_error(code, err)
    assert "OscillatorR1.fmu: exists and fmu-moda did not write it" in err
    assert (tmp_path / "OscillatorR1.fmu").read_bytes() == b"the supplier's"


# --------------------------------------------------------------------------- 11. signals while figures are drawn


@pytest.mark.parametrize(
    "number, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_a_signal_while_the_figures_are_drawn_keeps_the_previous_bundle_and_leaves_nothing(
    project, bundle, tmp_path, number, code, word
):
    # The figures are drawn into the staging folder beside OUTDIR by drawer
    # processes; the signal arrives once the first picture is there and the
    # others are still being drawn (the last of them takes some 100 ms on an
    # idle machine, longer on a busy one). None is copied from the figure
    # cache (fmu_moda.bundle.figure_cache), where the bundle's were kept.
    from fmu_moda.bundle import figure_cache
    from fmu_moda.cache_folder import cache_root

    shutil.rmtree(cache_root() / figure_cache.FOLDER, ignore_errors=True)
    before = snapshot(bundle)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    process = subprocess.Popen(
        [sys.executable, "-m", "fmu_moda.cli", "deduce", str(project / "workflows" / WORKFLOW), "-o", str(bundle)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(scratch)},
    )
    deadline = time.monotonic() + 600  # a bound for a broken build, not a timing
    while not any(bundle.parent.glob(".bundle.*.partial/figures/*.png")):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no figure was ever drawn"
        time.sleep(0.005)
    process.send_signal(number)
    _, err = process.communicate(timeout=600)
    assert process.returncode == code, err
    last = err.splitlines()[-1]
    assert word in last and "Traceback" not in err
    assert snapshot(bundle) == before  # the previous bundle, whole
    assert sorted(p.name for p in bundle.parent.iterdir()) == ["bundle", "tmp"]  # no staging folder beside it
    assert list(scratch.iterdir()) == []
