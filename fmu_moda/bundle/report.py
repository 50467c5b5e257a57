"""The report of a deduction: ``deduction.json`` and the human summary.

``deduction.json`` (schema ``fmu-moda.deduction``, version 1) is a JSON
object with these keys; complex numbers are ``[re, im]``, frequencies rad/s,
and a number that is not finite is the string ``"inf"``, ``"-inf"`` or
``"nan"`` (strict JSON has no such numbers):

``schema``, ``schema_version``
    ``"fmu-moda.deduction"`` and ``1``. A change that removes or renames a
    key raises the version.
``status``
    ``"complete"``: a bundle appears in its folder only once every file is
    written (the manifest ``.fmu-moda-bundle.json`` last), so a folder
    without it is not a finished deduction.
``passed``
    True unless a gate the user set failed (``gates``).
``system``, ``workflow``, ``algorithm``, ``tool``
    The system's name, the workflow file as given, ``io-moda`` or
    ``extended-moda``, and the name and version of fmu-moda.
``ranks``, ``system_rank``, ``stage1_ranks``
    The chosen rank of each component (in the workflow's order), their sum,
    and the ranks at the end of stage 1.
``criteria``
    ``froi`` (rad/s), ``froi_as_written`` (value and unit), ``alpha``,
    ``epsilon`` (as run), ``epsilon_as_written`` (a number or ``"auto"``)
    ``max_frf_error`` (the target of ``epsilon: auto``, or null) and
    ``frf_error``: the metric of the frequency-response error that
    ``max_frf_error``, the gates and the search use, ``"complex"`` (the
    default) or ``"magnitude"`` (absent from reports before it existed,
    which used the magnitude).
``epsilon_window``, ``alpha_window``
    The interval (``interval``: [low, high]) of ε, α fixed, and of α, ε
    fixed, over which the same ranks result; each end (``low``, ``high``;
    null where the interval is open) has its breakpoint ``value``, the
    ``candidate`` (and its ``ranks``) whose verdict changes there, what decides it
    (``deciding``: the candidate's largest σ ratio, or its ΔCSE) and, for
    ε, the estimated rounding ``error`` of that ratio; ``warnings`` where
    the result is fragile. ``epsilon_window`` is null for Extended MODA.
``epsilon_search``
    With ``epsilon: auto``: the ``target``, the ``metric`` of its error,
    whether it was ``met``, the ``chosen`` row and every ``rows`` entry
    (``epsilon`` interval, ``ranks``, ``system_rank``, ``frf_error``); else
    null.
``options``
    The readings of the paper and the order used (engine ``Options``).
``critical_eigenvalues``
    The converged critical system eigenvalues.
``chosen_variants``
    Per component: ``rank``, ``fmu`` (as the workflow writes it),
    ``model_name``, ``parameters``, and ``identified`` with ``fit_error``:
    whether its model was identified from co-simulation, and the relative
    error of that model on an excitation the fit did not use (null if not).
``deduced_model``, ``full_model``
    ``states``, ``inputs``, ``outputs`` and ``eigenvalues`` of the deduced
    model and of the full model (every component at its highest rank, whose
    ``ranks`` are given too).
``frequency_response_error``
    Per input-output pair: ``input``, ``output``; ``complex`` and
    ``magnitude``, each with its ``max_relative_error`` (the supremum over
    the FROI of |G_d - G_f| / |G_f|, and of | |G_d| - |G_f| | / |G_f|) and
    its ``frequency`` (where it is attained; null where the error is 0
    everywhere, the models agreeing exactly); and ``metric`` (the
    criteria's ``frf_error``) with its ``max_relative_error`` and
    ``frequency`` again at the top level, as reports before the complex
    error had them (of the magnitude); see
    :func:`fmu_moda.moda.frequency_response.frf_errors`.
``trace``
    Every iteration of both stages: ``stage``, ``iteration``, ``baseline``,
    ``candidates`` (each with ``component``, ``ranks``, ``sigma``,
    ``ratios``, ``passed``, ``reason``, ``rho``, ``eigenvalues``,
    ``delta_cse``, ``chosen``), ``chosen``, ``outcome`` and
    ``critical_eigenvalues``.
``counters``
    Candidates assembled, c/o checks, balanced realizations,
    eigendecompositions, and the seconds of each stage.
``linearizations``
    Each distinct FMU and parameter set linearised: ``fmu``, ``parameters``,
    the ``variants`` it serves, and its statistics.
``bundle``
    The files of the bundle, relative to its folder: ``ssp`` (null where a
    chosen variant has array variables, which SSP 1.0 cannot describe),
    ``container`` (or null), ``figures``, ``model_json`` and ``model_mat``
    (the deduced model, :mod:`fmu_moda.bundle.model_files`; absent from
    reports before they existed), ``linear_fmu`` (the deduced model as one
    FMU, :func:`fmu_moda.bundle.linear_fmu.write_linear_fmu`: its ``file``,
    ``fmi_version``, ``guid``, sizes, ``default_experiment`` and
    ``co_simulation`` method; null with ``--no-linear-fmu``, absent before
    it existed); and ``ssp_simulation``, whether fmpy's SSP master can
    simulate the SSP and why.
    ``ssp_start_values``: which start values at the operating point the SSP
    binds (``bound``: component -> variable names) and which it cannot
    (``not_bound``: ``"component.variable"`` -> its ``kind``, ``value`` and
    ``reason``); ``ssp_default_experiment``: its ``start_time``,
    ``stop_time`` and ``step_size`` (s) (:mod:`fmu_moda.bundle.ssp_start`).
    Both null without an SSP, absent from reports before they existed.
``bundle_simulation``
    How the bundle's forms that co-simulate the chosen variants simulate
    against the deduced model (:mod:`fmu_moda.bundle.simulation_check`):
    the ``limit`` (0.01), the ``step_fraction`` of the input steps, and per
    form in ``forms`` (``"ssp"`` in fmpy's SSP master, ``"container"``) its
    ``file``, ``simulator``, ``step_size`` (s), ``max_relative_error`` with
    its ``input`` and ``output``, every ``trials`` entry (``step_size``,
    and per pair its ``max_relative_error``), the ``rate`` of the error on
    halving the step, ``under_limit`` (the ``step_size`` that brings it
    under the limit, its ``max_relative_error`` and whether that was
    ``simulated`` or predicted; null where within the limit or none is
    found), ``linear_fmu_faithful``, the ``algebraic_loops`` in a few
    words and a ``note``; ``skipped`` (why nothing was simulated, or null)
    and the ``seconds`` it took. Null where not checked (a study's cases
    without ``--bundles``), absent from reports before it existed.
``gates``
    Each gate the user set: ``gate``, ``limit``, ``value``, ``passed``;
    ``max-frf-error`` and ``epsilon-auto`` also the ``metric`` of their
    value. A study's case keeps only the deduction's own (``epsilon-auto``):
    each run of the study applies its ``--max-frf-error`` and ``--max-rank``
    to the values kept (:func:`apply_gates`).
``operating_point``
    Where the deduced model's components are linearised: ``trim``
    (``"start"`` or ``"equilibrium"``), the ``values`` set, the
    ``nonlinear`` variants (whose linearisation depends on the point), the
    ``untrimmable`` ones (that cannot be linearised away from their start,
    and why), the FMU evaluations of the equilibria, and per component its ``states``,
    ``inputs`` and ``outputs`` by name there.
``verification``
    With ``--verify``: the deduced model against its variants' FMUs
    simulated connected (:mod:`fmu_moda.pipeline.verification`): the ``limit``, the
    ``sample_step`` and ``duration``, per pair the ``step`` and its
    ``max_relative_error``, the largest, and ``passed``; else null.
``provenance``
    ``created`` (UTC, ISO 8601), the ``workflow_sha256`` of the workflow
    file, and ``fmus``: every variant's ``component``, ``rank``, ``fmu``
    (as written) and the ``sha256`` of its content.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..fmu.archive import content_digest
from ..moda.frequency_response import METRICS
from ..moda.intervals import interval_text
from ..pipeline.deduction import ALGORITHM_NAMES, Deduction
from ..version import __version__
from .simulation_check import summary_lines

SCHEMA, SCHEMA_VERSION = "fmu-moda.deduction", 1


@dataclass(frozen=True)
class Gates:
    """Limits a CI step sets on the deduction; None means not set.

    Parameters
    ----------
    max_frf_error : float, optional
        The largest acceptable relative error of the frequency response over
        the FROI, of any input-output pair, by the workflow's metric
        (``criteria.frf_error``).
    max_rank : int, optional
        The largest acceptable system rank.
    """

    max_frf_error: float | None = None
    max_rank: int | None = None


def _complex(values) -> list:
    return [[float(v.real), float(v.imag)] for v in np.asarray(values, dtype=complex)]


def _model_facts(model, eigenvalues: np.ndarray | None = None) -> dict:
    if eigenvalues is None:
        eigenvalues = np.linalg.eigvals(model.A) if model.A.size else np.zeros(0)
    order = np.lexsort((eigenvalues.imag, np.abs(eigenvalues)))
    return {
        "states": list(model.states),
        "inputs": list(model.inputs),
        "outputs": list(model.outputs),
        "eigenvalues": _complex(eigenvalues[order]),
    }


#: The gates a command sets (``--max-frf-error``, ``--max-rank``): applied to a
#: report's measured values by each run (:func:`apply_gates`). The others, of
#: ``epsilon: auto`` and ``--verify``, are the deduction's own.
COMMAND_GATES = ("max-frf-error", "max-rank")


def evaluate_gates(gates: Gates, system_rank: int, errors: list[dict]) -> list[dict]:
    """The outcome of each gate that is set; the FRF gate takes each pair's
    ``max_relative_error``, of its ``metric`` (a number, or strict JSON's
    ``"inf"`` and ``"nan"`` of a stored report; an error that is not a
    number fails the gate)."""
    outcomes = []
    if gates.max_frf_error is not None:
        values = [float(e["max_relative_error"]) for e in errors]
        worst = max((math.inf if math.isnan(v) else v for v in values), default=0.0)
        outcomes.append(
            {
                "gate": "max-frf-error",
                "limit": gates.max_frf_error,
                "value": worst,
                "passed": bool(worst <= gates.max_frf_error),
                "metric": next((e["metric"] for e in errors), METRICS[0]),
            }
        )
    if gates.max_rank is not None:
        outcomes.append(
            {
                "gate": "max-rank",
                "limit": gates.max_rank,
                "value": system_rank,
                "passed": bool(system_rank <= gates.max_rank),
            }
        )
    return outcomes


def apply_gates(report: dict, gates: Gates) -> dict:
    """``report`` judged by ``gates``, as the run at hand gives them.

    The gates of ``gates`` are evaluated on the report's measured values
    (``system_rank``, ``frequency_response_error``) in place of any that an
    earlier run set, the report's own gates (``epsilon: auto``'s,
    ``--verify``'s) are kept as they are, and ``passed`` follows from them
    all. Used for a deduction just made and for one read back from its
    ``deduction.json`` alike, so a verdict never depends on the gates of the
    run that computed it.

    Parameters
    ----------
    report : dict
        The content of ``deduction.json`` (:func:`build_report`).
    gates : Gates

    Returns
    -------
    dict
        A new report (``report`` is not changed) with ``gates`` and ``passed`` set.
    """
    own = [gate for gate in report["gates"] if gate["gate"] not in COMMAND_GATES]
    outcomes = evaluate_gates(gates, report["system_rank"], report["frequency_response_error"]) + own
    return {**report, "passed": all(gate["passed"] for gate in outcomes), "gates": outcomes}


def epsilon_search_gate(search, metric: str = METRICS[0]) -> list[dict]:
    """The gate ``epsilon: auto`` sets itself: some ε meets its accuracy
    target, its error measured by ``metric``."""
    if search is None:
        return []
    best = min(row.frf_error for row in search.rows)
    value = search.rows[search.chosen].frf_error if search.met else best
    return [{"gate": "epsilon-auto", "limit": search.target, "value": value, "passed": search.met, "metric": metric}]


def said_error(value, frequency=None, digits: int = 2) -> str:
    """A relative error for people: ``"0 (exact)"`` where it is zero (and no
    frequency), ``"inf"``, or a percentage with the frequency where it is
    attained."""
    if value == 0:
        return "0 (exact)"
    if isinstance(value, str) or not np.isfinite(value):  # strict JSON's "inf", or a float
        return "inf" + (f" at {float(frequency):.3g} rad/s" if frequency is not None else "")
    return f"{100 * value:.{digits}f} %" + (f" at {frequency:.3g} rad/s" if frequency is not None else "")


def _chosen(deduction, name: str, rank: int) -> dict:
    variant = deduction.variant(name)
    fit_error = next((item.stats.fit_error for item in deduction.linearizations if (name, rank) in item.variants), None)
    return {
        "rank": rank,
        "fmu": variant.fmu_as_written,
        "model_name": variant.interface.model_name,
        "parameters": dict(variant.parameters),
        "identified": variant.identify,
        "fit_error": fit_error if variant.identify else None,
    }


def provenance(deduction: Deduction) -> dict:
    """Where the deduction came from: when, the workflow's and every
    variant's FMU's SHA-256."""
    source = deduction.spec.source
    workflow = Path(source) if source else None
    return {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "workflow_sha256": (
            hashlib.sha256(workflow.read_bytes()).hexdigest() if workflow is not None and workflow.is_file() else None
        ),
        "fmus": [
            {
                "component": component.name,
                "rank": variant.rank,
                "fmu": variant.fmu_as_written,
                "sha256": content_digest(variant.fmu),
            }
            for component in deduction.spec.components
            for variant in component.variants
        ],
    }


def build_report(
    deduction: Deduction,
    errors: list[dict],
    bundle: dict,
    gates: list[dict],
    verification: dict | None = None,
    eigenvalues: dict | None = None,
    simulation: dict | None = None,
) -> dict:
    """The content of ``deduction.json`` (see the module's docstring).

    ``eigenvalues`` may give those of the full and the deduced model's A
    (keys ``"full"`` and ``"deduced"``) where they are already computed, as
    ``np.linalg.eigvals`` gives them: at N = 300 components the full
    model's take 0.12 s. ``simulation`` is the ``bundle_simulation`` entry
    (:meth:`fmu_moda.bundle.simulation_check.SimulationCheck.to_dict`).
    """
    spec, result = deduction.spec, deduction.result
    eigenvalues = eigenvalues or {}
    engine = result.to_dict()
    components = {c.name: c for c in spec.components}
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "status": "complete",
        "passed": all(g["passed"] for g in gates),
        "system": spec.system,
        "workflow": str(spec.source) if spec.source else None,
        "algorithm": spec.algorithm,
        "tool": {"name": "fmu-moda", "version": __version__},
        "ranks": dict(result.ranks),
        "system_rank": result.system_rank,
        "stage1_ranks": dict(result.stage1_ranks),
        "criteria": {
            "froi": spec.criteria.froi,
            "froi_unit": "rad/s",
            "froi_as_written": {"value": spec.froi_as_written[0], "unit": spec.froi_as_written[1]},
            "alpha": spec.criteria.alpha,
            "epsilon": result.criteria.epsilon,
            "epsilon_as_written": spec.criteria.epsilon,
            "max_frf_error": spec.criteria.max_frf_error,
            "frf_error": spec.frf_metric,
        },
        "options": asdict(spec.options),
        "epsilon_window": engine["epsilon_window"],
        "alpha_window": engine["alpha_window"],
        "epsilon_search": engine["epsilon_search"] and {"metric": spec.frf_metric, **engine["epsilon_search"]},
        "critical_eigenvalues": engine["critical_eigenvalues"],
        "chosen_variants": {name: _chosen(deduction, name, rank) for name, rank in result.ranks.items()},
        "deduced_model": _model_facts(deduction.model, eigenvalues.get("deduced")),
        "full_model": {
            "ranks": {name: components[name].max_rank for name in result.ranks},
            **_model_facts(deduction.full_model, eigenvalues.get("full")),
        },
        "frequency_response_error": errors,
        "trace": engine["trace"],
        "counters": engine["counters"],
        # No resolved paths: a report names FMUs as the workflow does.
        "linearizations": [
            {key: value for key, value in item.to_dict().items() if key != "path"} for item in deduction.linearizations
        ],
        "bundle": bundle,
        "bundle_simulation": simulation,
        "gates": gates,
        "operating_point": deduction.operating_point,
        "verification": verification,
        "provenance": provenance(deduction),
    }


def summary(report: dict, outdir) -> str:
    """A few lines for people: ranks, accuracy, gates, where the files are."""
    ranks = report["ranks"]
    width = max(len(name) for name in ranks)
    full = report["full_model"]["ranks"]
    lines = [
        f"{report['system']}: {ALGORITHM_NAMES[report['algorithm']]} deduced system rank "
        f"{report['system_rank']} of {sum(full.values())} "
        f"(FROI {report['criteria']['froi']:g} rad/s, alpha {report['criteria']['alpha']:g}, "
        f"epsilon {report['criteria']['epsilon']:.4g}"
        + (" chosen for the target" if report["criteria"]["epsilon_as_written"] == "auto" else "")
        + ")"
    ]
    for name, rank in ranks.items():
        variant = report["chosen_variants"][name]
        identified = (
            f" (identified from co-simulation, fit error {variant['fit_error']:.2g})"
            if variant.get("identified")
            else ""
        )
        fmu = _as_from_here(variant["fmu"], report.get("workflow"))
        lines.append(f"  {name.ljust(width)}  rank {rank} of {full[name]}  {fmu}{identified}")
    for window in (report["epsilon_window"], report["alpha_window"]):
        if window:
            lines.append(
                f"  same ranks for {window['name']} in {interval_text(*window['interval'])}"
                + "".join(f"\n  warning: {warning}" for warning in window["warnings"])
            )
    search = report["epsilon_search"]
    if search:
        lines.append(
            f"  epsilon searched for a frequency-response error ({search.get('metric', 'magnitude')}) "
            f"of at most {search['target']:g}: " + ("met" if search["met"] else "NO epsilon meets it")
        )
        for number, row in enumerate(search["rows"]):
            mark = "*" if number == search["chosen"] else " "
            lines.append(
                f"   {mark} epsilon {interval_text(*row['epsilon'])}  ranks "
                f"{' '.join(str(r) for r in row['ranks'].values())}  system rank "
                f"{row['system_rank']}  error {said_error(row['frf_error'])}"
            )
    for error in report["frequency_response_error"]:
        metric = error.get("metric", "magnitude")
        others = [name for name in METRICS if name != metric and name in error]
        lines.append(
            f"  {error['input']} -> {error['output']}: largest {metric} error over the FROI "
            f"{said_error(error['max_relative_error'], error['frequency'])}"
            + "".join(
                f"; {name} {said_error(error[name]['max_relative_error'], error[name]['frequency'])}" for name in others
            )
        )
    for gate in report["gates"]:
        verdict = "passed" if gate["passed"] else "FAILED"
        metric = f" ({gate['metric']} error)" if "metric" in gate else ""
        value = "0 (exact)" if metric and gate["value"] == 0 else f"{gate['value']:.4g}"
        lines.append(f"  gate {gate['gate']}{metric} <= {gate['limit']:g}: {value} {verdict}")
    simulation = report["bundle"]["ssp_simulation"]
    verdict = {
        True: "simulates with fmpy's SSP master",
        False: "does not simulate with fmpy's SSP master",
        None: "may not simulate with fmpy's SSP master",
    }[simulation["fmpy_master"]]
    if report["bundle"]["ssp"] is None:
        lines.append(f"  no SSP: {simulation['reason']}")
    else:
        lines.append(f"  {report['bundle']['ssp']} {verdict}: {simulation['reason']}")
    if report["bundle"]["container"]:
        lines.append(
            f"  container FMU: {report['bundle']['container']['file']} "
            f"(fixed step {report['bundle']['container']['step_size']:.3g} s)"
        )
    linear = report["bundle"].get("linear_fmu")
    if linear:
        lines.append(f"  linear FMU: {linear['file']} (FMI {linear['fmi_version']}, the deduced model as one FMU)")
    lines += summary_lines(report.get("bundle_simulation"))
    lines.append(f"  bundle: {outdir}")
    return "\n".join(_wrapped(line) for line in "\n".join(lines).split("\n"))


#: The summary's lines are wrapped at this width (at spaces: a path stays whole).
SUMMARY_WIDTH = 100


def _wrapped(line: str) -> str:
    """A summary line of more than :data:`SUMMARY_WIDTH` characters on several,
    each after the first indented four more spaces than the line."""
    if len(line) <= SUMMARY_WIDTH:
        return line
    import textwrap

    indent = " " * (len(line) - len(line.lstrip(" ")) + 4)
    return textwrap.fill(line, SUMMARY_WIDTH, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False)


def _as_from_here(fmu: str, workflow: str | None) -> str:
    """An FMU's path as the workflow writes it (relative to the workflow's
    folder), made relative to where the command runs, as the workflow's own
    path is (lexically: ``workflows/../fmus/a.fmu`` is ``fmus/a.fmu``)."""
    import os

    if workflow is None or Path(fmu).is_absolute():
        return fmu
    return os.path.normpath(Path(workflow).parent / fmu)
