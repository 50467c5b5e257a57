"""The deduced FMU bundle: what ``fmu-moda deduce`` writes to its folder.

    OUTDIR/<system>.ssp           SSP 1.0: the chosen variants, their parameters and connections
    OUTDIR/<system>.fmu           with ``container=True``: one FMU of the deduced system
    OUTDIR/<system>.linear.fmu    the deduced model as one FMU (:mod:`fmu_moda.bundle.linear_fmu`; not with
                                  ``linear_fmu=False``)
    OUTDIR/model.json, model.mat  the deduced model: A, B, C, D, names, units, operating point
                                  (:mod:`fmu_moda.bundle.model_files`)
    OUTDIR/figures/*.png          stage 1 progression, pole-zero maps, Bode figures (not with --no-figures)
    OUTDIR/deduction.json         the machine-readable result (:mod:`fmu_moda.bundle.report`)
    OUTDIR/report.html            the same for people, one self-contained page (:mod:`fmu_moda.bundle.html_report`)
    OUTDIR/.fmu-moda-bundle.json  the manifest: every file above, with its size and SHA-256

The folder is built beside OUTDIR and put in its place only when everything
is written, the manifest last: a failed run leaves OUTDIR as it was, and
never a half-written bundle that looks like a good one.

fmu-moda replaces a whole OUTDIR, so it only ever replaces one that holds
nothing but what a previous run wrote there, as that run's manifest says
(:func:`fmu_moda.bundle.outdir.check_outdir`). A file a user added, or
changed, keeps the folder from being replaced.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import atomic
from ..blas_threads import one_thread
from ..errors import UserError
from ..moda import frequency_response
from ..moda.frequency_response import METRICS
from ..pipeline.deduction import Deduction
from ..pipeline.verification import verify_gate
from . import drawing, figure_cache
from .html_report import PAGE_FILE, write_page
from .linear_fmu import SUFFIX as LINEAR_FMU_SUFFIX
from .linear_fmu import write_linear_fmu
from .model_files import MODEL_JSON, MODEL_MAT, write_model_files
from .outdir import check_outdir, check_replaced, write_manifest
from .report import Gates, apply_gates, build_report, epsilon_search_gate, summary
from .simulation_check import check_written
from .ssp import write_ssp
from .ssp_master import fmpy_master_support
from .ssp_start import default_experiment, start_values
from .ssp_system import SspComponent, SspSystem

#: Progress lines when the caller gives no ``progress`` callback (:mod:`fmu_moda.logs`).
_log = logging.getLogger(__name__)

REPORT_FILE = "deduction.json"


@dataclass(frozen=True)
class Bundle:
    """What :func:`write_bundle` wrote."""

    folder: Path
    report: dict
    summary: str

    @property
    def passed(self) -> bool:
        """False if a gate failed."""
        return self.report["passed"]


def slug(name: str) -> str:
    """A file name for a system name: ``"quarter car"`` → ``"quarter_car"``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.") or "system"


def ssp_system(deduction: Deduction) -> SspSystem:
    """The deduced system as SSP plain data: one component per chosen
    variant, its parameters and its start values at the operating point,
    and the default experiment (:mod:`fmu_moda.bundle.ssp_start`)."""
    spec, ranks = deduction.spec, deduction.result.ranks
    interconnection = spec.interconnection()
    starts = start_values(
        {name: deduction.variant(name).interface for name in ranks},
        deduction.operating_point.get("components", {}),
        interconnection,
    )
    components = []
    for name in ranks:
        variant = deduction.variant(name)
        bound = starts.bound.get(name, {})  # a state's start given as a parameter: the operating point wins
        parameters = {key: float(value) for key, value in variant.parameters.items() if key not in bound}
        components.append(SspComponent(name, variant.fmu, parameters, bound))
    annotation = {
        "algorithm": spec.algorithm,
        "ranks": dict(ranks),
        "system_rank": deduction.result.system_rank,
        "criteria": {
            "froi": spec.criteria.froi,
            "froi_unit": "rad/s",
            "alpha": spec.criteria.alpha,
            "epsilon": deduction.result.criteria.epsilon,
        },
        "start_values": starts.to_dict(),
    }
    experiment = default_experiment(deduction.model.A)
    return SspSystem.from_interconnection(
        spec.system,
        components,
        interconnection,
        annotation,
        start_time=experiment.start_time,
        stop_time=experiment.stop_time,
        step_size=experiment.step_size,
    )


def array_variables(deduction: Deduction) -> str:
    """Which chosen variants have FMI 3.0 array variables, said in a few
    words ("" for none)."""
    found = []
    for component, rank in deduction.result.ranks.items():
        interface = deduction.spec.component(component).variants[rank].interface
        names = [v.name for v in interface.variables if v.dimensions]
        if names:
            found.append(f"{component} has the array variables {', '.join(names[:6])}")
    return "; ".join(found)


def _pairs(model) -> list[tuple[str, str]]:
    return [(u, y) for y in model.outputs for u in model.inputs]


def _container_step(deduction: Deduction) -> float:
    """A fixed step that resolves the deduced model's fastest mode (1/20 of
    its time constant), at most 1 ms."""
    eigenvalues = np.linalg.eigvals(deduction.model.A) if deduction.model.A.size else np.zeros(0)
    fastest = float(np.abs(eigenvalues).max()) if eigenvalues.size else 0.0
    return min(1e-3, 0.05 / fastest) if fastest > 0 else 1e-3


#: What the progression figure reads of a deduction's result: not its timings,
#: which differ from run to run and would keep it from being drawn once (figure_cache).
PROGRESSION_KEYS = ("criteria", "options", "epsilon_window", "alpha_window", "trace")


def _figure_jobs(deduction: Deduction, folder: Path, pairs: dict) -> tuple[list[tuple[str, tuple, dict]], dict]:
    """The figures of a bundle as :mod:`fmu_moda.bundle.drawing` jobs, and the
    report's ``figures`` entry (paths relative to ``folder``); ``pairs``
    are :func:`fmu_moda.moda.frequency_response.pairs` of its models."""
    (folder / "figures").mkdir()
    system, froi = deduction.spec.system, deduction.spec.criteria.froi
    full, deduced = deduction.full_model, deduction.model
    files: dict = {"progression": "figures/progression.png"}
    result = deduction.result.to_dict()
    jobs = [
        (
            "progression_figure",
            (
                {key: result[key] for key in PROGRESSION_KEYS},
                list(deduction.result.ranks),
                folder / files["progression"],
            ),
            {"title": f"{system}: progression of stage 1", "froi": froi},
        )
    ]
    search = deduction.result.epsilon_search
    if search is not None:
        files["epsilon"] = "figures/epsilon.png"
        jobs.append(
            (
                "epsilon_figure",
                (
                    {"metric": deduction.spec.frf_metric, **search.to_dict()},
                    deduction.result.criteria.epsilon,
                    folder / files["epsilon"],
                ),
                {"title": f"{system}: the epsilon search"},
            )
        )
    files["pole_zero"], files["bode"] = [], []
    for input, output in _pairs(full):
        stem = f"{slug(input)}__{slug(output)}"
        pole_zero, bode = f"figures/pole_zero_{stem}.png", f"figures/bode_{stem}.png"
        pair = pairs[input, output]
        jobs.append(
            ("pole_zero_figure", (full, deduced, input, output, folder / pole_zero), {"froi": froi, "pair": pair})
        )
        jobs.append(("bode_figure", (full, deduced, input, output, froi, folder / bode), {"pair": pair}))
        files["pole_zero"].append({"input": input, "output": output, "file": pole_zero})
        files["bode"].append({"input": input, "output": output, "file": bode})
    return jobs, files


def _bode_jobs(jobs: list[tuple[str, tuple, dict]], errors: list[dict]) -> list[tuple[str, tuple, dict]]:
    """The Bode figures among ``jobs``, each given its pair's largest
    errors (which it would otherwise compute again) and the metric of the gates."""
    largest = {(e["input"], e["output"]): {name: e[name]["max_relative_error"] for name in METRICS} for e in errors}
    metric = next((e["metric"] for e in errors), METRICS[0])
    return [
        (name, arguments, {**keywords, "largest": largest[arguments[2], arguments[3]], "metric": metric})
        for name, arguments, keywords in jobs
        if name == "bode_figure"
    ]


@one_thread
def write_bundle(
    deduction: Deduction,
    outdir: str | Path,
    gates: Gates = Gates(),
    container: bool = False,
    progress: Callable[[str], None] | None = None,
    draw_figures: bool = True,
    verification: dict | None = None,
    linear_fmu: bool = True,
    simulation_check: bool = True,
) -> Bundle:
    """Write the bundle of ``deduction`` to ``outdir``, replacing it whole.

    Parameters
    ----------
    deduction : Deduction
        From :func:`fmu_moda.pipeline.deduction.deduce_workflow`.
    outdir : str or path-like
        The bundle folder. An existing folder is replaced only if it is
        empty or holds a previous bundle's files and nothing else
        (:func:`~fmu_moda.bundle.outdir.check_outdir`).
    gates : Gates, optional
        Limits to check; their outcome is in the report (``passed``).
    container : bool, optional
        Also write one FMU of the deduced system (see :mod:`fmu_moda.bundle.container`).
    progress : callable, optional
        Receives one line per file written (default: this module's logger, at
        INFO; :mod:`fmu_moda.logs`).
    draw_figures : bool, optional
        Draw the PNG figures (default); without them the bundle has no
        ``figures/`` folder and the report's ``figures`` entry is empty.
    verification : dict, optional
        The cross-check of :func:`fmu_moda.pipeline.verification.verify`; in the
        report, and a gate.
    linear_fmu : bool, optional
        Write ``<system>.linear.fmu``, the deduced model as one FMU
        (default; :mod:`fmu_moda.bundle.linear_fmu`).
    simulation_check : bool, optional
        Measure how the SSP and the container simulate against the deduced
        model (default; :mod:`fmu_moda.bundle.simulation_check`), while the
        figures are drawn.

    Returns
    -------
    Bundle

    Notes
    -----
    It computes with one BLAS thread, as the command does, and gives the
    caller's setting back when it returns (:mod:`fmu_moda.blas_threads`).

    Examples
    --------
    >>> import fmu_moda
    >>> deduction = fmu_moda.deduce_workflow("workflows/quarter_car_tire_deflection.yaml")  # doctest: +SKIP
    >>> bundle = fmu_moda.write_bundle(deduction, "out/tire_deflection", draw_figures=False)  # doctest: +SKIP
    >>> bundle.passed  # doctest: +SKIP
    True
    """
    report_line = progress or _log.info
    outdir = Path(outdir)
    workflow = Path(deduction.spec.source)
    check_outdir(outdir, workflow if workflow.is_file() else None)
    name = slug(deduction.spec.system)
    froi = deduction.spec.criteria.froi
    full, deduced = deduction.full_model, deduction.model
    chosen = {c: deduction.component_models[c][r] for c, r in deduction.result.ranks.items()}

    arrays = array_variables(deduction)
    if arrays and container:
        raise UserError(
            f"--container: {arrays}; fmu-moda builds container FMUs of scalar signals only: leave out --container"
        )

    pairs = frequency_response.pairs(full, deduced)
    if draw_figures:  # each pair's poles and zeros once, for its errors and both figures: the drawers need no scipy
        for pair in pairs.values():
            for system in pair:
                system.with_roots()

    with (
        atomic.staged_directory(outdir, check_previous=check_replaced(outdir)) as folder,
        contextlib.ExitStack() as sharing,
    ):
        figure_jobs, figure_files = _figure_jobs(deduction, folder, pairs) if draw_figures else ([], {})
        # In child processes, while the rest is written: the Bode figures as
        # soon as the errors they show are known, the others at once; those
        # drawn before for the same content copied from the cache folder.
        cached = figure_cache.Figures()
        drawn = [cached.start([job for job in figure_jobs if job[0] != "bode_figure"])]
        shared = cached.drawing  # while figures are drawn, this process shares the cores (_sharing_cores)
        if shared:
            sharing.enter_context(_sharing_cores(draw_figures))
        try:
            errors = frequency_response.frf_errors(full, deduced, froi, pairs, deduction.spec.frf_metric)
            drawn.append(cached.start(_bode_jobs(figure_jobs, errors)))
            if cached.drawing and not shared:
                sharing.enter_context(_sharing_cores(draw_figures))
            if arrays:
                # SSP 1.0 has no arrays: the deduction is written, its SSP is not.
                reason = f"{arrays}, which SSP 1.0 cannot describe; no SSP was written"
                files = {
                    "ssp": None,
                    "container": None,
                    "figures": figure_files,
                    "ssp_simulation": {
                        "fmpy_master": False,
                        "reason": reason,
                        "algebraic_loops": [],
                        "delayed_loop_gain": None,
                    },
                    "ssp_start_values": None,
                    "ssp_default_experiment": None,
                }
                report_line(f"no SSP: {reason}")
            else:
                system = ssp_system(deduction)
                write_ssp(system, folder / f"{name}.ssp")
                support = fmpy_master_support(system, chosen)
                report_line(f"wrote {outdir / (name + '.ssp')}")
                files = {
                    "ssp": f"{name}.ssp",
                    "container": None,
                    "figures": figure_files,
                    "ssp_simulation": {
                        "fmpy_master": support.simulates,
                        "reason": support.reason,
                        "algebraic_loops": [list(loop) for loop in support.loops],
                        "delayed_loop_gain": support.loop_gain,
                    },
                    "ssp_start_values": system.annotation["start_values"],
                    "ssp_default_experiment": {
                        "start_time": system.start_time,
                        "stop_time": system.stop_time,
                        "step_size": system.step_size,
                    },
                }
            if container:
                from .container import build_container

                built = build_container(system, folder / f"{name}.fmu", _container_step(deduction), chosen)
                files["container"] = {
                    "file": f"{name}.fmu",
                    "step_size": built.step_size,
                    "delayed_loop_gain": built.loop_gain,
                    "log": list(built.log),
                }
                report_line(f"wrote {outdir / (name + '.fmu')}")
            files.update(write_model_files(deduction, folder))
            report_line(f"wrote {outdir / MODEL_JSON} and {outdir / MODEL_MAT}")
            files["linear_fmu"] = None
            if linear_fmu:
                linear = folder / f"{name}{LINEAR_FMU_SUFFIX}"
                files["linear_fmu"] = write_linear_fmu(deduction, linear, report_line)
                report_line(f"wrote {outdir / linear.name}")
            simulation = None
            if simulation_check:  # support exists wherever an SSP was written
                simulation = check_written(deduction, folder, files, files["ssp"] and support).to_dict()
                report_line(f"simulated the bundle against the deduced model in {simulation['seconds']:.2f} s")
        except BaseException:
            for started in drawn:
                started.settle()  # before the staged folder goes
            raise
        for started in drawn:
            started.wait()
        cached.keep_drawn()
        if draw_figures and workflow.is_file():
            figure_cache.remember(workflow, cached.keys)
        if figure_jobs:
            report_line(f"wrote {len(figure_jobs)} figures to {outdir / 'figures'}")
        # The deduction's own gates; those of the command are applied to the
        # report's values as a study applies them to a case read back (apply_gates).
        own = epsilon_search_gate(deduction.result.epsilon_search, deduction.spec.frf_metric) + verify_gate(
            verification
        )
        # The errors computed each model's eigenvalues (the poles of its pairs).
        first = next(iter(pairs.values()), None)
        eigenvalues = {"full": first[0].poles(), "deduced": first[1].poles()} if first else None
        report = apply_gates(build_report(deduction, errors, files, own, verification, eigenvalues, simulation), gates)
        text = report_text(report)
        atomic.write_text(folder / REPORT_FILE, text)
        write_page(json.loads(text), folder)  # the page shows deduction.json as written
        report_line(f"wrote {outdir / REPORT_FILE} and {outdir / PAGE_FILE}")
        # Last: it marks the bundle as complete, and as fmu-moda's to replace.
        write_manifest(folder)
    return Bundle(outdir, report, summary(report, outdir))


def _sharing_cores(draw_figures: bool):
    """While the drawers draw, this process's own numerics (the FRF errors,
    the SSP master's loop gain) use one BLAS thread, as each drawer does:
    OpenBLAS's default of a thread per core in every process
    oversubscribes the cores (see :mod:`fmu_moda.bundle.drawing`)."""
    if not (draw_figures and drawing.drawers_wanted()):
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


#: deduction.json lays out its objects and lists one item per line down to
#: this depth: a trace's candidates are one line each.
REPORT_DEPTH = 4


def report_text(report: dict, depth: int = REPORT_DEPTH) -> str:
    """``report`` as the text of deduction.json: strict JSON, objects and
    lists nested less than ``depth`` deep one item per line (indented by two
    spaces, as ``json.dumps(indent=2)`` writes them), deeper ones on one
    line each.

    Written here because json.dumps indents all or nothing, and its
    indenting encoder is pure Python: on a chain of 100 components it took
    0.10 s against 0.025 s without indenting, and the text was 1.8 × longer.
    """
    return _layout(_strict(report), 0, depth)


def _layout(value, level: int, depth: int) -> str:
    if level >= depth or not isinstance(value, (dict, list, tuple)) or not value:
        return json.dumps(value, allow_nan=False, default=_json)
    inner, outer = "  " * (level + 1), "  " * level
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(key)}: {_layout(item, level + 1, depth)}" for key, item in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + outer + "}"
    items = [inner + _layout(item, level + 1, depth) for item in value]
    return "[\n" + ",\n".join(items) + "\n" + outer + "]"


def _strict(value):
    """Strict JSON: non-finite numbers become the strings "inf", "-inf", "nan"."""
    if isinstance(value, dict):
        if _EXACT.issuperset(map(type, value.values())):
            return dict(value)  # the common leaf, a candidate's ranks: nothing to change
        return {key: _strict(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        kinds = set(map(type, value))
        if kinds == {float} and all(map(math.isfinite, value)):
            return list(value)  # the common leaf, σ or an eigenvalue: finite numbers only
        if _EXACT.issuperset(kinds):
            return list(value)
        return [_strict(item) for item in value]
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


#: Types whose values JSON writes as they are (not float: it may be infinite).
_EXACT = frozenset({int, str, bool, type(None)})


def _json(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
