"""Atomic writes: old content or new, never half, and ordinary permissions."""

from __future__ import annotations

import os

import pytest

from fmu_moda import atomic


def test_write_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "a" / "report.json"
    atomic.write_text(target, "old")
    atomic.write_text(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["report.json"]


def test_files_and_folders_get_the_mode_of_the_umask(tmp_path):
    mask = os.umask(0o022)
    try:
        path = atomic.write_bytes(tmp_path / "x.bin", b"1")
        with atomic.staged_directory(tmp_path / "bundle") as folder:
            (folder / "inner").write_text("2")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "bundle").stat().st_mode & 0o777 == 0o755


def test_staged_directory_keeps_the_old_folder_when_the_work_fails(tmp_path):
    folder = tmp_path / "bundle"
    with atomic.staged_directory(folder) as staged:
        (staged / "deduction.json").write_text("good")
    with pytest.raises(ValueError):
        with atomic.staged_directory(folder) as staged:
            (staged / "deduction.json").write_text("half")
            raise ValueError("failed")
    assert (folder / "deduction.json").read_text() == "good"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]


def test_staged_file_is_removed_on_failure(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic.staged_file(tmp_path / "out.png") as temporary:
            temporary.write_bytes(b"partial")
            raise RuntimeError
    assert list(tmp_path.iterdir()) == []
