"""How the bundle simulates (fmu_moda.bundle.simulation_check).

Oracles (the error and the step search's arithmetic are
test_simulation_error's): on the example FMUs, the one-step delay's first
order (halving the step halves the error), the step the check names
simulated again, a bundle whose
connections carry nothing back (fig. 1, rigid coupling: the coupling is held
at rest), and the bundle's files read as a user reads them (json, the
summary's text, lxml's HTML parser).
"""

from __future__ import annotations

import json
import math

import lxml.html
import pytest

import fmu_moda
from fmu_moda.bundle.html_report import PAGE_FILE
from fmu_moda.bundle.model_files import deduced_model
from fmu_moda.bundle.simulation_check import (
    SSP_BUDGET,
    FormCheck,
    SimulationCheck,
    check_bundle,
    container_trial,
    ssp_trial,
    summary_lines,
)
from fmu_moda.bundle.simulation_error import LIMIT, Trial
from fmu_moda.bundle.ssp_master import MasterSupport
from fmu_moda.bundle.writer import REPORT_FILE, report_text, write_bundle
from fmu_moda.moda.linear_model import LinearModel

TIRE = "quarter_car_tire_deflection.yaml"


def trial(step, error, pair=("u", "y")):
    return Trial(step, ((*pair, error),))


# --------------------------------------------------------------------------- the arithmetic


def lag(y0=0.0):
    """dx/dt = -x + u, y = x: its step response of size s is s (1 - exp(-t))."""
    return LinearModel([[-1.0]], [[1.0]], [[1.0]], [[0.0]], ["x"], ["u"], ["y"], x0=[y0], u0=[0.0], y0=[y0])


def test_a_system_that_fmpys_master_cannot_run_is_not_simulated_and_says_why():
    support = MasterSupport(False, (("A.y", "B.u"),), 1.5, "algebraic loop(s) (A.y, B.u) with delayed loop gain 1.5")
    check = check_bundle(lag(), {"stop_time": 1.0, "step_size": 0.1}, 2, ssp="nowhere.ssp", support=support)
    (form,) = check.forms
    assert form.trials == () and form.faithful
    assert form.note == "algebraic loop(s) (A.y, B.u) with delayed loop gain 1.5; the linear FMU is the faithful form"
    assert summary_lines(check.to_dict()) == [
        "  how the bundle simulates, a step on each input from rest against the deduced model:",
        f"    nowhere.ssp in fmpy's SSP master: not simulated: {form.note}",
    ]


def test_a_system_beyond_the_budget_is_not_simulated():
    support = MasterSupport(True, (), None, "no algebraic loop")
    steps = SSP_BUDGET // 300 + 1  # a 300-component chain: the budget's steps and one more
    check = check_bundle(lag(), {"stop_time": steps * 0.1, "step_size": 0.1}, 300, ssp="chain.ssp", support=support)
    (form,) = check.forms
    assert form.trials == () and not form.faithful
    assert form.note == f"not simulated: {steps * 300:,} FMU steps, more than the check's {SSP_BUDGET:,}"


def test_the_entry_is_strict_json():
    check = SimulationCheck(
        (
            FormCheck(
                "ssp",
                "s.ssp",
                "fmpy",
                (trial(0.1, math.inf),),
                note="its error is infinite: it diverges, or moves where the deduced model does not",
            ),
        )
    )
    entry = json.loads(report_text({"bundle_simulation": check.to_dict()}))["bundle_simulation"]
    assert entry["forms"][0]["max_relative_error"] == "inf" and entry["limit"] == LIMIT
    assert summary_lines(entry)[1].startswith("    s.ssp in fmpy's SSP master: inf at its step 100 ms (u -> y)")


# --------------------------------------------------------------------------- the example FMUs


@pytest.fixture(scope="module")
def tire(project, tmp_path_factory):
    """The tire-deflection bundle, with its container where the toolbox is installed."""
    try:
        import fmu_manipulation_toolbox  # noqa: F401

        container = True
    except ImportError:
        container = False
    deduction = fmu_moda.deduce_workflow(project / "workflows" / TIRE, progress=lambda line: None)
    folder = tmp_path_factory.mktemp("tire") / "bundle"
    bundle = write_bundle(deduction, folder, progress=lambda line: None, draw_figures=False, container=container)
    return deduction, folder, bundle


@pytest.mark.slow
def test_the_error_halves_with_the_step(tire):
    deduction, folder, bundle = tire
    model, entry = deduced_model(deduction), bundle.report["bundle_simulation"]
    ssp = entry["forms"][0]
    experiment = bundle.report["bundle"]["ssp_default_experiment"]
    h = experiment["step_size"]
    assert ssp["form"] == "ssp" and ssp["step_size"] == h
    assert (ssp["input"], ssp["output"]) == ("road_velocity", "tire_deflection")
    # The check's two trials, at h and h / 2 (measured 31.6 % and 14.6 %),
    # and one more here at h / 4: each connection one step late makes the
    # error first order, e(h) = c h + d h^2, so the rate tends to 2; the
    # second-order part moves it by less than 5 % from h / 2 on (measured
    # 2.16, then 2.04).
    errors = [trial["pairs"][0]["max_relative_error"] for trial in ssp["trials"]]
    assert [trial["step_size"] for trial in ssp["trials"]] == [h, h / 2]
    quarter = ssp_trial(folder / bundle.report["bundle"]["ssp"], model, experiment["stop_time"], h / 4)
    assert errors[0] / errors[1] == pytest.approx(2, rel=0.1) and ssp["rate"] == errors[0] / errors[1]
    assert errors[1] / quarter.error == pytest.approx(2, rel=0.05)
    assert ssp["max_relative_error"] == errors[0] > LIMIT


@pytest.mark.slow
def test_the_step_named_for_one_percent_gives_it(tire):
    deduction, folder, bundle = tire
    ssp = bundle.report["bundle_simulation"]["forms"][0]
    under = ssp["under_limit"]
    assert not under["simulated"] and not ssp["linear_fmu_faithful"]
    assert under["step_size"] == ssp["step_size"] / 32  # 14.6 % / 2^4 < 1 %
    # Simulated again (15,000 steps): under 1 %, and under the bound the
    # rate gave (measured 0.890 % against 0.915 % predicted).
    again = ssp_trial(
        folder / bundle.report["bundle"]["ssp"],
        deduced_model(deduction),
        bundle.report["bundle"]["ssp_default_experiment"]["stop_time"],
        under["step_size"],
    )
    assert again.error < LIMIT and again.error <= under["max_relative_error"]


@pytest.mark.slow
def test_the_container_errs_as_the_ssp_at_its_step(tire):
    pytest.importorskip("fmu_manipulation_toolbox")
    deduction, folder, bundle = tire
    model = deduced_model(deduction)
    entry = bundle.report["bundle_simulation"]
    container = next(form for form in entry["forms"] if form["form"] == "container")
    step = bundle.report["bundle"]["container"]["step_size"]
    assert container["step_size"] == step and container["file"] == bundle.report["bundle"]["container"]["file"]
    # The container steps its FMUs as fmpy's master does, so at its step the
    # two err alike (measured 2.73 % and 2.74 %): the container's is read
    # every 10 steps, the master's at every step.
    stop = bundle.report["bundle"]["ssp_default_experiment"]["stop_time"]
    master = ssp_trial(folder / bundle.report["bundle"]["ssp"], model, stop, step)
    assert container["max_relative_error"] == pytest.approx(master.error, rel=0.02)
    # Read at every step, its error is the same to the sampling (measured 2.725 %
    # and 2.727 %).
    every = container_trial(folder / container["file"], model, stop, step)
    assert every.error == pytest.approx(container["max_relative_error"], rel=0.01)
    # Its step under 1 % at the rate measured on the SSP: 2.73 % / 2^2.
    assert container["under_limit"]["step_size"] == step / 4
    assert container["under_limit"]["max_relative_error"] == pytest.approx(container["max_relative_error"] / 4)


@pytest.mark.slow
def test_connections_that_carry_nothing_back_cost_nothing(project, tmp_path):
    # Fig. 1 with the coupling rigid: the coupling is held at rest, so every
    # connection carries a constant and no delay changes anything; what is
    # left is the FMUs' own integration over each step (measured 1.6e-6).
    deduction = fmu_moda.deduce_workflow(project / "workflows" / "fig1_rigid_coupling.yaml", progress=lambda line: None)
    bundle = write_bundle(deduction, tmp_path / "out", progress=lambda line: None, draw_figures=False)
    (ssp,) = bundle.report["bundle_simulation"]["forms"]
    assert ssp["max_relative_error"] < 1e-5 and ssp["note"] == "within 1 %"
    assert len(ssp["trials"]) == 1 and ssp["under_limit"] is None and ssp["rate"] is None


@pytest.mark.slow
def test_the_report_the_summary_and_the_page_say_it(tire):
    _, folder, bundle = tire
    entry = json.loads((folder / REPORT_FILE).read_text())["bundle_simulation"]
    assert entry == json.loads(json.dumps(bundle.report["bundle_simulation"]))
    assert 0 < entry["seconds"] < 60
    ssp = entry["forms"][0]
    assert ssp["algebraic_loops"] == "1 algebraic loop(s), delayed loop gain 0.544: iterated once a step, not solved"
    lines = bundle.summary.splitlines()
    start = lines.index("  how the bundle simulates, a step on each input from rest against the deduced model:")
    # The form's line, wrapped at 100 characters with its continuations indented 8 spaces.
    end = start + 2
    while lines[end].startswith(" " * 8):
        end += 1
    assert all(len(line) <= 100 for line in lines[start + 1 : end])
    assert " ".join(line.strip() for line in lines[start + 1 : end]) == (
        f"quarter_car_with_driver.ssp in fmpy's SSP master: {100 * ssp['max_relative_error']:.3g} % at its "
        f"step {1e3 * ssp['step_size']:.3g} ms (road_velocity -> tire_deflection); {ssp['note']}"
    )
    assert lines[-1] == f"  bundle: {folder}"

    page = lxml.html.parse(str(folder / PAGE_FILE)).getroot()
    (heading,) = page.xpath("//h3[@id='how-the-bundle-simulates']")
    assert heading.text_content() == "How the bundle simulates"
    table = heading.xpath("following-sibling::table[1]")[0]
    header, *rows = [[" ".join(" ".join(cell.itertext()).split()) for cell in row] for row in table.xpath("tr")]
    assert header == ["form", "step", "error", "pair", "note"]
    assert len(rows) == len(entry["forms"])
    form, step, error, pair, note = rows[0]
    assert form == "SSP in fmpy's SSP master quarter_car_with_driver.ssp"
    assert step == f"{1e3 * ssp['step_size']:.3g} ms" and error == f"{100 * ssp['max_relative_error']:.3g} %"
    assert pair == "road_velocity → tire_deflection"
    assert note == f"{ssp['note']} {ssp['algebraic_loops']}"
    if len(rows) > 1:
        assert rows[1][0] == "container FMU in fmpy quarter_car_with_driver.fmu"
