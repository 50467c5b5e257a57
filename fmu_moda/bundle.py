"""The deduced FMU bundle: what ``fmu-moda deduce`` writes to its folder.

    OUTDIR/<system>.ssp           SSP 1.0: the chosen variants, their parameters and connections
    OUTDIR/<system>.fmu           with ``container=True``: one FMU of the deduced system
    OUTDIR/figures/*.png          stage 1 progression, pole-zero maps, Bode magnitudes
    OUTDIR/deduction.json         the machine-readable result (:mod:`fmu_moda.report`)

The folder is built beside OUTDIR and renamed onto it only when everything
is written, ``deduction.json`` last: a failed run leaves OUTDIR as it was,
and never a half-written bundle that looks like a good one.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import atomic, figures
from .deduction import Deduction
from .errors import UserError
from .report import Gates, build_report, evaluate_gates, summary
from .ssp import SspComponent, SspSystem, fmpy_master_support, write_ssp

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
    """The deduced system as SSP plain data: one component per chosen variant."""
    spec, ranks = deduction.spec, deduction.result.ranks
    components = []
    for name in ranks:
        variant = deduction.variant(name)
        parameters = {key: float(value) for key, value in variant.parameters.items()}
        components.append(SspComponent(name, variant.fmu, parameters))
    annotation = {"algorithm": spec.algorithm, "ranks": dict(ranks),
                  "system_rank": deduction.result.system_rank,
                  "criteria": {"froi": spec.criteria.froi, "froi_unit": "rad/s",
                               "alpha": spec.criteria.alpha, "epsilon": spec.criteria.epsilon}}
    return SspSystem.from_interconnection(spec.system, components, spec.interconnection(), annotation)


def _check_outdir(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: exists and is not a folder; choose another output folder with -o")
    if folder.is_dir() and any(folder.iterdir()) and not (folder / REPORT_FILE).is_file():
        raise UserError(f"{folder}: exists and is not an fmu-moda bundle (no {REPORT_FILE}); it would be "
                        "replaced whole: choose another output folder with -o")


def _pairs(model) -> list[tuple[str, str]]:
    return [(u, y) for y in model.outputs for u in model.inputs]


def _container_step(deduction: Deduction) -> float:
    """A fixed step that resolves the deduced model's fastest mode (1/20 of
    its time constant), at most 1 ms."""
    eigenvalues = np.linalg.eigvals(deduction.model.A) if deduction.model.A.size else np.zeros(0)
    fastest = float(np.abs(eigenvalues).max()) if eigenvalues.size else 0.0
    return min(1e-3, 0.05 / fastest) if fastest > 0 else 1e-3


def write_bundle(deduction: Deduction, outdir: str | Path, gates: Gates = Gates(), container: bool = False,
                 progress: Callable[[str], None] | None = None) -> Bundle:
    """Write the bundle of ``deduction`` to ``outdir``, replacing it whole.

    Parameters
    ----------
    deduction : Deduction
        From :func:`fmu_moda.deduction.deduce_workflow`.
    outdir : str or path-like
        The bundle folder. An existing folder is replaced only if it is a
        bundle itself (it holds ``deduction.json``) or is empty.
    gates : Gates, optional
        Limits to check; their outcome is in the report (``passed``).
    container : bool, optional
        Also write one FMU of the deduced system (see :mod:`fmu_moda.container`).
    progress : callable, optional
        Receives one line per file written.

    Returns
    -------
    Bundle
    """
    report_line = progress or (lambda line: None)
    outdir = Path(outdir)
    _check_outdir(outdir)
    name = slug(deduction.spec.system)
    froi = deduction.spec.criteria.froi
    full, deduced = deduction.full_model, deduction.model
    chosen = {c: deduction.component_models[c][r] for c, r in deduction.result.ranks.items()}

    with atomic.staged_directory(outdir) as folder:
        system = ssp_system(deduction)
        write_ssp(system, folder / f"{name}.ssp")
        support = fmpy_master_support(system, chosen)
        report_line(f"wrote {outdir / (name + '.ssp')}")
        files = {"ssp": f"{name}.ssp", "container": None, "figures": {},
                 "ssp_simulation": {"fmpy_master": support.simulates, "reason": support.reason,
                                    "algebraic_loops": [list(loop) for loop in support.loops],
                                    "delayed_loop_gain": support.loop_gain}}
        if container:
            from .container import build_container

            built = build_container(system, folder / f"{name}.fmu", _container_step(deduction), chosen)
            files["container"] = {"file": f"{name}.fmu", "step_size": built.step_size,
                                  "delayed_loop_gain": built.loop_gain, "log": list(built.log)}
            report_line(f"wrote {outdir / (name + '.fmu')}")

        (folder / "figures").mkdir()
        figure_files = files["figures"]
        figure_files["progression"] = "figures/progression.png"
        figures.progression_figure(deduction.result.to_dict(), list(deduction.result.ranks),
                                   folder / figure_files["progression"],
                                   title=f"{deduction.spec.system}: progression of stage 1", froi=froi)
        figure_files["pole_zero"], figure_files["bode"] = [], []
        for input, output in _pairs(full):
            stem = f"{slug(input)}__{slug(output)}"
            pole_zero, bode = f"figures/pole_zero_{stem}.png", f"figures/bode_{stem}.png"
            figures.pole_zero_figure(full, deduced, input, output, folder / pole_zero, froi=froi)
            figures.bode_figure(full, deduced, input, output, froi, folder / bode)
            figure_files["pole_zero"].append({"input": input, "output": output, "file": pole_zero})
            figure_files["bode"].append({"input": input, "output": output, "file": bode})
        report_line(f"wrote {1 + 2 * len(_pairs(full))} figures to {outdir / 'figures'}")

        errors = figures.magnitude_errors(full, deduced, froi)
        outcomes = evaluate_gates(gates, deduction.result.system_rank, errors)
        report = build_report(deduction, errors, files, outcomes)
        # Last: its presence marks the bundle as complete.
        atomic.write_text(folder / REPORT_FILE, json.dumps(_strict(report), indent=2, allow_nan=False,
                                                           default=_json))
    return Bundle(outdir, report, summary(report, outdir))


def _strict(value):
    """Strict JSON: non-finite numbers become the strings "inf", "-inf", "nan"."""
    if isinstance(value, dict):
        return {key: _strict(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(item) for item in value]
    if isinstance(value, (float, np.floating)) and not np.isfinite(value):
        return "nan" if np.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _json(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
