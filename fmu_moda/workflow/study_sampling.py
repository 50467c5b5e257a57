"""What a study varies, and the values of its cases: the full grid or a
Latin hypercube.

:func:`read_vary` checks each key of a study's ``vary`` against the base
workflow (a criterion, or a parameter the component's variants set) and
reads its listed values or its range; :func:`read_sampling` makes the
:class:`Quantity` of each and the values of every case, one tuple a case,
after counting them (at most :data:`MAX_CASES`). Both read a study that
passed its schema (:mod:`~fmu_moda.workflow.study_schema`): they check
only what the schema cannot say.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .interfaces import settable_variables
from .spec import WorkflowSpec
from .yaml_source import Validator, closest, key_line, kind, short

SCALES = ("linear", "log")
SAMPLING_METHODS = ("grid", "latin-hypercube")
CRITERIA = ("froi", "alpha", "epsilon", "max_frf_error")
#: The most cases one study may have (a grid grows fast).
MAX_CASES = 100_000


@dataclass(frozen=True)
class Quantity:
    """One varied quantity of a study.

    Attributes
    ----------
    key : str
        As written: ``Component.parameter``, ``Component[rank].parameter`` or
        ``criteria.name``.
    values : tuple of float or str
        The listed values, or those of the range (for the grid).
    low, high : float or None
        The range, where one is given (Latin hypercube samples within it).
    scale : {"linear", "log"}
    """

    key: str
    values: tuple
    low: float | None = None
    high: float | None = None
    scale: str = "linear"


# --------------------------------------------------------------------------- what is varied


def _target(check: Validator, key: str, line, spec: WorkflowSpec) -> tuple[str, str | None, int | None, str]:
    """(kind, component, rank, name) of a varied key; kind is "criteria" or "parameter"."""
    if not isinstance(key, str):
        raise check.error(
            line,
            "vary",
            f"{kind(key)} is not a quantity; write Component.parameter, Component[rank].parameter or criteria.name",
        )
    head, dot, name = key.rpartition(".")
    if not dot or not head or not name:
        raise check.error(
            line,
            f"vary.{short(key)}",
            "is not a quantity; write Component.parameter, Component[rank].parameter or criteria.name",
        )
    if head == "criteria":
        if name not in CRITERIA:
            raise check.error(
                line,
                f"vary.{short(key)}",
                f"unknown criterion{closest(name, CRITERIA)}; the criteria are {', '.join(CRITERIA)}",
            )
        return "criteria", None, None, name
    rank = None
    component_name = head
    if head.endswith("]") and "[" in head:
        component_name, _, written_rank = head[:-1].partition("[")
        if not written_rank.isdigit():
            raise check.error(
                line,
                f"vary.{short(key)}",
                f"'{short(written_rank)}' is not a rank; write {component_name}[1].{name} for rank 1",
            )
        rank = int(written_rank)
    names = [c.name for c in spec.components]
    if component_name not in names:
        raise check.error(
            line,
            f"vary.{short(key)}",
            f"names no component of {spec.source}"
            f"{closest(component_name, names)}; its components are "
            f"{', '.join(names)}",
        )
    component = spec.component(component_name)
    if rank is not None and rank > component.max_rank:
        raise check.error(
            line, f"vary.{short(key)}", f"{component_name} has ranks 0 to {component.max_rank}; give one of them"
        )
    variants = component.variants if rank is None else (component.variants[rank],)
    settable = sorted({p for v in variants for p in settable_variables(v.interface)})
    if name not in settable:
        where = f"{component_name}" + ("" if rank is None else f" rank {rank}")
        raise check.error(
            line,
            f"vary.{short(key)}",
            f"{where} has no parameter '{short(name)}'"
            f"{closest(name, settable)}; its parameters are "
            f"{', '.join(settable) or 'none'}",
        )
    return "parameter", component_name, rank, name


def quantity_unit(key: str, spec: WorkflowSpec) -> str:
    """The unit of a varied quantity's values, as the study writes them.

    Parameters
    ----------
    key : str
        A validated key of ``vary`` (:class:`Quantity`).
    spec : WorkflowSpec
        The base workflow (or a case's).

    Returns
    -------
    str
        A parameter's unit as its FMU declares it (of the first variant
        that has the parameter and declares a unit), the FROI's as the
        workflow writes it (``rad/s`` or ``Hz``), or "" (the other criteria,
        ratios; a parameter without a unit).
    """
    head, _, name = key.rpartition(".")
    if head == "criteria":
        return spec.froi_as_written[1] if name == "froi" else ""
    component_name, _, rank = head.partition("[")
    component = spec.component(component_name)
    variants = (component.variants[int(rank[:-1])],) if rank else component.variants
    for variant in variants:
        variable = settable_variables(variant.interface).get(name)
        if variable is not None and variable.unit:
            return variable.unit
    return ""


@dataclass(frozen=True)
class _Varied:
    """A varied quantity as written, before a range's values are made: its
    key and line, and either the listed values or the range."""

    key: str
    line: int | None
    listed: tuple | None = None
    low: float | None = None
    high: float | None = None
    num: int = 0
    scale: str = "linear"

    @property
    def count(self) -> int:
        return len(self.listed) if self.listed is not None else self.num

    def quantity(self) -> Quantity:
        """The quantity, a range's values made (its ``num`` is checked to be at most :data:`MAX_CASES`)."""
        if self.listed is not None:
            return Quantity(self.key, self.listed)
        spaced = np.geomspace if self.scale == "log" else np.linspace
        return Quantity(
            self.key, tuple(spaced(self.low, self.high, self.num).tolist()), self.low, self.high, self.scale
        )


def read_vary(check: Validator, mapping: dict, spec: WorkflowSpec) -> list[_Varied]:
    """The varied quantities of a study's ``vary``, each key checked against
    the base workflow ``spec`` and each value to be finite."""
    varied = []
    for key, item in mapping.items():
        item_line = key_line(mapping, key)
        _target(check, key, item_line, spec)
        where = f"vary.{short(key)}"
        if isinstance(item, list):
            values = tuple(check.number(v, item_line, where) for v in item)
            varied.append(_Varied(key, item_line, listed=values))
            continue
        low = check.number(item["from"], key_line(item, "from") or item_line, f"{where}.from")
        high = check.number(item["to"], key_line(item, "to") or item_line, f"{where}.to")
        # Counted, not made (at most MAX_CASES, the schema says): a range of 10^9 values would take gigabytes.
        num = int(item["num"])  # a whole number, maybe written 5.0
        varied.append(_Varied(key, item_line, low=low, high=high, num=num, scale=item.get("scale", "linear")))
    return varied


def read_sampling(check: Validator, value, line, varied: list[_Varied]) -> tuple[str, list[Quantity], list[tuple]]:
    """The method, the quantities and the cases' values, one tuple per case.
    The number of cases is checked before any of them is made."""
    if value is None or isinstance(value, str):  # "grid", the schema says
        method, samples, seed = "grid", None, None
    else:
        method, samples, seed = value["method"], value.get("samples"), value.get("seed", 0)
    if method == "grid":
        count = math.prod(v.count for v in varied)
        if count > MAX_CASES:
            counts = " x ".join(f"{v.count:,} of {short(v.key)}" for v in varied)
            raise check.error(
                line,
                "sampling",
                f"the grid has {count:,} cases ({counts}), more than "
                f"{MAX_CASES:,}; vary fewer values or sample with latin-hypercube",
            )
        quantities = [v.quantity() for v in varied]
        return "grid", quantities, list(itertools.product(*(q.values for q in quantities)))
    listed = [v.key for v in varied if v.listed is not None]
    if listed:
        verb = "is" if len(listed) == 1 else "are"
        raise check.error(
            line,
            "sampling",
            f"latin-hypercube samples ranges, and {', '.join(listed)} {verb} "
            "a list; give {from: A, to: B, num: N} ranges",
        )
    from scipy.stats import qmc

    quantities = [v.quantity() for v in varied]
    unit = qmc.LatinHypercube(d=len(quantities), seed=int(seed)).random(int(samples))
    rows = []
    for point in unit:
        row = []
        for q, u in zip(quantities, point):
            if q.scale == "log":
                row.append(float(math.exp(math.log(q.low) + u * (math.log(q.high) - math.log(q.low)))))
            else:
                row.append(float(q.low + u * (q.high - q.low)))
        rows.append(tuple(row))
    return "latin-hypercube", quantities, rows
