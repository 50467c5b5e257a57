"""Figures of a study's results (``OUTDIR/figures/`` of a batch), as matplotlib figures.

- one varied quantity (:func:`one_quantity_figure`): the rank of each
  component against it, as lanes, and the largest frequency-response error;
- two (:func:`two_quantities_figure`): the system rank over the plane of
  the two, and which components are kept;
- more: :func:`pairs_figure`, the system rank over each pair of quantities;
- a list of workflows: :func:`cases_figure`, the ranks of each case;
- every shape: :func:`frf_error_figure`, the largest complex FRF error over
  the FROI of each output in each case, in %.

A rank is drawn in the colour of its number (:func:`rank_colour`, a
qualitative palette) with the number written on it; an error in a
sequential colour map, with a colour bar, its value written on it. The axes
name each quantity with its unit (:func:`axis_label`). Where the cases are a
grid over two quantities each is a cell of the plane, else a square at its
values. Failed cases are marked with a red cross.

:func:`draw_study` draws a study's figures into a folder. The figures are
built without pyplot and saved with :func:`fmu_moda.bundle.figure_style.save`,
as a bundle's are.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize, to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import NullFormatter, NullLocator

from ..bundle.figure_style import DPI, ELIMINATED, save

if TYPE_CHECKING:
    from ..workflow.study import Study

#: Up to this many distinct values of a quantity, its values are the axis's ticks.
MAX_VALUE_TICKS = 10
#: Values are written in the cells up to this many cells along an axis (and
#: this many squared squares where the cases are no grid).
MAX_WRITTEN = 16
_FAILED = ELIMINATED
#: Colours of ranks 0 to 9: matplotlib's tab10. Its two nearest colours
#: (purple, 4, and pink, 6) are 27.7 apart in CIELAB (ΔE*ab), where the
#: sequential blues this replaced put ranks 3 and 4 16 apart.
RANK_PALETTE = tuple(colormaps["tab10"].colors)
#: The colour map of the FRF errors: sequential, light for small errors.
ERROR_COLOURMAP = "YlOrRd"
_SET_COLOURS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
_DARK_INK = "#222222"

#: Each figure's file, and what it shows (the page's captions).
FIGURES = {
    "ranks.png": "The rank of each component in each case (over one quantity, with the largest FRF error)",
    "maps.png": "The system rank over the two quantities, and the compliant components kept",
    "pairs.png": "The system rank over each pair of quantities",
    "frf_errors.png": "The largest complex frequency-response error over the FROI of each output, in %",
}


# --------------------------------------------------------------------------- colours, labels, values


def rank_colour(rank: int) -> tuple[float, float, float]:
    """The colour of ``rank`` (RGB, 0 to 1): tab10's colour of that number;
    a rank past 9 takes that of ``rank % 10``, its number written on it."""
    return RANK_PALETTE[int(rank) % len(RANK_PALETTE)]


def _rank_map(top: int) -> tuple[ListedColormap, BoundaryNorm]:
    """A colour map and norm that give ranks 0 to ``top`` (at least 1) their colours."""
    top = max(int(top), 1)
    colours = ListedColormap([rank_colour(rank) for rank in range(top + 1)])
    return colours, BoundaryNorm(np.arange(-0.5, top + 1.5), colours.N)


def _luminance(colour) -> float:
    """WCAG relative luminance of an sRGB colour."""
    linear = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in to_rgb(colour)]
    return 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2]


def ink(colour) -> str:
    """The colour of text on ``colour``: dark or white, whichever contrasts more (WCAG contrast ratio)."""
    background = _luminance(colour)
    dark = (background + 0.05) / (_luminance(_DARK_INK) + 0.05)
    white = 1.05 / (background + 0.05)
    return _DARK_INK if dark >= white else "white"


def axis_label(key: str, units: Mapping[str, str] | None) -> str:
    """A quantity's axis label: ``Suspension.k_s (N/m)``; the key alone where it has no unit."""
    unit = (units or {}).get(key, "")
    return f"{key} ({unit})" if unit else key


def percent_text(error: float) -> str:
    """A relative error as the figures write it, in %: ``11.3``, ``0`` where exact."""
    return "0" if error == 0 else f"{100 * error:.3g}"


def _number(value) -> float:
    return float(value) if value not in ("", None) else np.nan


def _ranks(rows: list[dict], components: list[str]) -> np.ndarray:
    """(components × cases) ranks, NaN where a case failed."""
    return np.array([[_number(row[f"rank {c}"]) for row in rows] for c in components])


def output_errors(reports: Sequence[dict | None]) -> tuple[list[str], np.ndarray]:
    """Each output's largest complex FRF error over the FROI in each case.

    Parameters
    ----------
    reports : sequence of dict or None
        Each case's ``deduction.json`` content; None for a failed case.

    Returns
    -------
    outputs : list of str
        In the order they first appear.
    errors : ndarray
        (outputs × cases): the largest over the inputs of the complex error
        of each pair (``frequency_response_error``), a fraction; NaN where a
        case has no report or not that output.
    """
    found: dict[str, dict[int, float]] = {}
    for k, report in enumerate(reports):
        for pair in (report or {}).get("frequency_response_error", []):
            error = float(pair.get("complex", pair)["max_relative_error"])  # "inf" in strict JSON reads too
            by_case = found.setdefault(pair["output"], {})
            by_case[k] = max(error, by_case.get(k, -np.inf))
    outputs = list(found)
    errors = np.full((len(outputs), len(reports)), np.nan)
    for j, output in enumerate(outputs):
        for k, error in found[output].items():
            errors[j, k] = error
    return outputs, errors


# --------------------------------------------------------------------------- drawing blocks


def _edges(x: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges halfway between sorted values (in log where the scale is)."""
    t = np.log(x) if log else x
    if len(t) == 1:
        half = 0.5 if not log else 0.1
        return np.exp([t[0] - half, t[0] + half]) if log else np.array([t[0] - half, t[0] + half])
    middle = (t[1:] + t[:-1]) / 2
    edges = np.concatenate([[t[0] - (middle[0] - t[0])], middle, [t[-1] + (t[-1] - middle[-1])]])
    return np.exp(edges) if log else edges


def _lanes(axes, values: np.ndarray, names: list[str], x: np.ndarray, edges: np.ndarray, cmap, norm, texts) -> object:
    """Rows of ``names``, cases as columns, each cell coloured by its value
    with its text written on it (NaN: left blank); returns the mesh."""
    mesh = axes.pcolormesh(
        edges,
        np.arange(len(names) + 1),
        np.ma.masked_invalid(values),
        cmap=cmap,
        norm=norm,
        edgecolors="white",
        linewidth=0.8,
    )
    if len(x) <= 40:
        for j, k in itertools.product(range(len(names)), range(len(x))):
            if np.isfinite(values[j, k]):
                colour = ink(cmap(norm(values[j, k])))
                axes.text(x[k], j + 0.5, texts(values[j, k]), ha="center", va="center", fontsize=7, color=colour)
    axes.set_yticks(np.arange(len(names)) + 0.5, names, fontsize=8)
    axes.set_ylim(len(names), 0)
    return mesh


def _value_ticks(axis, values: np.ndarray) -> None:
    """A few distinct values are an axis's ticks themselves."""
    axis.set_minor_formatter(NullFormatter())  # labelled minor ticks of a short log axis collide
    ticks = np.unique(values)
    if len(ticks) <= MAX_VALUE_TICKS:
        axis.set_ticks(ticks, [f"{t:,.0f}" if abs(t) >= 100 else f"{t:.3g}" for t in ticks])
        axis.set_minor_locator(NullLocator())


def _scales(axes, logs: tuple[bool, bool], x: np.ndarray, y: np.ndarray) -> None:
    """Log or linear axes; a grid's few values are the ticks themselves."""
    axes.set_xscale("log" if logs[0] else "linear")
    axes.set_yscale("log" if logs[1] else "linear")
    _value_ticks(axes.xaxis, x)
    _value_ticks(axes.yaxis, y)


def _is_grid(x: np.ndarray, y: np.ndarray) -> bool:
    """Whether the cases are every combination of their values, each once."""
    return len(set(zip(x.tolist(), y.tolist()))) == len(x) == len(np.unique(x)) * len(np.unique(y))


def _plane(axes, x, y, values, cmap, norm, texts, logs: tuple[bool, bool]):
    """``values`` over the plane of two quantities: cells where the cases
    are a grid, else squares at the cases; each with its text (``texts`` of
    the value, or None), failed cases (NaN) crossed. Returns the mappable,
    or None where no case has a value."""
    good = np.isfinite(values)
    mappable = None
    if _is_grid(x, y):
        ux, uy = np.unique(x), np.unique(y)
        grid = np.full((len(uy), len(ux)), np.nan)
        grid[np.searchsorted(uy, y), np.searchsorted(ux, x)] = values
        mappable = axes.pcolormesh(
            _edges(ux, logs[0]),
            _edges(uy, logs[1]),
            np.ma.masked_invalid(grid),
            cmap=cmap,
            norm=norm,
            edgecolors="white",
            linewidth=1.0,
        )
        written = max(len(ux), len(uy)) <= MAX_WRITTEN
        size = 9 if max(len(ux), len(uy)) <= 8 else 7
    else:
        if good.any():
            mappable = axes.scatter(
                x[good], y[good], c=values[good], cmap=cmap, norm=norm, s=220, marker="s", edgecolors="#555555"
            )
        written, size = len(x) <= MAX_WRITTEN**2 // 4, 7
    if texts is not None and written:
        for xi, yi, vi in zip(x[good], y[good], values[good]):
            axes.text(xi, yi, texts(vi), ha="center", va="center", fontsize=size, color=ink(cmap(norm(vi))))
    if (~good).any():
        axes.scatter(x[~good], y[~good], marker="x", color=_FAILED, s=60, linewidths=2, label="failed", zorder=3)
        # Above the plane's top right corner, where it hides no case.
        axes.legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False, borderaxespad=0.1)
    _scales(axes, logs, x, y)
    return mappable if good.any() else None


def _system_rank_map(axes, rows, xq: str, yq: str, logs: tuple[bool, bool], units: Mapping[str, str]) -> None:
    x = np.array([float(row[xq]) for row in rows])
    y = np.array([float(row[yq]) for row in rows])
    rank = np.array([_number(row["system rank"]) for row in rows])
    top = int(np.nanmax(rank)) if np.isfinite(rank).any() else 1
    cmap, norm = _rank_map(top)
    mappable = _plane(axes, x, y, rank, cmap, norm, lambda r: f"{int(r)}", logs)
    if mappable is not None:
        axes.figure.colorbar(mappable, ax=axes, label="system rank", ticks=range(0, max(top, 1) + 1), shrink=0.9)
    axes.set_xlabel(axis_label(xq, units), fontsize=9)
    axes.set_ylabel(axis_label(yq, units), fontsize=9)


# --------------------------------------------------------------------------- the figures


def one_quantity_figure(
    rows: list[dict], components: list[str], quantity: str, log: bool, title: str = "", units: Mapping | None = None
) -> Figure:
    """The rank of each component and the largest FRF error against one varied quantity."""
    order = sorted(range(len(rows)), key=lambda k: float(rows[k][quantity]))
    rows = [rows[k] for k in order]
    x = np.array([float(row[quantity]) for row in rows])
    ranks = _ranks(rows, components)
    errors = np.array([_number(row["max frf error"]) for row in rows])
    figure = Figure(figsize=(8.0, 2.2 + 0.32 * len(components)), dpi=DPI)
    figure.subplots_adjust(left=0.16, right=0.97, top=0.9, bottom=0.14, hspace=0.08)
    lanes, error = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [len(components), 3]})
    for axes in (lanes, error):
        axes.set_xscale("log" if log else "linear")
        axes.xaxis.set_minor_formatter(NullFormatter())
    top = int(np.nanmax(ranks)) if np.isfinite(ranks).any() else 1
    _lanes(lanes, ranks, components, x, _edges(x, log), *_rank_map(top), lambda r: f"{int(r)}")
    lanes.set_title(title or f"ranks and error over {quantity}", fontsize=10)
    shown = np.isfinite(errors) & (errors > 0)
    if shown.any():
        error.plot(x[shown], errors[shown] * 100, color="#e66100", marker="o", ms=4, lw=1.5)
        if errors[shown].max() > 10 * errors[shown].min():  # a log axis only where it spans a decade
            error.set_yscale("log")
            error.yaxis.set_minor_formatter(NullFormatter())
    failed = [row["status"] == "failed" for row in rows]
    if any(failed):
        error.plot(
            x[failed],
            np.full(sum(failed), np.nanmax(errors[shown]) * 100 if shown.any() else 1.0),
            ls="",
            marker="x",
            color=_FAILED,
            ms=8,
            mew=2,
            label="failed",
        )
        error.legend(fontsize=8, loc="best")
    error.set_ylabel("largest FRF\nerror (%)", fontsize=9)
    _value_ticks(error.xaxis, x)
    error.set_xlabel(axis_label(quantity, units), fontsize=9)
    error.grid(True, which="major", color="#dddddd", lw=0.6)
    return figure


def two_quantities_figure(
    rows: list[dict],
    components: list[str],
    quantities: tuple[str, str],
    logs: tuple[bool, bool],
    title: str = "",
    units: Mapping | None = None,
) -> Figure:
    """The system rank over the plane of two quantities, and which components are kept."""
    xq, yq = quantities
    figure = Figure(figsize=(12.0, 5.0), dpi=DPI)
    figure.subplots_adjust(left=0.085, right=0.97, top=0.88, bottom=0.12, wspace=0.3)
    rank_map, kept_map = figure.subplots(1, 2)
    _system_rank_map(rank_map, rows, xq, yq, logs, units)
    rank_map.set_title("system rank", fontsize=10)
    # Which components are kept (rank > 0), as one colour per distinct set, the commonest first.
    kept = [
        None if row["status"] == "failed" else tuple(c for c in components if _number(row[f"rank {c}"]) > 0)
        for row in rows
    ]
    sets = sorted({s for s in kept if s is not None}, key=lambda s: (-kept.count(s), s))
    colours = ListedColormap([_SET_COLOURS[k % len(_SET_COLOURS)] for k in range(max(len(sets), 2))])
    x = np.array([float(row[xq]) for row in rows])
    y = np.array([float(row[yq]) for row in rows])
    which = np.array([np.nan if s is None else sets.index(s) for s in kept], dtype=float)
    _plane(kept_map, x, y, which, colours, BoundaryNorm(np.arange(-0.5, colours.N), colours.N), None, logs)
    kept_map.set_xlabel(axis_label(xq, units), fontsize=9)
    kept_map.set_ylabel(axis_label(yq, units), fontsize=9)
    kept_map.set_title("compliant components kept", fontsize=10)
    if sets:
        handles = [
            Patch(facecolor=colours(k), edgecolor="#555555", label=", ".join(s) if s else "none (all rigid)")
            for k, s in enumerate(sets)
        ]
        kept_map.legend(
            handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=2, frameon=False
        )
        figure.subplots_adjust(bottom=0.12 + 0.035 * ((len(sets) + 1) // 2))
    figure.suptitle(title, fontsize=10.5)
    return figure


def pairs_figure(
    rows: list[dict], quantities: list[str], logs: list[bool], title: str = "", units: Mapping | None = None
) -> Figure:
    """The system rank over each pair of three or more quantities, one panel per pair."""
    pairs = list(itertools.combinations(range(len(quantities)), 2))
    columns = min(3, len(pairs))
    lines = (len(pairs) + columns - 1) // columns
    figure = Figure(figsize=(5.2 * columns, 4.2 * lines), dpi=DPI)
    figure.subplots_adjust(left=0.08, right=0.97, top=0.9, bottom=0.1, wspace=0.45, hspace=0.4)
    panels = np.atleast_1d(figure.subplots(lines, columns, squeeze=False)).ravel()
    for axes, (i, j) in zip(panels, pairs):
        _system_rank_map(axes, rows, quantities[i], quantities[j], (logs[i], logs[j]), units)
    for axes in panels[len(pairs) :]:
        axes.set_visible(False)
    figure.suptitle(title or "system rank over each pair of quantities", fontsize=10.5)
    return figure


def _case_names(rows: list[dict]) -> list[str]:
    return [Path(str(row["workflow"])).stem + (" (failed)" if row["status"] == "failed" else "") for row in rows]


def cases_figure(rows: list[dict], components: list[str], title: str = "") -> Figure:
    """The rank of each component in each case (a list of workflows)."""
    x = np.arange(len(rows), dtype=float)
    figure = Figure(figsize=(max(6.0, 0.5 * len(rows) + 3), 1.6 + 0.32 * len(components)), dpi=DPI)
    figure.subplots_adjust(left=0.18, right=0.97, top=0.85, bottom=0.3)
    axes = figure.subplots()
    ranks = _ranks(rows, components)
    top = int(np.nanmax(ranks)) if np.isfinite(ranks).any() else 1
    _lanes(axes, ranks, components, x, np.arange(len(rows) + 1) - 0.5, *_rank_map(top), lambda r: f"{int(r)}")
    axes.set_xticks(x, _case_names(rows), rotation=30, ha="right", fontsize=7)
    axes.set_title(title or "ranks of each case", fontsize=10)
    return figure


def frf_error_figure(
    rows: list[dict],
    outputs: list[str],
    errors: np.ndarray,
    quantities: list[str],
    logs: list[bool],
    title: str = "",
    units: Mapping | None = None,
) -> Figure:
    """The largest complex FRF error of each output in each case, in %.

    Over two quantities, a panel per output over their plane; otherwise one
    row per output, the cases as columns: ordered by the one quantity, or
    by their number (a list of workflows, or more than two quantities).

    Parameters
    ----------
    rows : list of dict
        The cases' rows of ``results.csv``.
    outputs, errors
        From :func:`output_errors`.
    quantities, logs
        The varied quantities' keys, and whether each has a log scale.
    """
    finite = errors[np.isfinite(errors)]
    top = 100 * float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    cmap, norm = colormaps[ERROR_COLOURMAP], Normalize(0.0, top)
    label = "largest complex FRF error (%)"

    def texts(value):
        return percent_text(value / 100)

    if len(quantities) == 2:
        xq, yq = quantities
        x = np.array([float(row[xq]) for row in rows])
        y = np.array([float(row[yq]) for row in rows])
        columns = min(3, len(outputs))
        lines = (len(outputs) + columns - 1) // columns
        figure = Figure(figsize=(5.6 * columns, 4.4 * lines + 0.4), dpi=DPI, layout="constrained")
        panels = np.atleast_1d(figure.subplots(lines, columns, squeeze=False)).ravel()
        for axes, output, values in zip(panels, outputs, errors):
            mappable = _plane(axes, x, y, 100 * values, cmap, norm, texts, (logs[0], logs[1]))
            if mappable is not None:
                figure.colorbar(mappable, ax=axes, label=label, shrink=0.9)
            axes.set_xlabel(axis_label(xq, units), fontsize=9)
            axes.set_ylabel(axis_label(yq, units), fontsize=9)
            axes.set_title(output, fontsize=10)
        for axes in panels[len(outputs) :]:
            axes.set_visible(False)
        figure.suptitle(title or "largest complex FRF error over the FROI", fontsize=10.5)
        return figure
    one = len(quantities) == 1
    order = sorted(range(len(rows)), key=lambda k: float(rows[k][quantities[0]])) if one else list(range(len(rows)))
    x = np.array([float(rows[k][quantities[0]]) for k in order]) if one else np.arange(len(rows), dtype=float)
    edges = _edges(x, logs[0]) if one else np.arange(len(rows) + 1) - 0.5
    width = 8.0 if one else max(8.0, 0.5 * len(rows) + 3)
    figure = Figure(figsize=(width, 1.9 + 0.4 * len(outputs)), dpi=DPI, layout="constrained")
    axes = figure.subplots()
    mesh = _lanes(axes, 100 * errors[:, order], outputs, x, edges, cmap, norm, texts)
    figure.colorbar(mesh, ax=axes, label="largest complex\nFRF error (%)", pad=0.02)
    if one:
        axes.set_xscale("log" if logs[0] else "linear")
        _value_ticks(axes.xaxis, x)
        axes.set_xlabel(axis_label(quantities[0], units), fontsize=9)
    elif quantities:
        axes.set_xticks(x, [str(rows[k]["number"]) for k in order], fontsize=7)
        axes.set_xlabel("case", fontsize=9)
    else:
        axes.set_xticks(x, _case_names(rows), rotation=30, ha="right", fontsize=7)
    axes.set_title(title or "largest complex FRF error over the FROI", fontsize=10)
    return figure


def draw_study(study: Study, rows: list[dict], reports: Sequence[dict | None], folder: Path) -> list[Path]:
    """Draw and save a study's figures in ``folder`` (names from :data:`FIGURES`).

    Parameters
    ----------
    study : Study
    rows : list of dict
        The cases' rows of ``results.csv``, in the study's order.
    reports : sequence of dict or None
        Each case's ``deduction.json`` content, None for a failed case.
    folder : Path

    Returns
    -------
    list of Path
        The files written.
    """
    components = study.component_names()
    keys = [q.key for q in study.quantities]
    logs = [q.scale == "log" for q in study.quantities]
    units = study.units()
    if not keys:
        figures = {"ranks.png": cases_figure(rows, components, title=study.name)}
    elif len(keys) == 1:
        figures = {"ranks.png": one_quantity_figure(rows, components, keys[0], logs[0], study.name, units)}
    elif len(keys) == 2:
        figures = {
            "maps.png": two_quantities_figure(
                rows, components, (keys[0], keys[1]), (logs[0], logs[1]), study.name, units
            )
        }
    else:
        figures = {"pairs.png": pairs_figure(rows, keys, logs, study.name, units)}
    outputs, errors = output_errors(reports)
    if outputs:
        figures["frf_errors.png"] = frf_error_figure(rows, outputs, errors, keys, logs, units=units)
    return [save(figure, folder / name, DPI) for name, figure in figures.items()]
