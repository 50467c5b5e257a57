"""The look the bundle's figures share: resolution, colours, legends' model names, saving.

:mod:`fmu_moda.bundle.figures` (the progression, the ε search, poles and
zeros) and :mod:`fmu_moda.bundle.bode` (the Bode figure) draw with these, so
that every figure of a bundle reads alike: the full model black, the deduced
one orange, each named the same way in its legend, each PNG written
atomically at :data:`DPI`.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import atomic
from ..moda.linear_model import LinearModel

#: Resolution of every figure, dots per inch.
DPI = 150
#: The program named in every PNG, as matplotlib names itself.
SOFTWARE = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"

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


def save(figure: Figure, path: str | Path, dpi: int) -> Path:
    """Render ``figure`` with matplotlib's Agg canvas at ``dpi`` and write it
    to ``path`` atomically as a PNG (:func:`png_bytes`)."""
    path = Path(path)
    FigureCanvasAgg(figure)
    raw = io.BytesIO()
    figure.savefig(raw, format="rgba", dpi=dpi)  # matplotlib's own rendering, as for format="png"
    atomic.write_bytes(path, png_bytes(raw.getbuffer(), int(figure.get_figwidth() * dpi), dpi))
    return path


def png_bytes(rgba, width: int, dpi: float) -> bytes:
    """A PNG of the 8-bit RGBA pixels ``rgba`` (rows of ``width`` pixels, top
    first), with its resolution and the program that drew it, as matplotlib
    writes them.

    The rows are stored unfiltered and deflated by zlib at level 1: the same
    pixels as matplotlib's PNG through Pillow (whose choice of a filter per
    row took half the time of writing a figure), in a file about as large.
    """
    data = memoryview(rgba).cast("B")
    stride = 4 * width
    height, left = divmod(len(data), stride)
    if left or not height:
        raise ValueError(f"{len(data)} bytes are not rows of {width} RGBA pixels")
    rows = np.empty((height, stride + 1), dtype=np.uint8)
    rows[:, 0] = 0  # each row led by its filter type: none
    rows[:, 1:] = np.frombuffer(data, dtype=np.uint8).reshape(height, stride)
    per_metre = int(dpi / 0.0254 + 0.5)

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    return b"".join(
        [
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)),  # 8-bit RGBA
            chunk(b"tEXt", b"Software\0" + SOFTWARE.encode("latin-1")),
            chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)),
            chunk(b"IEND", b""),
        ]
    )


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
