"""Named linear models: conversion to python-control, JSON and npz."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_moda.errors import UserError
from fmu_moda.moda.linear_model import LinearModel, format_text


def spring_mass() -> LinearModel:
    return LinearModel(
        [[0.0, -1.0], [400.0, -4.0]],
        [[1.0, 0.0], [4.0, -1.0]],
        [[0.0, 1.0]],
        [[0.0, 0.0]],
        ["delta", "v"],
        ["v_base", "F_top"],
        ["v"],
        ["m", "m/s"],
        ["m/s", "N"],
        ["m/s"],
        name="Fig. 1 subsystem",
    )


def test_statespace_carries_the_names_and_the_response():
    model = spring_mass()
    system = model.to_statespace()
    assert system.state_labels == ["delta", "v"]
    assert system.input_labels == ["v_base", "F_top"] and system.output_labels == ["v"]
    assert system.name == "Fig_ 1 subsystem"  # python-control allows no '.' in a name
    # DC gain of v from v_base is 1 (the mass follows the base); from F_top 0.
    np.testing.assert_allclose(system.dcgain(), [[1.0, 0.0]], atol=1e-12)


def test_json_and_npz_round_trip(tmp_path):
    model = spring_mass()
    data = json.loads(model.to_json())
    assert {"A", "B", "C", "D", "states", "inputs", "outputs"} <= set(data)
    for copy in (LinearModel.from_json(model.to_json()), LinearModel.from_dict(data)):
        assert copy.states == model.states and copy.output_units == model.output_units
        np.testing.assert_array_equal(copy.A, model.A)
    path = tmp_path / "m.npz"
    path.write_bytes(model.to_npz_bytes())
    loaded = LinearModel.from_npz(path)
    assert loaded.name == model.name and loaded.input_units == ("m/s", "N")
    np.testing.assert_array_equal(loaded.B, model.B)


def test_json_and_npz_say_what_they_are_and_earlier_json_still_reads(tmp_path):
    model = spring_mass()
    data = json.loads(model.to_json())
    assert (data["schema"], data["schema_version"]) == ("fmu-moda.linear-model", 1)
    (tmp_path / "m.npz").write_bytes(model.to_npz_bytes())
    with np.load(tmp_path / "m.npz") as archive:
        assert (str(archive["schema"]), int(archive["schema_version"])) == ("fmu-moda.linear-model", 1)
    # Written before the schema named what it is: a bare version number.
    earlier = {key: value for key, value in data.items() if key != "schema_version"} | {"schema": 1}
    np.testing.assert_array_equal(LinearModel.from_dict(earlier).A, model.A)
    with pytest.raises(UserError, match=r"^m\.json: schema_version 2 is newer than this fmu-moda reads \(1\)"):
        LinearModel.from_dict({**data, "schema_version": 2}, "m.json")


def test_models_without_states_keep_their_shapes():
    rigid = LinearModel(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 0.0]], [], ["a", "b"], ["y"])
    assert rigid.shape == (0, 2, 1)
    assert LinearModel.from_json(rigid.to_json()).D.tolist() == [[1.0, 0.0]]


def test_bad_shapes_and_duplicate_names_are_refused():
    with pytest.raises(ValueError, match="B has shape"):
        LinearModel([[0.0]], [[1.0, 2.0]], [[1.0]], [[0.0]], ["x"], ["u"], ["y"])
    with pytest.raises(ValueError, match="duplicate state names"):
        LinearModel(np.eye(2), np.zeros((2, 1)), np.zeros((1, 2)), [[0.0]], ["x", "x"], ["u"], ["y"])


def test_bad_json_is_one_clear_line():
    with pytest.raises(UserError, match="tire.json: key 'D' is missing"):
        LinearModel.from_dict({"A": [], "B": [], "C": [], "states": [], "inputs": [], "outputs": []}, "tire.json")
    with pytest.raises(UserError, match="tire.json: not valid JSON"):
        LinearModel.from_json("{", "tire.json")


def test_text_form_labels_rows_and_columns():
    text = format_text(spring_mass())
    assert "states:  delta [m], v [m/s]" in text
    assert "A (dx/dt by x)" in text and "D (y by u)" in text
    row = next(line for line in text.splitlines() if line.strip().startswith("v ") and "400" in line)
    assert row.split()[1:] == ["400", "-4"]


def test_a_matrix_that_is_not_finite_is_refused_where_the_model_is_built():
    with pytest.raises(UserError, match=r"Plant: A\[1,2\] is nan; a model's matrices must be finite"):
        LinearModel(
            [[0.0, float("nan")], [1.0, -1.0]],
            [[1.0], [0.0]],
            [[1.0, 0.0]],
            [[0.0]],
            ["x1", "x2"],
            ["u"],
            ["y"],
            name="Plant",
        )
    with pytest.raises(UserError, match=r"a linear model: D\[1,1\] is inf"):
        LinearModel([[-1.0]], [[1.0]], [[1.0]], [[float("inf")]], ["x"], ["u"], ["y"])


def test_the_operating_point_is_optional_checked_and_kept_by_json_and_npz(tmp_path):
    import dataclasses

    model = spring_mass()
    assert model.x0 is None and "x0" not in model.to_dict()  # unknown: written as before
    at_rest = dataclasses.replace(model, x0=[0.0245, 0.0], u0=[0.0, 9.81], y0=[0.0])
    assert at_rest.x0.tolist() == [0.0245, 0.0] and at_rest.u0.dtype == np.float64
    copies = [LinearModel.from_dict(json.loads(at_rest.to_json()))]
    (tmp_path / "m.npz").write_bytes(at_rest.to_npz_bytes())
    copies.append(LinearModel.from_npz(tmp_path / "m.npz"))
    for copy in copies:
        assert (copy.x0.tolist(), copy.u0.tolist(), copy.y0.tolist()) == ([0.0245, 0.0], [0.0, 9.81], [0.0])
    # The state space is of the deviations from it: the same matrices.
    np.testing.assert_array_equal(at_rest.to_statespace().A, model.A)
    with pytest.raises(ValueError, match="u0 has 1 values, expected 2"):
        dataclasses.replace(model, u0=[0.0])
    with pytest.raises(UserError, match=r"Fig. 1 subsystem: y0\[1\] is inf; a model's operating point must be finite"):
        dataclasses.replace(model, y0=[float("inf")])


def test_an_assembled_model_is_the_checked_one_and_still_refuses_what_is_not_finite():
    # LinearModel.assembled skips the checks an assembly's parts already
    # passed, but not finiteness: a NaN or Inf entry is refused as ever.
    A, B, C, D = np.array([[-1.0, 2.0], [0.0, -3.0]]), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))
    names = (("K.x", "K.v"), ("u",), ("y",))
    units = (("m", "m/s"), (None,), ("N",))
    fast = LinearModel.assembled(A, B, C, D, *names, *units, "system")
    checked = LinearModel(A, B, C, D, *names, *units, "system")
    assert fast.to_dict() == checked.to_dict() and fast.x0 is None and fast.shape == (2, 1, 1)
    with pytest.raises(UserError, match=r"A\[2,1\] is nan"):
        LinearModel.assembled(np.array([[-1.0, 2.0], [np.nan, -3.0]]), B, C, D, *names, *units, "system")
    huge = np.full((2, 2), 1e308)  # its sum overflows: every check runs, and passes
    assert np.array_equal(LinearModel.assembled(huge, B, C, D, *names, *units).A, huge)
