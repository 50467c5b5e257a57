"""Benchmark of ``fmu-moda batch``: a study of 64 quarter-car cases.

The study is the head-acceleration workflow over an 8 x 8 grid of the main
spring's and the seat's stiffness. One run measures, each phase with a
linearisation cache of its own (so every linearisation is measured, not
recalled):

- ``load_study`` of the study file;
- a plain loop in this process over the cases, doing what a batch case does:
  ``deduce_workflow`` and the bundle without figures, without the linear FMU
  and without measuring how the bundle simulates;
- ``run_study`` on a LocalCluster of 1 and of 2 worker processes, without
  the Dask dashboard (``run_study``'s default; ``--dashboard`` serves it, as
  the command does by default), the cluster's start included;
- the distinct linearisations the cases need against the FMU evaluations.

Printed: the seconds, the cluster's start, the time a case takes in the loop
and on the worker (median over the cases; a worker's is the task's own time,
as results.csv says it), the overhead per case of 1 worker over the loop,
and the two ratios: 1 worker / loop (target <= 1.2) and 1 worker / 2
workers (target >= 1.7).

With ``--repeat N`` the runs are separate processes, one after the other;
with ``--against REV`` each is followed by one of a git revision's tree
(A B A B), for before and after from one sitting; with ``--wait-idle S``
each waits up to S seconds for the CPUs to be 75 % idle over a second
first (on a machine that other jobs share, a run of 2 workers needs both
cores). Each then prints its
figures, and the minimum and median of each figure and ratio over the runs
(each ratio taken within its run). The runs compute with one BLAS thread
(``OPENBLAS_NUM_THREADS=1`` unless set), as the command does: the loop is
then the same for every tree.

Run:  python benchmarks/bench_batch.py [--size 8] [--repeat 5] [--against REV] [--dashboard] [--wait-idle 120]
      (a run takes about a minute on two cores)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]

#: The figures of one run, in the order printed, with their labels.
FIGURES = {
    "load_study": "load_study, s",
    "loop": "plain loop, s",
    "batch1": "batch, 1 worker, s",
    "batch2": "batch, 2 workers, s",
    "start1": "cluster start, 1 worker, s",
    "start2": "cluster start, 2 workers, s",
    "case_loop": "a case in the loop, ms",
    "case_worker": "a case on 1 worker, ms",
    "overhead": "overhead per case, 1 worker, ms",
    "ratio_loop": "1 worker / loop (target <= 1.2)",
    "ratio_workers": "1 worker / 2 workers (target >= 1.7)",
}


def study_text(size: int) -> str:
    return (
        f"study: bench\nworkflow: {REPOSITORY / 'workflows' / 'quarter_car_head_acceleration.yaml'}\n"
        f"vary:\n  Suspension.k_s: {{from: 5000, to: 50000, num: {size}, scale: log}}\n"
        f"  Seat.k_e: {{from: 20000, to: 200000, num: {size}, scale: log}}\n"
    )


def fresh_cache(scratch: Path, name: str) -> None:
    from fmu_moda import cache_folder
    from fmu_moda.fmu import cache

    os.environ[cache_folder.ENVIRONMENT_VARIABLE] = str(scratch / name)
    cache.clear_memory()


def one_run(size: int, dashboard: bool) -> dict:
    """The figures of one run, in this process (its fmu_moda is whatever it imports).
    What the client imports is imported before anything is timed, as for the
    loop (run_study imports Dask's distributed on its first call)."""
    import distributed  # noqa: F401

    from fmu_moda.batch.run import run_study
    from fmu_moda.bundle.report import Gates
    from fmu_moda.bundle.writer import write_bundle
    from fmu_moda.pipeline.deduction import deduce_workflow
    from fmu_moda.workflow.study import load_study

    figures: dict = {}
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        path = scratch / "study.yaml"
        path.write_text(study_text(size))
        start = time.perf_counter()
        study = load_study(path)
        figures["load_study"] = time.perf_counter() - start
        cases = len(study.cases)

        fresh_cache(scratch, "loop")
        computed, each = 0, []
        start = time.perf_counter()
        for case in study.cases:
            began = time.perf_counter()
            deduction = deduce_workflow(case.spec, progress=lambda line: None)
            computed += sum(not item.stats.cache for item in deduction.linearizations)
            write_bundle(
                deduction,
                scratch / "loop" / case.id,
                Gates(),
                progress=lambda line: None,
                draw_figures=False,
                linear_fmu=False,
                simulation_check=False,
            )
            each.append(time.perf_counter() - began)
        figures["loop"] = time.perf_counter() - start
        figures["case_loop"] = 1e3 * statistics.median(each)
        figures["loop_evaluations"] = computed

        for workers in (1, 2):
            fresh_cache(scratch, f"batch{workers}")
            up = []

            def progress(result, event, up=up):
                if event == "cluster":
                    up.append(time.perf_counter())

            start = time.perf_counter()
            result = run_study(
                study,
                scratch / f"batch{workers}",
                workers=workers,
                figures=False,
                progress=progress,
                dashboard=dashboard,
            )
            figures[f"batch{workers}"] = time.perf_counter() - start
            figures[f"start{workers}"] = up[0] - start
            figures[f"done{workers}"] = result.count("done")
            figures[f"distinct{workers}"] = result.linearizations
            figures[f"evaluations{workers}"] = result.linearizations_computed
            if workers == 1:
                figures["case_worker"] = 1e3 * statistics.median(o.seconds for o in result.outcomes)
    figures["cases"] = cases
    figures["fmu_moda"] = str(Path(sys.modules["fmu_moda"].__file__).parent)
    figures["overhead"] = 1e3 * (figures["batch1"] - figures["loop"]) / cases
    figures["ratio_loop"] = figures["batch1"] / figures["loop"]
    figures["ratio_workers"] = figures["batch1"] / figures["batch2"]
    return figures


def print_run(label: str, figures: dict) -> None:
    print(
        f"{label}: {figures['cases']} cases; loop {figures['loop_evaluations']} FMU evaluations; batch "
        f"{figures['done1']} and {figures['done2']} done, {figures['distinct1']} distinct linearisations, "
        f"{figures['evaluations1']} and {figures['evaluations2']} FMU evaluations"
    )
    for key, name in FIGURES.items():
        print(f"  {name:<38} {figures[key]:9.2f}")
    sys.stdout.flush()


def idle_fraction(seconds: float = 1.0) -> float:
    """The share of the machine's CPU time that was idle over the next ``seconds`` (Linux's /proc/stat)."""

    def times():
        with open("/proc/stat") as stat:
            values = [int(value) for value in stat.readline().split()[1:]]
        return values[3] + values[4], sum(values)  # idle and iowait, all

    idle, total = times()
    time.sleep(seconds)
    idle_after, total_after = times()
    return (idle_after - idle) / max(1, total_after - total)


def wait_for_idle(limit: float, wanted: float = 0.75) -> str:
    """Wait until the CPUs were at least ``wanted`` idle over a second, for at
    most ``limit`` seconds; what was waited, to print with the run."""
    start = time.perf_counter()
    idle = idle_fraction()
    while idle < wanted and time.perf_counter() - start < limit:
        idle = idle_fraction()
    return f"waited {time.perf_counter() - start:.0f} s for idle CPUs, {idle:.0%} idle at the start"


def child(tree: Path, size: int, dashboard: bool) -> dict:
    """One run in a process of its own, importing the fmu_moda of ``tree``."""
    environment = dict(os.environ, PYTHONPATH=str(tree))
    environment.setdefault("OPENBLAS_NUM_THREADS", "1")
    command = [sys.executable, __file__, "--size", str(size), "--json"] + ["--dashboard"] * dashboard
    done = subprocess.run(command, cwd=tree, env=environment, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"a run in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.splitlines()[-1])


def summary(label: str, runs: list[dict]) -> None:
    print(f"{label}, {len(runs)} runs: min / median")
    for key, name in FIGURES.items():
        values = [run[key] for run in runs]
        print(f"  {name:<38} {min(values):9.2f} / {statistics.median(values):.2f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=8, help="values per stiffness: size x size cases")
    parser.add_argument("--repeat", type=int, default=1, help="runs, each a process of its own")
    parser.add_argument("--against", metavar="REV", help="a git revision whose runs alternate with these")
    parser.add_argument("--dashboard", action="store_true", help="serve the Dask dashboard, as the command does")
    parser.add_argument("--json", action="store_true", help="one run in this process, its figures as JSON")
    parser.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="before each run, wait up to this long for the CPUs to be 75%% idle (a machine shared with other jobs)",
    )
    arguments = parser.parse_args(argv)
    if arguments.json:
        print(json.dumps(one_run(arguments.size, arguments.dashboard)))
        return
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"dashboard: {'served' if arguments.dashboard else 'not served (run_study default)'}")
    if arguments.repeat == 1 and not arguments.against:
        print_run("this tree", one_run(arguments.size, arguments.dashboard))
        return
    from revision import worktree

    runs: dict[str, list[dict]] = {"this tree": []}
    with tempfile.TemporaryDirectory() as scratch:
        trees = {"this tree": REPOSITORY}
        if arguments.against:
            context = worktree(arguments.against, Path(scratch))
            trees[arguments.against] = context.__enter__()
            runs[arguments.against] = []
        try:
            for number in range(arguments.repeat):
                for label, tree in trees.items():
                    waited = wait_for_idle(arguments.wait_idle) if arguments.wait_idle else ""
                    runs[label].append(child(tree, arguments.size, arguments.dashboard))
                    print_run(f"run {number + 1}, {label}" + (f" ({waited})" if waited else ""), runs[label][-1])
        finally:
            if arguments.against:
                context.__exit__(None, None, None)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    for label, values in runs.items():
        summary(label, values)


if __name__ == "__main__":
    main()
