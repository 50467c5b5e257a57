"""Tests of the figures' shared look: ticks drawn as markers, the mathtext parser built once."""

import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest

from fmu_moda.bundle.figure_style import unlabelled_ticks_as_markers


def _pixels(figure):
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    buffer.seek(0)
    return matplotlib.image.imread(buffer)


def _log_panels(decades, sharex=True):
    from matplotlib.figure import Figure

    figure = Figure(figsize=(5, 4))
    panels = figure.subplots(2, 1, sharex=sharex)
    for axes in panels:
        axes.loglog([1, 1e3], [1, 10.0**decades])
        axes.set_xlim(1, 1e3)
        axes.set_ylim(1, 10.0**decades)
        axes.grid(True, which="major", axis="y")
    return figure, panels


@pytest.mark.parametrize("decades", [0.7, 1.5, 4])
def test_unlabelled_ticks_drawn_as_markers_are_the_same_picture(decades):
    # Pixel for pixel the picture matplotlib draws with a Tick per tick, on
    # shared log axes: x of 3 decades (no minor tick labelled); y of 4 and
    # 1.5 decades (two powers of ten in view: none labelled) and of 0.7
    # (one power of ten in view: minor ticks labelled, so kept).

    plain, _ = _log_panels(decades)
    marked, panels = _log_panels(decades)
    unlabelled_ticks_as_markers(panels)
    assert np.array_equal(_pixels(plain), _pixels(marked))

    def own(axis, which):  # does matplotlib still draw these ticks itself?
        return (axis.minorTicks if which == "minor" else axis.majorTicks)[0].tick1line.get_visible()

    # The x axes' minor ticks became markers; so did the y axes' where unlabelled.
    assert [own(axes.xaxis, "minor") for axes in panels] == [False, False]
    assert [own(axes.yaxis, "minor") for axes in panels] == [decades < 1, decades < 1]
    # The upper panel's x ticks have hidden labels: markers too. The lower
    # one's are labelled, and the y axes' have grid lines: kept.
    assert [own(axes.xaxis, "major") for axes in panels] == [False, True]
    assert [own(axes.yaxis, "major") for axes in panels] == [True, True]


def test_the_math_parser_is_built_once_and_kept_for_the_figures(tmp_path):
    # In a fresh interpreter, as the drawers' parent is before it forks.
    script = f"""
import numpy as np
from matplotlib.mathtext import MathTextParser
from fmu_moda.bundle.bode import bode_figure
from fmu_moda.bundle.figure_style import build_math_parser
from fmu_moda.moda.linear_model import LinearModel
assert MathTextParser._parser is None
build_math_parser()
built = MathTextParser._parser
assert built is not None
model = LinearModel(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)),
                    inputs=["u"], outputs=["y"], states=["x"])
bode_figure(model, model, "u", "y", 10.0, {str(tmp_path / "bode.png")!r})
assert MathTextParser._parser is built  # the log axes' labels used it, not a parser of their own
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "bode.png").stat().st_size > 0


@pytest.mark.parametrize("size", [(5.0, 4.0), (8.0, 6.4), (3.33, 2.01)])
def test_a_saved_figure_has_the_pixels_resolution_and_software_of_matplotlibs_own_png(tmp_path, size):
    # The oracle: the same figure saved by matplotlib as a PNG (through
    # Pillow), read back by Pillow as a viewer would read either file.
    from matplotlib.figure import Figure
    from PIL import Image

    from fmu_moda.bundle.figure_style import save

    def drawn():
        figure = Figure(figsize=size)
        axes = figure.subplots()
        axes.plot([0, 1, 2], [0, 1, 0.5], lw=2)
        axes.set_title("ρ and σ", fontsize=9)
        axes.set_yscale("log")
        return figure

    mine = save(drawn(), tmp_path / "mine.png", 150)
    drawn().savefig(tmp_path / "theirs.png", dpi=150)
    with Image.open(mine) as ours, Image.open(tmp_path / "theirs.png") as theirs:
        assert ours.format == theirs.format == "PNG" and ours.mode == theirs.mode == "RGBA"
        assert ours.size == theirs.size == (int(size[0] * 150), int(size[1] * 150))
        assert np.array_equal(np.asarray(ours), np.asarray(theirs))
        assert ours.info["dpi"] == theirs.info["dpi"] and ours.info["Software"] == theirs.info["Software"]
