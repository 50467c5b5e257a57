"""Checks of a JUnit file as the CI dashboards read it, shared by the tests of ``--junit``.

:func:`read_junit` validates a file three ways and returns it as junitparser
reads it:

1. against ``tests/data/junit.xsd`` (with xmlschema), the schema of the
   format Jenkins' and GitLab's readers accept;
2. against the rules of the ``junit-10.xsd`` schema that pytest documents
   its own ``--junitxml`` output by (the xunit2 family, which Jenkins' xUnit
   plugin reads). That schema ships with no installed package (pytest keeps
   it among its own tests, outside its wheel), so its structural rules are
   checked here with lxml, written out from its documented shape: the
   elements each element may hold, the attributes each may have, the
   required ``name``, ``tests``, ``failures`` and ``errors`` of a suite, the
   required ``name`` of a case, and a suite's ``time`` as seconds with at most
   three decimals. Stricter than that schema where the dashboards need it: a
   suite also has ``skipped`` and ``time``, a case ``classname`` and
   ``time``, a ``<failure>`` or ``<error>`` its ``message``, and a suite's
   counts are those of its cases;
3. no two test cases of the file share ``classname`` and ``name``, which
   the dashboards would merge into one.
"""

from __future__ import annotations

import collections
import re
from pathlib import Path

import junitparser
import xmlschema
from lxml import etree

SCHEMA = xmlschema.XMLSchema(Path(__file__).parent / "data" / "junit.xsd")

#: The elements each element may hold, and the attributes it may have (junit-10.xsd's shape).
_OUTCOME_ATTRIBUTES = {"type", "message"}
_CHILDREN = {
    "testsuites": {"testsuite"},
    "testsuite": {"testsuite", "properties", "testcase", "system-out", "system-err"},
    "properties": {"property"},
    "property": set(),
    "testcase": {
        "skipped",
        "error",
        "failure",
        "rerunFailure",
        "rerunError",
        "flakyFailure",
        "flakyError",
        "system-out",
        "system-err",
    },
    "skipped": set(),
    "error": set(),
    "failure": set(),
    "system-out": set(),
    "system-err": set(),
}
_ATTRIBUTES = {
    "testsuites": {"name", "time", "tests", "failures", "errors"},
    "testsuite": {
        "name",
        "tests",
        "failures",
        "errors",
        "group",
        "time",
        "skipped",
        "timestamp",
        "hostname",
        "id",
        "package",
        "file",
        "log",
        "url",
        "version",
    },
    "properties": set(),
    "property": {"name", "value"},
    "testcase": {"name", "time", "classname", "group"},
    "skipped": _OUTCOME_ATTRIBUTES,
    "error": _OUTCOME_ATTRIBUTES,
    "failure": _OUTCOME_ATTRIBUTES,
    "system-out": set(),
    "system-err": set(),
}
#: What each element must have: junit-10.xsd's required attributes, and those the dashboards need.
_REQUIRED = {
    "testsuite": {"name", "tests", "failures", "errors", "skipped", "time"},
    "property": {"name", "value"},
    "testcase": {"name", "classname", "time"},
    "error": {"message"},
    "failure": {"message"},
}
#: junit-10.xsd's time of a suite (its SUREFIRE_TIME): seconds with at most three decimals.
_SECONDS = re.compile(r"(([0-9]{0,3},)*[0-9]{3}|[0-9]{0,3})*(\.[0-9]{0,3})?")


def structure_problems(path: str | Path) -> list[str]:
    """Where the file breaks the structural rules above (rule 2), one line each; none is valid."""
    root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    problems = [] if root.tag == "testsuites" else [f"the root is <{root.tag}>, not <testsuites>"]
    for element in root.iter():
        tag = element.tag
        if not isinstance(tag, str):  # a comment or processing instruction
            continue
        where = f"line {element.sourceline}: <{tag}>"
        if tag not in _CHILDREN:
            problems.append(f"{where} is not an element of JUnit XML")
            continue
        problems += [f"{where} may not hold <{child.tag}>" for child in element if child.tag not in _CHILDREN[tag]]
        problems += [f"{where} may not have {name}=" for name in element.attrib if name not in _ATTRIBUTES[tag]]
        problems += [f"{where} has no {name}=" for name in sorted(_REQUIRED.get(tag, set()) - set(element.attrib))]
        if tag in ("testsuite", "testsuites") and "time" in element.attrib:
            if not _SECONDS.fullmatch(element.get("time")):
                problems.append(f"{where} time={element.get('time')!r} is not seconds with at most 3 decimals")
        if tag == "testsuite":
            cases = element.findall("testcase")
            counted = {
                "tests": len(cases),
                "failures": sum(case.find("failure") is not None for case in cases),
                "errors": sum(case.find("error") is not None for case in cases),
                "skipped": sum(case.find("skipped") is not None for case in cases),
            }
            problems += [
                f"{where} says {key}={element.get(key)}, its cases {value}"
                for key, value in counted.items()
                if element.get(key) != str(value)
            ]
    return problems


def repeated_cases(path: str | Path) -> dict[tuple[str, str], int]:
    """The (classname, name) pairs of more than one test case (rule 3), with their counts."""
    root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    counts = collections.Counter((case.get("classname"), case.get("name")) for case in root.iter("testcase"))
    return {key: count for key, count in counts.items() if count > 1}


def read_junit(path: str | Path) -> junitparser.JUnitXml:
    """The file as junitparser reads it, once it passes the three checks above."""
    SCHEMA.validate(str(path))
    assert structure_problems(path) == []
    assert repeated_cases(path) == {}
    return junitparser.JUnitXml.fromfile(str(path))


def cases_of(path: str | Path) -> dict[tuple[str, str, str], tuple[str, str | None]]:
    """Each test case of the checked file: (suite, classname, name) -> (result, message)."""
    cases = {}
    for suite in read_junit(path):
        for case in suite:
            result = case.result[0] if case.result else None
            kind = type(result).__name__.lower() if result is not None else "passed"
            cases[suite.name, case.classname, case.name] = (kind, result.message if result is not None else None)
    return cases
