"""Tests of batches on Dask (fmu_moda.batch.run), on real clusters: a LocalCluster
of two worker processes, and a ``dask scheduler`` with two ``dask worker``
processes started here. The oracle of a case is ``deduce_workflow`` run in
this process on the same workflow."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fmu_moda.batch.run import run_study
from fmu_moda.bundle.writer import write_bundle
from fmu_moda.pipeline.deduction import deduce_workflow
from fmu_moda.workflow.study import load_study

from batch_studies import GRID, study_file
from misbehaving_fmus import misbehaving

pytestmark = pytest.mark.slow


def dashboard_answers(link):
    """Whether the dashboard at ``link`` serves its status page (HTTP 200)."""
    import urllib.request

    with urllib.request.urlopen(link, timeout=30) as page:
        return page.status == 200 and b"Dask" in page.read()


def measured(report):
    """A report without what differs from run to run: the seconds anything
    took, when it was written, and which cache a linearisation came from."""
    if isinstance(report, dict):
        return {
            k: measured(v) for k, v in report.items() if not k.startswith("seconds") and k not in ("cache", "created")
        }
    if isinstance(report, list):
        return [measured(item) for item in report]
    return report


def test_a_grid_over_one_stiffness_reproduces_deduce_case_by_case(project_copy):
    study = load_study(study_file(project_copy, GRID))
    events, served = [], []

    def progress(result, event):
        events.append((event, result.cluster))
        if event == "cluster":  # the cluster is up: its dashboard serves now, not after the run
            served.append(result.dashboard and dashboard_answers(result.dashboard))

    result = run_study(study, project_copy / "out", workers=2, progress=progress, dashboard=True)
    assert [o.status for o in result.outcomes] == ["done"] * 3 and result.exit_code == 0
    assert events[0] == ("connecting", "starting a local Dask cluster of 2 worker processes")
    assert served == [True] and result.dashboard.startswith("http://")
    # Each distinct linearisation once, all by an FMU (the cache is new): the
    # suspension's ranks 1 and 2, which have k_s, once per value; its rigid
    # rank 0 (masses only) and the other components' 8 variants once.
    assert result.linearizations == result.linearizations_computed == 2 * 3 + 1 + 8
    for outcome in result.outcomes:
        alone = deduce_workflow(outcome.case.spec, progress=lambda line: None)
        folder = project_copy / "out" / "cases" / outcome.case.id
        report = json.loads((folder / "deduction.json").read_text())
        assert report["ranks"] == alone.ranks
        assert report["trace"] == json.loads(json.dumps(alone.result.to_dict()["trace"]))
        assert report["bundle_simulation"] is None  # checked only in the bundles a study keeps
        # The worker's case (its spec and linearisations sent to it) writes what
        # this process writes of the same case, bit for bit, but for the times
        # measured, the time of writing and where each linearisation came from.
        here = project_copy / "alone" / outcome.case.id
        write_bundle(
            alone, here, progress=lambda line: None, draw_figures=False, linear_fmu=False, simulation_check=False
        )
        assert measured(report) == measured(json.loads((here / "deduction.json").read_text()))
        assert (folder / "model.json").read_bytes() == (here / "model.json").read_bytes()
    rows = (project_copy / "out" / "results.csv").read_text().splitlines()
    assert rows[0].startswith("case,number,Suspension.k_s,workflow,status,passed,rank Tire")
    assert len(rows) == 4
    assert (project_copy / "out" / "figures" / "ranks.png").is_file()  # one quantity: ranks and error over it
    summary = json.loads((project_copy / "out" / "study.json").read_text())
    assert summary["schema"] == "fmu-moda.study" and summary["complete"] and summary["counts"]["done"] == 3
    # Run again: every case is done already.
    again = run_study(load_study(study_file(project_copy, GRID)), project_copy / "out", workers=2)
    assert [o.status for o in again.outcomes] == ["skipped"] * 3 and again.exit_code == 0
    # --force computes them again, to the same reports.
    forced = run_study(
        load_study(study_file(project_copy, GRID)), project_copy / "out", workers=2, force=True, figures=False
    )
    assert [o.status for o in forced.outcomes] == ["done"] * 3
    assert [o.report["ranks"] for o in forced.outcomes] == [
        json.loads((project_copy / "out" / "cases" / o.case.id / "deduction.json").read_text())["ranks"]
        for o in forced.outcomes
    ]


def test_fmus_that_segfault_hang_or_kill_their_worker_fail_their_cases_only(project_copy):
    # Three faulty tires, their C runtime patched and compiled by fmu-moda:
    # a segfault and a hang in the FMU host, and one whose code kills the
    # worker process itself (its host's parent). That case fails once it has
    # killed a worker twice, alone the second time; the good case is done.
    tire = project_copy / "fmus" / "quarter_car" / "TireR1.fmu"
    base = (project_copy / "workflows" / "quarter_car_tire_deflection.yaml").read_text()
    for behaviour in ("segfault", "hang", "kill_parent"):
        misbehaving(tire, project_copy / "fmus" / "quarter_car" / f"Tire_{behaviour}.fmu", behaviour)
        (project_copy / "workflows" / f"{behaviour}.yaml").write_text(
            base.replace("quarter_car/TireR1.fmu", f"quarter_car/Tire_{behaviour}.fmu")
        )
    study = load_study(
        study_file(
            project_copy,
            "study: faults\nworkflows: [quarter_car_tire_deflection.yaml, "
            "segfault.yaml, hang.yaml, kill_parent.yaml]\n",
        )
    )
    result = run_study(study, project_copy / "out", workers=2, task_timeout=4, figures=False)
    good, crashed, hung, killer = result.outcomes
    assert good.status == "done" and good.report["ranks"] == {
        "Tire": 1,
        "Suspension": 1,
        "Seat": 0,
        "LowerBody": 0,
        "UpperBody": 0,
    }
    assert crashed.status == "failed" and "Tire_segfault.fmu" in crashed.reason
    assert "segmentation fault" in crashed.reason and "\n" not in crashed.reason
    assert hung.status == "failed" and "Tire_hang.fmu" in hung.reason and "within 4 s" in hung.reason
    assert "allow it longer with --task-timeout SECONDS" in hung.reason  # batch's option, not deduce's
    assert killer.status == "failed" and "worker process running it died" in killer.reason
    assert result.exit_code == 3
    failure = json.loads((project_copy / "out" / "cases" / crashed.case.id / "failure.json").read_text())
    assert failure["reason"] == crashed.reason


def test_a_study_on_a_dask_scheduler_and_two_dask_workers(project_copy, tmp_path):
    # The two commands of the README, from this Python's environment.
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler_file = tmp_path / "scheduler.json"
    environment = dict(os.environ)
    processes = [
        subprocess.Popen(
            [dask, "scheduler", "--dashboard-address", ":0", "--port", "0", "--scheduler-file", str(scheduler_file)],
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        for _ in range(2):
            processes.append(
                subprocess.Popen(
                    [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                    env=environment,
                    cwd=tmp_path,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        study = load_study(study_file(project_copy, GRID))
        events = []
        result = run_study(
            study, project_copy / "out", scheduler=address, bundles=True, progress=lambda r, e: events.append(e)
        )
        assert [o.status for o in result.outcomes] == ["done"] * 3
        # The scheduler's own dashboard, reported without a local one (dashboard=False).
        assert events[:3] == ["connecting", "started", "cluster"]
        assert dashboard_answers(result.dashboard)
        for outcome in result.outcomes:  # the whole bundle came back, with how it simulates
            assert (project_copy / "out" / "cases" / outcome.case.id / "quarter_car_with_driver.ssp").is_file()
            assert outcome.report["bundle_simulation"]["forms"][0]["form"] == "ssp"
        assert [o.report["ranks"]["Suspension"] for o in result.outcomes] == [
            deduce_workflow(o.case.spec, progress=lambda line: None).ranks["Suspension"] for o in result.outcomes
        ]
    finally:
        for process in processes[::-1]:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_run_study_checks_its_workers_and_scheduler_before_it_writes(project_copy):
    from fmu_moda.batch.cluster import max_workers
    from fmu_moda.errors import UserError

    study = load_study(study_file(project_copy, GRID))
    with pytest.raises(UserError, match=r"--workers \d+: this machine runs at most"):
        run_study(study, project_copy / "out", workers=max_workers() + 1)
    with pytest.raises(UserError, match=r"--scheduler inproc://x: 'inproc://' is not a scheme"):
        run_study(study, project_copy / "out", scheduler="inproc://x")
    assert not (project_copy / "out").exists()


def test_a_study_folder_is_replaced_only_where_every_file_is_the_batchs(project_copy):
    # Defects: the batch OUTDIR check was "there is a study.json": with
    # --force a user's cases/<id>/my_notes.txt was deleted and a user's
    # figures/ranks.png overwritten; a folder with a copied study.json, the
    # user's results.csv and thesis.tex was accepted, results.csv overwritten.
    import shutil

    from fmu_moda.batch.outdir import check_outdir
    from fmu_moda.errors import UserError

    out = project_copy / "out"
    result = run_study(load_study(study_file(project_copy, GRID)), out, workers=1)
    assert result.exit_code == 0
    check_outdir(out)  # all of it the batch's: may be resumed or replaced
    case = next((out / "cases").iterdir())
    assert sorted(p.name for p in case.iterdir()) == [".fmu-moda-bundle.json", "deduction.json", "model.json"]

    def refused(change, expected):
        copy = project_copy / "copy"
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(out, copy, symlinks=True)
        change(copy)
        with pytest.raises(UserError, match=expected):
            check_outdir(copy)

    refused(
        lambda c: (c / "cases" / case.name / "my_notes.txt").write_text("mine"),
        rf"'cases/{case.name}' holds 'my_notes.txt', which fmu-moda did not write",
    )
    refused(
        lambda c: (c / "figures" / "ranks.png").write_bytes(b"my own figure"),
        r"'figures' holds 'ranks.png', changed since fmu-moda wrote it",
    )
    refused(lambda c: (c / "results.csv").write_text("my results"), r"holds 'results.csv', changed since")
    refused(lambda c: (c / "thesis.tex").write_text("years"), r"holds 'thesis.tex', which fmu-moda did not write")

    home = project_copy / "home"
    home.mkdir()
    shutil.copy(out / "study.json", home / "study.json")
    (home / "results.csv").write_text("the user's own results")
    (home / "thesis.tex").write_text("years of work")
    with pytest.raises(UserError, match=r"is not a study folder of fmu-moda's"):
        check_outdir(home)
    # A case folder replaced by --force keeps what the user added to it.
    (case / "my_notes.txt").write_text("mine")
    with pytest.raises(UserError, match="my_notes.txt"):
        run_study(load_study(study_file(project_copy, GRID)), out, workers=1, force=True)
    assert (case / "my_notes.txt").read_text() == "mine"
