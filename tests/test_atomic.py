"""Atomic writes: old content or new, never half, and ordinary permissions."""

from __future__ import annotations

import os
import tempfile
import threading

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


def _dead_tag():
    """The tag a killed run of this host would have left: a process that has exited."""
    import subprocess
    import sys

    child = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    return atomic.tag().replace(f"-{os.getpid()}-", f"-{int(child.stdout)}-")


def test_a_folder_is_replaced_by_an_exchange_and_never_missing(tmp_path, monkeypatch):
    (tmp_path / "probe1").mkdir(), (tmp_path / "probe2").mkdir()
    if not atomic._renameat2(tmp_path / "probe1", tmp_path / "probe2", atomic._RENAME_EXCHANGE):
        pytest.skip("this system cannot exchange two folders atomically")
    for probe in ("probe1", "probe2"):
        (tmp_path / probe).rmdir()
    folder = tmp_path / "bundle"
    with atomic.staged_directory(folder) as staged:
        (staged / "a").write_text("1")
    seen = []
    real_rename = os.rename

    def watching_rename(source, target):  # only the fall-back renames; an exchange is one system call
        seen.append(folder.exists())
        real_rename(source, target)

    monkeypatch.setattr(atomic.os, "rename", watching_rename)
    with atomic.staged_directory(folder) as staged:
        (staged / "a").write_text("2")
    assert (folder / "a").read_text() == "2"
    assert seen == []  # one exchange, no pair of renames
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]


def test_without_an_exchange_the_fallback_replaces_the_folder_too(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_renameat2_function", None)
    folder = tmp_path / "bundle"
    for content in ("1", "2"):
        with atomic.staged_directory(folder) as staged:
            (staged / "a").write_text(content)
    assert (folder / "a").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]


def test_a_refused_previous_folder_is_put_back_whole(tmp_path):
    folder = tmp_path / "bundle"
    folder.mkdir()
    (folder / "mine.txt").write_text("keep me")

    def refuse(previous):
        assert (previous / "mine.txt").read_text() == "keep me"
        raise ValueError("not a bundle")

    with pytest.raises(ValueError):
        with atomic.staged_directory(folder, check_previous=refuse) as staged:
            (staged / "new").write_text("x")
    assert sorted(p.name for p in folder.iterdir()) == ["mine.txt"]
    assert (folder / "mine.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]


def test_keep_existing_drops_the_new_folder(tmp_path):
    folder = tmp_path / "entry"
    with atomic.staged_directory(folder) as staged:
        (staged / "a").write_text("first")
    with atomic.staged_directory(folder, keep_existing=True) as staged:
        (staged / "a").write_text("second")
    assert (folder / "a").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry"]


def test_debris_of_killed_runs_is_removed_and_nothing_else(tmp_path):
    folder = tmp_path / "bundle"
    folder.mkdir()
    dead, alive = _dead_tag(), atomic.tag()
    for name in (
        f".bundle.{dead}.abc.partial",
        f".bundle.{alive}.abc.partial",
        ".bundle.mine.partial",
        f".other.{dead}.abc.partial",
    ):
        (tmp_path / name).mkdir()
    atomic.remove_stale(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["bundle", f".bundle.{alive}.abc.partial", ".bundle.mine.partial", f".other.{dead}.abc.partial"]
    )


def test_a_folder_moved_aside_by_a_killed_run_is_put_back(tmp_path):
    old = tmp_path / f".bundle.{_dead_tag()}.old"
    old.mkdir()
    (old / "deduction.json").write_text("previous")
    atomic.remove_stale(tmp_path / "bundle")
    assert (tmp_path / "bundle" / "deduction.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]


def test_scratch_folders_are_removed_on_exit_and_after_a_kill(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic.tempfile, "tempdir", str(tmp_path))
    with pytest.raises(KeyboardInterrupt):
        with atomic.scratch_directory("build") as folder:
            (folder / "log").write_text("x")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    (tmp_path / f"fmu-moda-build-{_dead_tag()}-x1").mkdir()
    (tmp_path / f"fmu-moda-build-{atomic.tag()}-x2").mkdir()
    (tmp_path / "fmu-moda-notes").mkdir()
    atomic.remove_stale_scratch()
    assert sorted(p.name.split("-")[-1] for p in tmp_path.iterdir()) == ["notes", "x2"]


def test_what_a_run_has_open_is_registered_for_the_signal_handler(tmp_path):
    with atomic.staged_directory(tmp_path / "bundle") as staged:
        with atomic.scratch_directory("build") as scratch:
            assert {staged, scratch} <= atomic._registered
            atomic.remove_registered()
            assert not staged.exists() and not scratch.exists()
        staged.mkdir()  # so that the block can finish
    assert not atomic._registered


REPLACER = """
import sys
from pathlib import Path
from fmu_moda import atomic
folder, name = Path(sys.argv[1]), sys.argv[2]
for k in range(150):
    with atomic.staged_directory(folder) as staged:
        (staged / "who").write_text(name)
        (staged / "part2").write_text(name)
    assert folder.is_dir()  # never missing, whoever replaced it last
"""


def test_two_processes_replacing_one_folder_never_race(tmp_path):
    import subprocess
    import sys

    folder = tmp_path / "bundle"
    processes = [
        subprocess.Popen([sys.executable, "-c", REPLACER, str(folder), name], stderr=subprocess.PIPE, text=True)
        for name in ("first", "second")
    ]
    for process in processes:
        _, err = process.communicate(timeout=600)
        assert process.returncode == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]  # no stray .old or .partial
    assert sorted(p.name for p in folder.iterdir()) == ["part2", "who"]
    assert (folder / "who").read_text() == (folder / "part2").read_text()


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "without-renameat2"])
def test_a_write_with_a_check_keeps_what_the_check_refuses(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(atomic, "_renameat2_function", None)
    target = tmp_path / "out.txt"
    seen = []

    def only_old(previous):
        seen.append(previous.read_text())
        if previous.read_text() != "old":
            raise ValueError("not mine")

    atomic.write_text(target, "old")
    atomic.write_bytes(target, b"new", check_previous=only_old)
    assert target.read_text() == "new" and seen == ["old"]
    target.write_text("the user's")
    inode = target.stat().st_ino
    with pytest.raises(ValueError, match="not mine"):
        atomic.write_bytes(target, b"newer", check_previous=only_old)
    assert target.read_text() == "the user's" and target.stat().st_ino == inode
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    atomic.write_bytes(tmp_path / "absent.txt", b"first", check_previous=only_old)  # nothing to check
    assert (tmp_path / "absent.txt").read_text() == "first" and seen == ["old", "the user's"]


def _refusing(folder):
    if (folder / "mine.txt").exists():
        raise ValueError("not ours")


def test_a_previous_folder_that_a_killed_exchange_left_is_kept_with_the_users_file(tmp_path):
    # Defect: killed right after the exchange, the old OUTDIR sat at a
    # .partial name with a file the user had added during the run, and the
    # next run deleted it with that file.
    from fmu_moda.errors import UserError

    left = tmp_path / f".bundle.{_dead_tag()}.abc.partial"
    left.mkdir()
    (left / "mine.txt").write_text("notes added during the run")
    with pytest.raises(UserError, match=r"a killed fmu-moda run left beside .*bundle holds files fmu-moda did not"):
        with atomic.staged_directory(tmp_path / "bundle", check_previous=_refusing) as staged:
            (staged / "a").write_text("new")
    assert (left / "mine.txt").read_text() == "notes added during the run"
    assert not (tmp_path / "bundle").exists()


def test_a_staging_folder_that_a_killed_run_left_is_its_own_and_removed(tmp_path):
    # Marked while it was being written, a staging folder of a killed run is
    # removed by the next, whatever it holds; the marker is not put in place.
    with atomic.staged_directory(tmp_path / "bundle", check_previous=_refusing) as staged:
        assert (staged / atomic.STAGING_MARKER).is_file()
        (staged / "a").write_text("new")
    assert sorted(p.name for p in (tmp_path / "bundle").iterdir()) == ["a"]
    left = tmp_path / f".other.{_dead_tag()}.abc.partial"
    left.mkdir()
    (left / "mine.txt").write_text("half a bundle")
    atomic._mark_staging(left)  # as the killed run marked it
    with atomic.staged_directory(tmp_path / "other", check_previous=_refusing):
        pass
    assert not left.exists() and (tmp_path / "other").is_dir()


def test_a_folder_a_killed_run_left_with_nothing_but_folders_is_removed(tmp_path):
    left = tmp_path / f".bundle.{_dead_tag()}.abc.partial"
    (left / "figures").mkdir(parents=True)
    atomic.remove_stale(tmp_path / "bundle", check=_refusing)
    assert not left.exists()


def test_a_failed_write_into_a_staged_folder_names_the_folder(tmp_path):
    # Defect: "a file: no space left on the device" named no file.
    import errno

    from fmu_moda.errors import failure

    with pytest.raises(OSError) as raised:
        with atomic.staged_directory(tmp_path / "bundle"):
            raise OSError(errno.ENOSPC, "No space left on device")
    code, line = failure(raised.value)
    assert code == 2 and line.startswith(f"{tmp_path / 'bundle'}: no space left on the device")


def test_no_write_starts_after_the_signal_handler_removed_the_temporaries(tmp_path, monkeypatch):
    # Defect: after Ctrl-C during the figures, the command's thread (or a
    # drawer) wrote one more file into the removed staging folder, whose
    # parents write_bytes made again: a staging folder stayed beside OUTDIR.
    monkeypatch.setattr(atomic, "_ending", atomic.threading.Event())
    staging = atomic.register(tmp_path / ".bundle.staging.partial")
    staging.mkdir()
    atomic.remove_registered(final=True)
    assert not staging.exists()
    with pytest.raises(atomic.Ending):
        atomic.write_bytes(staging / "figures" / "bode.png", b"png")
    with pytest.raises(atomic.Ending):
        with atomic.staged_directory(tmp_path / "bundle"):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_file_being_written_as_the_signal_handler_runs_never_takes_its_name(tmp_path, monkeypatch):
    # Defect: Ctrl-C while the command's thread wrote a figure into the
    # staging folder: the handler's removal listed the folder, the thread
    # renamed its temporary to the figure's name (not in that listing), and
    # the folder, no longer empty, stayed beside OUTDIR. The rename is made
    # under the handler's lock, and refused once the run is ending. Here the
    # handler runs once the file is written, between its temporary and its name.
    monkeypatch.setattr(atomic, "_ending", atomic.threading.Event())
    staging = atomic.register(tmp_path / ".bundle.staging.partial")
    (staging / "figures").mkdir(parents=True)
    monkeypatch.setattr(atomic, "_ordinary_mode", lambda path, directory=False: atomic.remove_registered(final=True))
    with pytest.raises(atomic.Ending):
        atomic.write_bytes(staging / "figures" / "bode.png", b"png")
    assert list(tmp_path.iterdir()) == []
    atomic._ending.clear()
    staging = atomic.register(tmp_path / ".bundle.staging.partial")
    staging.mkdir()
    with pytest.raises(atomic.Ending):
        with atomic.staged_file(staging / "system.ssp") as staged:
            staged.write_bytes(b"zip")
    assert list(tmp_path.iterdir()) == []


def test_a_name_of_250_characters_can_be_written_whole_and_staged(tmp_path):
    # Defect: a valid 250-character OUTDIR name failed: the temporary name
    # beside it adds about 45 characters, past the 255 a name may have.
    name = "b" * 250
    with atomic.staged_directory(tmp_path / name) as staged:
        (staged / "deduction.json").write_text("{}")
    atomic.write_bytes(tmp_path / ("f" * 250), b"data")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "f" * 250])
    # and the debris of a killed run with such a name is found again
    dead = tmp_path / f".{atomic._stem(tmp_path / name)}.{_dead_tag()}.abc.partial"
    dead.mkdir()
    atomic.remove_stale(tmp_path / name)
    assert not dead.exists()


def test_no_temporary_is_made_once_the_run_is_ending(tmp_path, monkeypatch):
    # The signal handler removes what is registered, then the process ends;
    # a scratch folder asked for in the command's thread after that would
    # outlive the run. It is refused, and nothing is made.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with atomic.scratch_directory("kept") as folder:
        assert folder.parent == tmp_path and folder in atomic._registered
    assert not folder.exists() and folder not in atomic._registered
    monkeypatch.setattr(atomic, "_ending", threading.Event())
    atomic._ending.set()
    with pytest.raises(atomic.Ending):
        with atomic.scratch_directory("late"):
            pass
    # Nor a file, nor the folder it would go into (the handler removed it).
    with pytest.raises(atomic.Ending):
        atomic.write_bytes(tmp_path / "staging" / "model.mat", b"late")
    with pytest.raises(atomic.Ending):
        with atomic.staged_file(tmp_path / "staging" / "figure.png"):
            pass
    with pytest.raises(atomic.Ending):
        with atomic.staged_directory(tmp_path / "bundle"):
            pass
    assert list(tmp_path.iterdir()) == []
