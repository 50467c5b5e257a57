"""The tasks a study's workers run: one linearisation, or one case.

An FMU travels to a worker as its content (:class:`Fmu`), written on the
worker only where a file of that content is not already there. A task's
failure of the user's kind (a broken FMU, a timeout) comes back as a record
with its reason in one line; the client decides what became of the case.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .. import atomic, cache_folder
from ..bundle.model_files import MODEL_JSON
from ..errors import UserError
from .results import REPORT_FILE


@dataclass(frozen=True)
class Fmu:
    """An FMU as it travels to a worker: its content, and where the client has it."""

    digest: str
    original: str


def _local_fmu(fmu: Fmu, content: bytes) -> str:
    """A path on this worker to an FMU with ``fmu``'s content."""
    from ..fmu import archive

    original = Path(fmu.original)
    if original.is_file() and archive.content_digest(original) == fmu.digest:
        return fmu.original  # the same machine (or the same shared file)
    target = cache_folder.cache_root() / "batch-fmus" / f"{fmu.digest}.fmu"
    if not (target.is_file() and archive.content_digest(target) == fmu.digest):
        atomic.write_bytes(target, content)
    return str(target)


def linearize_task(fmu: Fmu, content: bytes, parameters: dict, identify: bool, step, timeout: float) -> dict:
    """One linearisation, as a record: the model and stats, or the error's one line."""
    from ..fmu import identify as identify_fmu
    from ..fmu import linearize

    try:
        path = _local_fmu(fmu, content)
        if identify:
            model, stats = identify_fmu(path, parameters, step=step, timeout=timeout)
        else:
            model, stats = linearize(path, parameters, timeout=timeout)
        return {"model": model.to_dict(), "stats": stats.to_dict()}
    except UserError as error:
        return {"error": _advice(str(error))}


def case_task(
    workflow: dict,
    source: str,
    fmus: list[list[Fmu]],
    contents: dict,
    linearizations: dict,
    timeout: float,
    bundles: bool,
) -> dict:
    """One case on a worker: its deduction and bundle, the files returned.

    The bundle holds what was measured and the workflow's own gates
    (``epsilon: auto``); the gates of ``--max-frf-error`` and ``--max-rank``
    are the client's to apply, to this case and to those an earlier run
    left alike (:func:`fmu_moda.bundle.report.apply_gates`).
    """
    from ..bundle.writer import write_bundle
    from ..fmu import LinearizationStats
    from ..moda.linear_model import LinearModel
    from ..pipeline.deduction import deduce_workflow
    from ..workflow.loader import load_workflow

    started = time.perf_counter()
    for record in linearizations.values():
        if "error" in record:
            return {"status": "failed", "reason": record["error"], "seconds": time.perf_counter() - started}
    try:
        local = {fmu.digest: _local_fmu(fmu, contents[fmu.digest]) for variants in fmus for fmu in variants}
        workflow = json.loads(json.dumps(workflow))  # a copy to set the local FMU paths in
        for component, variants in zip(workflow["components"], fmus):
            for rank, fmu in enumerate(variants):
                variant = component["variants"][rank]
                if isinstance(variant, str):
                    component["variants"][rank] = local[fmu.digest]
                else:
                    variant["fmu"] = local[fmu.digest]
        known = {
            key: (LinearModel.from_dict(record["model"], source), LinearizationStats.from_dict(record["stats"]))
            for key, record in ((_key(text), record) for text, record in linearizations.items())
        }
        spec = load_workflow(workflow, base=Path.cwd(), build=False, source=source)
        deduction = deduce_workflow(spec, progress=lambda line: None, fmu_timeout=timeout, known=known)
        with tempfile.TemporaryDirectory(prefix="fmu-moda-case-") as scratch:
            outdir = Path(scratch) / "bundle"
            # The linear FMU, and how the bundle simulates, only where the bundles are kept: a
            # case's others are dropped (its report then says bundle_simulation: null).
            write_bundle(
                deduction,
                outdir,
                progress=lambda line: None,
                draw_figures=False,
                linear_fmu=bundles,
                simulation_check=bundles,
            )
            # Without --bundles a case keeps its report and its deduced model
            # (a few kB, what a study compares across cases), not the FMUs.
            kept = [outdir / REPORT_FILE, outdir / MODEL_JSON]
            names = [p for p in outdir.rglob("*") if p.is_file()] if bundles else kept
            files = {str(p.relative_to(outdir)): p.read_bytes() for p in names}
        return {"status": "done", "files": files, "seconds": time.perf_counter() - started}
    except UserError as error:
        return {"status": "failed", "reason": _advice(str(error)), "seconds": time.perf_counter() - started}


def _advice(reason: str) -> str:
    """A case's reason as batch's options give it: deduce's --fmu-timeout is batch's --task-timeout."""
    return reason.replace("--fmu-timeout", "--task-timeout")


def _key(text: str) -> tuple:
    """A linearisation identity from its JSON text (tuples travel as lists)."""

    def tuples(value):
        return tuple(tuples(item) for item in value) if isinstance(value, list) else value

    return tuples(json.loads(text))
