"""The JSON Schema of study files: the one description of their keys, types,
required keys, allowed values, and what each means.

``fmu-moda schema --study`` prints it (draft 2020-12), and
``workflows/study.schema.json`` is that print, for editors. Every study file
is checked against it by the jsonschema library (:func:`check_structure`)
before anything else, and its first problem said in the words of workflow
files (:func:`fmu_moda.workflow.schema.first_problem`): ``file:line: key:
what is wrong; what to do``; :data:`MESSAGES` has the words beyond the
generic ones.

What a schema cannot say stays in :mod:`fmu_moda.workflow.study_sampling`:
that each varied key names a parameter of the base workflow's components or
a criterion, finite numbers, the number of cases of a grid, and that a Latin
hypercube samples ranges only.
"""

from __future__ import annotations

import functools

from .schema import first_problem
from .study_sampling import CRITERIA, MAX_CASES, SAMPLING_METHODS, SCALES

SCHEMA_ID = "urn:fmu-moda:study:1"

_NUMBER = {"type": "number", "title": "a number"}


@functools.cache
def schema() -> dict:
    """The JSON Schema (draft 2020-12) of a study file, as a dict."""
    path = {"type": "string", "pattern": r"\S"}
    value_range = {
        "type": ["object", "array"],
        "title": "a list of values or a range {from: A, to: B, num: N}",
        "description": "The values to take: a list, or a range of num values from 'from' to 'to'.",
        "minItems": 1,
        "items": _NUMBER,
        "required": ["from", "to", "num"],
        "additionalProperties": False,
        "properties": {
            "from": {**_NUMBER, "description": "The first value of the range."},
            "to": {**_NUMBER, "description": "The last value of the range."},
            "num": {
                "type": "integer",
                "title": "a whole number of values, at least 1",
                "minimum": 1,
                "maximum": MAX_CASES,
                "description": "How many values the range has, its ends included.",
            },
            "scale": {
                "enum": list(SCALES),
                "title": "a scale",
                "default": SCALES[0],
                "description": "linear: evenly spaced values; log: evenly spaced logarithms (positive ends).",
            },
        },
        # A log scale needs positive ends.
        "if": {"required": ["scale"], "properties": {"scale": {"const": "log"}}},
        "then": {
            "properties": {
                "from": {"exclusiveMinimum": 0},
                "to": {"exclusiveMinimum": 0},
            }
        },
    }
    sampling = {
        "type": ["string", "object", "null"],
        "title": "grid or {method: latin-hypercube, samples: N, seed: S}",
        "description": "How the cases are made of the varied values: grid, every combination (the default), or "
        "a Latin hypercube of samples cases within the ranges.",
        "pattern": "^grid$",
        "required": ["method"],
        "additionalProperties": False,
        "properties": {
            "method": {"enum": list(SAMPLING_METHODS), "title": "a sampling method"},
            "samples": {
                "type": "integer",
                "title": "a whole number of cases, at least 1",
                "minimum": 1,
                "maximum": MAX_CASES,
                "description": "With latin-hypercube: the number of cases.",
            },
            "seed": {
                "type": "integer",
                "title": "a whole number, at least 0",
                "minimum": 0,
                "default": 0,
                "description": "With latin-hypercube: the seed of the samples (the same seed, the same cases).",
            },
        },
        # samples for the Latin hypercube; neither samples nor a seed for the grid.
        "if": {"required": ["method"], "properties": {"method": {"const": "latin-hypercube"}}},
        "then": {"required": ["samples"]},
        "else": {"properties": {"samples": {"not": {}}, "seed": {"not": {}}}},
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "fmu-moda study",
        "description": "Many deductions at once (fmu-moda batch): a list of workflows, or one base workflow and "
        "the values to vary.",
        "type": "object",
        "additionalProperties": False,
        "required": ["study"],
        "properties": {
            "study": {**path, "title": "the study's name", "description": "The study's name, used in its outputs."},
            "description": {"type": ["string", "null"], "title": "a text", "description": "Free text."},
            "workflows": {
                "type": "array",
                "title": "a list of workflow files",
                "minItems": 1,
                "items": {**path, "title": "the path of a workflow file"},
                "description": "The workflows to deduce, one case each, relative to the study file.",
            },
            "workflow": {
                **path,
                "title": "the path of the base workflow, relative to the study file",
                "description": "The workflow whose values 'vary' sets, one case per set of values.",
            },
            "vary": {
                "type": "object",
                "title": "a mapping of quantities to their values",
                "minProperties": 1,
                "propertyNames": {"type": "string"},
                "additionalProperties": value_range,
                "description": "The quantities to vary and their values: Component.parameter (every variant "
                "that has it), Component[rank].parameter (one variant), or criteria.name ("
                + ", ".join(CRITERIA)
                + ").",
            },
            "sampling": sampling,
        },
        # Either a list of workflows, which takes no 'vary' nor 'sampling', or
        # one base workflow, which needs 'vary'.
        "oneOf": [{"required": ["workflows"]}, {"required": ["workflow"]}],
        "dependentSchemas": {"workflows": {"properties": {"vary": {"not": {}}, "sampling": {"not": {}}}}},
        "if": {"required": ["workflow"], "not": {"required": ["workflows"]}},
        "then": {"required": ["vary"]},
    }


_VARIED = "/properties/vary/additionalProperties"
_SAMPLING = "/properties/sampling"
_LOG_END = "{value:g} must be greater than 0: a log scale needs positive ends; use scale: linear or positive values"
_NOT_LISTED = "applies to one base 'workflow', not to a list of 'workflows'; remove it or give one 'workflow'"
#: Words for a problem beyond the generic ones, as :data:`fmu_moda.workflow.schema.MESSAGES`.
MESSAGES = {
    ("/", "oneOf"): "give either 'workflows' (a list of workflow files) or 'workflow' (one base workflow, with "
    "'vary'), not both or neither",
    ("/dependentSchemas/workflows/properties/vary", "not"): _NOT_LISTED,
    ("/dependentSchemas/workflows/properties/sampling", "not"): _NOT_LISTED,
    ("/then", "required"): "the key 'vary' is missing; give the quantities to vary, e.g. "
    "'Suspension.k_s: [8000, 16000]'",
    ("/properties/workflows", "minItems"): "the list is empty; list the workflow files to deduce",
    ("/properties/vary", "minProperties"): "is empty; give at least one quantity and its values",
    (_VARIED, "minItems"): "the list of values is empty; give at least one",
    (_VARIED + "/properties/num", "minimum"): "must be a whole number of values, at least 1, not {kind}",
    (_VARIED + "/properties/num", "maximum"): "{value:,} values, more than the {limit:,} cases a study may have; "
    "give at most {limit:,}",
    (_VARIED + "/then/properties/from", "exclusiveMinimum"): _LOG_END,
    (_VARIED + "/then/properties/to", "exclusiveMinimum"): _LOG_END,
    (_SAMPLING, "pattern"): "{kind} is not a sampling; use grid or {{method: latin-hypercube, samples: N, seed: S}}",
    (_SAMPLING + "/properties/samples", "minimum"): "must be a whole number of cases, at least 1, not {kind}",
    (_SAMPLING + "/properties/samples", "maximum"): "{value:,} cases, more than the {limit:,} a study may have",
    (_SAMPLING + "/properties/seed", "minimum"): "must be a whole number, at least 0, not {kind}",
    (_SAMPLING + "/else/properties/samples", "not"): "applies to latin-hypercube; the grid takes every combination",
    (_SAMPLING + "/else/properties/seed", "not"): "applies to latin-hypercube; the grid takes every combination",
}


def check_structure(data, source: str) -> None:
    """Check a parsed study file against :func:`schema`.

    Parameters
    ----------
    data : mapping
        The study as :func:`fmu_moda.workflow.yaml_source.parse_yaml` reads it.
    source : str
        How the study is named in messages.

    Raises
    ------
    UserError
        For the first problem in the file, in one line ``source:line: key: what is wrong; what to do``.
    """
    first_problem(schema(), data, source, MESSAGES, "study")
