"""The IO-MODA engine: deduce a proper input-output model from component variants.

IO-MODA (Walker, Stein & Ulsoy 2000, Section 3.2) works on candidate system
models, each made of one variant (rank) of every component:

Stage 1 (critical system eigenvalues, Section 3.2.1). Start from the rank 0
baseline. Each iteration builds the candidates that raise one component's
rank by one, eliminates those that fail the controllability/observability
(c/o) check (Eq. 3-9), and selects the remaining candidate of smallest
spectral radius ρ (Eq. 10-11). The stage ends when the selected ρ exceeds the
frequency range of interest (FROI) or no candidate remains (Eq. 12).

Stage 2 (convergence, Section 3.2.2). Candidates are built the same way;
the one that moves the critical system eigenvalues (CSEs) most becomes the
baseline, until no candidate moves them by α or more (Eq. 13-15).

Extended MODA (Ferris et al.) is the same without the c/o check.

This module knows state space only. The caller supplies
``assemble(ranks) -> LinearModel`` and memoises or linearises as it likes.
Where the paper can be read more than one way, :class:`Options` names the
reading; the defaults are the readings that reproduce the paper's example.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .controllability import (REDUNDANCY_TESTS, SIGMA_READINGS, COCheck, NotHurwitz,
                              check_controllability_observability, require_hurwitz)
from .errors import UserError
from .linear_model import LinearModel

ORDERS = ("forward", "reverse")
CSE_CHANGES = ("relative", "absolute")
CSE_MATCHINGS = ("assignment", "nearest")


@dataclass(frozen=True)
class ComponentVariants:
    """A component and the highest rank among its variants (ranks 0 … max_rank)."""

    name: str
    max_rank: int


@dataclass(frozen=True)
class Criteria:
    """The user's tolerances.

    Parameters
    ----------
    froi : float
        Frequency range of interest, rad/s (Eq. 11).
    alpha : float
        Convergence tolerance of the critical system eigenvalues (Eq. 15).
    epsilon : float
        Separation tolerance of the c/o check: a candidate is eliminated if
        any σ_k/σ_(k+1) > 1/ε (Eq. 9).
    """

    froi: float
    alpha: float
    epsilon: float

    def __post_init__(self):
        for name in ("froi", "alpha", "epsilon"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise UserError(f"criteria: {name} = {value!r} must be a positive number")
        if self.epsilon > 1:
            raise UserError(f"criteria: epsilon = {self.epsilon!r} must be at most 1 (Eq. 9 compares "
                            "sigma ratios, which are at least 1, with 1/epsilon)")


@dataclass(frozen=True)
class Options:
    """How the engine reads the paper. Defaults reproduce the paper's example.

    Parameters
    ----------
    co_check : bool
        Apply the c/o check in stage 1 (IO-MODA). False gives Extended MODA.
    order : {"forward", "reverse"}
        ``"forward"``: c/o-check every candidate, then the smallest ρ among
        those passing (Section 3.2.3). ``"reverse"`` (Section 5): ρ of every
        candidate, then the c/o check in increasing ρ; the first passing is
        selected. Same result, fewer balanced realizations.
    sigma : {"hankel", "sqrt_hankel"}
        Reading 1: σ of Eq. 9 are the Hankel singular values (the diagonal of
        the balanced gramian), or their square roots as Eq. 8 typesets them.
    normalise : bool
        Reading 2: normalise the columns of B and rows of C before balancing
        (Eq. 4).
    redundancy : {"basis_free", "gramian_rank"}
        Reading 3: how exactly redundant (completely uncontrollable or
        unobservable) candidates are found; see
        :func:`~fmu_moda.controllability.check_controllability_observability`.
    redundancy_rtol : float
        Hankel singular values below this fraction of the largest are zero.
    zero_atol : float
        Columns of B and rows of C of at most this norm are zero.
    keep_crossing_candidate : bool
        Reading 4: the stage 1 candidate whose ρ crosses the FROI still
        becomes the baseline and brings the eigenvalue pair just outside the
        FROI into the CSEs.
    cse_change : {"relative", "absolute"}
        Reading 5: ΔCSE_k = |λ - CSE_k| / |CSE_k| (relative), or Eq. 13 as
        typeset (absolute, in rad/s).
    cse_matching : {"assignment", "nearest"}
        Reading 5: match candidate eigenvalues to the CSEs by an optimal
        one-to-one assignment, or each CSE to its nearest eigenvalue.
    update_cses : bool
        Reading 5: after each stage 2 step the CSEs become the eigenvalues
        they were matched to.
    stage2_co_check : bool
        Reading 5: apply the c/o check in stage 2 too (default: not).
    """

    co_check: bool = True
    order: str = "forward"
    sigma: str = "hankel"
    normalise: bool = True
    redundancy: str = "basis_free"
    redundancy_rtol: float = 1e-12
    zero_atol: float = 0.0
    keep_crossing_candidate: bool = True
    cse_change: str = "relative"
    cse_matching: str = "assignment"
    update_cses: bool = True
    stage2_co_check: bool = False

    def __post_init__(self):
        for name, allowed in (("order", ORDERS), ("sigma", SIGMA_READINGS), ("redundancy", REDUNDANCY_TESTS),
                              ("cse_change", CSE_CHANGES), ("cse_matching", CSE_MATCHINGS)):
            if getattr(self, name) not in allowed:
                raise UserError(f"options: {name} = {getattr(self, name)!r} must be one of {', '.join(allowed)}")


def _complex_list(values) -> list:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(values, dtype=complex)]


def _floats(values) -> list:
    return [float(v) if np.isfinite(v) else "inf" for v in np.asarray(values, dtype=float)]


@dataclass
class CandidateTrace:
    """What happened to one candidate model.

    Attributes
    ----------
    component : str
        The component whose rank this candidate raises.
    ranks : dict of str to int
        The candidate's component ranks.
    sigma, ratios : ndarray or None
        σ values and adjacent ratios of the c/o check; None if not checked.
    passed : bool or None
        Outcome of the c/o check; None if not checked.
    reason : str
        Why it passed, was eliminated, or was not checked.
    rho : float or None
        Spectral radius (Eq. 10); None if not computed.
    eigenvalues : ndarray or None
        Its eigenvalues, if computed.
    delta_cse : float or None
        Stage 2: the largest change of a CSE (Eq. 14).
    chosen : bool
        True if it became the next baseline.
    """

    component: str
    ranks: dict
    sigma: np.ndarray | None = None
    ratios: np.ndarray | None = None
    passed: bool | None = None
    reason: str = "not checked"
    rho: float | None = None
    eigenvalues: np.ndarray | None = None
    delta_cse: float | None = None
    chosen: bool = False

    def to_dict(self) -> dict:
        return {"component": self.component, "ranks": dict(self.ranks),
                "sigma": None if self.sigma is None else _floats(self.sigma),
                "ratios": None if self.ratios is None else _floats(self.ratios),
                "passed": self.passed, "reason": self.reason, "rho": self.rho,
                "eigenvalues": None if self.eigenvalues is None else _complex_list(self.eigenvalues),
                "delta_cse": self.delta_cse, "chosen": self.chosen}


@dataclass
class IterationTrace:
    """One iteration i of stage 1 or 2.

    Attributes
    ----------
    stage : int
        1 (critical system eigenvalues) or 2 (convergence).
    iteration : int
        i, counted from 1 within the stage.
    baseline : dict of str to int
        Component ranks of the baseline the candidates grow from.
    candidates : list of CandidateTrace
    chosen : str or None
        Component of the chosen candidate, None if none became the baseline.
    outcome : str
        What the iteration decided, in one line.
    critical_eigenvalues : ndarray
        Stage 2: the CSEs the candidates were compared with.
    """

    stage: int
    iteration: int
    baseline: dict
    candidates: list = field(default_factory=list)
    chosen: str | None = None
    outcome: str = ""
    critical_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))

    def to_dict(self) -> dict:
        return {"stage": self.stage, "iteration": self.iteration, "baseline": dict(self.baseline),
                "candidates": [candidate.to_dict() for candidate in self.candidates],
                "chosen": self.chosen, "outcome": self.outcome,
                "critical_eigenvalues": _complex_list(self.critical_eigenvalues)}


@dataclass
class Counters:
    """Work done. Times are wall-clock seconds.

    Attributes
    ----------
    candidates_assembled : int
        Calls of ``assemble`` (once per distinct candidate).
    co_checks : int
        Candidates put through the c/o check.
    balanced_realizations : int
        Of those, the ones that needed the balanced realization (the
        Lyapunov solves); a zero input column or output row is decided
        without it.
    eigendecompositions : int
        Eigenvalue computations for ρ and ΔCSE.
    """

    candidates_assembled: int = 0
    co_checks: int = 0
    balanced_realizations: int = 0
    eigendecompositions: int = 0
    seconds_assembling: float = 0.0
    seconds_balancing: float = 0.0
    seconds_eigenvalues: float = 0.0
    seconds_stage1: float = 0.0
    seconds_stage2: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class DeductionResult:
    """The deduced proper model and how it was found.

    Attributes
    ----------
    ranks : dict of str to int
        Final component ranks.
    model : LinearModel
        The deduced model (states named by the assembler).
    critical_eigenvalues : ndarray of complex
        The CSEs at the end (the converged ones).
    stage1_ranks : dict of str to int
        The baseline at the end of stage 1.
    trace : list of IterationTrace
        Every iteration of both stages.
    counters : Counters
    criteria : Criteria
    options : Options
    """

    ranks: dict
    model: LinearModel
    critical_eigenvalues: np.ndarray
    stage1_ranks: dict
    trace: list
    counters: Counters
    criteria: Criteria
    options: Options

    @property
    def system_rank(self) -> int:
        """Sum of the component ranks."""
        return sum(self.ranks.values())

    def to_dict(self) -> dict:
        """JSON-ready data; complex numbers as [re, im]."""
        return {"ranks": dict(self.ranks), "system_rank": self.system_rank,
                "stage1_ranks": dict(self.stage1_ranks),
                "critical_eigenvalues": _complex_list(self.critical_eigenvalues),
                "model": self.model.to_dict(),
                "criteria": asdict(self.criteria), "options": asdict(self.options),
                "counters": self.counters.to_dict(),
                "trace": [iteration.to_dict() for iteration in self.trace]}


def critical_eigenvalues(eigenvalues: np.ndarray, froi: float) -> np.ndarray:
    """The CSEs of a baseline (Section 3.2.1 and reading 4).

    Its eigenvalues within the FROI, plus the pair just outside: the two
    smallest in modulus beyond the FROI (two real ones, for an overdamped
    mode), completed by the conjugate of a complex one whose partner was not
    among the two, so the set stays closed under conjugation.
    """
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    inside = eigenvalues[np.abs(eigenvalues) <= froi]
    outside = eigenvalues[np.abs(eigenvalues) > froi]
    outside = outside[np.argsort(np.abs(outside), kind="stable")]
    chosen = list(range(min(2, outside.size)))
    for k in list(chosen):
        if outside[k].imag != 0:
            partner = int(np.argmin(np.abs(outside - np.conj(outside[k]))))
            if partner not in chosen:
                chosen.append(partner)
    return np.concatenate([inside, outside[sorted(chosen)]])


def cse_change(cses: np.ndarray, eigenvalues: np.ndarray, change: str = "relative",
               matching: str = "assignment") -> tuple[float, np.ndarray]:
    """ΔCSE of a candidate (Eq. 13-14) and the eigenvalues matched to the CSEs.

    Parameters
    ----------
    cses : ndarray of complex
        The critical system eigenvalues of the baseline.
    eigenvalues : ndarray of complex
        The candidate's eigenvalues (at least as many).
    change : {"relative", "absolute"}
        |λ - CSE| / |CSE| or |λ - CSE|.
    matching : {"assignment", "nearest"}
        One-to-one optimal assignment minimising the total change, or each
        CSE to its nearest eigenvalue.

    Returns
    -------
    delta : float
        max over the CSEs of the change (0 if there are no CSEs).
    matched : ndarray of complex
        The eigenvalue matched to each CSE.
    """
    cses = np.asarray(cses, dtype=complex)
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    if cses.size == 0:
        return 0.0, cses
    cost = np.abs(eigenvalues[None, :] - cses[:, None])
    if change == "relative":
        cost = cost / np.abs(cses)[:, None]
    if matching == "assignment":
        rows, columns = linear_sum_assignment(cost)
        order = np.argsort(rows)
        rows, columns = rows[order], columns[order]
    else:
        rows, columns = np.arange(cses.size), cost.argmin(axis=1)
    return float(cost[rows, columns].max()), eigenvalues[columns]


class _Candidates:
    """Memoised candidate models, eigenvalues and c/o checks, with counters."""

    def __init__(self, assemble, criteria: Criteria, options: Options, counters: Counters):
        self.assemble = assemble
        self.criteria, self.options, self.counters = criteria, options, counters
        self.models: dict[tuple, LinearModel] = {}
        self.spectra: dict[tuple, np.ndarray] = {}

    def label(self, ranks: Mapping[str, int]) -> str:
        return "candidate with ranks " + ", ".join(f"{name}={ranks[name]}" for name in ranks)

    def model(self, ranks: Mapping[str, int]) -> LinearModel:
        key = tuple(ranks.values())
        if key not in self.models:
            start = time.perf_counter()
            model = self.assemble(dict(ranks))
            self.counters.seconds_assembling += time.perf_counter() - start
            self.counters.candidates_assembled += 1
            if not isinstance(model, LinearModel):
                raise TypeError(f"assemble({dict(ranks)}) returned {type(model).__name__}, not a LinearModel")
            self.models[key] = model
        return self.models[key]

    def eigenvalues(self, ranks: Mapping[str, int]) -> np.ndarray:
        key = tuple(ranks.values())
        if key not in self.spectra:
            A = self.model(ranks).A
            start = time.perf_counter()
            values = np.linalg.eigvals(A) if A.size else np.zeros(0, dtype=complex)
            self.counters.seconds_eigenvalues += time.perf_counter() - start
            self.counters.eigendecompositions += 1
            try:
                require_hurwitz(values)  # Eq. 1: A must be Hurwitz
            except NotHurwitz as error:
                raise NotHurwitz(self.label(ranks), error.eigenvalues) from None
            self.spectra[key] = values
        return self.spectra[key]

    def check(self, candidate: CandidateTrace) -> bool:
        """Run the c/o check (Eq. 3-9) on a candidate and record it."""
        model = self.model(candidate.ranks)
        options = self.options
        start = time.perf_counter()
        try:
            outcome: COCheck = check_controllability_observability(
                model, self.criteria.epsilon, sigma=options.sigma, normalise=options.normalise,
                redundancy=options.redundancy, redundancy_rtol=options.redundancy_rtol,
                zero_atol=options.zero_atol)
        except NotHurwitz as error:  # name the candidate only when needed
            raise NotHurwitz(self.label(candidate.ranks), error.eigenvalues) from None
        self.counters.co_checks += 1
        if outcome.balanced:
            self.counters.seconds_balancing += time.perf_counter() - start
            self.counters.balanced_realizations += 1
        candidate.sigma, candidate.ratios = outcome.sigma, outcome.ratios
        candidate.passed, candidate.reason = outcome.passed, outcome.reason
        return outcome.passed

    def spectral_radius(self, candidate: CandidateTrace) -> float:
        """ρ of a candidate (Eq. 10), recorded with its eigenvalues."""
        values = self.eigenvalues(candidate.ranks)
        candidate.eigenvalues = values
        candidate.rho = float(np.abs(values).max()) if values.size else 0.0
        return candidate.rho


def _grow(components: Sequence[ComponentVariants], baseline: Mapping[str, int]) -> list[CandidateTrace]:
    """The candidates of one iteration: each raises one component's rank by one."""
    grown = []
    for component in components:
        if baseline[component.name] < component.max_rank:
            ranks = dict(baseline)
            ranks[component.name] += 1
            grown.append(CandidateTrace(component.name, ranks))
    return grown


def _stage1_select(candidates: list[CandidateTrace], engine: _Candidates) -> CandidateTrace | None:
    """Steps 4-8 of stage 1: the c/o check and the smallest spectral radius."""
    options = engine.options
    if not options.co_check:  # Extended MODA
        for candidate in candidates:
            candidate.reason = "no c/o check (Extended MODA)"
            engine.spectral_radius(candidate)
        return min(candidates, key=lambda c: c.rho)
    if options.order == "forward":
        passing = [candidate for candidate in candidates if engine.check(candidate)]
        for candidate in passing:
            engine.spectral_radius(candidate)
        return min(passing, key=lambda c: c.rho) if passing else None
    # Reverse order (Section 5): ρ of all, then the c/o check in increasing ρ.
    for candidate in candidates:
        engine.spectral_radius(candidate)
    for candidate in sorted(candidates, key=lambda c: c.rho):
        if engine.check(candidate):
            return candidate
    return None


def _validate(components: Sequence[ComponentVariants]) -> None:
    names = [component.name for component in components]
    if not names:
        raise UserError("components: the system has no components; list at least one with its maximum rank")
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise UserError(f"components: {', '.join(duplicates)} listed more than once; give each component once")
    for component in components:
        if not isinstance(component.max_rank, (int, np.integer)) or component.max_rank < 0:
            raise UserError(f"component {component.name}: max_rank = {component.max_rank!r} must be an "
                            "integer of at least 0")


def deduce(components: Sequence[ComponentVariants], assemble: Callable[[Mapping[str, int]], LinearModel],
           criteria: Criteria, options: Options = Options()) -> DeductionResult:
    """Deduce the proper input-output model (IO-MODA, or Extended MODA).

    Parameters
    ----------
    components : sequence of ComponentVariants
        The components, in the order their ranks are reported and candidates
        are tried (ties in ρ or ΔCSE go to the earlier component).
    assemble : callable
        ``assemble(ranks) -> LinearModel``: the candidate system whose
        component ``name`` uses its variant of rank ``ranks[name]``. Called
        once per distinct candidate; it may be expensive.
    criteria : Criteria
        FROI, α and ε.
    options : Options, optional
        Readings of the paper and the check order.

    Returns
    -------
    DeductionResult

    Raises
    ------
    NotHurwitz
        If a candidate's A is not Hurwitz (Eq. 1): the method does not apply.
    UserError
        For invalid components or criteria.
    """
    _validate(components)
    counters = Counters()
    engine = _Candidates(assemble, criteria, options, counters)
    trace: list[IterationTrace] = []
    baseline = {component.name: 0 for component in components}
    baseline_eigenvalues = np.zeros(0, dtype=complex)

    # Stage 1: find the critical system eigenvalues (Section 3.2.1, steps 1-9).
    start = time.perf_counter()
    i = 0
    while True:
        i += 1
        iteration = IterationTrace(1, i, dict(baseline), _grow(components, baseline))
        trace.append(iteration)
        if not iteration.candidates:
            iteration.outcome = "every component is at its maximum rank: stage 1 ends"
            break
        selected = _stage1_select(iteration.candidates, engine)
        if selected is None:  # Eq. 12
            iteration.outcome = "no candidate passes the c/o check: stage 1 ends"
            break
        crosses = selected.rho > criteria.froi  # Eq. 11
        if crosses and not options.keep_crossing_candidate:
            iteration.outcome = (f"{selected.component} has the smallest rho {selected.rho:.6g} > FROI "
                                 f"{criteria.froi:g}; it is not kept: stage 1 ends")
            break
        selected.chosen, iteration.chosen = True, selected.component
        baseline, baseline_eigenvalues = dict(selected.ranks), selected.eigenvalues
        if crosses:
            iteration.outcome = (f"selected {selected.component}: rho {selected.rho:.6g} > FROI "
                                 f"{criteria.froi:g}, kept as the baseline: stage 1 ends")
            break
        iteration.outcome = f"selected {selected.component}: rho {selected.rho:.6g} <= FROI {criteria.froi:g}"
    stage1_ranks = dict(baseline)
    counters.seconds_stage1 = time.perf_counter() - start

    # Stage 2: converge the critical system eigenvalues (Section 3.2.2).
    start = time.perf_counter()
    cses = critical_eigenvalues(baseline_eigenvalues, criteria.froi)
    i = 0
    while True:
        i += 1
        iteration = IterationTrace(2, i, dict(baseline), _grow(components, baseline), critical_eigenvalues=cses)
        trace.append(iteration)
        candidates = iteration.candidates
        if options.stage2_co_check and options.co_check:
            candidates = [candidate for candidate in candidates if engine.check(candidate)]
        if not candidates:
            iteration.outcome = ("every component is at its maximum rank" if not iteration.candidates
                                 else "no candidate passes the c/o check") + ": the algorithm ends"
            break
        matched = {}
        for candidate in candidates:
            engine.spectral_radius(candidate)
            candidate.delta_cse, matched[candidate.component] = cse_change(
                cses, candidate.eigenvalues, options.cse_change, options.cse_matching)  # Eq. 13-14
        best = max(candidates, key=lambda c: c.delta_cse)  # first of equal changes
        if best.delta_cse < criteria.alpha:  # Eq. 15
            iteration.outcome = (f"converged: largest change of the CSEs {best.delta_cse:.4g} < alpha "
                                 f"{criteria.alpha:g}")
            break
        best.chosen, iteration.chosen = True, best.component
        baseline = dict(best.ranks)
        if options.update_cses:
            cses = matched[best.component]
        iteration.outcome = (f"selected {best.component}: it changes the CSEs by {best.delta_cse:.4g} >= alpha "
                             f"{criteria.alpha:g}")
    counters.seconds_stage2 = time.perf_counter() - start

    return DeductionResult(ranks=dict(baseline), model=engine.model(baseline), critical_eigenvalues=cses,
                           stage1_ranks=stage1_ranks, trace=trace, counters=counters,
                           criteria=criteria, options=options)
