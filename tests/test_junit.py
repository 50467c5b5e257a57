"""JUnit XML of the gates: each file validated against the JUnit schema of
Jenkins' and GitLab's readers (``tests/data/junit.xsd``, with xmlschema),
against the structure of pytest's ``junit-10.xsd`` and for unique test
cases (:mod:`junit_checks`), and read back by an independent reader,
junitparser."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ElementTree

import junitparser
import pytest
import xmlschema

from fmu_moda.bundle.junit import check_junit_path, deduction_suite, error_suite, to_xml, write_junit
from fmu_moda.bundle.report import Gates, apply_gates
from fmu_moda.bundle.writer import write_bundle
from fmu_moda.errors import UserError
from fmu_moda.pipeline.deduction import deduce_workflow

from junit_checks import SCHEMA, cases_of, read_junit, repeated_cases, structure_problems

HEAD = "quarter_car_head_acceleration"
PAIR = "road_velocity -> head_acceleration"


@pytest.fixture(scope="module")
def reports(project, tmp_path_factory):
    """Reports of the head-acceleration workflow: with both gates set (the
    FRF gate fails: its complex error is 22.1 % > 10 %), with none, and with
    the FRF gate of 15 % by the complex error (fails) and by the magnitude
    error (11.3 %: passes)."""
    folder = tmp_path_factory.mktemp("junit")
    deduction = deduce_workflow(
        project / "workflows" / "quarter_car_head_acceleration.yaml", progress=lambda line: None
    )
    made = {}
    for name, gates in {
        "gated": Gates(max_frf_error=0.1, max_rank=6),
        "ungated": Gates(),
        "complex": Gates(max_frf_error=0.15),
    }.items():
        made[name] = write_bundle(
            deduction, folder / name, gates, progress=lambda line: None, draw_figures=False
        ).report
    by_magnitude = dataclasses.replace(deduction, spec=dataclasses.replace(deduction.spec, frf_metric="magnitude"))
    made["magnitude"] = write_bundle(
        by_magnitude, folder / "magnitude", Gates(max_frf_error=0.15), progress=lambda line: None, draw_figures=False
    ).report
    return made


def test_each_gate_is_one_test_case_and_the_frf_gate_one_per_pair(reports, tmp_path):
    path = write_junit(tmp_path / "results.xml", [deduction_suite(reports["gated"], HEAD, seconds=1.25)])
    assert cases_of(path) == {
        (HEAD, HEAD, "deduction"): ("passed", None),
        (HEAD, HEAD, f"max-frf-error: {PAIR}"): ("failure", "max-frf-error (complex error) 0.221 > threshold 0.1"),
        (HEAD, HEAD, "max-rank"): ("passed", None),
    }
    suite = next(iter(junitparser.JUnitXml.fromfile(str(path))))
    # One failure for the one failed gate (the FRF gate's verdict on the one pair), not two.
    assert (suite.tests, suite.failures, suite.errors, suite.time) == (3, 1, 0, 1.25)
    (pair,) = [case for case in suite if case.name.startswith("max-frf-error")]
    assert pair.result[0].text == (
        "max-frf-error (complex error) 0.221 > threshold 0.1: largest complex relative error over the FROI "
        "22.1 % at 100 rad/s; relative magnitude error 11.28 % at 83.07 rad/s"
    )
    properties = {p.name: p.value for p in suite.properties()}
    assert properties["system_rank"] == "5" and properties["rank Suspension"] == "1"
    assert properties["epsilon"] == "0.12" and properties["froi"] == "100.0"
    assert properties["system"] == "quarter car with driver" and properties["frf_error"] == "complex"
    assert (
        float(properties[f"frf-error {PAIR}"]) == reports["gated"]["frequency_response_error"][0]["max_relative_error"]
    )


def test_without_gates_no_pair_is_a_test_case_and_the_errors_stay_in_the_suite(reports, tmp_path):
    path = write_junit(tmp_path / "results.xml", [deduction_suite(reports["ungated"], "head")])
    assert cases_of(path) == {("head", "head", "deduction"): ("passed", None)}
    suite = next(iter(junitparser.JUnitXml.fromfile(str(path))))
    assert float({p.name: p.value for p in suite.properties()}[f"frf-error {PAIR}"]) == pytest.approx(0.221, abs=5e-4)
    assert ElementTree.parse(path).findtext("testsuite/system-out") == (
        f"{PAIR}: largest complex relative error over the FROI 22.1 % at 100 rad/s; relative magnitude error "
        "11.28 % at 83.07 rad/s"
    )


def test_the_frf_gate_uses_the_workflows_metric(reports, tmp_path):
    # 15 %: above the magnitude error (11.3 %), below the complex one (22.1 %).
    for metric, expected in (("complex", "failure"), ("magnitude", "passed")):
        report = reports[metric]
        (gate,) = report["gates"]
        assert gate["metric"] == metric and gate["passed"] is (expected == "passed")
        path = write_junit(tmp_path / f"{metric}.xml", [deduction_suite(report, HEAD)])
        kind, message = cases_of(path)[HEAD, HEAD, f"max-frf-error: {PAIR}"]
        assert kind == expected
        if expected == "failure":
            assert message == "max-frf-error (complex error) 0.221 > threshold 0.15"
    assert (
        "largest relative magnitude error over the FROI 11.28 % at 83.07 rad/s; complex relative error "
        "22.1 % at 100 rad/s; threshold 15 %"
    ) in (tmp_path / "magnitude.xml").read_text()


def test_the_frf_gate_judges_each_pair_once(reports, tmp_path):
    # Two pairs, 5 % and 12 %, against 10 %: the gate fails on one of them, one failure.
    def pair(output, error):
        found = {"max_relative_error": error, "frequency": 10.0}
        return {"input": "u", "output": output, "metric": "complex", **found, "complex": found, "magnitude": found}

    errors = [pair("y1", 0.05), pair("y2", 0.12)]
    report = apply_gates({**reports["ungated"], "frequency_response_error": errors}, Gates(max_frf_error=0.1))
    cases = cases_of(write_junit(tmp_path / "results.xml", [deduction_suite(report, "two")]))
    assert cases == {
        ("two", "two", "deduction"): ("passed", None),
        ("two", "two", "max-frf-error: u -> y1"): ("passed", None),
        ("two", "two", "max-frf-error: u -> y2"): ("failure", "max-frf-error (complex error) 0.12 > threshold 0.1"),
    }
    # A stored report's "inf" (strict JSON) fails the gate, and says so.
    stored = apply_gates({**report, "frequency_response_error": [pair("y1", "inf")]}, Gates(max_frf_error=0.1))
    assert stored["passed"] is False
    cases = cases_of(write_junit(tmp_path / "inf.xml", [deduction_suite(stored, "inf")]))
    assert cases["inf", "inf", "max-frf-error: u -> y1"] == (
        "failure",
        "max-frf-error (complex error) inf > threshold 0.1",
    )


def test_an_exact_pair_says_0_exact_without_a_frequency(reports, tmp_path):
    exact = {"max_relative_error": 0.0, "frequency": None}
    report = {
        **reports["ungated"],
        "frequency_response_error": [
            {"input": "u", "output": "y", "metric": "complex", **exact, "complex": exact, "magnitude": exact}
        ],
    }
    text = write_junit(tmp_path / "results.xml", [deduction_suite(report, "exact")]).read_text()
    assert (
        "u -&gt; y: largest complex relative error over the FROI 0 (exact); relative magnitude error 0 (exact)" in text
    )
    assert "rad/s" not in text.split("<system-out>u -&gt; y")[1]


def test_the_epsilon_search_target_is_a_gate(reports, tmp_path):
    report = {
        **reports["ungated"],
        "gates": [{"gate": "epsilon-auto", "limit": 1e-3, "value": 0.0936, "passed": False}],
    }
    path = write_junit(tmp_path / "results.xml", [deduction_suite(report, "auto")])
    assert cases_of(path)["auto", "auto", "epsilon-auto"] == (
        "failure",
        "epsilon: auto found no epsilon with a frequency-response error of at most 0.001; the smallest is 0.0936",
    )


def test_a_deduction_that_could_not_run_is_one_error_and_suites_add_up(reports, tmp_path):
    suites = [deduction_suite(reports["gated"], "case 1"), error_suite("case 2", "Tire.fmu: segfault <&>")]
    path = write_junit(tmp_path / "results.xml", suites)
    cases = cases_of(path)
    assert cases["case 2", "case 2", "deduction"] == ("error", "Tire.fmu: segfault <&>")
    assert cases["case 1", "case 1", "deduction"] == ("passed", None)  # its history: passed here, an error there
    root = junitparser.JUnitXml.fromfile(str(path))
    assert (root.tests, root.failures, root.errors) == (4, 1, 1)
    assert to_xml(suites).startswith(b"<?xml version='1.0' encoding='utf-8'?>")


def test_a_report_judged_again_gives_the_suite_of_one_made_with_those_gates(reports, tmp_path):
    # The gated report judged without gates is the ungated one's suite, and back.
    def suite_text(report, name):
        return to_xml([deduction_suite(report, "head")]).decode().replace(report["provenance"]["created"][:19], "TIME")

    assert suite_text(apply_gates(reports["gated"], Gates()), "head") == suite_text(reports["ungated"], "head")
    again = apply_gates(reports["ungated"], Gates(max_frf_error=0.1, max_rank=6))
    assert suite_text(again, "head") == suite_text(reports["gated"], "head")


def test_the_schema_check_is_not_vacuous(tmp_path):
    # A suite without its required name, and a negative count, are refused.
    bad = tmp_path / "bad.xml"
    bad.write_text('<testsuites><testsuite tests="-1"><testcase name="x"/></testsuite></testsuites>')
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        SCHEMA.validate(str(bad))


@pytest.mark.parametrize(
    "suite, problem",
    [
        (
            '<testsuite name="s" tests="1" failures="0" errors="0" skipped="0"><testcase classname="s" name="x" '
            'time="0"/></testsuite>',
            "<testsuite> has no time=",
        ),
        (
            '<testsuite name="s" tests="1" failures="0" errors="0" skipped="0" time="1.2345"><testcase classname="s" '
            'name="x" time="0"/></testsuite>',
            "time='1.2345' is not seconds with at most 3 decimals",
        ),
        (
            '<testsuite name="s" tests="1" failures="0" errors="0" skipped="0" time="0"><testcase name="x" '
            'time="0"/></testsuite>',
            "<testcase> has no classname=",
        ),
        (
            '<testsuite name="s" tests="1" failures="1" errors="0" skipped="0" time="0"><testcase classname="s" '
            'name="x" time="0"><failure>why</failure></testcase></testsuite>',
            "<failure> has no message=",
        ),
        (
            '<testsuite name="s" tests="2" failures="0" errors="0" skipped="0" time="0"><testcase classname="s" '
            'name="x" time="0"/></testsuite>',
            "says tests=2, its cases 1",
        ),
        (
            '<testsuite name="s" tests="1" failures="0" errors="0" skipped="0" time="0"><testcase classname="s" '
            'name="x" time="0"><outcome/></testcase></testsuite>',
            "<testcase> may not hold <outcome>",
        ),
    ],
)
def test_the_structure_check_refuses_what_junit_10_xsd_or_the_dashboards_would(tmp_path, suite, problem):
    bad = tmp_path / "bad.xml"
    bad.write_text(f"<testsuites>{suite}</testsuites>")
    assert any(problem in line for line in structure_problems(bad)), structure_problems(bad)


def test_the_check_of_unique_test_cases_finds_a_repeated_pair(tmp_path):
    suites = [error_suite("a", "x"), error_suite("a", "y")]
    path = tmp_path / "twice.xml"
    path.write_bytes(to_xml(suites))
    assert structure_problems(path) == [] and repeated_cases(path) == {("a", "deduction"): 2}


def test_only_a_file_fmu_moda_wrote_is_replaced(reports, tmp_path):
    own = write_junit(tmp_path / "results.xml", [error_suite("x", "y")])
    assert check_junit_path(own) == own
    assert check_junit_path(tmp_path / "new.xml") == tmp_path / "new.xml"
    foreign = tmp_path / "theirs.xml"
    for text in (
        '<testsuites name="pytest"/>',
        "not xml at all",
        "",
        '<!DOCTYPE t [<!ENTITY e SYSTEM "file:///etc/hostname">]><testsuites name="&e;"/>',
    ):
        foreign.write_text(text)
        with pytest.raises(UserError, match="fmu-moda did not write it; fmu-moda does not overwrite it"):
            check_junit_path(foreign)
        assert foreign.read_text() == text
    with pytest.raises(UserError, match="is a folder"):
        check_junit_path(tmp_path)
    with pytest.raises(UserError, match="does not exist; create it first"):
        check_junit_path(tmp_path / "missing" / "results.xml")
    (tmp_path / "out").mkdir()
    with pytest.raises(UserError, match="inside the bundle folder"):
        check_junit_path(tmp_path / "out" / "results.xml", tmp_path / "out")


def test_an_interrupted_run_leaves_a_failing_junit_not_the_last_passing_one(tmp_path, monkeypatch):
    # Defect: after SIGINT or SIGTERM an earlier passing JUnit file stayed,
    # for a CI step to read as this run's.
    import fmu_moda.cli as cli
    from fmu_moda.bundle import junit
    from fmu_moda.commands import deduce

    junit_file = tmp_path / "results.xml"
    # What an earlier run that passed left: one passing test case.
    write_junit(junit_file, [junit._suite("car", [junit._case("car", "deduction")], {}, 0.0, None)])
    assert all(case.is_passed for suite in junitparser.JUnitXml.fromfile(str(junit_file)) for case in suite)
    workflow = tmp_path / "car.yaml"
    workflow.write_text("system: car\n")

    def interrupted(*arguments):
        raise KeyboardInterrupt

    monkeypatch.setattr(deduce, "_deduce_one", interrupted)
    code = cli.main(["deduce", str(workflow), "-o", str(tmp_path / "out"), "--junit", str(junit_file)])
    assert code == 130
    suite = next(iter(junitparser.JUnitXml.fromfile(str(junit_file))))
    (case,) = list(suite)
    assert not case.is_passed and "did not finish this run" in case.result[0].message


def test_control_characters_in_names_and_messages_leave_the_xml_well_formed(tmp_path):
    # Defect: a workflow file name with ESC made the --junit XML not well-formed.
    name = "run\x1b[2J\x00.yaml"
    path = write_junit(tmp_path / "results.xml", [error_suite(name, f"{name}: bad\x07 input")])
    (suite,) = list(read_junit(path))  # parses: well-formed
    assert "\\x1b[2J\\x00" in suite.name and "\x1b" not in path.read_text()
    (case,) = list(suite)
    assert "\\x07" in case.result[0].message
