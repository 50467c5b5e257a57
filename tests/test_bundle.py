"""Bundle helpers (the bundle itself is checked end to end in test_cli_deduce.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_moda.bundle import _check_outdir, _strict, slug
from fmu_moda.errors import UserError


def test_slug_makes_file_names():
    assert slug("quarter car with driver") == "quarter_car_with_driver"
    assert slug("Fig. 1 spring-mass system, rigid coupling") == "Fig._1_spring-mass_system_rigid_coupling"
    assert slug("...") == "system"


def test_strict_json_has_no_non_finite_numbers():
    data = _strict({"a": [1.0, float("inf"), np.float64("-inf")], "b": float("nan"), "c": "x"})
    assert data == {"a": [1.0, "inf", "-inf"], "b": "nan", "c": "x"}
    json.dumps(data, allow_nan=False)


def test_only_bundles_or_empty_folders_are_replaced(tmp_path):
    _check_outdir(tmp_path / "new")
    (tmp_path / "empty").mkdir()
    _check_outdir(tmp_path / "empty")
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    (bundle / "deduction.json").write_text("{}")
    _check_outdir(bundle)
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="is not a folder"):
        _check_outdir(tmp_path / "file")
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("1")
    with pytest.raises(UserError, match="not an fmu-moda bundle"):
        _check_outdir(other)
