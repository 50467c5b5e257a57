"""Wall-clock time spent inside the solvers the engine calls.

Shared by the engine benchmarks. The engine's own counters time whole
checks; this measures the solver calls alone, by wrapping them for the
duration of a ``with`` block: ``lyapunov``, the LAPACK and SLICOT calls of
the balanced realization (the Schur form, the SB03OD Lyapunov solves and the
SVD); ``eigenvalues``, those of the spectra (LAPACK's balancing and
eigendecomposition); ``extended``, the referee's calls into Arb
(python-flint: its eigendecompositions, solve and matrix products, the
helpers ``arb_eig``, ``arb_solve`` and ``arb_product`` of
``fmu_moda.moda.extended_precision``; absent from revisions without them).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg

import fmu_moda.moda.extended_precision as extended_precision
import fmu_moda.moda.hankel as hankel


class SolverClock:
    """Wall-clock time inside the solvers the engine calls, by patching them."""

    def __init__(self):
        self.seconds = {"lyapunov": 0.0, "eigenvalues": 0.0, "extended": 0.0}
        self._saved = []

    def _wrap(self, module, name, bucket):
        original = getattr(module, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[bucket] += time.perf_counter() - start

        self._saved.append((module, name, original))
        setattr(module, name, timed)

    def __enter__(self):
        # The balanced realization: Schur form, two SB03OD solves, one SVD.
        self._wrap(hankel, "sb03od", "lyapunov")
        self._wrap(scipy.linalg, "schur", "lyapunov")
        self._wrap(scipy.linalg, "svdvals", "lyapunov")
        # The spectrum: LAPACK's balancing (gebal) and eigenvectors (geev).
        self._wrap(np.linalg, "eigvals", "eigenvalues")
        self._wrap(scipy.linalg, "matrix_balance", "eigenvalues")
        self._wrap(scipy.linalg, "eig", "eigenvalues")
        # The referee's Arb calls (its Python loops between them are not solver time).
        for name in ("arb_eig", "arb_solve", "arb_product"):
            if hasattr(extended_precision, name):
                self._wrap(extended_precision, name, "extended")
        return self

    def __exit__(self, *exc):
        for module, name, original in reversed(self._saved):
            setattr(module, name, original)

    @property
    def total(self) -> float:
        """Every solver's time: LAPACK, SLICOT and Arb."""
        return sum(self.seconds.values())

    @property
    def lapack(self) -> float:
        """The LAPACK and SLICOT calls' time alone."""
        return self.seconds["lyapunov"] + self.seconds["eigenvalues"]
