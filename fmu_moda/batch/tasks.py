"""The tasks a study's workers run: one linearisation, or one case.

A case travels as its validated spec (:class:`~fmu_moda.workflow.spec.WorkflowSpec`),
so a worker validates no workflow again, and each linearisation as the
objects the FMU made. An FMU is the worker's file where it has the same
content at the client's path (a local cluster, a shared file system), else
it travels as its content (:class:`Fmu`), written on the worker only where a
file of that content is not already there. A task's failure of the user's
kind (a broken FMU, a timeout) comes back as a record with its reason in one
line; the client decides what became of the case.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import threading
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


def _local_fmu(fmu: Fmu, content: bytes | None) -> str:
    """A path on this worker to an FMU with ``fmu``'s content (``content``
    None where the client sent none: a local cluster's workers have its files)."""
    from ..fmu import archive

    original = Path(fmu.original)
    if original.is_file() and archive.content_digest(original) == fmu.digest:
        return fmu.original  # the same machine (or the same shared file)
    target = cache_folder.cache_root() / "batch-fmus" / f"{fmu.digest}.fmu"
    if not (target.is_file() and archive.content_digest(target) == fmu.digest):
        if content is None:
            raise UserError(f"{fmu.original}: the FMU changed or went away while the batch ran; run the study again")
        atomic.write_bytes(target, content)
    return str(target)


#: Whether this worker process has started its FMU host and imported what a
#: case needs; held while it does (a task waits for a warm-up begun at the start).
_warm = False
_warming = threading.Lock()


def warm_up() -> None:
    """Ready this worker process for cases, once: start its FMU host, and
    import the modules of a case while the host starts (in a process of its
    own, on another core). At its exit the process freezes its objects out
    of the garbage collector's last collections (as the command does; the
    process gives the memory back anyway): a local cluster took 0.2 s to
    close, 0.06 s so.

    A local cluster's workers begin it as they start
    (:mod:`fmu_moda.batch.worker_setup`); other workers on their first task."""
    global _warm
    with _warming:
        if _warm:
            return
        _warm = True
        import atexit
        import gc

        from ..fmu import isolation

        isolation.prestart()
        from ..bundle import writer  # noqa: F401
        from ..pipeline import deduction  # noqa: F401

        atexit.register(gc.freeze)  # run before the FMU host's shutdown (atexit's last in, first out)


def linearize_task(fmu: Fmu, content: bytes | None, parameters: dict, identify: bool, step, timeout: float) -> dict:
    """One linearisation, as a record: the model and stats, or the error's one line."""
    warm_up()
    from ..fmu import identify as identify_fmu
    from ..fmu import linearize

    try:
        path = _local_fmu(fmu, content)
        if identify:
            model, stats = identify_fmu(path, parameters, step=step, timeout=timeout)
        else:
            model, stats = linearize(path, parameters, timeout=timeout)
        return {"model": model, "stats": stats}
    except UserError as error:
        return {"error": _advice(str(error))}


def case_task(
    spec,
    fmus: list[list[Fmu]],
    contents: dict,
    interfaces: dict,
    linearizations: dict,
    timeout: float,
    bundles: bool,
) -> dict:
    """One case on a worker: its deduction and bundle, the files returned.

    ``spec`` is the case's validated workflow as :func:`shipped` makes it,
    ``fmus`` its variants' FMUs (by component, by rank), ``contents`` their
    bytes by digest (where the client sent them), ``interfaces`` the
    interfaces of the study's FMUs by digest, ``linearizations`` the records of
    :func:`linearize_task` by the JSON text of their identity.

    The bundle holds what was measured and the workflow's own gates
    (``epsilon: auto``); the gates of ``--max-frf-error`` and ``--max-rank``
    are the client's to apply, to this case and to those an earlier run
    left alike (:func:`fmu_moda.bundle.report.apply_gates`).
    """
    warm_up()
    from ..bundle.writer import write_bundle
    from ..pipeline.deduction import deduce_workflow

    started = time.perf_counter()
    for record in linearizations.values():
        if "error" in record:
            return {"status": "failed", "reason": record["error"], "seconds": time.perf_counter() - started}
    try:
        spec = _on_this_worker(spec, fmus, contents, interfaces)
        known = {_key(text): (record["model"], record["stats"]) for text, record in linearizations.items()}
        deduction = deduce_workflow(spec, progress=lambda line: None, fmu_timeout=timeout, known=known)
        # The bundle is written to a scratch folder and read back: its files
        # need not reach the disk (the client writes those it keeps).
        with tempfile.TemporaryDirectory(prefix="fmu-moda-case-") as scratch, atomic.unsynced():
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


def shipped(spec, fmus: list[list[Fmu]], interfaces: dict):
    """``spec`` as it travels to a worker: its variants without their FMUs'
    interfaces, which travel once for all the cases (put in ``interfaces``
    by FMU digest). They were 22 kB of a case's 26 kB, pickled by the client,
    read and pickled again by the scheduler, read by the worker."""
    components = []
    for component, variants in zip(spec.components, fmus):
        for variant, fmu in zip(component.variants, variants):
            interfaces.setdefault(fmu.digest, variant.interface)
        light = tuple(dataclasses.replace(variant, interface=None) for variant in component.variants)
        components.append(dataclasses.replace(component, variants=light))
    return dataclasses.replace(spec, components=tuple(components))


def _on_this_worker(spec, fmus: list[list[Fmu]], contents: dict, interfaces: dict):
    """A :func:`shipped` spec as the client had it, each variant with its FMU's
    interface and its FMU at its path on this worker."""
    components = []
    for component, variants in zip(spec.components, fmus):
        here = tuple(
            dataclasses.replace(
                variant, fmu=Path(_local_fmu(fmu, contents.get(fmu.digest))), interface=interfaces[fmu.digest]
            )
            for variant, fmu in zip(component.variants, variants)
        )
        components.append(dataclasses.replace(component, variants=here))
    return dataclasses.replace(spec, components=tuple(components))


def given(value):
    """``value`` itself: a task whose result is data the client sends once (the FMUs' interfaces)."""
    return value


def _advice(reason: str) -> str:
    """A case's reason as batch's options give it: deduce's --fmu-timeout is batch's --task-timeout."""
    return reason.replace("--fmu-timeout", "--task-timeout")


def _key(text: str) -> tuple:
    """A linearisation identity from its JSON text (tuples travel as lists)."""

    def tuples(value):
        return tuple(tuples(item) for item in value) if isinstance(value, list) else value

    return tuples(json.loads(text))
