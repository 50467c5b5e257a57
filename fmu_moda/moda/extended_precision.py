"""The Hankel singular values of a candidate in extended precision: the referee.

float64 decides most c/o verdicts (Eq. 9) with a wide margin. Where it does
not, because the deciding ratio lies within its rounding error of 1/ε or
rests on a σ below what float64 resolves, the verdict is taken from the
Hankel singular values of the same float64 matrices computed again with
hundreds of bits (python-flint's Arb, in C). Arb has no Lyapunov solver and
no SVD, so the gramians are formed in modal coordinates (Eq. 7 solved there):
with A = V Λ V⁻¹, b̃ = V⁻¹ B and c̃ = C V,

    W̃c_ij = -(b̃ b̃ᴴ)_ij / (λ_i + conj λ_j),   W̃o_ij = -(c̃ᴴ c̃)_ij / (conj λ_i + λ_j),

and σ_k² are the eigenvalues of W̃c W̃o, which are those of Wc Wo in any
basis. Separated modes (``unstable: separate``) are left out, which is the
additive decomposition G = G_stable + G_separated in modal form.

The eigendecompositions are Arb's approximate QR iterations, so a result is
trusted only as far as two precisions agree: the precision rises (128, 192,
288, … bits) and each σ² of the higher precision is taken within ± its
difference from the lower one's. A verdict is decided once these bounds put
the deciding ratio on one side of 1/ε: a candidate eliminated by one ratio
needs that ratio's σ resolved, not the smaller ones below it.

Measured (``benchmarks/bench_extended_precision.py``, one Hankel computation
of a uniform mass chain): n = 20 states 0.03 s with python-flint against
0.8-2.0 s for mpmath's eigendecomposition of A alone at 80 digits; n = 50
(to the same agreement) 0.9-4.6 s against 13-16 s; n = 80, 1.0 s (128 bits)
against 49 s. So python-flint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Without a verdict to decide, two precisions agree when every σ differs
#: by at most this, relatively.
AGREEMENT = 1e-9

#: The precisions tried, in bits, until two consecutive ones agree: each
#: 1.5 times the last, from the first that can hold the σ's span.
PRECISIONS = (128, 192, 288, 432, 648, 972, 1458)


def first_precision(span: float) -> int:
    """The first of :data:`PRECISIONS` for σ spanning ``span`` = σ_1/σ_n:
    σ² are computed (the eigenvalues of Wc Wo), so twice its bits, and 64
    more for the eigenvectors' conditioning and the agreement."""
    wanted = 64 + 2 * np.log2(max(span, 1.0)) if np.isfinite(span) else PRECISIONS[-2]
    return next((bits for bits in PRECISIONS if bits >= wanted), PRECISIONS[-2])


class NotDecided(Exception):
    """Extended precision could not compute the σ (a defective A, or no two
    precisions agreeing up to the largest)."""


@dataclass(frozen=True)
class ExtendedHankel:
    """Hankel singular values computed again in extended precision.

    Attributes
    ----------
    sigma : ndarray
        σ_1 ≥ … ≥ σ_n, rounded to float64.
    ratios : ndarray
        σ_k / σ_(k+1), computed in extended precision and rounded upwards to
        float64, so that Eq. 9's ``ratio > 1/ε`` in float64 fails wherever
        the exact ratio exceeds a float64 1/ε (a ratio 1 + 2.5e-21 stays
        above 1). ``inf`` where σ_(k+1) is zero to the precision.
    ratio_low, ratio_high : ndarray
        Bounds of each ratio, rounded upwards to float64 (so that comparing
        them with a float64 1/ε gives what the exact bounds give): every
        σ_k² of the higher precision taken
        within ± its difference from the lower one's (an upper estimate of
        the lower precision's error, and so of the higher's). A σ too small
        for either precision has an upper bound but no lower one: its ratio
        is bounded below, not above (``inf``).
    bits : int
        The precision of the values kept.
    """

    sigma: np.ndarray
    ratios: np.ndarray
    ratio_low: np.ndarray
    ratio_high: np.ndarray
    bits: int


def hankel_singular_values(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    boundary: float = 0.0,
    sigma: str = "hankel",
    threshold: float | None = None,
    span: float = 1.0,
) -> ExtendedHankel:
    """The Hankel singular values of (A, B, C) in extended precision.

    Parameters
    ----------
    A, B, C : ndarray
        The float64 system (B and C as Eq. 4 normalised them), taken as exact.
    boundary : float, optional
        Only the modes with Re λ < boundary count (the stable part, where
        ``unstable: separate`` split modes off); default 0.
    sigma : {"hankel", "sqrt_hankel"}
        Reading 1: σ are the Hankel singular values or their square roots.
    threshold : float, optional
        1/ε of the verdict wanted: the precision rises until Eq. 9 is
        decided there whatever the ratios' errors (:func:`decides`), as far
        as :data:`PRECISIONS` go. A candidate eliminated by one ratio needs
        only that ratio's σ resolved, not the tiny ones below it. Without
        it, until two precisions agree to :data:`AGREEMENT` on every σ.
    span : float, optional
        σ_1/σ_n as far as float64 knows (at least its resolution): where
        to start (:func:`first_precision`).

    Returns
    -------
    ExtendedHankel

    Raises
    ------
    NotDecided
        If no two precisions agree, or A's eigenvectors are singular.

    Examples
    --------
    >>> hankel_singular_values(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]])).sigma
    array([0.25])
    """
    import flint

    previous = None
    saved = flint.ctx.prec
    try:
        for bits in PRECISIONS[PRECISIONS.index(first_precision(span)) :]:
            flint.ctx.prec = bits
            current = _squares(flint, A, B, C, float(boundary))
            if previous is not None and len(current) == len(previous):
                result = _result(flint, previous, current, sigma, bits)
                if threshold is not None and decides(result, threshold):
                    return result
                if _agreement(flint, previous, current) <= AGREEMENT and (threshold is None or bits == PRECISIONS[-1]):
                    return result
            previous = current
    finally:
        flint.ctx.prec = saved
    raise NotDecided(f"no two precisions up to {PRECISIONS[-1]} bits agree on the Hankel singular values")


def _squares(flint, A, B, C, boundary: float) -> list:
    """σ_k² (Arb reals, largest first) of the modes with Re λ < boundary."""
    n = A.shape[0]
    values, vectors = arb_eig(flint.acb_mat(flint.arb_mat(A.tolist())), right=True)
    try:
        b = arb_solve(vectors, flint.acb_mat(B.tolist()))  # b̃ = V⁻¹ B
    except ZeroDivisionError:
        raise NotDecided("the eigenvectors of A are singular to working precision (a defective A)") from None
    c = arb_product(flint.acb_mat(C.tolist()), vectors)  # c̃ = C V
    modes = [i for i in range(n) if float(values[i].real.mid()) < boundary]
    m, p, size = B.shape[1], C.shape[0], len(modes)
    if size == 0:
        return []
    controllability, observability = flint.acb_mat(size, size), flint.acb_mat(size, size)
    zero = flint.acb(0)
    for row, i in enumerate(modes):
        for column, j in enumerate(modes):
            # Eq. 7 in modal coordinates: A W + W Aᴴ + b̃ b̃ᴴ = 0, elementwise.
            reach = sum((b[i, k] * b[j, k].conjugate() for k in range(m)), zero)
            controllability[row, column] = -reach / (values[i] + values[j].conjugate())
            seen = sum((c[k, i].conjugate() * c[k, j] for k in range(p)), zero)
            observability[row, column] = -seen / (values[i].conjugate() + values[j])
    squares = arb_eig(arb_product(controllability, observability))
    # Hermitian positive semidefinite products' eigenvalues: real, ≥ 0;
    # what QR leaves of the imaginary parts and of negative zeros is rounding.
    reals = [abs(value.real.mid()) for value in squares]
    return sorted(reals, key=lambda x: -float(x))


def arb_eig(matrix, right: bool = False):
    """Arb's eigenvalues (and right eigenvectors) of an ``acb_mat``, by its
    approximate QR iterations: one of the three calls into Arb that the
    referee's time is spent in (the benchmarks time them as its solver)."""
    return matrix.eig(right=right, algorithm="approx")


def arb_solve(matrix, right_side):
    """``matrix⁻¹ right_side`` in Arb."""
    return matrix.solve(right_side)


def arb_product(left, right):
    """``left @ right`` in Arb."""
    return left * right


def _agreement(flint, previous: list, current: list) -> float:
    """The largest relative difference of σ² between two precisions."""
    return max(
        (
            float((abs(a - b) / abs(b)).mid()) if b != 0 else (0.0 if a == 0 else np.inf)
            for a, b in zip(previous, current)
        ),
        default=0.0,
    )


def _result(flint, previous: list, current: list, reading: str, bits: int) -> ExtendedHankel:
    """σ and their ratios from the higher precision's σ², with bounds from
    each σ² within ± its difference from the lower precision's."""
    power = 0.25 if reading == "sqrt_hankel" else 0.5  # ratio of σ from the ratio of σ²
    sigma = np.array([float(square.sqrt().mid()) ** (2 * power) for square in current], dtype=float)
    ratios, low, high = [], [], []
    for k in range(len(current) - 1):
        upper, lower = current[k], current[k + 1]
        d_upper, d_lower = abs(upper - previous[k]), abs(lower - previous[k + 1])
        ratios.append(_float_up((upper / lower) ** power) if lower > 0 else np.inf)
        smallest = upper - d_upper
        # Both bounds rounded upwards: for a float64 1/ε, "bound > 1/ε" and
        # "bound <= 1/ε" then hold of the rounded bound exactly when of the exact one.
        low.append(_float_up((smallest / (lower + d_lower)) ** power) if smallest > 0 else 0.0)
        high.append(_float_up(((upper + d_upper) / (lower - d_lower)) ** power) if lower - d_lower > 0 else np.inf)
    return ExtendedHankel(
        sigma, np.asarray(ratios, dtype=float), np.asarray(low, dtype=float), np.asarray(high, dtype=float), bits
    )


def _float_up(value) -> float:
    """An Arb value's midpoint rounded upwards to float64: Eq. 9's ``ratio >
    1/ε`` then fails in float64 wherever the exact ratio exceeds a float64
    1/ε (a ratio 1 + 6e-17 stays above 1)."""
    import flint

    rounded = float(value.mid())
    return float(np.nextafter(rounded, np.inf)) if value.mid() > flint.arb(rounded) else rounded


def referee(check, model, epsilon: float, *, sigma: str = "hankel", normalise: bool = True):
    """The c/o check of a candidate decided again in extended precision.

    Parameters
    ----------
    check : COCheck
        The float64 check, which float64 did not decide at ``epsilon``.
    model : LinearModel
        The candidate.
    epsilon : float
        The ε whose verdict is wanted; the precision rises until the
        deciding ratio is decided there, as far as :data:`PRECISIONS` go.
    sigma, normalise
        As for :func:`~fmu_moda.moda.controllability.check_controllability_observability`.

    Returns
    -------
    COCheck
        With the extended σ and ratios, their bounds, and ``bits``. A mode
        the PBH test called redundant within its tolerance's uncertainty is
        then judged by Eq. 9 on these σ; it stays redundant only if its σ is
        zero at this precision.

    Raises
    ------
    NotDecided
        If extended precision cannot compute the σ.
    """
    from dataclasses import replace

    from .controllability import prepare
    from .hankel import separation_boundary

    A, B, C = prepare(model) if normalise else (model.A, model.B, model.C)
    boundary = 0.0
    if check.separated.size:
        real = np.sort(np.linalg.eigvals(A).real)
        boundary = separation_boundary(real, A.shape[0] - check.separated.size)
    hankel = check.sigma**2 if sigma == "sqrt_hankel" else check.sigma
    span = hankel[0] / max(hankel[-1], check.sigma_error, np.finfo(float).tiny) if hankel.size else 1.0
    result = hankel_singular_values(A, B, C, boundary, sigma, threshold=1.0 / epsilon, span=span)
    redundant = check.redundant if check.redundant and np.isinf(result.ratios).any() else ""
    if redundant:
        redundant += f" (sigma zero in {result.bits}-bit arithmetic)"
    extended = replace(
        check,
        sigma=result.sigma,
        ratios=result.ratios,
        redundant=redundant,
        sigma_error=0.0,
        ratio_low=result.ratio_low,
        ratio_high=result.ratio_high,
        bits=result.bits,
        pbh_uncertain=False,
    )
    return extended.at(epsilon)


def decides(result: ExtendedHankel, threshold: float) -> bool:
    """Whether Eq. 9 at 1/ε = ``threshold`` is decided whatever the ratios'
    errors: every ratio's upper end at most 1/ε, or one's lower end above."""
    if not result.ratios.size:
        return True
    return bool(result.ratio_low.max() > threshold or result.ratio_high.max() <= threshold)


def certified_check(model, epsilon: float, **options):
    """:func:`~fmu_moda.moda.controllability.check_controllability_observability`,
    its verdict decided again in extended precision where float64 does not
    decide it (:func:`referee`). Options as for that function."""
    from .controllability import check_controllability_observability

    check = check_controllability_observability(model, epsilon, **options)
    if not check.balanced or check.decided(epsilon):
        return check
    try:
        return referee(
            check, model, epsilon, sigma=options.get("sigma", "hankel"), normalise=options.get("normalise", True)
        )
    except NotDecided:
        return check
