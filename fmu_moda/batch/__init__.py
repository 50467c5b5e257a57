"""Studies on Dask: many deductions of one workflow, one per case.

Modules
-------
run
    :func:`~fmu_moda.batch.run.run_study` on a LocalCluster or an existing
    scheduler, resumable, with ``results.csv`` and ``study.json``.
cluster
    The local workers' limit, a scheduler's address checked and probed.
tasks
    What the workers run: one linearisation, or one case.
results
    Each case's outcome, recorded as it finishes; ``results.csv``,
    ``study.json`` and the figures from them.
outdir
    The study output folder and its signed manifest.
figures
    The study's maps of the deduced ranks and of the FRF errors.
study_page
    ``study.html``, the study's page for people.
progress
    A progress bar of the cases on stderr, for ``run_study``'s ``progress``.

May import everything below it (the bundle, the pipeline, the workflow and
the layers under them); nothing of the command line.
"""
