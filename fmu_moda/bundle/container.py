"""Build one FMU of a deduced system: an FMU container of its components.

The container is made by fmu-manipulation-toolbox 2.0 (``FMUContainer``):
a Co-Simulation FMU (FMI 2.0) whose binary, shipped with the toolbox, runs
the component FMUs inside it at a fixed internal step. The system's inputs
and outputs become the container's; each component's parameter values, and
its start values at the operating point (:mod:`fmu_moda.bundle.ssp_start`:
the states the SSP binds, and the inputs nothing drives), become start
values of its embedded FMU, so that the container starts at rest (but for
its algebraic loops, below); an FMU used by several components is
embedded once per component. Its variables are named as in the SSP: the
system's inputs and outputs, and one local variable per connection named by
its source (``Tire.v``), the component as the workflow writes it; each
carries the unit of the component variable it stands for, defined as that
component's FMU defines it and in SI base units, as in the SSP. Component
outputs that nothing reads are declared unused. Two gaps in the toolbox's
metadata are mended on the way (see :func:`_mended_model_description`); its
model description carries a random GUID and the build time, so two builds
differ.

Like fmpy's SSP master, the container steps every embedded FMU with the
inputs of the previous internal step (its default, parallel schedule): it
does not solve algebraic loops but delays them by one step. Such a loop
settles only if the delayed loop gain (:func:`fmu_moda.bundle.ssp_master.delayed_loop_gain`)
is below 1, so a system with algebraic loops is built only when the
component models are given and the gain is below 1; otherwise
:func:`build_container` raises a :class:`UserError`. Nor does it settle
them when it starts: its runtime initialises the FMUs once each, in the
order of their links, and an FMU in a loop takes the inputs the loop gives
it before the FMUs upstream are initialised; a start value given to a
linked input is overridden by its link. A system bound at rest is then
set moving a little (the progressive-spring car by 2.5e-7 m at a 1 ms
step, 9e-6 of its static tire deflection, against none in
:func:`fmu_moda.bundle.ssp_master.simulate_with_fmpy`).

Whatever the container holds, the toolbox's runtime logs the same notices
at every instantiation, one of them as an error
(:data:`fmu_moda.bundle.container_front.NOTICES`); on this platform the
container's library is fmu-moda's front library
(:mod:`fmu_moda.bundle.container_front`), which loads the runtime and
passes everything on but those notices.
"""

from __future__ import annotations

import copy
import logging
import re
import shutil
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from .. import atomic
from ..errors import UserError
from ..fmu import archive
from ..fmu.description import read_interface
from ..moda.linear_model import LinearModel
from . import container_front
from .ssp_master import algebraic_loops, delayed_loop_gain
from .ssp_system import SspSystem
from .units import SI, base_unit

#: The version of fmu-manipulation-toolbox this module is written for.
TOOLBOX_VERSION = "2.0"


@dataclass(frozen=True)
class ContainerBuild:
    """The container FMU written by :func:`build_container`.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    step_size : float
        The container's internal fixed step, s.
    loop_gain : float or None
        The delayed loop gain of its algebraic loops; None if it has none.
    log : tuple of str
        What the toolbox warned about while building (e.g. inputs that nothing
        drives, which keep their start value).
    """

    path: Path
    step_size: float
    loop_gain: float | None
    log: tuple[str, ...]


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(" ".join(record.getMessage().split()))


def _toolbox():
    try:
        from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError
        from fmu_manipulation_toolbox.operations import FMUError
    except ImportError:
        raise UserError(
            "building a container FMU needs fmu-manipulation-toolbox: install fmu-moda's extra "
            "'container' (pip install -e '.[container]' in a clone of fmu-moda, pip install "
            f"'fmu-moda[container]' otherwise; it brings fmu-manipulation-toolbox=={TOOLBOX_VERSION})"
        ) from None
    return FMUContainer, (FMUContainerError, FMUError)


def _identifier(name: str) -> str:
    """A C identifier for the container's modelIdentifier (its library's name)."""
    identifier = re.sub(r"\W", "_", name, flags=re.ASCII)
    return identifier if identifier[:1].isalpha() else f"System_{identifier}"


@dataclass(frozen=True)
class _Signals:
    """What the container's variables stand for in the components' FMUs."""

    units: dict[str, str]  # container variable name -> unit of the component variable it stands for
    definitions: dict[str, etree._Element]  # unit name -> its <Unit> in the first FMU that defines it
    unused: dict[str, list[str]]  # component name -> its outputs that nothing reads
    notes: list[str]


def _signals(system: SspSystem) -> _Signals:
    """The units of the container's variables and the components' unread outputs, from their FMUs."""
    interfaces, definitions = {}, {}
    for component in system.components:
        path = Path(component.fmu_path)
        interfaces[component.name] = read_interface(path)
        root = archive.parse_xml(archive.read_model_description(path), archive.describe(path)).getroot()
        for unit in root.findall("UnitDefinitions/Unit"):
            definitions.setdefault(unit.get("name"), unit)

    def unit_of(signal: str) -> str | None:
        component, variable = signal.split(".", 1)
        return interfaces[component].variable(variable).unit

    units, notes = {}, []
    for source, _ in system.connections:
        units[source] = unit_of(source)  # the local variable of a connection is named by its source
    for name, source in system.outputs.items():
        units[name] = unit_of(source)
    for name, targets in system.inputs.items():
        found = sorted({unit_of(target) or "" for target in targets})
        if len(found) == 1:
            units[name] = found[0]
        else:
            notes.append(f"input {name} drives variables in {', '.join(repr(u) for u in found)}: declared without unit")
    read = {source for source, _ in system.connections} | set(system.outputs.values())
    unused = {
        c.name: [v.name for v in interfaces[c.name].outputs if f"{c.name}.{v.name}" not in read]
        for c in system.components
    }
    return _Signals({k: u for k, u in units.items() if u}, definitions, unused, notes)


def _undriven_inputs(system: SspSystem) -> dict[str, dict[str, float]]:
    """Component name -> {input: value at the operating point} for the inputs
    that nothing drives and the SSP could not bind (its annotation's
    ``start_values``, :mod:`fmu_moda.bundle.ssp_start`)."""
    listed = ((system.annotation or {}).get("start_values") or {}).get("not_bound") or {}
    found: dict[str, dict[str, float]] = {component.name: {} for component in system.components}
    for signal, entry in listed.items():
        owner, _, name = signal.partition(".")
        if entry.get("kind") == "input" and owner in found:
            found[owner][name] = float(entry["value"])
    return found


def _mended_model_description(data: bytes, signals: _Signals) -> tuple[bytes, list[str]]:
    """The container's model description with its units, and ``InitialUnknowns`` as FMI 2.0 asks.

    The toolbox copies no unit to the container's variables (its ports keep
    name, type, causality, variability, initial, start and description only),
    so each variable gets the unit of the component variable it stands for,
    and ``UnitDefinitions`` the definitions of those units
    (:func:`_unit_definition`; FMI 2.0 section 2.2.2 asks every unit used to
    be defined there).

    The toolbox also copies ``initial="exact"`` and the start value of an
    embedded output (e.g. a velocity that is a state) to the container's
    output, yet lists every output among the ``InitialUnknowns``, which FMI 2.0
    (section 2.2.8) reserves for outputs that are ``approx`` or ``calculated``;
    fmpy's validation rejects that: such outputs are left out of them.
    """
    root = archive.parse_xml(data, "the container FMU").getroot()
    variables = root.findall("ModelVariables/ScalarVariable")
    used = set()
    for variable in variables:
        unit, real = signals.units.get(variable.get("name")), variable.find("Real")
        if unit and real is not None:
            real.set("unit", unit)
            used.add(unit)
    definitions = root.find("UnitDefinitions")
    if used and definitions is None:
        definitions = etree.Element("UnitDefinitions")
        root.find("CoSimulation").addnext(definitions)  # its place in the FMI 2.0 schema's sequence
    defined = {unit.get("name") for unit in definitions} if definitions is not None else set()
    for name in sorted(used - defined):
        definitions.append(_unit_definition(name, signals.definitions.get(name)))
    notes = []
    unknowns = root.find("ModelStructure/InitialUnknowns")
    for unknown in list(unknowns if unknowns is not None else ()):
        variable = variables[int(unknown.get("index")) - 1]
        if variable.get("initial") == "exact":
            unknowns.remove(unknown)
            notes.append(f"output {variable.get('name')} is initial='exact': left out of InitialUnknowns")
    if unknowns is not None and not len(unknowns):
        unknowns.getparent().remove(unknowns)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8"), notes


def _unit_definition(name: str, given: etree._Element | None) -> etree._Element:
    """The ``<Unit>`` of ``name``: as a component's FMU defines it, given its SI base
    unit where that definition has none and the unit is known (as the SSP defines it)."""
    definition = copy.deepcopy(given) if given is not None else etree.Element("Unit", name=name)
    definition.tail = None
    base = base_unit(name)
    if definition.find("BaseUnit") is None and base is not None:
        attributes = {k: (str(int(v)) if k in SI else repr(float(v))) for k, v in sorted(base.items())}
        definition.insert(0, etree.Element("BaseUnit", attributes))  # first, before any DisplayUnit
    return definition


def _mended_copy(built: Path, target: Path, signals: _Signals, identifier: str) -> list[str]:
    """Copy the container FMU with its model description mended (:func:`_mended_model_description`)
    and the front library in front of its runtime (:func:`container_front.put_front`)."""
    with zipfile.ZipFile(built) as source:
        infos = {info.filename: info for info in source.infolist()}
        files = {name: source.read(info) for name, info in infos.items()}
    files[archive.MODEL_DESCRIPTION], notes = _mended_model_description(files[archive.MODEL_DESCRIPTION], signals)
    container_front.put_front(files, identifier)
    with zipfile.ZipFile(target, "w") as mended_fmu:
        for name, data in files.items():
            info = infos.get(name)
            if info is None:  # the runtime, under its new name: as the library it was
                library = next(i for n, i in infos.items() if n.rpartition("/")[0] == name.rpartition("/")[0])
                info = copy.copy(library)
                info.filename = name
            mended_fmu.writestr(info, data)
    return notes


def build_container(
    system: SspSystem, path: str | Path, step_size: float, models: Mapping[str, LinearModel] | None = None
) -> ContainerBuild:
    """Write ``system`` as one FMU container (FMI 2.0 Co-Simulation), atomically.

    Parameters
    ----------
    system : SspSystem
        The components, their parameters and the wiring. Component inputs
        that nothing drives keep their start value.
    path : str or path-like
        The ``.fmu`` file to write.
    step_size : float
        The container's internal fixed step, s. Every connection is delayed
        by one such step, so the error against the continuous system is of
        the order of this step.
    models : mapping of str to LinearModel, optional
        The component models, by component name: needed only if the system
        has algebraic loops, to check that their delayed iteration settles.

    Returns
    -------
    ContainerBuild

    Raises
    ------
    UserError
        If the system has algebraic loops that the container cannot settle
        (or no models to judge them), if the toolbox is missing, or if it
        refuses the FMUs.
    """
    if not isinstance(step_size, (int, float)) or not step_size > 0:
        raise UserError(f"container {system.name}: step_size = {step_size!r} must be a positive number of seconds")
    loops = algebraic_loops(system)  # also checks every name against the FMUs
    gain = None
    if loops:
        signals = "; ".join(", ".join(loop) for loop in loops)
        if models is None:
            raise UserError(
                f"container {system.name}: algebraic loop ({signals}) through direct feedthrough; "
                "the FMU container delays it by one step instead of solving it; give the component "
                "models to check that this settles"
            )
        gain = delayed_loop_gain(models, system.connections)
        if gain >= 1:
            raise UserError(
                f"container {system.name}: algebraic loop ({signals}) with delayed loop gain "
                f"{gain:.3g} >= 1: the FMU container, which delays it by one step instead of solving "
                "it, would diverge; choose compliant variants for the components in the loop"
            )
    FMUContainer, toolbox_errors = _toolbox()
    signals = _signals(system)
    identifier = _identifier(system.name)
    logger = logging.getLogger("fmu_manipulation_toolbox")
    records, level, propagate = _Records(), logger.level, logger.propagate
    logger.addHandler(records)
    logger.setLevel(logging.WARNING)
    logger.propagate = False
    try:
        with atomic.scratch_directory("container") as folder:
            folder = Path(folder)
            files = {}
            for component in system.components:
                source = Path(component.fmu_path).resolve()
                if source not in files:
                    files[source] = f"{len(files):02d}_{source.name}"
                    shutil.copyfile(source, folder / files[source])
            container = FMUContainer(identifier, folder, fmi_version=2)
            embedded = {c.name: f"{c.name}.fmu" for c in system.components}
            undriven = _undriven_inputs(system)
            for component in system.components:
                fmu = container.get_fmu(files[Path(component.fmu_path).resolve()], embedded[component.name])
                # The toolbox names the local variable of each link "<id>.<port>", the id being
                # the embedded FMU's name lowercased ("tire.v"); given before any link, the
                # component's own name keeps the SSP's ("Tire.v").
                fmu.id = component.name
                # Its parameters, and its start values at the operating point: the states the
                # SSP binds, and the inputs nothing drives, which the SSP cannot bind in FMI 2.0
                # but the container sets (a linked input takes its link's value instead).
                starts = {**component.parameters, **component.start_values, **undriven[component.name]}
                for name, value in starts.items():
                    container.add_start_value(embedded[component.name], name, repr(float(value)))
                for name in signals.unused[component.name]:
                    container.drop_port(embedded[component.name], name)  # else "not connected" warnings
            for source, target in system.connections:
                (a, x), (b, y) = source.split(".", 1), target.split(".", 1)
                container.add_link(embedded[a], x, embedded[b], y)
            for name, targets in system.inputs.items():
                for target in targets:
                    b, y = target.split(".", 1)
                    container.add_input(name, embedded[b], y)
            for name, source in system.outputs.items():
                a, x = source.split(".", 1)
                container.add_output(embedded[a], x, name)
            built = folder / f"{identifier}.fmu"
            container.make_fmu(built.name, step_size=float(step_size))
            path = Path(path)
            with atomic.staged_file(path) as staged:
                records.lines += signals.notes + _mended_copy(built, staged, signals, identifier)
    except toolbox_errors as problem:
        reason = " ".join(str(getattr(problem, "reason", problem)).split())
        raise UserError(f"container {system.name}: fmu-manipulation-toolbox refused it ({reason})") from None
    finally:
        logger.removeHandler(records)
        logger.setLevel(level)
        logger.propagate = propagate
    return ContainerBuild(path, float(step_size), gain, tuple(records.lines))
