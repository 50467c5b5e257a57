"""Tests of the engine's data (``fmu_moda.moda.engine_data``): criteria the
method cannot use are user errors; candidates' ranks are a mapping."""

import pickle

import pytest

from fmu_moda.errors import UserError
from fmu_moda.moda.engine_data import Criteria, Ranks


@pytest.mark.parametrize(
    "criteria",
    [
        dict(froi=0, alpha=0.1, epsilon=0.1),
        dict(froi=100, alpha=-1, epsilon=0.1),
        dict(froi=100, alpha=0.1, epsilon=2.0),
        dict(froi=float("nan"), alpha=0.1, epsilon=0.1),
    ],
)
def test_bad_criteria_are_user_errors(criteria):
    with pytest.raises(UserError):
        Criteria(**criteria)


def test_ranks_are_a_mapping_over_a_shared_tuple():
    zeros = Ranks.zeros(("Tire", "Suspension", "Seat"))
    raised = zeros.raised(1)
    assert raised.key == (0, 1, 0) and raised["Suspension"] == 1 and raised.names is zeros.names
    assert raised == {"Tire": 0, "Suspension": 1, "Seat": 0} and dict(raised) == {"Tire": 0, "Suspension": 1, "Seat": 0}
    assert raised.lowered(raised.position("Suspension")) == zeros and raised != zeros
    assert list(raised) == ["Tire", "Suspension", "Seat"] and len(raised) == 3
    assert pickle.loads(pickle.dumps(raised)) == raised
    with pytest.raises(TypeError):
        raised["Tire"] = 1  # immutable: candidates share it
