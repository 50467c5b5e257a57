"""Gramian factors and Hankel singular values: the balanced realization (Eq. 5-8).

The Hankel singular values, the diagonal of the balanced gramian, are
computed by the square-root method: Cholesky factors of both gramians
(Eq. 7) straight from Hammarling's method (SLICOT SB03OD through slycot),
sharing one real Schur form of A, then the SVD of their product. Where
rigid-body, undamped or unstable modes are separated (``unstable:
separate``), those of the stable part come from SLICOT AB09MD, the
boundary between the two parts placed by :func:`separation_boundary`.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg
from slycot import ab09md, sb03od

from ..errors import UserError
from .norms import frobenius
from .spectrum import require_finite, require_hurwitz


def _factor(matrix: np.ndarray, n: int) -> np.ndarray:
    """An n-by-n matrix R with R.T @ R == matrix.T @ matrix, for SB03OD.

    The slycot wrapper takes the right-hand-side factor as an n-by-n array.
    Fewer rows are padded with zeros; more rows are compressed exactly by a
    QR factorisation.
    """
    rows = matrix.shape[0]
    if rows > n:
        return scipy.linalg.qr(matrix, mode="r")[0][:n, :]
    padded = np.zeros((n, n))
    padded[:rows, :] = matrix
    return padded


def schur_eigenvalues(schur: np.ndarray) -> np.ndarray:
    """The eigenvalues of a matrix read off its standardised real Schur form.

    LAPACK standardises each 2-by-2 block to [[a, b], [c, a]] with b c < 0,
    whose eigenvalues are a ± i sqrt(-b c).
    """
    values = schur.diagonal().astype(complex)
    starts = np.flatnonzero(schur.diagonal(-1))
    imaginary = np.sqrt(np.maximum(-schur[starts, starts + 1] * schur[starts + 1, starts], 0.0))
    values[starts] += 1j * imaginary
    values[starts + 1] -= 1j * imaginary
    return values


def gramian_factors(A: np.ndarray, B: np.ndarray, C: np.ndarray, label: str = ""):
    """Cholesky factors of the controllability and observability gramians (Eq. 7).

    Solves A Wc + Wc Aᵀ + B Bᵀ = 0 and Aᵀ Wo + Wo A + Cᵀ C = 0 for
    Wc = Lc Lcᵀ and Wo = Loᵀ Lo directly in factored form with Hammarling's
    method (SLICOT SB03OD), sharing one real Schur factorisation of A.

    Parameters
    ----------
    A, B, C : ndarray
        A stable system of shapes (n, n), (n, m), (p, n).
    label : str, optional
        Names the candidate in a :class:`NotHurwitz` error.

    Returns
    -------
    Lc, Lo : ndarray
        n-by-n triangular factors with Wc = Lc Lcᵀ and Wo = Loᵀ Lo.

    Raises
    ------
    NotHurwitz
        If A is not Hurwitz.
    """
    n = A.shape[0]
    schur, vectors = scipy.linalg.schur(A, output="real")
    require_hurwitz(schur_eigenvalues(schur), label)  # Eq. 1
    # trans='T' solves A X + X Aᵀ = -scale² B Bᵀ with X = U Uᵀ.
    Lc, scale_c, _ = sb03od(n, n, schur, vectors, _factor(B.T, n).T, "C", fact="F", trans="T")
    # trans='N' solves Aᵀ X + X A = -scale² Cᵀ C with X = Uᵀ U.
    Lo, scale_o, _ = sb03od(n, n, schur, vectors, _factor(C, n), "C", fact="F", trans="N")
    return Lc / scale_c, Lo / scale_o


def hankel_singular_values(A: np.ndarray, B: np.ndarray, C: np.ndarray, label: str = "") -> np.ndarray:
    """Hankel singular values by the square-root method, largest first.

    They are the diagonal of the balanced gramian (Eq. 8, read as in the
    text after it): the singular values of Lo Lc, where Wc = Lc Lcᵀ and
    Wo = Loᵀ Lo are the gramians' Cholesky factors.

    Parameters
    ----------
    A, B, C : ndarray
        A stable system.
    label : str, optional
        Names the candidate in a :class:`NotHurwitz` error.

    Returns
    -------
    ndarray
        The n Hankel singular values, non-increasing.

    Examples
    --------
    >>> hankel_singular_values(np.array([[-2.0]]), np.array([[1.0]]), np.array([[1.0]]))
    array([0.25])
    """
    require_finite(A=A, B=B, C=C)
    if A.shape[0] == 0:
        return np.zeros(0)
    Lc, Lo = gramian_factors(A, B, C, label)
    return scipy.linalg.svdvals(Lo @ Lc)


def stable_part_hankel_singular_values(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, separated: np.ndarray, eigenvalues: np.ndarray | None = None
) -> np.ndarray:
    """Hankel singular values of the stable part, the ``separated`` modes split off.

    The additive stable/unstable decomposition G = G_stable + G_separated
    (as MATLAB's ``stabsep``) and the square-root Hankel singular values of
    G_stable are SLICOT AB09MD's (through slycot), with the boundary α
    placed midway between the separated modes and the rest.

    Parameters
    ----------
    A, B, C : ndarray
        The system.
    separated : ndarray of bool
        Which eigenvalues of :func:`spectrum` (A) are separated.
    eigenvalues : ndarray, optional
        The eigenvalues of A, if already computed.

    Returns
    -------
    ndarray
        The Hankel singular values of the stable part, non-increasing.
    """
    return stable_part(A, B, C, separated, eigenvalues)[0]


def stable_part(A, B, C, separated, eigenvalues=None) -> tuple[np.ndarray, float]:
    """:func:`stable_part_hankel_singular_values` and ‖Lo‖ ‖Lc‖ (σ_1 where
    AB09MD separated modes and gives no factors), for :func:`sigma_error`."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if not separated.any():
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(A.sum() + B.sum() + C.sum())
        if not finite:  # a NaN or Inf entry, or a sum that overflows: look closer
            require_finite(A=A, B=B, C=C)
        Lc, Lo = gramian_factors(A, B, C)
        return scipy.linalg.svdvals(Lo @ Lc), float(frobenius(Lc) * frobenius(Lo))
    if separated.all():
        return np.zeros(0), 0.0
    real = np.sort((np.linalg.eigvals(A) if eigenvalues is None else eigenvalues).real)
    kept = n - int(separated.sum())
    # The kept modes are the `kept` leftmost; the boundary lies between.
    alpha = separation_boundary(real, kept)
    if not real[kept - 1] < alpha <= real[kept]:
        raise UserError(
            f"the rigid-body or undamped modes cannot be told apart from the stable ones "
            f"(real parts {real[kept - 1]:.3g} and {real[kept]:.3g}); set options.unstable_margin "
            "so that they fall clearly on either side"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # iwarn 1: a non-minimal stable part, as Eq. 9 expects to see
        _, _, _, _, stable, hsv = ab09md("C", "B", "N", n, m, p, A.copy(), B.copy(), C.copy(), alpha=alpha, nr=n)
    if stable != kept:
        raise AssertionError(f"AB09MD split {stable} stable states where {kept} were expected")
    hankel = np.asarray(hsv[:stable], dtype=float)
    return hankel, float(hankel[0]) if hankel.size else 0.0


def separation_boundary(real: np.ndarray, kept: int) -> float:
    """The real part between the ``kept`` leftmost modes and the rest
    (AB09MD's α), from the sorted real parts of the eigenvalues."""
    return min(0.5 * (real[kept - 1] + real[kept]), 0.0)
