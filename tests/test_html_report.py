"""report.html: its content against the deduction it reports, checked in
the HTML; and every shipped workflow's page rendered by headless Chromium
(Debian's package; ``.ci/run`` installs it when missing) through Playwright:
no console errors, no network requests, every image decoded, a screenshot
that is not blank."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml

from fmu_moda import cache_folder
from fmu_moda.bundle.html_report import PAGE_FILE, render_page
from fmu_moda.bundle.report import Gates
from fmu_moda.bundle.writer import write_bundle
from fmu_moda.cli import main
from fmu_moda.pipeline.deduction import deduce_workflow

from browser_checks import watched_page

REPOSITORY = Path(__file__).resolve().parents[1]
SHIPPED_WORKFLOWS = sorted(
    path.name for path in (REPOSITORY / "workflows").glob("*.yaml") if "components" in yaml.safe_load(path.read_text())
)


class _Page(HTMLParser):
    """The tags and text of a page."""

    def __init__(self, html: str):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []
        self.feed(html)

    def handle_starttag(self, tag, attributes):
        self.tags.append((tag, dict(attributes)))

    def handle_data(self, data):
        self.text.append(data)

    def all(self, tag: str, **having) -> list[dict]:
        return [
            attributes
            for name, attributes in self.tags
            if name == tag and all(attributes.get(key) == value for key, value in having.items())
        ]

    @property
    def words(self) -> str:
        return " ".join(" ".join(self.text).split())


def _bundle(project: Path, tmp_path: Path, workflow: str, gates=Gates(), **changes) -> tuple[dict, str]:
    path = project / "workflows" / workflow
    if changes:
        document = yaml.safe_load(path.read_text())
        for key, value in changes.items():
            section, _, name = key.partition(".")
            if name:
                document[section][name] = value
            else:
                document[section] = value
        path = project / "workflows" / f"changed_{tmp_path.name}.yaml"
        path.write_text(yaml.safe_dump(document, sort_keys=False))
    deduction = deduce_workflow(path, progress=lambda line: None)
    bundle = write_bundle(deduction, tmp_path / "out", gates, progress=lambda line: None, draw_figures=False)
    return bundle.report, (tmp_path / "out" / PAGE_FILE).read_text(encoding="utf-8")


def test_the_page_shows_the_outcome_every_iteration_and_the_provenance(project, tmp_path):
    report, html = _bundle(
        project, tmp_path, "quarter_car_head_acceleration.yaml", Gates(max_frf_error=0.1, max_rank=6)
    )
    page = _Page(html)
    words = page.words
    assert f"System rank {report['system_rank']} of 6" in words
    # Each gate with its value, its threshold and its verdict (max-frf-error
    # fails, its complex error 22.1 % > 10 %), and the metric it used.
    assert not report["passed"]
    assert "max-frf-error (complex error) 0.221 ≤ 0.1 failed" in words
    assert "FRF error complex the metric of max_frf_error, the gates and the ε search" in words
    assert "max-rank 5 ≤ 6 passed" in words
    assert "gates FAILED" in words
    # The windows, with the warning of a nearby breakpoint.
    assert "ε in (0.0002305, 0.1238]" in words and "α in (0.05261, ∞)" in words
    assert "Warning: epsilon 0.12 is within 5 %" in words
    # One table row per candidate of the trace, the chosen ones marked.
    candidates = sum(len(iteration["candidates"]) for iteration in report["trace"])
    chosen = sum(candidate["chosen"] for iteration in report["trace"] for candidate in iteration["candidates"])
    assert len(page.all("tr", **{"class": "chosen"})) == chosen == 5  # ranks 1 1 1 1 1 from 0 0 0 0 0
    assert words.count("Iteration ") == len(report["trace"])
    rows = [attributes for tag, attributes in page.tags if tag == "tr"]
    assert len(rows) >= candidates
    for iteration in report["trace"]:
        assert iteration["outcome"] in words
        for candidate in iteration["candidates"]:
            assert candidate["reason"] in words
    # The critical eigenvalues and the error of each pair.
    for real, imaginary in report["critical_eigenvalues"]:
        assert f"{real:.5g} {'+' if imaginary > 0 else '−'} {abs(imaginary):.5g} i" in words
    # Both metrics of each pair, each with its frequency; the gates' one marked.
    (error,) = report["frequency_response_error"]
    assert (error["complex"]["max_relative_error"], error["frequency"]) == (error["max_relative_error"], 100.0)
    assert (
        "largest complex error (gates) at (rad/s) largest magnitude error at (rad/s) "
        "road_velocity head_acceleration 22.1 % 100 11.3 % 83.07"
    ) in words
    # What the SSP holds, and every FMU with its SHA-256.
    with zipfile.ZipFile(tmp_path / "out" / report["bundle"]["ssp"]) as archive:
        for name in archive.namelist():
            assert name in words
    spec_fmus = report["provenance"]["fmus"]
    assert len(spec_fmus) == 11
    for fmu in spec_fmus:
        path = (project / "workflows" / fmu["fmu"]).resolve()
        assert fmu["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        assert f"{fmu['fmu']} {fmu['sha256']}" in words
    workflow = (project / "workflows" / "quarter_car_head_acceleration.yaml").read_text()
    assert report["provenance"]["workflow_sha256"] == hashlib.sha256(workflow.encode()).hexdigest()
    assert " ".join(workflow.split()) in words
    assert f"fmu-moda {report['tool']['version']}" in words
    # Without figures the page says so, and has no image.
    assert "Figures were not drawn" in words and not page.all("img")


def test_the_page_is_self_contained_and_escapes_what_it_shows(project, tmp_path):
    report, _ = _bundle(project, tmp_path, "quarter_car_tire_deflection.yaml")
    hostile = json.loads(json.dumps(report))
    hostile["system"] = '<script>alert("x")</script> & <img src="http://example.org/a.png">'
    image = "data:image/png;base64,iVBORw0KGgo="
    html = render_page(
        hostile, {"progression": image, "epsilon": None, "bode": {}, "pole_zero": {}}, [], "system: <b>bold</b>\n"
    )
    page = _Page(html)
    assert not page.all("script") and "<script" not in html
    assert [attributes["src"] for attributes in page.all("img")] == [image]
    assert not any("href" in attributes for _, attributes in page.tags)
    assert not any(attributes.get("rel") == "stylesheet" for _, attributes in page.tags)
    assert '<script>alert("x")</script> & <img src="http://example.org/a.png">' in page.words
    assert "system: <b>bold</b>" in page.words


def test_the_epsilon_search_is_a_table_with_the_chosen_row_marked(project, tmp_path):
    report, html = _bundle(
        project,
        tmp_path,
        "quarter_car_tire_deflection.yaml",
        **{"criteria.epsilon": "auto", "criteria.max_frf_error": 0.1},
    )
    search = report["epsilon_search"]
    page = _Page(html)
    assert search["met"] and "no ε meets it" not in page.words
    assert "Target: a frequency-response error (complex) of at most 10 %: met" in page.words
    marked = html.split('<tr class="chosen">')
    row = search["rows"][search["chosen"]]
    said = "0 (exact)" if row["frf_error"] == 0 else f"{100 * row['frf_error']:.3g} %"
    assert f'<td class="number">{said}</td>' in marked[1].split("</tr>")[0]
    chosen_candidates = sum(
        candidate["chosen"] for iteration in report["trace"] for candidate in iteration["candidates"]
    )
    assert len(marked) - 1 == 1 + chosen_candidates  # the search's row first, then the iterations'


def test_the_epsilon_search_measures_by_the_workflows_metric(project, tmp_path):
    # The tire deflection's ranks 1 1 0 0 0 are 9.4 % off by magnitude and
    # 11.3 % by the complex error: a target of 10 % takes them by magnitude,
    # and a higher rank by the complex error; the full model's row, exact,
    # says so.
    chosen = {}
    for metric in ("complex", "magnitude"):
        report, html = _bundle(
            project,
            tmp_path / f"by_{metric}_search",
            "quarter_car_tire_deflection.yaml",
            **{"criteria.epsilon": "auto", "criteria.max_frf_error": 0.1, "criteria.frf_error": metric},
        )
        search = report["epsilon_search"]
        assert search["metric"] == report["criteria"]["frf_error"] == metric
        assert f"Target: a frequency-response error ({metric}) of at most 10 %: met" in _Page(html).words
        assert any(row["frf_error"] == 0 for row in search["rows"]) and "0 (exact)" in html
        chosen[metric] = search["rows"][search["chosen"]]["system_rank"]
    assert chosen["magnitude"] == 2 < chosen["complex"]


# --------------------------------------------------------------------------- in the browser (conftest's chromium)


def _nonblank(png: bytes) -> tuple[float, int]:
    """The share of pixels that are not the page's white, and the number of colours."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    colours = image.getcolors(maxcolors=1 << 20) or []
    white = next((count for count, colour in colours if colour == (255, 255, 255)), 0)
    return 1 - white / (image.width * image.height), len(colours)


@pytest.mark.slow
@pytest.mark.parametrize("workflow", SHIPPED_WORKFLOWS)
def test_every_shipped_workflows_page_renders_in_chromium(project, tmp_path, chromium, workflow):
    out = tmp_path / "out"
    # In this process: the figures' drawer processes serve every workflow.
    assert main(["deduce", "--quiet", str(project / "workflows" / workflow), "-o", str(out)]) == 0
    report = json.loads((out / "deduction.json").read_text())
    figures = report["bundle"]["figures"]
    expected_images = 1 + ("epsilon" in figures) + len(figures["bode"]) + len(figures["pole_zero"])

    url = (out / PAGE_FILE).as_uri()
    with watched_page(chromium, url) as watched:
        images = watched.page.evaluate("""async () => {
            const images = Array.from(document.images);
            const decoded = await Promise.all(images.map(image => image.decode().then(() => true, () => false)));
            return images.map((image, i) => [decoded[i], image.naturalWidth, image.naturalHeight]);
        }""")
        screenshot = watched.page.screenshot(full_page=True)
    problems, requests = watched.problems, watched.requests
    (tmp_path / f"{Path(workflow).stem}.png").write_bytes(screenshot)  # to look at after a failure

    assert problems == []
    assert requests == [url]  # the page itself, nothing else: no network, no external asset
    assert len(images) == expected_images
    assert all(decoded and width >= 600 and height >= 300 for decoded, width, height in images), images
    inked, colours = _nonblank(screenshot)
    assert inked > 0.05 and colours > 100, (inked, colours)


def test_the_cross_check_is_shown_with_its_verdicts(project, tmp_path):
    report, _ = _bundle(project, tmp_path, "quarter_car_tire_deflection.yaml")
    figures = {"progression": None, "epsilon": None, "bode": {}, "pole_zero": {}}
    passed = {
        "limit": 0.01,
        "method": "Model Exchange",
        "sample_step": 0.008,
        "duration": 3.8,
        "max_relative_error": 2.6e-7,
        "passed": True,
        "not_at_rest": None,
        "pairs": [
            {
                "input": "road_velocity",
                "output": "tire_deflection",
                "step": 1e-3,
                "peak": 1e-5,
                "max_relative_error": 2.6e-7,
            }
        ],
    }
    page = _Page(render_page({**report, "verification": passed}, figures, [], None))
    assert "road_velocity tire_deflection 0.001 2.6e-05 %" in page.words
    assert page.all("td", **{"class": "number verdict-passed"})
    failed = {
        **passed,
        "passed": False,
        "max_relative_error": "inf",
        "not_at_rest": "the FMUs are not at rest at the operating point: der(Tire.v) = -9.81",
        "pairs": [{**passed["pairs"][0], "max_relative_error": "inf"}],
    }
    page = _Page(render_page({**report, "verification": failed}, figures, [], None))
    assert "Not simulated: the FMUs are not at rest at the operating point: der(Tire.v) = -9.81" in page.words
    assert page.all("td", **{"class": "number verdict-failed"}) and "∞" in page.words


def test_a_verdict_decided_in_extended_precision_says_so():
    from fmu_moda.bundle.html_report import _interval, _verdict

    assert _verdict({"passed": False, "precision": "extended (432 bits)", "decided": True}) == (
        "eliminated, decided in extended 432 bits"
    )
    assert _verdict({"passed": True, "precision": "float64", "decided": True}) == "kept"
    assert _verdict({"passed": True, "precision": "float64", "decided": False}) == "kept, not decided by float64"
    assert _verdict({"passed": None}) == "not checked"
    # The windows as the engine prints them: open at 1 where the ranks change there.
    assert _interval({"interval": [0.10013859, 0.9999999999999999]}) == "(0.1001, 1)"
    assert _interval({"interval": [0.05, "inf"]}) == "(0.05, ∞)"


def test_a_damaged_compiled_template_in_the_cache_is_compiled_again(tmp_path, monkeypatch):
    # Defect: a damaged entry of the template cache ended every run with exit code 3.
    from fmu_moda.bundle import html_report

    monkeypatch.setenv(cache_folder.ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))
    monkeypatch.setattr(html_report, "_environment", None)
    html_report._template()  # compiles it into the cache folder
    entries = list((tmp_path / "cache" / "templates").iterdir())
    assert entries
    for entry in entries:
        entry.write_bytes(entry.read_bytes()[:40] + b"\x00garbage")  # Jinja's header kept, the code damaged
    monkeypatch.setattr(html_report, "_environment", None)
    template = html_report._template()
    assert template.render is not None


@pytest.mark.slow
@pytest.mark.parametrize("passed", [False, True])
def test_a_failing_gate_is_on_the_first_screen(project, tmp_path, chromium, passed):
    # A CI user opens the page of a failed run to see why: the gates come
    # first, below the outcome, where the first screen (1280 x 720) shows
    # them; a passed run keeps them after the criteria and operating point.
    gates = Gates(max_frf_error=1.0, max_rank=10) if passed else Gates(max_frf_error=0.01, max_rank=0)
    report, _ = _bundle(project, tmp_path, "quarter_car_progressive_spring.yaml", gates)
    assert report["passed"] is passed
    context = chromium.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    page.goto((tmp_path / "out" / PAGE_FILE).as_uri(), wait_until="load")
    tops = page.evaluate("""() => Object.fromEntries(
        ["gates", "operating-point"].map(id => [id, document.getElementById(id).getBoundingClientRect().top]))""")
    failed = page.evaluate("""() => Array.from(document.querySelectorAll("td.verdict-failed"),
        cell => cell.getBoundingClientRect().bottom)""")
    context.close()
    if passed:
        assert failed == [] and tops["gates"] > tops["operating-point"]
    else:
        assert len(failed) == 2 and max(failed) < 720, failed
        assert tops["gates"] < tops["operating-point"]
