"""Benchmark of the library against the command on a chain of 300 components:
the BLAS threads of a Python caller.

The ``fmu-moda`` command sets one BLAS thread before numpy loads; a Python
program that calls ``deduce_workflow`` and ``write_bundle`` has loaded numpy
with its own threads (OpenBLAS: one per core), and the library limits them
to one for its calls (:mod:`fmu_moda.blas_threads`). Each run is a process
of its own, with the linearisations cached (a first, untimed run fills the
cache), one after the other (A B C A B C):

- ``api``: a Python caller that imported numpy and scipy, no BLAS variable
  set: seconds of ``deduce_workflow`` and of ``write_bundle`` without
  figures, and the BLAS threads the first progress line of each saw;
- ``api, OPENBLAS_NUM_THREADS=1``: the same with the variables the command
  sets, before numpy loads;
- ``cli``: ``fmu-moda deduce --no-figures``, the process's wall time;
- with ``--against REV``, ``api`` in a git revision's tree too (before);
- with ``--load N``, while N processes spin on the cores (as other jobs on a
  shared machine: OpenBLAS's idle threads spin too, and take turns with them).

Printed per mode: the minimum and median over the runs, and the process's
wall time.

Run:  python benchmarks/bench_api_blas.py [--size 300] [--repeat 3] [--against REV] [--load 1]
      (about 15 s a run at N = 300 on two cores)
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

import yaml
from bench_blas import Load
from bench_chain import OSCILLATOR, chain_workflow
from revision import worktree

from fmu_moda.moda.engine_data import Criteria
from fmu_moda.modelica import library

REPOSITORY = Path(__file__).resolve().parents[1]
#: The BLAS variables the command sets (fmu_moda.blas_threads.VARIABLES).
VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: A Python caller: numpy and scipy loaded first, then the library's two calls, timed.
CALLER = """
import json, sys, time
import numpy, scipy.linalg
from threadpoolctl import threadpool_info
import fmu_moda

def threads():
    return sorted({pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"})

seen = {}
def progress(stage):
    return lambda line: seen.setdefault(stage, threads())

start = time.perf_counter()
deduction = fmu_moda.deduce_workflow(sys.argv[1], progress=progress("deduce"))
middle = time.perf_counter()
fmu_moda.write_bundle(deduction, sys.argv[2], draw_figures=False, progress=progress("bundle"))
end = time.perf_counter()
print(json.dumps({"deduce": middle - start, "bundle": end - middle, "threads": seen, "outside": threads()}))
"""


def environment(tree: Path, one_thread: bool) -> dict:
    clean = {name: value for name, value in os.environ.items() if name not in VARIABLES}
    clean["PYTHONPATH"] = str(tree)
    return {**clean, **dict.fromkeys(VARIABLES, "1")} if one_thread else clean


def api_run(tree: Path, workflow: Path, one_thread: bool) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", CALLER, str(workflow), str(Path(scratch) / "bundle")],
            cwd=tree,
            env=environment(tree, one_thread),
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"the caller failed in {tree}:\n{done.stderr}")
    return {**json.loads(done.stdout.splitlines()[-1]), "wall": wall}


def cli_run(workflow: Path) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "fmu_moda.cli", "deduce", "--quiet", "--no-figures", str(workflow), "-o", scratch],
            cwd=REPOSITORY,
            env=environment(REPOSITORY, one_thread=False),
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: a gate failed, the bundle is written
        sys.exit(f"fmu-moda deduce failed:\n{done.stderr}")
    return {"wall": wall}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=300, help="components in the chain")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each mode")
    parser.add_argument("--against", metavar="REV", help="a git revision whose library runs alternate with these")
    parser.add_argument("--load", type=int, default=0, help="processes spinning on the cores during the runs")
    arguments = parser.parse_args(argv)
    for fmu in OSCILLATOR:
        library.ensure_fmu(fmu)
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        workflow = scratch / f"chain_{arguments.size}.yaml"
        workflow.write_text(yaml.safe_dump(chain_workflow(arguments.size, Criteria(30.0, 0.1, 0.12))))
        modes = {
            "api": lambda: api_run(REPOSITORY, workflow, one_thread=False),
            "api, OPENBLAS_NUM_THREADS=1": lambda: api_run(REPOSITORY, workflow, one_thread=True),
            "cli --no-figures": lambda: cli_run(workflow),
        }
        context = worktree(arguments.against, scratch) if arguments.against else None
        if context is not None:
            old = context.__enter__()
            modes[f"api at {arguments.against}"] = lambda: api_run(old, workflow, one_thread=False)
        try:
            api_run(REPOSITORY, workflow, one_thread=True)  # fills the linearisation cache
            print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
            runs: dict[str, list[dict]] = {mode: [] for mode in modes}
            with Load(arguments.load):
                for number in range(arguments.repeat):
                    for mode, run in modes.items():
                        runs[mode].append(run())
                        print(f"run {number + 1}, {mode}: {runs[mode][-1]}", flush=True)
        finally:
            if context is not None:
                context.__exit__(None, None, None)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(
        f"\nchain of {arguments.size} components, {arguments.load} processes spinning, seconds, "
        f"min / median of {arguments.repeat} runs"
    )
    print(f"{'':<34} {'deduce_workflow':>16} {'write_bundle':>16} {'process':>16}  BLAS threads inside")
    for mode, values in runs.items():
        cells = [
            f"{min(v[key] for v in values):7.2f} / {statistics.median(v[key] for v in values):5.2f}"
            if key in values[0]
            else f"{'-':>15}"
            for key in ("deduce", "bundle", "wall")
        ]
        inside = values[0].get("threads", {})
        print(f"{mode:<34} " + " ".join(f"{c:>16}" for c in cells) + f"  {inside or '-'}")


if __name__ == "__main__":
    main()
