"""Tests of the container FMU built with fmu-manipulation-toolbox.

Oracles: fmpy's FMU validation, fmpy's SSP master running the same
components (the same fixed-step scheme, so the same numbers), the
hand-derived linear models of ``quarter_car_models``, fmpy's readers of the
container's and the components' model descriptions and of the SSP, and the
deduced model's units. Every simulation captures the container's log:
nothing above Info (the runtime's own notices are the front library's
concern, ``test_container_front``).
"""

import math

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmu_moda.bundle.container import build_container
from fmu_moda.bundle.ssp import write_ssp
from fmu_moda.bundle.ssp_master import simulate_with_fmpy
from fmu_moda.errors import UserError

from quarter_car_models import QUARTER_CAR_VARIANTS, fig1_system, quarter_car, quarter_car_interconnection
from test_ssp import (
    BOTH,
    NAMES,
    fig1_ssp_system,
    linear_response,
    quarter_car_system,
    ranks_of,
    relative_error,
    road_velocity,
)

pytest.importorskip("fmu_manipulation_toolbox", reason="fmu-manipulation-toolbox (a test dependency) is not installed")


class ContainerLog:
    """An fmpy logger that keeps every message of an FMU, as (status, category, message)."""

    def __init__(self):
        self.messages = []

    def __call__(self, component_environment, instance_name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    @property
    def above_info(self):
        """(status, message) of the warnings and errors (FMI status above fmi2OK)."""
        return [(status, message) for status, _, message in self.messages if status != 0]


def simulate_container(path, stop_time, step, name, signal):
    """fmpy simulation of the container with the system input sampled at
    every step; checks that it logs nothing above Info.

    The logger is passed explicitly: fmpy routes every FMI 2.0 log message
    through one process-wide native proxy, which calls the logger registered
    last. Without its own logger, the container's messages would go to the
    logger of an FMU instance that another test in the same process created
    and freed (crashing the process).
    """
    times = np.arange(0.0, stop_time + step / 2, step)
    inputs = np.array([(t, signal(t)) for t in times], dtype=[("time", float), (name, float)])
    log = ContainerLog()
    result = fmpy.simulate_fmu(str(path), stop_time=stop_time, output_interval=step, input=inputs, logger=log)
    assert log.above_info == []
    return result


def models_of(digits):
    return {name: QUARTER_CAR_VARIANTS[name](rank) for name, rank in zip(NAMES, digits)}


def test_compliant_quarter_car_container(example_fmus, tmp_path):
    digits = (1, 1, 1, 1, 1)
    system = quarter_car_system(example_fmus, digits)
    step = 1e-4
    built = build_container(system, tmp_path / "QuarterCar.fmu", step)
    assert built.path.is_file() and built.loop_gain is None
    assert validate_fmu(str(built.path)) == []
    description = fmpy.read_model_description(str(built.path))
    assert {v.name for v in description.modelVariables if v.causality == "input"} == {"road_velocity"}
    assert {v.name for v in description.modelVariables if v.causality == "output"} == set(BOTH)
    # The two inputs nothing drives keep their start value; the toolbox says
    # so. The outputs nothing reads are declared unused: no line for them.
    assert any("Tire.fmu/a_base" in line and "not connected" in line for line in built.log)
    assert not any(line.startswith("Output") for line in built.log), built.log
    result = simulate_container(built.path, 1.0, step, "road_velocity", road_velocity)
    reference = linear_response(
        quarter_car(ranks_of(digits), quarter_car_interconnection(BOTH)), result["time"], road_velocity
    )
    for name in BOTH:
        # One internal step of delay per connection: first order in the
        # step (measured 0.55-0.57 % of the peak at 0.1 ms).
        assert relative_error(result[name], reference[name]) < 0.01


def test_container_runs_the_same_scheme_as_fmpys_master(example_fmus, tmp_path):
    # The container steps its FMUs like fmpy's SSP master (each with the
    # inputs of the previous step), so at one step size the two give the
    # same numbers up to rounding (measured 2e-14 m/s2 on a 3 m/s2 peak).
    system = quarter_car_system(example_fmus, (1, 2, 1, 1, 1))
    step = 1e-3
    container = simulate_container(
        build_container(system, tmp_path / "q.fmu", step).path, 1.0, step, "road_velocity", road_velocity
    )
    master = simulate_with_fmpy(write_ssp(system, tmp_path / "q.ssp"), 1.0, step, {"road_velocity": road_velocity})
    rows = len(master)
    for name in BOTH:
        np.testing.assert_allclose(container[name][:rows], master[name], rtol=0, atol=1e-9 * np.abs(master[name]).max())


def test_shared_fmu_container_keeps_both_parameter_sets(example_fmus, tmp_path):
    step = 1e-4
    built = build_container(fig1_ssp_system(example_fmus), tmp_path / "Fig1.fmu", step)
    assert validate_fmu(str(built.path)) == []

    def force(t):
        return math.sin(math.pi * t / 0.5) ** 2 if t < 0.5 else 0.0

    result = simulate_container(built.path, 2.0, step, "F", force)
    reference = linear_response(fig1_system({"Subsystem1": 1, "Coupling": 1, "Subsystem2": 1}), result["time"], force)
    for name in ("v1", "a1", "v3"):
        # First order in the step, as above (measured 0.08-0.16 %); with the
        # Oscillator's default parameters in Subsystem2 v3 would be off by
        # more than 100 %.
        assert relative_error(result[name], reference[name]) < 0.01, name


def test_loop_with_gain_below_one_is_built_and_settles(example_fmus, tmp_path):
    digits = (1, 1, 0, 0, 0)  # tire deflection's result
    step = 1e-4
    built = build_container(quarter_car_system(example_fmus, digits), tmp_path / "q.fmu", step, models_of(digits))
    assert built.loop_gain == pytest.approx(0.544, abs=1e-3)
    result = simulate_container(built.path, 1.0, step, "road_velocity", road_velocity)
    reference = linear_response(
        quarter_car(ranks_of(digits), quarter_car_interconnection(BOTH)), result["time"], road_velocity
    )
    for name in BOTH:
        assert relative_error(result[name], reference[name]) < 0.02  # measured 0.57 % and 1.1 %


def test_names_and_units_are_the_ssps_and_the_deduced_models(project, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    from fmu_moda import deduce_workflow
    from fmu_moda.bundle.writer import ssp_system

    deduction = deduce_workflow(project / "workflows" / "quarter_car_tire_deflection.yaml")
    system = ssp_system(deduction)
    chosen = {c: deduction.component_models[c][r] for c, r in deduction.result.ranks.items()}
    step = 1e-4
    built = build_container(system, tmp_path / "q.fmu", step, chosen)
    assert validate_fmu(str(built.path)) == []
    description = fmpy.read_model_description(str(built.path))

    def units(causality):
        return {v.name: v.unit for v in description.modelVariables if v.causality == causality}

    model = deduction.model
    assert units("input") == dict(zip(model.inputs, model.input_units)) == {"road_velocity": "m/s"}
    assert units("output") == dict(zip(model.outputs, model.output_units)) == {"tire_deflection": "m"}
    # One local variable per connection between components, named by its
    # source as the SSP names it, the component as the workflow writes it;
    # with the unit of that variable in the component's FMU.
    ssd = read_ssd(str(write_ssp(system, tmp_path / "q.ssp")))
    sources = {(c.startElement, c.startConnector) for c in ssd.system.connections if c.startElement and c.endElement}
    fmus = {c.name: fmpy.read_model_description(str(c.fmu_path)) for c in system.components}
    expected = {
        f"{component}.{name}": next(v.unit for v in fmus[component].modelVariables if v.name == name)
        for component, name in sources
    }
    assert units("local") == expected and "Tire.v" in expected and expected["Tire.v"] == "m/s"
    # Every unit used is defined, in SI base units as the SSP defines it.
    defined = {unit.name: unit.baseUnit for unit in description.unitDefinitions}
    assert set(defined) == {"N", "m", "m/s", "m/s2"}
    assert (defined["m/s2"].m, defined["m/s2"].s, defined["N"].kg, defined["N"].m, defined["N"].s) == (1, -2, 1, 1, -2)
    # It still simulates the deduced model, to first order in the step
    # (measured 0.57 % of the peak at 0.1 ms, 5.6 % at 1 ms).
    result = simulate_container(built.path, 1.0, step, "road_velocity", road_velocity)
    reference = linear_response(model, result["time"], road_velocity)
    assert relative_error(result["tire_deflection"], reference["tire_deflection"]) < 0.01


@pytest.mark.parametrize("load", [0.0, 50.0])
def test_the_container_starts_at_the_operating_point(project, tmp_path, load):
    # The progressive-spring car under gravity, with no load on the driver's
    # head and with 50 N (UpperBody.F_top, an input nothing drives that FMI 2.0
    # does not let the SSP bind): left alone, it stays at its static tire
    # deflection, y0 of the deduced model.
    import dataclasses

    import yaml

    from fmu_moda import deduce_workflow
    from fmu_moda.bundle.model_files import deduced_model
    from fmu_moda.bundle.writer import ssp_system

    document = yaml.safe_load((project / "workflows" / "quarter_car_progressive_spring.yaml").read_text())
    document["operating_point"]["values"]["UpperBody.F_top"] = load
    workflow = project / "workflows" / f"loaded_{tmp_path.name}.yaml"
    workflow.write_text(yaml.safe_dump(document, sort_keys=False))
    deduction = deduce_workflow(workflow, progress=lambda line: None)
    system = ssp_system(deduction)
    chosen = {c: deduction.component_models[c][r] for c, r in deduction.result.ranks.items()}
    rest = deduced_model(deduction).y0[0]  # 0.0278 m, 0.0280 m
    step = 1e-3

    def moved(system):
        built = build_container(system, tmp_path / "car.fmu", step, chosen)
        result = simulate_container(built.path, 1.0, step, "road_velocity", lambda t: 0.0)
        return np.abs(result["tire_deflection"] - rest).max()

    # Its runtime initialises each FMU once, the loop of the rigid upper body
    # on the lower body's acceleration included, so the lower body starts
    # with the force on it off by its loop's one pass: measured 2.5e-7 m and
    # 4.8e-7 m (9e-6 and 1.7e-5 of the deflection), the SSP in fmpy 0.
    assert moved(system) < 1e-6
    # Without the states' start values it falls from the FMUs' own (measured
    # 0.030 m); without the held input's value, it takes the FMU's start
    # value, 0, instead of the load (measured 5.4e-4 m with 50 N).
    bare = [dataclasses.replace(component, start_values={}) for component in system.components]
    assert moved(dataclasses.replace(system, components=bare)) > 0.01
    if load:
        unbound = dict(system.annotation, start_values={"bound": {}, "not_bound": {}})
        assert moved(dataclasses.replace(system, annotation=unbound)) > 1e-4


def test_loop_without_models_is_refused_in_one_line(example_fmus, tmp_path):
    with pytest.raises(UserError, match="algebraic loop .* give the component models") as raised:
        build_container(quarter_car_system(example_fmus, (1, 1, 0, 0, 0)), tmp_path / "q.fmu", 1e-4)
    assert "\n" not in str(raised.value)
    assert not (tmp_path / "q.fmu").exists()


@pytest.mark.parametrize("digits", [(1, 0, 0, 0, 0), (1, 1, 1, 0, 0)])
def test_loop_with_gain_above_one_is_refused_in_one_line(example_fmus, tmp_path, digits):
    with pytest.raises(UserError, match=r"delayed loop gain \d\.\d+ >= 1.*would diverge") as raised:
        build_container(quarter_car_system(example_fmus, digits), tmp_path / "q.fmu", 1e-4, models_of(digits))
    assert "\n" not in str(raised.value)
    assert not (tmp_path / "q.fmu").exists()


def test_bad_step_size_is_a_user_error(example_fmus, tmp_path):
    with pytest.raises(UserError, match="step_size"):
        build_container(quarter_car_system(example_fmus, (1, 1, 1, 1, 1)), tmp_path / "q.fmu", 0.0)


GUARD_SCRIPT = """
import sys
from ctypes import byref, c_void_p, cast
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

# Leave fmpy's process-wide log proxy pointing at a logger that is gone (here
# an address that cannot be called, as a freed one may be at any time).
callbacks = fmi2CallbackFunctions()
callbacks.logger = cast(c_void_p(8), fmi2CallbackLoggerTYPE)
addLoggerProxy(byref(callbacks))

path, how = sys.argv[1], sys.argv[2]
if how == "guarded":
    from fmu_moda.bundle.ssp_master import simulate_with_fmpy
    simulate_with_fmpy(path, 0.01, 1e-3, {"road_velocity": lambda t: 0.0})
else:
    from fmpy.ssp.simulation import simulate_ssp
    simulate_ssp(path, stop_time=0.01, step_size=1e-3)
print("simulated")
"""


def test_ssp_master_survives_a_logger_that_is_gone(example_fmus, tmp_path):
    # The toolbox's runtime logs when it is instantiated (without the front
    # library, which keeps its notices out), so as an SSP component it sends
    # a message through fmpy's log proxy.
    import subprocess
    import sys

    from test_container_front import without_front

    from fmu_moda.bundle.ssp_system import SspComponent, SspSystem

    built = build_container(quarter_car_system(example_fmus, (1, 1, 1, 1, 1)), tmp_path / "Car.fmu", 1e-3)
    car = without_front(built.path, tmp_path / "raw" / "Car.fmu")
    system = SspSystem(
        "Road",
        [SspComponent("Car", car)],
        inputs={"road_velocity": ["Car.road_velocity"]},
        outputs={"head": "Car.head_acceleration"},
    )
    path = write_ssp(system, tmp_path / "road.ssp")

    def run(how):
        return subprocess.run(
            [sys.executable, "-c", GUARD_SCRIPT, str(path), how], capture_output=True, text=True, timeout=120
        )

    unguarded, guarded = run("plain"), run("guarded")
    assert unguarded.returncode < 0 and "simulated" not in unguarded.stdout  # killed by a signal: the dead logger
    assert guarded.returncode == 0 and "simulated" in guarded.stdout, guarded.stderr
