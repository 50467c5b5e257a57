"""Benchmark of the whole pipeline on a chain of N components from ONE FMU.

Every component of the chain is the Oscillator of ``fmus/fig1/Oscillator.mo``
(rank 0 rigid, rank 1 a spring and damper under the mass), instantiated N
times with its own parameters: masses 1-10 kg, natural frequencies
sqrt(k/m) log-uniform over 3-3000 rad/s and damping ratios 0.05-0.3, seeded.
The components are stacked bottom to top; a base velocity drives the bottom,
the top acceleration is the output.

For N in (10, 30, 100) the workflow (written as a dict) is validated, each
of the 2N variants is linearised once from the FMU, and IO-MODA runs in the
forward and the reverse order on the same linear models. Printed per run:
the time of validation, linearisation and each engine stage; the numbers of
candidates, c/o checks, balanced realizations and eigendecompositions; the
time in the LAPACK-level solvers (Schur form, SLICOT SB03OD Lyapunov solves
and the SVD of the balanced realization; eigenvalues), and the engine's own
time against 1.5 x the solver time.

Run:  python benchmarks/bench_chain.py [--sizes 10 30 100] [--froi 30] [--epsilon 0.01]
(about a minute for the three sizes; ``--sizes 10 30`` takes a few seconds).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_moda.deduction import candidate_assembler, linearize_components
from fmu_moda.engine import Criteria, Options, deduce
from fmu_moda.fmu import cache
from fmu_moda.modelica import library
from fmu_moda.workflow import load_workflow
from solver_clock import SolverClock

REPOSITORY = Path(__file__).resolve().parents[1]
OSCILLATOR = [REPOSITORY / "fmus" / "fig1" / f"OscillatorR{rank}.fmu" for rank in (0, 1)]


def chain_workflow(size: int, criteria: Criteria, seed: int = 0) -> dict:
    """The workflow of an N-component chain, as the YAML file would read."""
    rng = np.random.default_rng(seed)
    mass = rng.uniform(1.0, 10.0, size)
    omega = np.exp(rng.uniform(np.log(3.0), np.log(3000.0), size))
    zeta = rng.uniform(0.05, 0.3, size)
    names = [f"C{k:03d}" for k in range(size)]
    components = [{"name": name,
                   "parameters": {"k": float(w ** 2 * m), "c": float(2 * z * w * m), "m": float(m)},
                   "variants": [str(path) for path in OSCILLATOR]}
                  for name, m, w, z in zip(names, mass, omega, zeta)]
    connections = []
    for below, above in zip(names, names[1:]):
        connections += [f"{below}.v -> {above}.v_base", f"{below}.a -> {above}.a_base",
                        f"{above}.F_base -> {below}.F_top"]
    return {"system": f"chain of {size}",
            "criteria": {"froi": criteria.froi, "alpha": criteria.alpha, "epsilon": criteria.epsilon},
            "components": components, "connections": connections,
            "inputs": {"base_velocity": f"{names[0]}.v_base"},
            "outputs": {"top_acceleration": f"{names[-1]}.a"},
            "hold": [f"{names[0]}.a_base", f"{names[-1]}.F_top"]}


def bench(size: int, criteria: Criteria, seed: int) -> list[dict]:
    start = time.perf_counter()
    spec = load_workflow(chain_workflow(size, criteria, seed), source=f"chain of {size}")
    validating = time.perf_counter() - start
    start = time.perf_counter()
    models, linearizations = linearize_components(spec, progress=lambda line: None)
    linearizing = time.perf_counter() - start
    rows = []
    for order in ("forward", "reverse"):
        assemble = candidate_assembler(spec, models)
        with SolverClock() as clock:
            start = time.perf_counter()
            result = deduce(spec.component_variants(), assemble, spec.criteria, Options(order=order))
            total = time.perf_counter() - start
        c = result.counters
        engine = total - c.seconds_assembling
        rows.append(dict(size=size, order=order, rank=result.system_rank, validate=validating,
                         linearize=linearizing, linearizations=len(linearizations), stage1=c.seconds_stage1,
                         stage2=c.seconds_stage2, candidates=c.candidates_assembled, checks=c.co_checks,
                         balanced=c.balanced_realizations, eigen=c.eigendecompositions,
                         assembly=c.seconds_assembling, lyapunov=clock.seconds["lyapunov"],
                         eigenvalues=clock.seconds["eigenvalues"], solver=clock.total, engine=engine,
                         ranks=result.ranks))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100])
    # The random chains spread their sigma widely; epsilon = 0.01 lets stage 1
    # run for a dozen iterations or so before no candidate passes.
    parser.add_argument("--froi", type=float, default=30.0, help="rad/s")
    parser.add_argument("--alpha", type=float, default=0.1)
    parser.add_argument("--epsilon", type=float, default=0.01)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    criteria = Criteria(arguments.froi, arguments.alpha, arguments.epsilon)
    for fmu in OSCILLATOR:
        library.ensure_fmu(fmu)
    # A cache of its own, so that every linearisation is measured, not recalled.
    os.environ[cache.ENVIRONMENT_VARIABLE] = tempfile.mkdtemp(prefix="fmu-moda-bench-")
    cache.clear_memory()

    print(f"FROI {criteria.froi:g} rad/s, alpha {criteria.alpha:g}, epsilon {criteria.epsilon:g}; times in "
          "seconds.\nsolver = Lyapunov (Schur, SB03OD, SVD) + eigenvalues; engine = engine total - assembly")
    header = ("N", "order", "rank", "valid.", "linear.", "stage1", "stage2", "cand.", "c/o", "balanced", "eig",
              "assembly", "lyapunov", "eigvals", "engine", "1.5xsolver", "engine/solver")
    line = ("{:>4} {:>8} {:>4} {:>6} {:>7} {:>7} {:>7} {:>6} {:>5} {:>8} {:>5} {:>8} {:>8} {:>7} {:>7} "
            "{:>10} {:>13}")
    print(line.format(*header))
    for size in arguments.sizes:
        rows = bench(size, criteria, arguments.seed)
        for row in rows:
            print(line.format(size, row["order"], row["rank"], f"{row['validate']:.2f}", f"{row['linearize']:.2f}",
                              f"{row['stage1']:.3f}", f"{row['stage2']:.3f}", row["candidates"], row["checks"],
                              row["balanced"], row["eigen"], f"{row['assembly']:.3f}", f"{row['lyapunov']:.3f}",
                              f"{row['eigenvalues']:.3f}", f"{row['engine']:.3f}", f"{1.5 * row['solver']:.3f}",
                              f"{row['engine'] / row['solver']:.2f}" if row["solver"] else "-"))
        print(f"{size:>4} {2 * size} variants linearised as {rows[0]['linearizations']} distinct FMU "
              f"linearisations in {rows[0]['linearize']:.2f} s")
        if rows[0]["ranks"] != rows[1]["ranks"]:
            print(f"{size:>4} forward and reverse orders disagree: {rows[0]['ranks']} vs {rows[1]['ranks']}")


if __name__ == "__main__":
    main()
