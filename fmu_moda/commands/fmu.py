"""The commands of one file: ``export``, ``linearize``, ``info`` and ``schema``.

``export`` builds FMUs from Modelica sources, ``linearize`` prints or writes
one FMU's linear model, ``info`` shows an FMU's interfaces and ``schema``
prints the JSON Schema of workflow files (of study files with ``--study``).
Each imports the library's modules it needs when it runs, so that
``fmu-moda --help`` loads none of them.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import EXIT_OK, UserError
from ..streams import say_warning
from . import options


def export_command(arguments) -> int:
    from ..modelica import export_fmu, library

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
        raise UserError(
            f"{source}: say which model to export with --model NAME"
            + (f" (the file defines {', '.join(models)})" if models else "")
        )
    from .. import output_paths
    from ..modelica.export import is_exported_fmu

    # Before the model is compiled: never over a file fmu-moda did not write (the write checks again).
    output_paths.check(
        arguments.output or source.with_name(f"{arguments.model}.fmu"),
        "-o" if arguments.output else None,
        is_exported_fmu,
    )
    exported = export_fmu(source, arguments.model, arguments.output, arguments.fmi_version)
    print(
        f"{exported.path}: FMI {exported.fmi_version} ME+CS, {exported.n_states} states, "
        f"{exported.n_inputs} inputs, {exported.n_outputs} outputs, {exported.n_parameters} parameters"
    )
    return EXIT_OK


def linearize_command(arguments) -> int:
    import warnings

    from .. import output_paths
    from ..fmu import FmuWarning, identify, isolation, linearize
    from ..moda.linear_model import format_text

    if arguments.format == "npz" and arguments.output is None:
        raise UserError("--format npz writes a binary file: name it with -o FILE.npz")
    if arguments.output is not None:  # before any FMU runs (and once more as the file is put in place)
        output_paths.check(arguments.output, "-o", output_paths.is_linearize_output)
    isolation.prestart()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FmuWarning)
        if arguments.identify:
            model, stats = identify(
                arguments.fmu,
                options.assignments(arguments.param, "--param"),
                options.assignments(arguments.input, "--input"),
                arguments.time,
                step=arguments.step,
                timeout=options.timeout(arguments.fmu_timeout),
            )
        else:
            if arguments.step is not None:
                raise UserError("--step is the communication step of --identify; give both, or neither")
            model, stats = linearize(
                arguments.fmu,
                options.assignments(arguments.param, "--param"),
                options.assignments(arguments.input, "--input"),
                arguments.time,
                timeout=options.timeout(arguments.fmu_timeout),
            )
    for warning in caught:
        say_warning(str(warning.message))
    if arguments.format == "npz":
        output_paths.write_bytes(
            arguments.output,
            output_paths.mark_zip(model.to_npz_bytes(), output_paths.LINEARIZE_ZIP_MARK),
            "-o",
            output_paths.is_linearize_output,
        )
        return EXIT_OK
    if arguments.format == "json":
        import json

        # The tool first: the mark by which a later -o knows the file as fmu-moda's.
        text = json.dumps(
            {
                "tool": output_paths.linearize_json_tool(),
                **model.to_dict(),
                "operating_point": {
                    "time": stats.time,
                    "states": list(stats.state_values),
                    "inputs": list(stats.input_values),
                },
                "linearization": stats.to_dict(),
            },
            indent=2,
        )
    else:
        how = stats.method + (
            f", {stats.directional_derivative_sweeps} sweeps"
            if stats.method == "directional derivatives"
            else f" from co-simulation at a step of {stats.step_size:g} s"
            f"{' (chosen)' if arguments.step is None else ''}, fit error {stats.fit_error:.2g}, "
            f"Hankel gap {'none' if stats.hankel_gap is None else format(stats.hankel_gap, '.3g')}"
            if stats.method == "identification"
            else ""
        )
        text = (
            f"{arguments.fmu} linearised at t = {stats.time:g} ({how}; {stats.evaluations} "
            f"evaluations, {stats.total_fmi_calls} FMI calls)\n\n" + format_text(model)
        )
    if arguments.output is not None:
        head = "" if arguments.format == "json" else output_paths.linearize_text_head()
        output_paths.write_text(arguments.output, head + text + "\n", "-o", output_paths.is_linearize_output)
    else:
        print(text)
    return EXIT_OK


def info_command(arguments) -> int:
    from ..fmu import info

    print(info(arguments.fmu))  # its FMU's warnings said by the command line's warnings_said_once
    return EXIT_OK


def schema_command(arguments) -> int:
    import json

    if arguments.study:
        from ..workflow.study_schema import schema
    else:
        from ..workflow.schema import schema

    print(json.dumps(schema(), indent=2, ensure_ascii=False))
    return EXIT_OK
