"""The controllability/observability (c/o) check of one candidate model.

IO-MODA (Walker, Stein & Ulsoy 2000, Section 3.2.1) eliminates a candidate
whose states are exactly or nearly redundant for the chosen inputs and
outputs. The steps, with the paper's equation numbers:

1. Prepare (Eq. 3-4): drop D, divide each column of B and each row of C by
   its norm, so that no input-output pair dominates numerically. Columns
   and rows at round-off level are zero first.
2. Exact redundancy: a zero input column or output row, or a mode the
   Popov-Belevitch-Hautus rank test finds unreached by every input or
   unseen by every output. The test is basis-free and independent of the
   number of states.
3. Balance (Eq. 5-8): the diagonal of the balanced gramian W = diag(σ) holds
   the Hankel singular values. They are computed by the square-root method:
   Cholesky factors of both gramians straight from Hammarling's method
   (SLICOT SB03OD through slycot), then the SVD of their product. Unlike
   square roots of the eigenvalues of Wc·Wo, this keeps small σ accurate
   well below 1e-8 of the largest, which the ratios of stiff systems need.
4. Test (Eq. 9): eliminate the candidate if any adjacent ratio
   σ_k / σ_(k+1) exceeds 1/ε.

Beyond the paper, rigid-body, undamped or unstable modes may be separated
from the stable part (``unstable="separate"``, as SLICOT AB09MD does), and
:func:`ratio_errors` estimates how far rounding may have moved each ratio.

This module holds the check itself: the preparation of step 1, the
verdict of step 4 and the outcome (:class:`COCheck`). The numerics it
calls live by concern in :mod:`~fmu_moda.moda.spectrum` (the eigenvalues
and the Hurwitz check of Eq. 1), :mod:`~fmu_moda.moda.pbh` (step 2's PBH
test), :mod:`~fmu_moda.moda.hankel` (step 3) and
:mod:`~fmu_moda.moda.hankel_error` (the rounding error of the σ and the
bounds of the ratios).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..errors import UserError
from .hankel import gramian_factors, stable_part, stable_part_hankel_singular_values
from .hankel_error import ratio_bounds, separated_error, sigma_error
from .linear_model import LinearModel
from .norms import column_norms, frobenius, row_norms
from .pbh import pbh_test
from .spectrum import Spectrum, require_hurwitz, separation_floor, spectrum

#: Names of the readings of σ (reading 1 of the example): the Hankel singular
#: values themselves, or their square roots as Eq. 8 typesets them.
SIGMA_READINGS = ("hankel", "sqrt_hankel")

#: Names of the exact-redundancy tests (reading 3 of the example).
REDUNDANCY_TESTS = ("basis_free", "gramian_rank")


#: How rigid-body, undamped and unstable modes are treated (``options.unstable``).
UNSTABLE_TREATMENTS = ("refuse", "separate")

#: Default of ``options.unstable_margin``: with ``unstable: separate``, modes
#: whose real part is above -margin × FROI are separated from the stable part.
UNSTABLE_MARGIN = 1e-6

_EPS = np.finfo(float).eps


def _round_off_zero(vectors: np.ndarray, axis: int, atol: float) -> np.ndarray:
    """Which columns (axis 0) or rows (axis 1) are zero: at most ``atol``, or
    at round-off level, n eps, relative to the whole matrix."""
    norms = column_norms(vectors) if axis == 0 else row_norms(vectors)
    return norms <= max(atol, max(vectors.shape) * _EPS * frobenius(vectors))


@dataclass(frozen=True, eq=False)
class COCheck:
    """The outcome of the controllability/observability check of one candidate.

    Attributes
    ----------
    sigma : ndarray
        σ_1 ≥ σ_2 ≥ … ≥ σ_n, the diagonal of the balanced gramian (Eq. 8) in
        the chosen reading (of the stable part, if modes were separated);
        empty if the check stopped before balancing.
    ratios : ndarray
        σ_k / σ_(k+1) for k = 1 … n-1 (Eq. 9); ``inf`` where σ_(k+1) is 0.
    passed : bool
        True if the candidate is kept.
    reason : str
        Why it passed or was eliminated, in one line.
    balanced : bool
        True if a balanced realization was computed (the costly part).
    redundant : str
        Empty, or which input, output or mode makes the candidate exactly
        redundant; that verdict does not depend on ε.
    separated : ndarray of complex
        The rigid-body, undamped or unstable modes separated from the
        stable part (``unstable: separate``); they are never a reason to
        eliminate the candidate unless no input reaches or no output sees them.
    epsilon : float
        The ε of the verdict.
    sigma_error : float
        float64: an estimate of the absolute rounding error of every Hankel
        singular value (:func:`sigma_error`); 0 where none were computed.
    ratio_low, ratio_high : ndarray or None
        Bounds of each ratio within the rounding errors: from
        ``sigma_error`` in float64 (``inf`` above where σ_(k+1) is not above
        its error), the ratio ± the difference between the last two
        precisions in extended precision; None where not estimated.
    bits : int
        The precision of the σ: 53 (float64) or the extended precision's.
    pbh_uncertain : bool
        The PBH test found a mode redundant with a coupling above the
        rounding level (:func:`pbh_test`): float64 does not decide it.
    """

    sigma: np.ndarray
    ratios: np.ndarray
    passed: bool
    reason: str
    balanced: bool
    redundant: str = ""
    separated: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    epsilon: float = 1.0
    sigma_error: float = 0.0
    ratio_low: np.ndarray | None = None
    ratio_high: np.ndarray | None = None
    bits: int = 53
    pbh_uncertain: bool = False

    @property
    def precision(self) -> str:
        """``"float64"`` or ``"extended (N bits)"``."""
        return "float64" if self.bits == 53 else f"extended ({self.bits} bits)"

    @property
    def ratio_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of each ratio σ_k/σ_(k+1) within the
        rounding errors (the ratios themselves where none were estimated)."""
        if self.ratio_low is None:
            return self.ratios, self.ratios
        return self.ratio_low, self.ratio_high

    def decided(self, epsilon: float) -> bool:
        """Whether the verdict at ``epsilon`` holds whatever the rounding
        errors: every ratio's upper bound at most 1/ε (passes), or one
        ratio's lower bound above it (fails), or a redundancy the PBH test
        found at the rounding level."""
        if not self.ratios.size:
            return not (self.redundant and self.pbh_uncertain)
        low, high = self.ratio_bounds
        if self.redundant:  # eliminated: by the PBH test for certain, or by Eq. 9 for certain
            return not self.pbh_uncertain or bool(low.max() > 1.0 / epsilon)
        return bool(low.max() > 1.0 / epsilon or high.max() <= 1.0 / epsilon)

    def margin(self, epsilon: float) -> float | None:
        """How far the deciding ratio is from 1/ε, relative to 1/ε: the
        largest ratio's distance below it (passed) or above it (failed).
        None where ε does not decide (exact redundancy, fewer than two σ)."""
        if self.redundant or not self.ratios.size:
            return None
        threshold = 1.0 / epsilon
        return float(abs(self.largest_ratio - threshold) / threshold) if np.isfinite(self.largest_ratio) else np.inf

    @cached_property  # the runs of the ε window ask for it again and again
    def largest_ratio(self) -> float:
        """max σ_k/σ_(k+1), or 0 for fewer than two states."""
        return float(self.ratios.max()) if self.ratios.size else 0.0

    @cached_property  # the runs of the ε window ask for it again and again
    def breakpoint(self) -> float | None:
        """The ε at which the verdict of Eq. 9 changes: it passes for
        ε ≤ 1/max ratio and fails above. None where ε cannot change it
        (exact redundancy, fewer than two σ, or an infinite ratio)."""
        if self.redundant or not self.ratios.size or not np.isfinite(self.largest_ratio):
            return None
        ratio = self.largest_ratio
        epsilon = 1.0 / ratio
        # The largest ε that still passes, to the last bit: 1/ε is rounded,
        # so ε = 1/r may fail Eq. 9's r <= 1/ε, or a slightly larger ε pass.
        while ratio > 1.0 / epsilon:
            epsilon = float(np.nextafter(epsilon, 0.0))
        while ratio <= 1.0 / float(np.nextafter(epsilon, np.inf)):
            epsilon = float(np.nextafter(epsilon, np.inf))
        return epsilon

    def at(self, epsilon: float) -> COCheck:
        """The same check decided at another ε (the σ do not depend on it)."""
        passed, reason = self.verdict(epsilon)
        return replace(self, passed=passed, reason=reason, epsilon=epsilon)

    def passes(self, epsilon: float) -> bool:
        """:meth:`verdict`'s outcome without its reason: not exactly redundant,
        and no ratio above 1/ε (Eq. 9)."""
        return not self.redundant and not (self.ratios.size and self.largest_ratio > 1.0 / epsilon)

    def verdict(self, epsilon: float) -> tuple[bool, str]:
        """Whether the check passes at ``epsilon``, and why (Eq. 9)."""
        passed, reason = _verdict(self.ratios, self.redundant, epsilon, self.separated)
        return passed, reason + (f" ({self.bits}-bit arithmetic)" if self.bits != 53 else "")

    def to_dict(self) -> dict:
        """JSON-ready data (``inf`` ratios as the string ``"inf"``)."""

        def finite(values):
            return [float(v) if np.isfinite(v) else "inf" for v in values]

        data = {
            "sigma": finite(self.sigma),
            "ratios": finite(self.ratios),
            "passed": self.passed,
            "reason": self.reason,
            "balanced": self.balanced,
            "precision": self.precision,
            "decided": self.decided(self.epsilon),
            "margin": self.margin(self.epsilon),
        }
        if self.separated.size:
            data["separated"] = [[float(v.real), float(v.imag)] for v in self.separated]
        return data


def _verdict(ratios: np.ndarray, redundant: str, epsilon: float, separated: np.ndarray) -> tuple[bool, str]:
    """Eq. 9, after the exact-redundancy test."""
    if redundant:
        return False, "uncontrollable or unobservable: " + redundant
    count = separated.size
    kept = f"; {count} rigid-body or undamped mode{'s' if count > 1 else ''} separated and kept" if count else ""
    worst = int(np.argmax(ratios)) if ratios.size else -1
    if worst >= 0 and ratios[worst] > 1.0 / epsilon:  # Eq. 9
        return False, (
            f"nearly redundant: sigma_{worst + 1}/sigma_{worst + 2} = {ratios[worst]:.6g} > "
            f"1/epsilon = {1.0 / epsilon:.6g}{kept}"
        )
    largest = f"largest ratio {ratios[worst]:.6g}" if worst >= 0 else "a single state"
    return True, f"controllable and observable: {largest} <= 1/epsilon = {1.0 / epsilon:.6g}{kept}"


def prepare(model: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalise a candidate for balancing (Eq. 3-4).

    D is dropped (Eq. 3: it changes neither controllability nor
    observability). Each column of B and each row of C is divided by its
    Euclidean norm (Eq. 4). A column or row at round-off level relative to
    the whole matrix (n eps ‖B‖, n eps ‖C‖) is exactly zero: normalising it
    would turn rounding, such as sin(π) = 1.2e-16 in a mode shape, into a
    unit coupling.

    Parameters
    ----------
    model : LinearModel
        The candidate.

    Returns
    -------
    A, B, C : ndarray
        A unchanged, B and C normalised.
    """
    return (model.A, *_normalise(model.B, model.C))


def _normalise(B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4 on B and C, round-off columns and rows zeroed first."""
    B, C = B.copy(), C.copy()
    B[:, _round_off_zero(B, 0, 0.0)] = 0.0
    C[_round_off_zero(C, 1, 0.0), :] = 0.0
    column_norms = np.linalg.norm(B, axis=0)
    row_norms = np.linalg.norm(C, axis=1)
    B[:, column_norms > 0] /= column_norms[column_norms > 0]
    C[row_norms > 0, :] /= row_norms[row_norms > 0, None]
    return B, C


def _normalised(B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4 on B and C without a column or row at round-off level: what
    :func:`_normalise` makes of them, with nothing to zero."""
    return B / column_norms(B), C / row_norms(C)[:, None]


def _ratios(values: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(values[1:] > 0, values[:-1] / np.where(values[1:] > 0, values[1:], 1.0), np.inf)


def check_controllability_observability(
    model: LinearModel,
    epsilon: float,
    *,
    sigma: str = "hankel",
    normalise: bool = True,
    redundancy: str = "basis_free",
    zero_atol: float = 0.0,
    unstable: str = "refuse",
    unstable_margin: float = UNSTABLE_MARGIN,
    froi: float | None = None,
    label: str = "",
    values: Spectrum | None = None,
) -> COCheck:
    """Decide whether a candidate passes the c/o check (Eq. 3-9).

    Parameters
    ----------
    model : LinearModel
        The candidate's state equations (Eq. 1).
    epsilon : float
        The separation tolerance ε; the candidate is eliminated if any
        σ_k/σ_(k+1) > 1/ε (Eq. 9).
    sigma : {"hankel", "sqrt_hankel"}, optional
        σ are the Hankel singular values (default, the text after Eq. 8), or
        their square roots (as Eq. 8 typesets them).
    normalise : bool, optional
        Normalise B and C before balancing (Eq. 4); default True.
    redundancy : {"basis_free", "gramian_rank"}, optional
        How completely uncontrollable or unobservable states are found.
        ``"basis_free"`` (default): a zero input column or output row, or a
        mode the PBH test finds unreached or unseen
        (:func:`exact_redundancy`). ``"gramian_rank"``: the literal test of
        Section 3.2.1, a rank-deficient gramian in the model's own
        coordinates; it depends on their scaling and is kept only for
        comparison.
    zero_atol : float, optional
        A column of B or row of C whose norm is at most this counts as zero,
        besides those at round-off level relative to the whole matrix.
    unstable : {"refuse", "separate"}, optional
        ``"refuse"`` (default, the paper's Eq. 1): a mode not clearly
        stable raises :class:`NotHurwitz`. ``"separate"``: modes whose real
        part is above -max(its rounding error, ``unstable_margin`` × FROI)
        are split off; Eq. 9 applies to the Hankel singular values of the
        stable part, and the separated modes are kept unless the PBH test
        finds one unreached or unseen.
    unstable_margin : float, optional
        Relative to the FROI; default :data:`UNSTABLE_MARGIN`.
    froi : float, optional
        The frequency range of interest, rad/s, for ``unstable_margin``.
    label : str, optional
        Names the candidate in errors.
    values : Spectrum, optional
        :func:`spectrum` of ``model.A``, if already computed.

    Returns
    -------
    COCheck

    Raises
    ------
    NotHurwitz
        With ``unstable="refuse"``, if A is not Hurwitz: the balanced
        realization does not exist.
    """
    if sigma not in SIGMA_READINGS:
        raise ValueError(f"sigma must be one of {SIGMA_READINGS}, not {sigma!r}")
    if redundancy not in REDUNDANCY_TESTS:
        raise ValueError(f"redundancy must be one of {REDUNDANCY_TESTS}, not {redundancy!r}")
    if unstable not in UNSTABLE_TREATMENTS:
        raise ValueError(f"unstable must be one of {UNSTABLE_TREATMENTS}, not {unstable!r}")
    empty = np.zeros(0)
    values = values if values is not None else spectrum(model.A)
    if unstable == "refuse":
        require_hurwitz(values, label)  # Eq. 1 holds for every candidate
        separated = np.zeros(values.eigenvalues.size, dtype=bool)
    else:
        separated = values.marginal(separation_floor(froi, unstable_margin))
    kept_modes = values.eigenvalues[separated]

    zero_b, zero_c = _round_off_zero(model.B, 0, zero_atol), _round_off_zero(model.C, 1, zero_atol)
    zero_inputs = [name for name, zero in zip(model.inputs, zero_b) if zero] if zero_b.any() else []
    zero_outputs = [name for name, zero in zip(model.outputs, zero_c) if zero] if zero_c.any() else []
    if model.A.shape[0] and (zero_inputs or zero_outputs):
        what = "; ".join(
            [f"input {name} drives no state" for name in zero_inputs]
            + [f"output {name} sees no state" for name in zero_outputs]
        )
        passed, reason = _verdict(empty, what, epsilon, kept_modes)
        return COCheck(empty, empty, passed, reason, False, what, kept_modes, epsilon)

    # No column of B or row of C is at round-off level here (their check
    # above, at zero_atol, covers Eq. 4's at 0): Eq. 4 divides by nonzero norms.
    A, B, C = (model.A, *_normalised(model.B, model.C)) if normalise else (model.A, model.B, model.C)
    if A.shape[0] == 0:
        return COCheck(empty, empty, True, "no states to check", False, "", kept_modes, epsilon)
    redundant, uncertain = pbh_test(A, B, C, values) if redundancy == "basis_free" else ("", False)
    hankel, factors_norm = stable_part(A, B, C, separated, values.eigenvalues)
    if redundancy == "gramian_rank":
        if separated.any():
            raise UserError(
                "options: redundancy = 'gramian_rank' needs unstable = 'refuse'; the rank of "
                "gramians that do not exist cannot be tested"
            )
        Lc, Lo = gramian_factors(A, B, C, label)
        n = A.shape[0]
        rank_c = np.linalg.matrix_rank(Lc @ Lc.T, hermitian=True)
        rank_o = np.linalg.matrix_rank(Lo.T @ Lo, hermitian=True)
        if rank_c < n or rank_o < n:
            redundant = f"gramian ranks {rank_c} (controllability) and {rank_o} (observability) of {n}"
    sigma_values = np.sqrt(hankel) if sigma == "sqrt_hankel" else hankel
    ratios = _ratios(sigma_values)
    delta = sigma_error(A, values, factors_norm) if not separated.any() else separated_error(hankel, values, separated)
    low, high = ratio_bounds(hankel, delta, sigma == "sqrt_hankel")
    passed, reason = _verdict(ratios, redundant, epsilon, kept_modes)
    return COCheck(
        sigma_values,
        ratios,
        passed,
        reason,
        True,
        redundant,
        kept_modes,
        epsilon,
        delta,
        low,
        high,
        pbh_uncertain=uncertain,
    )


def ratio_errors(
    model: LinearModel,
    *,
    sigma: str = "hankel",
    normalise: bool = True,
    unstable: str = "refuse",
    unstable_margin: float = UNSTABLE_MARGIN,
    froi: float | None = None,
    rotations: int = 2,
) -> np.ndarray:
    """An estimate of the rounding error of each σ_k/σ_(k+1).

    The ratios are invariant under an orthogonal change of state basis,
    while the rounding errors of computing them are not: the largest change
    of the ratios over ``rotations`` random orthogonal bases (seeded, so the
    estimate is reproducible) measures the error the conditioning of the
    candidate allows. It is an estimate, not a bound; on the stiff and the
    nearly undamped systems of the tests it is within a factor of a few of
    the error against 40-digit arithmetic.

    Parameters
    ----------
    model : LinearModel
        The candidate; further parameters as for
        :func:`check_controllability_observability`.
    rotations : int, optional
        How many random bases to compare; default 2.

    Returns
    -------
    ndarray
        Absolute error estimates, one per ratio (``inf`` where a ratio is).
    """

    def ratios_of(A, B, C):
        B, C = _normalise(B, C) if normalise else (B, C)
        if unstable == "separate":
            values = spectrum(A)
            separated, eigenvalues = values.marginal(separation_floor(froi, unstable_margin)), values.eigenvalues
        else:
            separated, eigenvalues = np.zeros(A.shape[0], dtype=bool), None
        hankel = stable_part_hankel_singular_values(A, B, C, separated, eigenvalues)
        return _ratios(np.sqrt(hankel) if sigma == "sqrt_hankel" else hankel)

    reference = ratios_of(model.A, model.B, model.C)
    rng = np.random.default_rng(0)
    spread = np.zeros(reference.shape)
    for _ in range(rotations):
        Q = np.linalg.qr(rng.standard_normal(model.A.shape))[0]
        rotated = ratios_of(Q.T @ model.A @ Q, Q.T @ model.B, model.C @ Q)
        if rotated.shape != reference.shape:
            return np.full(reference.shape, np.inf)
        with np.errstate(invalid="ignore"):
            spread = np.maximum(spread, np.abs(rotated - reference))
    floor = model.A.shape[0] * _EPS * np.abs(reference)
    return np.where(np.isfinite(reference), np.maximum(spread, floor), np.inf)
