"""The JSON Schema of workflow files: the one description of their keys,
types, required keys, allowed values, and what each means.

``fmu-moda schema`` prints it (draft 2020-12); an editor's YAML language
server applies it while a workflow is typed (see the README). Every workflow
is checked against it by the jsonschema library (:func:`check_structure`),
and the first problem in the file is said as fmu-moda says every problem:
``file:line: key: what is wrong; what to do``, with "did you mean" for
misspelt keys and values. Each node's ``title`` is how a message names what
belongs there ("must be a list of components, ..., not a mapping"); where a
bound or a pattern needs more than the generic words, :data:`MESSAGES` has
them.

What a schema cannot say stays in :mod:`fmu_moda.workflow.loader`: the FMUs'
interfaces, the connections and port names, finite numbers, unique
component names and the checks that join two keys.

Study files have a schema of their own (:mod:`fmu_moda.workflow.study_schema`),
whose problems :func:`first_problem` says in the same words.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
from pathlib import Path

from .. import atomic
from ..errors import UserError
from ..moda import controllability, engine_data
from ..moda.frequency_response import METRICS
from .yaml_source import closest, item_line, key_line, kind, node_line, quote, short, yaml_1_1_hint

ALGORITHMS = ("io-moda", "extended-moda")
TRIMS = ("equilibrium", "start")
FROI_UNITS = {"rad/s": 1.0, "hz": 2.0 * math.pi}
MAX_COMPONENTS = 1_000
#: Component names: no dots (they separate component and variable) and no spaces.
COMPONENT_NAME = r"^[A-Za-z_][A-Za-z0-9_\-]*$"
#: The allowed values of the engine's text options.
OPTION_CHOICES = {
    "order": engine_data.ORDERS,
    "sigma": controllability.SIGMA_READINGS,
    "redundancy": controllability.REDUNDANCY_TESTS,
    "cse_change": engine_data.CSE_CHANGES,
    "cse_matching": engine_data.CSE_MATCHINGS,
    "unstable": controllability.UNSTABLE_TREATMENTS,
}
SCHEMA_ID = "urn:fmu-moda:workflow:1"


def _option_descriptions() -> dict[str, str]:
    """Each engine option's description, from the ``Parameters`` section of
    :class:`~fmu_moda.moda.engine_data.Options`' docstring (its one source)."""
    described, name = {}, None
    for line in (engine_data.Options.__doc__ or "").splitlines():
        header = re.match(r"^    (\w+) : ", line)
        if header:
            name = header.group(1)
            described[name] = ""
        elif name and line.startswith("        "):
            described[name] = (described[name] + " " + line.strip()).strip()
        elif line.strip():
            name = None
    return described


def _options() -> dict:
    described = _option_descriptions()
    properties = {"co_check": {"not": {}, "description": "Set by 'algorithm': extended-moda has no c/o check."}}
    for field in dataclasses.fields(engine_data.Options):
        if field.name == "co_check":
            continue
        default = field.default
        if isinstance(default, bool):
            node = {"type": "boolean", "title": "true or false"}
        elif isinstance(default, float):
            node = {"type": "number", "minimum": 0, "title": "a number"}
        else:
            node = {"enum": list(OPTION_CHOICES[field.name])}
        properties[field.name] = {**node, "default": default, "description": described.get(field.name, "")}
    return {
        "type": "object",
        "title": "a mapping of option names to values",
        "additionalProperties": False,
        "properties": properties,
        "description": "How the engine reads the paper; the defaults reproduce the paper's example.",
    }


_PARAMETERS = {
    "type": "object",
    "title": "a mapping of parameter names to values",
    "description": "Values set in the FMU before it is initialised: numbers, booleans, texts, or nested lists "
    "for an FMI 3.0 array.",
    "propertyNames": {"type": "string"},
    "additionalProperties": {
        "type": ["number", "boolean", "string", "array"],
        "title": "a number, boolean, text or list (for an array)",
    },
}

_SIGNAL = {
    "type": "string",
    "title": "'component.variable'",
    "description": "A component's variable, 'component.variable'; an array element 'component.u[1]'.",
}


@functools.cache
def schema() -> dict:
    """The JSON Schema (draft 2020-12) of a workflow file, as a dict."""
    criteria = {
        "type": "object",
        "title": "a mapping with froi, alpha and epsilon",
        "additionalProperties": False,
        "required": ["froi", "alpha", "epsilon"],
        "description": "What to deduce for: the frequency range of interest and the two thresholds of IO-MODA.",
        "properties": {
            "froi": {
                "type": ["number", "object"],
                "title": "a frequency in rad/s, or {value, unit}",
                "exclusiveMinimum": 0,
                "required": ["value"],
                "additionalProperties": False,
                "description": "The frequency range of interest, from 0 to this value: rad/s, or "
                "{value: 15.9, unit: Hz}.",
                "properties": {
                    "value": {"type": "number", "title": "a number", "exclusiveMinimum": 0},
                    "unit": {"type": "string", "title": "rad/s or Hz", "pattern": "^([Rr][Aa][Dd]/[Ss]|[Hh][Zz])$"},
                },
            },
            "alpha": {
                "type": "number",
                "title": "a number",
                "exclusiveMinimum": 0,
                "description": "Stage 2 stops when no critical eigenvalue changes by more than alpha "
                "(relative), e.g. 0.1.",
            },
            "epsilon": {
                "type": ["number", "string"],
                "title": "a number in (0, 1], or auto",
                "exclusiveMinimum": 0,
                "maximum": 1,
                "pattern": "^auto$",
                "description": "A candidate is eliminated when a ratio of its sigma values exceeds "
                "1/epsilon (Eq. 9), e.g. 0.12; auto searches the epsilon of the lowest "
                "system rank that meets max_frf_error.",
            },
            "max_frf_error": {
                "type": "number",
                "title": "a number",
                "minimum": 0,
                "description": "The accuracy epsilon: auto must meet: the largest relative "
                "error of the frequency response over the FROI (measured as "
                "frf_error says), e.g. 0.05.",
            },
            "frf_error": {
                "enum": list(METRICS),
                "title": "a metric of the frequency-response error",
                "default": METRICS[0],
                "description": "How max_frf_error, the --max-frf-error gate and epsilon: auto "
                "measure the error over the FROI: complex, |G_d - G_f| / |G_f| "
                "(magnitude and phase), or magnitude, | |G_d| - |G_f| | / |G_f| "
                "(blind to the phase). The report gives both.",
            },
        },
    }
    variant = {
        "type": ["string", "object"],
        "title": "a mapping with 'fmu' (and 'parameters')",
        "description": "One rank of the component: its FMU, or a mapping with 'fmu' and more.",
        "required": ["fmu"],
        "additionalProperties": False,
        "properties": {
            "fmu": {
                "type": "string",
                "title": "the path of an .fmu, relative to the workflow file",
                "pattern": r"\S",
                "description": "The FMU file (or unzipped folder), relative to the workflow.",
            },
            "parameters": {
                **_PARAMETERS,
                "description": "Values for this variant only; they override the component's.",
            },
            "identify": {
                "type": "boolean",
                "title": "true or false",
                "default": False,
                "description": "Identify a linear model from co-simulation (an FMU without Model Exchange).",
            },
            "step": {
                "type": "number",
                "title": "a number",
                "exclusiveMinimum": 0,
                "description": "With identify: the communication step, in seconds (default: one fmu-moda chooses).",
            },
        },
    }
    component = {
        "type": "object",
        "title": "a mapping with 'name' and 'variants'",
        "required": ["name", "variants"],
        "additionalProperties": False,
        "properties": {
            "name": {
                "type": "string",
                "title": "a component name",
                "pattern": COMPONENT_NAME,
                "description": "Letters, digits, '_' and '-', starting with a letter or '_'.",
            },
            "parameters": {**_PARAMETERS, "description": "Values for every variant that has the parameter."},
            "variants": {
                "type": "array",
                "title": "a list of variants, rank 0 first, each with its fmu",
                "minItems": 1,
                "items": variant,
                "description": "The component's ranks, from rigid (rank 0) to detailed.",
            },
        },
    }
    connection = {
        "type": ["string", "object"],
        "title": "'A.output -> B.input' or a mapping with 'from' and 'to'",
        "required": ["from", "to"],
        "additionalProperties": False,
        "properties": {"from": _SIGNAL, "to": _SIGNAL},
        "description": "A component output drives a component input: 'Tire.v -> Suspension.v_base'.",
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "fmu-moda workflow",
        "description": "Which FMUs make up a system, how they are wired, and what IO-MODA is to deduce.",
        "type": "object",
        "additionalProperties": False,
        "required": ["system", "criteria", "components", "inputs", "outputs"],
        "properties": {
            "system": {
                "type": "string",
                "title": "the system's name",
                "pattern": r"\S",
                "description": "The system's name, used in the report and the SSP.",
            },
            "description": {"type": ["string", "null"], "title": "a text", "description": "Free text."},
            "algorithm": {
                "enum": list(ALGORITHMS),
                "title": "an algorithm",
                "default": "io-moda",
                "description": "io-moda, or extended-moda (no controllability/observability check).",
            },
            "criteria": criteria,
            "options": {**_options(), "type": ["object", "null"]},
            "components": {
                "type": "array",
                "title": "a list of components, each with a name and its variants",
                "minItems": 1,
                "maxItems": MAX_COMPONENTS,
                "items": component,
                "description": "The physical components, in order.",
            },
            "connections": {
                "type": ["array", "null"],
                "title": "a list of 'A.output -> B.input' connections",
                "items": connection,
                "description": "Component output -> component input.",
            },
            "inputs": {
                "type": "object",
                "minProperties": 1,
                "title": "a mapping of system input names to the component inputs they drive",
                "propertyNames": {"type": "string"},
                "additionalProperties": {
                    "type": ["string", "array"],
                    "minItems": 1,
                    "items": _SIGNAL,
                    "title": "a 'component.input', or a list of them",
                },
                "description": "Each system input and the component input(s) it drives.",
            },
            "outputs": {
                "type": "object",
                "minProperties": 1,
                "title": "a mapping of system output names to component outputs",
                "propertyNames": {"type": "string"},
                "additionalProperties": {**_SIGNAL, "title": "one 'component.output'; a system output is one signal"},
                "description": "Each system output and the component output it is.",
            },
            "operating_point": {
                "type": ["object", "null"],
                "title": "a mapping with trim and values",
                "additionalProperties": False,
                "description": "Where the assembled system is linearised: the values of the system inputs and "
                "of the held inputs, and whether each component is linearised at the connected "
                "system's equilibrium.",
                "properties": {
                    "trim": {
                        "enum": list(TRIMS),
                        "title": "a trim",
                        "description": "equilibrium: each candidate's components at the rest of the "
                        "connected system (the default where a component is nonlinear); "
                        "start: each component at its own start values (the default where "
                        "every component is linear).",
                    },
                    "values": {
                        "type": ["object", "null"],
                        "title": "a mapping of inputs to their values",
                        "propertyNames": {"type": "string"},
                        "additionalProperties": {"type": "number", "title": "a number"},
                        "description": "System inputs by name and held component inputs "
                        "('component.input'): gravity, a preload, a steady speed.",
                    },
                },
            },
            "hold": {
                "type": ["array", "null"],
                "items": _SIGNAL,
                "title": "a list of component inputs held at their operating point",
                "description": "Component inputs undriven on purpose.",
            },
        },
    }


# --------------------------------------------------------------------------- the messages

_FROI = "/properties/criteria/properties/froi"
_COMPONENT = "/properties/components/items"
#: Words for a problem beyond the generic ones, by the schema node (a JSON
#: pointer) and the keyword that failed. ``{value}`` is the value as written,
#: ``{quoted}`` and ``{kind}`` as messages quote it ("'big'", "the text 'big'"),
#: ``{count}`` a list's or mapping's length, ``{limit}`` the bound, and
#: ``{missing}`` the key a ``required`` lacks.
MESSAGES = {
    (_FROI, "exclusiveMinimum"): "{value:g} must be greater than 0; the frequency range of interest runs from 0 to "
    "this value",
    (_FROI + "/properties/value", "exclusiveMinimum"): "{value:g} must be greater than 0; the frequency range of "
    "interest runs from 0 to this value",
    (_FROI + "/properties/unit", "pattern"): "unknown unit '{value}'; write rad/s or Hz",
    (
        "/properties/criteria/properties/alpha",
        "exclusiveMinimum",
    ): "{value:g} must be greater than 0 (the largest relative change of the critical eigenvalues still taken as "
    "converged, e.g. 0.1)",
    **{
        (
            "/properties/criteria/properties/epsilon",
            keyword,
        ): "{value:g} must be in (0, 1]: a candidate is eliminated when a ratio of its sigma values exceeds 1/epsilon "
        "(e.g. 0.12), or auto"
        for keyword in ("exclusiveMinimum", "maximum")
    },
    ("/properties/criteria/properties/epsilon", "pattern"): "{quoted} must be a number in (0, 1] (e.g. 0.12), or auto",
    (
        "/properties/criteria/properties/max_frf_error",
        "minimum",
    ): "{value:g} must be at least 0 (a relative error of the frequency response, e.g. 0.05)",
    ("/properties/options/properties/co_check", "not"): "is set by the algorithm; write 'algorithm: extended-moda' "
    "for no c/o check",
    ("/properties/options", "additionalProperties"): "unknown option{closest}; the options are {allowed}",
    ("/properties/components", "minItems"): "the list is empty; list every component with its variants",
    ("/properties/components", "maxItems"): "{count:,} components, more than the {limit:,} fmu-moda deduces "
    "among; split the system",
    (_COMPONENT + "/properties/name", "pattern"): "{quoted} is not a usable component name; use letters, digits, "
    "'_' and '-' only (no dots or spaces), starting with a letter",
    (_COMPONENT + "/properties/variants", "minItems"): "the list is empty; give at least the rank 0 variant",
    (
        _COMPONENT + "/properties/variants/items/properties/step",
        "exclusiveMinimum",
    ): "{value:g} must be more than 0 seconds",
    ("/properties/inputs", "minProperties"): "no system input; name at least one and the component input it drives",
    ("/properties/inputs/additionalProperties", "minItems"): "drives nothing; name the component input(s) it drives",
    ("/properties/outputs", "minProperties"): "no system output; name at least one and the component output it is",
}
#: Keys a message names by the key above them (the value of ``froi: {value, unit}`` is the froi).
_KEY_OF = {"criteria.froi.value": "criteria.froi"}
_RANK = {"additionalProperties": 0, "required": 1}
_BOUNDS = {
    "minimum": "at least",
    "exclusiveMinimum": "greater than",
    "maximum": "at most",
    "exclusiveMaximum": "less than",
}
_JSON_TYPES = {
    "object": "a mapping",
    "array": "a list",
    "string": "a text",
    "number": "a number",
    "boolean": "true or false",
    "null": "empty",
}


def _place(data, path: list) -> tuple[str, int | None, object]:
    """The key (as messages write it), the line and the value at ``path``."""
    key, line, node = "", node_line(data), data
    for depth, step in enumerate(path):
        parent = node
        if isinstance(step, int):
            key += f"[{step}]"
            line = item_line(parent, step) or line
            following = path[depth + 1] if depth + 1 < len(path) else None
            name = node[step].get("name") if isinstance(node[step], dict) else None
            if (
                path[0] == "components"
                and depth == 1
                and following not in (None, "name")
                and isinstance(name, str)
                and re.match(COMPONENT_NAME, name)
            ):
                key += f" ({name})"
        else:
            key = f"{key}.{short(step)}" if key else short(step)
            line = key_line(parent, step) or line
        node = node[step]
    return key, line, node


def _message(error, data, messages: dict, document: str) -> tuple[str, int | None, str]:
    """(key, line, message) of one jsonschema error; ``messages`` as
    :data:`MESSAGES`, ``document`` the name of the file's kind ("workflow")."""
    path = list(error.absolute_path)
    key, line, at_path = _place(data, path)
    pointer = "/" + "/".join(str(step) for step in list(error.absolute_schema_path)[:-1])
    keyword, node, value = error.validator, error.schema, error.instance
    if isinstance(value, float) and not math.isfinite(value):
        return key, line, f"must be a finite number, not {value!r}"
    words = messages.get((pointer, keyword))
    if keyword == "additionalProperties" and isinstance(value, dict):
        allowed = list(node.get("properties", {}))
        extra = next(name for name in value if name not in allowed)
        words = words or "unknown key{closest}; the keys here are {allowed}"
        return (
            f"{key}.{short(extra)}" if key else short(extra),
            key_line(value, extra) or line,
            words.format(closest=closest(extra, allowed), allowed=", ".join(allowed)),
        )
    if keyword == "required":
        missing = next(name for name in node["required"] if name not in value)
        return key or document, line, (words or "the key '{missing}' is missing; add it").format(missing=missing)
    if "propertyNames" in error.absolute_schema_path:  # a key of the mapping at ``path``, not a value
        return key, key_line(at_path, value) or line, f"the name {short(repr(value))} must be a text"
    if words is not None:
        return (
            _KEY_OF.get(key, key) or document,
            line,
            words.format(
                value=value,
                quoted=quote(value),
                kind=kind(value),
                count=len(value) if isinstance(value, (list, dict)) else 0,
                limit=node.get(keyword, 0),
            ),
        )
    what = node.get("title")
    if keyword == "type":
        expected = node["type"] if isinstance(node["type"], list) else [node["type"]]
        what = what or " or ".join(_JSON_TYPES[name] for name in expected)
        list_hint = " (one '- item' per line)" if expected[0] == "array" else ""
        yaml_hint = (
            yaml_1_1_hint(value, "number")
            if {"number", "integer"} & set(expected)
            else yaml_1_1_hint(value, "boolean")
            if "boolean" in expected
            else ""
        )
        return key, line, f"must be {what}{list_hint}, not {kind(value)}{yaml_hint}"
    if keyword == "enum":
        choices = [str(choice) for choice in node["enum"]]
        if what:
            return key, line, f"{kind(value)} is not {what}{closest(value, choices)}; use {' or '.join(choices)}"
        return key, line, f"{kind(value)} is not one of {', '.join(choices)}{closest(value, choices)}"
    if keyword == "pattern":
        return key, line, f"must be {what}, not {kind(value)}"
    if keyword in _BOUNDS:
        return key, line, f"{value:g} must be {_BOUNDS[keyword]} {node[keyword]:g}"
    command = "fmu-moda schema" + ("" if document == "workflow" else f" --{document}")
    return key, line, f"{short(error.message, 120)}; see {command}"


#: Where :func:`check_structure` records the workflows that passed, under the cache folder.
PASSED_FOLDER = "workflows-checked"


def check_structure(data, source: str) -> None:
    """Check a parsed workflow against :func:`schema`.

    A workflow that passed once is not checked again: the digest of its
    canonical JSON, with the schema's and jsonschema's version, is recorded
    in the cache folder (:func:`fmu_moda.cache_folder.cache_root`), which
    spares a warm run jsonschema's import (about 0.08 s). Only passes are
    recorded, and a workflow that JSON does not tell apart from another
    (a key that is not a string, a tuple) is checked every time.

    Parameters
    ----------
    data : mapping
        The workflow as :func:`fmu_moda.workflow.yaml_source.parse_yaml` reads it
        (whose mappings and lists know their lines), or a plain dict.
    source : str
        How the workflow is named in messages.

    Raises
    ------
    UserError
        For the first problem in the file (the lowest line), in one line
        ``source:line: key: what is wrong; what to do``.
    """
    marker = _passed_marker(data)
    if marker is not None and marker.is_file():
        return
    first_problem(schema(), data, source, MESSAGES, "workflow")
    if marker is not None:
        try:
            atomic.write_text(marker, "")
        except OSError:  # a cache that cannot be written: the next run checks again
            pass


def first_problem(document_schema: dict, data, source: str, messages: dict, document: str) -> None:
    """Check ``data`` against ``document_schema`` with jsonschema, and raise
    its first problem as fmu-moda says every problem.

    Parameters
    ----------
    document_schema : dict
        A draft 2020-12 JSON Schema (:func:`schema`, or a study file's).
    data : mapping
        The file as :func:`fmu_moda.workflow.yaml_source.parse_yaml` reads it.
    source : str
        How the file is named in messages.
    messages : dict
        Words beyond the generic ones, as :data:`MESSAGES`.
    document : str
        What the file is ("workflow", "study"): the key named for a problem of the whole file.

    Raises
    ------
    UserError
        For the first problem: an unknown key first (a misspelt key also
        makes one missing), then a missing key, then the rest, each kind in
        the order of the file; in one line ``source:line: key: message``.
    """
    import jsonschema  # here: only a file being loaded needs it

    validator = jsonschema.Draft202012Validator(document_schema)
    said = sorted(
        (
            (_RANK.get(error.validator, 2), *_message(error, data, messages, document))
            for error in validator.iter_errors(data)
        ),
        key=lambda item: (item[0], item[2] or 0, -len(item[1])),
    )
    if said:
        _, key, line, message = said[0]
        raise UserError(f"{source}:{line}: {key}: {message}" if line else f"{source}: {key}: {message}")


def _passed_marker(data) -> Path | None:
    """The file that records that ``data`` passed, or None if JSON cannot
    tell it apart from other data (jsonschema might judge them apart)."""
    if not _plain_json(data):
        return None
    from importlib.metadata import version

    from ..cache_folder import cache_root

    digest = hashlib.sha256(
        "\0".join(
            [_schema_text(), version("jsonschema"), json.dumps(data, sort_keys=True, ensure_ascii=False)]
        ).encode()
    ).hexdigest()
    return cache_root() / PASSED_FOLDER / digest


def _plain_json(value) -> bool:
    """Whether ``value`` is made of dicts with string keys, lists, strings,
    numbers, booleans and None only: what JSON writes one way each."""
    if isinstance(value, dict):
        return all(isinstance(key, str) and _plain_json(item) for key, item in value.items())
    if isinstance(value, list):
        return all(_plain_json(item) for item in value)
    return value is None or isinstance(value, (str, bool, int, float))


@functools.cache
def _schema_text() -> str:
    return json.dumps(schema(), sort_keys=True)
