"""Benchmark of the warm main job: ``fmu-moda deduce`` on the paper's workflows.

"Warm" means the example FMUs are built and their linearisations cached, as
on a second run or in a CI step after the first. Printed, for the tree this
script belongs to and, with ``--against REV``, for a git revision checked out
in a temporary worktree and run in the same Python environment:

- the wall time of ``fmu-moda deduce`` on the tire-deflection workflow, with
  figures, with ``--no-figures`` and with ``--no-linear-fmu`` (median of
  ``--repeat`` runs; the first and the last differ by what the linear FMU
  costs a warm run);
- the four paper workflows one after the other, with figures: four
  commands, and one command given all four (a tree that takes one
  workflow per command shows "-" there);
- the cumulative import time of ``fmu_moda.bundle.writer`` (``python -X importtime``);
- and, with ``--against``, the ratio new / old of each;
- what the bundle's linear FMU costs, in this tree: cold (an empty cache
  folder: the runtime compiled), warm (the same model: the FMU from the
  cache), and a model with other matrices (the runtime from the cache); and
  a 600-state chain's FMU built and simulated by fmpy, Co-Simulation and
  Model Exchange;
- what measuring how the bundle simulates (the SSP in fmpy's master, at
  its step and half of it) costs the tire deflection's bundle, in this
  tree: the check's own seconds in a cold run, and the bundle written warm
  with and without it, with figures (it runs while they are drawn) and
  without;
- then the import time by package of ``fmu_moda.bundle.writer`` (the main
  process) and of ``fmu_moda.bundle.figures`` (the figures' drawers), per tree.

A revision older than ``--no-figures`` (``--no-linear-fmu``) shows "-" there. The first run of each
tree builds its example FMUs (cold, not timed); the linearisation cache is
shared, as it is keyed by content.

First of all, the ratio of the warm main job (with figures, and with
``--no-figures``) to a bare start of Python with numpy, scipy.linalg and
fmpy (:data:`BARE_START`), per tree, from ``--rounds`` rounds of
interleaved runs (bare, job, bare, job, ...), min and median, and whether
Python's bytecode cache was on (``--ratios-only`` stops there).

Run:  python benchmarks/bench_main_job.py [--repeat 3] [--rounds 6] [--against REV] [--ratios-only]
(about a minute per tree; building a revision's FMUs adds about 40 s).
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
from contextlib import ExitStack
from pathlib import Path

from revision import worktree

REPOSITORY = Path(__file__).resolve().parents[1]
TIRE = "workflows/quarter_car_tire_deflection.yaml"
PAPER = [
    "workflows/quarter_car_tire_deflection.yaml",
    "workflows/quarter_car_head_acceleration.yaml",
    "workflows/quarter_car_both_outputs.yaml",
    "workflows/quarter_car_extended_moda.yaml",
]


def environment(tree: Path) -> dict:
    """The environment of a timed run: ``tree`` on the path, and Python's
    default of caching bytecode (a user's runs read their ``.pyc`` files;
    without them every run compiles fmu-moda's modules again)."""
    variables = dict(os.environ, PYTHONPATH=str(tree))
    variables.pop("PYTHONDONTWRITEBYTECODE", None)
    return variables


def deduce(tree: Path, workflows: list[str], *options: str) -> float | None:
    """Seconds of wall time for ``deduce`` of ``workflows`` in ``tree``, or
    None if that tree does not know an option."""
    start = time.perf_counter()
    for workflow in workflows:
        with tempfile.TemporaryDirectory() as scratch:
            done = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "fmu_moda.cli",
                    "deduce",
                    "--quiet",
                    *options,
                    workflow,
                    "-o",
                    str(Path(scratch) / "out"),
                ],
                cwd=tree,
                env=environment(tree),
                capture_output=True,
                text=True,
            )
        if done.returncode != 0:
            if "unrecognized arguments" in done.stderr:
                return None
            raise SystemExit(f"{tree}: deduce {workflow} failed: {done.stderr.strip()}")
    return time.perf_counter() - start


def deduce_together(tree: Path, workflows: list[str]) -> float | None:
    """Seconds of wall time for one ``deduce`` of all ``workflows``, or None
    if that tree takes one workflow per command."""
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "fmu_moda.cli", "deduce", "--quiet", *workflows, "-o", str(Path(scratch) / "out")],
            cwd=tree,
            env=environment(tree),
            capture_output=True,
            text=True,
        )
        seconds = time.perf_counter() - start
    if done.returncode != 0:
        if "unrecognized arguments" in done.stderr:
            return None
        raise SystemExit(f"{tree}: deduce {' '.join(workflows)} failed: {done.stderr.strip()}")
    return seconds


def import_seconds(tree: Path) -> float:
    """Cumulative import time of fmu_moda.bundle.writer, from ``python -X importtime``."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import fmu_moda.bundle.writer"],
        cwd=tree,
        env=environment(tree),
        capture_output=True,
        text=True,
        check=True,
    )
    line = next(line for line in done.stderr.splitlines() if line.rstrip().endswith("| fmu_moda.bundle.writer"))
    return int(line.split("|")[1]) / 1e6


def import_breakdown(tree: Path, module: str, repeat: int) -> dict[str, float]:
    """Seconds of ``python -X importtime -c "import module"`` by top-level
    package (the self times of its modules summed), from the run of median
    total of ``repeat``."""
    runs = []
    for _ in range(repeat):
        done = subprocess.run(
            [sys.executable, "-X", "importtime", "-c", f"import {module}"],
            cwd=tree,
            env=environment(tree),
            capture_output=True,
            text=True,
            check=True,
        )
        packages: dict[str, float] = {}
        for line in done.stderr.splitlines():
            fields = line.removeprefix("import time:").split("|")
            if len(fields) == 3 and fields[0].strip().isdigit():
                package = fields[2].strip().split(".")[0]
                packages[package] = packages.get(package, 0.0) + int(fields[0]) / 1e6
        runs.append(packages)
    runs.sort(key=lambda packages: sum(packages.values()))
    return runs[len(runs) // 2]


def print_breakdowns(trees: dict[str, Path], repeat: int, shown: int = 8) -> None:
    """The import breakdown of the main process (fmu_moda.bundle.writer) and of the
    figures' drawers (fmu_moda.bundle.figures), per tree: the largest packages."""
    for module, who in (("fmu_moda.bundle.writer", "the main process"), ("fmu_moda.bundle.figures", "the drawers")):
        breakdowns = {name: import_breakdown(tree, module, repeat) for name, tree in trees.items()}
        most = {
            package: max(packages.get(package, 0.0) for packages in breakdowns.values())
            for packages in breakdowns.values()
            for package in packages
        }
        largest = sorted(most, key=most.get, reverse=True)[:shown]
        print(f"\nimport {module} ({who}), seconds by package (python -X importtime, self times summed)")
        print(f"{'':>12} " + " ".join(f"{package:>10}" for package in largest) + f" {'all':>10}")
        for name, packages in breakdowns.items():
            print(
                f"{name:>12} "
                + " ".join(f"{packages.get(package, 0.0):>10.3f}" for package in largest)
                + f" {sum(packages.values()):>10.3f}"
            )


#: Run in this tree's Python with an empty cache folder: the linear FMU's costs, as JSON.
LINEAR_FMU_COSTS = """
import dataclasses, json, sys, tempfile, time
from pathlib import Path
import fmpy
import numpy as np
import fmu_moda
from fmu_moda.bundle.linear_fmu import write_linear_fmu
from fmu_moda.bundle.model_files import deduced_model
from fmu_moda.modelica.linear_fmu import Experiment, build_linear_fmu

deduction = fmu_moda.deduce_workflow(sys.argv[1], progress=lambda line: None)
out = Path(tempfile.mkdtemp())
seconds = {}

def timed(label, call):
    start = time.perf_counter()
    result = call()
    seconds.setdefault(label, []).append(time.perf_counter() - start)
    return result

timed("cold", lambda: write_linear_fmu(deduction, out / "cold.fmu", lambda line: None))
for k in range(int(sys.argv[2])):
    timed("warm", lambda: write_linear_fmu(deduction, out / f"warm{k}.fmu", lambda line: None))
    other = dataclasses.replace(deduced_model(deduction), A=deduced_model(deduction).A * (1 + 1e-3 * (k + 1)))
    timed("other matrices", lambda: build_linear_fmu(other, out / f"other{k}.fmu"))

# The bundle written warm, with and without its linear FMU, one after the other.
for k in range(int(sys.argv[2])):
    for flag in (True, False):
        timed(f"bundle {flag}", lambda: fmu_moda.write_bundle(
            deduction, out / f"bundle-{flag}-{k}", draw_figures=False, progress=lambda line: None, linear_fmu=flag))

# The 600-state chain: 300 masses on ground springs, coupled to their neighbours.
masses, n = 300, 600
A = np.zeros((n, n))
for i in range(masses):
    near = [j for j in (i - 1, i + 1) if 0 <= j < masses]
    A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = 1.0, -1.0 - len(near), -0.2 - 0.05 * len(near)
    for j in near:
        A[2 * i + 1, 2 * j], A[2 * i + 1, 2 * j + 1] = 1.0, 0.05
B, C = np.zeros((n, 1)), np.zeros((1, n))
B[1, 0], C[0, 0] = 1.0, 1.0
chain = fmu_moda.LinearModel(A, B, C, [[0.0]], [f"x{i}" for i in range(n)], ["u"], ["y"], name="chain")
step = 2 * np.pi / np.abs(np.linalg.eigvals(A)).max() / 12
experiment = Experiment(0.0, 258 * step, step)
path = timed("chain build", lambda: build_linear_fmu(chain, out / "chain.fmu", experiment=experiment).path)
for kind, tolerance in (("CoSimulation", None), ("ModelExchange", 1e-10)):
    timed(f"chain {kind}", lambda: fmpy.simulate_fmu(str(path), fmi_type=kind, start_values={"u": 1.0},
                                                     relative_tolerance=tolerance, validate=False))
print(json.dumps(seconds))
"""


def linear_fmu_costs(repeat: int) -> dict[str, list[float]] | None:
    """Seconds of the linear FMU's builds and of the chain's, in this tree, with an empty cache folder."""
    with tempfile.TemporaryDirectory() as cache:
        done = subprocess.run(
            [sys.executable, "-c", LINEAR_FMU_COSTS, TIRE, str(repeat)],
            cwd=REPOSITORY,
            env={**environment(REPOSITORY), "FMU_MODA_CACHE": cache},
            capture_output=True,
            text=True,
        )
    if done.returncode != 0:
        raise SystemExit(f"the linear FMU's costs failed: {done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def linear_import_seconds() -> float:
    """Self time of importing the linear FMU's modules with fmu_moda.bundle.writer (``python -X importtime``)."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import fmu_moda.bundle.writer"],
        cwd=REPOSITORY,
        env=environment(REPOSITORY),
        capture_output=True,
        text=True,
        check=True,
    )
    mine = ("fmu_moda.bundle.linear_fmu", "fmu_moda.modelica.linear_fmu", "fmu_moda.modelica.linear_description")
    seconds = 0.0
    for line in done.stderr.splitlines():
        fields = line.removeprefix("import time:").split("|")
        if len(fields) == 3 and fields[2].strip() in (*mine, "fmu_moda.modelica.fmu_file"):
            seconds += int(fields[0]) / 1e6
    return seconds


def print_linear_fmu_costs(repeat: int) -> None:
    costs = linear_fmu_costs(repeat)
    median = statistics.median
    print("\nthe tire deflection's linear FMU (this tree, an empty cache folder), seconds")
    print(f"  cold, the runtime compiled:           {costs['cold'][0]:.3f}")
    print(f"  warm, the FMU from the cache:         {median(costs['warm']):.4f} (median of {repeat})")
    print(f"  other matrices, the runtime cached:   {median(costs['other matrices']):.4f}")
    with_it, without = median(costs["bundle True"]), median(costs["bundle False"])
    print(f"  write_bundle warm, --no-figures, with it / without: {with_it:.4f} / {without:.4f} (one process)")
    imports = median([linear_import_seconds() for _ in range(repeat)])
    print(f"  importing its modules:                {imports:.4f}")
    print("a 600-state chain's linear FMU, seconds")
    print(f"  built (runtime cached):               {costs['chain build'][0]:.3f}")
    print(f"  fmpy Co-Simulation, 258 steps:        {costs['chain CoSimulation'][0]:.3f}")
    print(f"  fmpy Model Exchange (CVode, rtol 1e-10): {costs['chain ModelExchange'][0]:.3f}")


#: Run in this tree's Python with an empty cache folder: what the check of how the bundle simulates
#: costs the tire deflection's bundle, as JSON.
SIMULATION_CHECK_COSTS = """
import json, shutil, sys, tempfile, time
from pathlib import Path
import fmu_moda
from fmu_moda.bundle.writer import write_bundle

out = Path(tempfile.mkdtemp())
start = time.perf_counter()
deduction = fmu_moda.deduce_workflow(sys.argv[1], progress=lambda line: None)
bundle = write_bundle(deduction, out / "cold", progress=lambda line: None)
seconds = {"cold run": [time.perf_counter() - start], "cold check": [bundle.report["bundle_simulation"]["seconds"]]}
for k in range(int(sys.argv[2])):
    for figures in (True, False):
        for check in (True, False):
            folder = out / f"{k}{figures}{check}"
            start = time.perf_counter()
            write_bundle(deduction, folder, progress=lambda line: None, draw_figures=figures, simulation_check=check)
            seconds.setdefault(f"{figures} {check}", []).append(time.perf_counter() - start)
            shutil.rmtree(folder)
print(json.dumps(seconds))
"""


def print_simulation_check_costs(repeat: int) -> None:
    """What measuring how the bundle simulates costs the tire deflection's bundle, in this tree."""
    with tempfile.TemporaryDirectory() as cache:
        done = subprocess.run(
            [sys.executable, "-c", SIMULATION_CHECK_COSTS, TIRE, str(repeat)],
            cwd=REPOSITORY,
            env={**environment(REPOSITORY), "FMU_MODA_CACHE": cache},
            capture_output=True,
            text=True,
        )
    if done.returncode != 0:
        raise SystemExit(f"the simulation check's costs failed: {done.stderr.strip()}")
    costs = {key: statistics.median(values) for key, values in json.loads(done.stdout.strip().splitlines()[-1]).items()}
    print("\nhow the tire deflection's bundle simulates, measured (this tree), seconds")
    print(f"  cold (an empty cache folder): the check {costs['cold check']:.3f} of a run of {costs['cold run']:.2f}")
    for figures, label in ((True, "with figures"), (False, "no figures")):
        with_check, without = costs[f"{figures} True"], costs[f"{figures} False"]
        print(
            f"  warm, the bundle written {label}: {with_check:.3f} with the check, {without:.3f} without, "
            f"+{with_check - without:.3f} (median of {repeat})"
        )


#: The bare start the main job is measured against: Python with the libraries it cannot do without.
BARE_START = "import numpy, scipy.linalg, fmpy"


def bare_start(tree: Path) -> float:
    """Seconds of wall time of ``python -c BARE_START`` in ``tree``'s environment."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", BARE_START], cwd=tree, env=environment(tree), check=True)
    return time.perf_counter() - start


def bytecode_cache(tree: Path) -> str:
    """Whether the timed runs read and write Python's bytecode cache, and whether fmu_moda's is there."""
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import importlib.util, os, sys, fmu_moda.cli as m; "
            "print(sys.flags.dont_write_bytecode, os.path.isfile(importlib.util.cache_from_source(m.__file__)))",
        ],
        cwd=tree,
        env=environment(tree),
        capture_output=True,
        text=True,
        check=True,
    )
    off, present = (word == "True" for word in done.stdout.split())
    return (
        f"Python's bytecode cache is {'off' if off else 'on'} "
        f"(fmu_moda's .pyc files {'present' if present else 'absent'})"
    )


def ratios(trees: dict[str, Path], rounds: int) -> dict[str, dict[str, list[float]]]:
    """Seconds of the bare start and of the warm main job with and without
    figures, per tree, from ``rounds`` rounds of interleaved runs: in each,
    every tree runs bare start, job with figures, bare start, job with
    ``--no-figures``."""
    for tree in trees.values():
        deduce(tree, [TIRE])  # warm: FMUs built, linearisations and figures cached
    seconds = {name: {"bare start": [], "with figures": [], "--no-figures": []} for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            for job, options in (("with figures", ()), ("--no-figures", ("--no-figures",))):
                seconds[name]["bare start"].append(bare_start(tree))
                seconds[name][job].append(deduce(tree, [TIRE], *options))
    return seconds


def print_ratios(seconds: dict[str, dict[str, list[float]]], rounds: int) -> None:
    median = statistics.median
    print(f"warm main job against a bare start ({BARE_START!r}), {rounds} rounds of interleaved runs")
    print(f"{'':>12} {'bare start s':>14} {'with figures s':>16} {'ratio':>12} {'--no-figures s':>16} {'ratio':>12}")
    print(f"{'':>12} " + " ".join(f"{'min / median':>{width}}" for width in (14, 16, 12, 16, 12)))
    for name, runs in seconds.items():
        bare = runs["bare start"]
        cells = [f"{min(bare):.2f} / {median(bare):.2f}"]
        for job in ("with figures", "--no-figures"):
            values = runs[job]
            if None in values:
                cells += ["-", "-"]
                continue
            cells += [
                f"{min(values):.2f} / {median(values):.2f}",
                f"{min(values) / min(bare):.2f} / {median(values) / median(bare):.2f}",
            ]
        print(f"{name:>12} {cells[0]:>14} {cells[1]:>16} {cells[2]:>12} {cells[3]:>16} {cells[4]:>12}")


def measure(tree: Path, repeat: int) -> dict:
    deduce(tree, [TIRE])  # builds the example FMUs, warms the caches

    def median(values):
        return None if None in values else statistics.median(values)

    return {
        "with figures": median([deduce(tree, [TIRE]) for _ in range(repeat)]),
        "--no-figures": median([deduce(tree, [TIRE], "--no-figures") for _ in range(repeat)]),
        "--no-linear-fmu": median([deduce(tree, [TIRE], "--no-linear-fmu") for _ in range(repeat)]),
        "4 paper workflows": median([deduce(tree, PAPER) for _ in range(max(1, repeat // 2))]),
        "4 in one command": median([deduce_together(tree, PAPER) for _ in range(max(1, repeat // 2))]),
        "import fmu_moda.bundle.writer": median([import_seconds(tree) for _ in range(repeat)]),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", metavar="REV", help="a git revision to compare with, e.g. HEAD~5")
    parser.add_argument("--rounds", type=int, default=6, help="rounds of interleaved runs for the ratios")
    parser.add_argument("--ratios-only", action="store_true", help="print only the ratios to a bare start")
    arguments = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch, ExitStack() as stack:
        trees = {"this tree": REPOSITORY}
        if arguments.against:
            trees[arguments.against] = stack.enter_context(worktree(arguments.against, Path(scratch)))
        print(bytecode_cache(REPOSITORY))
        print_ratios(ratios(trees, arguments.rounds), arguments.rounds)
        if arguments.ratios_only:
            return
        print()
        rows = {name: measure(tree, arguments.repeat) for name, tree in trees.items()}
        report(rows, arguments)
        print_linear_fmu_costs(arguments.repeat)
        print_simulation_check_costs(arguments.repeat)
        print_breakdowns(trees, arguments.repeat)


def report(rows: dict, arguments) -> None:
    """The table of wall times, and the ratios new / old."""
    keys = list(rows["this tree"])
    print(f"warm main job, seconds of wall time (median of {arguments.repeat})")
    print(f"{'':>12} " + " ".join(f"{key:>22}" for key in keys))

    def show(value):
        return "-" if value is None else f"{value:.2f}"

    for name, row in rows.items():
        print(f"{name:>12} " + " ".join(f"{show(row[key]):>22}" for key in keys))
    if arguments.against:
        new, old = rows["this tree"], rows[arguments.against]
        ratios = [f"{new[key] / old[key]:.2f}" if new[key] and old[key] else "-" for key in keys]
        print(f"{'new / old':>12} " + " ".join(f"{ratio:>22}" for ratio in ratios))


if __name__ == "__main__":
    main()
