"""Benchmark of the bundle's figures: their CPU, and their pixels against a git revision's.

For the paper's four workflows (``workflows/quarter_car_*.yaml`` but the
studies), each tree (this one, and with ``--against REV`` a git revision in
a temporary worktree, run in the same Python environment):

1. deduces the workflow and records the figure requests its bundle makes
   (the jobs :func:`fmu_moda.bundle.drawing.start` is given);
2. draws them as the drawers do: one process imports matplotlib and
   prepares, then forks a child per figure, which draws it once (a drawer's
   first figure: the CPU of the main job's figures) and a second time (a
   figure drawn later by the same drawer); the child's CPU seconds are
   printed, per figure and in all, min and median over ``--repeat``
   rounds, the trees interleaved (A B A B ...).

Then the pictures of both trees are compared pixel by pixel at the same
size: per figure, the share of pixels that differ at all, the share that
differ by more than :data:`VISIBLE` (of 255) in a channel, and the largest
difference. A figure passes when the visible share is at most
:data:`MAX_VISIBLE_SHARE`. ``--keep DIR`` writes both pictures side by side
(``DIR/<figure>.png``, this tree's on the right) to look at.

No figure is taken from the figure cache here (each is drawn), and nothing
is timed in the main process.

Run:  python benchmarks/bench_figures.py [--repeat 3] [--against REV] [--keep DIR]
(about a minute per tree and round; a revision's first run builds its FMUs).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path

import numpy as np
from bench_main_job import environment
from PIL import Image
from revision import worktree

REPOSITORY = Path(__file__).resolve().parents[1]
PAPER = [
    "workflows/quarter_car_tire_deflection.yaml",
    "workflows/quarter_car_head_acceleration.yaml",
    "workflows/quarter_car_both_outputs.yaml",
    "workflows/quarter_car_extended_moda.yaml",
]
#: A pixel differs visibly when a channel differs by more than this (of 255) ...
VISIBLE = 32
#: ... and a figure passes when at most this share of its pixels do.
MAX_VISIBLE_SHARE = 1e-3

#: Run in a tree: deduce each workflow, write its bundle, and pickle the
#: figure jobs it asked for ({workflow stem: [job, ...]}) to argv[1].
CAPTURE = """
import pickle, sys, tempfile
from pathlib import Path
import fmu_moda
from fmu_moda.bundle import drawing, writer
try:
    from fmu_moda.bundle import figure_cache
    figure_cache.restore = lambda *arguments: False  # every figure asked of the drawers
except ImportError:
    pass
asked, real_start = [], drawing.start
def start(jobs):
    asked.extend(jobs)
    return real_start(jobs)
drawing.start = start
captured = {}
for workflow in sys.argv[2:]:
    deduction = fmu_moda.deduce_workflow(workflow, progress=lambda line: None)
    with tempfile.TemporaryDirectory() as scratch:
        writer.write_bundle(deduction, Path(scratch) / "out", progress=lambda line: None)
    captured[Path(workflow).stem], asked[:] = list(asked), []
with open(sys.argv[1], "wb") as stream:
    pickle.dump(captured, stream)
"""

#: Run in a tree: prepare as the drawers do, then fork a child per job of
#: the pickle argv[1]; each draws its figure twice to argv[2] and sends its
#: CPU seconds. Prints {figure name: [first, second]} as a Python literal.
RENDER = """
import os, pickle, sys, time
from pathlib import Path
from fmu_moda.bundle import drawing
prepare = getattr(drawing, "_prepare_drawers", None)
if prepare is not None:
    prepare()
else:
    from fmu_moda.bundle import figures
captured = pickle.load(open(sys.argv[1], "rb"))
folder = Path(sys.argv[2])
seconds = {}
for stem, jobs in captured.items():
    for number, (function, arguments, keywords) in enumerate(jobs):
        name = f"{stem}__{number}_{function}"
        path = folder / f"{name}.png"
        arguments = tuple(path if isinstance(argument, Path) else argument for argument in arguments)
        reading, writing = os.pipe()
        child = os.fork()
        if child == 0:
            times = []
            for _ in range(2):
                start = time.process_time()
                drawing._call((function, arguments, keywords))
                times.append(time.process_time() - start)
                if hasattr(drawing, "_collect_between_figures"):
                    drawing._collect_between_figures()
            os.write(writing, repr(times).encode())
            os._exit(0)
        os.close(writing)
        with os.fdopen(reading) as answer:
            seconds[name] = eval(answer.read())
        os.waitpid(child, 0)
print(repr(seconds))
"""


def capture(tree: Path, into: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", CAPTURE, str(into), *PAPER],
        cwd=tree,
        env=environment(tree),
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"{tree}: recording the figure jobs failed: {done.stderr.strip()}")


def render(tree: Path, jobs: Path, folder: Path) -> dict[str, list[float]]:
    folder.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        [sys.executable, "-c", RENDER, str(jobs), str(folder)],
        cwd=tree,
        env=environment(tree),
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"{tree}: drawing the figures failed: {done.stderr.strip()}")
    return eval(done.stdout.strip().splitlines()[-1])


def difference(old: Path, new: Path) -> tuple[float, float, int] | None:
    """Shares of pixels that differ at all and visibly, and the largest
    difference in a channel; None if the pictures differ in size."""
    a = np.asarray(Image.open(old).convert("RGBA"), dtype=np.int16)
    b = np.asarray(Image.open(new).convert("RGBA"), dtype=np.int16)
    if a.shape != b.shape:
        return None
    largest = np.abs(a - b).max(axis=-1)
    return float((largest > 0).mean()), float((largest > VISIBLE).mean()), int(largest.max())


def side_by_side(old: Path, new: Path, path: Path) -> None:
    a, b = Image.open(old).convert("RGB"), Image.open(new).convert("RGB")
    both = Image.new("RGB", (a.width + b.width + 10, max(a.height, b.height)), "red")
    both.paste(a, (0, 0))
    both.paste(b, (a.width + 10, 0))
    both.save(path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", metavar="REV", help="a git revision to compare with, e.g. HEAD~1")
    parser.add_argument("--keep", metavar="DIR", type=Path, help="write both pictures of each figure side by side here")
    arguments = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch, ExitStack() as stack:
        scratch = Path(scratch)
        trees = {"this tree": REPOSITORY}
        if arguments.against:
            trees[arguments.against] = stack.enter_context(worktree(arguments.against, scratch))
        jobs = {}
        for number, (name, tree) in enumerate(trees.items()):
            jobs[name] = scratch / f"jobs{number}.pickle"
            capture(tree, jobs[name])
        seconds: dict[str, dict[str, list[list[float]]]] = {name: {} for name in trees}
        for _ in range(arguments.repeat):  # A B A B ...
            for number, (name, tree) in enumerate(trees.items()):
                drawn = render(tree, jobs[name], scratch / f"figures{number}")
                for figure, times in drawn.items():
                    seconds[name].setdefault(figure, []).append(times)
        report(seconds, arguments.repeat)
        if arguments.against:
            compare(scratch / "figures1", scratch / "figures0", arguments.keep)


def report(seconds: dict, repeat: int) -> None:
    names = list(seconds)
    print(f"CPU seconds per figure in a drawer, first / second drawing (min and median of {repeat})")
    print(f"{'figure':<58}" + "".join(f"{name:>24}" for name in names))
    figures = list(seconds[names[0]])
    totals = {name: [[0.0, 0.0] for _ in range(repeat)] for name in names}
    for figure in figures:
        cells = []
        for name in names:
            runs = seconds[name].get(figure)
            if runs is None:
                cells.append(f"{'-':>24}")
                continue
            for k, (first, second) in enumerate(runs):
                totals[name][k][0] += first
                totals[name][k][1] += second
            firsts = [run[0] for run in runs]
            cells.append(f"{min(firsts):>9.3f} {statistics.median(firsts):.3f} / {min(run[1] for run in runs):.3f}")
        print(f"{figure:<58}" + "".join(cells))
    print(f"{'all figures: min, median of the first; min of the second':<58}", end="")
    for name in names:
        firsts = [total[0] for total in totals[name]]
        print(f"{min(firsts):>9.3f} {statistics.median(firsts):.3f} / {min(t[1] for t in totals[name]):.3f}", end="")
    print()
    if len(names) == 2:
        new, old = (statistics.median(total[0] for total in totals[name]) for name in names)
        print(f"this tree / {names[1]}, all figures' first drawing (medians): {new / old:.2f}")


def compare(old_folder: Path, new_folder: Path, keep: Path | None) -> None:
    print(
        f"\npixels against the revision: share differing at all, share differing by more than {VISIBLE}/255 "
        f"(a figure passes at most {MAX_VISIBLE_SHARE:.1%}), largest difference"
    )
    if keep:
        keep.mkdir(parents=True, exist_ok=True)
    passed = True
    for old in sorted(old_folder.glob("*.png")):
        new = new_folder / old.name
        found = difference(old, new) if new.is_file() else None
        if found is None:
            print(f"  {old.stem:<58} not comparable (missing, or another size)")
            passed = False
            continue
        differing, visible, largest = found
        passed &= visible <= MAX_VISIBLE_SHARE
        print(f"  {old.stem:<58} {differing:>8.3%} {visible:>8.3%} {largest:>4}")
        if keep:
            side_by_side(old, new, keep / old.name)
    print("every figure passes" if passed else "some figure does NOT pass")


if __name__ == "__main__":
    main()
