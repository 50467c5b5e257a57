"""Tests of the assembly of component models into a system model."""

import itertools
import warnings

import control
import numpy as np
import pytest

from fmu_moda.assembly import Interconnection, connect
from fmu_moda.errors import UserError
from fmu_moda.linear_model import LinearModel
from quarter_car_models import (FIG1_COMPONENTS, QUARTER_CAR, QUARTER_CAR_VARIANTS, chain_interconnection,
                                compliant, fig1_connected, fig1_system, quarter_car, quarter_car_interconnection,
                                rigid)

p = QUARTER_CAR
BODY_ABOVE_SUSPENSION = p["m_s"] + p["m_a"] + p["m_e"] + p["m_c"] + p["m_d"]
ALL_MASSES = p["m_us"] + BODY_ABOVE_SUSPENSION

# Assembly adds and multiplies a handful of parameters; results of up to
# ~1e4 agree with the hand-written ones to a few rounding errors.
RTOL, ATOL = 1e-12, 1e-12


def assert_same(model: LinearModel, A, B, C, D):
    for ours, theirs in ((model.A, A), (model.B, B), (model.C, C), (model.D, D)):
        np.testing.assert_allclose(ours, np.asarray(theirs, dtype=float), rtol=RTOL, atol=ATOL)


def ranks(tire, suspension, seat, lower, upper):
    return dict(Tire=tire, Suspension=suspension, Seat=seat, LowerBody=lower, UpperBody=upper)


def test_tire_with_rigid_rest_is_all_mass_on_the_tire_spring():
    model = quarter_car(ranks(1, 0, 0, 0, 0), quarter_car_interconnection())
    k, c, M = p["k_t"], p["c_t"], ALL_MASSES
    assert model.states == ("Tire.delta", "Tire.v")
    assert model.inputs == ("road_velocity",) and model.outputs == ("tire_deflection", "head_acceleration")
    assert_same(model,
                A=[[0, -1], [k / M, -c / M]],
                B=[[1], [c / M]],
                C=[[1, 0], [k / M, -c / M]],      # the head moves with the one lumped mass
                D=[[0], [c / M]])


def test_tire_and_suspension_with_rigid_rest():
    model = quarter_car(ranks(1, 1, 0, 0, 0), quarter_car_interconnection())
    kt, ct, mus = p["k_t"], p["c_t"], p["m_us"]
    ks, cs, M = p["k_s"] + p["k_a"], p["c_a"], BODY_ABOVE_SUSPENSION
    # States delta_t, v_us, delta_s, v_body:
    #   m_us der(v_us) = kt delta_t + ct (v_road - v_us) - (ks delta_s + cs (v_us - v_body))
    #   M der(v_body)  = ks delta_s + cs (v_us - v_body)
    A = [[0, -1, 0, 0],
         [kt / mus, -(ct + cs) / mus, -ks / mus, cs / mus],
         [0, 1, 0, -1],
         [0, cs / M, ks / M, -cs / M]]
    B = [[1], [ct / mus], [0], [0]]
    C = [[1, 0, 0, 0], A[3]]
    assert model.states == ("Tire.delta", "Tire.v", "Suspension.delta", "Suspension.v")
    assert_same(model, A, B, C, D=[[0], [0]])


def test_rigid_suspension_between_two_compliances_lumps_its_mass_below():
    model = quarter_car(ranks(1, 0, 1, 0, 0), quarter_car_interconnection())
    kt, ct = p["k_t"], p["c_t"]
    m1 = p["m_us"] + p["m_s"] + p["m_a"]        # moves with the tire's top
    ke, ce, m2 = p["k_e"], p["c_e"], p["m_e"] + p["m_c"] + p["m_d"]
    A = [[0, -1, 0, 0],
         [kt / m1, -(ct + ce) / m1, -ke / m1, ce / m1],
         [0, 1, 0, -1],
         [0, ce / m2, ke / m2, -ce / m2]]
    assert_same(model, A, B=[[1], [ct / m1], [0], [0]], C=[[1, 0, 0, 0], A[3]], D=[[0], [0]])


def test_everything_rigid_has_no_states_and_undriven_inputs_stay_zero():
    # The road's acceleration (Tire.a_base) is undriven, so the rigid head's
    # acceleration is zero, as is the deflection of a rigid tire.
    model = quarter_car(ranks(0, 0, 0, 0, 0), quarter_car_interconnection())
    assert model.shape == (0, 1, 2)
    np.testing.assert_array_equal(model.D, [[0.0], [0.0]])


def test_full_compliant_chain_matches_python_control_interconnect():
    # An independent assembler as the oracle: python-control's interconnect.
    r = ranks(1, 2, 1, 1, 1)
    ours = quarter_car(r, quarter_car_interconnection())
    names = list(QUARTER_CAR_VARIANTS)
    parts = []
    for name in names:
        m = QUARTER_CAR_VARIANTS[name](r[name])
        parts.append(control.ss(m.A, m.B, m.C, m.D, inputs=list(m.inputs), outputs=list(m.outputs),
                                states=list(m.states), name=name))
    links = []
    for below, above in zip(names, names[1:]):
        links += [[f"{above}.v_base", f"{below}.v"], [f"{above}.a_base", f"{below}.a"],
                  [f"{below}.F_top", f"{above}.F_base"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it warns about the inputs held at zero
        theirs = control.interconnect(parts, connections=links, inplist=[["Tire.v_base"]],
                                      outlist=["Tire.deflection", "UpperBody.a"])
    assert ours.shape == (12, 1, 2)
    # Entries reach 1e5 (k_b / m_a); 1e-9 relative is a few roundings there.
    for mine, other in ((ours.A, theirs.A), (ours.B, theirs.B), (ours.C, theirs.C), (ours.D, theirs.D)):
        np.testing.assert_allclose(mine, other, rtol=1e-9, atol=1e-9 * np.abs(other).max())


@pytest.mark.parametrize("variant", list(itertools.product((0, 1), repeat=3)))
def test_fig1_tree_with_rigid_branches_matches_hand_derivation(variant):
    r = dict(zip([name for name, _ in FIG1_COMPONENTS], variant))
    ours, theirs = fig1_connected(r), fig1_system(r)
    assert ours.states == theirs.states
    assert_same(ours, theirs.A, theirs.B, theirs.C, theirs.D)


def test_names_and_units_follow_the_components():
    model = quarter_car(ranks(1, 2, 0, 0, 0), quarter_car_interconnection(("tire_deflection",)))
    assert model.states == ("Tire.delta", "Tire.v", "Suspension.delta_s", "Suspension.delta_a",
                            "Suspension.v_a", "Suspension.v")
    assert model.state_units == ("m", "m/s", "m", "m", "m/s", "m/s")
    assert model.input_units == ("m/s",) and model.output_units == ("m",)


def gain(name, value=1.0):
    """A static component y = value * u."""
    return LinearModel(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[value]], [], ["u"], ["y"], name=name)


def test_singular_loop_is_reported_with_its_signals():
    wiring = Interconnection([("P.y", "Q.u"), ("Q.y", "P.u")], {}, {"out": "Q.y"})
    with pytest.raises(UserError, match=r"algebraic loop through P\.y, Q\.y"):
        connect({"P": gain("P"), "Q": gain("Q")}, wiring)


def test_rigid_masses_that_cancel_make_a_singular_loop():
    # A rigid top mass of -1 kg on a compliant 1 kg mass: m a = ... - F_top
    # with F_top = -1 * a has no unique solution for a.
    parts = {"Lower": compliant(10.0, 1.0, 1.0), "Upper": rigid(-1.0)}
    wiring = chain_interconnection(parts, "v_in", {"a": "Upper.a"})
    with pytest.raises(UserError) as raised:
        connect(parts, wiring)
    assert "Lower.a" in str(raised.value) and "Upper.F_base" in str(raised.value)


def test_a_nonsingular_static_loop_is_solved():
    # P: y = 0.5 u + 0.5 r and Q: y = 0.5 u, in a loop u_P = y_Q, u_Q = y_P:
    # y_P = 0.25 y_P + 0.5 r, so y_P = r * 0.5 / 0.75.
    P = LinearModel(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[0.5, 0.5]], [], ["u", "r"], ["y"])
    wiring = Interconnection([("P.y", "Q.u"), ("Q.y", "P.u")], {"r": ["P.r"]}, {"out": "P.y"})
    model = connect({"P": P, "Q": gain("Q", 0.5)}, wiring)
    assert model.D[0, 0] == pytest.approx(0.5 / 0.75, rel=1e-15)  # one LU solve of a 2-by-2


@pytest.mark.parametrize("wiring, message", [
    (Interconnection([("Nobody.y", "P.u")], {}, {}), "names no component"),
    (Interconnection([("P.z", "P.u")], {}, {}), "has no output 'z'"),
    (Interconnection([], {"r": ["P.w"]}, {}), "has no input 'w'"),
    (Interconnection([("P.y", "P.u")], {"r": ["P.u"]}, {}), "driven twice"),
    (Interconnection([], {}, {"out": "P.u"}), "has no output 'u'"),
])
def test_bad_references_are_user_errors(wiring, message):
    with pytest.raises(UserError, match=message):
        connect({"P": gain("P", 0.5)}, wiring)


def test_component_names_with_dots_resolve_to_the_longest_match():
    wiring = Interconnection([], {"r": ["car.tire.u"]}, {"out": "car.tire.y"})
    model = connect({"car": gain("car", 2.0), "car.tire": gain("car.tire", 3.0)}, wiring)
    assert model.D[0, 0] == 3.0


def test_wiring_reused_across_variants_gives_the_same_systems():
    shared = quarter_car_interconnection()
    for r in (ranks(1, 0, 0, 0, 0), ranks(1, 1, 0, 1, 0), ranks(1, 0, 0, 0, 0), ranks(0, 2, 1, 0, 1)):
        reused, fresh = quarter_car(r, shared), quarter_car(r, quarter_car_interconnection())
        assert_same(reused, fresh.A, fresh.B, fresh.C, fresh.D)
