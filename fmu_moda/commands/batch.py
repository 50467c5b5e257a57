"""The ``batch`` command: a study's cases on Dask.

Its work is the library's (``load_study``, ``run_study``); the command checks
its options before any FMU is read, and writes the JUnit file, the summary
and a line for each failed case. A study's progress bar is
:mod:`fmu_moda.batch.progress`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..streams import say
from . import options


def batch_command(arguments) -> int:
    from ..workflow.study import load_study

    gates = options.gates(arguments)
    from ..batch.cluster import check_scheduler, check_workers
    from ..batch.outdir import check_outdir
    from ..batch.progress import progress_bar
    from ..batch.run import run_study

    check_workers(arguments.workers)
    if arguments.scheduler is not None and arguments.workers is not None:
        raise UserError(
            "--workers sets the size of the local cluster; an existing cluster (--scheduler) has "
            "its own workers: give one of the two"
        )
    check_scheduler(arguments.scheduler)  # its form; it is reached before OUTDIR is written
    timeout = options.timeout(arguments.task_timeout, "--task-timeout")
    study_path = Path(arguments.study)
    outdir = Path(arguments.output) if arguments.output else Path("out") / study_path.stem

    check_outdir(outdir)  # before any FMU is read
    if arguments.junit:
        from ..bundle import junit

        junit.check_junit_path(arguments.junit, outdir)
        junit.write_unfinished(arguments.junit, study_path.stem)
    study = load_study(study_path)
    quiet = arguments.quiet or arguments.json
    bar = None if quiet else progress_bar(len(study.cases))
    result = run_study(
        study,
        outdir,
        workers=arguments.workers,
        scheduler=arguments.scheduler,
        task_timeout=timeout,
        bundles=arguments.bundles,
        force=arguments.force,
        gates=gates,
        figures=not arguments.no_figures,
        progress=bar,
        dask_logs=arguments.verbose,
        dashboard=arguments.dashboard,
    )
    if arguments.junit:
        from ..batch.results import junit_suites

        junit.write_junit(arguments.junit, junit_suites(result))
    if arguments.json:
        print((outdir / "study.json").read_text(), end="")
    elif not arguments.quiet:
        done, skipped, failed = (result.count(status) for status in ("done", "skipped", "failed"))
        print(
            f"{study.name}: {len(study.cases)} cases, {done} done, {skipped} skipped (done before), "
            f"{failed} failed; {outdir / 'results.csv'}"
        )
    for outcome in result.outcomes:
        if outcome.report is None:  # failed now, or in the earlier run it is kept from
            say(f"fmu-moda: case {outcome.case.id} ({outcome.case.source}) failed: {outcome.reason}")
    return result.exit_code
