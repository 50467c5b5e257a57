"""``study.html``: a study on one self-contained page, for people.

The page is rendered from ``study.json`` as the batch wrote it
(:func:`~fmu_moda.batch.results.write_summary`), in the frame and style of a
bundle's ``report.html`` (:func:`fmu_moda.bundle.html_report.page_template`,
template ``study.html.jinja``), which escapes every value. Like that page it
has no scripts and no external assets: the figures drawn by this run are
embedded as ``data:`` URIs. From the top:

- the study's name, its file and the count of cases done and failed;
- what is varied: each quantity with its unit, its values or range;
- the figures: the rank maps and the map of the FRF errors;
- the cases: id, values, ranks, largest FRF error, pass or fail, status and
  the reason of a failure, each id a relative link to the case's
  ``report.html`` (``--bundles``) or its ``deduction.json``/``failure.json``;
- links to ``results.csv`` and ``study.json``.

:func:`write_page` writes it atomically beside them in OUTDIR, replacing
only a page the study folder's signed list names unchanged
(:func:`~fmu_moda.batch.outdir.check_page_replaced`), and signs it in that list.
"""

from __future__ import annotations

import base64
import hashlib
import json
import logging
import struct
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

from .. import atomic
from ..bundle.html_report import PAGE_FILE as REPORT_PAGE
from ..bundle.html_report import page_template
from .outdir import CASES_FOLDER, PAGE_FILE, STUDY_FILE, check_page_replaced, write_study_manifest
from .results import FAILURE_FILE, REPORT_FILE, BatchResult

_log = logging.getLogger(__name__)
TEMPLATE = "study.html.jinja"


def _value(value) -> str:
    """A varied value as the page writes it: 6 significant digits."""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _values(quantity: dict, sampling: str) -> str:
    """A quantity's values or range, in a few words."""
    if quantity["low"] is None:
        return ", ".join(_value(value) for value in quantity["values"])
    span = f"{_value(quantity['low'])} to {_value(quantity['high'])}"
    return f"{span}, {len(quantity['values'])} values" if sampling == "grid" else span


def _link(outdir: Path, case: str) -> str | None:
    """The relative link of a case's page or report, or None where its folder has neither."""
    for name in (REPORT_PAGE, REPORT_FILE, FAILURE_FILE):
        if (outdir / CASES_FOLDER / case / name).is_file():
            return f"{CASES_FOLDER}/{case}/{name}"
    return None


def _figure(path: Path) -> dict:
    """A figure of ``figures/`` as the page shows it: its ``file``, ``caption``,
    ``uri`` (a ``data:`` URI) and ``width`` in CSS pixels, 96 an inch of the
    figure (at most the page's width), so that all show their text alike.
    (The figures' modules load matplotlib: imported here, where a figure is,
    they cost the batch's start nothing, 0.4-0.6 s, where none is drawn.)"""
    from ..bundle.figure_style import DPI
    from .figures import FIGURES

    data = path.read_bytes()
    pixels = struct.unpack(">I", data[16:20])[0]  # the PNG header's width
    return {
        "file": path.name,
        "caption": FIGURES.get(path.name, path.stem),
        "uri": "data:image/png;base64," + base64.b64encode(data).decode("ascii"),
        "width": round(pixels * 96 / DPI),
    }


def render_page(
    summary: dict,
    units: dict,
    components: list[str],
    figures: list[dict],
    links: dict,
    metric: str,
    created: str,
) -> str:
    """The HTML of ``study.html``.

    Parameters
    ----------
    summary : dict
        The content of ``study.json``.
    units : dict
        Each varied quantity's unit by key ("" for none).
    components : list of str
        The components, in the order of the ranks' columns.
    figures : list of dict
        Each figure's ``file`` (in ``figures/``), ``caption``, ``uri`` (a
        ``data:`` URI) and ``width`` (CSS pixels).
    links : dict
        Case id -> the relative link of its page or report, or None.
    metric : str
        What the largest FRF error of the cases measures, in a few words.
    created : str
        When the page was written.

    Returns
    -------
    str
    """
    study = summary["study"]
    keys = [quantity["key"] for quantity in study["quantities"]]
    cases = [
        {"row": row, "link": links.get(row["case"]), "values": [_value(row[key]) for key in keys]}
        for row in summary["cases"]
    ]
    quantities = [
        {
            "key": quantity["key"],
            "unit": units.get(quantity["key"], ""),
            "scale": quantity["scale"],
            "values": _values(quantity, study["sampling"]),
        }
        for quantity in study["quantities"]
    ]
    return page_template(TEMPLATE).render(
        study=study,
        quantities=quantities,
        tool=summary["tool"],
        counts=summary["counts"],
        complete=summary["complete"],
        cases=cases,
        failed_gates=sum(row["passed"] == "false" for row in summary["cases"]),
        components=components,
        figures=figures,
        bundles=any(link and link.endswith(REPORT_PAGE) for link in links.values()),
        metric=metric,
        created=created,
    )


def _metric(reports: Sequence[dict | None]) -> str:
    """The FRF-error metric of the cases' reports, in a few words."""
    metrics = sorted({(r.get("criteria") or {}).get("frf_error", "magnitude") for r in reports if r})
    if len(metrics) == 1:
        return f"the {metrics[0]} error (the workflow's frf_error)"
    return "each case's frf_error metric"


def write_page(result: BatchResult, figures: Sequence[Path] | None) -> Path:
    """Write ``OUTDIR/study.html`` from ``study.json`` (written just before) and sign it.

    Parameters
    ----------
    result : BatchResult
    figures : sequence of Path or None
        The figures this run drew (:func:`~fmu_moda.batch.results.write_figures`);
        None with ``--no-figures``: the page says so, and shows no figure of
        an earlier run.

    Returns
    -------
    Path
    """
    outdir = result.outdir
    summary = json.loads((outdir / STUDY_FILE).read_text(encoding="utf-8"))
    shown = [_figure(path) for path in figures or []]
    html = render_page(
        summary,
        result.study.units(),
        result.study.component_names(),
        shown,
        {row["case"]: _link(outdir, row["case"]) for row in summary["cases"]},
        _metric([outcome.report for outcome in result.outcomes]),
        datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )
    data = html.encode("utf-8")
    page = atomic.write_bytes(outdir / PAGE_FILE, data, check_previous=check_page_replaced(outdir))
    write_study_manifest(outdir, page=hashlib.sha256(data).hexdigest())
    _log.info(f"wrote {page}")
    return page
