"""Workflow files: which FMUs make up a system, how they are wired, and what
to deduce.

A workflow is a YAML file. FMU paths are relative to the workflow file::

    system: quarter car with driver
    algorithm: io-moda                 # or extended-moda (no c/o check)
    criteria:
      froi: 100                        # rad/s; or {value: 15.9, unit: Hz}
      alpha: 0.1
      epsilon: 0.12                    # or auto, with max_frf_error: 0.05
      frf_error: complex               # or magnitude: how the FRF error is measured
    options:                           # optional; the engine's Options
      order: reverse                   # unstable: separate keeps rigid-body modes
    components:                        # in order; variants by rank 0, 1, ...
      - name: Tire
        parameters: {m_us: 47}         # for every variant that has it
        variants:
          - fmu: ../fmus/quarter_car/TireR0.fmu
          - fmu: ../fmus/quarter_car/TireR1.fmu
            parameters: {k_t: 185549}  # this variant only; overrides the above
          - fmu: ../suppliers/TireCS.fmu   # Co-Simulation only: a model identified
            identify: true                 # from its responses, at its default step
      - ...                            # an FMI 3.0 array parameter: a list of rows, A: [[0, 1], [-4, -2]]
    connections:                       # component output -> component input
      - Tire.v -> Suspension.v_base    # an array element: Plant.y[2] -> Ctrl.u[1]
      - {from: Suspension.F_base, to: Tire.F_top}
    inputs:                            # system input -> the inputs it drives
      road_velocity: Tire.v_base       # one, or a list
    outputs:                           # system output -> one component output
      tire_deflection: Tire.deflection
    hold: [Tire.a_base]                # undriven on purpose

:func:`load_workflow` validates the whole file before any FMU is
instantiated: the YAML and its types first, then the interfaces of the FMUs
(read from their model descriptions only, :mod:`~fmu_moda.workflow.interfaces`).
Every problem is a
:class:`~fmu_moda.errors.UserError` of one line, ``file:line: key: what is
wrong; what to do``. A component input that nothing drives and that is not
listed under ``hold`` is held at its operating point; that is a warning
(:class:`WorkflowWarning`, also kept in
:attr:`~fmu_moda.workflow.spec.WorkflowSpec.warnings`), not an error.
"""

from __future__ import annotations

import math
import os
import shlex
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

from ..errors import UserError
from ..moda.engine_data import Criteria, Options
from ..moda.frequency_response import METRICS
from .interfaces import read_interfaces, resolve_component
from .schema import FROI_UNITS, check_structure, schema  # noqa: F401
from .spec import Component, ComponentDraft, Connection, OperatingPoint, VariantDraft, WorkflowSpec
from .yaml_source import MAX_QUOTE, Validator, closest, item_line, key_line, parse_yaml, quote, read_yaml_text, short

ARROW = "->"


class WorkflowWarning(UserWarning):
    """Something about a workflow the user should know that does not stop it."""


# --------------------------------------------------------------------------- the parts of a workflow

# The functions below read what the schema has checked (workflow_schema):
# keys, types, required keys and allowed values are known to be right.


def _parameters(check: Validator, value, line, key) -> tuple[dict, dict]:
    """A mapping of parameter names to values, and the line of each."""
    values, lines = {}, {}
    for name, item in (value or {}).items():
        entry_line = key_line(value, name) or line
        if isinstance(item, float) and not math.isfinite(item):
            raise check.error(entry_line, f"{key}.{name}", f"must be a finite number, not {item!r}")
        values[name] = _plain_list(item) if isinstance(item, list) else item
        lines[name] = entry_line
    return values, lines


def _plain_list(items: list) -> list:
    return [_plain_list(item) if isinstance(item, list) else item for item in items]


def _components(check: Validator, items) -> list[ComponentDraft]:
    drafts, seen = [], {}
    for i, item in enumerate(items):
        name, name_line = item["name"].strip(), key_line(item, "name")
        if name in seen:
            raise check.error(
                name_line,
                f"components[{i}].name",
                f"component '{name}' is already defined at line {seen[name]}; give each component a name of its own",
            )
        seen[name] = name_line
        key = f"components[{i}] ({name})"
        parameters, parameter_lines = _parameters(
            check, item.get("parameters"), key_line(item, "parameters"), f"{key}.parameters"
        )
        variant_items = item["variants"]
        variants = []
        for rank, variant in enumerate(variant_items):
            variant_key, variant_line = f"{key}.variants[{rank}]", item_line(variant_items, rank)
            if isinstance(variant, str):  # shorthand: the FMU path alone
                variant = {"fmu": variant}
            written = variant["fmu"].strip()
            own, own_lines = _parameters(
                check,
                variant.get("parameters"),
                key_line(variant, "parameters") or variant_line,
                f"{variant_key}.parameters",
            )
            identify, step = variant.get("identify", False), variant.get("step")
            if step is not None:
                if not identify:
                    raise check.error(
                        key_line(variant, "step"),
                        f"{variant_key}.step",
                        "is the communication step of an identification; add 'identify: true' or remove it",
                    )
                step = check.number(step, key_line(variant, "step"), f"{variant_key}.step")
            variants.append(
                VariantDraft(
                    rank,
                    Path(os.path.normpath(check.base / written)),
                    written,
                    own,
                    own_lines,
                    variant_key,
                    variant_line,
                    identify,
                    step,
                )
            )
        drafts.append(ComponentDraft(name, parameters, parameter_lines, variants, key, item_line(items, i)))
    return drafts


def _reference(check: Validator, text, line, key, components: Mapping[str, ComponentDraft]) -> tuple[str, str]:
    """Split ``component.variable``, checking that the component exists."""
    text = check.text(text, line, key, "'component.variable'")
    component, dot, variable = text.partition(".")
    component, variable = component.strip(), variable.strip()
    if not dot or not component or not variable:
        raise check.error(line, key, f"{quote(text)} must be 'component.variable', e.g. '{next(iter(components))}.v'")
    if component not in components:
        raise check.error(
            line,
            key,
            f"{quote(text)} names no component {quote(component)}"
            f"{closest(component, components)}; the components are "
            f"{short(', '.join(components), 4 * MAX_QUOTE)}",
        )
    return component, variable


def _connections(check: Validator, items, components) -> list[tuple[tuple, tuple, int | None, str]]:
    connections = []
    for i, item in enumerate(items or []):
        key, entry_line = f"connections[{i}]", item_line(items, i)
        if isinstance(item, str):
            source, arrow, target = item.partition(ARROW)
            if not arrow or ARROW in target:
                raise check.error(entry_line, key, f"{quote(item)} must read 'component.output -> component.input'")
        else:
            source, target = item["from"], item["to"]
            entry_line = key_line(item, "from") or entry_line
        connections.append(
            (
                _reference(check, source, entry_line, key, components),
                _reference(check, target, entry_line, key, components),
                entry_line,
                key,
            )
        )
    return connections


def _inputs(check: Validator, mapping, components) -> dict:
    inputs = {}
    for name, targets in mapping.items():
        key, entry_line = f"inputs.{name}", key_line(mapping, name)
        listed = targets if isinstance(targets, list) else [targets]
        lines = [item_line(targets, k) if isinstance(targets, list) else entry_line for k in range(len(listed))]
        inputs[name] = [(_reference(check, target, at, key, components), at) for target, at in zip(listed, lines)]
    return inputs


def _outputs(check: Validator, mapping, components) -> dict:
    return {
        name: (
            _reference(check, source, key_line(mapping, name), f"outputs.{name}", components),
            key_line(mapping, name),
        )
        for name, source in mapping.items()
    }


def _hold(check: Validator, items, components) -> list:
    return [
        (_reference(check, item, item_line(items, i), f"hold[{i}]", components), item_line(items, i))
        for i, item in enumerate(items or [])
    ]


def read_criteria(check: Validator, mapping) -> tuple[Criteria, tuple, str]:
    """The engine's criteria, the FROI as written, and the metric of the FRF error."""
    froi, froi_line, unit = mapping["froi"], key_line(mapping, "froi"), "rad/s"
    if isinstance(froi, dict):
        unit = "Hz" if froi.get("unit", unit).lower() == "hz" else "rad/s"
        froi_line, froi = key_line(froi, "value") or froi_line, froi["value"]
    froi = check.number(froi, froi_line, "criteria.froi")
    alpha = check.number(mapping["alpha"], key_line(mapping, "alpha"), "criteria.alpha")
    target = None
    if "max_frf_error" in mapping:
        target = check.number(mapping["max_frf_error"], key_line(mapping, "max_frf_error"), "criteria.max_frf_error")
    epsilon = mapping["epsilon"]
    if epsilon == "auto" and target is None:
        raise check.error(
            key_line(mapping, "epsilon"),
            "criteria.epsilon",
            "auto needs the accuracy to meet: add max_frf_error, e.g. max_frf_error: 0.05",
        )
    if epsilon != "auto":
        epsilon = check.number(epsilon, key_line(mapping, "epsilon"), "criteria.epsilon")
    # The schema has checked the metric's value.
    metric = mapping.get("frf_error", METRICS[0])
    return Criteria(froi * FROI_UNITS[unit.lower()], alpha, epsilon, target), (froi, unit), metric


def _options(check: Validator, mapping, line, algorithm: str) -> Options:
    chosen = {}
    for name, item in (mapping or {}).items():
        if isinstance(item, float):
            item = check.number(item, key_line(mapping, name) or line, f"options.{name}")
        chosen[name] = item
    try:
        return Options(co_check=algorithm == "io-moda", **chosen)
    except UserError as problem:  # a check that joins two options (the engine's)
        raise check.error(line, "options", str(problem)) from None


def _operating_point(
    check: Validator, mapping, line, inputs: Mapping, undriven: list, driven: Mapping
) -> OperatingPoint:
    """The operating point: each value sets a system input or an input nothing drives."""
    mapping = mapping or {}
    values, given = {}, mapping.get("values") or {}
    for name, value in given.items():
        key, entry_line = f"operating_point.values.{short(name)}", key_line(given, name) or line
        value = check.number(value, entry_line, key)
        if name not in inputs and name not in undriven:
            if name in driven:
                raise check.error(
                    entry_line,
                    key,
                    f"{name} is driven by {driven[name]}; set that instead, or "
                    "nothing: a connected input takes its source's value",
                )
            known = list(inputs) + list(undriven)
            raise check.error(
                entry_line,
                key,
                f"is neither a system input nor an input nothing drives"
                f"{closest(name, known)}; these are {short(', '.join(known), 240)}",
            )
        values[name] = value
    return OperatingPoint(mapping.get("trim"), values, line)


# --------------------------------------------------------------------------- the wiring against the interfaces

#: What each place that names a signal expects, said when it names the wrong kind.
_ADVICE = {
    "connection": "a connection runs from a component output to a component input; swap its ends",
    "inputs": "a system input drives component inputs",
    "outputs": "a system output is one component output",
    "hold": "only component inputs are held",
}


def _signal(
    check: Validator, reference: tuple[str, str], kind: str, components: Mapping[str, Component], line, key, role: str
) -> str:
    """``component.variable`` after checking that it is an ``kind`` ("input"
    or "output") of the component; ``role`` is a key of :data:`_ADVICE`."""
    name, variable = reference
    component = components[name]
    mine, other = (component.inputs, component.outputs) if kind == "input" else (component.outputs, component.inputs)
    text = f"{name}.{variable}"
    if variable in mine:
        return text
    if variable in other:
        opposite = "output" if kind == "input" else "input"
        raise check.error(line, key, f"{text} is an {opposite} of {name}, not an {kind}; {_ADVICE[role]}")
    raise check.error(
        line,
        key,
        f"{name} has no {kind} '{variable}'{closest(variable, mine)}; its {kind}s are {', '.join(mine) or 'none'}",
    )


# --------------------------------------------------------------------------- loading


def load_workflow(
    workflow: str | os.PathLike | Mapping,
    *,
    base: str | os.PathLike | None = None,
    build: bool = True,
    progress: Callable[[str], None] | None = None,
    source: str | None = None,
) -> WorkflowSpec:
    """Read and validate a workflow, reading FMU interfaces but running no FMU.

    Parameters
    ----------
    workflow : path-like or mapping
        A workflow YAML file, or its content already parsed (a dict).
    base : path-like, optional
        The folder FMU paths are relative to. Default: the workflow file's
        folder (the current folder for a dict).
    build : bool, optional
        Build example FMUs that are missing or stale from the Modelica source
        beside them (:func:`fmu_moda.modelica.library.ensure_fmu`) before
        reading them. Default True, so a fresh clone works.
    progress : callable, optional
        Receives the lines of any FMU build (default: the exporter's logger,
        at INFO; :mod:`fmu_moda.logs`).
    source : str, optional
        How the workflow is named in messages; default its path.

    Returns
    -------
    WorkflowSpec

    Raises
    ------
    UserError
        For the first problem found, in one line ``file:line: key: ...``.

    Warns
    -----
    WorkflowWarning
        For each component input that nothing drives and ``hold`` does not
        list (also in :attr:`WorkflowSpec.warnings`).

    Examples
    --------
    >>> import fmu_moda
    >>> spec = fmu_moda.load_workflow("workflows/quarter_car_tire_deflection.yaml")  # doctest: +SKIP
    >>> [(c.name, len(c.variants)) for c in spec.components]  # doctest: +SKIP
    [('Tire', 2), ('Suspension', 3), ('Seat', 2), ('LowerBody', 2), ('UpperBody', 2)]
    """
    if isinstance(workflow, Mapping):
        label = source or "workflow"
        folder = Path(base) if base is not None else Path.cwd()
        data = workflow
    else:
        path = Path(workflow)
        label = source or os.fspath(workflow)
        folder = Path(base) if base is not None else path.parent
        data = parse_yaml(read_yaml_text(path, label), label)
    check = Validator(label, folder)
    if data is None:
        raise check.error(
            None, "workflow", "the file is empty; write the system, components, inputs, outputs and criteria"
        )
    if isinstance(data, dict) and "study" in data and "system" not in data:
        raise UserError(
            f"{label}: is a study file, not a workflow; run its deductions with "
            f"fmu-moda batch {shlex.quote(label)} -o OUTDIR"
        )
    if not isinstance(data, dict) or not any(key in schema()["properties"] for key in data):
        # Quote nothing: a file that is not a workflow may be anything (a
        # password file parses as one long YAML text, or as a mapping).
        top = (
            "a mapping without any of the workflow's keys"
            if isinstance(data, dict)
            else "a list"
            if isinstance(data, list)
            else "a single value"
        )
        raise UserError(
            f"{label}: is not a YAML workflow (its top level is {top}; a workflow is a mapping of "
            f"the keys {', '.join(schema()['required'])}); give a workflow file (see workflows/ for "
            "examples)"
        )

    # 1. Everything the YAML says, without any FMU: the schema, then what it cannot say.
    check_structure(data, label)

    def at(key):
        return key_line(data, key)

    system, description = data["system"].strip(), (data.get("description") or "").strip()
    for key, text in (("system", system), ("description", description)):
        if not text.isprintable():  # the SSP, the JUnit and the page are XML: no control characters
            raise check.error(
                at(key),
                key,
                "has control characters (a tab, a line break, an escape code); write it as plain text on one line",
            )
    algorithm = data.get("algorithm", "io-moda")
    criteria, froi_as_written, frf_metric = read_criteria(check, data["criteria"])
    options = _options(check, data.get("options"), at("options"), algorithm)
    drafts = _components(check, data["components"])
    by_name = {draft.name: draft for draft in drafts}
    connections = _connections(check, data.get("connections"), by_name)
    inputs = _inputs(check, data["inputs"], by_name)
    outputs = _outputs(check, data["outputs"], by_name)
    hold = _hold(check, data.get("hold"), by_name)

    # 2. The FMUs' interfaces, read from their model descriptions.
    interfaces = read_interfaces(check, drafts, build, progress)
    components = {draft.name: resolve_component(check, draft, interfaces) for draft in drafts}

    # 3. The wiring against the interfaces: each input driven at most once.
    driven: dict[str, str] = {}

    def drive(target: str, by: str, line, key):
        if target in driven:
            raise check.error(
                line, key, f"{target} is already driven by {driven[target]}; drive each component input from one source"
            )
        driven[target] = by

    resolved_connections = []
    for source_ref, target_ref, line, key in connections:
        source_signal = _signal(check, source_ref, "output", components, line, key, "connection")
        target_signal = _signal(check, target_ref, "input", components, line, key, "connection")
        drive(target_signal, f"the connection at line {line}" if line else source_signal, line, key)
        resolved_connections.append(Connection(source_signal, target_signal, line))
    resolved_inputs = {}
    for name, targets in inputs.items():
        signals = []
        for reference, line in targets:
            signal = _signal(check, reference, "input", components, line, f"inputs.{name}", "inputs")
            drive(signal, f"system input {name}", line, f"inputs.{name}")
            signals.append(signal)
        resolved_inputs[name] = tuple(signals)
    resolved_outputs = {
        name: _signal(check, reference, "output", components, line, f"outputs.{name}", "outputs")
        for name, (reference, line) in outputs.items()
    }
    held = []
    for i, (reference, line) in enumerate(hold):
        signal = _signal(check, reference, "input", components, line, f"hold[{i}]", "hold")
        if signal in driven:
            raise check.error(
                line,
                f"hold[{i}]",
                f"{signal} is driven by {driven[signal]}, so it cannot be "
                "held; remove it from hold or from what drives it",
            )
        if signal in held:
            raise check.error(line, f"hold[{i}]", f"{signal} is listed twice; list it once")
        held.append(signal)

    # 4. Undriven inputs are held at their operating point; say so unless meant.
    undriven = []
    for draft, component in zip(drafts, components.values()):
        for variable in component.inputs:
            signal = f"{component.name}.{variable}"
            if signal in driven:
                continue
            undriven.append(signal)
            if signal not in held:
                check.warn(
                    component.line,
                    draft.key,
                    f"input {signal} is driven by nothing, so it is held at its operating point "
                    "(zero perturbation); connect it, or list it under 'hold' if that is meant",
                )
    operating_point = _operating_point(
        check, data.get("operating_point"), at("operating_point"), resolved_inputs, undriven, driven
    )
    for message in check.warnings:
        warnings.warn(message, WorkflowWarning, stacklevel=2)

    return WorkflowSpec(
        source=label,
        system=system,
        description=description,
        components=tuple(components.values()),
        connections=tuple(resolved_connections),
        inputs=resolved_inputs,
        outputs=resolved_outputs,
        hold=tuple(held),
        undriven=tuple(undriven),
        criteria=criteria,
        froi_as_written=froi_as_written,
        algorithm=algorithm,
        options=options,
        warnings=tuple(check.warnings),
        operating_point=operating_point,
        frf_metric=frf_metric,
    )
