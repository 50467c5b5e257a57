"""``report.html``: a deduction on one self-contained page, for people.

The page is rendered from the content of ``deduction.json``
(:mod:`fmu_moda.bundle.report`) with Jinja2, which escapes every value. It has no
scripts and no external assets: the figures are embedded as ``data:`` URIs
and the style sheet is inline, so it opens the same offline, from a CI
artifact or from an e-mail. From the top:

- the outcome: ranks, the system rank against the full model's, each gate
  with its value and its threshold, and the ε and α windows;
- stage 1 and stage 2 of IO-MODA, iteration by iteration, as the trace holds
  them, after the progression figure;
- the critical eigenvalues;
- the frequency-response error of each input-output pair, with its Bode and
  pole-zero figures;
- how the bundle's SSP and container simulate against the deduced model
  (:mod:`fmu_moda.bundle.simulation_check`);
- what the bundle holds, and the provenance: the workflow as given, each
  FMU with its SHA-256, the fmu-moda version and the time.
"""

from __future__ import annotations

import base64
import zipfile
from pathlib import Path

import jinja2

from .. import atomic
from ..cache_folder import cache_root
from ..moda.intervals import interval_text

PAGE_FILE = "report.html"
#: The σ ratios shown per candidate; the rest are counted.
SHOWN_RATIOS = 6

_environment = None


def _number(value, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, str):  # "inf", "-inf", "nan" in strict JSON
        return {"inf": "∞", "-inf": "−∞"}.get(value, value)
    return f"{value:.{digits}g}"


def _percent(value) -> str:
    return _number(value) if isinstance(value, str) or value is None else f"{100 * value:.3g} %"


def _error(value) -> str:
    """A relative error: "0 (exact)" where the models agree exactly."""
    return "0 (exact)" if value == 0 else _percent(value)


def _eigenvalue(pair) -> str:
    real, imaginary = pair
    if isinstance(real, str) or isinstance(imaginary, str):  # not finite
        return f"{_number(real)} + {_number(imaginary)} i"
    if imaginary == 0:
        return f"{real:.5g}"
    return f"{real:.5g} {'+' if imaginary > 0 else '−'} {abs(imaginary):.5g} i"


def _modulus(pair) -> str:
    real, imaginary = pair
    return _number(abs(complex(float(real), float(imaginary))))


def _ranks(ranks: dict) -> str:
    return " ".join(str(rank) for rank in ranks.values())


def _interval(window) -> str:
    return interval_text(*window["interval"], infinity="∞")


def _verdict(candidate: dict) -> str:
    """Kept or eliminated, and where float64 did not decide it, in what
    precision it was decided (or that it was not)."""
    text = {True: "kept", False: "eliminated", None: "not checked"}[candidate["passed"]]
    precision = candidate.get("precision")
    if precision and precision != "float64":
        text += f", decided in {precision.replace('(', '').replace(')', '')}"
    elif candidate.get("decided") is False:
        text += ", not decided by float64"
    return text


def _ratios(candidate: dict) -> str:
    ratios = candidate.get("ratios")
    if not ratios:
        return "–"
    shown = ", ".join(_number(ratio) for ratio in ratios[:SHOWN_RATIOS])
    return shown + (f" … ({len(ratios)} in all)" if len(ratios) > SHOWN_RATIOS else "")


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """Compiled templates in fmu-moda's cache folder (compiling the page's
    template costs about 0.1 s a run); None where that folder cannot be made."""
    folder = cache_root() / "templates"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return _TolerantBytecodeCache(str(folder))


class _TolerantBytecodeCache(jinja2.FileSystemBytecodeCache):
    """Jinja2's cache of compiled templates, where a damaged entry (a
    truncated write, a full disk) is compiled again: it made every run end
    with exit code 3."""

    def load_bytecode(self, bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except Exception:  # whatever marshal or the file raised: the entry is not usable
            bucket.reset()


def page_template(name: str) -> jinja2.Template:
    """A template of ``templates/`` beside this module (``report.html.jinja``,
    ``study.html.jinja``; both extend ``page.html.jinja``, the pages' frame
    and style), in an environment that escapes every value and has the
    pages' filters (``number``, ``percent``, ``error``, ...)."""
    _template()
    return _environment.get_template(name)


def _template() -> jinja2.Template:
    global _environment
    if _environment is None:
        _environment = jinja2.Environment(
            loader=jinja2.PackageLoader("fmu_moda.bundle", "templates"),
            autoescape=True,
            undefined=jinja2.StrictUndefined,
            trim_blocks=True,
            lstrip_blocks=True,
            bytecode_cache=_bytecode_cache(),
        )
        _environment.filters.update(
            number=_number,
            percent=_percent,
            error=_error,
            eigenvalue=_eigenvalue,
            modulus=_modulus,
            ranks=_ranks,
            interval=_interval,
            verdict=_verdict,
            ratios=_ratios,
        )
    return _environment.get_template("report.html.jinja")


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _figures(report: dict, folder: Path) -> dict:
    """The figures of the bundle as data URIs: ``progression`` and
    ``epsilon`` (or None), and ``bode`` and ``pole_zero`` by (input, output)."""
    figures = report["bundle"]["figures"] or {}

    def uri(name):
        return _data_uri(folder / name) if name else None

    return {
        "progression": uri(figures.get("progression")),
        "epsilon": uri(figures.get("epsilon")),
        **{
            kind: {(entry["input"], entry["output"]): uri(entry["file"]) for entry in figures.get(kind, [])}
            for kind in ("bode", "pole_zero")
        },
    }


def _what(report: dict, name: str) -> str:
    """A few words on a file of the bundle, or of the SSP."""
    container = report["bundle"]["container"]
    if name == report["bundle"]["ssp"]:
        return "the deduced model: SSP 1.0 of the chosen variants and their connections"
    if container and name == container["file"]:
        return "the deduced model as one FMU (a container of the chosen variants)"
    linear = report["bundle"].get("linear_fmu")
    if linear and name == linear["file"]:
        return f"the deduced linear model as one FMU (FMI {linear['fmi_version']}, Model Exchange and Co-Simulation)"
    if name == "SystemStructure.ssd":
        return "the system structure: components, parameters, connections"
    if name.startswith("resources/") and name.endswith(".fmu"):
        return "a chosen variant"
    if name.startswith("resources/") and name.endswith(".ssv"):
        return "a component's parameter values, and its start values at the operating point"
    if name.startswith("figures/"):
        return "a figure, shown on this page"
    return {
        "deduction.json": "this report, for machines",
        "model.json": "the deduced model: A, B, C, D, names, units, operating point (JSON)",
        "model.mat": "the same, for MATLAB and Octave",
    }.get(name, "")


def _contents(report: dict, folder: Path) -> list[dict]:
    """The bundle's files (but this page and the manifest) and, for the
    SSP, the files inside it."""
    listed = []
    for path in sorted(folder.rglob("*")):
        relative = path.relative_to(folder).as_posix()
        if not path.is_file() or relative == PAGE_FILE or relative.startswith("."):
            continue
        inside = []
        if relative == report["bundle"]["ssp"]:
            with zipfile.ZipFile(path) as archive:  # written by fmu-moda a moment ago
                inside = [
                    {"name": info.filename, "bytes": info.file_size, "what": _what(report, info.filename)}
                    for info in archive.infolist()
                    if not info.is_dir()
                ]
        listed.append(
            {"name": relative, "bytes": path.stat().st_size, "what": _what(report, relative), "inside": inside}
        )
    return listed


def render_page(report: dict, figures: dict, contents: list[dict], workflow_text: str | None) -> str:
    """The HTML of ``report.html``.

    Parameters
    ----------
    report : dict
        The content of ``deduction.json`` (:func:`fmu_moda.bundle.report.build_report`).
    figures : dict
        The figures' data URIs: ``progression`` and ``epsilon`` (or None),
        ``bode`` and ``pole_zero`` (dicts by (input, output); empty without
        figures).
    contents : list of dict
        The bundle's files: ``name``, ``bytes`` and the files ``inside`` an archive.
    workflow_text : str or None
        The workflow file as given, or None if it cannot be read.

    Returns
    -------
    str
    """
    stages = {stage: [it for it in report["trace"] if it["stage"] == stage] for stage in (1, 2)}
    full_rank = sum(report["full_model"]["ranks"].values())
    pairs = [
        {
            **error,
            "bode": figures["bode"].get((error["input"], error["output"])),
            "pole_zero": figures["pole_zero"].get((error["input"], error["output"])),
        }
        for error in report["frequency_response_error"]
    ]
    return _template().render(
        report=report,
        figures=figures,
        pairs=pairs,
        contents=contents,
        workflow_text=workflow_text,
        stages=stages,
        full_rank=full_rank,
        components=list(report["ranks"]),
    )


def write_page(report: dict, folder: str | Path) -> Path:
    """Write ``report.html`` for the bundle being written in ``folder``
    (its figures and SSP already there), atomically.

    Returns
    -------
    Path
    """
    folder = Path(folder)
    workflow = Path(report["workflow"]) if report["workflow"] else None
    try:
        workflow_text = workflow.read_text(encoding="utf-8") if workflow is not None else None
    except (OSError, UnicodeDecodeError):
        workflow_text = None
    page = render_page(report, _figures(report, folder), _contents(report, folder), workflow_text)
    return atomic.write_text(folder / PAGE_FILE, page)
