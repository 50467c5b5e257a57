"""Tests of the engine's norms (``fmu_moda.moda.norms``): bit for bit those
of ``numpy.linalg.norm``, which they replace on the engine's small matrices."""

import numpy as np
import pytest

from fmu_moda.moda.norms import column_norms, frobenius, one_norm, row_norms


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (4, 1), (3, 3), (6, 6), (9, 4), (28, 28), (0, 3)])
@pytest.mark.parametrize("kind", ["real", "complex"])
def test_the_norms_are_numpys_bit_for_bit(shape, kind):
    rng = np.random.default_rng(sum(shape))
    x = rng.normal(size=shape) * 10.0 ** rng.integers(-8, 8, size=shape)
    if kind == "complex":
        x = x + 1j * rng.normal(size=shape)
    assert np.array_equal(column_norms(x), np.linalg.norm(x, axis=0))
    assert np.array_equal(row_norms(x), np.linalg.norm(x, axis=1))
    if kind == "real":
        assert frobenius(x) == np.linalg.norm(x)
        if x.size:
            assert frobenius(x[0]) == np.linalg.norm(x[0]) and one_norm(x) == np.linalg.norm(x, 1)
    # Transposed (not contiguous) and sliced arguments, as the engine passes them.
    assert np.array_equal(column_norms(x.T), np.linalg.norm(x.T, axis=0))
    assert np.array_equal(row_norms(x[:, ::2]), np.linalg.norm(x[:, ::2], axis=1))
