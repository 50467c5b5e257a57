"""Where a workflow's system is linearised: its operating point.

``operating_point: {trim, values}`` in a workflow sets the system inputs and
the held inputs (gravity enters as a parameter, a payload or a steady speed
as a held input) and says where each component is linearised:

- ``trim: start``: each component at its own start values, the inputs that
  system inputs drive or that are held at their set values (fmu-moda's
  behaviour before trimming);
- ``trim: equilibrium``: each candidate's components where the connected
  system rests (:func:`fmu_moda.moda.equilibrium.solve_equilibrium`), each
  component's inputs the outputs of its neighbours there. The default where
  a component is nonlinear.

A variant is *linear* (affine: its Jacobians the same everywhere) if its
linearisation at a probe point well away from its start equals the one at
the start, to :data:`AFFINE_TOLERANCE`. A variant that cannot be linearised
there (an identified model; states that cannot be set as start values, such
as an FMI 3.0 array's) is taken as linear, with a warning. A linear variant is never linearised
again: at any point its derivatives and outputs follow from its start
linearisation, without an FMU call. A nonlinear one is linearised at each
point the equilibrium's Newton iterations visit, through
:func:`fmu_moda.fmu.linearize` (cached by the point), its states set as
start values.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ..fmu import linearize
from ..moda.engine_data import Ranks
from ..moda.equilibrium import Equilibrium, Evaluation, Start, solve_equilibrium
from ..moda.linear_model import LinearModel
from ..moda.wiring import Interconnection

#: Relative difference of two linearisations below which a variant is linear.
AFFINE_TOLERANCE = 1e-6
#: The probe point: each state and input moved by this, relative to max(1, |value|).
PROBE_STEP = 0.1


def component_inputs(spec, component: str) -> dict[str, float]:
    """The input values of ``component`` that the operating point sets:
    those its system inputs drive, and its held inputs."""
    values = spec.operating_point.values
    chosen = {}
    for name, targets in spec.inputs.items():
        if name in values:
            for target in targets:
                owner, _, signal = target.partition(".")
                if owner == component:
                    chosen[signal] = values[name]
    for key, value in values.items():
        owner, dot, signal = key.partition(".")
        if dot and owner == component:
            chosen[signal] = value
    return chosen


def _matrices(model: LinearModel) -> np.ndarray:
    return np.block([[model.A, model.B], [model.C, model.D]]) if model.A.size or model.D.size else np.zeros((0, 0))


@dataclass
class _Variant:
    """One variant as the trim sees it: where it starts and what it is."""

    component: str
    rank: int
    fmu: object
    parameters: dict
    start: Start
    model: LinearModel  # at the start
    derivatives: np.ndarray  # at the start
    outputs: np.ndarray
    linear: bool

    def evaluate(self, x: np.ndarray, u: np.ndarray, timeout: float | None) -> Evaluation:
        if self.linear:  # affine: exact from the start linearisation, no FMU call
            dx, du = x - self.start.state_values, u - self.start.input_values
            m = self.model
            return Evaluation(self.derivatives + m.A @ dx + m.B @ du, self.outputs + m.C @ dx + m.D @ du, m)
        model, stats = linearize(
            self.fmu,
            {**self.parameters, **dict(zip(self.start.states, map(float, x)))},
            dict(zip(self.start.inputs, map(float, u))),
            timeout=timeout,
        )
        taken = np.asarray(stats.state_values, dtype=float)
        if not np.allclose(taken, x, rtol=1e-9, atol=1e-12 * (1 + np.abs(x).max(initial=0))):
            raise UserError(
                f"{self.fmu}: its states did not take the values set as their start values (set "
                f"{list(x)}, read {list(taken)}); fmu-moda cannot trim it: use trim: start"
            )
        return Evaluation(np.asarray(stats.derivative_values, float), np.asarray(stats.output_values, float), model)


class Trim:
    """The operating point of every candidate of a workflow.

    Parameters
    ----------
    spec : WorkflowSpec
    component_models : mapping
        By component, each rank's model at its start.
    linearizations : sequence of Linearization
        Their statistics (the start points).
    fmu_timeout : float, optional
    progress : callable, optional
    """

    def __init__(
        self,
        spec,
        component_models: Mapping[str, tuple],
        linearizations,
        fmu_timeout: float | None = None,
        progress: Callable[[str], None] | None = None,
    ):
        self.spec, self.timeout = spec, fmu_timeout
        self.interconnection: Interconnection = spec.interconnection()
        stats_of = {variant: item.stats for item in linearizations for variant in item.variants}
        self.variants: dict[tuple[str, int], _Variant] = {}
        for component in spec.components:
            for variant in component.variants:
                model, stats = component_models[component.name][variant.rank], stats_of[component.name, variant.rank]
                start = Start(
                    tuple(model.states),
                    tuple(model.inputs),
                    tuple(model.outputs),
                    np.asarray(stats.state_values, float),
                    np.asarray(stats.input_values, float),
                )
                self.variants[component.name, variant.rank] = _Variant(
                    component.name,
                    variant.rank,
                    variant.fmu,
                    dict(variant.parameters),
                    start,
                    model,
                    np.asarray(stats.derivative_values, float),
                    np.asarray(stats.output_values, float),
                    linear=True,
                )
        asked = spec.operating_point.trim
        self.untrimmable: dict[tuple[str, int], str] = {}
        if asked != "start":
            for key, variant in self.variants.items():
                if spec.component(variant.component).variants[variant.rank].identify:
                    self.untrimmable[key] = "an identified model has no other point"
                    continue
                try:
                    variant.linear = self._probe(variant)
                except UserError as problem:
                    self.untrimmable[key] = str(problem)
        self.nonlinear = [key for key, variant in self.variants.items() if not variant.linear]
        self.trim = asked or ("equilibrium" if self.nonlinear else "start")
        if progress and self.nonlinear:
            progress(
                f"nonlinear variants (their linearisation depends on the operating point): "
                f"{', '.join(f'{c} rank {r}' for c, r in self.nonlinear)}; trim: {self.trim}"
            )
        if progress and self.untrimmable and self.trim == "equilibrium":
            for (component, rank), reason in self.untrimmable.items():
                progress(
                    f"fmu-moda: warning: {component} rank {rank} cannot be linearised away from its start "
                    f"({reason}); it is taken as linear at the equilibrium"
                )
        self._equilibria: dict[tuple, Equilibrium] = {}
        self.evaluations = 0
        # Every candidate's components at the start, when none is trimmed:
        # by position and rank, for the engine's candidates (ranks as tuples).
        self._names = tuple(c.name for c in spec.components)
        self._start_models = [
            {variant.rank: self.variants[c.name, variant.rank].model for variant in c.variants} for c in spec.components
        ]
        self._trims = self.trim != "start" and bool(self.nonlinear)

    def _probe(self, variant: _Variant) -> bool:
        """Whether ``variant`` is affine: linearised again at a probe point.
        Raises UserError where the FMU cannot be linearised there."""
        start = variant.start

        def signs(n, seed):
            return np.where(np.random.default_rng(seed).random(n) < 0.5, -1.0, 1.0)

        x = start.state_values + PROBE_STEP * np.maximum(1, np.abs(start.state_values)) * signs(len(start.states), 1)
        u = start.input_values + PROBE_STEP * np.maximum(1, np.abs(start.input_values)) * signs(len(start.inputs), 2)
        at_probe = _Variant(**{**variant.__dict__, "linear": False}).evaluate(x, u, self.timeout).model
        here, there = _matrices(variant.model), _matrices(at_probe)
        return bool(np.abs(here - there).max(initial=0) <= AFFINE_TOLERANCE * (np.abs(here).max(initial=0) + 1e-300))

    def _key(self, ranks: Mapping[str, int]) -> tuple:
        if isinstance(ranks, Ranks) and ranks.names == self._names:  # the engine's candidates
            return ranks.key
        return tuple(ranks[name] for name in self._names)

    def equilibrium(self, ranks: Mapping[str, int]) -> Equilibrium:
        """The equilibrium of the candidate with ``ranks``."""
        key = self._key(ranks)
        if key not in self._equilibria:
            chosen = {c.name: self.variants[c.name, ranks[c.name]] for c in self.spec.components}
            starts = {name: variant.start for name, variant in chosen.items()}

            def evaluate(name, x, u):
                self.evaluations += not chosen[name].linear
                return chosen[name].evaluate(x, u, self.timeout)

            try:
                self._equilibria[key] = solve_equilibrium(
                    starts, evaluate, self.interconnection, self.spec.operating_point.values
                )
            except UserError as problem:
                label = " ".join(map(str, key))
                raise UserError(
                    f"{self.spec.source}: operating_point: the candidate with ranks {label}: {problem}"
                ) from None
        return self._equilibria[key]

    def needs_equilibrium(self, ranks: Mapping[str, int]) -> bool:
        """Whether the candidate with ``ranks`` has nonlinear variants to trim."""
        return self._trims and not all(self.variants[c.name, ranks[c.name]].linear for c in self.spec.components)

    def models(self, ranks: Mapping[str, int]) -> dict[str, LinearModel]:
        """Each component's model of the candidate with ``ranks``, at its operating point."""
        if not self._trims:  # every candidate at its start
            return dict(zip(self._names, map(operator.getitem, self._start_models, self._key(ranks))))
        chosen = {c.name: self.variants[c.name, ranks[c.name]] for c in self.spec.components}
        if not self.needs_equilibrium(ranks):
            return {name: variant.model for name, variant in chosen.items()}
        found = self.equilibrium(ranks)
        return {name: variant.model if variant.linear else found.models[name] for name, variant in chosen.items()}

    def report(self, ranks: Mapping[str, int]) -> dict:
        """The operating point of the candidate with ``ranks``, for ``deduction.json``."""
        chosen = {c.name: self.variants[c.name, ranks[c.name]] for c in self.spec.components}
        starts = {name: variant.start for name, variant in chosen.items()}
        if self.trim == "equilibrium":
            components = self.equilibrium(ranks).to_dict(starts)
        else:

            def named(names, values):
                return {n: float(v) for n, v in zip(names, values)}

            components = {
                name: {
                    "states": named(v.start.states, v.start.state_values),
                    "inputs": named(v.start.inputs, v.start.input_values),
                    "outputs": named(v.start.outputs, v.outputs),
                }
                for name, v in chosen.items()
            }
        return {
            "trim": self.trim,
            "values": dict(self.spec.operating_point.values),
            "nonlinear": [f"{c} rank {r}" for c, r in self.nonlinear],
            "untrimmable": {f"{c} rank {r}": reason for (c, r), reason in self.untrimmable.items()},
            "equilibrium_evaluations": self.evaluations,
            "components": components,
        }
