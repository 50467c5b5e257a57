"""Benchmark of the whole pipeline on a chain of N components from ONE FMU.

Every component of the chain is the Oscillator of ``fmus/fig1/Oscillator.mo``
(rank 0 rigid, rank 1 a spring and damper under the mass), instantiated N
times with its own parameters: masses 1-10 kg, natural frequencies
sqrt(k/m) log-uniform over 3-3000 rad/s and damping ratios 0.05-0.3, seeded.
The components are stacked bottom to top; a base velocity drives the bottom,
the top acceleration is the output.

For N in (10, 30, 100) the workflow (written as a dict) is validated, each
of the 2N variants is linearised once from the FMU, and IO-MODA runs at each
epsilon (0.01 and 0.12) in the forward and the reverse order on the same
linear models. Printed per run: the time of validation, linearisation and
each engine stage; the numbers of candidates, c/o checks, balanced
realizations and eigendecompositions; the time in the solvers
(``solver_clock``: LAPACK and SLICOT, the Schur form, SB03OD Lyapunov solves
and SVD of the balanced realization and the eigenvalues; and Arb's calls
in the extended-precision referee), the engine's own time (the total less
the assembly), the total over the solver time, and, without the referee,
the total less the referee's time over the LAPACK and SLICOT time alone.
The stage times, the assembly time and the counts are of the deduction
itself; the engine, total and solver times also include the further runs
that find the epsilon window (and the assembly those alone need).

Also printed per run, for the old rule that declared a candidate exactly
redundant when its smallest Hankel singular value was at most 1e-12 of the
largest: how many distinct checked candidates it flags ("old"), and of
those the new engine (the PBH test) does not find exactly redundant, how
many Eq. 9 keeps ("wrong": the old rule would have eliminated them) and how
many Eq. 9 eliminates anyway ("near", nearly redundant). Conversely
("pbh"), how many candidates the PBH test eliminates although Eq. 9 alone
would keep them: a chain driven at one end and seen at the other has no
exactly redundant mode, so these would be the new rule's own wrong
eliminations. Then the number of window runs, the candidates whose c/o verdict float64
did not decide (decided again in extended precision) and their time, and
the epsilon window, the interval of epsilon with the same ranks.

With ``--against REV``, this benchmark runs in child processes, on this
tree and on the fmu_moda of the git revision REV (a temporary worktree)
in turn, ``--repeat`` times each (A B A B ...), and prints the minimum and
median of each row's total (wall-clock and the process's CPU time, which
other jobs on a shared machine disturb less) and ratios for both, and
new / old.

Run:  python benchmarks/bench_chain.py [--sizes 10 30 100] [--froi 30] [--epsilons 0.01 0.12]
      [--against REV [--repeat 3]]
(1.5-2.5 minutes on two shared cores for the three sizes, N = 100 most of it; ``--sizes 10 30``
takes about fifteen seconds).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from revision import worktree
from solver_clock import SolverClock

from fmu_moda import cache_folder
from fmu_moda.fmu import cache
from fmu_moda.moda.engine import deduce
from fmu_moda.moda.engine_data import Criteria, Options
from fmu_moda.modelica import library
from fmu_moda.pipeline.deduction import candidate_assembler, linearize_components
from fmu_moda.workflow.loader import load_workflow

REPOSITORY = Path(__file__).resolve().parents[1]
OSCILLATOR = [REPOSITORY / "fmus" / "fig1" / f"OscillatorR{rank}.fmu" for rank in (0, 1)]


def chain_workflow(size: int, criteria: Criteria, seed: int = 0) -> dict:
    """The workflow of an N-component chain, as the YAML file would read."""
    rng = np.random.default_rng(seed)
    mass = rng.uniform(1.0, 10.0, size)
    omega = np.exp(rng.uniform(np.log(3.0), np.log(3000.0), size))
    zeta = rng.uniform(0.05, 0.3, size)
    names = [f"C{k:03d}" for k in range(size)]
    components = [
        {
            "name": name,
            "parameters": {"k": float(w**2 * m), "c": float(2 * z * w * m), "m": float(m)},
            "variants": [str(path) for path in OSCILLATOR],
        }
        for name, m, w, z in zip(names, mass, omega, zeta)
    ]
    connections = []
    for below, above in zip(names, names[1:]):
        connections += [
            f"{below}.v -> {above}.v_base",
            f"{below}.a -> {above}.a_base",
            f"{above}.F_base -> {below}.F_top",
        ]
    return {
        "system": f"chain of {size}",
        "criteria": {"froi": criteria.froi, "alpha": criteria.alpha, "epsilon": criteria.epsilon},
        "components": components,
        "connections": connections,
        "inputs": {"base_velocity": f"{names[0]}.v_base"},
        "outputs": {"top_acceleration": f"{names[-1]}.a"},
        "hold": [f"{names[0]}.a_base", f"{names[-1]}.F_top"],
    }


#: The old rule: exactly redundant if sigma_n <= OLD_RULE * sigma_1.
OLD_RULE = 1e-12


def old_rule_counts(result) -> tuple[int, int, int, int]:
    """Distinct checked candidates the old rule flags, and of those the PBH
    test does not find exactly redundant: kept by Eq. 9, eliminated by it;
    and the candidates the PBH test eliminates although Eq. 9 alone would
    keep them (a chain has no exactly redundant mode, so these would be
    the new rule's wrong eliminations)."""
    flagged, kept, near, overruled = 0, 0, 0, 0
    epsilon = result.criteria.epsilon
    seen = set()
    for iteration in result.trace:
        for candidate in iteration.candidates:
            key = tuple(candidate.ranks.values())
            sigma = candidate.sigma
            # Stage 2 may list the last stage-1 candidates again.
            if key in seen or sigma is None or sigma.size < 2:
                continue
            seen.add(key)
            redundant = candidate.reason.startswith("uncontrollable or unobservable")
            if redundant and candidate.ratios.max() <= 1 / epsilon:
                overruled += 1
            if not sigma[-1] <= OLD_RULE * sigma[0]:
                continue
            flagged += 1
            if redundant:
                continue
            if candidate.passed:
                kept += 1
            else:
                near += 1
    return flagged, kept, near, overruled


def bench(size: int, criteria: Criteria, epsilons: list[float], seed: int) -> list[dict]:
    start = time.perf_counter()
    spec = load_workflow(chain_workflow(size, criteria, seed), source=f"chain of {size}")
    validating = time.perf_counter() - start
    start = time.perf_counter()
    models, linearizations = linearize_components(spec, progress=lambda line: None)
    linearizing = time.perf_counter() - start
    rows = []
    for epsilon in epsilons:
        for order in ("forward", "reverse"):
            assemble = candidate_assembler(spec, models)
            with SolverClock() as clock:
                start, cpu = time.perf_counter(), time.process_time()
                result = deduce(
                    spec.component_variants(), assemble, replace(spec.criteria, epsilon=epsilon), Options(order=order)
                )
                total, cpu = time.perf_counter() - start, time.process_time() - cpu
            c = result.counters
            engine = total - c.seconds_assembling
            flagged, kept, near, overruled = old_rule_counts(result)
            # getattr: an older revision (--against) may not have the windows.
            epsilon_window = getattr(result, "epsilon_window", None)
            window = epsilon_window.describe() if epsilon_window is not None else "-"
            rows.append(
                dict(
                    size=size,
                    epsilon=epsilon,
                    order=order,
                    rank=result.system_rank,
                    validate=validating,
                    linearize=linearizing,
                    linearizations=len(linearizations),
                    stage1=c.seconds_stage1,
                    stage2=c.seconds_stage2,
                    candidates=c.candidates_assembled,
                    checks=c.co_checks,
                    balanced=c.balanced_realizations,
                    eigen=c.eigendecompositions,
                    assembly=c.seconds_assembling,
                    lyapunov=clock.seconds["lyapunov"],
                    eigenvalues=clock.seconds["eigenvalues"],
                    arb=clock.seconds["extended"],
                    lapack=clock.lapack,
                    solver=clock.total,
                    total=total,
                    cpu=cpu,
                    engine=engine,
                    ranks=result.ranks,
                    flagged=flagged,
                    kept=kept,
                    near=near,
                    overruled=overruled,
                    window_runs=getattr(c, "window_runs", 0),
                    window=window,
                    extended=getattr(c, "extended_precision", 0),
                    extended_seconds=getattr(c, "seconds_extended", 0.0),
                )
            )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100])
    # The random chains spread their sigma widely; epsilon = 0.01 lets stage 1
    # run for a dozen iterations or so before no candidate passes.
    parser.add_argument("--froi", type=float, default=30.0, help="rad/s")
    parser.add_argument("--alpha", type=float, default=0.1)
    parser.add_argument("--epsilons", type=float, nargs="+", default=[0.01, 0.12])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--against",
        metavar="REV",
        help="run this benchmark on this tree and on the fmu_moda of a git revision in turn; print both and new / old",
    )
    parser.add_argument("--repeat", type=int, default=3, help="with --against: runs of each tree, interleaved")
    parser.add_argument("--json", metavar="FILE", help=argparse.SUPPRESS)  # the rows, for --against
    arguments = parser.parse_args(argv)
    if arguments.against:
        interleaved(arguments.against, arguments.repeat, argv if argv is not None else sys.argv[1:])
        return
    criteria = Criteria(arguments.froi, arguments.alpha, arguments.epsilons[0])
    for fmu in OSCILLATOR:
        library.ensure_fmu(fmu)
    # A cache of its own, so that every linearisation is measured, not recalled.
    os.environ[cache_folder.ENVIRONMENT_VARIABLE] = tempfile.mkdtemp(prefix="fmu-moda-bench-")
    cache.clear_memory()

    epsilons = ", ".join(f"{epsilon:g}" for epsilon in arguments.epsilons)
    print(
        f"FROI {criteria.froi:g} rad/s, alpha {criteria.alpha:g}, epsilon {epsilons}; times in seconds.\n"
        "solver = LAPACK and SLICOT (Schur, SB03OD, SVD; balancing and eigenvalues) + Arb in the referee (arb);\n"
        "engine = total - assembly; tot/sol = total / solver; w/o ref. = (total - ext. s) / LAPACK and SLICOT\n"
        f"old = checked candidates with sigma_n <= {OLD_RULE:g} sigma_1, the old rule's exact redundancy; "
        "of those not exactly redundant by the PBH test,\nwrong = kept by Eq. 9, near = eliminated by Eq. 9 "
        "anyway; pbh = eliminated by the PBH test where Eq. 9 alone keeps them; w.runs = window runs;\n"
        "ext. = checked candidates whose verdict float64 did not decide, decided in extended precision, "
        "and their seconds"
    )
    header = (
        "N",
        "epsilon",
        "order",
        "rank",
        "valid.",
        "linear.",
        "stage1",
        "stage2",
        "cand.",
        "c/o",
        "balanced",
        "eig",
        "assembly",
        "lyapunov",
        "eigvals",
        "arb",
        "engine",
        "total",
        "tot/sol",
        "w/o ref.",
        "old",
        "wrong",
        "near",
        "pbh",
        "w.runs",
        "ext.",
        "ext. s",
        "epsilon window",
    )
    line = (
        "{:>4} {:>7} {:>8} {:>4} {:>6} {:>7} {:>7} {:>7} {:>6} {:>5} {:>8} {:>5} {:>8} {:>8} {:>7} {:>7} "
        "{:>7} {:>7} {:>7} {:>8} {:>5} {:>5} {:>5} {:>5} {:>6} {:>4} {:>6}  {}"
    )
    print(line.format(*header))
    every = []
    for size in arguments.sizes:
        rows = bench(size, criteria, arguments.epsilons, arguments.seed)
        every += rows
        for row in rows:
            ratio, without = ratios(row)
            print(
                line.format(
                    size,
                    f"{row['epsilon']:g}",
                    row["order"],
                    row["rank"],
                    f"{row['validate']:.2f}",
                    f"{row['linearize']:.2f}",
                    f"{row['stage1']:.3f}",
                    f"{row['stage2']:.3f}",
                    row["candidates"],
                    row["checks"],
                    row["balanced"],
                    row["eigen"],
                    f"{row['assembly']:.3f}",
                    f"{row['lyapunov']:.3f}",
                    f"{row['eigenvalues']:.3f}",
                    f"{row['arb']:.3f}",
                    f"{row['engine']:.3f}",
                    f"{row['total']:.3f}",
                    f"{ratio:.2f}",
                    f"{without:.2f}",
                    row["flagged"],
                    row["kept"],
                    row["near"],
                    row["overruled"],
                    row["window_runs"],
                    row["extended"],
                    f"{row['extended_seconds']:.3f}",
                    row["window"],
                )
            )
        print(
            f"{size:>4} {2 * size} variants linearised as {rows[0]['linearizations']} distinct FMU "
            f"linearisations in {rows[0]['linearize']:.2f} s"
        )
        for forward, reverse in zip(rows[::2], rows[1::2]):
            if forward["ranks"] != reverse["ranks"]:
                print(
                    f"{size:>4} epsilon {forward['epsilon']:g}: forward and reverse orders disagree: "
                    f"{forward['ranks']} vs {reverse['ranks']}"
                )
    if arguments.json:
        Path(arguments.json).write_text(json.dumps(every, default=str))


def ratios(row: dict) -> tuple[float, float]:
    """total / solver, and (total - the referee's seconds) / the LAPACK and
    SLICOT solvers' alone."""
    total = row["total"]
    return (
        total / row["solver"] if row["solver"] else float("nan"),
        (total - row["extended_seconds"]) / row["lapack"] if row["lapack"] else float("nan"),
    )


def interleaved(revision: str, repeat: int, argv: list[str]) -> None:
    """This benchmark on this tree and on the fmu_moda of ``revision`` (a
    temporary git worktree, the same Python and FMUs), in child processes
    taking turns, ``repeat`` times each; the minimum and median of each
    row's total and ratios."""
    import statistics
    import subprocess

    options, skip = [], 0
    for option in argv:  # the options without --against and --repeat
        if skip:
            skip -= 1
        elif option in ("--against", "--repeat"):
            skip = 1
        elif not option.startswith(("--against=", "--repeat=")):
            options.append(option)
    runs: dict[str, list[list[dict]]] = {"new": [], "old": []}
    with tempfile.TemporaryDirectory() as scratch, worktree(revision, Path(scratch)) as tree:
        for k in range(repeat):
            for label, path in (("new", REPOSITORY), ("old", tree)):
                output = Path(scratch) / f"{label}{k}.json"
                print(f"run {k + 1} of {repeat}, {label} ({'this tree' if label == 'new' else revision})", flush=True)
                subprocess.run(
                    [sys.executable, __file__, *options, "--json", str(output)],
                    check=True,
                    env=dict(os.environ, PYTHONPATH=str(path)),
                    stdout=subprocess.DEVNULL,
                )
                runs[label].append(json.loads(output.read_text()))

    def figures(rows: list[dict]) -> dict:
        totals, cpus = [row["total"] for row in rows], [row["cpu"] for row in rows]
        with_ref, without = zip(*(ratios(row) for row in rows))
        return {
            "total": (min(totals), statistics.median(totals)),
            "cpu": (min(cpus), statistics.median(cpus)),
            "tot/sol": (min(with_ref), statistics.median(with_ref)),
            "w/o ref.": (min(without), statistics.median(without)),
        }

    print(
        f"\n{repeat} interleaved runs each; min / median; new = this tree, old = {revision} (a revision without "
        "extended_precision.arb_eig counts no Arb time as solver time: compare its w/o ref.)"
    )
    columns = ("total s", "CPU s", "tot/sol", "w/o ref.")
    print(f"{'N':>4} {'epsilon':>7} {'order':>8}  {'':4} " + " ".join(f"{column:>13}" for column in columns))
    for position, row in enumerate(runs["new"][0]):
        both = {label: figures([run[position] for run in runs[label]]) for label in runs}
        for label in ("new", "old"):
            cells = [f"{a:.3g} / {b:.3g}" for a, b in both[label].values()]
            where = f"{row['size']:>4} {row['epsilon']:>7g} {row['order']:>8}  {label:4} "
            print(where + " ".join(f"{cell:>13}" for cell in cells))
        speed = [both["new"][key][1] / both["old"][key][1] for key in ("total", "cpu")]
        print(f"{'':>4} {'':>7} {'':>8}  new / old median total {speed[0]:.2f}, CPU {speed[1]:.2f}")


if __name__ == "__main__":
    main()
