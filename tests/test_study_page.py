"""study.html (fmu_moda.batch.study_page): the page of a batch of the
smallest study (three stiffnesses, with --bundles), opened in headless
Chromium (conftest's ``chromium``) as a person opens it: no console error,
no request but the page, every image decoded and the figures' own PNGs,
every link a file of the study folder; one table row per case with the
values of study.json; the FRF-error map's values those of study.json; the
page signed in the study folder's list, replaced by a rerun and by nothing
else."""

from __future__ import annotations

import base64
import json
import logging
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from fmu_moda.batch import figures as study_figures
from fmu_moda.batch.outdir import PAGE_FILE, check_outdir
from fmu_moda.batch.run import run_study
from fmu_moda.batch.study_page import render_page, write_page
from fmu_moda.errors import UserError
from fmu_moda.workflow.study import load_study

from batch_studies import GRID, study_file
from browser_checks import watched_page


@pytest.fixture(scope="module")
def batch(project, tmp_path_factory):
    """A finished batch of GRID with --bundles: its BatchResult (in ``outdir``)."""
    root = tmp_path_factory.mktemp("study_page")
    shutil.copytree(project / "workflows", root / "workflows")
    shutil.copytree(project / "fmus", root / "fmus")
    return run_study(load_study(study_file(root, GRID)), root / "out", workers=2, bundles=True)


def summary(outdir: Path) -> dict:
    return json.loads((outdir / "study.json").read_text())


def opened(chromium, path: Path) -> dict:
    """What Chromium shows of a page: its problems, requests, images, links and tables' cells."""
    with watched_page(chromium, path.as_uri()) as watched:
        shown = watched.page.evaluate("""async () => {
        const images = Array.from(document.images);
        const decoded = await Promise.all(images.map(image => image.decode().then(() => true, () => false)));
        const cells = id => Array.from(document.querySelectorAll(`table#${id} tr`)).slice(1)
            .map(tr => Array.from(tr.cells, cell => cell.innerText.trim()));
        return {
            images: images.map((image, i) => [decoded[i], image.naturalWidth, image.naturalHeight, image.src]),
            links: Array.from(document.links, a => [a.getAttribute("href"), a.href]),
            cases: cells("cases"),
            head: Array.from(document.querySelectorAll("table#cases th"), cell => cell.innerText.trim()),
            quantities: cells("quantities"),
            text: document.body.innerText,
        };
    }""")
    return {**shown, "problems": watched.problems, "requests": watched.requests, "url": path.as_uri()}


@pytest.mark.slow
def test_the_page_renders_every_image_loads_and_every_link_resolves(batch, chromium):
    outdir = batch.outdir
    shown = opened(chromium, outdir / PAGE_FILE)
    assert shown["problems"] == []
    assert shown["requests"] == [shown["url"]]  # no network, no external asset: the figures are data: URIs
    # Every figure the batch drew, decoded, and byte for byte the PNG in figures/.
    figures = sorted((outdir / "figures").glob("*.png"))
    assert [path.name for path in figures] == ["frf_errors.png", "ranks.png"]
    assert len(shown["images"]) == len(figures)
    embedded = sorted(base64.b64decode(src.split(",", 1)[1]) for *_, src in shown["images"])
    assert embedded == sorted(path.read_bytes() for path in figures)
    assert all(decoded and width >= 600 and height >= 200 for decoded, width, height, _ in shown["images"])
    # Every link relative, to a file of the study folder: each case's report.html (--bundles), the summaries.
    targets = []
    for written, resolved in shown["links"]:
        assert not written.startswith(("/", "file:", "http")), written
        path = Path(unquote(urlparse(resolved).path))
        assert path.is_file() and outdir in path.parents, written
        targets.append(path.relative_to(outdir).as_posix())
    cases = [row["case"] for row in summary(outdir)["cases"]]
    assert targets == [f"cases/{case}/report.html" for case in cases] + ["results.csv", "study.json"]


@pytest.mark.slow
def test_the_table_has_one_row_per_case_with_the_values_of_study_json(batch, chromium):
    shown = opened(chromium, batch.outdir / PAGE_FILE)
    rows = summary(batch.outdir)["cases"]
    components = ["Tire", "Suspension", "Seat", "LowerBody", "UpperBody"]
    assert shown["head"] == [
        "#",
        "case",
        "Suspension.k_s (N/m)",  # the unit of the FMUs' variable k_s
        "ranks",
        "system rank",
        "largest FRF error",
        "pass/fail",
        "status",
        "reason",
    ]
    assert len(shown["cases"]) == len(rows) == 3
    for cells, row in zip(shown["cases"], rows):
        error = row["max frf error"]
        assert cells == [
            str(row["number"]),
            row["case"],
            f"{row['Suspension.k_s']:.6g}",
            " ".join(str(row[f"rank {name}"]) for name in components),
            str(row["system rank"]),
            f"{100 * error:.3g} %",
            "passed" if row["passed"] == "true" else "failed",
            row["status"],
            row["reason"],
        ]
    assert shown["quantities"] == [["Suspension.k_s", "N/m", "8000, 15555, 32000", "linear"]]
    assert "suspension stiffness" in shown["text"] and "3 cases: 3 done, 0 done by an earlier run, 0 failed" in (
        " ".join(shown["text"].split())
    )


@pytest.mark.slow
def test_the_error_map_shows_the_errors_of_study_json(batch):
    # One output (the tire deflection) and the complex metric: each case's
    # largest complex error is study.json's "max frf error", exactly.
    outdir = batch.outdir
    rows = summary(outdir)["cases"]
    reports = [json.loads((outdir / "cases" / row["case"] / "deduction.json").read_text()) for row in rows]
    assert {report["criteria"]["frf_error"] for report in reports} == {"complex"}
    outputs, errors = study_figures.output_errors(reports)
    assert outputs == ["tire_deflection"]
    assert errors[0].tolist() == [row["max frf error"] for row in rows]
    figure = study_figures.frf_error_figure(rows, outputs, errors, ["Suspension.k_s"], [False], units={})
    (axes,) = [axes for axes in figure.axes if axes.get_label() != "<colorbar>"]
    by_value = {round(text.get_position()[0]): text.get_text() for text in axes.texts}
    assert by_value == {round(row["Suspension.k_s"]): f"{100 * row['max frf error']:.3g}" for row in rows}


@pytest.mark.slow
def test_a_rerun_replaces_the_page_and_nothing_else(batch, tmp_path, caplog):
    copy = tmp_path / "out"
    shutil.copytree(batch.outdir, copy, symlinks=True)
    check_outdir(copy)  # the page is the batch's: signed in .fmu-moda-study.json
    before = (copy / PAGE_FILE).read_text()
    caplog.set_level(logging.INFO, logger="fmu_moda")
    again = run_study(batch.study, copy, workers=1, figures=False)  # every case done: no cluster
    assert [o.status for o in again.outcomes] == ["skipped"] * 3
    page = (copy / PAGE_FILE).read_text()
    assert page != before and "Figures were not drawn" in page and "<img" not in page  # none of an earlier run
    assert page.count("<td>skipped</td>") == 3
    assert caplog.messages[-1] == f"wrote {copy / PAGE_FILE}"  # on stderr in the command line
    check_outdir(copy)
    # A page changed since: refused before a run, and not replaced by one.
    (copy / PAGE_FILE).write_text("my notes on the study")
    with pytest.raises(UserError, match=r"holds 'study.html', changed since fmu-moda wrote it"):
        check_outdir(copy)
    with pytest.raises(UserError, match=r"study.html: changed since fmu-moda wrote it \(while this run was writing\)"):
        write_page(again, None)
    assert (copy / PAGE_FILE).read_text() == "my notes on the study"


def test_the_page_escapes_what_it_shows():
    hostile = '<script>alert("x")</script> & <img src="http://example.org/a.png">'
    row = {
        "case": "0123456789abcdef",
        "number": 0,
        "k": 1.0,
        "workflow": "w.yaml",
        "status": "failed",
        "passed": "",
        "rank A": "",
        "system rank": "",
        "max frf error": "",
        "seconds": 0.0,
        "reason": hostile,
    }
    summary = {
        "study": {
            "study": hostile,
            "description": hostile,
            "source": "s.yaml",
            "sampling": "grid",
            "quantities": [{"key": "k", "values": [1.0], "low": None, "high": None, "scale": "linear"}],
        },
        "tool": {"version": "0"},
        "counts": {"done": 0, "skipped": 0, "failed": 1},
        "complete": True,
        "cases": [row],
    }
    html = render_page(summary, {"k": "<b>"}, ["A"], [], {row["case"]: None}, "the complex error", "now")
    assert "<script" not in html and "<img" not in html and "<b>" not in html
    assert html.count("&lt;script&gt;") == 4  # title, heading, description, reason
    assert "Figures were not drawn" in html and "href=" in html  # only the summaries' links
    assert html.count("href=") == 2
