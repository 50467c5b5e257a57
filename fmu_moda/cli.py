"""The ``fmu-moda`` command line.

Thin: it parses arguments and runs the command they name, whose body is in
:mod:`fmu_moda.commands` and whose work is the library's. Every command runs
under one policy (:func:`main`): a failure is one line on stderr and the
exit code of :mod:`fmu_moda.errors`, never a traceback (``FMU_MODA_DEBUG=1``
shows it), and a signal ends the run cleanly (:mod:`fmu_moda.interrupts`).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import traceback

from . import atomic, interrupts, logs
from .commands.batch import batch_command
from .commands.deduce import deduce_command
from .commands.fmu import export_command, info_command, linearize_command, schema_command
from .errors import DEBUG_VARIABLE, UserError, failure, printable
from .streams import say, silence_stdout, warnings_said_once
from .version import __version__

DESCRIPTION = (
    "Deduce the simplest physically meaningful linear model of a system of FMU components "
    "that is still accurate for its inputs, outputs and frequency range (IO-MODA)."
)
EPILOG = (
    "exit codes: 0 success, 1 a gate failed, 2 bad input or an I/O failure, 3 internal error, "
    "130 interrupted. Set FMU_MODA_DEBUG=1 to see tracebacks."
)


class _Parser(argparse.ArgumentParser):
    """argparse's parser, whose errors are one line (argparse prints its
    usage first, two to six lines), what was typed echoed with its control
    characters escaped."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {printable(message)} (see {self.prog} --help)\n")


def _common_options() -> argparse.ArgumentParser:
    """The options of every command: how much it says on stderr."""
    common = argparse.ArgumentParser(add_help=False)
    said = common.add_mutually_exclusive_group()
    said.add_argument(
        "-q", "--quiet", action="store_true", help="print no progress and no summary, only warnings and errors"
    )
    said.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="print the debug lines too (for batch, also Dask's own warnings and errors)",
    )
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fmu-moda", description=DESCRIPTION, epilog=EPILOG)
    common = _common_options()
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, **settings) -> argparse.ArgumentParser:
        return commands.add_parser(name, parents=[common], **settings)

    export = command(
        "export",
        help="export Modelica models as FMUs",
        description="Export a Modelica model as an FMU (ME and CS), or every "
        "model under a folder, rebuilding only what changed.",
    )
    export.add_argument("source", help="a .mo file, or a folder of them")
    export.add_argument("--model", help="the model class to export (for a .mo file)")
    export.add_argument("-o", "--output", help="the .fmu to write (default: <model>.fmu beside the source)")
    export.add_argument("--fmi-version", choices=("2.0", "3.0"), default="2.0")
    export.add_argument("--force", action="store_true", help="rebuild a folder even where up to date")
    export.set_defaults(run=export_command)

    linearize = command(
        "linearize",
        help="linearise an FMU to named A, B, C, D",
        description="Linearise an FMU (FMI 2.0 or 3.0, Model Exchange) after initialisation about its operating point.",
    )
    linearize.add_argument("fmu", help="an .fmu file or an unzipped FMU folder")
    linearize.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="set a parameter (or start value) before initialisation; repeatable",
    )
    linearize.add_argument(
        "--input",
        action="append",
        metavar="NAME=VALUE",
        help="the value of an input at the operating point; repeatable",
    )
    linearize.add_argument("--time", type=float, help="time of the operating point (default: the FMU's start time)")
    linearize.add_argument("--format", choices=("text", "json", "npz"), default="text")
    linearize.add_argument("-o", "--output", help="write to this file instead of stdout")
    linearize.add_argument(
        "--identify",
        action="store_true",
        help="identify a linear model from co-simulation (for an FMU without Model Exchange)",
    )
    linearize.add_argument(
        "--step",
        type=float,
        metavar="SECONDS",
        help="with --identify: the communication step (default: chosen among a few tried, from the FMU's "
        "default experiment and fixed internal step)",
    )
    linearize.add_argument(
        "--fmu-timeout",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="stop the FMU if it takes longer (default 300); its code runs in a child process",
    )
    linearize.set_defaults(run=linearize_command)

    deduce = command(
        "deduce",
        help="deduce the proper model of a workflow's system (IO-MODA)",
        description="Run IO-MODA on each workflow file and write its deduced model as "
        "an SSP bundle with deduction.json and figures. Exit codes (the worst "
        "of the workflows'): 0 success, 1 a gate failed, 2 bad input, "
        "3 internal error.",
    )
    deduce.add_argument(
        "workflows",
        nargs="+",
        metavar="WORKFLOW",
        help="a workflow .yaml file; several are deduced one after the other in one process",
    )
    deduce.add_argument(
        "-o",
        "--output",
        metavar="OUTDIR",
        help="the bundle folder (default: out/<workflow name>); with several workflows, "
        "the folder of their bundles, OUTDIR/<workflow name>",
    )
    deduce.add_argument(
        "--max-frf-error",
        type=float,
        metavar="X",
        help="fail (exit 1) if any input-output pair's relative error over the FROI exceeds X "
        "(complex, |G_d - G_f| / |G_f|, unless the workflow's criteria say frf_error: magnitude)",
    )
    deduce.add_argument(
        "--epsilon",
        metavar="X|auto",
        help="override the workflow's epsilon; auto searches the epsilon of the lowest system "
        "rank meeting --max-frf-error",
    )
    deduce.add_argument("--max-rank", type=int, metavar="N", help="fail (exit 1) if the system rank exceeds N")
    deduce.add_argument("--container", action="store_true", help="also write one FMU of the deduced system")
    deduce.add_argument("--no-figures", action="store_true", help="write no PNG figures (faster)")
    deduce.add_argument(
        "--no-linear-fmu", action="store_true", help="write no <system>.linear.fmu (the deduced model as one FMU)"
    )
    deduce.add_argument(
        "--fmu-timeout",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="stop an FMU that takes longer to be linearised (default 300)",
    )
    deduce.add_argument(
        "--verify",
        action="store_true",
        help="simulate the chosen variants' FMUs connected and check the deduced model against them "
        "(fails, exit 1, above 1 %%)",
    )
    deduce.add_argument(
        "--junit",
        metavar="FILE",
        help="also write the gates as JUnit XML, for CI test reports (one test suite per workflow)",
    )
    deduce.add_argument(
        "--json",
        action="store_true",
        help="print deduction.json to stdout instead of the summary (a JSON array of them for several workflows)",
    )
    deduce.set_defaults(run=deduce_command)

    batch = command(
        "batch",
        help="run the deductions of a study (many workflows or parameter values) on Dask",
        description="Run every case of a study file on a Dask cluster (a local one by "
        "default), writing each case as it finishes. Exit codes: 0 every "
        "case done and passed, 1 a gate failed in some case, 2 bad input, "
        "3 some cases failed.",
    )
    batch.add_argument("study", help="a study .yaml file")
    batch.add_argument("-o", "--output", metavar="OUTDIR", help="the batch's folder (default: out/<study name>)")
    batch.add_argument(
        "--workers", type=int, metavar="N", help="worker processes of the local cluster (default: one per core)"
    )
    batch.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask cluster (tcp://host:8786)")
    batch.add_argument(
        "--task-timeout",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="stop an FMU that takes longer to answer (default 300); the case fails",
    )
    batch.add_argument(
        "--bundles", action="store_true", help="keep each case's whole bundle, not only deduction.json and model.json"
    )
    batch.add_argument("--force", action="store_true", help="compute again the cases an earlier run did")
    batch.add_argument("--max-frf-error", type=float, metavar="X", help="a gate of each case (exit 1 if failed)")
    batch.add_argument("--max-rank", type=int, metavar="N", help="a gate of each case (exit 1 if failed)")
    batch.add_argument("--no-figures", action="store_true", help="draw no figures of the study")
    batch.add_argument("--junit", metavar="FILE", help="also write JUnit XML, one test suite per case")
    batch.add_argument(
        "--dashboard",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="serve Dask's dashboard from the local cluster and print its address (default; "
        "--no-dashboard starts the cluster about half a second sooner); an existing --scheduler's "
        "is printed where it serves one",
    )
    batch.add_argument("--json", action="store_true", help="print study.json to stdout instead of the summary")
    batch.set_defaults(run=batch_command)

    schema = command(
        "schema",
        help="print the JSON Schema of workflow files, or of study files (for editors)",
        description="Print the JSON Schema (draft 2020-12) of workflow files, which "
        "fmu-moda checks every workflow against; editors with a YAML "
        "language server apply it as you type.",
    )
    schema.add_argument(
        "--study", action="store_true", help="the schema of study files (fmu-moda batch) instead, which studies pass"
    )
    schema.set_defaults(run=schema_command)

    info = command("info", help="show an FMU's interfaces, variables and capabilities")
    info.add_argument("fmu", help="an .fmu file or an unzipped FMU folder")
    info.set_defaults(run=info_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; return its exit code (see :mod:`fmu_moda.errors`)."""
    arguments = build_parser().parse_args(argv)
    try:
        _refuse_empty_paths(arguments)
        atomic.remove_stale_scratch()
        quiet = arguments.quiet
        with logs.print_to_stderr(quiet=quiet, verbose=arguments.verbose), warnings_said_once(_is_fmu_warning, quiet):
            code = interrupts.run_interruptible(arguments.run, arguments)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:  # outside the main thread, where no handler is installed
        say("fmu-moda: interrupted")
        return 130
    except Exception as error:
        if os.environ.get(DEBUG_VARIABLE) == "1":
            traceback.print_exception(error, file=sys.stderr)
        code, line = failure(error)
        if isinstance(error, BrokenPipeError):
            silence_stdout()
        say(f"fmu-moda: error: {line}")
        return code


def _is_fmu_warning(category: type) -> bool:
    """Whether a warning is an FMU's (``FmuWarning``), without loading the
    FMU layer for commands that do not (it is loaded wherever one is given)."""
    archive = sys.modules.get("fmu_moda.fmu.archive")
    return archive is not None and issubclass(category, archive.FmuWarning)


class _Version(argparse.Action):
    """``--version``, whose output is checked: argparse's own ignores a
    failed write (``--version > /dev/full`` exited 0)."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            print(f"fmu-moda {__version__}", flush=True)
        except OSError as error:
            say(f"fmu-moda: error: standard output could not be written ({error.strerror or error})")
            parser.exit(2)
        parser.exit(0)


def _refuse_empty_paths(arguments) -> None:
    """``-o ''`` and ``--junit ''`` are mistakes (an unset variable in a
    script), never "the default" or "none": one line, exit code 2."""
    for name, option in (("output", "-o"), ("junit", "--junit")):
        if getattr(arguments, name, None) == "":
            what = "folder" if name == "output" and arguments.command in ("deduce", "batch") else "file"
            raise UserError(f"{option} '': the path is empty; give the name of the {what} to write")


def console() -> None:
    """The ``fmu-moda`` command: :func:`main` with one BLAS thread, then the
    interpreter's exit without its last garbage collections.

    One BLAS thread, unless the environment sets another number: the
    engine's matrices are small and many (it holds itself to one thread
    anyway), the figures' drawers and Dask's workers are processes side by
    side, and OpenBLAS's threads spin while they wait for work. Importing
    fmu-moda's modules with a thread per core took 1.07 s of CPU and 0.76 s
    of wall time on two cores, against 0.66 and 0.66 s with one.

    At the exit every file is written and closed, and the exit handlers
    (the FMU host, the drawers) still run. The last collections would walk
    every object numpy, scipy and fmpy made, to free memory the process
    gives back anyway: 0.12-0.17 s of a 1.2 s run, 0.03 s with
    ``gc.freeze()``.
    """
    from .bundle.drawing import ONE_BLAS_THREAD
    from .errors import EXIT_BAD_INPUT
    from .streams import flush_stdout, make_safe

    problem = make_safe()
    if problem:
        say(f"fmu-moda: error: {problem}")
        sys.exit(EXIT_BAD_INPUT)
    for variable, value in ONE_BLAS_THREAD.items():  # before numpy loads its BLAS
        os.environ.setdefault(variable, value)
    try:
        code = main()
    except SystemExit as leaving:  # argparse's --help, --version and usage errors
        code = leaving.code if isinstance(leaving.code, int) else EXIT_BAD_INPUT
    problem = flush_stdout()
    if problem:
        silence_stdout()  # the interpreter's last flush must not fail again
        if code < EXIT_BAD_INPUT:  # an error already said is not said twice
            say(f"fmu-moda: error: {problem}")
            code = EXIT_BAD_INPUT
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
