"""Tests of what a study varies and how it is sampled (fmu_moda.workflow.study_sampling): the
quantities, the grid, the Latin hypercube, and the size of a study."""

import numpy as np
import pytest

from fmu_moda.errors import UserError
from fmu_moda.workflow.study import load_study

from study_files import BASE, write


def test_a_grid_is_every_combination_in_order(workflows):
    study = load_study(
        write(
            workflows,
            f"""study: grid
workflow: {BASE}
vary:
  Suspension.k_s: {{from: 8000, to: 32000, num: 3, scale: log}}
  criteria.froi: [50, 100]
""",
        )
    )
    assert study.sampling == "grid" and len(study.cases) == 6
    # numpy's geomspace: 16000 to rounding (its ends are exact).
    np.testing.assert_allclose(
        [tuple(c.values.values()) for c in study.cases],
        [(8000.0, 50.0), (8000.0, 100.0), (16000.0, 50.0), (16000.0, 100.0), (32000.0, 50.0), (32000.0, 100.0)],
        rtol=1e-14,
    )
    # The values are in each case's workflow, where the workflow loader reads them.
    case = study.cases[3]
    assert case.spec.criteria.froi == 100.0
    suspension = case.spec.component("Suspension")
    assert all(
        v.parameters["k_s"] == pytest.approx(16000.0, rel=1e-15) for v in suspension.variants if "k_s" in v.parameters
    )
    assert len({c.id for c in study.cases}) == 6


def test_latin_hypercube_samples_within_the_ranges_reproducibly(workflows):
    text = f"""study: sampled
workflow: {BASE}
vary:
  Suspension.k_s: {{from: 8000, to: 32000, num: 2, scale: log}}
  Tire.k_t: {{from: 1.0e5, to: 3.0e5, num: 2}}
sampling: {{method: latin-hypercube, samples: 7, seed: 3}}
"""
    first, again = load_study(write(workflows, text)), load_study(write(workflows, text, "again.yaml"))
    values = np.array([list(c.values.values()) for c in first.cases])
    assert values.shape == (7, 2)
    assert np.all((values[:, 0] >= 8000) & (values[:, 0] <= 32000))
    assert np.all((values[:, 1] >= 1e5) & (values[:, 1] <= 3e5))
    # One sample per stratum of each quantity (Latin), log-spaced for k_s.
    strata = np.floor(7 * np.log(values[:, 0] / 8000) / np.log(4)).astype(int)
    assert sorted(strata) == list(range(7))
    assert [c.id for c in first.cases] == [c.id for c in again.cases]


@pytest.mark.parametrize(
    "vary, message",
    [
        (
            "  Suspenson.k_s: [1]",
            r"study\.yaml:4: vary\.Suspenson\.k_s: names no component of .* \(did you mean "
            r"Suspension\?\)",
        ),
        (
            "  Suspension.k_ss: [1]",
            r"study\.yaml:4: vary\.Suspension\.k_ss: Suspension has no parameter 'k_ss' "
            r"\(did you mean k_s",
        ),
        ("  Suspension[5].k_s: [1]", r"study\.yaml:4: vary\.Suspension\[5\]\.k_s: Suspension has ranks 0 to 2"),
        ("  criteria.frio: [1]", r"study\.yaml:4: vary\.criteria\.frio: unknown criterion \(did you mean froi\?\)"),
        ("  k_s: [1]", r"study\.yaml:4: vary\.k_s: is not a quantity; write Component\.parameter"),
        ("  Suspension.k_s: []", r"study\.yaml:4: vary\.Suspension\.k_s: the list of values is empty"),
        (
            "  Suspension.k_s: [1, soft]",
            r"study\.yaml:4: vary\.Suspension\.k_s\[1\]: must be a number, not the text 'soft'",
        ),
        ("  Suspension.k_s: {from: 1, to: 2}", r"study\.yaml:4: vary\.Suspension\.k_s: the key 'num' is missing"),
        ("  Suspension.k_s: {from: -1, to: 2, num: 3, scale: log}", r"a log scale needs positive ends"),
        ("  Suspension.k_s: {from: 1, to: 2, num: 3, scale: cubic}", r"scale: the text 'cubic' is not a scale"),
        ("  Suspension.k_s: {from: 1, to: 2, num: 0}", r"num: must be a whole number of values, at least 1"),
    ],
)
def test_bad_quantities_name_the_line(workflows, vary, message):
    with pytest.raises(UserError, match=message):
        load_study(write(workflows, f"study: bad\nworkflow: {BASE}\nvary:\n{vary}\n"))


def test_vary_reads_numbers_as_yaml_1_2_does(workflows):
    # 0144 is 144 (YAML 1.1: octal 100); 0o144, 0x64, 1e2 are 100.
    study = load_study(
        write(
            workflows,
            f"""study: yaml 1.2
workflow: {BASE}
vary:
  Tire.k_t: [0144, 0o144, 0x64, 1e2, +12, -.5]
  criteria.froi: {{from: 0144, to: 1e3, num: 1}}
""",
        )
    )
    assert [c.values["Tire.k_t"] for c in study.cases] == [144, 100, 100, 100.0, 12, -0.5]
    assert study.cases[0].spec.component("Tire").variants[1].parameters["k_t"] == 144
    assert study.cases[0].spec.criteria.froi == 144.0


@pytest.mark.parametrize(
    "written, yaml_1_1",
    [("1:40", "100"), ("1:2", "62"), ("1_00", "100"), ("0b1100100", "100"), ("yes", None), ("off", None)],
)
def test_vary_refuses_yaml_1_1_numbers_as_text(workflows, written, yaml_1_1):
    hint = (
        f" ({written} is text in YAML 1.2, not the {yaml_1_1} of YAML 1.1; write {yaml_1_1} if that is meant)"
        if yaml_1_1
        else ""
    )
    for vary, key in [
        (f"  Tire.k_t: [185549, {written}]", "vary.Tire.k_t[1]"),
        (f"  criteria.froi: {{from: {written}, to: 200, num: 2}}", "vary.criteria.froi.from"),
    ]:
        path = write(workflows, f"study: bad\nworkflow: {BASE}\nvary:\n{vary}\n")
        with pytest.raises(UserError) as raised:
            load_study(path)
        assert str(raised.value) == f"{path}:4: {key}: must be a number, not the text '{written}'{hint}"


# --------------------------------------------------------------------------- the size of a study


def spy_on_ranges(monkeypatch) -> list:
    """The numbers of values of every range made (numpy's linspace and geomspace)."""
    made = []
    for name in ("linspace", "geomspace"):
        original = getattr(np, name)
        monkeypatch.setattr(
            np,
            name,
            lambda start, stop, num, *args, _original=original, **kwargs: (
                made.append(num),
                _original(start, stop, num, *args, **kwargs),
            )[1],
        )
    return made


def test_a_huge_range_is_refused_by_its_count_before_it_is_made(workflows, monkeypatch):
    made = spy_on_ranges(monkeypatch)
    path = write(
        workflows,
        f"study: huge\nworkflow: {BASE}\nvary:\n  Suspension.k_s: {{from: 8000, to: 32000, num: 1000000000}}\n",
    )
    with pytest.raises(UserError) as raised:
        load_study(path)
    assert str(raised.value) == (
        f"{path}:4: vary.Suspension.k_s.num: 1,000,000,000 values, more than the "
        "100,000 cases a study may have; give at most 100,000"
    )
    assert made == []


def test_a_grid_is_counted_before_any_range_is_made(workflows, monkeypatch):
    made = spy_on_ranges(monkeypatch)
    path = write(
        workflows,
        f"study: huge\nworkflow: {BASE}\nvary:\n"
        "  Suspension.k_s: {from: 8000, to: 32000, num: 50000}\n"
        "  Tire.k_t: {from: 1.0e5, to: 3.0e5, num: 50000}\n",
    )
    with pytest.raises(UserError) as raised:
        load_study(path)
    assert str(raised.value) == (
        f"{path}: sampling: the grid has 2,500,000,000 cases (50,000 of Suspension.k_s x "
        "50,000 of Tire.k_t), more than 100,000; vary fewer values or sample with "
        "latin-hypercube"
    )
    assert made == []


@pytest.mark.parametrize("seed, said", [("-5", "the number -5"), ("1.5", "the number 1.5"), ("x", "the text 'x'")])
def test_a_seed_is_a_non_negative_whole_number(workflows, seed, said):
    path = write(
        workflows,
        f"study: seeded\nworkflow: {BASE}\nvary:\n"
        "  Suspension.k_s: {from: 8000, to: 32000, num: 2}\n"
        f"sampling:\n  method: latin-hypercube\n  samples: 3\n  seed: {seed}\n",
    )
    with pytest.raises(UserError) as raised:
        load_study(path)
    assert str(raised.value) == f"{path}:8: sampling.seed: must be a whole number, at least 0, not {said}"


def test_a_grid_takes_no_seed(workflows):
    path = write(
        workflows, f"study: x\nworkflow: {BASE}\nvary:\n  Tire.k_t: [1.0e5]\nsampling: {{method: grid, seed: 3}}\n"
    )
    with pytest.raises(UserError, match=r"study\.yaml:5: sampling\.seed: applies to latin-hypercube"):
        load_study(path)
