"""Study files: many deductions at once, over workflows or parameter values.

A study is a YAML file that names its cases in one of three ways::

    study: stiffness study                   # a name for the outputs
    workflows: [a.yaml, b.yaml]              # 1. a list of workflows

    study: seat and suspension stiffness
    workflow: quarter_car_head_acceleration.yaml   # 2. one base workflow ...
    vary:                                    # ... and the values to vary
      Suspension.k_s: {from: 8000, to: 32000, num: 5, scale: log}
      Seat.k_e: [35000, 70000, 140000]       # a list of values
      Suspension[2].k_b: [4.0e5, 8.0e5]      # one variant's parameter (rank 2)
      criteria.froi: [50, 100]               # a criterion: froi, alpha, epsilon, max_frf_error
    sampling: grid                           # 3. the full grid (default), or
    # sampling: {method: latin-hypercube, samples: 20, seed: 1}   # over the ranges

Paths are relative to the study file. :func:`load_study` validates the whole
study, and every case's workflow, before any FMU runs: first against the
study schema (:mod:`~fmu_moda.workflow.study_schema`, with jsonschema), then
what the schema cannot say; each problem is one line ``file:line: key: what
is wrong; what to do``, as for workflow files.

What is varied and how it is sampled is in
:mod:`~fmu_moda.workflow.study_sampling`; the cases, and their ids, in
:mod:`~fmu_moda.workflow.study_cases`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from .loader import load_workflow
from .study_cases import Case, CaseBuilder, listed_cases, plain
from .study_sampling import Quantity, quantity_unit, read_sampling, read_vary
from .study_schema import check_structure, schema
from .yaml_source import Validator, key_line, parse_yaml, read_yaml_text


@dataclass(frozen=True)
class Study:
    """A validated study.

    Attributes
    ----------
    source : str
        The study file, as messages name it.
    name : str
    description : str
    quantities : tuple of Quantity
        The varied quantities, in the file's order (none for a list of workflows).
    sampling : str
        "grid", "latin-hypercube" or "workflows".
    cases : tuple of Case
    """

    source: str
    name: str
    description: str
    quantities: tuple[Quantity, ...]
    sampling: str
    cases: tuple[Case, ...]

    def component_names(self) -> list[str]:
        """Every case's components' names, each once, in the order they first appear."""
        cases = self.cases[:1] if self.quantities else self.cases  # a base workflow's cases share them
        return list(dict.fromkeys(c.name for case in cases for c in case.spec.components))

    def units(self) -> dict[str, str]:
        """Each varied quantity's unit by key, "" where it has none
        (:func:`~fmu_moda.workflow.study_sampling.quantity_unit`)."""
        return {q.key: quantity_unit(q.key, self.cases[0].spec) for q in self.quantities}

    def to_dict(self) -> dict:
        """JSON-ready data: the study as validated (the cases by id and values)."""
        return {
            "source": self.source,
            "study": self.name,
            "description": self.description,
            "sampling": self.sampling,
            "quantities": [
                {"key": q.key, "values": list(q.values), "low": q.low, "high": q.high, "scale": q.scale}
                for q in self.quantities
            ],
            "cases": [{"id": c.id, "number": c.number, "values": c.values, "workflow": c.source} for c in self.cases],
        }


def load_study(path: str | os.PathLike, *, build: bool = True) -> Study:
    """Read and validate a study file and every case's workflow, running no FMU.

    Parameters
    ----------
    path : path-like
        The study YAML file.
    build : bool, optional
        Build example FMUs that are missing or stale (as :func:`load_workflow`).

    Returns
    -------
    Study

    Raises
    ------
    UserError
        For the first problem, in one line ``file:line: key: ...``.

    Examples
    --------
    >>> import fmu_moda
    >>> study = fmu_moda.load_study("workflows/quarter_car_stiffness_study.yaml")  # doctest: +SKIP
    >>> study.name, len(study.cases)  # doctest: +SKIP
    ('head acceleration over the suspension and seat stiffness', 25)
    """
    path = Path(path)
    label = os.fspath(path)
    data = parse_yaml(read_yaml_text(path, label), label)
    check = Validator(label, path.parent)
    if not isinstance(data, dict) or not any(key in schema()["properties"] for key in data):
        raise UserError(
            f"{label}: is not a study file (a mapping with 'study' and either 'workflows', or "
            "'workflow' and 'vary'); see workflows/ for an example"
        )
    check_structure(data, label)  # then what the schema cannot say

    name, description = data["study"].strip(), data.get("description") or ""
    if "workflows" in data:
        cases = listed_cases(check, data["workflows"], build)
        return Study(label, name, description, (), "workflows", tuple(cases))
    workflow_path = check.base / data["workflow"].strip()
    base_text = read_yaml_text(workflow_path, os.fspath(workflow_path))
    base_data = parse_yaml(base_text, os.fspath(workflow_path))
    base_spec = load_workflow(workflow_path, build=build)
    varied = read_vary(check, data["vary"], base_spec)
    sampling, quantities, rows = read_sampling(check, data.get("sampling"), key_line(data, "sampling"), varied)
    builder = CaseBuilder(label, plain(base_data), base_spec, quantities, workflow_path.parent)
    cases = builder.cases(rows)
    return Study(label, name, description, tuple(quantities), sampling, tuple(cases))
