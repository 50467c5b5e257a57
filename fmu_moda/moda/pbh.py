"""The exact-redundancy test: a mode no input reaches or no output sees.

The Popov-Belevitch-Hautus eigenvector test of Section 3.2.1's exact
redundancy, made basis-free: it works on the eigenvectors of A balanced by
diagonal scaling (:class:`~fmu_moda.moda.spectrum.Spectrum`) and does not
depend on the number of states, unlike a threshold on the smallest Hankel
singular value. Eigenvalues that agree to :data:`CLUSTER_RTOL` are tested
together, by the span of their eigenvectors.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .norms import column_norms, frobenius, row_norms
from .spectrum import Spectrum, spectrum

_EPS = np.finfo(float).eps


def _spectral_norm(matrix: np.ndarray) -> float:
    """‖M‖₂; of a single row or column its Euclidean length, without the SVD."""
    return float(frobenius(matrix) if min(matrix.shape) == 1 else np.linalg.norm(matrix, 2))


def _clusters(values: np.ndarray) -> list[np.ndarray]:
    """Indices of eigenvalues grouped where they agree to 1e-8 relative:
    there single eigenvectors are ill-determined, their span is not."""
    groups = _groups(values)
    return list(np.arange(values.size)[:, None]) if groups is None else groups


def _groups(values: np.ndarray) -> list[np.ndarray] | None:
    """:func:`_clusters`, or None where no two agree (each eigenvalue a group of its own)."""
    scale = np.maximum(np.abs(values), np.finfo(float).tiny)
    close = np.abs(values[:, None] - values[None, :]) <= CLUSTER_RTOL * np.maximum(scale[:, None], scale[None, :])
    if np.count_nonzero(close) == values.size:  # no two agree: each eigenvalue is a group of its own
        return None
    groups, seen = [], np.zeros(values.size, dtype=bool)
    for i in range(values.size):
        if not seen[i]:
            members = np.flatnonzero(close[i] & ~seen)
            seen[members] = True
            groups.append(members)
    return groups


#: Eigenvalues that agree to this relative tolerance are tested together.
CLUSTER_RTOL = 1e-8

#: An eigenvector coupling below REDUNDANCY_FACTOR · n eps κ_i is zero.
REDUNDANCY_FACTOR = 1e3


def exact_redundancy(A: np.ndarray, B: np.ndarray, C: np.ndarray, values: Spectrum | None = None) -> str:
    """Find a mode no input reaches or no output sees: the PBH eigenvector test.

    An eigenvalue λ is unobservable if an eigenvector v has C v = 0, and
    uncontrollable if a left eigenvector w has wᴴ B = 0
    (Popov-Belevitch-Hautus). The test is independent of the state basis
    and of how many states there are, unlike a threshold on the smallest
    Hankel singular value, which a long chain of perfectly acceptable
    adjacent ratios crosses.

    The test works in the basis in which A is balanced by diagonal scaling
    (:class:`Spectrum`). For a simple eigenvalue, with unit eigenvectors,
    the mode is redundant
    when ‖C v‖/‖C‖ or ‖wᴴ B‖/‖B‖ is at most 1e3 n eps κ_i, κ_i its
    condition number: exactly hidden modes in random, badly conditioned
    bases of stiff systems came out between 1e-18 and 4e-13, while the
    weakest coupling of a mode kept by Eq. 9 in the tests is 1e-3. For
    eigenvalues equal to 1e-8 relative (repeated modes, as of two identical
    subsystems side by side), the span of their eigenvectors is tested
    instead: the mode is redundant when C maps that span to fewer
    dimensions than it has.

    Parameters
    ----------
    A, B, C : ndarray
        The system; it need not be stable.
    values : Spectrum, optional
        :func:`spectrum` of A, if already computed.

    Returns
    -------
    str
        Empty if every mode is controllable and observable, else which
        mode is not, in words.
    """
    return pbh_test(A, B, C, values)[0]


def pbh_test(A: np.ndarray, B: np.ndarray, C: np.ndarray, values: Spectrum | None = None) -> tuple[str, bool]:
    """:func:`exact_redundancy`, and whether float64 decides it.

    A coupling at most n eps κ_i (the rounding of computing it) is zero to
    working precision. One between that and the tolerance, 1e3 times
    higher, may be a weak coupling that Eq. 9 would keep: float64 does not
    decide it (a coupling of 5.2e-7 judged below its tolerance 1.2e-6 in a
    basis of condition 1.7e6 belonged to a mode with σ_n/σ_1 = 1.65e-5).

    Returns
    -------
    description : str
        As :func:`exact_redundancy`.
    uncertain : bool
        True if a mode was found redundant with a coupling above the
        rounding level.
    """
    n = A.shape[0]
    if n == 0:
        return "", False
    values = values if values is not None else spectrum(A)
    # In the balanced basis of the spectrum, so that the units of the states
    # do not make an eigenvector's coupling look small.
    B, C = B / values.scaling[:, None], C * values.scaling[None, :]
    scale_b, scale_c = _spectral_norm(B), _spectral_norm(C)
    if scale_b == 0 or scale_c == 0:
        return ("no input reaches the states" if scale_b == 0 else "no output sees the states"), False
    tolerance = REDUNDANCY_FACTOR * n * _EPS * np.minimum(values.condition, _EPS**-0.5)

    def describe(what: str, i: int, measure: float, limit: float) -> tuple[str, bool]:
        value = values.eigenvalues[i]
        return (
            f"{what} the mode at {value.real + 0.0:.6g}{value.imag + 0.0:+.6g}j (PBH test: eigenvector "
            f"coupling {measure:.2g} <= {limit:.2g}, zero to working precision)",
            bool(measure > limit / REDUNDANCY_FACTOR),
        )

    # The couplings of every eigenvector at once, for the simple eigenvalues.
    seen = column_norms(C @ values.right) / scale_c
    reached = row_norms(values.left.conj().T @ B) / scale_b
    groups = _groups(values.eigenvalues)
    if groups is None:  # all simple: the first mode, in order, unreached or unseen
        unreached, unseen = reached <= tolerance, seen <= tolerance
        found = np.flatnonzero(unreached | unseen)
        if not found.size:
            return "", False
        i = int(found[0])
        if unreached[i]:
            return describe("no input reaches", i, reached[i], tolerance[i])
        return describe("no output sees", i, seen[i], tolerance[i])
    for members in groups:
        if members.size == 1:
            i = members[0]
            if reached[i] <= tolerance[i]:
                return describe("no input reaches", i, reached[i], tolerance[i])
            if seen[i] <= tolerance[i]:
                return describe("no output sees", i, seen[i], tolerance[i])
            continue
        limit = float(tolerance[members].max())
        for what, vectors, coupling, scale in (
            ("no output sees", values.right[:, members], C, scale_c),
            ("no input reaches", values.left[:, members], B.T, scale_b),
        ):
            span = scipy.linalg.svd(vectors, full_matrices=False)
            dimension = int(np.sum(span[1] > CLUSTER_RTOL**0.5 * span[1][0]))
            basis = span[0][:, :dimension]
            coupled = (
                scipy.linalg.svdvals(coupling.conj() @ basis if what == "no input reaches" else coupling @ basis)
                / scale
            )
            coupled = np.concatenate([coupled, np.zeros(dimension - coupled.size)])
            if coupled.min(initial=np.inf) <= limit:
                return describe(what + " a combination of", members[0], float(coupled.min()), limit)
    return "", False
