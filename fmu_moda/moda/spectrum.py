"""The eigenvalues of a candidate's A, how far rounding may have moved them, and the Hurwitz check.

IO-MODA applies to stable candidates (Walker, Stein & Ulsoy 2000, Eq. 1).
Whether an eigenvalue is stable is decided against its own rounding error,
estimated from its condition number on A balanced by diagonal scaling
(:class:`Spectrum`), so that neither the units of the states nor a fast
mode beside a slow one make a stable candidate look marginal. A candidate
that is not Hurwitz raises :class:`NotHurwitz`; with ``unstable: separate``
the marginal modes are split off instead (:func:`separation_floor`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import UserError
from .norms import column_norms, one_norm

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class Spectrum:
    """The eigenvalues of A with what the checks need to trust them.

    Attributes
    ----------
    eigenvalues : ndarray of complex
    right, left : ndarray of complex
        Unit right and left eigenvectors, one per column, of the balanced
        matrix S⁻¹ A S (those of A are S v and S⁻¹ w).
    condition : ndarray
        κ_i = 1 / |w_iᴴ v_i|, the condition number of each eigenvalue of
        the balanced matrix.
    error : ndarray
        An estimate of each eigenvalue's rounding error, computed on A
        balanced by diagonal scaling: κ_i δ_i + eps |λ_i| with
        δ_i = ‖A v_i - λ_i v_i‖ + n eps ‖|A| |v_i|‖, the residual of the
        computed pair and the rounding of computing it, and κ_i the
        eigenvalue's condition number; at most sqrt(δ_i ‖A‖), the error of a
        defective double eigenvalue. It is relative to each eigenvalue: an
        eigenvalue of -1e-13 beside one of -1e3 in a diagonal A is exact.
    scaling : ndarray
        The diagonal of S, powers of two chosen by LAPACK's balancing
        (``scipy.linalg.matrix_balance``), so that rows and columns of
        S⁻¹ A S have comparable norms whatever the units of the states.
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    condition: np.ndarray
    error: np.ndarray
    scaling: np.ndarray

    def marginal(self, floor: float = 0.0) -> np.ndarray:
        """Which eigenvalues are not clearly stable: Re λ_i ≥ -max(error_i, floor)."""
        return self.eigenvalues.real >= -np.maximum(self.error, floor)


def spectrum(A: np.ndarray) -> Spectrum:
    """The eigenvalues of A, their eigenvectors, conditioning and rounding error.

    Parameters
    ----------
    A : ndarray
        A square matrix without NaN or Inf.

    Returns
    -------
    Spectrum

    Examples
    --------
    >>> s = spectrum(np.diag([-1e-13, -1e3]))
    >>> bool(s.marginal().any())
    False
    """
    n = A.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        finite = np.isfinite(A.sum())
    if not finite:  # a NaN or Inf entry, or a sum that overflows: look closer
        require_finite(A=A)
    if n == 0:
        empty = np.zeros(0, dtype=complex)
        return Spectrum(
            empty, np.zeros((0, 0), complex), np.zeros((0, 0), complex), np.zeros(0), np.zeros(0), np.zeros(0)
        )
    # Diagonal scaling by powers of two (exact) first, so that the rounding
    # estimate reflects the balanced matrix LAPACK works on, not the
    # arbitrary scaling of the states.
    balanced, (scaling, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    values, left, right = scipy.linalg.eig(balanced, left=True, right=True)
    right, left = right / column_norms(right), left / column_norms(left)
    with np.errstate(divide="ignore"):
        condition = np.minimum(1.0 / np.abs(np.einsum("ij,ij->j", left.conj(), right)), 1.0 / _EPS)
    residual = column_norms(balanced @ right - right * values)
    perturbation = residual + n * _EPS * column_norms(np.abs(balanced) @ np.abs(right))
    # First order, κ δ, for simple eigenvalues; at most sqrt(δ ‖A‖), the
    # error of a defective double eigenvalue, where κ is meaningless.
    error = np.minimum(condition * perturbation, np.sqrt(perturbation * one_norm(balanced))) + _EPS * np.abs(values)
    return Spectrum(values, right, left, condition, error, scaling)


class NotHurwitz(UserError):
    """A candidate's A has an eigenvalue on or right of the imaginary axis.

    IO-MODA needs stable candidates (Eq. 1): their gramians, and so the
    balanced realization, do not exist otherwise. An eigenvalue counts as
    not stable when its real part is not below minus its own rounding error
    (:attr:`Spectrum.error`).

    Attributes
    ----------
    label : str
        The candidate, e.g. its component variants.
    eigenvalues : ndarray of complex
        All eigenvalues of A.
    margins : ndarray
        The margin each eigenvalue's real part had to be below.
    """

    def __init__(self, label: str, eigenvalues: np.ndarray, margins: np.ndarray | None = None):
        self.label = label
        self.eigenvalues = np.asarray(eigenvalues, dtype=complex)
        self.margins = np.zeros(self.eigenvalues.size) if margins is None else np.asarray(margins, dtype=float)
        bad = self.eigenvalues.real >= -self.margins
        listed = ", ".join(f"{value.real + 0.0:.6g}{value.imag + 0.0:+.6g}j" for value in self.eigenvalues[bad])
        margin = float(self.margins[bad].max(initial=0.0))
        super().__init__(
            f"{label or 'candidate'}: A is not Hurwitz, eigenvalues {listed} are not in the open left "
            f"half-plane (real part not below -{margin:.2g}, their rounding error); IO-MODA applies to stable "
            "candidates only, so fix the parameters or the connections of these component variants, or, for "
            "rigid-body or undamped modes, set options: {unstable: separate}"
        )

    def __reduce__(self):
        return type(self), (self.label, self.eigenvalues, self.margins)


def require_hurwitz(values: Spectrum | np.ndarray, label: str = "") -> None:
    """Raise :class:`NotHurwitz` unless every eigenvalue is clearly stable.

    Given plain eigenvalues (no eigenvectors), each one's margin is
    n eps |λ_i|, relative to itself.
    """
    if not isinstance(values, Spectrum):
        values = np.asarray(values, dtype=complex)
        margins = values.size * _EPS * np.abs(values)
    else:
        values, margins = values.eigenvalues, values.error
    if values.size and (values.real >= -margins).any():
        raise NotHurwitz(label, values, margins)


def separation_floor(froi: float | None, margin: float) -> float:
    """The real part above -floor at which ``unstable: separate`` separates a mode."""
    return margin * froi if froi else 0.0


def require_finite(**matrices) -> None:
    """A UserError, not numpy's ValueError, for a matrix with NaN or Inf."""
    for name, matrix in matrices.items():
        if not np.all(np.isfinite(matrix)):
            raise UserError(
                f"{name} has NaN or Inf entries; a model must be finite (check the linearisation "
                "or the parameters it came from)"
            )
