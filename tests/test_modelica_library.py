"""Building a folder of Modelica sources: content-hash stamps and progress."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmu_moda.errors import UserError
from fmu_moda.modelica import library

pytestmark = pytest.mark.slow  # builds FMUs or runs the command line end to end

REPOSITORY = Path(__file__).resolve().parents[1]


def copy_oscillator(tmp_path) -> Path:
    folder = tmp_path / "lib"
    folder.mkdir()
    (folder / "Oscillator.mo").write_text((REPOSITORY / "fmus/fig1/Oscillator.mo").read_text())
    return folder


def test_models_in_a_file_skip_comments():
    assert library.models_in(REPOSITORY / "fmus/quarter_car/Suspension.mo") == [
        "SuspensionR0",
        "SuspensionR1",
        "SuspensionR2",
    ]


def test_build_is_skipped_when_nothing_changed_and_redone_when_the_source_changes(tmp_path):
    folder = copy_oscillator(tmp_path)
    lines = []
    first = library.build_folder(folder, progress=lines.append)
    assert [o.built for o in first] == [True, True]
    # Each export is said as it starts; built in parallel (one process per
    # core), they finish in either order, counted as they do.
    for model in ("OscillatorR0", "OscillatorR1"):
        assert sum(line == f"{model}: exporting {folder / 'Oscillator.mo'} ..." for line in lines) == 1
    assert lines[0].endswith(": exporting " + str(folder / "Oscillator.mo") + " ...")
    counted = [line for line in lines if line.startswith("[")]
    assert [line[:5] for line in counted] == ["[1/2]", "[2/2]"]
    for model in ("OscillatorR0", "OscillatorR1"):
        built = [line for line in counted if line[6:].startswith(f"{model}: built {folder / (model + '.fmu')} in ")]
        assert len(built) == 1
        assert lines.index(f"{model}: exporting {folder / 'Oscillator.mo'} ...") < lines.index(built[0])
    stamp = (folder / library.STAMP_FILE).read_text()

    second = library.build_folder(folder, progress=lines.append)
    assert [o.built for o in second] == [False, False]
    assert lines[-1] == "[2/2] OscillatorR1: up to date"
    assert (folder / library.STAMP_FILE).read_text() == stamp

    source = folder / "Oscillator.mo"
    source.write_text(source.read_text().replace('m(unit="kg") = 1 "Mass";', 'm(unit="kg") = 2 "Mass";'))
    third = library.build_folder(folder, progress=lines.append)
    assert [o.built for o in third] == [True, True]

    (folder / "OscillatorR1.fmu").unlink()
    fourth = library.build_folder(folder, progress=lines.append)
    assert [o.built for o in fourth] == [False, True]


def test_ensure_fmu_builds_a_missing_example_and_ignores_foreign_fmus(tmp_path):
    folder = copy_oscillator(tmp_path)
    lines = []
    assert library.ensure_fmu(folder / "OscillatorR1.fmu", progress=lines.append)
    assert (folder / "OscillatorR1.fmu").is_file() and not (folder / "OscillatorR0.fmu").exists()
    assert any("built" in line for line in lines)
    lines.clear()
    assert library.ensure_fmu(folder / "OscillatorR1.fmu", progress=lines.append)
    assert lines == []  # up to date: silent
    assert not library.ensure_fmu(folder / "Supplier.fmu")


def test_a_foreign_fmu_beside_a_source_of_the_same_name_is_never_overwritten(tmp_path):
    folder = copy_oscillator(tmp_path)
    supplier = folder / "OscillatorR1.fmu"
    supplier.write_bytes(b"the supplier's own FMU")
    assert library.stale([supplier]) == []
    assert library.ensure_fmu(supplier, progress=lambda line: None)
    assert supplier.read_bytes() == b"the supplier's own FMU"
    # Not even a forced build replaces it (before anything is built).
    with pytest.raises(UserError, match=r"OscillatorR1.fmu: is not the FMU fmu-moda built .* move it away"):
        library.build_folder(folder, progress=lambda line: None, force=True)
    assert supplier.read_bytes() == b"the supplier's own FMU" and not (folder / "OscillatorR0.fmu").exists()
    # One built here is rebuilt when its source changes.
    supplier.unlink()
    library.build_folder(folder, progress=lambda line: None)
    source = folder / "Oscillator.mo"
    source.write_text(source.read_text().replace('m(unit="kg") = 1 "Mass";', 'm(unit="kg") = 3 "Mass";'))
    assert [e.model for e in library.stale([supplier])] == ["OscillatorR1"]


def test_models_built_in_parallel_are_those_built_one_by_one(tmp_path):
    # The same sources give the same model descriptions (GUIDs from the
    # source), whether exported in this process or in two build processes.
    import zipfile

    (tmp_path / "one").mkdir(), (tmp_path / "two").mkdir()
    one, two = copy_oscillator(tmp_path / "one"), copy_oscillator(tmp_path / "two")
    library.build(library.entries(one), progress=lambda line: None, jobs=1)
    library.build(library.entries(two), progress=lambda line: None, jobs=2)

    def read(folder, model):
        return zipfile.ZipFile(folder / f"{model}.fmu").read("modelDescription.xml")

    for model in ("OscillatorR0", "OscillatorR1"):
        assert read(one, model) == read(two, model)
    assert library.stale(folder / f"{m}.fmu" for folder in (one, two) for m in ("OscillatorR0", "OscillatorR1")) == []


def test_a_model_that_fails_in_a_build_process_is_one_user_error(tmp_path):
    folder = copy_oscillator(tmp_path)
    (folder / "Broken.mo").write_text("model Broken\n  Real x;\nequation\n  der(x) = y;\nend Broken;\n")
    with pytest.raises(UserError, match="y"):
        library.build(library.entries(folder), progress=lambda line: None, jobs=2)


def test_ctrl_c_during_a_parallel_build_leaves_only_stamped_fmus(tmp_path):
    # Interrupted once the first model is built: exit code 130, one line, no
    # staging file left, and every FMU in place has its stamp (an FMU without
    # one would look foreign and never be rebuilt).
    import json
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "lib"
    folder.mkdir()
    for source in ("fig1/Coupling.mo", "fig1/Oscillator.mo"):
        (folder / Path(source).name).write_text((REPOSITORY / "fmus" / source).read_text())
    run = subprocess.Popen(
        [sys.executable, "-m", "fmu_moda.cli", "export", str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not any(folder.glob("*.fmu")) and time.monotonic() < deadline:
        time.sleep(0.05)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130 and "interrupted" in err and "Traceback" not in err

    def staging():
        return [
            path.name
            for path in folder.iterdir()
            if path.name.startswith(".") and "fmu-moda-" in path.name and path.name != library.STAMP_FILE
        ]

    # The build processes stop within 0.2 s of their parent, removing what
    # they wrote; 30 s is for a machine that is very busy.
    deadline = time.monotonic() + 30
    while staging() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not staging()
    stamps = json.loads((folder / library.STAMP_FILE).read_text())
    assert {fmu.stem for fmu in folder.glob("*.fmu")} <= set(stamps)


def test_a_vendor_fmu_copied_over_a_built_one_is_not_rebuilt_over(tmp_path):
    # Defect: a vendor's FMU copied over the built one, and a comment added
    # to the source: export rebuilt and replaced it (the stamp named the
    # model, not the file built), and the automatic build of deduce too.
    import json

    folder = copy_oscillator(tmp_path)
    library.build_folder(folder, progress=lambda line: None)
    built = folder / "OscillatorR1.fmu"
    vendor = b"PK a vendor's FMU"
    built.write_bytes(vendor)
    source = folder / "Oscillator.mo"
    source.write_text(source.read_text() + "\n// a comment\n")
    with pytest.raises(UserError, match="is not the FMU fmu-moda built"):
        library.build_folder(folder, progress=lambda line: None)
    assert library.stale([built]) == []  # deduce uses it as it is
    assert library.ensure_fmu(built, progress=lambda line: None)
    assert built.read_bytes() == vendor
    # A stamp edited by hand to name the vendor file's digest proves nothing.
    stamps = json.loads((folder / library.STAMP_FILE).read_text())
    import hashlib

    stamps["OscillatorR1"]["fmu_sha256"] = hashlib.sha256(vendor).hexdigest()
    (folder / library.STAMP_FILE).write_text(json.dumps(stamps))
    with pytest.raises(UserError, match="is not the FMU fmu-moda built"):
        library.build_folder(folder, progress=lambda line: None, force=True)
    assert built.read_bytes() == vendor
    # The other model, built and unchanged, is still fmu-moda's: rebuilt when asked.
    assert library.is_current(library.LibraryEntry(source, "OscillatorR0", folder / "OscillatorR0.fmu")) is False
    built.unlink()
    library.build_folder(folder, progress=lambda line: None)
    assert library.stale([built, folder / "OscillatorR0.fmu"]) == []
