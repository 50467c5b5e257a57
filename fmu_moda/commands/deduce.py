"""The ``deduce`` command: each workflow in turn, in one process.

Its work is the library's (``deduce_workflow``, ``verify``,
``write_bundle``); what it adds, the lines printed for each workflow, the
JUnit file and the exit code, read from the options, is the command's own.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from ..errors import DEBUG_VARIABLE, EXIT_GATE_FAILED, EXIT_OK, UserError, failure
from ..streams import say, say_warning
from . import options

#: The command's own progress lines (``--verify``'s), a child of the ``fmu_moda`` logger.
_log = logging.getLogger(__name__)
#: What ``--json`` prints for several workflows: ``deductions``, the ``deduction.json`` written, in order.
DEDUCTIONS_SCHEMA, DEDUCTIONS_SCHEMA_VERSION = "fmu-moda.deductions", 1


def _bundle_folders(workflows: list[Path], output: str | None) -> list[Path]:
    """The bundle folder of each workflow: ``-o OUTDIR`` for one workflow,
    ``OUTDIR/<workflow name>`` for several (``out/<workflow name>`` without
    ``-o``)."""
    if output and len(workflows) == 1:
        return [Path(output)]
    root = Path(output) if output else Path("out")
    folders: dict[Path, Path] = {}
    for workflow in workflows:
        folder = root / workflow.stem
        if folder in folders:
            raise UserError(
                f"{folders[folder]} and {workflow} would both write their bundle to {folder}: "
                "rename one of them, or deduce them one at a time with -o"
            )
        folders[folder] = workflow
    return list(folders)


def deduce_command(arguments) -> int:
    """``deduce``: each workflow in turn, in this one process (one import,
    one set of figure drawers). A workflow that cannot be deduced is said in one
    line and the next one runs; the exit code is the worst of them."""
    if not arguments.no_figures:
        from ..bundle import drawing, figure_cache

        # The figures' processes import matplotlib while the modules below
        # load; unless the workflows' figures were drawn before and are kept,
        # when they most likely need none (they start on demand if they do).
        if not figure_cache.drawn_before(Path(workflow) for workflow in arguments.workflows):
            drawing.prestart()
    from ..bundle.outdir import check_outdir

    gates = options.gates(arguments)
    workflows = [Path(workflow) for workflow in arguments.workflows]
    outdirs = _bundle_folders(workflows, arguments.output)
    if arguments.junit:
        from ..bundle import junit

        for outdir in outdirs:
            junit.check_junit_path(arguments.junit, outdir)
        junit.write_unfinished(arguments.junit, workflows[0].stem if len(workflows) == 1 else "fmu-moda deduce")
    outcomes = [_Outcome(workflow, outdir) for workflow, outdir in zip(workflows, outdirs)]
    alone = len(outcomes) == 1
    for outcome in outcomes:  # every bundle folder checked before any FMU runs
        with _failures_said(outcome, arguments, alone):
            check_outdir(outcome.outdir, outcome.workflow)
    for number, outcome in enumerate(outcomes, 1):
        if outcome.error is not None:
            continue
        if not (alone or arguments.quiet):  # which workflow the progress lines below are of
            print(f"workflow {number} of {len(outcomes)}: {outcome.workflow}", file=sys.stderr, flush=True)
        outcome.started = time.perf_counter()
        with _failures_said(outcome, arguments, alone):
            outcome.bundle = _deduce_one(arguments, outcome.workflow, outcome.outdir, gates)
            outcome.seconds = time.perf_counter() - outcome.started
            outcome.code = EXIT_OK if outcome.bundle.passed else EXIT_GATE_FAILED
        if outcome.bundle is not None:
            _said(outcome, arguments)
    if arguments.junit:
        # A suite per workflow, named by its file's stem: unique, as each has a bundle folder of that name.
        junit.write_junit(
            arguments.junit,
            [
                junit.deduction_suite(o.bundle.report, o.workflow.stem, o.seconds)
                if o.bundle is not None
                else junit.error_suite(o.workflow.stem, o.error, o.seconds, {"workflow": str(o.workflow)})
                for o in outcomes
            ],
        )
    if arguments.json:  # one workflow's deduction.json as written; a document of them all for several
        texts = [(o.outdir / "deduction.json").read_text().rstrip("\n") for o in outcomes if o.bundle is not None]
        if alone:
            print(texts[0])
        else:
            import json

            tag = {"schema": DEDUCTIONS_SCHEMA, "schema_version": DEDUCTIONS_SCHEMA_VERSION}
            print(json.dumps({**tag, "deductions": [json.loads(text) for text in texts]}, indent=1))
    return max(o.code for o in outcomes)


@dataclass
class _Outcome:
    """One workflow of ``deduce``: its bundle, or the line that said why not."""

    workflow: Path
    outdir: Path
    started: float = 0.0
    bundle: object = None
    error: str | None = None
    code: int = EXIT_OK
    seconds: float = 0.0


@contextlib.contextmanager
def _failures_said(outcome: _Outcome, arguments, alone: bool):
    """Record a failure of ``outcome``'s workflow; with several workflows,
    say it in one line and go on. One workflow alone raises it, and
    :func:`fmu_moda.cli.main` says it as for any command."""
    try:
        yield
    except Exception as error:
        outcome.code, line = failure(error)
        outcome.seconds = time.perf_counter() - outcome.started if outcome.started else 0.0
        outcome.error = line if alone or line.startswith(str(outcome.workflow)) else f"{outcome.workflow}: {line}"
        if alone:
            if arguments.junit:  # the CI's report says why, and no earlier result stays behind
                from ..bundle import junit

                junit.write_junit(
                    arguments.junit, [junit.error_suite(outcome.workflow.stem, outcome.error, outcome.seconds)]
                )
            raise
        if os.environ.get(DEBUG_VARIABLE) == "1":
            traceback.print_exception(error, file=sys.stderr)
        say(f"fmu-moda: error: {outcome.error}")


def _deduce_one(arguments, workflow: Path, outdir: Path, gates):
    """Deduce one workflow and write its bundle; returns the Bundle."""
    import warnings

    from ..bundle.writer import write_bundle
    from ..fmu import FmuWarning
    from ..pipeline.deduction import deduce_workflow

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        deduction = deduce_workflow(
            workflow,
            fmu_timeout=options.timeout(arguments.fmu_timeout),
            epsilon=options.epsilon(arguments.epsilon, arguments.max_frf_error),
            max_frf_error=arguments.max_frf_error,
        )
    # The workflow's warnings (inputs held at their operating point) are in
    # the spec; those of the FMUs are said once each.
    said = list(deduction.spec.warnings) + [str(w.message) for w in caught if issubclass(w.category, FmuWarning)]
    for warning in dict.fromkeys(said):
        if not arguments.quiet:
            say_warning(warning)
    verification = None
    if arguments.verify:
        from ..pipeline.verification import verify

        verification = verify(deduction, options.timeout(arguments.fmu_timeout))
        _log.info(
            f"verified against the connected FMUs: largest relative error "
            f"{100 * verification['max_relative_error']:.3g} % (limit {100 * verification['limit']:g} %)"
        )
    return write_bundle(
        deduction,
        outdir,
        gates,
        container=arguments.container,
        draw_figures=not arguments.no_figures,
        verification=verification,
        linear_fmu=not arguments.no_linear_fmu,
    )


def _said(outcome: _Outcome, arguments) -> None:
    """Print a written bundle's summary, and its failed gates."""
    if not (arguments.quiet or arguments.json):
        print(outcome.bundle.summary)
    for gate in outcome.bundle.report["gates"]:
        if not gate["passed"]:
            metric = f" ({gate['metric']} error)" if "metric" in gate else ""
            say(
                f"fmu-moda: gate failed: {gate['gate']}{metric} {gate['value']:.4g} > {gate['limit']:g} "
                f"({outcome.outdir / 'deduction.json'})"
            )
