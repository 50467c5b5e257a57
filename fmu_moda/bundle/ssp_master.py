"""Say whether fmpy's SSP master can simulate an SSP, and simulate it.

What fmpy 0.3.32's master does with an archive written by
:func:`fmu_moda.bundle.ssp.write_ssp` (found by experiment, see the tests):

- ``fmpy.ssp.simulation.simulate_ssp`` ignores the SSD's parameter bindings;
  :func:`simulate_with_fmpy` applies them (:func:`fmpy_parameter_set`).
- It initialises every FMU on its own and starts every connector at 0.0,
  so the first step sees every connected input at zero and every output
  computed from the FMU's own input start values: a system bound at rest
  (:mod:`fmu_moda.bundle.ssp_start`) is set moving (the progressive-spring
  car by 3.5 % of its tire deflection at 1 ms steps).
  :func:`simulate_with_fmpy` runs fmpy's master loop with the connections
  settled in Initialization Mode instead.
- Its master is a fixed-step Jacobi scheme: every FMU steps with the inputs
  of the previous step, so every connection is a one-step delay and an
  algebraic loop is not solved but iterated once per step. The outputs then
  follow ``y_k = D M y_(k-1) + ...`` (D the stacked feedthrough, M the
  wiring), which settles only if the spectral radius of D M is below 1.
  :func:`fmpy_master_support` finds the loops from the FMUs' ModelStructure
  and, given the component models, that spectral radius.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import atomic
from ..errors import UserError
from ..moda.linear_model import LinearModel
from .ssp_read import fmpy_parameter_set, read_annotation
from .ssp_system import SspSystem, resolve


def algebraic_loops(system: SspSystem) -> list[tuple[str, ...]]:
    """The algebraic loops of the system, from the FMUs' ModelStructure.

    A loop is a cycle of connections through outputs that depend directly
    on inputs (direct feedthrough). Each is returned as the sorted signals
    (``"component.variable"``) of one strongly connected part of the signal
    graph; the list is sorted too. Empty when there is no loop.
    """
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    resolved = resolve(system)
    edges = list(system.connections)
    for component, fmu in resolved.fmus.items():
        for output, inputs in fmu.feedthrough.items():
            edges += [(f"{component}.{name}", f"{component}.{output}") for name in inputs]
    signals = sorted({signal for edge in edges for signal in edge})
    index = {signal: k for k, signal in enumerate(signals)}
    rows, columns = zip(*((index[a], index[b]) for a, b in edges)) if edges else ((), ())
    graph = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, columns)), shape=(len(signals),) * 2)
    _, labels = connected_components(graph, directed=True, connection="strong")
    parts: dict[int, list[str]] = {}  # in one pass: a part per signal (the signals are sorted)
    for signal, label in zip(signals, labels):
        parts.setdefault(int(label), []).append(signal)
    return sorted(tuple(part) for part in parts.values() if len(part) > 1)


def delayed_loop_gain(models: Mapping[str, LinearModel], connections: Sequence[tuple[str, str]]) -> float:
    """Spectral radius of D M: how fmpy's master propagates an algebraic loop.

    fmpy's master steps every FMU with the inputs set after the previous
    step, so the component outputs of step k are y_k = C x_k + D M y_(k-1)
    + ..., with D the block-diagonal feedthrough of the components and M the
    0/1 matrix of the connections (u = M y). The loop settles to the exact
    algebraic solution as the step size shrinks if this radius is below 1,
    and grows without bound for any step size if it is above 1. Without a
    loop D M is nilpotent and the radius is 0.

    Parameters
    ----------
    models : mapping of str to LinearModel
        The linear model of every component, by component name.
    connections : sequence of (str, str)
        ``("component.output", "component.input")`` pairs.
    """
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    outputs = {f"{c}.{y}": k for k, (c, y) in enumerate((c, y) for c, model in models.items() for y in model.outputs)}
    inputs = {f"{c}.{u}": k for k, (c, u) in enumerate((c, u) for c, model in models.items() for u in model.inputs)}
    if not outputs:
        return 0.0
    D = scipy.sparse.block_diag([scipy.sparse.csr_matrix(model.D) for model in models.values()], format="csr")
    rows, columns = [], []
    for source, target in connections:
        if source not in outputs or target not in inputs:
            raise UserError(f"connection {source} -> {target}: no such component output or input among the models")
        rows.append(inputs[target])
        columns.append(outputs[source])
    M = scipy.sparse.csr_matrix((np.ones(len(rows)), (rows, columns)), shape=(len(inputs), len(outputs)))
    loop = (D @ M).tocsr()
    # The spectrum of D M is that of its diagonal blocks once its signals are
    # ordered by strongly connected parts (block-triangular form): only the
    # loops' own blocks, each small, need eigenvalues.
    count, labels = connected_components(loop, directed=True, connection="strong")
    radius = float(np.abs(loop.diagonal()).max(initial=0.0))  # a signal that feeds itself
    for part in range(count):
        members = np.flatnonzero(labels == part)
        if members.size > 1:
            radius = max(radius, _spectral_radius(loop[members][:, members]))
    return radius


#: A loop block of more signals than this has its spectral radius from ARPACK
#: (a few sparse products) instead of all its eigenvalues: the loop of a chain
#: of 1,000 rigid components is one block of 4,000 signals (33 s dense).
SPARSE_RADIUS_SIGNALS = 400
#: ARPACK's relative tolerance on the radius; where the radius is this close
#: to 1 (the verdict's threshold) the dense eigenvalues decide instead.
SPARSE_RADIUS_TOLERANCE = 1e-10


def _spectral_radius(block) -> float:
    """The largest eigenvalue magnitude of a sparse square ``block``.

    Written here because scipy has no spectral-radius function: small blocks
    take numpy's eigenvalues; large ones ARPACK's eigenvalue of largest
    magnitude (scipy.sparse.linalg.eigs), checked: it falls back to the
    dense eigenvalues where ARPACK does not converge or where the radius is
    within 1e-6 of 1, the threshold of :func:`fmpy_master_support`.
    """
    if block.shape[0] > SPARSE_RADIUS_SIGNALS:
        from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

        try:
            found = eigs(block.astype(float), k=1, which="LM", tol=SPARSE_RADIUS_TOLERANCE, return_eigenvectors=False)
            radius = float(np.abs(found).max())
            if abs(radius - 1.0) > 1e-6:
                return radius
        except (ArpackNoConvergence, ArpackError):
            pass
    return float(np.abs(np.linalg.eigvals(block.toarray())).max())


@dataclass(frozen=True)
class MasterSupport:
    """Whether fmpy's SSP master can simulate a system, and why.

    Attributes
    ----------
    simulates : bool or None
        True: it runs and, as the step size shrinks, approaches the system's
        solution. False: it cannot (not FMI 2.0 Co-Simulation, or an
        algebraic loop whose delayed iteration grows). None: it has
        algebraic loops and no component models were given to judge them.
    loops : tuple of tuple of str
        The algebraic loops (:func:`algebraic_loops`).
    loop_gain : float or None
        :func:`delayed_loop_gain`, when the component models were given.
    reason : str
        One line for a report.
    """

    simulates: bool | None
    loops: tuple
    loop_gain: float | None
    reason: str


def fmpy_master_support(system: SspSystem, models: Mapping[str, LinearModel] | None = None) -> MasterSupport:
    """Say whether ``fmpy.ssp.simulation.simulate_ssp`` can simulate ``system``.

    Parameters
    ----------
    system : SspSystem
    models : mapping of str to LinearModel, optional
        The component models (e.g. the linearised variants), by component
        name, to judge algebraic loops by :func:`delayed_loop_gain`.

    Returns
    -------
    MasterSupport
    """
    resolved = resolve(system)
    unsupported = sorted(
        name
        for name, fmu in resolved.fmus.items()
        if fmu.interface.fmi_version != "2.0" or fmu.interface.co_simulation is None
    )
    loops = tuple(algebraic_loops(system))
    if unsupported:
        return MasterSupport(
            False,
            loops,
            None,
            "fmpy's SSP master runs FMI 2.0 Co-Simulation FMUs only; "
            f"{', '.join(unsupported)} {'is' if len(unsupported) == 1 else 'are'} not",
        )
    if not loops:
        return MasterSupport(
            True, loops, None, "no algebraic loop: fmpy's SSP master simulates it, every connection delayed by one step"
        )
    where = "; ".join(", ".join(loop) for loop in loops)
    if models is None:
        return MasterSupport(
            None,
            loops,
            None,
            f"{len(loops)} algebraic loop(s) ({where}); fmpy's SSP master "
            "does not solve them but delays them by one step; give the component models to "
            "judge whether that settles",
        )
    gain = delayed_loop_gain(models, system.connections)
    if gain < 1:
        return MasterSupport(
            True,
            loops,
            gain,
            f"algebraic loop(s) ({where}) with delayed loop gain {gain:.3g} < 1: "
            "fmpy's SSP master iterates them once per step and approaches the solution as "
            "the step shrinks",
        )
    return MasterSupport(
        False,
        loops,
        gain,
        f"algebraic loop(s) ({where}) with delayed loop gain {gain:.3g} >= 1: "
        "fmpy's SSP master, which delays every connection by one step, diverges at any step size",
    )


def _fmi2_message(environment, instance, status, category, message):
    """FMU log messages to Python's logging, at the level of their FMI 2.0 status."""
    level = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING}.get(status, logging.ERROR)
    text = (message or b"").decode("utf-8", "replace")
    logging.getLogger(__name__).log(level, "%s: %s", (instance or b"").decode("utf-8", "replace"), text)


_message_callbacks = None  # kept for the life of the process, with the C callback it holds


def route_fmu_messages() -> None:
    """Point fmpy's FMI 2.0 log proxy at :func:`_fmi2_message`, a logger that
    lives as long as the process (see :func:`simulate_with_fmpy`); again
    after a run of fmpy given a logger of its own, which may be freed."""
    global _message_callbacks
    from ctypes import byref

    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if _message_callbacks is None:
        _message_callbacks = (fmi2CallbackFunctions(), fmi2CallbackLoggerTYPE(_fmi2_message))
        _message_callbacks[0].allocateMemory = defaultCallbacks.allocateMemory
        _message_callbacks[0].freeMemory = defaultCallbacks.freeMemory
    callbacks, logger = _message_callbacks
    callbacks.logger = logger  # addLoggerProxy swaps it for the proxy: set it again each time
    addLoggerProxy(byref(callbacks))


#: Sweeps of the connections in Initialization Mode before the FMUs leave it.
INITIAL_SWEEPS = 100


def _runnable_folder(ssp: Path, member: str, scratch: Path) -> str:
    """The FMU ``member`` of the SSP, unpacked once per content in the cache
    folder (:func:`fmu_moda.fmu.cache.runnable_folder`): unpacking it anew
    for every run cost time, and fmpy's own temporary folder outlived a run
    that a signal ended while it was being unpacked."""
    import hashlib
    import zipfile

    from ..fmu import archive, cache
    from ..fmu.description import parse_interface

    with zipfile.ZipFile(ssp) as zipped:
        content = zipped.read(member)
    # The SSP holds the variants' FMUs byte for byte: the copy the deduction
    # unpacked (the cache's key is the content's SHA-256) is used as it is.
    unpacked = cache.unpacked_copy(hashlib.sha256(content).hexdigest())
    if unpacked is not None:
        return str(unpacked.resolve())
    copy = scratch / Path(member).name
    atomic.write_bytes(copy, content)
    names = archive.listing(copy)
    interface = parse_interface(archive.read_model_description(copy), archive.describe(copy), names)
    return str(cache.runnable_folder(copy, interface, archive.content_digest(copy), names).resolve())


def _enter_initialization(component, ssp: Path, start_time: float, parameters, scratch: Path) -> None:
    """``fmpy.ssp.simulation.instantiate_fmu`` for FMI 2.0, stopping in Initialization Mode."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.ssp.simulation import set_parameters

    component.unzipdir = _runnable_folder(ssp, component.source, scratch)
    description = read_model_description(component.unzipdir, validate=False)
    if description.fmiVersion != "2.0" or description.coSimulation is None:
        raise UserError(f"{component.source}: fmpy's SSP master runs FMI 2.0 Co-Simulation FMUs only")
    component.variables = {variable.name: variable for variable in description.modelVariables}
    component.fmu = FMU2Slave(
        guid=description.guid,
        unzipDirectory=component.unzipdir,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName=component.name,
    )
    component.fmu.instantiate()
    component.fmu.setupExperiment(startTime=start_time)
    set_parameters(component, parameters)  # parameters and start values, in the state Instantiated
    component.fmu.enterInitializationMode()


def _settle_connections(components, connections) -> int:
    """Sweep the connections in Initialization Mode until they are consistent.

    Each sweep reads every output, carries it along its connections and sets
    the inputs it drives (FMI 2.0 lets inputs be set in Initialization Mode,
    section 3.2.3): a fixed-point iteration of the algebraic loops, which
    settles where fmpy's master itself settles (delayed loop gain below 1,
    :func:`delayed_loop_gain`), and after one sweep per component without a
    loop. Stops when no input changes by more than 1e-15 of its value, or
    after :data:`INITIAL_SWEEPS`. Returns the sweeps made.
    """
    from fmpy.ssp.simulation import get_value, set_value

    for component in components:
        for connector in component.connectors:
            if connector.kind == "input":
                connector.value = get_value(component, connector.name)
    for sweep in range(1, INITIAL_SWEEPS + 1):
        for component in components:
            for connector in component.connectors:
                if connector.kind == "output":
                    connector.value = get_value(component, connector.name)
        settled = True
        for source, target in connections:
            if getattr(target.parent, "fmu", None) is not None:  # a component's input, not a system output
                settled &= abs(source.value - target.value) <= 1e-15 * abs(source.value)
            target.value = source.value
        for component in components:
            for connector in component.connectors:
                if connector.kind == "input":
                    set_value(component, connector.name, connector.value)
        if settled:
            return sweep
    return INITIAL_SWEEPS


def _unbound_inputs(path) -> dict:
    """The inputs the SSP's annotation lists as not bound (see :mod:`fmu_moda.bundle.ssp_start`)."""
    listed = read_annotation(path).get("start_values") or {}
    return {signal: entry for signal, entry in (listed.get("not_bound") or {}).items() if entry.get("kind") == "input"}


def simulate_with_fmpy(
    path: str | Path,
    stop_time: float,
    step_size: float,
    inputs: Mapping[str, Callable[[float], float]] | None = None,
    start_time: float = 0.0,
):
    """Simulate an SSP written by :func:`write_ssp` with fmpy's SSP master.

    fmpy's master loop (``fmpy.ssp.simulation.simulate_ssp``: fixed steps,
    every FMU stepped with the inputs of the previous step), run with fmpy's
    own functions for every FMI call, but for how it starts:

    - the SSD's parameter bindings, parameters and start values alike, are
      applied as each FMU is instantiated (:func:`fmpy_parameter_set`);
    - in Initialization Mode, the inputs that nothing drives and that the
      SSP could not bind (FMI 2.0 inputs, listed in its annotation's
      ``start_values``, :mod:`fmu_moda.bundle.ssp_start`) are set to their
      values at the operating point, and the connections are settled
      (:func:`_settle_connections`): every connected input takes the value of
      its source, a system input that of its function at ``start_time``, or,
      when none is given, the start value of the input it drives. fmpy
      starts every connector at 0.0 instead. A system bound at its
      operating point then starts, and stays, at rest.

    Written here because ``simulate_ssp`` initialises each FMU on its own
    and sets its connectors to zero, with no way to change either. The FMUs'
    log messages go to this module's :mod:`logging` logger: fmpy sends every
    FMI 2.0 message through one process-wide native proxy that calls the
    logger registered last, which may belong to an FMU instance freed since
    (a crash), so a logger that lives as long as the process is registered
    first.

    Parameters
    ----------
    path : str or path-like
    stop_time, step_size : float
        Fixed communication step; fmpy records one row per step.
    inputs : mapping of str to callable, optional
        System input name -> function of time.
    start_time : float, optional

    Returns
    -------
    numpy structured array
        ``time`` and every connector by path (``"Tire.v"``,
        ``"road_velocity"``), as ``simulate_ssp`` returns them. Each row is
        recorded after the step that starts at its ``time``: outputs are
        those at ``time + step_size``.
    """
    from fmpy.ssp.simulation import add_path
    from fmpy.ssp.ssd import find_components, find_connectors, get_connections, read_ssd

    route_fmu_messages()
    inputs = dict(inputs or {})
    ssd = read_ssd(str(path))
    add_path(ssd.system)
    components, connectors = find_components(ssd.system), find_connectors(ssd.system)
    connections = get_connections(ssd.system)  # write_ssp's systems are flat: no tracing through subsystems
    system_inputs = [connector for connector in ssd.system.connectors if connector.kind == "input"]
    parameters = fmpy_parameter_set(path)
    # Everything unpacked in one scratch folder of the run's own, which a
    # signal's clean-up removes too (the FMUs' folders with it).
    with atomic.scratch_directory("ssp-simulation") as scratch:
        return _simulate_unpacked(
            path,
            ssd,
            components,
            connectors,
            connections,
            system_inputs,
            parameters,
            inputs,
            stop_time,
            step_size,
            start_time,
            scratch,
        )


def _simulate_unpacked(
    path,
    ssd,
    components,
    connectors,
    connections,
    system_inputs,
    parameters,
    inputs,
    stop_time,
    step_size,
    start_time,
    scratch: Path,
):
    from fmpy.ssp.simulation import do_step, get_value, set_value

    started = []
    try:
        for component in components:
            started.append(component)
            _enter_initialization(component, Path(path), start_time, parameters, scratch)
        by_name = {component.name: component for component in components}
        for signal, entry in _unbound_inputs(path).items():
            owner, _, name = signal.partition(".")
            set_value(by_name[owner], name, entry["value"])
        for connector in system_inputs:
            if connector.name in inputs:
                connector.value = inputs[connector.name](start_time)
            else:
                target = next(b for a, b in connections if a is connector)
                connector.value = get_value(target.parent, target.name)
        _settle_connections(components, connections)
        for component in components:
            component.fmu.exitInitializationMode()
        rows, time = [], start_time
        while time < stop_time:  # as simulate_ssp steps: the same rows
            for connector in system_inputs:
                if connector.name in inputs:
                    connector.value = inputs[connector.name](time)
            for component in components:
                do_step(component, time, step_size)
            for source, target in connections:
                target.value = source.value
            rows.append((time, *(connector.value for connector in connectors)))
            time += step_size
    finally:
        for component in started:  # not fmpy's free_fmu, which removes the (cached) unpacked folder
            if getattr(component, "fmu", None) is not None:
                component.fmu.terminate()
                component.fmu.freeInstance()
    kinds = {bool: np.bool_, int: np.int32}
    dtype = [("time", np.float64)] + [
        (connector.path, kinds.get(type(value), np.float64)) for connector, value in zip(connectors, rows[0][1:])
    ]
    return np.array(rows, dtype=np.dtype(dtype))
