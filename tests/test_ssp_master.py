"""Tests of what fmpy's SSP master makes of the SSP writer's archives.

The oracles are the hand-derived linear models of ``quarter_car_models``
simulated by python-control, numpy's eigenvalues and hand-computed loop gains.
"""

import itertools
import math

import numpy as np
import pytest
import scipy.linalg
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd

from fmu_moda.bundle.ssp import write_ssp
from fmu_moda.bundle.ssp_master import algebraic_loops, delayed_loop_gain, fmpy_master_support, simulate_with_fmpy
from fmu_moda.bundle.ssp_system import SspComponent, SspSystem

from quarter_car_models import QUARTER_CAR, QUARTER_CAR_VARIANTS, fig1_system, quarter_car, quarter_car_interconnection
from test_ssp import (
    BOTH,
    NAMES,
    fig1_ssp_system,
    linear_response,
    quarter_car_system,
    ranks_of,
    relative_error,
    road_velocity,
)

# --------------------------------------------------------------------------- algebraic loops


def test_loop_detector_flags_rigid_variants_only(example_fmus):
    assert algebraic_loops(quarter_car_system(example_fmus, (1, 1, 1, 1, 1))) == []
    assert algebraic_loops(quarter_car_system(example_fmus, (1, 2, 1, 1, 1))) == []
    # Tire deflection's result: the rigid seat, lower and upper body ride on
    # the compliant suspension, whose acceleration depends on their force.
    (loop,) = algebraic_loops(quarter_car_system(example_fmus, (1, 1, 0, 0, 0)))
    assert {"Suspension.a", "Seat.a_base", "Seat.F_base", "Suspension.F_top"} <= set(loop)
    assert not any(signal.startswith("Tire.") for signal in loop)
    (loop,) = algebraic_loops(quarter_car_system(example_fmus, (1, 0, 0, 0, 0)))
    assert {"Tire.a", "Suspension.a_base", "Suspension.F_base", "Tire.F_top"} <= set(loop)


def test_loop_detector_agrees_with_the_feedthrough_of_the_analytic_models(example_fmus):
    # Independent oracle: the hand-derived D matrices. D M (feedthrough times
    # wiring) is nilpotent exactly when there is no loop through feedthrough.
    wiring = quarter_car_interconnection(BOTH)
    for digits in itertools.product((0, 1), (0, 1, 2), (0, 1), (0, 1), (0, 1)):
        models = {name: QUARTER_CAR_VARIANTS[name](rank) for name, rank in zip(NAMES, digits)}
        loops = algebraic_loops(quarter_car_system(example_fmus, digits))
        assert bool(loops) == (delayed_loop_gain(models, wiring.connections) > 1e-9), digits


def test_delayed_loop_gain_of_a_rigid_upper_body():
    # 1 1 1 1 0: LowerBody.a -> UpperBody.a_base -> UpperBody.F_base = m_d a_base
    # -> LowerBody.F_top -> LowerBody.a (gain -1/m_c): over the two delays of
    # the loop the gain is -m_d/m_c, so the radius is its square root.
    models = {name: QUARTER_CAR_VARIANTS[name](rank) for name, rank in zip(NAMES, (1, 1, 1, 1, 0))}
    gain = delayed_loop_gain(models, quarter_car_interconnection(BOTH).connections)
    assert gain == pytest.approx(math.sqrt(QUARTER_CAR["m_d"] / QUARTER_CAR["m_c"]), rel=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_delayed_loop_gain_by_parts_is_the_spectral_radius_of_the_whole(seed):
    # Oracle: numpy's eigenvalues of the dense D M. The gain takes them block
    # by block (strongly connected parts); the two agree to rounding of the
    # eigenvalues of matrices of norm about 1.
    from fmu_moda.moda.linear_model import LinearModel

    rng = np.random.default_rng(seed)
    models, outputs, inputs = {}, [], []
    for k in range(12):
        p, m = int(rng.integers(1, 4)), int(rng.integers(1, 4))
        D = rng.standard_normal((p, m)) * (rng.random((p, m)) < 0.6)
        models[f"C{k}"] = LinearModel(
            np.zeros((0, 0)),
            np.zeros((0, m)),
            np.zeros((p, 0)),
            D,
            [],
            [f"u{j}" for j in range(m)],
            [f"y{i}" for i in range(p)],
        )
        outputs += [f"C{k}.y{i}" for i in range(p)]
        inputs += [f"C{k}.u{j}" for j in range(m)]
    targets = rng.permutation(inputs)[: int(0.7 * len(inputs))]
    connections = [(str(rng.choice(outputs)), str(target)) for target in targets]
    D = scipy.linalg.block_diag(*[model.D for model in models.values()])
    M = np.zeros((len(inputs), len(outputs)))
    for source, target in connections:
        M[inputs.index(target), outputs.index(source)] = 1.0
    dense = np.abs(np.linalg.eigvals(D @ M)).max()
    assert delayed_loop_gain(models, connections) == pytest.approx(dense, rel=1e-10, abs=1e-12)


@pytest.mark.parametrize(
    "digits, simulates",
    [
        ((1, 1, 1, 1, 1), True),
        ((1, 2, 1, 1, 1), True),
        ((1, 1, 0, 0, 0), True),
        ((1, 1, 1, 1, 0), True),
        ((1, 0, 0, 0, 0), False),
        ((1, 1, 1, 0, 0), False),
    ],
)
def test_master_support_verdicts(example_fmus, digits, simulates):
    system = quarter_car_system(example_fmus, digits)
    models = {name: QUARTER_CAR_VARIANTS[name](rank) for name, rank in zip(NAMES, digits)}
    verdict = fmpy_master_support(system, models)
    assert verdict.simulates is simulates
    assert bool(verdict.loops) == (0 in digits)
    if 0 in digits:
        # Without models a loop cannot be judged.
        assert fmpy_master_support(system).simulates is None
        assert "algebraic loop" in verdict.reason


# --------------------------------------------------------------------------- simulation by fmpy's master


@pytest.mark.parametrize("digits", [(1, 1, 1, 1, 1), (1, 2, 1, 1, 1)])
def test_compliant_systems_simulate_like_the_linear_model(example_fmus, tmp_path, digits):
    path = write_ssp(quarter_car_system(example_fmus, digits), tmp_path / "q.ssp")
    model = quarter_car(ranks_of(digits), quarter_car_interconnection(BOTH))
    errors = {}
    for step in (5e-4, 2.5e-4):
        result = simulate_with_fmpy(path, 1.0, step, {"road_velocity": road_velocity})
        # fmpy records each row after the step that starts at its time.
        reference = linear_response(model, result["time"] + step, road_velocity)
        errors[step] = {name: relative_error(result[name], reference[name]) for name in BOTH}
    for name in BOTH:
        # Every connection is delayed by one step: the error is first order
        # in the step (measured 1.9-2.0 % of the peak at 0.25 ms), so it
        # halves with the step.
        assert errors[2.5e-4][name] < 0.03
        assert 1.8 < errors[5e-4][name] / errors[2.5e-4][name] < 2.2


def test_shared_fmu_simulates_with_its_two_parameter_sets(example_fmus, tmp_path):
    path = write_ssp(fig1_ssp_system(example_fmus), tmp_path / "Fig1.ssp")

    def force(t):
        return math.sin(math.pi * t / 0.5) ** 2 if t < 0.5 else 0.0  # smooth 1 N pulse

    model = fig1_system({"Subsystem1": 1, "Coupling": 1, "Subsystem2": 1})
    step = 5e-4
    result = simulate_with_fmpy(path, 2.0, step, {"F": force})
    reference = linear_response(model, result["time"] + step, force)
    for name in ("v1", "a1", "v3"):
        # First order in the step, as above (measured 1.0-1.4 % of the peak).
        assert relative_error(result[name], reference[name]) < 0.02, name
    # fmpy's own simulate_ssp ignores the SSD's parameter bindings: without
    # them Subsystem2 runs with the FMU's defaults (k 400, c 4, m 1, not
    # 250, 3, 1.5) and v3 is far off.
    raw = simulate_ssp(str(path), stop_time=2.0, step_size=step, input={"F": force})
    assert relative_error(raw["v3"], reference["v3"]) > 0.2


def test_a_loop_with_gain_below_one_settles(example_fmus, tmp_path):
    # Tire deflection's result 1 1 0 0 0 (delayed loop gain 0.54): the master
    # iterates the loop once per step and still converges, first order.
    path = write_ssp(quarter_car_system(example_fmus, (1, 1, 0, 0, 0)), tmp_path / "q.ssp")
    model = quarter_car(ranks_of((1, 1, 0, 0, 0)), quarter_car_interconnection(BOTH))
    errors = []
    for step in (5e-4, 2.5e-4):
        result = simulate_with_fmpy(path, 1.0, step, {"road_velocity": road_velocity})
        reference = linear_response(model, result["time"] + step, road_velocity)
        errors.append(relative_error(result["head_acceleration"], reference["head_acceleration"]))
    assert errors[1] < 0.05  # measured 3.6 %
    assert 1.8 < errors[0] / errors[1] < 2.2


@pytest.mark.parametrize("digits", [(1, 0, 0, 0, 0), (1, 1, 1, 0, 0)])
def test_a_loop_with_gain_above_one_diverges(example_fmus, tmp_path, digits):
    path = write_ssp(quarter_car_system(example_fmus, digits), tmp_path / "q.ssp")
    model = quarter_car(ranks_of(digits), quarter_car_interconnection(BOTH))
    result = simulate_with_fmpy(path, 0.6, 1e-3, {"road_velocity": road_velocity})
    peak = np.abs(linear_response(model, result["time"], road_velocity)["head_acceleration"]).max()
    simulated = result["head_acceleration"]
    # Not a matter of accuracy: the outputs grow by orders of magnitude.
    assert not (np.isfinite(simulated).all() and np.abs(simulated).max() < 1e6 * peak)


def test_fmi3_components_are_written_and_their_loops_found(example_fmus, example_fmus_fmi3, tmp_path):
    # The loop detector reads the FMI 3.0 ModelStructure (value references)
    # as it reads FMI 2.0's (indices); fmpy's master runs FMI 2.0 only.
    digits = (1, 1, 0, 0, 0)
    components = [SspComponent(name, example_fmus_fmi3[f"{name}R{rank}"]) for name, rank in zip(NAMES, digits)]
    system = SspSystem.from_interconnection("QuarterCar", components, quarter_car_interconnection(BOTH))
    read_ssd(str(write_ssp(system, tmp_path / "q3.ssp")), validate=True)
    assert algebraic_loops(system) == algebraic_loops(quarter_car_system(example_fmus, digits))
    verdict = fmpy_master_support(system)
    assert verdict.simulates is False and "FMI 2.0 Co-Simulation FMUs only" in verdict.reason


@pytest.mark.parametrize("kind", ["chain", "random", "defective"])
def test_a_large_loop_blocks_radius_is_arpacks_and_the_dense_one(kind):
    # Oracle: numpy's eigenvalues of the dense block. Above
    # SPARSE_RADIUS_SIGNALS the radius is ARPACK's (tolerance 1e-10
    # relative); measured 2e-15 on a chain-like block of 4,000 signals.
    import scipy.sparse

    from fmu_moda.bundle import ssp_master

    n = ssp_master.SPARSE_RADIUS_SIGNALS + 100
    rng = np.random.default_rng(7)
    if kind == "chain":  # a chain's loop: each signal reads its neighbours
        block = scipy.sparse.diags([rng.uniform(-0.5, 0.5, n - 1), rng.uniform(-0.5, 0.5, n - 1)], [-1, 1])
    elif kind == "random":
        block = scipy.sparse.random(n, n, density=5 / n, random_state=7, data_rvs=rng.standard_normal) * 0.4
    else:  # a Jordan-like block (non-normal) plus a small random part
        block = scipy.sparse.diags([np.full(n - 1, 0.9)], [1]) + scipy.sparse.random(
            n, n, density=2 / n, random_state=3
        )
    block = scipy.sparse.csr_matrix(block)
    dense = np.abs(np.linalg.eigvals(block.toarray())).max()
    assert ssp_master._spectral_radius(block) == pytest.approx(dense, rel=1e-8)


def test_a_radius_near_one_is_decided_by_the_dense_eigenvalues(monkeypatch):
    import scipy.sparse
    import scipy.sparse.linalg

    from fmu_moda.bundle import ssp_master

    n = ssp_master.SPARSE_RADIUS_SIGNALS + 1
    block = scipy.sparse.csr_matrix(scipy.sparse.diags([np.full(n - 1, 1.0)], [1]) + scipy.sparse.eye(n) * 0.5)
    calls = []
    monkeypatch.setattr(
        scipy.sparse.linalg, "eigs", lambda *args, **kw: calls.append(1) or np.array([1.0 + 1e-8])
    )  # ARPACK says 1 + 1e-8: too near the threshold to trust
    assert ssp_master._spectral_radius(block) == pytest.approx(0.5, rel=1e-12) and calls == [1]
