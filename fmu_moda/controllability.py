"""The controllability/observability (c/o) check of one candidate model.

IO-MODA (Walker, Stein & Ulsoy 2000, Section 3.2.1) eliminates a candidate
whose states are exactly or nearly redundant for the chosen inputs and
outputs. The steps, with the paper's equation numbers:

1. Prepare (Eq. 3-4): drop D, divide each column of B and each row of C by
   its norm, so that no input-output pair dominates numerically.
2. Balance (Eq. 5-8): the diagonal of the balanced gramian W = diag(σ) holds
   the Hankel singular values. They are computed by the square-root method:
   Cholesky factors of both gramians straight from Hammarling's method
   (SLICOT SB03OD through slycot), then the SVD of their product. Unlike
   square roots of the eigenvalues of Wc·Wo, this keeps small σ accurate
   well below 1e-8 of the largest, which the ratios of stiff systems need.
3. Test (Eq. 9): eliminate the candidate if any adjacent ratio
   σ_k / σ_(k+1) exceeds 1/ε.

Exact redundancy (completely uncontrollable or unobservable states) is tested
without reference to the state basis: an input column or output row that is
zero, or a Hankel singular value below a tolerance relative to the largest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from slycot import sb03od

from .errors import UserError
from .linear_model import LinearModel

#: Names of the readings of σ (reading 1 of the example): the Hankel singular
#: values themselves, or their square roots as Eq. 8 typesets them.
SIGMA_READINGS = ("hankel", "sqrt_hankel")

#: Names of the exact-redundancy tests (reading 3 of the example).
REDUNDANCY_TESTS = ("basis_free", "gramian_rank")


class NotHurwitz(UserError):
    """A candidate's A has an eigenvalue on or right of the imaginary axis.

    IO-MODA needs stable candidates (Eq. 1): their gramians, and so the
    balanced realization, do not exist otherwise.

    Attributes
    ----------
    label : str
        The candidate, e.g. its component variants.
    eigenvalues : ndarray of complex
        All eigenvalues of A.
    """

    def __init__(self, label: str, eigenvalues: np.ndarray):
        self.label = label
        self.eigenvalues = np.asarray(eigenvalues, dtype=complex)
        margin = hurwitz_margin(self.eigenvalues.size, np.abs(self.eigenvalues).max(initial=0.0))
        listed = ", ".join(f"{value.real + 0.0:.6g}{value.imag + 0.0:+.6g}j"
                           for value in self.eigenvalues[self.eigenvalues.real >= margin])
        super().__init__(
            f"{label or 'candidate'}: A is not Hurwitz, eigenvalues {listed} are not in the open left "
            "half-plane; IO-MODA applies to stable candidates only, so fix the parameters or the "
            "connections of these component variants")

    def __reduce__(self):
        return type(self), (self.label, self.eigenvalues)


def hurwitz_margin(n: int, scale: float) -> float:
    """Real part at or above which an eigenvalue counts as not stable.

    An eigenvalue this close to the imaginary axis (a free rigid-body mode,
    say) cannot be told from a marginal one: the backward error of computed
    eigenvalues is of the order of n·eps·|A|, and ``scale`` stands for |A|.
    """
    return -n * np.finfo(float).eps * max(1.0, float(scale))


def require_hurwitz(eigenvalues: np.ndarray, label: str = "") -> None:
    """Raise :class:`NotHurwitz` unless every eigenvalue is clearly stable."""
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    if eigenvalues.size and eigenvalues.real.max() >= hurwitz_margin(eigenvalues.size,
                                                                      np.abs(eigenvalues).max()):
        raise NotHurwitz(label, eigenvalues)


@dataclass(frozen=True, eq=False)
class COCheck:
    """The outcome of the controllability/observability check of one candidate.

    Attributes
    ----------
    sigma : ndarray
        σ_1 ≥ σ_2 ≥ … ≥ σ_n, the diagonal of the balanced gramian (Eq. 8) in
        the chosen reading; empty if the check stopped before balancing.
    ratios : ndarray
        σ_k / σ_(k+1) for k = 1 … n-1 (Eq. 9); ``inf`` where σ_(k+1) is 0.
    passed : bool
        True if the candidate is kept.
    reason : str
        Why it passed or was eliminated, in one line.
    balanced : bool
        True if a balanced realization was computed (the costly part).
    """

    sigma: np.ndarray
    ratios: np.ndarray
    passed: bool
    reason: str
    balanced: bool

    @property
    def largest_ratio(self) -> float:
        """max σ_k/σ_(k+1), or 0 for fewer than two states."""
        return float(self.ratios.max()) if self.ratios.size else 0.0

    def to_dict(self) -> dict:
        """JSON-ready data (``inf`` ratios as the string ``"inf"``)."""
        finite = lambda values: [float(v) if np.isfinite(v) else "inf" for v in values]
        return {"sigma": finite(self.sigma), "ratios": finite(self.ratios),
                "passed": self.passed, "reason": self.reason, "balanced": self.balanced}


def prepare(model: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalise a candidate for balancing (Eq. 3-4).

    D is dropped (Eq. 3: it changes neither controllability nor
    observability). Each column of B and each row of C is divided by its
    Euclidean norm (Eq. 4); a zero column or row is left zero.

    Parameters
    ----------
    model : LinearModel
        The candidate.

    Returns
    -------
    A, B, C : ndarray
        A unchanged, B and C normalised.
    """
    B, C = model.B.copy(), model.C.copy()
    column_norms = np.linalg.norm(B, axis=0)
    row_norms = np.linalg.norm(C, axis=1)
    B[:, column_norms > 0] /= column_norms[column_norms > 0]
    C[row_norms > 0, :] /= row_norms[row_norms > 0, None]
    return model.A, B, C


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
    if A.shape[0] == 0:
        return np.zeros(0)
    Lc, Lo = gramian_factors(A, B, C, label)
    return scipy.linalg.svdvals(Lo @ Lc)


def check_controllability_observability(
        model: LinearModel, epsilon: float, *, sigma: str = "hankel", normalise: bool = True,
        redundancy: str = "basis_free", redundancy_rtol: float = 1e-12, zero_atol: float = 0.0,
        label: str = "") -> COCheck:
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
        Hankel singular value below ``redundancy_rtol`` times the largest.
        ``"gramian_rank"``: the literal test of Section 3.2.1, a
        rank-deficient gramian in the model's own coordinates; it depends on
        their scaling and is kept only for comparison.
    redundancy_rtol : float, optional
        Relative tolerance of the basis-free test: a σ below this fraction
        of σ_1 is zero to working precision. The SVD behind σ is accurate to
        a small multiple of eps·σ_1; exactly redundant modes hidden in random,
        badly conditioned bases came out between 1e-25 and about 1e-12 of
        σ_1. The default 1e-12 (some 5000 eps) sits at the top of that range;
        anything it misses is eliminated by Eq. 9 with any usual ε.
    zero_atol : float, optional
        A column of B or row of C whose norm is at most this counts as zero.
        Default 0 (exact zeros, as analytic models give); models linearised
        numerically may need a small value, in their own units.
    label : str, optional
        Names the candidate in errors.

    Returns
    -------
    COCheck

    Raises
    ------
    NotHurwitz
        If A is not Hurwitz: the balanced realization does not exist.
    """
    if sigma not in SIGMA_READINGS:
        raise ValueError(f"sigma must be one of {SIGMA_READINGS}, not {sigma!r}")
    if redundancy not in REDUNDANCY_TESTS:
        raise ValueError(f"redundancy must be one of {REDUNDANCY_TESTS}, not {redundancy!r}")
    empty = np.zeros(0)
    zero_inputs = [name for name, column in zip(model.inputs, model.B.T) if np.linalg.norm(column) <= zero_atol]
    zero_outputs = [name for name, row in zip(model.outputs, model.C) if np.linalg.norm(row) <= zero_atol]
    if model.A.shape[0] and (zero_inputs or zero_outputs):
        require_hurwitz(np.linalg.eigvals(model.A), label)  # Eq. 1 holds for every candidate
        what = ([f"input {name} drives no state" for name in zero_inputs]
                + [f"output {name} sees no state" for name in zero_outputs])
        return COCheck(empty, empty, False, "uncontrollable or unobservable: " + "; ".join(what), False)

    A, B, C = prepare(model) if normalise else (model.A, model.B, model.C)
    if A.shape[0] == 0:
        return COCheck(empty, empty, True, "no states to check", False)
    Lc, Lo = gramian_factors(A, B, C, label)
    hankel = scipy.linalg.svdvals(Lo @ Lc)
    values = np.sqrt(hankel) if sigma == "sqrt_hankel" else hankel
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(values[1:] > 0, values[:-1] / np.where(values[1:] > 0, values[1:], 1.0), np.inf)

    if redundancy == "basis_free":
        if hankel[-1] <= redundancy_rtol * hankel[0]:
            return COCheck(values, ratios, False,
                           f"uncontrollable or unobservable: Hankel singular value {hankel[-1]:.3g} is below "
                           f"{redundancy_rtol:g} of the largest {hankel[0]:.3g} (zero to working precision)",
                           True)
    else:
        n = A.shape[0]
        rank_c = np.linalg.matrix_rank(Lc @ Lc.T, hermitian=True)
        rank_o = np.linalg.matrix_rank(Lo.T @ Lo, hermitian=True)
        if rank_c < n or rank_o < n:
            return COCheck(values, ratios, False,
                           f"uncontrollable or unobservable: gramian ranks {rank_c} (controllability) and "
                           f"{rank_o} (observability) of {n}", True)

    worst = int(np.argmax(ratios)) if ratios.size else -1
    if worst >= 0 and ratios[worst] > 1.0 / epsilon:  # Eq. 9
        return COCheck(values, ratios, False,
                       f"nearly redundant: sigma_{worst + 1}/sigma_{worst + 2} = {ratios[worst]:.6g} > "
                       f"1/epsilon = {1.0 / epsilon:.6g}", True)
    largest = f"largest ratio {ratios[worst]:.6g}" if worst >= 0 else "a single state"
    return COCheck(values, ratios, True, f"controllable and observable: {largest} <= 1/epsilon = "
                                         f"{1.0 / epsilon:.6g}", True)
