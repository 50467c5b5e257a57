"""Benchmark of validating a study (``load_study``) before any case runs.

Printed, in seconds of wall time, with the peak memory of the process:

- grids over the head-acceleration workflow of 1,000, 10,000 and 100,000
  cases (the suspension's and the seat's stiffness, and two FROIs), and a
  Latin hypercube of 100,000 samples;
- a range of ``num: 1000000000`` (refused by its count, never made);
- for comparison, 100 cases each validated as a workflow file of its own
  (``load_workflow`` with the FMU build check), as ``load_study`` once did:
  24 ms a case, 26 s for 1,000, 44 minutes for 100,000.

Run:  python benchmarks/bench_study.py   (about half a minute on two cores)
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path

from fmu_moda.errors import UserError
from fmu_moda.workflow.loader import load_workflow
from fmu_moda.workflow.study import load_study

REPOSITORY = Path(__file__).resolve().parents[1]
BASE = REPOSITORY / "workflows" / "quarter_car_head_acceleration.yaml"


def grid(k_s: int, k_e: int) -> str:
    return (
        f"study: bench\nworkflow: {BASE}\nvary:\n"
        f"  Suspension.k_s: {{from: 5000, to: 50000, num: {k_s}, scale: log}}\n"
        f"  Seat.k_e: {{from: 20000, to: 200000, num: {k_e}, scale: log}}\n"
        "  criteria.froi: [50, 100]\n"
    )


def latin(samples: int) -> str:
    return (
        f"study: bench\nworkflow: {BASE}\nvary:\n"
        "  Suspension.k_s: {from: 5000, to: 50000, num: 2, scale: log}\n"
        "  Seat.k_e: {from: 20000, to: 200000, num: 2, scale: log}\n"
        "  criteria.epsilon: {from: 0.05, to: 0.2, num: 2}\n"
        f"sampling: {{method: latin-hypercube, samples: {samples}, seed: 1}}\n"
    )


def timed(path: Path, text: str):
    path.write_text(text)
    start = time.perf_counter()
    try:
        study = load_study(path)
    except UserError as error:
        return time.perf_counter() - start, str(error)
    return time.perf_counter() - start, study


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main():
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "study.yaml"
        timed(path, grid(2, 1))  # the FMUs built and read, the imports done
        print("load_study, seconds of wall time (peak memory of the process so far)")
        for k_s, k_e in ((50, 10), (500, 10), (1000, 50)):
            seconds, study = timed(path, grid(k_s, k_e))
            print(
                f"  grid of {len(study.cases):>7,} cases:           {seconds:7.2f} s   "
                f"{seconds / len(study.cases) * 1e6:6.1f} us a case   ({peak_mb():.0f} MB)"
            )
        seconds, study = timed(path, latin(100_000))
        print(
            f"  latin hypercube of {len(study.cases):,}:   {seconds:7.2f} s   "
            f"{seconds / len(study.cases) * 1e6:6.1f} us a case   ({peak_mb():.0f} MB)"
        )
        seconds, said = timed(path, grid(1_000_000_000, 1))
        print(f"  num: 1000000000 refused:        {seconds:7.2f} s   ({peak_mb():.0f} MB): {said.split(': ', 1)[1]}")
        seconds, study = timed(path, grid(50, 1))
        start = time.perf_counter()
        for case in study.cases[:100]:
            load_workflow(case.workflow, base=case.base, build=True, source=case.source)
        whole = (time.perf_counter() - start) / 100
        print(
            f"  each case as a workflow file (before): {whole * 1e3:.1f} ms a case, "
            f"{whole * 1000:.0f} s for 1,000, {whole * 100_000 / 60:.0f} min for 100,000"
        )


if __name__ == "__main__":
    main()
