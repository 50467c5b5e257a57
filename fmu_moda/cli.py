"""The ``fmu-moda`` command line. Thin: it parses arguments, calls the
library, and turns a :class:`~fmu_moda.errors.UserError` into one line on
stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import UserError

EXIT_OK, EXIT_GATE_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _export(arguments) -> int:
    from .modelica import export_fmu, library

    source = Path(arguments.source)
    if source.is_dir():
        if arguments.model or arguments.output:
            raise UserError(f"{source}: --model and -o apply to one .mo file, not to a folder")
        outcomes = library.build_folder(source, arguments.fmi_version, force=arguments.force)
        built = sum(o.built for o in outcomes)
        print(f"{len(outcomes)} models in {source}: {built} built, {len(outcomes) - built} up to date")
        return EXIT_OK
    if not arguments.model:
        models = library.models_in(source) if source.is_file() else []
        raise UserError(f"{source}: say which model to export with --model NAME"
                        + (f" (the file defines {', '.join(models)})" if models else ""))
    exported = export_fmu(source, arguments.model, arguments.output, arguments.fmi_version)
    print(f"{exported.path}: FMI {exported.fmi_version} ME+CS, {exported.n_states} states, "
          f"{exported.n_inputs} inputs, {exported.n_outputs} outputs, {exported.n_parameters} parameters")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fmu-moda", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    export = commands.add_parser("export", help="export Modelica models as FMUs",
                                 description="Export a Modelica model as an FMU (ME and CS), or every "
                                             "model under a folder, rebuilding only what changed.")
    export.add_argument("source", help="a .mo file, or a folder of them")
    export.add_argument("--model", help="the model class to export (for a .mo file)")
    export.add_argument("-o", "--output", help="the .fmu to write (default: <model>.fmu beside the source)")
    export.add_argument("--fmi-version", choices=("2.0", "3.0"), default="2.0")
    export.add_argument("--force", action="store_true", help="rebuild a folder even where up to date")
    export.set_defaults(run=_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    arguments = parser.parse_args(argv)
    try:
        return arguments.run(arguments)
    except UserError as error:
        print(f"fmu-moda: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("fmu-moda: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
