"""Tests of the controllability/observability check (Eq. 3-9)."""

import control
import mpmath
import numpy as np
import pytest

from fmu_moda.controllability import (NotHurwitz, check_controllability_observability, hankel_singular_values,
                                      prepare)
from fmu_moda.linear_model import LinearModel
from quarter_car_models import quarter_car, quarter_car_interconnection


def model(A, B, C, D=None):
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    return LinearModel(A, B, C, np.zeros((p, m)) if D is None else D, [f"x{k}" for k in range(n)],
                       [f"u{k}" for k in range(m)], [f"y{k}" for k in range(p)])


def random_stable(rng, n, m, p):
    """A random system whose eigenvalues lie at least 0.5 left of the axis."""
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5 + rng.random()) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n))


@pytest.mark.parametrize("seed, n, m, p", [(0, 2, 1, 1), (1, 4, 1, 2), (2, 6, 2, 3), (3, 8, 3, 1),
                                           (4, 3, 5, 4), (5, 10, 2, 2)])
def test_hankel_singular_values_match_python_control(seed, n, m, p):
    A, B, C = random_stable(np.random.default_rng(seed), n, m, p)
    ours = hankel_singular_values(A, B, C)
    theirs = np.sort(control.hsvd(control.ss(A, B, C, np.zeros((p, m)))).real)[::-1]
    # control.hsvd takes square roots of the eigenvalues of Wo Wc, whose
    # errors are about eps * sigma_1**2; so its sigma_k is good only to about
    # eps * sigma_1**2 / sigma_k (20 % for the smallest of seed 3). Allow
    # 100 times that, plus 1e-12 * sigma_1 for the rounding of both methods.
    eps = np.finfo(float).eps
    tolerance = 1e-12 * ours[0] + 100 * eps * ours[0] ** 2 / ours
    assert np.all(np.abs(ours - theirs) <= tolerance)
    assert np.all(np.diff(ours) <= 0)


def test_square_root_method_keeps_small_sigma_accurate_where_python_control_does_not():
    A, B, C = random_stable(np.random.default_rng(3), 8, 3, 1)
    exact = np.array([float(value) for value in hankel_singular_values_high_precision(A, B, C)])
    # Each sigma, down to 1.4e-8 of sigma_1, to 1e-12 relative: the
    # square-root method loses only a few digits to conditioning (measured
    # about 1e-13), where the product of gramians loses 20 %.
    np.testing.assert_allclose(hankel_singular_values(A, B, C), exact, rtol=1e-12)


def test_single_state_has_the_analytic_hankel_singular_value():
    # dx/dt = -a x + b u, y = c x: Wc = b²/2a, Wo = c²/2a, sigma = |b c| / 2a.
    a, b, c = 3.0, 2.0, -5.0
    assert hankel_singular_values(np.array([[-a]]), np.array([[b]]), np.array([[c]]))[0] == pytest.approx(
        abs(b * c) / (2 * a), rel=1e-14)  # a few rounding errors of one division


def hankel_singular_values_high_precision(A, B, C, digits=40):
    """Oracle: the gramians from the Kronecker form of Eq. 7 in 40-digit
    arithmetic, then sigma² as the eigenvalues of Lcᵀ Wo Lc."""
    mpmath.mp.dps = digits
    n = A.shape[0]

    def lyapunov(F, Q):  # F X + X Fᵀ + Q = 0
        K = mpmath.zeros(n * n, n * n)
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    K[i * n + j, k * n + j] += F[i, k]
                    K[i * n + j, i * n + k] += F[j, k]
        x = mpmath.lu_solve(K, mpmath.matrix([-Q[i, j] for i in range(n) for j in range(n)]))
        X = mpmath.matrix([[x[i * n + j] for j in range(n)] for i in range(n)])
        return (X + X.T) / 2

    Am, Bm, Cm = (mpmath.matrix(M.tolist()) for M in (A, B, C))
    Lc = mpmath.cholesky(lyapunov(Am, Bm * Bm.T))
    Wo = lyapunov(Am.T, Cm.T * Cm)
    squares = mpmath.eigsy(Lc.T * Wo * Lc, eigvals_only=True)
    return sorted((mpmath.sqrt(value) for value in squares), reverse=True)


@pytest.mark.parametrize("ranks", [
    # The decisive candidate of the example: its sigma_4/sigma_5 is about
    # 9.99, within 0.14 % of the threshold 10 at epsilon = 0.10.
    dict(Tire=1, Suspension=1, Seat=1, LowerBody=0, UpperBody=0),
    # The stiff one: the bushing puts a pole near -560 rad/s.
    dict(Tire=1, Suspension=2, Seat=0, LowerBody=0, UpperBody=0)])
def test_sigma_ratios_are_accurate_on_stiff_quarter_car_candidates(ranks):
    A, B, C = prepare(quarter_car(ranks, quarter_car_interconnection(("tire_deflection",))))
    exact = hankel_singular_values_high_precision(A, B, C)
    exact_ratios = np.array([float(exact[k] / exact[k + 1]) for k in range(len(exact) - 1)])
    sigma = hankel_singular_values(A, B, C)
    # Needed: far better than 0.1 %. The square-root method gives about
    # 1e-12 here; 1e-9 leaves margin and is still six orders below the need.
    np.testing.assert_allclose(sigma[:-1] / sigma[1:], exact_ratios, rtol=1e-9)


def test_prepare_drops_D_and_normalises_B_columns_and_C_rows():
    m = model([[-1.0, 0.0], [1.0, -2.0]], [[3.0, 0.0], [4.0, 0.0]], [[0.0, 2.0], [1.0, 1.0]],
              D=[[5.0, 1.0], [2.0, 2.0]])
    A, B, C = prepare(m)
    np.testing.assert_array_equal(A, m.A)
    # Exact: division of small integers' norms (5, sqrt 2, 2).
    np.testing.assert_allclose(B, [[0.6, 0.0], [0.8, 0.0]], rtol=1e-15)
    np.testing.assert_allclose(C, [[0.0, 1.0], [2 ** -0.5, 2 ** -0.5]], rtol=1e-15)


def test_ratio_test_of_eq_9_on_a_system_with_known_sigma():
    # Decoupled modes -1 and -100, each driven and seen by its own unit
    # input and output: Wc = Wo = diag(1/2, 1/200), so sigma = (1/2, 1/200)
    # and the single ratio is exactly 100.
    m = model(np.diag([-1.0, -100.0]), np.eye(2), np.eye(2))
    passing = check_controllability_observability(m, epsilon=1 / 101)
    failing = check_controllability_observability(m, epsilon=1 / 99)
    np.testing.assert_allclose(passing.sigma, [0.5, 0.005], rtol=1e-13)  # rounding of the Lyapunov solver
    assert passing.passed and passing.balanced
    assert not failing.passed and "nearly redundant" in failing.reason
    assert failing.largest_ratio == pytest.approx(100.0, rel=1e-13)
    # The typeset Eq. 8 (sigma as square roots) halves the ratio's exponent.
    root = check_controllability_observability(m, epsilon=1 / 11, sigma="sqrt_hankel")
    assert root.passed and root.largest_ratio == pytest.approx(10.0, rel=1e-13)


def test_zero_output_row_or_input_column_is_eliminated_without_balancing():
    A = [[-1.0, 1.0], [0.0, -2.0]]
    unobserved = check_controllability_observability(model(A, [[1.0], [1.0]], [[1.0, 0.0], [0.0, 0.0]]), 0.5)
    uncontrolled = check_controllability_observability(model(A, [[1.0, 0.0], [1.0, 0.0]], [[1.0, 1.0]]), 0.5)
    for outcome, name in ((unobserved, "output y1"), (uncontrolled, "input u1")):
        assert not outcome.passed and not outcome.balanced
        assert outcome.reason.startswith("uncontrollable or unobservable") and name in outcome.reason


def test_exact_redundancy_is_found_in_any_basis():
    # An unobservable mode (-3) hidden by a random change of basis: no row or
    # column is zero, yet a Hankel singular value is zero.
    rng = np.random.default_rng(7)
    T = rng.standard_normal((3, 3))
    A = T @ np.diag([-1.0, -2.0, -3.0]) @ np.linalg.inv(T)
    B = T @ np.array([[1.0], [1.0], [1.0]])
    C = np.array([[1.0, 1.0, 0.0]]) @ np.linalg.inv(T)
    outcome = check_controllability_observability(model(A, B, C), epsilon=1e-30)
    assert not outcome.passed and outcome.balanced
    assert "Hankel singular value" in outcome.reason


def test_badly_scaled_basis_fools_the_naive_rank_test_but_not_the_basis_free_one():
    # A minimal two-state system written in states scaled by 1e9 and 1e-9:
    # its gramians span 36 orders of magnitude, so a rank test in these
    # coordinates calls it redundant; the Hankel singular values (ratio about
    # 51, so epsilon = 0.01 passes it) do not move.
    A, B, C = np.array([[-1.0, 0.5], [-0.5, -2.0]]), np.array([[1.0], [1.0]]), np.array([[1.0, 2.0]])
    scale = np.diag([1e9, 1e-9])
    scaled = model(scale @ A @ np.linalg.inv(scale), scale @ B, C @ np.linalg.inv(scale))
    plain = check_controllability_observability(model(A, B, C), epsilon=0.01)
    basis_free = check_controllability_observability(scaled, epsilon=0.01)
    naive = check_controllability_observability(scaled, epsilon=0.01, redundancy="gramian_rank")
    assert plain.passed and basis_free.passed
    # A change of basis leaves the Hankel singular values alone; Eq. 4 then
    # divides by basis-dependent norms of B and C, which for one input and
    # one output scales all sigma alike, so the ratios agree. 1e-8: the
    # scaled Lyapunov problems are solved to about 1e-15 relative, and 1e-8
    # leaves room for the conditioning the scaling adds.
    np.testing.assert_allclose(basis_free.ratios, plain.ratios, rtol=1e-8)
    assert not naive.passed and "gramian ranks" in naive.reason


def test_not_hurwitz_names_the_candidate_and_its_eigenvalues():
    oscillator = model([[0.0, 1.0], [-4.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    with pytest.raises(NotHurwitz) as raised:
        check_controllability_observability(oscillator, 0.1, label="candidate with ranks Spring=1")
    message = str(raised.value)
    assert "candidate with ranks Spring=1" in message and "0+2j" in message and "0-2j" in message
    np.testing.assert_allclose(np.sort(raised.value.eigenvalues.imag), [-2.0, 2.0], rtol=1e-14)


def test_unstable_real_pole_is_not_hurwitz():
    with pytest.raises(NotHurwitz, match="1e-06"):
        hankel_singular_values(np.diag([-1.0, 1e-6]), np.ones((2, 1)), np.ones((1, 2)), label="x")


def test_systems_without_states_or_with_one_state_pass():
    empty = LinearModel(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[2.0]], [], ["u"], ["y"])
    single = model([[-1.0]], [[1.0]], [[1.0]])
    assert check_controllability_observability(empty, 0.1).passed
    outcome = check_controllability_observability(single, 0.1)
    assert outcome.passed and outcome.ratios.size == 0 and outcome.sigma[0] == pytest.approx(0.5, rel=1e-14)


def test_to_dict_is_json_ready():
    import json
    unobserved = check_controllability_observability(model(np.diag([-1.0, -2.0]), np.eye(2), [[1.0, 0.0]]), 0.1)
    text = json.dumps(unobserved.to_dict(), allow_nan=False)
    assert '"passed": false' in text and "inf" in text
