"""Tests of the controllability/observability check (Eq. 3-9)."""

import mpmath
import numpy as np
import pytest

from fmu_moda.moda.controllability import COCheck, check_controllability_observability, prepare, ratio_errors
from fmu_moda.moda.linear_model import LinearModel

from quarter_car_models import quarter_car, quarter_car_interconnection


def model(A, B, C, D=None):
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    return LinearModel(
        A,
        B,
        C,
        np.zeros((p, m)) if D is None else D,
        [f"x{k}" for k in range(n)],
        [f"u{k}" for k in range(m)],
        [f"y{k}" for k in range(p)],
    )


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


def test_prepare_drops_D_and_normalises_B_columns_and_C_rows():
    m = model(
        [[-1.0, 0.0], [1.0, -2.0]], [[3.0, 0.0], [4.0, 0.0]], [[0.0, 2.0], [1.0, 1.0]], D=[[5.0, 1.0], [2.0, 2.0]]
    )
    A, B, C = prepare(m)
    np.testing.assert_array_equal(A, m.A)
    # Exact: division of small integers' norms (5, sqrt 2, 2).
    np.testing.assert_allclose(B, [[0.6, 0.0], [0.8, 0.0]], rtol=1e-15)
    np.testing.assert_allclose(C, [[0.0, 1.0], [2**-0.5, 2**-0.5]], rtol=1e-15)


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


# --------------------------------------------------------------------------- exact redundancy at scale


def chain(masses: int, k: float = 1.0, c: float = 0.05):
    """A uniform chain of unit masses on springs k and dampers c (stiffness-
    proportional), the first tied to the ground; a force on the first mass,
    the velocity of the last one measured."""
    K = np.zeros((masses, masses))
    K[0, 0] = k
    for i in range(masses - 1):
        K[i : i + 2, i : i + 2] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    A = np.block([[np.zeros((masses, masses)), np.eye(masses)], [-K, -(c / k) * K]])
    B = np.zeros((2 * masses, 1))
    B[masses, 0] = 1.0
    C = np.zeros((1, 2 * masses))
    C[0, masses - 1] = 1.0
    return model(A, B, C)


def balanced_with_ratio(states: int, ratio: float, seed: int = 1):
    """A symmetric system already balanced, with sigma_k = ratio**-k: with
    A_ij = -b_i b_j / (s_i + s_j), B = b and C = bᵀ both gramians are
    diag(s) exactly."""
    s = ratio ** -np.arange(states, dtype=float)
    b = np.random.default_rng(seed).uniform(0.5, 2.0, states)
    return model(-np.outer(b, b) / (s[:, None] + s[None, :]), b[:, None], b[None, :]), s


def test_a_long_chain_whose_ratios_are_all_acceptable_is_kept():
    # 25 masses, 50 states: the largest adjacent ratio is about 50, below
    # 1/epsilon = 100, while sigma_n / sigma_1 is far below 1e-12, where the
    # old rule declared the candidate redundant.
    outcome = check_controllability_observability(chain(25), epsilon=0.01)
    assert outcome.sigma[-1] / outcome.sigma[0] < 1e-12
    assert outcome.passed and outcome.largest_ratio < 100 and not outcome.redundant


def test_a_balanced_system_with_every_ratio_five_is_kept():
    system, s = balanced_with_ratio(20, 5.0)
    outcome = check_controllability_observability(system, epsilon=0.12)
    assert outcome.sigma[-1] / outcome.sigma[0] < 1e-12  # 5**-19
    assert outcome.passed, outcome.reason
    # Eq. 4 scales B and C by one norm each (one input, one output), so the
    # ratios stay 5; the gramians span 13 decades, and 1e-3 is what the
    # Lyapunov solves keep of the smallest (measured 1.5e-4).
    np.testing.assert_allclose(outcome.ratios, 5.0, rtol=1e-3)


def scipy_block_diag(*blocks):
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


def beam(modes, at_input: float, at_outputs):
    """A simply supported beam of unit length, mass and stiffness in modal
    coordinates: mode k has frequency (k π)², damping ratio 0.02 and shape
    sin(k π x), computed in floating point, so sin(2π · 0.5) is 1.2e-16."""
    n = len(modes)
    omega = np.array([(k * np.pi) ** 2 for k in modes])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(omega**2), -np.diag(0.04 * omega)]])
    B = np.concatenate([np.zeros(n), [np.sin(k * np.pi * at_input) for k in modes]])[:, None]
    C = np.array([[np.sin(k * np.pi * x) for k in modes] + [0.0] * n for x in at_outputs])
    return model(A, B, C)


def test_an_output_row_at_round_off_is_zero_not_normalised_to_one():
    # Only even modes, seen at the centre: that row is pure rounding
    # (1e-16), next to an output at x = 0.3. Eq. 4 would scale it to a unit
    # row and call the modes observable there.
    system = beam([2, 4], 0.3, [0.3, 0.5])
    assert 0 < np.abs(system.C[1]).max() < 1e-15
    outcome = check_controllability_observability(system, epsilon=0.01)
    assert not outcome.passed and "output y1 sees no state" in outcome.reason
    _, _, C = prepare(system)
    np.testing.assert_array_equal(C[1], 0.0)


# --------------------------------------------------------------------------- rounding of the ratios, the breakpoint


def test_the_rounding_estimate_of_a_ratio_covers_its_actual_error():
    # The decisive candidate of the example: its ratio sigma_4/sigma_5 to
    # 40 digits against the estimate from two rotated bases. The estimate
    # must not under-report (the actual error within 10 times the estimate)
    # and must stay tiny (well below 1e-9 relative).
    ranks = dict(Tire=1, Suspension=1, Seat=1, LowerBody=0, UpperBody=0)
    candidate = quarter_car(ranks, quarter_car_interconnection(("tire_deflection",)))
    exact = hankel_singular_values_high_precision(*prepare(candidate))
    exact_ratios = np.array([float(exact[k] / exact[k + 1]) for k in range(len(exact) - 1)])
    computed = check_controllability_observability(candidate, 0.12).ratios
    estimate = ratio_errors(candidate)
    assert np.all(np.abs(computed - exact_ratios) <= 10 * estimate)
    assert np.all(estimate <= 1e-9 * computed)


def test_the_rounding_estimate_grows_with_the_conditioning():
    # A nearly undamped pair beside a well damped one: the Lyapunov solves
    # lose digits as the damping ratio falls, and the estimate says so.
    def system(zeta):
        A = scipy_block_diag(np.array([[0.0, 1.0], [-1.0, -2 * zeta]]), np.array([[-5.0]]))
        return model(A, [[0.0], [1.0], [1.0]], [[1.0, 0.0, 1.0]])

    assert ratio_errors(system(1e-9)).max() > 100 * ratio_errors(system(0.3)).max()


@pytest.mark.parametrize("ratio", [7.4510400065946625, 3.0, 49.96, 8.075000000000001, 1.0000000000000002])
def test_the_breakpoint_is_the_largest_epsilon_that_passes_to_the_last_bit(ratio):
    # 1/(1/r) rounds below r for some r (7.4510400065946625 among them): the
    # breakpoint must then be one step below 1/r, or the closed end of the ε
    # window would change the ranks.
    sigma = np.array([ratio, 1.0])
    check = COCheck(sigma, np.array([ratio]), True, "", True)
    epsilon = check.breakpoint
    assert check.at(epsilon).passed
    assert not check.at(float(np.nextafter(epsilon, 1.0))).passed
    assert epsilon == pytest.approx(1 / ratio, rel=4e-16)


@pytest.mark.parametrize("outputs", [("tire_deflection",), ("head_acceleration",)])
def test_passes_is_the_verdict_without_its_reason_at_every_epsilon(outputs):
    # The runs of the windows take COCheck.passes; the deduction's own run
    # takes verdict(): the same outcome, at and between the breakpoints.
    wiring = quarter_car_interconnection(outputs)
    for ranks in ((1, 0, 0, 0, 0), (1, 1, 0, 0, 0), (1, 1, 1, 0, 0), (1, 1, 1, 1, 1), (0, 0, 0, 0, 0)):
        named = dict(zip(("Tire", "Suspension", "Seat", "LowerBody", "UpperBody"), ranks))
        check = check_controllability_observability(quarter_car(named, wiring), 0.12)
        points = [0.01, 0.1, 0.12, 0.5, 1.0]
        if check.breakpoint:
            points += [check.breakpoint, check.breakpoint * (1 + 1e-15)]
        for epsilon in points:
            assert check.passes(epsilon) == check.verdict(epsilon)[0], (ranks, epsilon)
    redundant = COCheck(np.ones(2), np.ones(1), False, "", True, redundant="no input reaches the mode")
    assert not redundant.passes(1.0) and not redundant.verdict(1.0)[0]
