"""Batches of deductions on Dask: every case of a study, each distinct
linearisation once, faults kept inside their case, results kept as they come.

:func:`run_study` runs a :class:`~fmu_moda.workflow.study.Study` on a Dask cluster: by
default a ``LocalCluster`` of worker processes, one per core, or an existing
``dask scheduler`` given by its address. Its workers need not share the
client's file system:

1. every distinct FMU (by content) is sent to the cluster once, and written
   on a worker only where it is not already there with the same content;
2. every distinct linearisation across all cases (same FMU content, same
   values, same method; :func:`~fmu_moda.pipeline.deduction.linearization_identity`)
   is one task, computed once;
3. every case is one task that takes the linearisations it needs and runs
   :func:`~fmu_moda.pipeline.deduction.deduce_workflow` and the bundle (without
   figures) in a scratch folder; the files come back to the client.

Vendor FMU code runs in each worker's FMU host (:mod:`fmu_moda.fmu.isolation`):
a segfault, an abort, a call of ``exit`` or a hang past the timeout ends that
host, and the case that needed it fails with the reason in one line; the
worker and every other case go on. Dask retries no task: when a worker
process itself dies, every task queued on it is lost, so each case lost
with it runs once more, alone, with FMUs and linearisations of its own;
a case that kills its worker again then fails, and no other with it.

The client writes each case as it finishes, atomically, under
``OUTDIR/cases/<case id>/`` (``deduction.json`` and ``model.json``, and the
whole bundle with ``bundles=True``), or ``failure.json`` for a failed case, and rewrites
``OUTDIR/results.csv`` and ``OUTDIR/study.json``. A case whose folder exists
is done: running the study again skips it (``force=True`` recomputes).

The checks of the cluster are in :mod:`~fmu_moda.batch.cluster`, the tasks
the workers run in :mod:`~fmu_moda.batch.tasks`, and the cases' outcomes,
``results.csv`` and ``study.json`` in :mod:`~fmu_moda.batch.results`.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

from .. import interrupts
from ..bundle.report import Gates
from ..errors import UserError
from ..workflow.study import Study
from ..workflow.study_cases import Case
from ..workflow.yaml_source import short
from .cluster import (
    check_scheduler,
    check_workers,
    connect_timeout,
    cores,
    probe,
    resource_tracker_running,
    stop_resource_tracker,
    words,
)
from .outdir import check_outdir
from .results import BatchResult, CaseOutcome, done, record, write_figures, write_summary
from .study_page import write_page
from .tasks import Fmu, case_task, given, linearize_task, shipped

#: Seconds an FMU may take to answer one call, by default (``--task-timeout``).
DEFAULT_TASK_TIMEOUT = 300.0
#: The study summary is rewritten at most this often while cases finish, in seconds.
SUMMARY_SECONDS = 1.0


#: How often a Dask process checks its event loop (Dask: every 20 ms), measures
#: its system (500 ms) and a worker's memory (100 ms): in a local cluster, the
#: client process (scheduler and nannies) and each worker, on the cores the
#: cases need. Over 64 tasks of 0.13 s on 2 workers, the client took 0.20 s
#: of CPU so, against 0.33 s. A worker's memory is still checked twice a second.
LOCAL_CLUSTER_CHECKS = {
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
}

#: Seconds an existing scheduler's dashboard has to answer before the batch goes on without its address.
DASHBOARD_TIMEOUT = 2.0


def run_study(
    study: Study,
    outdir: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    task_timeout: float = DEFAULT_TASK_TIMEOUT,
    bundles: bool = False,
    force: bool = False,
    gates: Gates = Gates(),
    figures: bool = True,
    progress: Callable[[BatchResult, str], None] | None = None,
    dask_logs: bool = False,
    dashboard: bool = False,
) -> BatchResult:
    """Run every case of ``study`` on Dask and write the results under ``outdir``.

    Parameters
    ----------
    study : Study
        From :func:`~fmu_moda.workflow.study.load_study`.
    outdir : path-like
        The batch's folder: new, empty, or an earlier run's of a study.
    workers : int, optional
        Worker processes of the local cluster; default one per core.
    scheduler : str, optional
        The address of an existing Dask scheduler (``tcp://host:8786``);
        then ``workers`` does not apply.
    task_timeout : float, optional
        Seconds an FMU may take to answer one call.
    bundles : bool, optional
        Keep each case's whole bundle (the SSP, ``model.mat``), not only
        ``deduction.json`` and ``model.json``.
    force : bool, optional
        Compute again the cases an earlier run did.
    gates : Gates, optional
        Limits each case is checked against: the cases computed now and those
        an earlier run left in ``outdir`` alike, on the values their reports
        hold (:func:`~fmu_moda.bundle.report.apply_gates`).
    figures : bool, optional
        Draw the study's figures at the end (:func:`~fmu_moda.batch.results.write_figures`);
        ``study.html`` (:mod:`~fmu_moda.batch.study_page`) is written either way.
    progress : callable, optional
        Called as ``progress(result, event)``: ``event`` is "connecting"
        (the cluster is being started or reached: ``result.cluster`` says
        which), "started" (the skipped cases are known), "cluster" (it is
        up: ``result.dashboard`` is the Dask dashboard's address, or None),
        "case" (one more finished) or "ended".
    dask_logs : bool, optional
        Let Dask's own warnings and errors through to stderr (``batch
        --verbose``); by default only critical ones: the scheduler's 72 lines
        about a worker that died say what the case's reason says in one.
    dashboard : bool, optional
        Serve Dask's dashboard from the local cluster (it needs bokeh, and
        adds about half a second to the cluster's start). An existing
        scheduler (``scheduler``) serves its own, if any: its address is
        reported either way.

    Returns
    -------
    BatchResult

    Examples
    --------
    As in any program that starts a local Dask cluster, the main code is
    guarded, so that the workers can import the script:

    >>> import fmu_moda
    >>> if __name__ == "__main__":  # doctest: +SKIP
    ...     study = fmu_moda.load_study("workflows/quarter_car_stiffness_study.yaml")
    ...     result = fmu_moda.run_study(study, "out/stiffness", workers=2)
    ...     print(result.count("done"), "of", len(study.cases), "done")
    25 of 25 done
    """
    import logging

    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(logging.WARNING if dask_logs else logging.CRITICAL)
    try:
        return _run_study(
            study,
            outdir,
            workers,
            scheduler,
            task_timeout,
            bundles,
            force,
            gates,
            figures,
            progress,
            logging.WARNING if dask_logs else logging.CRITICAL,
            dashboard,
        )
    finally:
        logger.setLevel(level)


def _run_study(
    study, outdir, workers, scheduler, task_timeout, bundles, force, gates, figures, progress, silence_logs, dashboard
) -> BatchResult:
    import dask
    from distributed import Client, LocalCluster, as_completed

    from ..pipeline.deduction import linearization_identity

    outdir = Path(outdir)
    check_workers(workers)
    check_scheduler(scheduler)
    check_outdir(outdir)
    result = BatchResult(study, outdir)
    tell = progress or (lambda result, event: None)
    outcomes: dict[str, CaseOutcome] = {}
    retried: set[str] = set()
    todo, queued = [], set()
    for case in study.cases:
        earlier = None if force else done(outdir, case, gates)
        if earlier is not None:
            outcomes[case.id] = (
                earlier
                if earlier.status == "skipped"
                else CaseOutcome(case, "skipped", reason=f"failed in an earlier run: {earlier.reason}")
            )
        elif case.id not in queued:
            todo.append(case)
            queued.add(case.id)

    def order() -> list[CaseOutcome]:
        return [outcomes[case.id] for case in study.cases if case.id in outcomes]

    result.outcomes = order()
    if not todo:
        outdir.mkdir(parents=True, exist_ok=True)
        write_summary(result, complete=True)
        tell(result, "started")
        drawn = write_figures(result) if figures else None
        tell(result, "ended")
        write_page(result, drawn)
        return result

    # No retries of a task whose worker died; no statistical profiler in the
    # workers (its sampling every 10 ms slowed the cases by a fifth); and the
    # local cluster's own checks less often (LOCAL_CLUSTER_CHECKS).
    with dask.config.set(
        {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.worker.profile.enabled": False,
            **LOCAL_CLUSTER_CHECKS,
        }
    ):
        # The cluster first: nothing is written to OUTDIR before a scheduler answers.
        tracker = True
        if scheduler:
            result.cluster = f"connecting to the Dask scheduler at {short(scheduler)}"
            tell(result, "connecting")
            timeout = connect_timeout()
            probe(scheduler, timeout)
            try:
                cluster, client = None, Client(scheduler, timeout=timeout)
            except (OSError, MemoryError, Exception) as error:  # gone since the probe, or another protocol
                raise UserError(
                    f"--scheduler {short(scheduler)}: the scheduler did not let fmu-moda connect ({words(error)})"
                ) from None
        else:
            interrupts.quiet_resource_tracker()
            tracker = resource_tracker_running()  # else the cluster starts it, and it ends with the cluster
            n_workers = workers or cores()
            result.cluster = f"starting a local Dask cluster of {n_workers} worker process{'es' * (n_workers > 1)}"
            tell(result, "connecting")
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0" if dashboard and _has_dashboard() else None,
                silence_logs=silence_logs,
                # Each worker readies itself for cases as it starts (worker_setup).
                preload=[*dask.config.get("distributed.worker.preload", []), "fmu_moda.batch.worker_setup"],
            )
            client = Client(cluster)
        try:
            outdir.mkdir(parents=True, exist_ok=True)
            write_summary(result, complete=False)
        except BaseException:
            _close(client, cluster, tracker)
            raise
        tell(result, "started")
        result.dashboard = _dashboard_link(client, local=cluster is not None, asked=dashboard)
        tell(result, "cluster")
        try:
            # A local cluster's workers read the client's FMU files; others get their content.
            ship = cluster is None
            futures, linearizations = _submit(client, todo, linearization_identity, task_timeout, bundles, ship)
            last_summary = time.monotonic()
            finished = as_completed(list(futures))
            # A dying worker fails every task queued on it. Each case lost so
            # runs once more, alone: one retry at a time, with FMUs and
            # linearisations of its own. Only a case that kills its worker
            # fails twice.
            waiting: list[Case] = []
            retrying: list[Case] = []

            def retry_next() -> None:
                if waiting and not retrying:
                    retrying.append(waiting.pop(0))
                    again, _ = _submit(client, retrying, linearization_identity, task_timeout, bundles, ship, attempt=2)
                    futures.update(again)
                    finished.update(again)

            for future in finished:
                case = futures.pop(future)
                if case in retrying:
                    retrying.remove(case)
                try:
                    answer = future.result()
                except Exception as error:  # its worker died, or the cluster went away
                    if case.id not in retried and _worker_failure(error) is not None:
                        retried.add(case.id)
                        waiting.append(case)
                        retry_next()
                        continue
                    answer = {
                        "status": "failed",
                        "seconds": 0.0,
                        "reason": _worker_failure(error) or _cluster_failure(error),
                    }
                finally:
                    retry_next()
                outcomes[case.id] = record(outdir, case, answer, gates)
                result.outcomes.append(outcomes[case.id])  # in the study's order at each summary
                if time.monotonic() - last_summary >= SUMMARY_SECONDS:
                    result.outcomes = order()
                    write_summary(result, complete=False)
                    last_summary = time.monotonic()
                tell(result, "case")
            records = client.gather(list(linearizations.values()), errors="skip")
            result.linearizations = len(linearizations)
            result.linearizations_computed = sum("stats" in r and not r["stats"].cache for r in records)
        finally:
            _close(client, cluster, tracker)
    result.outcomes = order()
    write_summary(result, complete=True)
    drawn = write_figures(result) if figures else None
    tell(result, "ended")
    write_page(result, drawn)  # after the progress's last line: it says where the page is
    return result


def _submit(
    client, cases: list[Case], identity, timeout: float, bundles: bool, ship: bool, attempt: int = 1
) -> tuple[dict, dict]:
    """Send the distinct linearisations and the cases to the cluster, with the
    FMUs' content where ``ship``; the futures of the cases (to their case) and
    of the linearisations. A second ``attempt`` has task keys of its own.

    The tasks are planned first and then sent in two messages, one for the
    linearisations and one for the cases: submitted one by one, each had the
    scheduler's thread (in this process, for a local cluster) contend with
    the planning of the next (0.4 s for 64 cases)."""
    contents, fmu_of = {}, {}
    for case in cases:
        for path, digest in case.fmus.items():
            fmu_of.setdefault(digest, Fmu(digest, path))
            if ship and digest not in contents:
                contents[digest] = Path(path).read_bytes()
    planned: dict[str, tuple] = {}  # the JSON text of a linearisation identity -> its task's arguments
    plans = []  # per case: its spec as shipped, its FMUs, the linearisations it needs
    interfaces: dict[str, object] = {}  # the FMUs' interfaces, sent once, by digest
    for case in cases:
        needed = []
        spec = case.spec  # a base workflow's case makes it on each call
        for component in spec.components:
            for variant in component.variants:
                text = json.dumps(identity(variant))
                if text not in planned:
                    digest = case.fmus[str(variant.fmu)]
                    planned[text] = (digest, dict(variant.parameters), variant.identify, variant.step)
                needed.append(text)
        fmus = [[fmu_of[case.fmus[str(v.fmu)]] for v in c.variants] for c in spec.components]
        plans.append((shipped(spec, fmus, interfaces), fmus, needed))
    # The FMUs travel by content, once per worker that needs them; so do their interfaces.
    scattered = {digest: client.scatter(data, hash=False) for digest, data in contents.items()}
    # The interfaces as one task's result, which each worker fetches once: a
    # scatter would wait for the workers to take them (0.1 s as they start).
    described = client.submit(given, interfaces, pure=False, key=f"interfaces-{attempt}-{cases[0].id}")
    arguments = list(planned.values())
    submitted = client.map(
        linearize_task,
        [fmu_of[digest] for digest, *_ in arguments],
        [scattered.get(digest) for digest, *_ in arguments],
        *([argument[index] for argument in arguments] for index in (1, 2, 3)),
        [timeout] * len(arguments),
        pure=False,
        retries=0,
        key=[f"linearize-{digest[:12]}-{n}-{attempt}-{cases[0].id}" for n, (digest, *_) in enumerate(arguments)],
    )
    linearizations = dict(zip(planned, submitted))
    futures = client.map(
        case_task,
        [spec for spec, _, _ in plans],
        [fmus for _, fmus, _ in plans],
        [{f.digest: scattered[f.digest] for row in fmus for f in row if f.digest in scattered} for _, fmus, _ in plans],
        [described] * len(plans),
        [{text: linearizations[text] for text in needed} for _, _, needed in plans],
        [timeout] * len(plans),
        [bundles] * len(plans),
        pure=False,
        retries=0,
        key=[f"case-{case.id}-{attempt}" for case in cases],
    )
    return dict(zip(futures, cases)), linearizations


def _close(client, cluster, tracker: bool) -> None:
    """Close the client and a local cluster, and wait for their processes: the
    workers (each ends its FMU host as it exits) and, where the cluster
    started it (``tracker`` False), multiprocessing's resource tracker, which
    would otherwise end only after this process, on its own."""
    client.close()
    if cluster is not None:
        cluster.close()
        if not tracker:
            stop_resource_tracker()


def _worker_failure(error: Exception) -> str | None:
    """The one line for a task lost with its worker, or None for another error."""
    name = type(error).__name__
    if name in ("KilledWorker", "FutureCancelledError", "CancelledError"):
        return (
            "the worker process running it died (it was killed, or ran out of memory), "
            "also when the case ran again alone"
        )
    return None


def _cluster_failure(error: Exception) -> str:
    return f"the cluster could not run it ({type(error).__name__}: {' '.join(str(error).split())[:200]})"


def _has_dashboard() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _dashboard_link(client, local: bool, asked: bool) -> str | None:
    """The address of the Dask dashboard, or None where there is none: a local
    cluster has one where it was asked for and bokeh is installed; an existing
    scheduler where its status page answers (its HTTP server runs without
    bokeh too, with no dashboard on it)."""
    if local:
        return client.dashboard_link if asked and _has_dashboard() else None
    import urllib.request

    try:
        link = client.dashboard_link
        with urllib.request.urlopen(link, timeout=DASHBOARD_TIMEOUT) as page:
            return link if page.status == 200 else None
    except Exception:  # no dashboard there (404), or it did not answer in time
        return None
