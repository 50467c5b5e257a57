"""Tests of the c/o verdicts decided in extended precision, each against an
oracle written here: the Hankel singular values of a uniform chain from its
analytic modes in rigorous ball arithmetic (800 bits), and the 80-digit
Kronecker solution of Eq. 7 (``test_controllability``) for small systems."""

import flint
import numpy as np
import pytest

from fmu_moda.moda.controllability import check_controllability_observability, prepare
from fmu_moda.moda.extended_precision import certified_check, first_precision, hankel_singular_values
from fmu_moda.moda.linear_model import LinearModel

from test_controllability import balanced_with_ratio, chain, hankel_singular_values_high_precision

#: Damping of the chains: 1/8 is exact in float64, so the analytic modes
#: below describe exactly the float64 matrices that ``chain`` builds.
DAMPING = 0.125


def chain_ratios_oracle(masses: int, bits: int = 800) -> list:
    """σ_k/σ_(k+1) of ``chain(masses, c=1/8)`` (unit masses and springs, the
    first tied to the ground, a force on it, the position of the last one
    measured) from its modes, in Arb balls.

    The stiffness matrix of a fixed-free chain has the eigenvalues
    ω_j² = 4 sin²((2j-1)π / (2(2N+1))) and orthonormal eigenvectors
    φ_j(i) = sqrt(2/(N+1/2)) sin((2j-1) i π / (2N+1)), i = 1 … N. With
    stiffness-proportional damping each mode is s² + c ω² s + ω², whose two
    poles λ± carry the residues ±φ_j(1) φ_j(N) / (λ+ - λ-); in that diagonal
    realization (b̃ = 1) the gramians are Cauchy-like matrices, and σ² are
    the eigenvalues of their product, enclosed rigorously by Arb.
    """
    flint.ctx.prec = bits
    pi, damping, n = flint.arb.pi(), flint.arb(1) / 8, masses
    scale = (flint.arb(2) / (n + flint.arb(1) / 2)).sqrt()
    poles, residues = [], []
    for j in range(1, n + 1):
        omega2 = 4 * ((2 * j - 1) * pi / (2 * (2 * n + 1))).sin() ** 2
        gain = scale**2 * ((2 * j - 1) * pi / (2 * n + 1)).sin() * ((2 * j - 1) * n * pi / (2 * n + 1)).sin()
        root = flint.acb(damping**2 * omega2**2 - 4 * omega2).sqrt()
        upper, lower = (-damping * omega2 + root) / 2, (-damping * omega2 - root) / 2
        poles += [upper, lower]
        residues += [gain / (upper - lower), -gain / (upper - lower)]
    size = 2 * n
    controllability, observability = flint.acb_mat(size, size), flint.acb_mat(size, size)
    for a in range(size):
        for b in range(size):
            controllability[a, b] = -1 / (poles[a] + poles[b].conjugate())
            observability[a, b] = -(residues[a].conjugate() * residues[b]) / (poles[a].conjugate() + poles[b])
    squares = sorted(
        (abs(value.real) for value in (controllability * observability).eig()), key=lambda value: -float(value.mid())
    )
    sigma = [square.sqrt() for square in squares]
    return [sigma[k] / sigma[k + 1] for k in range(size - 1)]


def test_the_oracle_is_the_float64_chain_where_float64_is_exact():
    # 5 masses: σ_n/σ_1 about 1e-4, well within float64.
    exact = np.array([float(r.mid()) for r in chain_ratios_oracle(5, bits=256)])
    outcome = check_controllability_observability(chain(5, c=DAMPING), 0.01)
    np.testing.assert_allclose(outcome.ratios, exact, rtol=1e-8)  # measured 1e-12


@pytest.mark.parametrize("masses", [40])
def test_long_chains_at_epsilon_0_01_are_decided_as_in_800_bits(masses):
    # 40 masses, the shortest chain whose smallest σ float64 does not resolve
    # (50 masses, 172.6, took 2.5 times as long for the same property:
    # benchmarks/bench_extended_precision.py runs the longer chains).
    model = chain(masses, c=DAMPING)
    exact = chain_ratios_oracle(masses)
    largest = max(exact, key=lambda r: float(r.mid()))
    # The exact verdict: eliminated (147.5 for 40 masses), while float64's σ
    # below 1e-16 σ_1 are noise and pass it.
    assert largest > 100 and float(largest.rad()) < 1e-6
    plain = check_controllability_observability(model, 0.01)
    # Undecided because a σ lies below what float64 resolves: a ratio unbounded above.
    assert plain.passed and not plain.decided(0.01) and np.isinf(plain.ratio_bounds[1]).any()
    certified = certified_check(model, 0.01)
    assert not certified.passed and certified.decided(0.01)
    assert certified.precision.startswith("extended") and "bit arithmetic" in certified.reason
    # The ratios to 1e-9 relative: the agreement asked of two precisions.
    np.testing.assert_allclose(certified.ratios, [float(r.mid()) for r in exact], rtol=1e-9)


def test_a_25_mass_chain_is_still_kept():
    model = chain(25)
    certified = certified_check(model, 0.01)
    assert certified.passed and certified.largest_ratio < 100


def test_the_all_ratios_5_system_is_still_kept_with_ratios_5():
    system, _ = balanced_with_ratio(20, 5.0)
    certified = certified_check(system, 0.12)
    assert certified.passed and certified.decided(0.12)
    # The float64 matrices are the ratio-5 system rounded: 5 to 1e-12.
    np.testing.assert_allclose(certified.ratios, 5.0, rtol=1e-12)


def model(A, B, C):
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    return LinearModel(
        A,
        B,
        C,
        np.zeros((C.shape[0], B.shape[1])),
        [f"x{k}" for k in range(A.shape[0])],
        [f"u{k}" for k in range(B.shape[1])],
        [f"y{k}" for k in range(C.shape[0])],
    )


def in_bad_basis(modes, B, C, condition: float, seed: int):
    """The modal system (diag(modes), B, C) in a basis of the given condition."""
    rng = np.random.default_rng(seed)
    n = len(modes)
    U, V = np.linalg.qr(rng.standard_normal((n, n)))[0], np.linalg.qr(rng.standard_normal((n, n)))[0]
    T = U @ np.diag(np.logspace(0, np.log10(condition), n)) @ V
    return model(T @ np.diag(modes) @ np.linalg.inv(T), T @ B, C @ np.linalg.inv(T))


def exact_verdict(system, epsilon):
    A, B, C = prepare(system)
    exact = hankel_singular_values_high_precision(A, B, C, digits=80)
    return max(float(exact[k] / exact[k + 1]) for k in range(len(exact) - 1)) <= 1.0 / epsilon


@pytest.mark.parametrize("condition", [1e6, 1e7])
@pytest.mark.parametrize("coupling", [1e-3, 0.0])
@pytest.mark.parametrize("seed", range(3))
def test_a_weak_or_hidden_mode_in_a_badly_conditioned_basis_is_decided_as_eq_9_in_80_digits(condition, coupling, seed):
    # Four modes, the fastest seen through `coupling` (0: hidden before the
    # change of basis, which rounding then couples a little). The PBH test
    # calls most of these redundant within its tolerance's uncertainty;
    # Eq. 9 in 80 digits keeps the weak one at small epsilon.
    system = in_bad_basis(
        [-1.0, -3.0, -10.0, -30.0], np.ones((4, 1)), np.array([[1.0, 1.0, 1.0, coupling]]), condition, seed
    )
    for epsilon in (1e-3, 1e-4, 1e-6):
        assert certified_check(system, epsilon).passed == exact_verdict(system, epsilon)


def test_the_weak_mode_float64_eliminates_is_kept_where_eq_9_keeps_it():
    system = in_bad_basis([-1.0, -3.0, -10.0, -30.0], np.ones((4, 1)), np.array([[1.0, 1.0, 1.0, 1e-3]]), 1e6, 1)
    plain = check_controllability_observability(system, 1e-4)
    assert not plain.passed and plain.redundant and plain.pbh_uncertain  # the float64 PBH verdict
    certified = certified_check(system, 1e-4)
    assert exact_verdict(system, 1e-4) and certified.passed and not certified.redundant


@pytest.mark.parametrize("coupling", [1e-10, 1e-9])
def test_a_slow_weakly_coupled_mode_is_decided_as_eq_9_in_80_digits(coupling):
    # A mode at -1e-11 rad/s beside -1 and -10, reached and seen through
    # `coupling`: its Hankel value is coupling² / (2e-11), comparable to the
    # others', so Eq. 9 decides it by epsilon, not the PBH test's zero.
    system = in_bad_basis(
        [-1e-11, -1.0, -10.0], np.array([[coupling], [1.0], [1.0]]), np.array([[coupling, 1.0, 1.0]]), 10.0, 0
    )
    for epsilon in (0.01, 0.1, 0.5):
        assert certified_check(system, epsilon).passed == exact_verdict(system, epsilon)


def test_first_precision_holds_the_squares_of_the_span():
    assert first_precision(1.0) == 128
    assert first_precision(1e20) >= 64 + 2 * 66  # σ² span 1e40: 133 bits
    assert first_precision(np.inf) > 512


def test_ratios_are_rounded_upwards_so_a_ratio_just_above_1_stays_above_1():
    # Two decoupled one-state systems: σ_i = 1 / (2 a_i) with unit B and C
    # columns and rows, so with the square-root reading the exact ratio is
    # sqrt(a_2 / a_1) = 1 + 6.3e-17, which rounds to 1.0 in float64; Eq. 9
    # at epsilon = 1 must still eliminate it (ratio > 1/epsilon).
    slow = 7.0
    system = model(np.diag([-slow, -np.nextafter(slow, np.inf)]), np.eye(2), np.eye(2))
    result = hankel_singular_values(system.A, system.B, system.C, sigma="sqrt_hankel")
    assert result.ratios[0] == np.nextafter(1.0, np.inf)
    certified = certified_check(system, 1.0, sigma="sqrt_hankel")
    assert not certified.passed and certified.decided(1.0)
    assert certified_check(system, 0.999, sigma="sqrt_hankel").passed
