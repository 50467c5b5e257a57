"""The two IO-MODA stages at one (ε, α): the candidates and their selection.

Stage 1 (Section 3.2.1) grows the baseline by the candidate of smallest
spectral radius among those that pass the c/o check, until ρ crosses the
FROI or none passes; stage 2 (Section 3.2.2) grows it by the candidate that moves the
critical system eigenvalues most, until none moves them by α
(:mod:`~fmu_moda.moda.engine` describes the method). :class:`Candidates`
memoises the candidate models, spectra and c/o checks, so that the runs of
the windows and of the ε search reuse them; :func:`run_stages` is one run
of both stages.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import UserError
from .controllability import COCheck, check_controllability_observability, ratio_errors
from .engine_data import CandidateTrace, ComponentVariants, Counters, Criteria, IterationTrace, Options, Ranks
from .linear_model import LinearModel
from .spectrum import NotHurwitz, Spectrum, require_hurwitz, separation_floor, spectrum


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


def cse_change(
    cses: np.ndarray,
    eigenvalues: np.ndarray,
    change: str = "relative",
    matching: str = "assignment",
    floor: float = 0.0,
) -> tuple[float, np.ndarray]:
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
    floor : float, optional
        The smallest |CSE| a relative change divides by, rad/s: rigid-body
        modes sit at 0 give or take rounding, which must not count as a change.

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
        with np.errstate(invalid="ignore", divide="ignore"):
            cost = np.nan_to_num(cost / np.maximum(np.abs(cses), floor)[:, None], nan=0.0)
    if matching == "assignment":
        rows, columns = assignment(cost)
    else:
        rows, columns = np.arange(cses.size), cost.argmin(axis=1)
    return float(cost[rows, columns].max()), eigenvalues[columns]


def assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row matched to its own column at the least total cost (rows ≤ columns).

    scipy's sparse solver (``scipy.sparse.csgraph``, LAPJVsp) rather than
    ``scipy.optimize.linear_sum_assignment``: the same optimal assignment,
    without importing scipy.optimize, which costs 0.4 s on every run. Its
    edges must have non-zero weights, so an exact zero becomes the smallest
    normal float, which changes no sum that matters.

    Returns
    -------
    rows, columns : ndarray of int
        ``rows`` is ``0, 1, ..., m-1``; ``columns[i]`` is row i's column.
    """
    nearest = cost.argmin(axis=1)
    if np.unique(nearest).size == nearest.size:
        # Every row at its own minimum: no assignment costs less (the usual
        # case, and a thousand times faster than building a sparse graph).
        return np.arange(cost.shape[0]), nearest
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    weights = np.where(cost == 0, np.finfo(float).tiny, cost)
    return min_weight_full_bipartite_matching(csr_array(weights))


class Candidates:
    """Memoised candidate models, spectra and c/o checks, with counters.

    The c/o checks are kept without their ε, so that runs at other values
    of ε or α (the windows, the ε search) reuse every model and balanced
    realization already computed.
    """

    def __init__(self, assemble, froi: float, options: Options, counters: Counters):
        self.assemble = assemble
        self.froi, self.options, self.counters = froi, options, counters
        self.models: dict[tuple, LinearModel] = {}
        self.spectra: dict[tuple, object] = {}
        self.checks: dict[tuple, COCheck] = {}
        self.cse_changes: dict[tuple, tuple[float, np.ndarray]] = {}
        self.radii: dict[tuple, float] = {}  # ρ of each candidate whose spectrum is known
        self.undecidable: set[tuple] = set()  # candidates extended precision could not decide
        self.incremental = _takes_baseline(assemble)

    def label(self, ranks: Mapping[str, int]) -> str:
        return "candidate with ranks " + ", ".join(f"{name}={ranks[name]}" for name in ranks)

    def named(self, error: NotHurwitz, ranks: Mapping[str, int]) -> NotHurwitz:
        """``error`` naming the candidate: the label (all N ranks) is made
        only for the error, not for every candidate."""
        return NotHurwitz(self.label(ranks), error.eigenvalues, error.margins)

    def model(self, ranks: Mapping[str, int], grown: str | None = None) -> LinearModel:
        """The model of a candidate; if it raises component ``grown``, its
        baseline (that component one rank lower) goes to an assembler that
        can update that system's assembly."""
        key = _key(ranks)
        if key not in self.models:
            start = time.perf_counter()
            ranks = ranks if isinstance(ranks, Ranks) else Ranks(tuple(ranks), key)
            if self.incremental and grown is not None:
                model = self.assemble(ranks, baseline=ranks.lowered(ranks.position(grown)))
            else:
                model = self.assemble(ranks)
            self.counters.seconds_assembling += time.perf_counter() - start
            self.counters.candidates_assembled += 1
            if not isinstance(model, LinearModel):
                raise TypeError(f"assemble({dict(ranks)}) returned {type(model).__name__}, not a LinearModel")
            self.models[key] = model
        return self.models[key]

    def spectrum(self, ranks: Mapping[str, int], grown: str | None = None):
        key = _key(ranks)
        if key not in self.spectra:
            A = self.model(ranks, grown).A
            start = time.perf_counter()
            values = spectrum(A)
            self.counters.seconds_eigenvalues += time.perf_counter() - start
            self.counters.eigendecompositions += 1
            if self.options.unstable == "refuse":
                try:
                    require_hurwitz(values)  # Eq. 1: A must be Hurwitz
                except NotHurwitz as error:
                    raise self.named(error, ranks) from None
            self.spectra[key] = values
        return self.spectra[key]

    def check(self, candidate: CandidateTrace, epsilon: float, certify: bool = False) -> bool:
        """Run the c/o check (Eq. 3-9) on a candidate and record it.

        With ``certify`` (the deduction's own run), a verdict that float64
        does not decide (a deciding ratio within its rounding error of 1/ε,
        a σ below what float64 resolves, a PBH coupling within its
        tolerance's uncertainty) is decided again in extended precision,
        and kept for later runs. The windows' runs, just past each
        breakpoint, take float64's verdicts where none was computed: on
        the chain of 100 at ε = 0.01 they would have asked for 190."""
        key = _key(candidate.ranks)
        if key not in self.checks:
            model, options = self.model(candidate.ranks, candidate.component), self.options
            values = self.spectrum(candidate.ranks)
            start = time.perf_counter()
            try:
                outcome = check_controllability_observability(
                    model,
                    epsilon,
                    sigma=options.sigma,
                    normalise=options.normalise,
                    redundancy=options.redundancy,
                    zero_atol=options.zero_atol,
                    unstable=options.unstable,
                    unstable_margin=options.unstable_margin,
                    froi=self.froi,
                    values=values,
                )
            except NotHurwitz as error:
                raise self.named(error, candidate.ranks) from None
            self.counters.co_checks += 1
            if outcome.balanced:
                self.counters.seconds_balancing += time.perf_counter() - start
                self.counters.balanced_realizations += 1
            self.checks[key] = outcome
            # Its eigenvectors served the PBH test and nothing after it: kept
            # for every candidate, they would hold 2 n² complex numbers each
            # (32 MB per candidate of 1,000 states).
            self.spectra[key] = Spectrum(
                values.eigenvalues, _NO_VECTORS, _NO_VECTORS, values.condition, values.error, values.scaling
            )
        outcome = self.checks[key]
        if not certify:  # a run whose trace is not reported: the verdict, its σ and breakpoint, not its words
            candidate.sigma, candidate.ratios, candidate.breakpoint = outcome.sigma, outcome.ratios, outcome.breakpoint
            candidate.passed = outcome.passes(epsilon)
            return candidate.passed
        decided = outcome.decided(epsilon)
        if outcome.balanced and not decided and key not in self.undecidable:
            outcome = self.referee(candidate.ranks, outcome, epsilon)
            decided = outcome.decided(epsilon)
        candidate.sigma, candidate.ratios, candidate.breakpoint = outcome.sigma, outcome.ratios, outcome.breakpoint
        # A balanced check's own verdict is Eq. 9's at its ε; at another ε, decided again.
        passed_reason = (outcome.passed, outcome.reason) if outcome.balanced and outcome.epsilon == epsilon else None
        candidate.passed, candidate.reason = passed_reason or outcome.verdict(epsilon)
        candidate.precision, candidate.decided = outcome.precision, decided
        candidate.margin = outcome.margin(epsilon)
        return candidate.passed

    def referee(self, ranks: Mapping[str, int], outcome: COCheck, epsilon: float) -> COCheck:
        """The c/o check of a candidate again in extended precision, kept
        for every later run; the float64 check where that cannot decide."""
        from .extended_precision import NotDecided, referee

        start = time.perf_counter()
        try:
            outcome = referee(
                outcome, self.model(ranks), epsilon, sigma=self.options.sigma, normalise=self.options.normalise
            )
        except NotDecided:
            self.undecidable.add(_key(ranks))
            return outcome  # its verdict stays float64's, marked as not decided
        finally:
            self.counters.seconds_extended += time.perf_counter() - start
            self.counters.extended_precision += 1
        self.checks[_key(ranks)] = outcome
        return outcome

    def cse_change(self, cses: np.ndarray, candidate: CandidateTrace, floor: float) -> tuple[float, np.ndarray]:
        """ΔCSE of a candidate against ``cses`` (Eq. 13-14), remembered: the
        window runs ask again for the same pairs."""
        key = (cses.tobytes(), _key(candidate.ranks), floor)
        if key not in self.cse_changes:
            self.cse_changes[key] = cse_change(
                cses, candidate.eigenvalues, self.options.cse_change, self.options.cse_matching, floor
            )
        return self.cse_changes[key]

    def spectral_radius(self, candidate: CandidateTrace) -> float:
        """ρ of a candidate (Eq. 10), recorded with its eigenvalues."""
        candidate.eigenvalues = self.spectrum(candidate.ranks, candidate.component).eigenvalues
        candidate.rho = self.rho(candidate.ranks)
        return candidate.rho

    def rho(self, ranks: Mapping[str, int]) -> float:
        """ρ of the candidate of ``ranks`` (Eq. 10), recorded nowhere."""
        key = _key(ranks)
        if key not in self.radii:
            self.radii[key] = _spectral_radius(self.spectrum(ranks).eigenvalues)
        return self.radii[key]

    def ratio_error(self, ranks: Mapping[str, int]) -> float:
        """Estimated rounding error of a checked candidate's largest σ ratio."""
        options, check = self.options, self.checks[_key(ranks)]
        if check.bits != 53:  # extended precision: the difference of its last two precisions
            k = int(np.argmax(check.ratios))
            return float(check.ratio_high[k] - check.ratios[k])
        errors = ratio_errors(
            self.model(ranks),
            sigma=options.sigma,
            normalise=options.normalise,
            unstable=options.unstable,
            unstable_margin=options.unstable_margin,
            froi=self.froi,
        )
        return float(errors[int(np.argmax(check.ratios))])


_NO_VECTORS = np.zeros((0, 0), dtype=complex)


def _spectral_radius(eigenvalues: np.ndarray) -> float:
    """ρ = max |λ_i| (Eq. 10); 0 for a static candidate."""
    return float(np.abs(eigenvalues).max()) if eigenvalues.size else 0.0


def _key(ranks: Mapping[str, int]) -> tuple:
    """A candidate's ranks as a tuple, in the components' order: the key of
    its model, spectrum and c/o check."""
    return ranks.key if isinstance(ranks, Ranks) else tuple(ranks.values())


def _takes_baseline(assemble) -> bool:
    """Whether ``assemble`` takes the keyword ``baseline``."""
    try:
        return "baseline" in inspect.signature(assemble).parameters
    except (TypeError, ValueError):  # a callable without a signature
        return False


def _grow(components: Sequence[ComponentVariants], baseline: Ranks) -> list[CandidateTrace]:
    """The candidates of one iteration: each raises one component's rank by one."""
    return [
        CandidateTrace(component.name, baseline.raised(position))
        for position, (component, rank) in enumerate(zip(components, baseline.key))
        if rank < component.max_rank
    ]


def _stage1_select(
    candidates: list[CandidateTrace], engine: Candidates, epsilon: float, certify: bool = False
) -> CandidateTrace | None:
    """Steps 4-8 of stage 1: the c/o check and the smallest spectral radius."""
    options = engine.options
    if not options.co_check:  # Extended MODA
        for candidate in candidates:
            candidate.reason = "no c/o check (Extended MODA)"
            engine.spectral_radius(candidate)
        return min(candidates, key=lambda c: c.rho)
    if options.order == "forward":
        passing = [candidate for candidate in candidates if engine.check(candidate, epsilon, certify)]
        for candidate in passing:
            engine.spectral_radius(candidate)
        return min(passing, key=lambda c: c.rho) if passing else None
    # Reverse order (Section 5): ρ of all, then the c/o check in increasing ρ.
    for candidate in candidates:
        engine.spectral_radius(candidate)
    for candidate in sorted(candidates, key=lambda c: c.rho):
        if engine.check(candidate, epsilon, certify):
            return candidate
    return None


def validate(components: Sequence[ComponentVariants]) -> None:
    names = [component.name for component in components]
    if not names:
        raise UserError("components: the system has no components; list at least one with its maximum rank")
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise UserError(f"components: {', '.join(duplicates)} listed more than once; give each component once")
    for component in components:
        if not isinstance(component.max_rank, (int, np.integer)) or component.max_rank < 0:
            raise UserError(
                f"component {component.name}: max_rank = {component.max_rank!r} must be an integer of at least 0"
            )


@dataclass
class Run:
    ranks: Ranks
    stage1_ranks: dict
    trace: list
    cses: np.ndarray
    deciding: set = field(default_factory=set)  # ranks (as tuples) of each iteration's selection

    @cached_property
    def checked(self) -> list[tuple[int, tuple, CandidateTrace]]:
        """The candidates with a c/o verdict: (index of their iteration in
        the trace, ranks as a tuple, candidate), for the ε window's steps."""
        return [
            (k, _key(candidate.ranks), candidate)
            for k, iteration in enumerate(self.trace)
            for candidate in iteration.candidates
            if candidate.breakpoint is not None
        ]

    @cached_property
    def selections(self) -> dict[int, CandidateTrace]:
        """Each stage 1 iteration's selection, by the index of the iteration
        in the trace (kept as the baseline or not)."""
        return {
            k: candidate
            for k, key, candidate in self.checked
            if self.trace[k].stage == 1 and key in self.deciding and candidate.passed
        }


def run_stages(
    components: Sequence[ComponentVariants],
    engine: Candidates,
    criteria: Criteria,
    ceiling: Mapping[str, int] | None = None,
    certify: bool = False,
) -> Run | None:
    """Both stages at one (ε, α).

    With ``ceiling``, a run whose baseline rises above it in any component
    stops there and returns None: ranks only rise, so it cannot end at the
    ceiling's ranks (what a run of the ε window asks). With ``certify``
    (the deduction's run), every c/o verdict that float64 does not decide
    is decided in extended precision. Without it (the runs of the windows
    and of the ε search, whose traces are not reported), each checked
    candidate records its verdict, σ and breakpoint, not the words of its
    reason nor whether float64 decides it.
    """
    options, counters = engine.options, engine.counters
    epsilon = criteria.epsilon
    trace: list[IterationTrace] = []
    baseline = Ranks.zeros(component.name for component in components)
    baseline_eigenvalues = np.zeros(0, dtype=complex)
    deciding = set()  # the candidates whose verdict decided an iteration

    # Stage 1: find the critical system eigenvalues (Section 3.2.1, steps 1-9).
    start = time.perf_counter()
    i = 0
    while True:
        i += 1
        iteration = IterationTrace(1, i, baseline, _grow(components, baseline))
        trace.append(iteration)
        if not iteration.candidates:
            iteration.outcome = "every component is at its maximum rank: stage 1 ends"
            break
        selected = _stage1_select(iteration.candidates, engine, epsilon, certify)
        if selected is not None:
            deciding.add(selected.ranks.key)
        if selected is None:  # Eq. 12
            iteration.outcome = "no candidate passes the c/o check: stage 1 ends"
            break
        crosses = selected.rho > criteria.froi  # Eq. 11
        if crosses and not options.keep_crossing_candidate:
            iteration.outcome = (
                f"{selected.component} has the smallest rho {selected.rho:.6g} > FROI "
                f"{criteria.froi:g}; it is not kept: stage 1 ends"
            )
            break
        selected.chosen, iteration.chosen = True, selected.component
        baseline, baseline_eigenvalues = selected.ranks, selected.eigenvalues
        if ceiling is not None and baseline[selected.component] > ceiling[selected.component]:
            counters.seconds_stage1 += time.perf_counter() - start
            return None
        if crosses:
            iteration.outcome = (
                f"selected {selected.component}: rho {selected.rho:.6g} > FROI "
                f"{criteria.froi:g}, kept as the baseline: stage 1 ends"
            )
            break
        iteration.outcome = f"selected {selected.component}: rho {selected.rho:.6g} <= FROI {criteria.froi:g}"
    stage1_ranks = dict(baseline)
    if not any(iteration.chosen for iteration in trace):
        # Stage 2 starts from the CSEs of the model stage 1 ends with
        # (Section 3.2.2), even the rank 0 one: a rigid shaft between two
        # inertias is a state, and its eigenvalue a CSE. Its eigenvalues
        # only: Eq. 1 (Hurwitz) is checked on the candidates.
        baseline_eigenvalues = spectrum(engine.model(baseline).A).eigenvalues
    counters.seconds_stage1 += time.perf_counter() - start

    # Stage 2: converge the critical system eigenvalues (Section 3.2.2).
    start = time.perf_counter()
    floor = separation_floor(criteria.froi, options.unstable_margin) if options.unstable == "separate" else 0.0
    cses = critical_eigenvalues(baseline_eigenvalues, criteria.froi)
    i = 0
    while True:
        i += 1
        iteration = IterationTrace(2, i, baseline, _grow(components, baseline), critical_eigenvalues=cses)
        trace.append(iteration)
        candidates = iteration.candidates
        if options.stage2_co_check and options.co_check:
            candidates = [candidate for candidate in candidates if engine.check(candidate, epsilon, certify)]
        if not candidates:
            iteration.outcome = (
                "every component is at its maximum rank"
                if not iteration.candidates
                else "no candidate passes the c/o check"
            ) + ": the algorithm ends"
            break
        matched = {}
        for candidate in candidates:
            engine.spectral_radius(candidate)
            candidate.delta_cse, matched[candidate.component] = engine.cse_change(cses, candidate, floor)
        best = max(candidates, key=lambda c: c.delta_cse)  # first of equal changes
        deciding.add(best.ranks.key)
        if best.delta_cse < criteria.alpha:  # Eq. 15
            iteration.outcome = f"converged: largest change of the CSEs {best.delta_cse:.4g} < alpha {criteria.alpha:g}"
            break
        best.chosen, iteration.chosen = True, best.component
        baseline = best.ranks
        if ceiling is not None and baseline[best.component] > ceiling[best.component]:
            counters.seconds_stage2 += time.perf_counter() - start
            return None
        if options.update_cses:
            cses = matched[best.component]
        iteration.outcome = (
            f"selected {best.component}: it changes the CSEs by {best.delta_cse:.4g} >= alpha {criteria.alpha:g}"
        )
    counters.seconds_stage2 += time.perf_counter() - start
    return Run(baseline, stage1_ranks, trace, cses, deciding)
