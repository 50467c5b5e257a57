"""A study's output folder: what proves it is fmu-moda's, and the check before a batch writes into it.

A batch writes ``results.csv``, ``study.json`` and ``study.html`` at the
top of OUTDIR, a folder per case under ``cases/``, and the figures under
``figures/``. A signed list of the top files with their SHA-256 (``.fmu-moda-study.json``)
and a bundle's manifest in each case folder and in the figures folder
(:func:`fmu_moda.bundle.outdir.write_manifest`) prove that every file there is the
batch's, unchanged: only such a folder is resumed or replaced. A copied
``study.json`` proves nothing.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError

STUDY_FILE, RESULTS_FILE, CASES_FOLDER = "study.json", "results.csv", "cases"
#: The study's page, for people (:mod:`fmu_moda.batch.study_page`).
PAGE_FILE = "study.html"
#: The files at the top of a study folder that a batch writes, and may replace.
TOP_FILES = (RESULTS_FILE, STUDY_FILE, PAGE_FILE)

#: The signed list of a study folder's own files (results.csv, study.json, study.html)
#: with their SHA-256; each case folder and the figures folder carry a
#: bundle's manifest of their own (:func:`fmu_moda.bundle.outdir.write_manifest`).
MANIFEST_FILE = ".fmu-moda-study.json"
MANIFEST_SCHEMA = "fmu-moda.study-manifest"
FIGURES_FOLDER = "figures"


def write_study_manifest(outdir: Path, page: str | None = None) -> None:
    """Sign the list of the top files with their SHA-256: ``results.csv`` and
    ``study.json`` as they are (just written), ``study.html`` with the
    digest ``page`` of the page just written, or else as the previous list
    has it (its file is not digested again: a page changed since it was
    written stays a changed one)."""
    from .. import provenance

    files = {
        name: provenance.file_digest(outdir / name) for name in (RESULTS_FILE, STUDY_FILE) if (outdir / name).is_file()
    }
    if page is None and (outdir / PAGE_FILE).is_file():
        previous = provenance.read_signed(outdir / MANIFEST_FILE)
        page = previous.get(PAGE_FILE) if isinstance(previous, dict) else None
    if page is not None:
        files[PAGE_FILE] = page
    provenance.write_signed(outdir / MANIFEST_FILE, files, MANIFEST_SCHEMA)


def check_page_replaced(outdir: Path):
    """The check of what ``study.html`` held when a new page takes its place
    (the ``check_previous`` of :func:`fmu_moda.atomic.write_bytes`): a file
    the signed list names with its digest, unchanged since fmu-moda wrote it."""
    from .. import provenance

    def check(previous: Path) -> None:
        files = provenance.read_signed(outdir / MANIFEST_FILE)
        digest = files.get(PAGE_FILE) if isinstance(files, dict) else None
        if previous.is_symlink() or not previous.is_file() or digest != provenance.file_digest(previous):
            raise UserError(
                f"{outdir / PAGE_FILE}: changed since fmu-moda wrote it (while this run was writing); it was left "
                "as it was: move it out, or choose another output folder with -o"
            )

    return check


def foreign_entry(outdir: Path) -> str | None:
    """What in a study folder a batch did not write, in a few words; None
    if it holds only a batch's files, unchanged (the signed manifests prove
    it: a copied study.json proves nothing)."""
    from .. import provenance
    from ..bundle.outdir import foreign_entry as bundle_foreign

    entries = sorted(entry.name for entry in outdir.iterdir())
    if not entries:
        return None
    files = provenance.read_signed(outdir / MANIFEST_FILE)
    if not isinstance(files, dict):
        return (
            f"holds '{entries[0]}' and is not a study folder of fmu-moda's (no {MANIFEST_FILE} signed with this "
            "cache folder's key)"
        )
    for name in entries:
        path = outdir / name
        if name == MANIFEST_FILE:
            continue
        if name in TOP_FILES:
            if path.is_symlink() or not path.is_file() or files.get(name) != provenance.file_digest(path):
                return f"holds '{name}', changed since fmu-moda wrote it"
            continue
        if name not in (CASES_FOLDER, FIGURES_FOLDER) or path.is_symlink() or not path.is_dir():
            return f"holds '{name}', which fmu-moda did not write"
        folders = [path] if name == FIGURES_FOLDER else sorted(path.iterdir())
        for folder in folders:
            if folder.is_symlink() or not folder.is_dir():
                return f"holds '{folder.relative_to(outdir)}', which fmu-moda did not write"
            problem = bundle_foreign(folder)
            if problem:
                return f"'{folder.relative_to(outdir)}' {problem}"
    return None


def check_outdir(outdir: Path) -> None:
    """Refuse an output folder that holds files a batch did not write."""
    if not outdir.exists():
        return
    if not outdir.is_dir():
        raise UserError(f"{outdir}: is a file; give a folder for the batch's outputs (-o)")
    problem = foreign_entry(outdir)
    if problem:
        raise UserError(f"{outdir}: {problem}; give an empty or new folder with -o, or move that out")
