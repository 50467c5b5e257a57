"""The look the bundle's figures share: resolution, colours, legends' model names, saving.

:mod:`fmu_moda.bundle.figures` (the progression, the ε search, poles and
zeros) and :mod:`fmu_moda.bundle.bode` (the Bode figure) draw with these, so
that every figure of a bundle reads alike: the full model black, the deduced
one orange, each named the same way in its legend, each PNG written
atomically at :data:`DPI`.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import atomic
from ..moda.linear_model import LinearModel

#: Resolution of every figure, dots per inch.
DPI = 150

FULL, DEDUCED = "#222222", "#e66100"  # black and orange: apart in colour and in grey
ELIMINATED, SELECTED, KEPT = "#c0392b", "#1a9850", "#555555"


def build_math_parser() -> None:
    """Build matplotlib's mathtext parser, which draws the log axes' labels
    (10 to a power) and the ρ marker; built on the first such label, it
    costs about 0.05 s. The figures' drawers build it once before they fork
    (:mod:`fmu_moda.bundle.drawing`), instead of once each. (matplotlib has no
    public call for it: parsing any formula builds it.)"""
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    MathTextParser("agg").parse(r"$10^{0}$", DPI, FontProperties())


def use_default_style() -> None:
    """Set matplotlib's default style in this process, for good (a drawer's)."""
    import matplotlib.style

    matplotlib.style.use("default")


def default_style():
    """A context in which matplotlib has its default style, whatever a
    ``matplotlibrc`` or the process had set; the style is put back after it."""
    import matplotlib.style

    return matplotlib.style.context("default")


#: zlib's level for the PNG files: 1 encodes the same pixels in about a third
#: of the time of matplotlib's default (6), in files about 40 % larger
#: (a 1200 x 900 two-panel figure: 34 ms against 92 ms, 94 kB against 66 kB).
PNG_COMPRESSION = 1


def save(figure: Figure, path: str | Path, dpi: int) -> Path:
    """Render ``figure`` with matplotlib's Agg canvas at ``dpi`` and write it
    to ``path`` atomically as a PNG: matplotlib's own, through Pillow, at
    zlib level :data:`PNG_COMPRESSION`."""
    path = Path(path)
    FigureCanvasAgg(figure)
    raw = io.BytesIO()
    figure.savefig(raw, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESSION})
    atomic.write_bytes(path, raw.getvalue())
    return path


def unlabelled_ticks_as_markers(panels) -> None:
    """Draw the ticks that have neither label nor grid line as one line of marks per side.

    matplotlib makes a Tick (two marks, two labels and a grid line, each an
    artist) for every tick it draws, labelled or not: the 184 minor ticks of
    a Bode figure's log axes are half its drawing time. For each axis of
    ``panels`` and each of its major and minor ticks whose labels are all
    hidden or empty and whose grid line is off, the same marks, styled and
    placed as matplotlib's own (one tick is read for its style), are drawn
    as a Line2D of markers per side, and the axis draws those ticks no more.
    Call it once the view limits are final.
    """
    for axes in panels:
        for axis, name in ((axes.xaxis, "x"), (axes.yaxis, "y")):
            scale = axis.get_transform()
            view = np.sort(scale.transform(axis.get_view_interval()))
            close = 1e-10 * (view[1] - view[0])  # matplotlib's own test of a tick in view
            for which in ("major", "minor"):
                every = axis.get_minorticklocs() if which == "minor" else axis.get_majorticklocs()
                locations = [
                    v for v, t in zip(every, scale.transform(every)) if view[0] - close <= t <= view[1] + close
                ]
                if not locations:
                    continue
                tick = (axis.get_minor_ticks if which == "minor" else axis.get_major_ticks)(1)[0]
                formatter = axis.get_minor_formatter() if which == "minor" else axis.get_major_formatter()
                labelled = (tick.label1.get_visible() or tick.label2.get_visible()) and any(
                    formatter.format_ticks(locations)
                )
                if labelled or tick.gridline.get_visible():
                    continue
                for line, side, place in ((tick.tick1line, 0.0, "tick1"), (tick.tick2line, 1.0, "tick2")):
                    if line.get_visible():
                        across = [side] * len(locations)
                        xy, transform = (
                            ((locations, across), axes.get_xaxis_transform(place))
                            if name == "x"
                            else ((across, locations), axes.get_yaxis_transform(place))
                        )
                        axes.add_artist(
                            Line2D(
                                *xy,
                                transform=transform,
                                ls="none",
                                marker=line.get_marker(),
                                ms=line.get_markersize(),
                                mew=line.get_markeredgewidth(),
                                mec=line.get_markeredgecolor(),
                                clip_on=False,
                                zorder=axis.get_zorder(),
                            )
                        )
                sides = ("bottom", "top") if name == "x" else ("left", "right")
                axes.tick_params(
                    axis=name, which=which, **{key: False for side in sides for key in (side, "label" + side)}
                )


#: A model name longer than this (the ranks of many components) is shortened in legends.
MAX_NAME_CHARACTERS = 60


def model_label(model: LinearModel, role: str) -> str:
    n = len(model.states)
    states = f"{n} state" if n == 1 else f"{n} states"
    name = model.name if len(model.name) <= MAX_NAME_CHARACTERS else model.name[: MAX_NAME_CHARACTERS - 1] + "…"
    return f"{role}: {name} ({states})" if name else f"{role} ({states})"
