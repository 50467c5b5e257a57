"""Time and FMU call counts of one linearisation, for each example FMU.

Exports every quarter-car component variant in fmus/quarter_car (FMI 2.0 and
3.0) with the project's exporter, then linearises each one with directional
derivatives and with central finite differences, the cache off, and prints
per linearisation: the sizes, the directional-derivative sweeps, the model
evaluations, all FMI calls, the first (cold: unpacking and loading) and the
median (warm) wall time, and the time of a cache hit.

Run:  python benchmarks/bench_linearize.py [--repeat N] [--fmi-version 2.0|3.0]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import tempfile
import time
from pathlib import Path

from fmu_moda.fmu import cache, linearize
from fmu_moda.modelica import export_fmu

EXAMPLES = Path(__file__).resolve().parents[1] / "fmus" / "quarter_car"


def example_models() -> list[tuple[Path, str]]:
    """(Modelica file, model name) of every variant in the examples folder."""
    found = []
    for source in sorted(EXAMPLES.glob("*.mo")):
        for model in re.findall(r"^model\s+(\w+)", source.read_text(), flags=re.MULTILINE):
            found.append((source, model))
    return found


def measure(path: Path, method: str, repeat: int) -> dict:
    times, stats = [], None
    for _ in range(repeat):
        started = time.perf_counter()
        model, stats = linearize(path, method=method, use_cache=False)
        times.append(time.perf_counter() - started)
    linearize(path, method=method)  # fill the cache ...
    started = time.perf_counter()
    linearize(path, method=method)  # ... and time a hit
    hit = time.perf_counter() - started
    n, m, p = model.shape
    return {"n": n, "m": m, "p": p, "stats": stats, "cold": times[0],
            "warm": statistics.median(times[1:] or times), "hit": hit}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="linearisations per FMU and method")
    parser.add_argument("--fmi-version", choices=["2.0", "3.0"], action="append",
                        help="FMI version(s) to export (default both)")
    arguments = parser.parse_args()
    versions = arguments.fmi_version or ["2.0", "3.0"]
    with tempfile.TemporaryDirectory(prefix="bench-linearize-") as folder:
        os.environ[cache.ENVIRONMENT_VARIABLE] = str(Path(folder) / "cache")
        header = (f"{'model':<14} {'FMI':<4} {'method':<24} {'nx':>2} {'nu':>2} {'ny':>2} {'sweeps':>6} "
                  f"{'evals':>5} {'FMI calls':>9} {'cold ms':>8} {'warm ms':>8} {'hit ms':>7}")
        print(header)
        print("-" * len(header))
        for version in versions:
            for source, name in example_models():
                path = export_fmu(source, name, Path(folder) / f"{name}-{version}.fmu", fmi_version=version).path
                for method in ("directional_derivatives", "finite_differences"):
                    r = measure(path, method, max(arguments.repeat, 1))
                    s = r["stats"]
                    print(f"{name:<14} {version:<4} {s.method:<24} {r['n']:>2} {r['m']:>2} {r['p']:>2} "
                          f"{s.directional_derivative_sweeps:>6} {s.evaluations:>5} {s.total_fmi_calls:>9} "
                          f"{1e3 * r['cold']:>8.2f} {1e3 * r['warm']:>8.2f} {1e3 * r['hit']:>7.3f}")


if __name__ == "__main__":
    main()
