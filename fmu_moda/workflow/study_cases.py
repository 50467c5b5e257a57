"""The cases of a study: each a workflow to deduce, its id, and its spec.

A study's cases are those of a list of workflows, one case each, or those of
one base workflow with one set of varied values each (:class:`CaseBuilder`,
which validates the base once, not each case as a file of its own).

Each :class:`Case` has an id: a hash of everything its result depends on
(the case's workflow content, the content of every FMU it names, and the
fmu-moda version), so that a batch that is run again knows which cases are
done.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..fmu import archive
from ..version import __version__
from .interfaces import settable_variables
from .loader import load_workflow, read_criteria
from .spec import WorkflowSpec
from .study_sampling import Quantity
from .yaml_source import Validator, parse_yaml, read_yaml_text

#: The length of a case id, in hex digits of its SHA-256.
ID_DIGITS = 16
#: What a case id hashes is written as ``json.dumps(record, sort_keys=True, default=str)``.
_CANONICAL = json.JSONEncoder(sort_keys=True, default=str)


@dataclass(frozen=True)
class Case:
    """One deduction of a study.

    Attributes
    ----------
    id : str
        :data:`ID_DIGITS` hex digits of the hash of the case's inputs.
    number : int
        Its place in the study, from 0.
    values : dict of str to value
        The varied quantities' values (empty for a list of workflows).
    workflow : dict
        The case's workflow, as parsed from YAML, with the values set.
    base : pathlib.Path
        The folder its FMU paths are relative to.
    source : str
        How messages name it.
    spec : WorkflowSpec
        The case's validated workflow.
    fmus : dict of str to str
        Resolved FMU path -> SHA-256 of its content.

    A case of a base workflow makes its ``workflow`` and ``spec`` when they
    are asked for, from the base and its values (a study of 100,000 cases
    holds 100,000 ids and values, not 100,000 workflows).
    """

    id: str
    number: int
    values: dict
    base: Path
    source: str
    fmus: dict = field(repr=False, compare=False)
    #: (workflow, spec), or a callable that makes them.
    made: object = field(repr=False, compare=False)

    @property
    def workflow(self) -> dict:
        return (self.made() if callable(self.made) else self.made)[0]

    @property
    def spec(self) -> WorkflowSpec:
        return (self.made() if callable(self.made) else self.made)[1]


# --------------------------------------------------------------------------- the cases of a list of workflows


def listed_cases(check: Validator, items: list[str], build: bool) -> list[Case]:
    """The cases of a study's ``workflows`` (checked by the study schema): one per workflow file."""
    cases = []
    for number, written in enumerate(items):
        path = check.base / written.strip()
        data = parse_yaml(read_yaml_text(path, os.fspath(path)), os.fspath(path))
        cases.append(_case(number, {}, plain(data), path.parent, os.fspath(path), build))
    return cases


def _case(number: int, values: dict, workflow: dict, base: Path, source: str, build: bool) -> Case:
    spec = load_workflow(workflow, base=base, build=build, source=source)
    fmus = {str(v.fmu): archive.content_digest(v.fmu) for c in spec.components for v in c.variants}
    record = {"workflow": workflow, "fmus": sorted(fmus.values()), "version": __version__}
    digest = hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode("utf-8")).hexdigest()
    return Case(digest[:ID_DIGITS], number, values, base, source, fmus, (workflow, spec))


def plain(value):
    """YAML data with line numbers as plain dicts and lists (picklable, hashable as JSON)."""
    if isinstance(value, dict):
        return {key: plain(item) for key, item in value.items()}
    if isinstance(value, list):
        return [plain(item) for item in value]
    return value


def _describe(values: tuple) -> str:
    return ", ".join(f"{value:g}" if isinstance(value, float) else str(value) for value in values)


# --------------------------------------------------------------------------- the cases of a base workflow

#: The FMI types a varied value may be set on without validating each case's
#: whole workflow again: scalar floats (any finite number fits them).
_PLAIN_TYPES = ("Real", "Float64", "Float32")


class CaseBuilder:
    """The cases of one base workflow, each its values set.

    Validating each case's workflow as a file of its own took 24 ms a case
    (26 s for 1,000; cProfile: 15 ms the check for stale example FMUs, 3 ms
    reading the FMUs' interfaces, 2 ms the schema, 0.6 ms the FMUs' digests).
    The cases differ from the base workflow only in the varied values, and
    the base is validated once. What a value can make wrong is then checked
    per case: a float parameter that sizes nothing takes any finite number
    (what ``vary`` reads), and the criteria are checked as
    :class:`~fmu_moda.moda.engine_data.Criteria`; a case whose criteria that refuses
    is validated whole, for the workflow's own message. The first case is
    also validated whole, and its spec compared with the one made here.
    Each case's spec is then the base's with the values set, made when it
    is asked for. Where a varied parameter is anything else (an integer, an
    array, a structural parameter), every case's workflow is validated
    whole, as before, only without the FMU build check.
    """

    def __init__(self, label: str, base: dict, spec: WorkflowSpec, quantities: list[Quantity], folder: Path):
        self.label, self.base, self.spec, self.quantities, self.folder = label, base, spec, quantities, folder
        self.keys = [q.key for q in quantities]
        self.fmus = _digests(spec)
        self.digests = sorted(self.fmus.values())
        # Per quantity: None for a criterion, else (component index, the ranks it sets, name).
        self.targets = []
        self.plain = True
        names = [c.name for c in spec.components]
        for quantity in quantities:
            head, _, name = quantity.key.rpartition(".")
            if head == "criteria":
                self.targets.append(None)
                continue
            component_name, _, rank = head.partition("[")
            index = names.index(component_name)
            component = spec.components[index]
            ranks = (
                [int(rank[:-1])]
                if rank
                else [v.rank for v in component.variants if name in settable_variables(v.interface)]
            )
            self.targets.append((index, ranks, name))
            for r in ranks:
                interface = component.variants[r].interface
                variable = settable_variables(interface)[name]
                sizes = {d for v in interface.variables for d in v.dimensions if isinstance(d, str)}
                if (
                    variable.type not in _PLAIN_TYPES
                    or variable.dimensions
                    or name in sizes
                    or variable.causality == "structuralParameter"
                ):
                    self.plain = False
        self.touched = sorted({t[0] for t in self.targets if t is not None})
        self.criteria = any(t is None for t in self.targets)
        self.spliced, self.parts = True, None
        self.criteria_checked: dict[tuple, bool] = {}

    def cases(self, rows: list[tuple]) -> list[Case]:
        cases = []
        for number, values in enumerate(rows):
            source = f"{self.label}: case {number} ({_describe(values)})"
            workflow = self.workflow(values)
            if self.plain and number == 0:
                if not self.agrees(self.patched(workflow, values, source), self.whole(workflow, source)):
                    self.plain = False  # not what the workflow's loader makes: validate each case whole
            if self.plain and self.criteria_fit(workflow, values, source):
                made = functools.partial(self.make, values, source)
                fmus = self.fmus
            else:  # validated whole: a study that needs it, or a case of criteria Criteria refuses
                spec = self.whole(workflow, source)
                made, fmus = (workflow, spec), _digests(spec)
            digest = hashlib.sha256(self.record_text(workflow, check=number == 0).encode("utf-8")).hexdigest()
            cases.append(
                Case(digest[:ID_DIGITS], number, dict(zip(self.keys, values)), self.folder, source, fmus, made)
            )
        return cases

    def record_text(self, workflow: dict, check: bool = False) -> str:
        """The JSON text a case id is the hash of (as :func:`_case` writes it),
        from the texts of the base's parts that the values leave as they are.
        With ``check``, compared with the whole text (once a study); where they
        differ, the whole text is written for every case."""
        whole = (
            json.dumps(
                {"workflow": workflow, "fmus": self.digests, "version": __version__}, sort_keys=True, default=str
            )
            if check or not self.spliced
            else None
        )
        if not self.spliced:
            return whole

        text = _CANONICAL.encode
        if self.parts is None:  # the base's untouched parts, written once
            components = self.base["components"]
            self.parts = (
                {
                    key: text(value)
                    for key, value in self.base.items()
                    if key not in ("components", "criteria") or key == "criteria" and not self.criteria
                },
                [None if index in self.touched else text(c) for index, c in enumerate(components)],
                f'{{"fmus": {text(self.digests)}, "version": {text(__version__)}, "workflow": ',
            )
            self.key_texts = {key: text(key) for key in self.base}
        parts, components, head = self.parts
        items = []
        for key in sorted(workflow):
            if key in parts:
                written = parts[key]
            elif key == "components":
                written = (
                    "["
                    + ", ".join(
                        mine if mine is not None else text(workflow[key][index])
                        for index, mine in enumerate(components)
                    )
                    + "]"
                )
            else:
                written = text(workflow[key])
            items.append(f"{self.key_texts.get(key) or text(key)}: {written}")
        spliced = head + "{" + ", ".join(items) + "}}"
        if check and spliced != whole:
            self.spliced = False
            return whole
        return spliced

    def make(self, values: tuple, source: str) -> tuple[dict, WorkflowSpec]:
        workflow = self.workflow(values)
        return workflow, self.patched(workflow, values, source)

    def workflow(self, values: tuple) -> dict:
        """The base workflow with the values set: the parts they change copied, the rest shared."""
        workflow = dict(self.base)
        if self.criteria:
            workflow["criteria"] = plain(self.base["criteria"])
        if self.touched:
            workflow["components"] = list(self.base["components"])
            for index in self.touched:
                workflow["components"][index] = _component_copy(self.base["components"][index])
        return _with_values(workflow, self.spec, self.quantities, values, copy_first=False)

    def whole(self, workflow: dict, source: str) -> WorkflowSpec:
        return load_workflow(workflow, base=self.folder, build=False, source=source)

    def criteria_fit(self, workflow: dict, values: tuple, source: str) -> bool:
        """Whether the case's criteria are good, if any are varied."""
        if not self.criteria:
            return True
        criteria = workflow["criteria"]
        key = tuple(value for target, value in zip(self.targets, values) if target is None)
        if key not in self.criteria_checked:
            try:
                read_criteria(Validator(source, self.folder), criteria)
                self.criteria_checked[key] = True
            except UserError:
                self.criteria_checked[key] = False
        return self.criteria_checked[key]

    def patched(self, workflow: dict, values: tuple, source: str) -> WorkflowSpec:
        """The base spec with the values set, without validating the whole workflow again."""
        changes = {}
        for target, value in zip(self.targets, values):
            if target is not None:
                index, ranks, name = target
                for rank in ranks:
                    changes.setdefault(index, {}).setdefault(rank, {})[name] = value
        components = list(self.spec.components)
        for index, by_rank in changes.items():
            component = components[index]
            variants = tuple(
                _replace(v, parameters={**v.parameters, **by_rank[v.rank]}) if v.rank in by_rank else v
                for v in component.variants
            )
            components[index] = _replace(component, variants=variants)
        criteria, froi_as_written = self.spec.criteria, self.spec.froi_as_written
        if self.criteria:
            criteria, froi_as_written, _ = read_criteria(Validator(source, self.folder), workflow["criteria"])
        warnings = tuple(w.replace(self.spec.source, source, 1) for w in self.spec.warnings)
        return _replace(
            self.spec,
            source=source,
            components=tuple(components),
            criteria=criteria,
            froi_as_written=froi_as_written,
            warnings=warnings,
        )

    @staticmethod
    def agrees(mine: WorkflowSpec, theirs: WorkflowSpec) -> bool:
        """Whether a patched spec has the values the workflow's loader gives."""

        def values(spec):
            return (
                [[dict(v.parameters) for v in c.variants] for c in spec.components],
                [(c.name, c.inputs, c.outputs) for c in spec.components],
                spec.criteria,
                spec.froi_as_written,
                spec.frf_metric,
                spec.options,
                spec.undriven,
            )

        return values(mine) == values(theirs)


def _replace(instance, **changes):
    """A copy of a frozen dataclass instance with ``changes`` (that runs no
    ``__post_init__``: for Variant, Component and WorkflowSpec, which have
    none); ten times faster than :func:`dataclasses.replace`."""
    copied = object.__new__(type(instance))
    copied.__dict__.update(instance.__dict__)
    copied.__dict__.update(changes)
    return copied


def _component_copy(component: dict) -> dict:
    """A copy of a workflow's component that :func:`_with_values` may change:
    its mappings copied down to the parameters, their values shared."""
    component = dict(component)
    if isinstance(component.get("parameters"), dict):
        component["parameters"] = dict(component["parameters"])
    component["variants"] = [
        (dict(v, parameters=dict(v["parameters"])) if isinstance(v.get("parameters"), dict) else dict(v))
        if isinstance(v, dict)
        else v
        for v in component["variants"]
    ]
    return component


def _digests(spec: WorkflowSpec) -> dict:
    return {str(v.fmu): archive.content_digest(v.fmu) for c in spec.components for v in c.variants}


def _with_values(
    workflow: dict, spec: WorkflowSpec, quantities: list[Quantity], values: tuple, *, copy_first: bool = True
) -> dict:
    """The base workflow with one case's values set (in a copy, unless
    ``copy_first`` is false: then the parts it changes are the caller's)."""
    if copy_first:
        workflow = copy.deepcopy(workflow)
    names = [c.name for c in spec.components]
    for quantity, value in zip(quantities, values):
        head, _, name = quantity.key.rpartition(".")
        if head == "criteria":
            criteria = workflow["criteria"]
            if name == "froi" and isinstance(criteria.get("froi"), dict):
                criteria["froi"] = {**criteria["froi"], "value": value}  # in its unit as written
            else:
                criteria[name] = value
            continue
        component_name, _, rank = head.partition("[")
        index = names.index(component_name)
        component = workflow["components"][index]
        if rank:
            variants = component["variants"]
            variant = variants[int(rank[:-1])]
            if isinstance(variant, str):
                variant = variants[int(rank[:-1])] = {"fmu": variant}
            variant.setdefault("parameters", {})[name] = value
        else:
            component.setdefault("parameters", {})
            component["parameters"] = {**(component["parameters"] or {}), name: value}
            # A variant's own value would override the component's: the varied one wins.
            for variant in component["variants"]:
                if isinstance(variant, dict) and name in (variant.get("parameters") or {}):
                    variant["parameters"][name] = value
    return workflow
