"""What became of a study's cases: one outcome per case, recorded in its
folder as it finishes, and the study's summary and figures drawn from them.

:func:`record` writes a finished case atomically under
``OUTDIR/cases/<case id>/`` (``deduction.json`` or the whole bundle, or
``failure.json``) and :func:`done` reads back what an earlier run recorded
there; a :class:`BatchResult` holds the :class:`CaseOutcome` of every case,
from which :func:`write_summary` rewrites ``results.csv`` and ``study.json``
and :func:`write_figures` draws the study's figures.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from .. import atomic
from ..bundle.report import Gates, apply_gates
from ..version import __version__
from ..workflow.study import Study
from ..workflow.study_cases import Case
from .outdir import CASES_FOLDER, FIGURES_FOLDER, RESULTS_FILE, STUDY_FILE, write_study_manifest

#: The study summary's format, in ``study.json``.
SCHEMA, SCHEMA_VERSION = "fmu-moda.study", 1
#: A failed case's record, in its ``failure.json``.
FAILURE_SCHEMA, FAILURE_SCHEMA_VERSION = "fmu-moda.failure", 1
FAILURE_FILE, REPORT_FILE = "failure.json", "deduction.json"


@dataclass(frozen=True)
class CaseOutcome:
    """What became of one case.

    Attributes
    ----------
    case : Case
    status : {"done", "failed", "skipped"}
        Skipped: done by an earlier run (its folder exists).
    report : dict or None
        The case's ``deduction.json`` content, where there is one, its
        ``gates`` and ``passed`` those of the run at hand.
    reason : str
        Why it failed, in one line.
    seconds : float
        Wall time of the case's task (0 if skipped).
    """

    case: Case
    status: str
    report: dict | None = None
    reason: str = ""
    seconds: float = 0.0

    @property
    def passed(self) -> bool:
        return self.report is not None and bool(self.report.get("passed", True))

    def row(self, components: list[str], quantities: list[str]) -> dict:
        """The case's row of ``results.csv``."""
        report = self.report or {}
        errors = [e["max_relative_error"] for e in report.get("frequency_response_error", [])]
        row = {"case": self.case.id, "number": self.case.number}
        row.update({key: self.case.values.get(key, "") for key in quantities})
        row.update(
            {
                "workflow": self.case.source,
                "status": self.status,
                "passed": "" if not report else str(self.passed).lower(),
            }
        )
        ranks = report.get("ranks", {})
        row.update({f"rank {name}": ranks.get(name, "") for name in components})
        row.update(
            {
                "system rank": report.get("system_rank", ""),
                "max frf error": max(errors) if errors else "",
                "seconds": round(self.seconds, 3),
                "reason": self.reason,
            }
        )
        return row


@dataclass
class BatchResult:
    """The outcome of a batch: one :class:`CaseOutcome` per case, in the study's order."""

    study: Study
    outdir: Path
    outcomes: list[CaseOutcome] = field(default_factory=list)
    #: What the run is doing to get its cluster ("starting a local Dask cluster of 2 worker processes").
    cluster: str = ""
    dashboard: str | None = None
    #: Distinct linearisations the cases needed, and how many of them the
    #: FMUs computed (the rest came from the cache).
    linearizations: int = 0
    linearizations_computed: int = 0

    def count(self, status: str) -> int:
        return sum(outcome.status == status for outcome in self.outcomes)

    @property
    def exit_code(self) -> int:
        """3 if a case failed (in this run or, kept, in an earlier one: it has
        no report), else 1 if a gate failed in some case, else 0."""
        if any(outcome.report is None for outcome in self.outcomes):
            return 3
        return 0 if all(outcome.passed for outcome in self.outcomes) else 1


def done(outdir: Path, case: Case, gates: Gates = Gates()) -> CaseOutcome | None:
    """The outcome an earlier run recorded for ``case``, if any: its report
    judged by the ``gates`` of this run (:func:`~fmu_moda.bundle.report.apply_gates`)."""
    folder = outdir / CASES_FOLDER / case.id
    try:
        if (folder / REPORT_FILE).is_file():
            report = json.loads((folder / REPORT_FILE).read_text(encoding="utf-8"))
            return CaseOutcome(case, "skipped", apply_gates(report, gates))
        if (folder / FAILURE_FILE).is_file():
            failure = json.loads((folder / FAILURE_FILE).read_text(encoding="utf-8"))
            return CaseOutcome(
                case, "failed", reason=str(failure.get("reason", "")), seconds=float(failure.get("seconds", 0.0))
            )
    except (OSError, ValueError):
        return None  # unreadable: computed again, and replaced
    return None


def record(outdir: Path, case: Case, answer: dict, gates: Gates = Gates()) -> CaseOutcome:
    """Write one finished case atomically, and say what became of it: its
    report judged by ``gates``, as :func:`done` judges one read back (the
    case's folder keeps the report as the worker wrote it, without them)."""
    from ..bundle.outdir import check_replaced, write_manifest

    target = outdir / CASES_FOLDER / case.id
    with atomic.staged_directory(target, check_previous=check_replaced(target)) as folder:
        if answer["status"] == "done":
            for name, data in answer["files"].items():
                (folder / name).parent.mkdir(parents=True, exist_ok=True)
                (folder / name).write_bytes(data)
        else:
            (folder / FAILURE_FILE).write_text(
                json.dumps(
                    {
                        "schema": FAILURE_SCHEMA,
                        "schema_version": FAILURE_SCHEMA_VERSION,
                        "case": case.id,
                        "values": case.values,
                        "workflow": case.source,
                        "reason": answer["reason"],
                        "seconds": answer["seconds"],
                    },
                    indent=1,
                )
            )
        write_manifest(folder)  # what proves the case folder fmu-moda's when it is replaced (--force)
    if answer["status"] == "done":
        report = json.loads(answer["files"][REPORT_FILE])
        return CaseOutcome(case, "done", apply_gates(report, gates), seconds=answer["seconds"])
    return CaseOutcome(case, "failed", reason=answer["reason"], seconds=answer["seconds"])


def write_summary(result: BatchResult, complete: bool) -> None:
    """Rewrite ``results.csv`` and ``study.json`` (atomically) from the outcomes so far."""
    study = result.study
    components = study.component_names()
    quantities = [q.key for q in study.quantities]
    rows = [outcome.row(components, quantities) for outcome in result.outcomes]
    text = io.StringIO()
    columns = list(rows[0]) if rows else ["case"]
    writer = csv.DictWriter(text, columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic.write_text(result.outdir / RESULTS_FILE, text.getvalue())
    summary = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "complete": complete,
        "tool": {"name": "fmu-moda", "version": __version__},
        "study": study.to_dict(),
        "counts": {status: result.count(status) for status in ("done", "skipped", "failed")},
        "cases": rows,
    }
    atomic.write_text(result.outdir / STUDY_FILE, json.dumps(summary, indent=1, default=str))
    write_study_manifest(result.outdir)


def junit_suites(result: BatchResult) -> list:
    """The JUnit test suites of a batch (``batch --junit``), one per distinct
    case in the study's order, named by its id (:mod:`fmu_moda.bundle.junit`):
    its gates as this run applied them, or its failure as one ``<error>``;
    the case's number and varied values are the suite's first properties."""
    from ..bundle import junit

    suites, named = [], set()
    for outcome in result.outcomes:
        case = outcome.case
        if case.id in named:  # a study that lists one case twice computes it once
            continue
        named.add(case.id)
        properties = {"case number": case.number, **case.values}
        if outcome.report is None:
            reason = outcome.reason or outcome.status
            suites.append(junit.error_suite(case.id, reason, outcome.seconds, {**properties, "workflow": case.source}))
        else:
            suites.append(junit.deduction_suite(outcome.report, case.id, outcome.seconds, properties))
    return suites


def write_figures(result: BatchResult) -> list[Path]:
    """Draw the study's figures into ``OUTDIR/figures/`` (:mod:`fmu_moda.batch.figures`)."""
    from . import figures as study_figures

    study = result.study
    components = study.component_names()
    keys = [q.key for q in study.quantities]
    rows = [outcome.row(components, keys) for outcome in result.outcomes]
    if not rows:
        return []
    from ..bundle.outdir import check_replaced, write_manifest

    target = result.outdir / FIGURES_FOLDER
    # Drawn into a staging folder with a manifest, which replaces the
    # figures folder whole, and only if it holds nothing but figures drawn
    # before (a user's ranks.png there was overwritten).
    with atomic.staged_directory(target, check_previous=check_replaced(target)) as folder:
        drawn = study_figures.draw_study(study, rows, [outcome.report for outcome in result.outcomes], folder)
        write_manifest(folder)
    return [target / path.name for path in drawn]
