"""Building a folder of Modelica sources: content-hash stamps and progress."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmu_moda.modelica import library

pytestmark = pytest.mark.slow  # builds FMUs or runs the command line end to end

REPOSITORY = Path(__file__).resolve().parents[1]


def copy_oscillator(tmp_path) -> Path:
    folder = tmp_path / "lib"
    folder.mkdir()
    (folder / "Oscillator.mo").write_text((REPOSITORY / "fmus/fig1/Oscillator.mo").read_text())
    return folder


def test_models_in_a_file_skip_comments():
    assert library.models_in(REPOSITORY / "fmus/quarter_car/Suspension.mo") == \
        ["SuspensionR0", "SuspensionR1", "SuspensionR2"]


def test_build_is_skipped_when_nothing_changed_and_redone_when_the_source_changes(tmp_path):
    folder = copy_oscillator(tmp_path)
    lines = []
    first = library.build_folder(folder, progress=lines.append)
    assert [o.built for o in first] == [True, True]
    assert lines[0] == f"[1/2] OscillatorR0: exporting {folder / 'Oscillator.mo'} ..."
    assert lines[-1].startswith(f"[2/2] OscillatorR1: built {folder / 'OscillatorR1.fmu'} in ")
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
    # One built here is rebuilt when its source changes.
    library.build_folder(folder, progress=lambda line: None, force=True)
    source = folder / "Oscillator.mo"
    source.write_text(source.read_text().replace('m(unit="kg") = 1 "Mass";', 'm(unit="kg") = 3 "Mass";'))
    assert [e.model for e in library.stale([supplier])] == ["OscillatorR1"]
