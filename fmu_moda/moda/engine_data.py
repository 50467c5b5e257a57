"""What goes into the IO-MODA engine and what comes out of it.

The components and their variants, the user's criteria and the readings of
the paper (:class:`Options`) go in; the trace of every iteration, the
counters of the work done, the windows of ε and α and the table of the ε
search come out, gathered in :class:`DeductionResult`. Here they are data
with their checks and their JSON form (``to_dict``); the computations are
in :mod:`~fmu_moda.moda.stages`, :mod:`~fmu_moda.moda.windows` and
:mod:`~fmu_moda.moda.epsilon_search`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import UserError
from .controllability import REDUNDANCY_TESTS, SIGMA_READINGS, UNSTABLE_MARGIN, UNSTABLE_TREATMENTS
from .intervals import interval_text
from .linear_model import LinearModel

ORDERS = ("forward", "reverse")
CSE_CHANGES = ("relative", "absolute")
CSE_MATCHINGS = ("assignment", "nearest")


@dataclass(frozen=True)
class ComponentVariants:
    """A component and the highest rank among its variants (ranks 0 … max_rank)."""

    name: str
    max_rank: int


class Ranks(Mapping):
    """Component ranks by name, as the engine's candidates carry them.

    An immutable mapping over one tuple of names that every candidate of a
    deduction shares and a tuple of ranks (:attr:`key`, in the components'
    order), so that a candidate is made and compared without a dict over
    every component. ``dict(ranks)`` gives the plain mapping.

    Examples
    --------
    >>> ranks = Ranks.zeros(("Tire", "Body")).raised(1)
    >>> ranks["Body"], ranks.key, dict(ranks)
    (1, (0, 1), {'Tire': 0, 'Body': 1})
    """

    __slots__ = ("names", "key", "_index")

    def __init__(self, names: tuple[str, ...], key: tuple[int, ...], index: Mapping[str, int] | None = None):
        self.names, self.key = names, key
        self._index = index if index is not None else {name: k for k, name in enumerate(names)}

    @classmethod
    def zeros(cls, names: Sequence[str]) -> Ranks:
        """Every component at rank 0."""
        names = tuple(names)
        return cls(names, (0,) * len(names))

    def position(self, name: str) -> int:
        """The index of component ``name`` in :attr:`names` and :attr:`key`."""
        return self._index[name]

    def raised(self, position: int) -> Ranks:
        """The same ranks with the component at ``position`` one rank higher."""
        key = self.key
        return Ranks(self.names, key[:position] + (key[position] + 1,) + key[position + 1 :], self._index)

    def lowered(self, position: int) -> Ranks:
        """The same ranks with the component at ``position`` one rank lower."""
        key = self.key
        return Ranks(self.names, key[:position] + (key[position] - 1,) + key[position + 1 :], self._index)

    def __getitem__(self, name: str) -> int:
        return self.key[self._index[name]]

    def __iter__(self):
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __eq__(self, other) -> bool:
        if isinstance(other, Ranks) and other.names == self.names:
            return self.key == other.key
        return Mapping.__eq__(self, other)

    __hash__ = None  # a mapping, as dict

    def __repr__(self) -> str:
        return repr(dict(zip(self.names, self.key)))

    def __reduce__(self):
        return type(self), (self.names, self.key)


@dataclass(frozen=True)
class Criteria:
    """The user's tolerances.

    Parameters
    ----------
    froi : float
        Frequency range of interest, rad/s (Eq. 11).
    alpha : float
        Convergence tolerance of the critical system eigenvalues (Eq. 15).
    epsilon : float or "auto"
        Separation tolerance of the c/o check: a candidate is eliminated if
        any σ_k/σ_(k+1) > 1/ε (Eq. 9). ``"auto"``: the ε of the simplest
        model that meets ``max_frf_error``
        (:func:`~fmu_moda.moda.epsilon_search.search_epsilon`).
    max_frf_error : float, optional
        With ``epsilon="auto"``, the accuracy target: the largest relative
        error of the frequency response over the FROI, by the caller's
        metric (the workflow's ``criteria.frf_error``: the complex
        |G_d - G_f| / |G_f| by default, or the magnitude's).
    """

    froi: float
    alpha: float
    epsilon: float | str
    max_frf_error: float | None = None

    def __post_init__(self):
        for name in ("froi", "alpha") + (() if self.automatic else ("epsilon",)):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise UserError(f"criteria: {name} = {value!r} must be a positive number")
        if not self.automatic and self.epsilon > 1:
            raise UserError(
                f"criteria: epsilon = {self.epsilon!r} must be at most 1 (Eq. 9 compares "
                "sigma ratios, which are at least 1, with 1/epsilon)"
            )
        target = self.max_frf_error
        if target is not None and (not isinstance(target, (int, float)) or not target >= 0 or target == np.inf):
            raise UserError(f"criteria: max_frf_error = {target!r} must be a relative error of at least 0, e.g. 0.05")
        if self.automatic and target is None:
            raise UserError(
                "criteria: epsilon = auto needs max_frf_error, the accuracy to meet, e.g. max_frf_error: 0.05"
            )

    @property
    def automatic(self) -> bool:
        """True if ε is to be searched (``epsilon="auto"``)."""
        return isinstance(self.epsilon, str) and self.epsilon == "auto"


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
        :func:`~fmu_moda.moda.controllability.check_controllability_observability`.
    zero_atol : float
        Columns of B and rows of C of at most this norm are zero (besides
        those at round-off level, which always are).
    unstable : {"refuse", "separate"}
        Beyond the paper: ``"refuse"`` a candidate with a rigid-body,
        undamped or unstable mode (Eq. 1 needs stable candidates), or
        ``"separate"`` those modes from the stable part, keep them, and
        apply Eq. 9 to the stable part.
    unstable_margin : float
        With ``"separate"``: modes whose real part is above
        -unstable_margin × FROI (or not clearly below their own rounding
        error) are separated.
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
    zero_atol: float = 0.0
    unstable: str = "refuse"
    unstable_margin: float = UNSTABLE_MARGIN
    keep_crossing_candidate: bool = True
    cse_change: str = "relative"
    cse_matching: str = "assignment"
    update_cses: bool = True
    stage2_co_check: bool = False

    def __post_init__(self):
        for name, allowed in (
            ("order", ORDERS),
            ("sigma", SIGMA_READINGS),
            ("redundancy", REDUNDANCY_TESTS),
            ("cse_change", CSE_CHANGES),
            ("cse_matching", CSE_MATCHINGS),
            ("unstable", UNSTABLE_TREATMENTS),
        ):
            if getattr(self, name) not in allowed:
                raise UserError(f"options: {name} = {getattr(self, name)!r} must be one of {', '.join(allowed)}")
        for name in ("zero_atol", "unstable_margin"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise UserError(f"options: {name} = {value!r} must be a number of at least 0")
        if self.unstable == "separate" and self.redundancy == "gramian_rank":
            raise UserError(
                "options: redundancy = 'gramian_rank' needs unstable = 'refuse'; the gramians of "
                "rigid-body or undamped modes do not exist"
            )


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
    ranks : Ranks
        The candidate's component ranks (a mapping of str to int).
    sigma, ratios : ndarray or None
        σ values and adjacent ratios of the c/o check; None if not checked.
    passed : bool or None
        Outcome of the c/o check; None if not checked.
    reason : str
        Why it passed, was eliminated, or was not checked.
    breakpoint : float or None
        The ε at which the c/o verdict changes (1 / largest ratio); None if
        not checked or if ε cannot change it (exact redundancy).
    rho : float or None
        Spectral radius (Eq. 10); None if not computed.
    eigenvalues : ndarray or None
        Its eigenvalues, if computed.
    delta_cse : float or None
        Stage 2: the largest change of a CSE (Eq. 14).
    chosen : bool
        True if it became the next baseline.
    precision : str or None
        What decided the c/o verdict: ``"float64"`` or ``"extended (N
        bits)"``; None if not checked.
    decided : bool or None
        Whether that precision decides the verdict whatever its rounding
        errors (:meth:`~fmu_moda.moda.controllability.COCheck.decided`).
    margin : float or None
        The deciding ratio's distance from 1/ε, relative to 1/ε.
    """

    component: str
    ranks: Mapping
    sigma: np.ndarray | None = None
    ratios: np.ndarray | None = None
    passed: bool | None = None
    reason: str = "not checked"
    breakpoint: float | None = None
    rho: float | None = None
    eigenvalues: np.ndarray | None = None
    delta_cse: float | None = None
    chosen: bool = False
    precision: str | None = None
    decided: bool | None = None
    margin: float | None = None

    def to_dict(self) -> dict:
        margin = self.margin if self.margin is None or np.isfinite(self.margin) else "inf"
        return {
            "component": self.component,
            "ranks": dict(self.ranks),
            "sigma": None if self.sigma is None else _floats(self.sigma),
            "ratios": None if self.ratios is None else _floats(self.ratios),
            "passed": self.passed,
            "reason": self.reason,
            "breakpoint": self.breakpoint,
            "rho": self.rho,
            "eigenvalues": None if self.eigenvalues is None else _complex_list(self.eigenvalues),
            "delta_cse": self.delta_cse,
            "chosen": self.chosen,
            "precision": self.precision,
            "decided": self.decided,
            "margin": margin,
        }


@dataclass
class IterationTrace:
    """One iteration i of stage 1 or 2.

    Attributes
    ----------
    stage : int
        1 (critical system eigenvalues) or 2 (convergence).
    iteration : int
        i, counted from 1 within the stage.
    baseline : Ranks
        Component ranks of the baseline the candidates grow from (a mapping
        of str to int).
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
    baseline: Mapping
    candidates: list = field(default_factory=list)
    chosen: str | None = None
    outcome: str = ""
    critical_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))

    def to_dict(self) -> dict:
        return {
            "stage": self.stage,
            "iteration": self.iteration,
            "baseline": dict(self.baseline),
            "candidates": [candidate.to_dict() for candidate in self.candidates],
            "chosen": self.chosen,
            "outcome": self.outcome,
            "critical_eigenvalues": _complex_list(self.critical_eigenvalues),
        }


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
    extended_precision : int
        Candidates whose c/o verdict float64 did not decide, checked again
        in extended precision (:mod:`fmu_moda.moda.extended_precision`).
    window_runs : int
        Further runs of both stages, to find the ε window or search ε;
        the counts above are of the deduction itself, except after an ε
        search (``epsilon: auto``), whose runs they include.
    seconds_windows : float
        Their time, candidates they alone needed included.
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
    extended_precision: int = 0
    seconds_extended: float = 0.0
    window_runs: int = 0
    seconds_windows: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Bound:
    """One end of a :class:`Window`: the value at which the ranks change, and why.

    Attributes
    ----------
    value : float
        The breakpoint.
    candidate : str
        The candidate whose verdict changes there, by its ranks.
    deciding : float
        What decides it: the candidate's largest σ ratio (ε = 1/ratio), or
        its ΔCSE (α).
    error : float or None
        An estimate of the rounding error of ``deciding`` (ε only).
    ranks : dict of str to int
        The candidate's ranks.
    """

    value: float
    candidate: str
    deciding: float
    error: float | None = None
    ranks: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Window:
    """The interval (low, high] of one tolerance over which the deduced
    ranks stay the same, the others fixed.

    Attributes
    ----------
    name : {"epsilon", "alpha"}
    value : float
        The tolerance as run.
    low, high : Bound or None
        None where the interval is open to 0 (low) or to the largest value
        the tolerance may take (high: 1 for ε, infinity for α).
    warnings : tuple of str
        Where the result is fragile: the value within 5 % of a bound, or a
        bound's deciding ratio within its estimated rounding error of 1/ε.
    """

    name: str
    value: float
    low: Bound | None
    high: Bound | None
    warnings: tuple[str, ...] = ()

    @property
    def interval(self) -> tuple[float, float]:
        """(low, high) as numbers: 0 and the largest allowed value where open."""
        return (
            self.low.value if self.low else 0.0,
            self.high.value if self.high else (1.0 if self.name == "epsilon" else np.inf),
        )

    def describe(self) -> str:
        """One line, e.g. ``epsilon 0.12 in (0.1001, 0.1238]``, four digits
        (:func:`interval_text`)."""
        low, high = self.interval
        return f"{self.name} {self.value:g} in {interval_text(low, high)}"

    def to_dict(self) -> dict:
        low, high = self.interval
        return {
            "name": self.name,
            "value": self.value,
            "interval": [low, high if np.isfinite(high) else "inf"],
            "low": self.low.to_dict() if self.low else None,
            "high": self.high.to_dict() if self.high else None,
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class EpsilonRow:
    """One row of the ε search: an interval of ε and the model it gives."""

    low: float
    high: float
    ranks: dict
    system_rank: int
    frf_error: float

    def to_dict(self) -> dict:
        return {
            "epsilon": [self.low, self.high],
            "ranks": dict(self.ranks),
            "system_rank": self.system_rank,
            "frf_error": self.frf_error if np.isfinite(self.frf_error) else "inf",
        }


@dataclass(frozen=True)
class EpsilonSearch:
    """What ``epsilon: auto`` searched (:func:`~fmu_moda.moda.epsilon_search.search_epsilon`).

    Attributes
    ----------
    target : float
        The accuracy asked for, ``max_frf_error``.
    rows : tuple of EpsilonRow
        Every interval of ε in (0, 1] with the same ranks, largest ε first.
    chosen : int or None
        Index of the row chosen: the lowest system rank meeting the target,
        ties to the larger ε; None if no row meets it.
    """

    target: float
    rows: tuple[EpsilonRow, ...]
    chosen: int | None

    @property
    def met(self) -> bool:
        return self.chosen is not None

    def to_dict(self) -> dict:
        return {
            "target": self.target,
            "met": self.met,
            "chosen": self.chosen,
            "rows": [row.to_dict() for row in self.rows],
        }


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
        As run: with ``epsilon="auto"``, the ε chosen.
    options : Options
    epsilon_window, alpha_window : Window or None
        The intervals of ε (α fixed) and of α (ε fixed) over which the same
        ranks result.
    epsilon_search : EpsilonSearch or None
        With ``epsilon="auto"``: the table searched.
    """

    ranks: dict
    model: LinearModel
    critical_eigenvalues: np.ndarray
    stage1_ranks: dict
    trace: list
    counters: Counters
    criteria: Criteria
    options: Options
    epsilon_window: Window | None = None
    alpha_window: Window | None = None
    epsilon_search: EpsilonSearch | None = None

    @property
    def system_rank(self) -> int:
        """Sum of the component ranks."""
        return sum(self.ranks.values())

    def to_dict(self) -> dict:
        """JSON-ready data; complex numbers as [re, im]."""
        return {
            "ranks": dict(self.ranks),
            "system_rank": self.system_rank,
            "stage1_ranks": dict(self.stage1_ranks),
            "critical_eigenvalues": _complex_list(self.critical_eigenvalues),
            "model": self.model.to_dict(),
            "criteria": asdict(self.criteria),
            "options": asdict(self.options),
            "epsilon_window": self.epsilon_window.to_dict() if self.epsilon_window else None,
            "alpha_window": self.alpha_window.to_dict() if self.alpha_window else None,
            "epsilon_search": self.epsilon_search.to_dict() if self.epsilon_search else None,
            "counters": self.counters.to_dict(),
            "trace": [iteration.to_dict() for iteration in self.trace],
        }
