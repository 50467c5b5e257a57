"""Atomic file and folder writes: a reader sees the old content or the new,
never half of either, and a failed run leaves nothing that looks finished.

Every temporary thing fmu-moda makes (a staged file or folder beside its
target, a scratch folder in the system's temporary folder) carries a tag
naming this host and process, ``fmu-moda-<host>-<pid>-<random>``. That tag
is how a later run tells debris of a killed run (its process is gone) from
the work of a run still going, and how it knows that the debris is
fmu-moda's own: nothing without the tag is ever removed.

While a temporary thing exists it is registered here, so that the command
line can remove it when a signal ends the run (:func:`remove_registered`).
"""

from __future__ import annotations

import contextvars
import ctypes
import errno
import os
import re
import secrets
import shutil
import socket
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

#: Temporary names: ``fmu-moda-<host>-<pid>-<random>``.
_TAG = re.compile(r"fmu-moda-(?P<host>[A-Za-z0-9]*)-(?P<pid>[0-9]+)-[0-9a-f]{8}")

#: Held while a staged folder is put in place, and by the signal handler
#: while it removes what is registered, so that the two never overlap.
commit_lock = threading.RLock()
_registered: set[Path] = set()


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:32]


def tag() -> str:
    """A fresh temporary-name tag of this host and process."""
    return f"fmu-moda-{_host()}-{os.getpid()}-{secrets.token_hex(4)}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _ordinary_mode(path: Path, directory: bool = False) -> None:
    """Give a temporary file or folder (created private) the mode a plain
    ``open``/``mkdir`` would have given it."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


#: Longest part of a name that temporary names beside it repeat: with the
#: run's tag and suffix they stay within the 255 bytes a name may have.
_STEM_BYTES = 120


def _stem(path: Path) -> str:
    """``path``'s name as the names of its temporaries begin: whole if short,
    else its first characters and a digest of the whole (a valid OUTDIR
    name of 250 characters failed, its temporary name too long)."""
    name = path.name
    if len(name.encode("utf-8")) <= _STEM_BYTES:
        return name
    import hashlib

    digest = hashlib.sha256(name.encode("utf-8", "surrogateescape")).hexdigest()[:12]
    head = name.encode("utf-8")[: _STEM_BYTES - 13].decode("utf-8", "ignore")
    return f"{head}~{digest}"


def register(path: str | Path) -> Path:
    """Have :func:`remove_registered` remove ``path`` too (a temporary file
    made elsewhere) until :func:`unregister`."""
    path = Path(path)
    with commit_lock:
        _registered.add(path)
    return path


def unregister(path: str | Path) -> None:
    with commit_lock:
        _registered.discard(Path(path))


@contextmanager
def _registered_path(path: Path):
    register(path)
    try:
        yield path
    finally:
        unregister(path)


#: Set once the signal handler has removed the run's temporaries: no write
#: may start after it, or one still running in the command's thread would
#: create its folder again (write_bytes makes the parents of what it writes).
_ending = threading.Event()


class Ending(BaseException):
    """A write asked for after the run's temporaries were removed (the
    process is about to end on a signal)."""


def _refuse_if_ending() -> None:
    if _ending.is_set():
        raise Ending()


def _temporary_beside(path: Path, suffix: str) -> tuple[int, Path]:
    """A new temporary file beside ``path`` (its folder made if need be),
    open and registered: made under the lock the signal handler holds while
    it removes what is registered, and refused once the run is ending, so a
    temporary made in the command's thread as the handler runs is either
    removed by it or never made (nor its folder made again)."""
    with commit_lock:
        _refuse_if_ending()
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{_stem(path)}.{tag()}.", suffix=suffix, dir=path.parent)
        _registered.add(Path(temporary))
    return handle, Path(temporary)


def remove_registered(final: bool = False) -> None:
    """Remove every temporary file and folder that exists right now; with
    ``final`` (the process is about to end), refuse every write from then on.

    For the command line's signal handler: the caller holds
    :data:`commit_lock`, so no staged folder is half-way into place.
    """
    with commit_lock:
        if final:
            _ending.set()
        for path in list(_registered):
            _remove(path)
        _registered.clear()


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            path.unlink()
        except OSError:
            pass


def _is_stale(name: str) -> bool:
    """True if ``name`` carries a tag of this host whose process is gone."""
    match = _TAG.search(name)
    if not match or match["host"] != _host():
        return False
    pid = int(match["pid"])
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # alive, of another user
        return False
    return False


# --------------------------------------------------------------------------- files

#: Whether :func:`write_bytes` flushes each file to the disk before it takes its name.
_synced = contextvars.ContextVar("fmu_moda_atomic_synced", default=True)


@contextmanager
def unsynced():
    """Writes in this block (this thread's) are atomic but not flushed to the
    disk (no ``fsync``): for a scratch folder whose files are read back and
    removed, where a flush only costs time (a batch case's bundle: its six
    files took 22 ms of fsync, and 25 ms to remove, under cProfile)."""
    token = _synced.set(False)
    try:
        yield
    finally:
        _synced.reset(token)


def write_bytes(path: str | Path, data: bytes, check_previous=None) -> Path:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename.

    Parameters
    ----------
    path : path-like
    data : bytes
    check_previous : callable, optional
        Called with the path of what ``path`` held (a file, or anything else)
        at the moment the new file takes its place, once it has been moved
        aside. If it raises, what ``path`` held is put back unchanged, the new
        file removed, and the error propagates. Without it, whatever is at
        ``path`` is replaced. See :func:`_put_file_in_place`.
    """
    path = Path(path)
    handle, temporary = _temporary_beside(path, ".partial")
    # Whether ``temporary`` holds what this run wrote (and may be removed).
    ours = [True]
    with _registered_path(Path(temporary)):
        try:
            with os.fdopen(handle, "wb") as stream:
                stream.write(data)
                stream.flush()
                if _synced.get():
                    os.fsync(stream.fileno())
            _ordinary_mode(Path(temporary))
            if check_previous is None:
                # Under the handler's lock: a rename as it removes the
                # folder would leave the file, and so the folder, behind.
                with commit_lock:
                    _refuse_if_ending()
                    os.replace(temporary, path)
            else:
                with commit_lock:
                    _put_file_in_place(Path(temporary), path, check_previous, ours)
        except BaseException as problem:
            if ours[0]:
                Path(temporary).unlink(missing_ok=True)
            if isinstance(problem, OSError) and problem.filename is None:
                problem.filename = os.fspath(path)  # a failed write or fsync names no file
            raise
    return path


def _put_file_in_place(staged: Path, path: Path, check_previous, ours: list) -> None:
    """Rename the complete file ``staged`` onto ``path``, but only over what
    ``check_previous`` accepts.

    Where ``path`` exists, the two are exchanged in one system call
    (renameat2), the previous thing is checked where ``staged`` was, and
    exchanged back if refused: nothing can slip in between the check and
    the replacement. Where nothing exists, the file is renamed without
    replacing (renameat2's RENAME_NOREPLACE, else a hard link), so that
    something that appears meanwhile is checked in turn. Where the system
    can do neither, the check is made just before a plain rename.
    ``ours[0]`` says whether ``staged`` still holds the new file. The caller
    holds :data:`commit_lock`.
    """
    for _ in range(10):  # another process may create or replace ``path`` meanwhile
        if os.path.lexists(path):
            if _renameat2(staged, path, _RENAME_EXCHANGE):
                ours[0] = False  # ``staged`` now holds what ``path`` held
                unregister(staged)  # the signal handler must not remove it
                try:
                    check_previous(staged)
                except BaseException:
                    try:
                        back = _renameat2(staged, path, _RENAME_EXCHANGE)  # the new file at ``staged`` again
                    except OSError:
                        back = False
                    if not back:
                        raise OSError(
                            errno.EIO, f"could not put back what was there; it is now at {staged}", os.fspath(path)
                        ) from None
                    ours[0] = True
                    register(staged)
                    raise
                staged.unlink(missing_ok=True)  # the previous file, accepted
                return
            check_previous(path)
            os.replace(staged, path)
            return
        try:
            if _renameat2(staged, path, _RENAME_NOREPLACE):
                return
        except FileExistsError:
            continue
        try:
            os.link(staged, path)
        except FileExistsError:
            continue
        except OSError:  # a file system without hard links
            os.replace(staged, path)
            return
        staged.unlink()
        return
    raise OSError(errno.EBUSY, "other processes keep replacing it", os.fspath(path))


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


@contextmanager
def staged_file(path: str | Path):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    For writers that insist on a file name of their own (zip archives,
    matplotlib). On any error the temporary file is removed.
    """
    path = Path(path)
    handle, temporary = _temporary_beside(path, path.suffix)
    os.close(handle)
    with _registered_path(Path(temporary)):
        try:
            yield Path(temporary)
            _ordinary_mode(Path(temporary))
            with commit_lock:  # as in write_bytes
                _refuse_if_ending()
                os.replace(temporary, path)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise


# --------------------------------------------------------------------------- folders

_RENAME_NOREPLACE, _RENAME_EXCHANGE, _AT_FDCWD = 1, 2, -100


def _renameat2(source: Path, target: Path, flags: int) -> bool:
    """Linux's renameat2(2); False where the system or file system lacks it.

    Python's ``os`` has no renameat2, and no maintained package wraps it, so
    it is called through ctypes. Exchanging two folders in one system call
    is the only way to replace a folder without a moment in which it is
    missing.
    """
    if _renameat2_function is None:
        return False
    result = _renameat2_function(_AT_FDCWD, os.fsencode(source), _AT_FDCWD, os.fsencode(target), ctypes.c_uint(flags))
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), os.fspath(target))


def _load_renameat2():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    except OSError:
        return None


_renameat2_function = _load_renameat2()


def _put_in_place(staging: Path, path: Path) -> Path | None:
    """Move the complete folder ``staging`` onto ``path``.

    Returns where the previous ``path`` now is (to be checked and removed by
    the caller), or None if there was none. ``path`` is never missing in
    between where the system can exchange two folders atomically; elsewhere
    the previous folder waits under a tagged ``.old`` name, which the next
    run puts back if this one is killed between the two renames.
    """
    for _ in range(10):  # another process may create or replace ``path`` meanwhile
        if path.exists() or path.is_symlink():
            if _renameat2(staging, path, _RENAME_EXCHANGE):
                return staging
            old = path.with_name(f".{_stem(path)}.{tag()}.old")
            os.rename(path, old)
            try:
                os.rename(staging, path)
            except OSError:
                os.rename(old, path)
                raise
            return old
        try:
            if _renameat2(staging, path, _RENAME_NOREPLACE) or _rename_if_absent(staging, path):
                return None
        except FileExistsError:
            continue
    raise OSError(errno.EBUSY, "other processes keep replacing it", os.fspath(path))


def _rename_if_absent(staging: Path, path: Path) -> bool:
    if path.exists():
        raise FileExistsError(errno.EEXIST, "exists", os.fspath(path))
    try:
        os.rename(staging, path)  # refuses a non-empty folder that appeared meanwhile
    except OSError as problem:
        if problem.errno in (errno.ENOTEMPTY, errno.EEXIST):
            raise FileExistsError(errno.EEXIST, "exists", os.fspath(path)) from None
        raise
    return True


#: A signed file in each staging folder until it is put in place: what a
#: killed run left with it is this run's to remove; a folder left without it
#: may be the previous OUTDIR that a killed run had exchanged.
STAGING_MARKER = ".fmu-moda-staging"


def _mark_staging(folder: Path) -> None:
    from . import provenance  # lazily: provenance keeps its key in the cache folder, which uses this module

    (folder / STAGING_MARKER).write_text(provenance.sign({"staging": folder.name}))


def _marked_staging(folder: Path) -> bool:
    from . import provenance

    marker = folder / STAGING_MARKER
    try:
        if marker.is_symlink() or marker.stat().st_size > 1024:
            return False
        return provenance.verify({"staging": folder.name}, marker.read_text())
    except (OSError, UnicodeDecodeError):
        return False


def _holds_anything_but_folders(folder: Path) -> bool:
    """Whether anything but (empty) folders is below ``folder``; links are not followed."""
    for _, _, files in os.walk(folder):
        if files:  # os.walk lists links, sockets and the like among the files
            return True
    return False


def remove_stale(path: str | Path, check=None) -> None:
    """Remove the staging debris of killed runs beside ``path``, and put
    back a previous ``path`` that a killed run had moved aside.

    With ``check`` (see :func:`staged_directory`), a folder a killed run
    left that is not a marked staging folder of its own (it may be the
    previous ``path``, moved aside by the exchange, with a file the user
    added meanwhile) is removed only if ``check`` accepts it; otherwise it
    is kept and a :class:`~fmu_moda.errors.UserError` names it.
    """
    path = Path(path)
    parent = path.parent
    if not parent.is_dir():
        return
    prefix = f".{_stem(path)}."
    try:
        names = sorted(entry.name for entry in os.scandir(parent) if entry.name.startswith(prefix))
    except OSError:
        return
    for name in names:
        rest = name[len(prefix) :]
        if not _TAG.match(rest) or not _is_stale(rest):
            continue
        leftover = parent / name
        if name.endswith(".old") and not (path.exists() or path.is_symlink()):
            try:
                os.rename(leftover, path)
                continue
            except OSError:
                pass
        if (
            check is not None
            and leftover.is_dir()
            and not leftover.is_symlink()
            and not _marked_staging(leftover)
            and _holds_anything_but_folders(leftover)
        ):
            try:
                check(leftover)
            except Exception:
                from .errors import UserError

                raise UserError(
                    f"{leftover}: a folder that a killed fmu-moda run left beside {path} holds files "
                    "fmu-moda did not write; it is kept: move what you need out of it, then remove "
                    "it"
                ) from None
        _remove(leftover)


def remove_stale_scratch() -> None:
    """Remove the scratch folders that killed runs left in the temporary folder."""
    root = Path(tempfile.gettempdir())
    try:
        names = [entry.name for entry in os.scandir(root) if entry.name.startswith("fmu-moda-")]
    except OSError:
        return
    for name in names:
        if _TAG.search(name) and _is_stale(name):
            _remove(root / name)


@contextmanager
def staged_directory(path: str | Path, check_previous=None, keep_existing: bool = False):
    """Yield an empty temporary folder; on success it replaces ``path`` whole.

    The old ``path``, if any, stays untouched until the new one is complete.
    On any error the temporary folder is removed and ``path`` is unchanged.

    Parameters
    ----------
    path : path-like
        The folder to write.
    check_previous : callable, optional
        Called with the previous folder once it has been moved aside, before
        it is removed. If it raises, the previous folder is put back, the new
        one removed, and the error propagates: this closes the window between
        an early check of ``path`` and its replacement.
    keep_existing : bool, optional
        If ``path`` exists when the new folder is complete, keep it and drop
        the new one (for content-addressed folders, which another process
        may have written meanwhile and may be using).
    """
    path = Path(path)
    _refuse_if_ending()
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path, check_previous)
    with commit_lock:  # made and registered as the handler can see it: see _temporary_beside
        _refuse_if_ending()
        temporary = Path(tempfile.mkdtemp(prefix=f".{_stem(path)}.{tag()}.", suffix=".partial", dir=path.parent))
        _registered.add(temporary)
    # Whether ``temporary`` holds what this run wrote (and may be removed).
    ours = True
    with _registered_path(temporary):
        try:
            if check_previous is not None:
                _mark_staging(temporary)
            yield temporary
            _ordinary_mode(temporary, directory=True)
            with commit_lock:
                if keep_existing and path.exists():
                    shutil.rmtree(temporary, ignore_errors=True)
                    return
                (temporary / STAGING_MARKER).unlink(missing_ok=True)  # not part of what is put in place
                previous = _put_in_place(temporary, path)
                ours = previous != temporary  # an exchange puts the previous folder there
                if previous is not None:
                    register(previous)
                    _check_or_put_back(previous, path, check_previous)
            if previous is not None:
                shutil.rmtree(previous, ignore_errors=True)
                unregister(previous)
        except BaseException as problem:
            if ours:
                shutil.rmtree(temporary, ignore_errors=True)
            if isinstance(problem, OSError) and problem.filename is None:
                problem.filename = os.fspath(path)  # a write into the folder that failed names no file (a full disk)
            raise


def _check_or_put_back(previous: Path, path: Path, check_previous) -> None:
    """Run ``check_previous`` on the folder moved aside; if it refuses, put
    that folder back at ``path`` and remove the new one."""
    if check_previous is None:
        return
    try:
        check_previous(previous)
    except BaseException:
        unregister(previous)  # the signal handler must not remove it
        moved = _put_in_place(previous, path)  # now the new folder is at ``moved``
        if moved is not None:
            shutil.rmtree(moved, ignore_errors=True)
        raise


@contextmanager
def scratch_directory(purpose: str):
    """A private folder in the system's temporary folder, removed on every
    exit of the block, by the signal handler, or, after a kill, by the next run.

    Examples
    --------
    >>> with scratch_directory("build") as folder:  # doctest: +SKIP
    ...     (folder / "log.txt").write_text("...")
    """
    # Made and registered under the lock the signal handler holds while it
    # removes what is registered: a folder made in the command's thread as
    # the handler runs is either removed by it or never made.
    with commit_lock:
        _refuse_if_ending()
        folder = Path(tempfile.mkdtemp(prefix=f"fmu-moda-{purpose}-{tag()}-"))
        _registered.add(folder)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        unregister(folder)
