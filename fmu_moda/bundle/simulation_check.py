"""How the bundle simulates: its SSP and its container against the deduced model.

The deduced model is exact for its matrices; the forms of the bundle that
co-simulate the chosen variants are not. fmpy's SSP master and the container
FMU step every FMU with the inputs of the previous step (a fixed-step
Jacobi scheme: every connection one step late, every algebraic loop iterated
once a step, :mod:`fmu_moda.bundle.ssp_master`), so they drift from the
system's solution by an error of the order of their step. This module
measures that error in every bundle, as ``--verify`` measures the deduced
model (:mod:`fmu_moda.pipeline.verification`): from rest, one step of
:func:`~fmu_moda.pipeline.verification.input_step` on one system input at a
time, each output's response less its value at rest against the deduced
model's exact response to the same step
(:func:`~fmu_moda.pipeline.verification.linear_step`):

    error = max_t |Δy_simulated(t) - y_linear(t)| / max_t |y_linear(t)|,

the largest over the input-output pairs.

- The SSP, co-simulated by fmpy's SSP master with its bindings applied and
  its connections settled at the start
  (:func:`~fmu_moda.bundle.ssp_master.simulate_with_fmpy`), at its
  ``DefaultExperiment`` step ``h`` (which resolves the fastest mode with
  12 steps a period) for its duration. Where the error is above
  :data:`LIMIT`, again at ``h / 2``: the one-step delay makes the error
  first order in the step, so halving the step halves it (measured on the
  tire-deflection car: 31.6 %, 14.6 %, 7.2 %, 3.6 %, 1.8 %, 0.89 % from
  8.05 ms on). Two runs at most: each halving doubles a run's cost, and the
  rate the two give bounds the error at every smaller step
  (:func:`~fmu_moda.bundle.simulation_error.step_under_limit`), so the step named for :data:`LIMIT` is
  predicted, not simulated (the tests simulate it). No step is named, and
  the linear FMU is said to be the faithful form, where the error does not
  fall at that rate (:data:`MIN_RATE`), where it takes more than
  :data:`MAX_HALVINGS`, or where fmpy's master cannot simulate the SSP at
  all (:func:`~fmu_moda.bundle.ssp_master.fmpy_master_support`).
- The container FMU, when built, simulated by fmpy at its internal step
  (read at the largest multiple of it within the SSP's step). It runs the
  same scheme, so where it is above :data:`LIMIT`, its step under
  :data:`LIMIT` is predicted at the rate measured on the SSP.

The runs are bounded (:data:`SSP_BUDGET`, :data:`CONTAINER_BUDGET`): where
the run at ``h / 2`` does not fit, the rate is taken as 2 and the report
says so; where the first does not, the form is not simulated. On the
tire-deflection car the SSP's two runs take 0.1 s and 0.15 s, the
container's 0.03 s.

The error, the rate and the step predicted, without FMI, are
:mod:`fmu_moda.bundle.simulation_error`'s (:data:`LIMIT`, :data:`MIN_RATE`
and :data:`MAX_HALVINGS` are its); this module runs the forms and
assembles the result, and the summary's lines on it.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import atomic
from ..moda.linear_model import LinearModel
from ..pipeline.verification import STEP_FRACTION
from .simulation_error import (
    LIMIT,
    MAX_HALVINGS,
    MIN_RATE,
    Trial,
    UnderLimit,
    halvings_under_limit,
    pair_errors,
    percent,
    step_under_limit,
    stepped_inputs,
)
from .ssp_master import MasterSupport, route_fmu_messages, simulate_with_fmpy

_log = logging.getLogger(__name__)

#: The most FMU steps (communication steps times FMUs, per input) the SSP's
#: runs may take in all, about 0.75 s in fmpy's master (30 us an FMU step,
#: most of it Python): the trial at half the step runs only where it fits,
#: the first only where it does.
SSP_BUDGET = 25_000
#: The same for the container, whose runtime steps its FMUs in C (some
#: 2 us an FMU step), counted in its internal steps.
CONTAINER_BUDGET = 1_000_000

SSP_SIMULATOR = "fmpy's SSP master (bindings applied, connections settled at the start)"
CONTAINER_SIMULATOR = "fmpy, Co-Simulation"


@dataclass(frozen=True)
class FormCheck:
    """How one form of the bundle simulates.

    Attributes
    ----------
    form : str
        ``"ssp"`` or ``"container"``.
    file : str
        Its file in the bundle.
    simulator : str
    trials : tuple of Trial
        The runs made, the first at the form's own step; empty where it
        was not simulated.
    rate : float or None
        The error at the first step over that at its half, where both ran
        (the container's: the SSP's).
    under_limit : UnderLimit or None
        Where the first trial is above :data:`LIMIT`, the step found for
        it; None where the first trial is within it, or none was found.
    faithful : bool
        No step is found (or the form cannot be simulated): the bundle's
        linear FMU is the form that simulates the deduced model faithfully.
    note : str
        One line for people: what was found, and why.
    loops : str
        The algebraic loops and how the form treats them, a few words.
    """

    form: str
    file: str
    simulator: str
    trials: tuple[Trial, ...] = ()
    rate: float | None = None
    under_limit: UnderLimit | None = None
    faithful: bool = False
    note: str = ""
    loops: str = ""

    def to_dict(self) -> dict:
        """For ``deduction.json`` (see :func:`fmu_moda.bundle.report.build_report`)."""
        first = self.trials[0] if self.trials else None
        worst = first.worst if first else (None, None, None)
        return {
            "form": self.form,
            "file": self.file,
            "simulator": self.simulator,
            "step_size": first.step_size if first else None,
            "max_relative_error": worst[2],
            "input": worst[0],
            "output": worst[1],
            "trials": [
                {
                    "step_size": trial.step_size,
                    "pairs": [{"input": u, "output": y, "max_relative_error": e} for u, y, e in trial.pairs],
                }
                for trial in self.trials
            ],
            "rate": self.rate,
            "under_limit": None
            if self.under_limit is None
            else {
                "step_size": self.under_limit.step_size,
                "max_relative_error": self.under_limit.error,
                "simulated": self.under_limit.simulated,
            },
            "linear_fmu_faithful": self.faithful,
            "algebraic_loops": self.loops,
            "note": self.note,
        }


@dataclass(frozen=True)
class SimulationCheck:
    """Every form of the bundle checked (:func:`check_bundle`)."""

    forms: tuple[FormCheck, ...] = ()
    seconds: float = 0.0
    skipped: str | None = None

    def to_dict(self) -> dict:
        return {
            "limit": LIMIT,
            "step_fraction": STEP_FRACTION,
            "forms": [form.to_dict() for form in self.forms],
            "skipped": self.skipped,
            "seconds": self.seconds,
        }


def ssp_trial(path: str | Path, model: LinearModel, stop_time: float, step: float) -> Trial:
    """The SSP simulated by :func:`~fmu_moda.bundle.ssp_master.simulate_with_fmpy`
    at ``step``, one input stepped at a time, the others at rest."""
    pairs = []
    for j, name in enumerate(model.inputs):
        size, values = stepped_inputs(model, j)
        inputs = {u: (lambda t, value=value: value) for u, value in values.items()}
        run = simulate_with_fmpy(path, stop_time, step, inputs)
        simulated = np.column_stack([run[y] for y in model.outputs])
        errors = pair_errors(model, j, size, simulated, step, lag=1)
        pairs += [(name, y, e) for y, e in zip(model.outputs, errors)]
    return Trial(step, tuple(pairs))


def _container_message(environment, instance, status, category, message) -> None:
    """The container's log lines, to this module's logger at debug level."""
    _log.debug("%s: %s", (instance or b"").decode("utf-8", "replace"), (message or b"").decode("utf-8", "replace"))


def container_trial(path: str | Path, model: LinearModel, stop_time: float, step: float, every: int = 1) -> Trial:
    """The container FMU simulated by fmpy at its internal ``step``, its input
    set before initialisation (a step from ``t = 0``), recorded every
    ``every`` steps."""
    import fmpy

    pairs, interval = [], every * step
    # Unpacked once into a scratch folder of the run's own, which a signal's
    # clean-up removes too: fmpy's own temporary folder outlives an interrupted run.
    with atomic.scratch_directory("container-check") as scratch:
        unpacked = fmpy.extract(str(path), unzipdir=str(scratch / "container"))
        try:
            pairs = _container_pairs(unpacked, model, stop_time, interval)
        finally:
            # fmpy's process-wide log proxy points at the callback of the run,
            # which Python may free: point it at one that lives on.
            route_fmu_messages()
    return Trial(step, tuple(pairs))


def _container_pairs(unpacked: str, model: LinearModel, stop_time: float, interval: float) -> list:
    import fmpy

    pairs = []
    for j, name in enumerate(model.inputs):
        size, values = stepped_inputs(model, j)
        run = fmpy.simulate_fmu(
            unpacked,
            validate=False,
            stop_time=stop_time,
            output_interval=interval,
            start_values=values,
            output=list(model.outputs),
            logger=_container_message,
        )
        simulated = np.column_stack([run[y] for y in model.outputs])
        errors = pair_errors(model, j, size, simulated, interval)
        pairs += [(name, y, e) for y, e in zip(model.outputs, errors)]
    return pairs


def _milliseconds(value: float) -> str:
    return f"{1e3 * value:.3g} ms"


def _loop_note(support: MasterSupport) -> str:
    if not support.loops:
        return "no algebraic loop"
    gain = "" if support.loop_gain is None else f", delayed loop gain {support.loop_gain:.3g}"
    return f"{len(support.loops)} algebraic loop(s){gain}: iterated once a step, not solved"


def _failed(form: str, file: str, simulator: str, loops: str, problem: Exception) -> FormCheck:
    why = " ".join(str(problem).split()) or type(problem).__name__
    return FormCheck(form, file, simulator, loops=loops, faithful=True, note=f"it failed ({why}); {FAITHFUL}")


#: What the report says where no step brings a form under :data:`LIMIT`.
FAITHFUL = "the linear FMU is the faithful form"


def fmu_steps(stop_time: float, step: float, components: int, inputs: int) -> int:
    """The FMU steps of a trial: steps of the experiment, times the FMUs, times the inputs stepped."""
    return math.ceil(stop_time / step - 1e-9) * components * inputs


def check_ssp(
    path: str | Path,
    file: str,
    model: LinearModel,
    support: MasterSupport,
    stop_time: float,
    step: float,
    components: int,
) -> FormCheck:
    """How the SSP simulates in fmpy's master (see the module's docstring).

    Parameters
    ----------
    path : path-like
        The SSP archive.
    file : str
        Its name in the bundle.
    model : LinearModel
        The deduced model, with its operating point.
    support : MasterSupport
        :func:`~fmu_moda.bundle.ssp_master.fmpy_master_support` of the SSP.
    stop_time, step : float
        Its ``DefaultExperiment``.
    components : int
        Its FMUs, for the cost (:data:`SSP_BUDGET`).

    Returns
    -------
    FormCheck
    """
    loops = _loop_note(support)
    if support.simulates is False:
        return FormCheck("ssp", file, SSP_SIMULATOR, loops=loops, faithful=True, note=f"{support.reason}; {FAITHFUL}")
    cost = fmu_steps(stop_time, step, components, len(model.inputs))
    if cost > SSP_BUDGET:
        note = f"not simulated: {cost:,} FMU steps, more than the check's {SSP_BUDGET:,}"
        return FormCheck("ssp", file, SSP_SIMULATOR, loops=loops, note=note)
    try:
        trials = [ssp_trial(path, model, stop_time, step)]
        if LIMIT < trials[0].error < math.inf and 3 * cost <= SSP_BUDGET:
            trials.append(ssp_trial(path, model, stop_time, step / 2))
    except Exception as problem:  # a co-simulation that fails is a finding of the check, not a failed deduction
        return _failed("ssp", file, SSP_SIMULATOR, loops, problem)
    first = trials[0]
    rate, under, why = step_under_limit(first, trials[1] if len(trials) > 1 else None)
    if first.error <= LIMIT:
        note = "within 1 %"
    elif under is None:
        note = f"no step found: {why}; {FAITHFUL}"
    elif under.simulated:
        note = f"under 1 % at {_milliseconds(under.step_size)} (simulated: {percent(under.error)})"
    else:
        halvings = round(math.log2(first.step_size / under.step_size))
        how = (
            f"from the rate {rate:.3g} measured on halving it once"
            if rate is not None
            else f"at the one-step delay's rate, 2: halving it would take over {SSP_BUDGET:,} FMU steps"
        )
        note = (
            f"under 1 % at {_milliseconds(under.step_size)}, its step halved {halvings} times "
            f"(predicted {percent(under.error)} {how})"
        )
    faithful = under is None and first.error > LIMIT
    return FormCheck("ssp", file, SSP_SIMULATOR, tuple(trials), rate, under, faithful, note, loops)


def check_container(
    path: str | Path,
    file: str,
    model: LinearModel,
    step: float,
    stop_time: float,
    components: int,
    every: int = 1,
    ssp: FormCheck | None = None,
) -> FormCheck:
    """How the container FMU simulates in fmpy (see the module's docstring).

    Parameters
    ----------
    path : path-like
    file : str
        Its name in the bundle.
    model : LinearModel
        The deduced model, with its operating point.
    step : float
        The container's internal step, s.
    stop_time : float
    components : int
        Its FMUs, for the cost (:data:`CONTAINER_BUDGET`).
    every : int, optional
        Internal steps per communication step.
    ssp : FormCheck, optional
        The SSP's, whose rate (the container steps as fmpy's master does)
        predicts the container's step under :data:`LIMIT`; 2 without it.

    Returns
    -------
    FormCheck
    """
    loops = ssp.loops if ssp is not None else ""
    cost = fmu_steps(stop_time, step, components, len(model.inputs))
    if cost > CONTAINER_BUDGET:
        note = f"not simulated: {cost:,} FMU steps, more than the check's {CONTAINER_BUDGET:,}"
        return FormCheck("container", file, CONTAINER_SIMULATOR, loops=loops, note=note)
    try:
        trial = container_trial(path, model, stop_time, step, every)
    except Exception as problem:  # as in check_ssp
        return _failed("container", file, CONTAINER_SIMULATOR, loops, problem)
    rate = ssp.rate if ssp is not None else None
    ratio = 2.0 if rate is None else min(rate, 2.0)
    halvings = halvings_under_limit(trial.error, ratio) if math.isfinite(trial.error) else None
    if trial.error <= LIMIT:
        note = "within 1 %"
        return FormCheck("container", file, CONTAINER_SIMULATOR, (trial,), note=note, loops=loops)
    if halvings is None or ratio < MIN_RATE or halvings > MAX_HALVINGS:
        why = (
            "its error is infinite: it diverges, or moves where the deduced model does not"
            if halvings is None
            else "its error does not fall as the one-step delay's"
            if ratio < MIN_RATE
            else f"it would take a step {2**halvings} times smaller, more than {2**MAX_HALVINGS}"
        )
        note = f"no step found: {why}; {FAITHFUL}"
        return FormCheck("container", file, CONTAINER_SIMULATOR, (trial,), rate, None, True, note, loops)
    under = UnderLimit(step / 2**halvings, trial.error / ratio**halvings, False)
    how = f"the rate {rate:.3g} measured on the SSP, which steps as it does" if rate is not None else "the rate 2"
    note = (
        f"at a step of {_milliseconds(under.step_size)} it would be under 1 % (predicted {percent(under.error)} "
        f"at {how}); its step is fixed when it is built"
    )
    return FormCheck("container", file, CONTAINER_SIMULATOR, (trial,), rate, under, False, note, loops)


@dataclass(frozen=True)
class Container:
    """The container FMU of a bundle, for :func:`check_bundle`."""

    path: Path
    file: str
    step_size: float


def check_bundle(
    model: LinearModel,
    experiment: Mapping[str, float],
    components: int,
    ssp: str | Path | None = None,
    support: MasterSupport | None = None,
    container: Container | None = None,
) -> SimulationCheck:
    """How every form of a bundle simulates.

    Parameters
    ----------
    model : LinearModel
        The deduced model, with its operating point
        (:func:`fmu_moda.bundle.model_files.deduced_model`).
    experiment : mapping
        The SSP's ``DefaultExperiment``: ``stop_time`` and ``step_size``.
    components : int
        The FMUs of the system.
    ssp : path-like, optional
        The SSP archive; None where none was written.
    support : MasterSupport, optional
        Its :func:`~fmu_moda.bundle.ssp_master.fmpy_master_support`.
    container : Container, optional
        The container FMU, where built.

    Returns
    -------
    SimulationCheck
    """
    start, forms, checked = time.perf_counter(), [], None
    stop, step = experiment["stop_time"], experiment["step_size"]
    if ssp is not None and support is not None:
        checked = check_ssp(ssp, Path(ssp).name, model, support, stop, step, components)
        forms.append(checked)
    if container is not None:
        every = max(1, math.floor(step / container.step_size * (1 + 1e-12)))
        forms.append(
            check_container(
                container.path, container.file, model, container.step_size, stop, components, every, checked
            )
        )
    return SimulationCheck(tuple(forms), time.perf_counter() - start)


# --------------------------------------------------------------------------- for people


def summary_lines(entry: Mapping | None) -> list[str]:
    """The summary's lines on ``deduction.json``'s ``bundle_simulation``."""
    if not entry:
        return []
    if entry.get("skipped"):
        return [f"  how the bundle simulates: not checked ({entry['skipped']})"]
    lines = ["  how the bundle simulates, a step on each input from rest against the deduced model:"]
    for form in entry["forms"]:
        where = f"{form['file']} " + ("in fmpy's SSP master" if form["form"] == "ssp" else "in fmpy")
        if form["max_relative_error"] is None:
            lines.append(f"    {where}: not simulated: {form['note']}")
            continue
        lines.append(
            f"    {where}: {percent(float(form['max_relative_error']))} at its step "
            f"{_milliseconds(form['step_size'])} ({form['input']} -> {form['output']}); {form['note']}"
        )
    return lines


def check_written(deduction, folder: Path, files: Mapping, support: MasterSupport | None) -> SimulationCheck:
    """:func:`check_bundle` of a bundle as :func:`fmu_moda.bundle.writer.write_bundle`
    lists its files (``files``: its report's ``bundle`` entry, the paths
    relative to ``folder``), the SSP's ``support`` given."""
    from .model_files import deduced_model

    if not files.get("ssp"):
        return SimulationCheck(skipped="no SSP was written")
    built = files.get("container")
    container = Container(folder / built["file"], built["file"], built["step_size"]) if built else None
    return check_bundle(
        deduced_model(deduction),
        files["ssp_default_experiment"],
        len(deduction.result.ranks),
        folder / files["ssp"],
        support,
        container,
    )
