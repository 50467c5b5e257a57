"""JUnit XML of a deduction's gates, for the test reports of CI systems.

GitLab, Jenkins, GitHub's test reporters and most other CI dashboards read
JUnit XML: ``<testsuites>`` holding ``<testsuite>`` elements of
``<testcase>`` elements, a failed case holding a ``<failure>`` and a case
that could not run an ``<error>``. The dashboards know a test by its
``classname`` and ``name`` across runs, and merge the cases that share both.
fmu-moda writes one test suite per deduction, named by the caller (``deduce
--junit``: the workflow file's stem; ``batch --junit``: the case id), and
every test case's ``classname`` is its suite's name, so no two cases of a
file share both. A suite holds

- ``deduction``: passed, the deduction done (its ranks in ``system-out``);
- one test case per gate (``max-rank``, ``epsilon-auto``, ``verify``),
  failed where the gate failed, with its value and threshold in the message;
- for ``--max-frf-error``, which judges each input-output pair, one test
  case per pair, ``max-frf-error: INPUT -> OUTPUT``, failed where that pair's
  error (by the workflow's metric, ``criteria.frf_error``) exceeds the
  threshold, its text giving both metrics;

so each failure is one gate's verdict on one thing, and a pair is a test
case only where a gate judges it. The ranks, the criteria and each pair's
largest error (``frf-error INPUT -> OUTPUT``) are the suite's properties,
and each pair's errors in words its ``system-out``, gates or none. A
deduction that could not be done (bad input) is the one test case
``deduction``, with an ``<error>``.

The file is written atomically, and only where nothing is or where an
earlier ``--junit`` of fmu-moda wrote it (:func:`check_junit_path`, through
:mod:`fmu_moda.output_paths`, the guard of every single output file).

The XML is built with the standard library's ElementTree: the format is a
few elements, and the packages that write it (junit-xml, junitparser) would
add a dependency for what is here a dozen lines.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from .. import output_paths
from ..errors import UserError

#: The name of the root element of every file fmu-moda writes: how it knows its own.
ROOT_NAME = "fmu-moda"
#: An existing file larger than this is not a JUnit file of fmu-moda's.
MAX_EXISTING_BYTES = 64 * 2**20
#: The test case of the deduction itself: passed, or an ``<error>`` where it could not be done.
DEDUCTION_CASE = "deduction"


def _case(
    classname: str, name: str, failure: str | None = None, output: str = "", details: str | None = None
) -> ElementTree.Element:
    """A test case; failed with the message ``failure`` (its text ``details``, or the message again)."""
    case = ElementTree.Element("testcase", classname=classname, name=name, time="0")
    if failure is not None:
        ElementTree.SubElement(case, "failure", message=failure, type="gate").text = details or failure
    if output:
        ElementTree.SubElement(case, "system-out").text = output
    return case


def _gate_message(gate: dict) -> str:
    metric = f" ({gate['metric']} error)" if "metric" in gate else ""
    if gate["gate"] == "epsilon-auto":
        return (
            f"epsilon: auto found no epsilon with a frequency-response error{metric} of at most "
            f"{gate['limit']:g}; the smallest is {gate['value']:.4g}"
        )
    return f"{gate['gate']}{metric} {float(gate['value']):.4g} > threshold {gate['limit']:g}"


def _said_error(value, frequency) -> str:
    """A pair's largest error over the FROI and where; "0 (exact)" for none at all."""
    if value == 0:
        return "0 (exact)"
    return f"{100 * float(value):.4g} % at {float(frequency):.4g} rad/s"


def _pair_words(error: dict) -> str:
    """A pair's errors in words: the metric the gate uses first, then the
    other (a report from before the complex error has the magnitude's only)."""
    metric = error.get("metric", "magnitude")
    words = {"complex": "complex relative error", "magnitude": "relative magnitude error"}
    said = f"largest {words[metric]} over the FROI {_said_error(error['max_relative_error'], error['frequency'])}"
    for other in (name for name in words if name != metric and name in error):
        said += f"; {words[other]} {_said_error(error[other]['max_relative_error'], error[other]['frequency'])}"
    return said


def _pair(error: dict) -> str:
    return f"{error['input']} -> {error['output']}"


def _frf_cases(classname: str, gate: dict, errors: list[dict]) -> list[ElementTree.Element]:
    """The ``--max-frf-error`` gate's verdict on each pair: a test case each,
    failed where the pair's error is above the threshold or not a number."""
    if not errors:  # no pair to judge: the gate's own verdict
        return [_case(classname, gate["gate"], None if gate["passed"] else _gate_message(gate))]
    cases = []
    limit, metric = gate["limit"], gate.get("metric")
    for error in errors:
        value = float(error["max_relative_error"])  # strict JSON's "inf" too
        words = _pair_words(error)
        failed = not value <= limit
        message = f"{gate['gate']}{f' ({metric} error)' if metric else ''} {value:.4g} > threshold {limit:g}"
        cases.append(
            _case(
                classname,
                f"{gate['gate']}: {_pair(error)}",
                message if failed else None,
                f"{words}; threshold {100 * limit:g} %",
                details=f"{message}: {words}",
            )
        )
    return cases


def _suite(
    name: str,
    cases: list[ElementTree.Element],
    properties: dict,
    seconds: float,
    timestamp: str | None,
    output: str = "",
) -> ElementTree.Element:
    failures = sum(case.find("failure") is not None for case in cases)
    errors = sum(case.find("error") is not None for case in cases)
    attributes = {
        "name": name,
        "tests": str(len(cases)),
        "failures": str(failures),
        "errors": str(errors),
        "skipped": "0",
        "time": f"{seconds:.3f}",
    }
    if timestamp:
        attributes["timestamp"] = timestamp[:19]  # ISO 8601 without the zone, as the readers expect
    suite = ElementTree.Element("testsuite", attributes)
    if properties:
        listed = ElementTree.SubElement(suite, "properties")
        for key, value in properties.items():
            ElementTree.SubElement(listed, "property", name=key, value=str(value))
    suite.extend(cases)
    if output:
        ElementTree.SubElement(suite, "system-out").text = output
    return suite


def deduction_suite(
    report: dict, name: str, seconds: float = 0.0, properties: dict | None = None
) -> ElementTree.Element:
    """The test suite of one deduction, as the module's docstring lays it out.

    Parameters
    ----------
    report : dict
        The content of ``deduction.json`` (:func:`fmu_moda.bundle.report.build_report`),
        its gates those of the run at hand (:func:`fmu_moda.bundle.report.apply_gates`).
    name : str
        The suite's name, and the ``classname`` of its test cases: unique in
        the file (the workflow file's stem, a case id).
    seconds : float, optional
        The wall time of the deduction.
    properties : dict, optional
        More properties of the suite, listed first (a case's varied values).

    Returns
    -------
    xml.etree.ElementTree.Element
        A ``<testsuite>``.
    """
    errors = report["frequency_response_error"]
    ranks = ", ".join(f"{component} {rank}" for component, rank in report["ranks"].items())
    cases = [_case(name, DEDUCTION_CASE, output=f"{report['system']}: system rank {report['system_rank']} ({ranks})")]
    for gate in report["gates"]:
        if gate["gate"] == "max-frf-error":
            cases += _frf_cases(name, gate, errors)
        else:
            cases.append(
                _case(
                    name,
                    gate["gate"],
                    None if gate["passed"] else _gate_message(gate),
                    f"{gate['gate']}: value {float(gate['value']):.6g}, threshold {gate['limit']:g}",
                )
            )
    criteria = report["criteria"]
    listed = {
        **(properties or {}),
        "system": report["system"],
        "system_rank": report["system_rank"],
        **{f"rank {component}": rank for component, rank in report["ranks"].items()},
        "froi": criteria["froi"],
        "alpha": criteria["alpha"],
        "epsilon": criteria["epsilon"],
        "frf_error": criteria.get("frf_error", "magnitude"),
        **{f"frf-error {_pair(error)}": error["max_relative_error"] for error in errors},
        "algorithm": report["algorithm"],
        "workflow": report["workflow"],
        "fmu-moda": report["tool"]["version"],
    }
    output = "\n".join(f"{_pair(error)}: {_pair_words(error)}" for error in errors)
    return _suite(name, cases, listed, seconds, report.get("provenance", {}).get("created"), output)


def error_suite(name: str, message: str, seconds: float = 0.0, properties: dict | None = None) -> ElementTree.Element:
    """The test suite of a deduction that could not be done: the test case
    ``deduction`` with an ``<error>``, its ``classname`` the suite's ``name``."""
    case = ElementTree.Element("testcase", classname=name, name=DEDUCTION_CASE, time="0")
    ElementTree.SubElement(case, "error", message=message, type="error").text = message
    return _suite(name, [case], properties or {}, seconds, None)


def to_xml(suites: list[ElementTree.Element]) -> bytes:
    """The JUnit XML document of ``suites``."""
    root = ElementTree.Element("testsuites", name=ROOT_NAME)
    for key in ("tests", "failures", "errors"):
        root.set(key, str(sum(int(suite.get(key)) for suite in suites)))
    root.set("time", f"{sum(float(suite.get('time')) for suite in suites):.3f}")
    root.extend(suites)
    for element in root.iter():  # a workflow file name with ESC made the document not well-formed
        element.attrib.update({key: _xml_text(value) for key, value in element.attrib.items()})
        if element.text:
            element.text = _xml_text(element.text)
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


#: Characters XML 1.0 does not allow, escaped as Python writes them (tab, line feed and return are allowed).
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def _xml_text(text: str) -> str:
    return _NOT_XML.sub(lambda match: repr(match.group())[1:-1], text)


def is_junit_output(path: str | Path) -> bool:
    """Whether ``path`` holds a JUnit file that fmu-moda wrote: its root
    element is ``<testsuites name="fmu-moda">``."""
    path = Path(path)
    if path.stat().st_size > MAX_EXISTING_BYTES:
        return False
    try:
        # Only the root's start tag is read; expat resolves no external entity.
        for _, element in ElementTree.iterparse(path, events=("start",)):
            return element.tag == "testsuites" and element.get("name") == ROOT_NAME
    except (ElementTree.ParseError, OSError, UnicodeDecodeError):
        return False
    return False


def check_junit_path(path: str | Path, outdir: str | Path | None = None, option: str = "--junit") -> Path:
    """Refuse a JUnit path that fmu-moda may not write: a folder, a file in a
    missing folder, a file inside the bundle's OUTDIR (which is replaced
    whole), or an existing file that an earlier ``--junit`` did not write.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    UserError
    """
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder; give a file name such as {path / 'results.xml'}")
    if not path.parent.is_dir():
        raise UserError(f"{option} {path}: the folder {path.parent} does not exist; create it first")
    if outdir is not None:
        real, bundle = Path(os.path.realpath(path)), Path(os.path.realpath(outdir))
        if bundle == real or bundle in real.parents:
            raise UserError(
                f"{option} {path}: is inside the bundle folder {outdir}, which each run replaces "
                "whole; write it beside the bundle, e.g. results.xml"
            )
    output_paths.check(path, option, is_junit_output)  # a device, a FIFO, a file of another's
    return path


def write_junit(path: str | Path, suites: list[ElementTree.Element], option: str = "--junit") -> Path:
    """Write the JUnit XML of ``suites`` to ``path``, atomically, and only
    where nothing is or over a JUnit file of fmu-moda's
    (:func:`fmu_moda.output_paths.write_bytes`)."""
    return output_paths.write_bytes(path, to_xml(suites), option, is_junit_output)


def write_unfinished(path: str | Path, name: str, option: str = "--junit") -> Path:
    """Write, as a run starts, the JUnit of a run that did not finish: one
    ``<error>``, replaced by the real result at the end. A run that is
    interrupted or killed then leaves no earlier passing JUnit behind for a
    CI step to read as this run's."""
    return write_junit(
        path,
        [error_suite(name, "fmu-moda did not finish this run (interrupted or killed before it wrote its result)")],
        option,
    )
