"""Build a folder of Modelica sources into FMUs, rebuilding only what changed.

Every model in every ``.mo`` file under a folder becomes ``<model>.fmu``
beside its source. A stamp file per folder (``.fmu-moda-build.json``) records
a content hash of each build (the source text, the model name, the FMI
version and the exporter itself: its Python and C files, rumoca's and
sympy's versions), the built file's SHA-256 and a keyed digest of both
(:mod:`fmu_moda.provenance`). A model whose hash matches and whose FMU is
the file built is not rebuilt; an FMU in its place that fmu-moda did not
build (a supplier's, or one changed since) is never replaced. Built FMUs
are never committed; a fresh clone builds them on first use.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import selectors
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata, resources
from pathlib import Path

from .. import atomic, provenance
from ..errors import UserError

#: Progress lines when the caller gives no ``progress`` callback (:mod:`fmu_moda.logs`).
_log = logging.getLogger(__name__)

STAMP_FILE = ".fmu-moda-build.json"


@dataclass(frozen=True)
class LibraryEntry:
    """One model of the library and where its FMU goes."""

    source: Path
    model: str
    fmu: Path


@dataclass(frozen=True)
class BuildOutcome:
    entry: LibraryEntry
    built: bool  # False: it was up to date
    seconds: float


def models_in(source: str | Path) -> list[str]:
    """Names of the (non-partial) models and blocks declared in a ``.mo`` file."""
    text = Path(source).read_text(encoding="utf-8", errors="replace")
    text = re.sub(r"//[^\n]*|/\*.*?\*/", "", text, flags=re.S)
    return re.findall(r"^\s*(?:model|block)\s+(\w+)", text, flags=re.M)


def entries(folder: str | Path) -> list[LibraryEntry]:
    """Every model under ``folder``, in a stable order."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder of Modelica sources")
    found = []
    for source in sorted(folder.rglob("*.mo")):
        for model in models_in(source):
            found.append(LibraryEntry(source, model, source.with_name(f"{model}.fmu")))
    return found


def exporter_fingerprint() -> str:
    """A hash of the exporter's own code and of the versions it depends on.

    The versions come from the installed packages' metadata: importing sympy
    and rumoca only to ask would cost most of a warm run.
    """
    digest = hashlib.sha256(f"rumoca {metadata.version('rumoca')} sympy {metadata.version('sympy')}".encode())
    package = resources.files("fmu_moda.modelica")
    for name in sorted(p.name for p in package.iterdir() if p.name.endswith(".py") and not _linear(p.name)):
        digest.update(package.joinpath(name).read_bytes())
    for name in sorted(p.name for p in package.joinpath("c").iterdir() if not _linear(p.name)):
        digest.update(package.joinpath("c", name).read_bytes())
    return digest.hexdigest()


def _linear(name: str) -> bool:
    """Whether a file of the package is the linear FMU's (:mod:`fmu_moda.modelica.linear_fmu`),
    which no Modelica model's FMU is built from: a change to it rebuilds none."""
    return name.startswith("linear_")


def build_key(entry: LibraryEntry, fmi_version: str, fingerprint: str) -> str:
    digest = hashlib.sha256()
    for part in (fingerprint, entry.model, fmi_version):
        digest.update(part.encode() + b"\x00")
    digest.update(entry.source.read_bytes())
    return digest.hexdigest()


def _read_stamps(folder: Path) -> dict:
    try:
        stamps = json.loads((folder / STAMP_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return stamps if isinstance(stamps, dict) else {}


def _stamp(entry: LibraryEntry, key: str) -> dict:
    """The stamp of a build just put in place: its build key, the built
    file's SHA-256, and a keyed digest of both (:mod:`fmu_moda.provenance`)."""
    stamp = {"key": key, "fmu_sha256": provenance.file_digest(entry.fmu)}
    return {**stamp, "signature": provenance.sign({"model": entry.model, **stamp})}


def built_here(entry: LibraryEntry) -> dict | None:
    """The stamp of ``entry``'s FMU if fmu-moda built the file that is there
    now: the stamp's keyed digest verifies and the file's SHA-256 is the one
    it built. None for a supplier's FMU in its place, an FMU changed since,
    a stamp written by hand, or none at all: such a file is never replaced."""
    stamp = _read_stamps(entry.source.parent).get(entry.model)
    if not isinstance(stamp, dict) or not entry.fmu.is_file() or entry.fmu.is_symlink():
        return None
    signed = {"model": entry.model, "key": stamp.get("key"), "fmu_sha256": stamp.get("fmu_sha256")}
    if not provenance.verify(signed, stamp.get("signature")):
        return None
    try:
        return stamp if provenance.file_digest(entry.fmu) == stamp["fmu_sha256"] else None
    except OSError:
        return None


def is_current(entry: LibraryEntry, fmi_version: str = "2.0", fingerprint: str | None = None) -> bool:
    """Whether ``entry``'s FMU is the one fmu-moda built from its source as it is now."""
    key = build_key(entry, fmi_version, fingerprint or exporter_fingerprint())
    stamp = built_here(entry)
    return stamp is not None and stamp["key"] == key


def _refuse_foreign(entry: LibraryEntry) -> None:
    """A FMU in ``entry``'s place that fmu-moda did not build is not replaced."""
    if (entry.fmu.exists() or entry.fmu.is_symlink()) and built_here(entry) is None:
        raise UserError(
            f"{entry.fmu}: is not the FMU fmu-moda built from {entry.source} (a supplier's FMU, or "
            "changed since it was built); fmu-moda does not replace it: move it away to build the "
            "model there, or export to another path with -o"
        )


def entry_for(fmu: str | Path) -> LibraryEntry | None:
    """The library entry that builds ``<folder>/<Model>.fmu``: a ``.mo`` file in
    ``<folder>`` that declares ``Model``; None for an FMU from elsewhere."""
    fmu = Path(fmu)
    if fmu.parent.is_dir():
        for source in sorted(fmu.parent.glob("*.mo")):
            if fmu.stem in models_in(source):
                return LibraryEntry(source, fmu.stem, fmu)
    return None


def stale(fmus) -> list[LibraryEntry]:
    """The example FMUs among ``fmus`` that are missing or out of date, once each.

    An FMU that exists but that no stamp says was built here (a supplier's
    FMU that happens to sit beside a ``.mo`` file of the same model name) is
    never out of date: it is not this library's to overwrite.
    """
    fingerprint = exporter_fingerprint()
    entries = {}
    for fmu in fmus:
        entry = entry_for(fmu)
        if entry is None or entry.fmu in entries:
            continue
        missing = not (entry.fmu.exists() or entry.fmu.is_symlink())
        if missing or (built_here(entry) is not None and not is_current(entry, fingerprint=fingerprint)):
            entries[entry.fmu] = entry
    return list(entries.values())


def build(
    selected: list[LibraryEntry],
    fmi_version: str = "2.0",
    force: bool = False,
    progress: Callable[[str], None] | None = None,
    jobs: int | None = None,
) -> list[BuildOutcome]:
    """Build the FMUs of ``selected`` that are missing or out of date.

    With more than one model to build, they are exported in child processes,
    one per core (:mod:`fmu_moda.modelica.build_worker`).

    Parameters
    ----------
    selected : list of LibraryEntry
    fmi_version : {"2.0", "3.0"}
    force : bool
        Rebuild even what is up to date.
    progress : callable, optional
        Receives the lines of the build; by default they go to this module's
        logger, at INFO (:mod:`fmu_moda.logs`). A model's export is said when
        it starts (``Model: exporting source ...``), and each model that is
        up to date or built is counted as it is done (``[k/n] Model: built
        ...``), so the count rises line by line while several are exported at
        once.
    jobs : int, optional
        How many models to export at once; default the number of cores.

    Returns
    -------
    list of BuildOutcome
        In the order of ``selected``.
    """
    report = progress or _log.info
    fingerprint = exporter_fingerprint()
    for entry in selected:
        atomic.remove_stale(entry.fmu)  # what a killed build left beside it
    outcomes: dict[int, BuildOutcome] = {}
    pending = []
    for entry in selected:
        _refuse_foreign(entry)  # before anything is built
    for number, entry in enumerate(selected):
        if not force and is_current(entry, fmi_version, fingerprint):
            outcomes[number] = BuildOutcome(entry, False, 0.0)
            report(f"[{len(outcomes)}/{len(selected)}] {entry.model}: up to date")
        else:
            pending.append(number)

    def starts(number: int) -> None:
        entry = selected[number]
        report(f"{entry.model}: exporting {entry.source} ...")

    def built(number: int, seconds: float) -> None:
        entry = selected[number]
        stamps = _read_stamps(entry.source.parent)  # written by this process only
        stamps[entry.model] = _stamp(entry, build_key(entry, fmi_version, fingerprint))
        atomic.write_text(entry.source.parent / STAMP_FILE, json.dumps(stamps, indent=1, sort_keys=True))
        outcomes[number] = BuildOutcome(entry, True, seconds)
        report(f"[{len(outcomes)}/{len(selected)}] {entry.model}: built {entry.fmu} in {seconds:.1f} s")

    workers = min(len(pending), jobs or os.cpu_count() or 1)
    if not pending:
        pass
    elif workers > 1 and os.name == "posix":
        _export_in_children([(n, selected[n]) for n in pending], fmi_version, workers, starts, built)
    else:
        from .export import export_fmu  # sympy and rumoca load only when a model is built

        for number in pending:
            starts(number)
            entry, started = selected[number], time.perf_counter()
            export_fmu(entry.source, entry.model, entry.fmu, fmi_version)
            built(number, time.perf_counter() - started)
    return [outcomes[number] for number in range(len(selected))]


def _export_in_children(
    jobs: list[tuple[int, LibraryEntry]],
    fmi_version: str,
    workers: int,
    starts: Callable[[int], None],
    built: Callable[[int, float], None],
) -> None:
    """Export ``jobs`` in ``workers`` child processes, calling ``starts`` as a
    child begins a model and ``built`` as each is done; the first failure
    stops them all and is raised."""
    environment = dict(os.environ)
    package_root = str(Path(__file__).resolve().parents[2])
    environment["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, environment.get("PYTHONPATH")) if p)
    # Each child writes to a temporary name; the FMU is put in place only with
    # its stamp, so an interrupted build leaves no FMU without one (which
    # would look foreign, and never be rebuilt).
    staging = {
        number: atomic.register(entry.fmu.with_name(f".{entry.fmu.name}.{atomic.tag()}.fmu")) for number, entry in jobs
    }
    target = {number: entry.fmu for number, entry in jobs}
    children = []
    selector = selectors.DefaultSelector()
    try:
        for share in (jobs[k::workers] for k in range(workers)):
            read, write = os.pipe()
            log = tempfile.TemporaryFile("w+")
            child = subprocess.Popen(
                [sys.executable, "-m", "fmu_moda.modelica.build_worker", str(write)],
                stdin=subprocess.PIPE,
                stdout=log,
                stderr=log,
                pass_fds=(write,),
                env=environment,
                text=True,
            )
            os.close(write)
            answers = os.fdopen(read)
            children.append((child, log))
            selector.register(answers, selectors.EVENT_READ, (child, log))
            child.stdin.write(json.dumps([[n, str(e.source), e.model, str(staging[n]), fmi_version] for n, e in share]))
            child.stdin.close()
        while selector.get_map():
            for key, _ in selector.select():
                line = key.fileobj.readline()
                if not line:  # the child is done
                    selector.unregister(key.fileobj)
                    key.fileobj.close()
                    child, log = key.data
                    if child.wait() != 0:
                        log.seek(0)
                        tail = " ".join(log.read().split()[-40:])
                        raise RuntimeError(f"a build process ended with code {child.returncode}: {tail}")
                    continue
                answer = json.loads(line)
                if "error" in answer:
                    raise UserError(answer["error"])
                number = answer["index"]
                if answer.get("started"):
                    starts(number)
                    continue
                with atomic.commit_lock:  # a signal's clean-up waits: no FMU in place without its stamp
                    os.replace(staging[number], target[number])
                    atomic.unregister(staging[number])
                    built(number, answer["seconds"])
    finally:
        for child, log in children:
            if child.poll() is None:
                child.terminate()
                child.wait()
            log.close()
        for key in list(selector.get_map().values()):
            key.fileobj.close()
        selector.close()
        for path in staging.values():
            path.unlink(missing_ok=True)
            atomic.unregister(path)


def build_folder(
    folder: str | Path, fmi_version: str = "2.0", force: bool = False, progress: Callable[[str], None] | None = None
) -> list[BuildOutcome]:
    """Build every model under ``folder`` (see :func:`build`)."""
    return build(entries(folder), fmi_version, force, progress)


def ensure_fmu(fmu: str | Path, progress: Callable[[str], None] | None = None) -> bool:
    """Build ``fmu`` from a Modelica source beside it if it is missing or stale.

    Where ``<folder>/<Model>.fmu`` is asked for and a ``.mo`` file in
    ``<folder>`` declares ``Model``, the FMU is (re)built as needed (see
    :func:`stale`), silently when it is up to date. Returns False when no
    source is known for it (an FMU from elsewhere).
    """
    entry = entry_for(fmu)
    if entry is None:
        return False
    build(stale([fmu]), progress=progress)
    return True
