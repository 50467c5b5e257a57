"""Tests of the figures of a study (fmu_moda.batch.figures): PNG files of the
stated size with something drawn, for every shape of study, failed cases
included; the ranks' colours told apart, measured in the PNG; the units on
the axes; the FRF-error map's values. How they read was judged by eye."""

import itertools

import matplotlib.image
import numpy as np
import pytest
from matplotlib.colors import to_rgb

from fmu_moda.batch import figures as study_figures
from fmu_moda.bundle.figure_style import DPI, save

COMPONENTS = ["Tire", "Suspension", "Seat"]
UNITS = {"k": "N/m", "c": "N.s/m", "a": "kg"}
#: The least CIELAB distance (CIE76 ΔE*ab) between the colours of two ranks.
#: About 2.3 is the least difference a person notices side by side; the
#: sequential oranges this palette replaced put system ranks 4 and 5 16.1
#: apart, which read as one colour in a map. tab10's nearest pair is 27.7.
MIN_RANK_DISTANCE = 25.0


def rows(keys, values, failed=()):
    out = []
    for k, point in enumerate(values):
        row = {"case": f"c{k}", "number": k, "workflow": f"w{k}.yaml", "status": "failed" if k in failed else "done"}
        row.update(dict(zip(keys, point)))
        for j, component in enumerate(COMPONENTS):
            row[f"rank {component}"] = "" if k in failed else (k + j) % 3
        row["system rank"] = "" if k in failed else sum((k + j) % 3 for j in range(3))
        row["max frf error"] = "" if k in failed else 0.01 * (k + 1)
        out.append(row)
    return out


def reports(count, failed=(), outputs=("x", "y")):
    """Each case's deduction.json as far as the figures read it: two inputs
    per output, the complex error of the second input the larger."""
    return [
        None
        if k in failed
        else {
            "frequency_response_error": [
                {"input": u, "output": y, "complex": {"max_relative_error": 0.01 * (k + 1) * (i + 1) * (j + 1)}}
                for j, y in enumerate(outputs)
                for i, u in enumerate(("u", "v"))
            ]
        }
        for k in range(count)
    ]


def saved(figure, path):
    save(figure, path, DPI)
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 400
    assert image[..., :3].std() > 0.05
    return image


def lab(rgb):
    """sRGB (0 to 1) to CIELAB (D65), as the CIE defines them."""
    c = np.asarray(rgb, float)
    c = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    xyz = (
        c
        @ np.array(
            [[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750], [0.0193339, 0.1191920, 0.9503041]]
        ).T
    )
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


def test_lab_is_the_cie_conversion():
    # Reference values: white, and sRGB red (L* 53.24, a* 80.09, b* 67.20).
    assert np.allclose(lab([1.0, 1.0, 1.0]), [100.0, 0.0, 0.0], atol=0.01)
    assert np.allclose(lab([1.0, 0.0, 0.0]), [53.24, 80.09, 67.20], atol=0.01)


@pytest.mark.parametrize("log", [True, False])
def test_one_quantity(tmp_path, log):
    data = rows(["k"], [(v,) for v in np.geomspace(1e3, 1e5, 7)], failed=(3,))
    figure = study_figures.one_quantity_figure(data, COMPONENTS, "k", log, units=UNITS)
    saved(figure, tmp_path / "one.png")
    assert figure.axes[1].get_xlabel() == "k (N/m)"


def test_two_quantities(tmp_path):
    grid = [(a, b) for a in (1e3, 1e4, 1e5) for b in (10.0, 20.0)]
    data = rows(["k", "c"], grid, failed=(4,))
    figure = study_figures.two_quantities_figure(data, COMPONENTS, ("k", "c"), (True, False), title="two", units=UNITS)
    saved(figure, tmp_path / "two.png")
    maps = [axes for axes in figure.axes if axes.get_label() != "<colorbar>"]
    assert [(axes.get_xlabel(), axes.get_ylabel()) for axes in maps] == [("k (N/m)", "c (N.s/m)")] * 2


def test_three_quantities_one_panel_per_pair(tmp_path):
    rng = np.random.default_rng(0)
    data = rows(["a", "b", "c"], [tuple(p) for p in rng.uniform(1, 10, (9, 3))])
    figure = study_figures.pairs_figure(data, ["a", "b", "c"], [False, False, True], units=UNITS)
    saved(figure, tmp_path / "pairs.png")
    labels = {axes.get_xlabel() for axes in figure.axes if axes.get_visible()} - {""}
    assert labels == {"a (kg)", "b"}  # b has no unit


def test_a_list_of_workflows(tmp_path):
    saved(study_figures.cases_figure(rows([], [()] * 4, failed=(1,)), COMPONENTS), tmp_path / "cases.png")


def test_every_case_failed_still_draws(tmp_path):
    data = rows(["k"], [(1.0,), (2.0,)], failed=(0, 1))
    save(study_figures.one_quantity_figure(data, COMPONENTS, "k", False), tmp_path / "one.png", DPI)
    figure = study_figures.two_quantities_figure(
        rows(["k", "c"], [(1.0, 2.0)], failed=(0,)), COMPONENTS, ("k", "c"), (False, False)
    )
    save(figure, tmp_path / "two.png", DPI)
    outputs, errors = study_figures.output_errors([None, None])
    assert outputs == [] and errors.shape == (0, 2)
    assert (tmp_path / "one.png").is_file() and (tmp_path / "two.png").is_file()


# --------------------------------------------------------------------------- colours


def test_the_ranks_colours_are_told_apart():
    colours = lab([study_figures.rank_colour(rank) for rank in range(10)])
    distances = [np.linalg.norm(colours[i] - colours[j]) for i, j in itertools.combinations(range(10), 2)]
    assert min(distances) >= MIN_RANK_DISTANCE, min(distances)
    # What the defect was: the old palette's ranks 4 and 5.
    assert np.linalg.norm(lab(to_rgb("#a63603")) - lab(to_rgb("#7f2704"))) < MIN_RANK_DISTANCE


def test_the_map_colours_each_cell_by_its_rank_and_writes_it(tmp_path):
    # A 4 x 3 grid of system ranks 0 to 9 (every rank of the palette), one case failed.
    grid = [(a, b) for b in (10.0, 20.0, 40.0) for a in (1e3, 1e4, 1e5, 1e6)]
    data = rows(["k", "c"], grid, failed=(11,))
    for k, row in enumerate(data[:11]):
        row["system rank"] = k if k < 10 else 3
    figure = study_figures.two_quantities_figure(data, COMPONENTS, ("k", "c"), (True, True), units=UNITS)
    image = matplotlib.image.imread(save(figure, tmp_path / "two.png", DPI))
    rank_map = figure.axes[0]
    written = {(round(t.get_position()[0]), round(t.get_position()[1])): t.get_text() for t in rank_map.texts}
    height = image.shape[0]
    for k, row in enumerate(data[:11]):
        x, y = float(row["k"]), float(row["c"])
        assert written[(round(x), round(y))] == str(row["system rank"])
        # The cell's colour in the PNG, a quarter of a cell off its centre (clear of the number).
        centre = rank_map.transData.transform((x, y))
        beside = rank_map.transData.transform((x * 10**0.25, y * 2**0.25))
        column, line = int(round(beside[0])), int(round(height - beside[1]))
        assert abs(centre[0] - beside[0]) > 10  # well inside the cell, not at its centre
        drawn = image[line, column, :3]
        # 8-bit PNG rounding: within 1/255 of the palette's colour.
        assert np.allclose(drawn, study_figures.rank_colour(row["system rank"]), atol=1.5 / 255), (k, drawn)
    assert "11" not in written.values() and len(written) == 11  # the failed case has no number


def test_the_text_on_a_cell_contrasts_with_it():
    assert study_figures.ink("#ffffff") == study_figures.ink("#ffeda0") != study_figures.ink("#1f77b4")
    assert study_figures.ink("#08306b") == "white"


def test_labels_name_the_unit_and_only_a_known_one():
    assert study_figures.axis_label("Suspension.k_s", {"Suspension.k_s": "N/m"}) == "Suspension.k_s (N/m)"
    assert study_figures.axis_label("criteria.alpha", {"criteria.alpha": ""}) == "criteria.alpha"
    assert study_figures.axis_label("x", None) == "x"


# --------------------------------------------------------------------------- the FRF-error map


def test_the_largest_complex_error_of_each_output_over_its_inputs():
    outputs, errors = study_figures.output_errors(reports(3, failed=(1,)))
    assert outputs == ["x", "y"]
    # Case k, output j: the larger input's error, 0.01 (k + 1) * 2 * (j + 1).
    expected = np.array([[0.02, np.nan, 0.06], [0.04, np.nan, 0.12]])
    assert np.allclose(errors, expected, equal_nan=True)
    # "inf" (strict JSON's infinity) reads as infinite.
    infinite = {"frequency_response_error": [{"output": "x", "complex": {"max_relative_error": "inf"}}]}
    assert study_figures.output_errors([infinite])[1][0, 0] == np.inf


@pytest.mark.parametrize("keys", [["k", "c"], ["k"], [], ["k", "c", "a"]])
def test_the_error_map_writes_each_cases_error_in_percent(tmp_path, keys):
    values = [(1e3, 10.0), (1e4, 10.0), (1e3, 20.0), (1e4, 20.0)]
    data = rows(keys, [point[: len(keys)] + (1.0,) * (len(keys) - 2) for point in values], failed=(2,))
    outputs, errors = study_figures.output_errors(reports(4, failed=(2,)))
    figure = study_figures.frf_error_figure(data, outputs, errors, keys, [True] * len(keys), units=UNITS)
    saved(figure, tmp_path / "errors.png")
    maps = [axes for axes in figure.axes if axes.get_label() != "<colorbar>" and axes.get_visible()]
    bars = [axes for axes in figure.axes if axes.get_label() == "<colorbar>"]
    assert bars and all("FRF error (%)" in bar.get_ylabel() for bar in bars)
    written = sorted(float(t.get_text()) for axes in maps for t in axes.texts)
    expected = sorted(100 * e for e in errors[np.isfinite(errors)])
    assert np.allclose(written, expected, rtol=5e-3)  # written with 3 significant digits
    if keys:
        assert maps[0].get_xlabel() == "k (N/m)" or maps[0].get_xlabel() == "case"
    if len(keys) == 2:
        assert [axes.get_title() for axes in maps] == outputs and maps[0].get_ylabel() == "c (N.s/m)"


def test_the_error_map_of_scattered_cases(tmp_path):
    # Not a grid (a Latin hypercube): a square at each case, each written.
    rng = np.random.default_rng(1)
    data = rows(["k", "c"], [tuple(p) for p in rng.uniform(1, 10, (6, 2))])
    outputs, errors = study_figures.output_errors(reports(6, outputs=("x",)))
    figure = study_figures.frf_error_figure(data, outputs, errors, ["k", "c"], [False, False], units=UNITS)
    saved(figure, tmp_path / "errors.png")
    assert len(figure.axes[0].texts) == 6
