"""From a workflow to the deduced model, in one direction:

    workflow -> component linear models -> candidate systems -> IO-MODA result

:func:`deduce_workflow` validates the workflow (building missing example
FMUs), linearises each distinct FMU-with-parameters once about its operating
point, assembles a candidate for each set of component ranks the engine asks
for, and runs the engine. Bad inputs and systems the method does not apply
to (a candidate whose A is not Hurwitz) surface as
:class:`~fmu_moda.errors.UserError`.
"""

from __future__ import annotations

import dataclasses
import logging
import operator
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ..blas_threads import one_thread
from ..errors import UserError
from ..fmu import LinearizationStats, archive, identify, linearize
from ..moda.assembly import Assembler
from ..moda.engine import deduce
from ..moda.engine_data import DeductionResult, Ranks
from ..moda.epsilon_search import search_epsilon
from ..moda.frequency_response import largest_error
from ..moda.linear_model import LinearModel
from ..workflow.loader import load_workflow
from ..workflow.spec import WorkflowSpec
from .operating_point import Trim, component_inputs

#: Progress lines when the caller gives no ``progress`` callback (:mod:`fmu_moda.logs`).
_log = logging.getLogger(__name__)

ALGORITHM_NAMES = {"io-moda": "IO-MODA", "extended-moda": "Extended MODA"}


@dataclass(frozen=True)
class Linearization:
    """One FMU linearised with one set of parameter values.

    Attributes
    ----------
    fmu : pathlib.Path
        The FMU, resolved against the workflow's folder.
    fmu_as_written : str
        The path as the workflow gives it.
    parameters : dict
    model : LinearModel
    stats : LinearizationStats
    variants : tuple of (str, int)
        The (component, rank) pairs this linearisation serves.
    """

    fmu: Path
    fmu_as_written: str
    parameters: dict
    model: LinearModel
    stats: LinearizationStats
    variants: tuple[tuple[str, int], ...]

    def to_dict(self) -> dict:
        """JSON-ready data; like the workflow's, ``fmu`` as written and ``path`` resolved."""
        return {
            "fmu": self.fmu_as_written,
            "path": str(self.fmu),
            "parameters": dict(self.parameters),
            "variants": [{"component": c, "rank": r} for c, r in self.variants],
            "stats": self.stats.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class Deduction:
    """Everything a deduction produced.

    Attributes
    ----------
    spec : WorkflowSpec
        The validated workflow.
    result : DeductionResult
        The engine's result: ranks, trace, counters.
    model : LinearModel
        The deduced model (the candidate of ``result.ranks``).
    full_model : LinearModel
        Every component at its highest rank.
    component_models : dict of str to tuple of LinearModel
        Each component's linear models, indexed by rank.
    linearizations : tuple of Linearization
        Each distinct linearisation, in the order they were done.
    seconds_linearizing, seconds_deducing : float
        Wall time of the linearisations and of the engine (assembly included).
    operating_point : dict
        Where the deduced model's components are linearised
        (:meth:`fmu_moda.pipeline.operating_point.Trim.report`).
    """

    spec: WorkflowSpec
    result: DeductionResult
    model: LinearModel
    full_model: LinearModel
    component_models: dict
    linearizations: tuple[Linearization, ...]
    seconds_linearizing: float
    seconds_deducing: float
    operating_point: dict = dataclasses.field(default_factory=dict)

    @property
    def ranks(self) -> dict:
        """The deduced rank of each component, in the workflow's order."""
        return dict(self.result.ranks)

    def variant(self, component: str):
        """The chosen :class:`~fmu_moda.workflow.spec.Variant` of ``component``."""
        return self.spec.component(component).variants[self.result.ranks[component]]

    def to_dict(self) -> dict:
        """JSON-ready data: the workflow, the result and the linearisations."""
        return {
            "workflow": self.spec.to_dict(),
            "result": self.result.to_dict(),
            "full_model": self.full_model.to_dict(),
            "chosen_fmus": {name: str(self.variant(name).fmu) for name in self.result.ranks},
            "linearizations": [item.to_dict() for item in self.linearizations],
            "seconds_linearizing": self.seconds_linearizing,
            "seconds_deducing": self.seconds_deducing,
        }


def _check_cost(spec: WorkflowSpec, assemble, full_model: LinearModel, report: Callable[[str], None]) -> None:
    """Refuse a deduction whose first iteration alone would take over an
    hour, and announce one that may take over ten minutes (:mod:`fmu_moda.moda.cost`)."""
    from ..moda.cost import REFUSE_SECONDS, WARN_SECONDS, estimate

    max_ranks = [c.max_rank for c in spec.components]
    if not any(max_ranks):
        return
    try:
        rank0_states = len(assemble({c.name: 0 for c in spec.components}).states)
    except UserError:  # a rank 0 system without a rest (a free body): the engine may never need it
        rank0_states = 0  # no lower bound, so nothing is refused for it
    cost = estimate(max_ranks, rank0_states, len(full_model.states))
    if cost.least_seconds > REFUSE_SECONDS:
        raise UserError(
            f"{spec.source}: IO-MODA would need {cost.describe()}; that is beyond what the method can "
            "do here: give fewer components or variants, or deduce subsystems apart"
        )
    if cost.most_seconds > WARN_SECONDS:
        report(f"warning: this deduction may be long: {cost.describe()}")


def linearization_identity(variant, inputs: Mapping | None = None) -> tuple:
    """What makes two variants the same linearisation wherever they are: the
    FMU's content (its SHA-256), the values set, and how it is linearised.
    A batch computes each once, on any machine (:mod:`fmu_moda.batch.run`)."""
    return (archive.content_digest(variant.fmu), _linearization_key(variant, inputs)[1:])


def _linearization_key(variant, inputs: Mapping | None = None) -> tuple:
    """What makes two variants the same linearisation: the FMU file, the
    values set and the input values of the operating point."""
    key = (
        Path(os.path.abspath(variant.fmu)),
        tuple(sorted((name, _hashable(value)) for name, value in variant.parameters.items())),
        variant.identify,
        variant.step,
    )
    return key + (tuple(sorted(inputs.items())),) if inputs else key


def _hashable(value):
    """An array parameter's nested lists as nested tuples."""
    return tuple(_hashable(item) for item in value) if isinstance(value, list) else value


def _plain(value):
    return [_plain(item) for item in value] if isinstance(value, tuple) else value


def linearize_components(
    spec: WorkflowSpec,
    progress: Callable[[str], None] | None = None,
    fmu_timeout: float | None = None,
    known: Mapping[tuple, tuple] | None = None,
) -> tuple[dict, tuple[Linearization, ...]]:
    """Linearise every variant of every component, each distinct
    (FMU, parameter values) once, each FMU given ``fmu_timeout`` seconds.

    ``known`` maps :func:`linearization_identity` to (LinearModel,
    LinearizationStats) computed elsewhere; those are not computed again.

    Returns
    -------
    component_models : dict of str to tuple of LinearModel
        By component, indexed by rank.
    linearizations : tuple of Linearization
    """
    report = progress or _log.info
    served: dict[tuple, list] = {}
    inputs = {component.name: component_inputs(spec, component.name) for component in spec.components}
    for component in spec.components:
        for variant in component.variants:
            served.setdefault(_linearization_key(variant, inputs[component.name]), []).append((component.name, variant))
    done: dict[tuple, Linearization] = {}
    for number, (key, users) in enumerate(served.items(), start=1):
        path, parameters = users[0][1].fmu, {name: _plain(value) for name, value in key[1]}
        values = inputs[users[0][0]]
        given = known.get(linearization_identity(users[0][1], values)) if known else None
        if given is not None:
            model, stats = given
        elif users[0][1].identify:
            model, stats = identify(path, parameters, values, step=users[0][1].step, timeout=fmu_timeout)
        else:
            model, stats = linearize(path, parameters, values, timeout=fmu_timeout)
        done[key] = Linearization(
            path,
            users[0][1].fmu_as_written,
            parameters,
            model,
            stats,
            tuple((name, variant.rank) for name, variant in users),
        )
        names = ", ".join(f"{name} rank {variant.rank}" for name, variant in users)
        how = (
            "computed for the batch"
            if given is not None
            else f"from the {stats.cache} cache"
            if stats.cache
            else f"{stats.seconds:.2f} s"
        )
        report(
            f"[{number}/{len(served)}] linearised {path.name} for {names}: {len(model.states)} states, "
            f"{stats.method}, {how}"
        )
    models = {
        component.name: tuple(done[_linearization_key(v, inputs[component.name])].model for v in component.variants)
        for component in spec.components
    }
    return models, tuple(done.values())


def candidate_assembler(spec: WorkflowSpec, component_models: Mapping[str, tuple], trim: Trim | None = None):
    """``assemble(ranks, baseline=None) -> LinearModel`` for the engine,
    memoised by ranks; with ``trim``, each candidate's components at its
    operating point. A candidate is an update of its baseline's assembly
    (:class:`~fmu_moda.moda.assembly.Assembler`)."""
    assembler = Assembler(spec.interconnection())
    names = tuple(c.name for c in spec.components)
    variants = [component_models[name] for name in names]
    assembled: dict[tuple, tuple[LinearModel, dict]] = {}  # ranks -> the system and its components

    def key_of(ranks: Mapping[str, int]) -> tuple:
        # The engine's candidates carry their ranks as a tuple already.
        return ranks.key if isinstance(ranks, Ranks) and ranks.names == names else tuple(ranks[n] for n in names)

    def parts(ranks: Mapping[str, int], key: tuple) -> dict:
        return trim.models(ranks) if trim is not None else dict(zip(names, map(operator.getitem, variants, key)))

    def assemble(ranks: Mapping[str, int], baseline: Mapping[str, int] | None = None) -> LinearModel:
        key = key_of(ranks)
        if key not in assembled:
            near = None
            if baseline is not None:
                baseline_key = key_of(baseline)
                known = assembled.get(baseline_key)
                # A baseline not yet assembled whose variants need trimming
                # would cost an equilibrium of its own: assemble from scratch.
                near = (
                    known[1]
                    if known is not None
                    else parts(baseline, baseline_key)
                    if trim is None or not trim.needs_equilibrium(baseline)
                    else None
                )
            components = parts(ranks, key)
            assembled[key] = (
                assembler.connect(components, name=f"{spec.system} ranks {' '.join(map(str, key))}", baseline=near),
                components,
            )
        return assembled[key][0]

    assemble.assembler = assembler  # its counters, for the benchmarks
    return assemble


@one_thread
def deduce_workflow(
    workflow: str | os.PathLike | Mapping | WorkflowSpec,
    progress: Callable[[str], None] | None = None,
    *,
    base: str | os.PathLike | None = None,
    fmu_timeout: float | None = None,
    epsilon: float | str | None = None,
    max_frf_error: float | None = None,
    known: Mapping[tuple, tuple] | None = None,
) -> Deduction:
    """Deduce the proper input-output model of a workflow's system.

    Parameters
    ----------
    workflow : path-like, mapping or WorkflowSpec
        A workflow file, its parsed content, or an already validated spec.
    progress : callable, optional
        Receives one line per step (FMU builds, linearisations, the
        deduction); default: this module's logger, at INFO (:mod:`fmu_moda.logs`).
    base : path-like, optional
        For a path or mapping: the folder FMU paths are relative to
        (default the workflow file's folder, or the current folder).
    fmu_timeout : float, optional
        Seconds each FMU may take to be linearised (default 300); vendor
        code runs in a child process (:mod:`fmu_moda.fmu.isolation`).
    epsilon : float or "auto", optional
        Overrides the workflow's ``criteria.epsilon``.
    max_frf_error : float, optional
        Overrides the workflow's ``criteria.max_frf_error`` (the target of
        ``epsilon: auto``).
    known : mapping, optional
        Linearisations already computed (see :func:`linearize_components`).

    Returns
    -------
    Deduction

    Raises
    ------
    UserError
        For an invalid workflow or FMU, a singular algebraic loop, or a
        candidate that is not Hurwitz (:class:`~fmu_moda.moda.spectrum.NotHurwitz`).

    Notes
    -----
    It computes with one BLAS thread, as the command does, and gives the
    caller's setting back when it returns (:mod:`fmu_moda.blas_threads`).

    Examples
    --------
    >>> import fmu_moda
    >>> deduction = fmu_moda.deduce_workflow("workflows/quarter_car_tire_deflection.yaml")  # doctest: +SKIP
    >>> deduction.ranks  # doctest: +SKIP
    {'Tire': 1, 'Suspension': 1, 'Seat': 0, 'LowerBody': 0, 'UpperBody': 0}
    >>> len(deduction.model.states)  # doctest: +SKIP
    4
    >>> statespace = deduction.model.to_statespace()  # python-control, states named  # doctest: +SKIP
    """
    report = progress or _log.info
    # The FMU host starts on its first call: a warm run (every linearisation
    # cached) needs none, and its start-up would take a core from this one.
    spec = workflow if isinstance(workflow, WorkflowSpec) else load_workflow(workflow, base=base, progress=report)
    if epsilon is not None or max_frf_error is not None:
        criteria = dataclasses.replace(
            spec.criteria,
            epsilon=spec.criteria.epsilon if epsilon is None else epsilon,
            max_frf_error=spec.criteria.max_frf_error if max_frf_error is None else max_frf_error,
        )
        spec = dataclasses.replace(spec, criteria=criteria)

    start = time.perf_counter()
    component_models, linearizations = linearize_components(spec, report, fmu_timeout, known)
    seconds_linearizing = time.perf_counter() - start

    trim = Trim(spec, component_models, linearizations, fmu_timeout, report)
    assemble = candidate_assembler(spec, component_models, trim)
    report(
        f"deducing with {ALGORITHM_NAMES[spec.algorithm]} ({spec.options.order} order): "
        f"{len(spec.components)} components, FROI {spec.criteria.froi:g} rad/s, "
        f"alpha {spec.criteria.alpha:g}, epsilon {spec.criteria.epsilon}"
    )
    start = time.perf_counter()
    full_model = assemble({c.name: c.max_rank for c in spec.components})
    _check_cost(spec, assemble, full_model, report)
    if spec.criteria.automatic:
        report(
            f"searching epsilon for a frequency-response error ({spec.frf_metric}) of at most "
            f"{spec.criteria.max_frf_error:g}"
        )
        result = search_epsilon(
            spec.component_variants(),
            assemble,
            spec.criteria,
            lambda model: largest_error(full_model, model, spec.criteria.froi, spec.frf_metric),
            spec.options,
        )
        search = result.epsilon_search
        report(
            f"searched {len(search.rows)} intervals of epsilon: "
            + (f"epsilon {result.criteria.epsilon:.4g} meets it" if search.met else "none meets it")
        )
    else:
        result = deduce(spec.component_variants(), assemble, spec.criteria, spec.options)
    seconds_deducing = time.perf_counter() - start
    counters = result.counters
    report(
        f"deduced ranks {' '.join(f'{name}={rank}' for name, rank in result.ranks.items())} "
        f"(system rank {result.system_rank}, {len(result.model.states)} states) from "
        f"{counters.candidates_assembled} candidates, {counters.balanced_realizations} balanced "
        f"realizations, in {seconds_deducing:.2f} s"
    )
    return Deduction(
        spec=spec,
        result=result,
        model=result.model,
        full_model=full_model,
        component_models=component_models,
        linearizations=linearizations,
        seconds_linearizing=seconds_linearizing,
        seconds_deducing=seconds_deducing,
        operating_point=trim.report(result.ranks),
    )
