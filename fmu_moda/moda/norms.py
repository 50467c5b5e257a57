"""Euclidean norms of the engine's small matrices, as ``numpy.linalg.norm`` computes them.

Every candidate's spectrum and c/o check take a dozen norms of matrices of a
few states. ``numpy.linalg.norm`` spends most of its time on its arguments
there; these functions are its own arithmetic for the cases the engine
uses (the same operations in the same order, so the same bits, which
``tests/test_norms.py`` checks against it), without that.
"""

from __future__ import annotations

import numpy as np

_add, _sqrt = np.add.reduce, np.sqrt


def column_norms(x: np.ndarray) -> np.ndarray:
    """``numpy.linalg.norm(x, axis=0)``: the 2-norm of each column, real or complex."""
    return _sqrt(_add((x.conj() * x).real, axis=0))


def row_norms(x: np.ndarray) -> np.ndarray:
    """``numpy.linalg.norm(x, axis=1)``: the 2-norm of each row, real or complex."""
    return _sqrt(_add((x.conj() * x).real, axis=1))


def frobenius(x: np.ndarray) -> float:
    """``numpy.linalg.norm(x)`` of a real matrix or vector: the Frobenius norm."""
    flat = x.ravel(order="K")
    return _sqrt(flat.dot(flat))


def one_norm(x: np.ndarray) -> float:
    """``numpy.linalg.norm(x, 1)`` of a matrix: its largest column sum of magnitudes."""
    return _add(abs(x), axis=0).max(axis=0)
