"""Figures drawn once for the same content: PNG files kept in the cache folder.

A figure of a bundle is a pure function of what it is given (its models,
trace, frequency range, title, the gates' metric) and of the code and
libraries that draw it, in matplotlib's default style (the drawers use no
``matplotlibrc``; :func:`fmu_moda.bundle.drawing.default_style`). A warm
run of an unchanged workflow therefore asks for the very figures it drew
before: each is kept under ``<cache>/figures/`` as an entry of
:mod:`fmu_moda.cache_entries` named by the SHA-256 of its request, and a
request that matches one is copied from there instead of drawn (the same
bytes as drawing it again).

The request is the figure's function and its pickled arguments without the
PNG's path, together with the source of every fmu-moda module the drawers
load (:data:`SOURCES`) and the versions of Python, numpy, matplotlib and
Pillow. Anything else that differs (another cache folder's key, an entry
changed on disk) makes a figure drawn again, never another one shown.

The cache keeps at most :data:`MAX_ENTRIES` figures, the least recently
used going first. :func:`remember` notes, by workflow file, which figures
its last bundle had, so that :func:`drawn_before` can tell the ``deduce``
command that a warm run will not need the figures' drawers (see
:func:`fmu_moda.bundle.drawing.prestart`).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import pickle
import stat
import sys
from collections.abc import Iterable
from pathlib import Path

from .. import atomic, cache_entries
from ..cache_folder import cache_root
from . import drawing

#: The folder under the cache folder that holds the figures.
FOLDER = "figures"
#: At most this many figures are kept (about 150 kB each).
MAX_ENTRIES = 256
#: fmu-moda's modules that a drawer loads to draw any figure of a bundle,
#: relative to the package: their source is part of every figure's key.
SOURCES = (
    "__init__.py",
    "atomic.py",
    "errors.py",
    "version.py",
    "bundle/__init__.py",
    "bundle/bode.py",
    "bundle/drawing.py",
    "bundle/figure_style.py",
    "bundle/figures.py",
    "moda/__init__.py",
    "moda/frequency_response.py",
    "moda/intervals.py",
    "moda/linear_model.py",
)
#: The libraries whose version is part of every figure's key, by a file that holds it.
LIBRARIES = {"numpy": "version.py", "matplotlib": "_version.py", "PIL": "_version.py"}


@functools.lru_cache(maxsize=1)
def _drawing_code() -> bytes:
    """The digest of what draws the figures: :data:`SOURCES`, the libraries' versions, Python's."""
    digest = hashlib.sha256(sys.version.encode())
    package = Path(__file__).resolve().parents[1]
    for name in SOURCES:
        digest.update(name.encode() + b"\0" + (package / name).read_bytes())
    for library, version_file in LIBRARIES.items():
        spec = importlib.util.find_spec(library)  # not imported: found on the path
        folders = list(spec.submodule_search_locations or []) if spec else []
        found = [Path(folder) / version_file for folder in folders if (Path(folder) / version_file).is_file()]
        digest.update(library.encode() + b"\0" + (found[0].read_bytes() if found else b"missing"))
    return digest.digest()


def key(job: tuple[str, tuple, dict], path: Path) -> str:
    """The key of a drawing job of :mod:`fmu_moda.bundle.drawing` that writes
    ``path``: the SHA-256, in hexadecimal, of the drawing code and of the job
    pickled with ``path`` left out."""
    function, arguments, keywords = job
    request = (function, tuple(None if argument is path else argument for argument in arguments), keywords)
    return hashlib.sha256(_drawing_code() + pickle.dumps(request, pickle.HIGHEST_PROTOCOL)).hexdigest()


def _is_key(text) -> bool:
    return isinstance(text, str) and len(text) == 64 and set(text) <= set("0123456789abcdef")


def _entry(figure_key: str) -> Path:
    return cache_root() / FOLDER / f"{figure_key}.png"


def restore(figure_key: str, path: Path) -> bool:
    """Write the figure kept under ``figure_key`` to ``path``; False if there is none."""
    entry = _entry(figure_key)
    data = cache_entries.read(entry)
    if data is None:
        return False
    atomic.write_bytes(path, data)
    try:
        os.utime(entry)  # recently used: the last to go
    except OSError:
        pass
    return True


def keep(figure_key: str, path: Path) -> None:
    """Keep the figure just drawn to ``path`` under ``figure_key``, and
    forget the least recently used beyond :data:`MAX_ENTRIES`. A cache
    folder that cannot be written keeps nothing."""
    try:
        data = path.read_bytes()
    except OSError:
        return
    cache_entries.store(_entry(figure_key), data)
    _forget_beyond(MAX_ENTRIES)


def _forget_beyond(count: int) -> None:
    folder = cache_root() / FOLDER
    try:
        entries = [(entry.stat().st_mtime_ns, entry) for entry in folder.glob("*.png")]
    except OSError:
        return
    entries.sort()
    for _, entry in entries[: max(0, len(entries) - count)]:
        for stale in (entry, entry.with_name(entry.name + ".json")):
            try:
                stale.unlink()
            except OSError:  # gone already (another run forgot it too)
                pass


class Figures:
    """The figures of one bundle: those the cache holds copied from it, the
    others drawn by :func:`fmu_moda.bundle.drawing.start`, and kept by
    :meth:`keep_drawn` once they are written."""

    def __init__(self):
        #: The key of every figure asked for, in order.
        self.keys: list[str] = []
        self._drawn: list[tuple[str, Path]] = []

    def start(self, jobs: list[tuple[str, tuple, dict]]) -> drawing.Drawing:
        """Copy or start drawing ``jobs`` (each writes the one path among its arguments)."""
        missing = []
        for job in jobs:
            (path,) = [argument for argument in job[1] if isinstance(argument, Path)]
            figure_key = key(job, path)
            self.keys.append(figure_key)
            if not restore(figure_key, path):
                missing.append(job)
                self._drawn.append((figure_key, path))
        return drawing.start(missing)

    @property
    def drawing(self) -> bool:
        """Whether any figure asked for is being drawn (not copied)."""
        return bool(self._drawn)

    def keep_drawn(self) -> None:
        """Keep the figures drawn (call it once every drawing has been waited for)."""
        for figure_key, path in self._drawn:
            keep(figure_key, path)
        self._drawn.clear()


#: A workflow file larger than this gets no record (workflows are a few kB).
MAX_WORKFLOW_BYTES = 2**20


def _workflow_record(workflow: Path) -> Path | None:
    """Where :func:`remember` notes the figures of ``workflow``'s last bundle:
    named by the digest of its path and content; None unless it is a
    regular file of at most :data:`MAX_WORKFLOW_BYTES` (this runs before the
    workflow is checked: a device or a pipe given as one is not read here)."""
    try:
        descriptor = os.open(workflow, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        with os.fdopen(descriptor, "rb") as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):
                return None
            content = stream.read(MAX_WORKFLOW_BYTES + 1)
        place = str(workflow.resolve()).encode()
    except OSError:
        return None
    if len(content) > MAX_WORKFLOW_BYTES:
        return None
    digest = hashlib.sha256(place + b"\0" + content).hexdigest()
    return cache_root() / FOLDER / f"workflow-{digest}.json"


def remember(workflow: Path, keys: Iterable[str]) -> None:
    """Note the figures of ``workflow``'s bundle just written (for :func:`drawn_before`)."""
    record = _workflow_record(workflow)
    if record is None:
        return
    try:
        atomic.write_text(record, json.dumps(sorted(keys)))
    except OSError:  # a cache that cannot be written: the next run starts its drawers
        pass


def drawn_before(workflows: Iterable[Path]) -> bool:
    """Whether the last bundle of every one of ``workflows`` had figures that
    are all still kept: a hint that their figures need no drawing. If the
    models have changed since, their figures are drawn all the same."""
    for workflow in workflows:
        record = _workflow_record(Path(workflow))
        try:
            keys = json.loads(record.read_text()) if record is not None else None
        except (OSError, ValueError):
            return False
        if not isinstance(keys, list) or not all(
            _is_key(figure_key) and _entry(figure_key).is_file() for figure_key in keys
        ):
            return False
    return True
