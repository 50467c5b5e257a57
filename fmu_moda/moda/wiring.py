"""Which component output feeds which component input, as index arrays.

An :class:`Interconnection` names the connections, the system inputs and the
system outputs by ``"component.signal"`` references. For one set of component
interfaces it becomes a :class:`Wiring`: the signals numbered as stacked over
the components, and the connections, system inputs and system outputs as
index arrays over the outputs something reads and the inputs something
drives. :func:`wiring_of` builds it once per set of interfaces and keeps it
on the interconnection; :func:`pieces_of` places one component model in a
wiring (the entries of its C, B and D that take part), once per model and
position. A reference that names no component or signal, and an input driven
twice, are reported here; :mod:`fmu_moda.moda.assembly` solves the loop and
assembles the system.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from .linear_model import LinearModel


@dataclass
class Interconnection:
    """How components are wired into a system.

    Parameters
    ----------
    connections : sequence of (str, str)
        ``("component.output", "component.input")`` pairs: the output drives
        the input.
    inputs : mapping of str to sequence of str
        System input name -> the ``"component.input"`` signals it drives.
    outputs : mapping of str to str
        System output name -> the ``"component.output"`` it is.

    Examples
    --------
    >>> wiring = Interconnection(
    ...     connections=[("Tire.v", "Body.v_base"), ("Body.F_base", "Tire.F_top")],
    ...     inputs={"road_velocity": ["Tire.v_base"]},
    ...     outputs={"body_acceleration": "Body.a"})
    """

    connections: Sequence[tuple[str, str]]
    inputs: Mapping[str, Sequence[str]]
    outputs: Mapping[str, str]
    _wirings: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.connections = tuple((str(source), str(target)) for source, target in self.connections)
        self.inputs = {str(name): tuple(targets) for name, targets in self.inputs.items()}
        self.outputs = {str(name): str(source) for name, source in self.outputs.items()}


@dataclass(frozen=True, eq=False)
class Wiring:
    """The interconnection as index maps, for one set of component interfaces.

    Signals are numbered as stacked over the components (all outputs, all
    inputs). Only outputs that something reads ("used") and inputs that
    something drives ("driven") take part; the rest drop out.
    """

    output_offsets: np.ndarray  # first stacked output of each component
    input_offsets: np.ndarray  # first stacked input of each component
    used_of_output: np.ndarray  # stacked output -> used position, or -1
    driven_of_input: np.ndarray  # stacked input -> driven position, or -1
    linked: np.ndarray  # driven positions fed by a connection ...
    linked_source: np.ndarray  # ... and the used position of their source
    fed: np.ndarray  # driven positions fed by a system input ...
    fed_by: np.ndarray  # ... and that system input's index
    source_of_driven: np.ndarray  # driven position -> used position of its source, or -1
    input_of_driven: np.ndarray  # driven position -> system input, or -1
    system_output_rows: np.ndarray  # used position of each system output
    link_of_driven: np.ndarray  # driven position -> its connection's index in ``linked``, or -1
    output_names: tuple[str, ...]  # "component.output" of each used position
    input_units: tuple
    output_units: tuple

    @property
    def used(self) -> int:
        return len(self.output_names)


def _split(reference: str, interfaces: Mapping[str, tuple], kind: str, where: str) -> tuple[str, str]:
    """Split "component.signal" at the longest matching component name."""
    # A component's name may hold dots: try each dot from the right, a
    # lookup each, not a scan of all the components (a chain of N has 3N
    # references).
    dots = [k for k, character in enumerate(reference) if character == "."]
    component = next((reference[:k] for k in reversed(dots) if reference[:k] in interfaces), None)
    if component is None:
        raise UserError(
            f"{where}: {reference!r} names no component; write 'component.{kind}' with one of {', '.join(interfaces)}"
        )
    signal = reference[len(component) + 1 :]
    names = interfaces[component][0 if kind == "input" else 1]
    if signal not in names:
        raise UserError(
            f"{where}: component {component} has no {kind} {signal!r}; its {kind}s are {', '.join(names) or 'none'}"
        )
    return component, signal


def _build_wiring(interconnection: Interconnection, interfaces: Mapping[str, tuple]) -> Wiring:
    input_offset, output_offset, nu, ny = {}, {}, 0, 0
    for name, (inputs, outputs, _, _) in interfaces.items():
        input_offset[name], output_offset[name] = nu, ny
        nu, ny = nu + len(inputs), ny + len(outputs)

    def input_index(reference, where):
        component, signal = _split(reference, interfaces, "input", where)
        return input_offset[component] + interfaces[component][0].index(signal)

    def output_index(reference, where):
        component, signal = _split(reference, interfaces, "output", where)
        return output_offset[component] + interfaces[component][1].index(signal)

    driver: dict[int, str] = {}

    def drive(target, by, where):
        index = input_index(target, where)
        if index in driver:
            raise UserError(
                f"{where}: {target} is driven twice, by {driver[index]} and by {by}; "
                "drive each component input from one source"
            )
        driver[index] = by
        return index

    links = [
        (
            output_index(source, f"connection {source} -> {target}"),
            drive(target, source, f"connection {source} -> {target}"),
        )
        for source, target in interconnection.connections
    ]
    system_inputs = list(interconnection.inputs)
    feeds = [
        (k, drive(target, f"system input {name}", f"system input {name}"))
        for k, name in enumerate(system_inputs)
        for target in interconnection.inputs[name]
    ]
    system_outputs = list(interconnection.outputs)
    reads = [output_index(interconnection.outputs[name], f"system output {name}") for name in system_outputs]

    used = sorted({j for j, _ in links} | set(reads))
    driven = sorted(driver)
    used_of_output = np.full(ny, -1)
    used_of_output[used] = np.arange(len(used))
    driven_of_input = np.full(nu, -1)
    driven_of_input[driven] = np.arange(len(driven))

    def as_array(values):
        return np.array(values, dtype=int)

    source_of_driven = np.full(len(driven), -1)
    input_of_driven = np.full(len(driven), -1)
    for j, i in links:
        source_of_driven[driven_of_input[i]] = used_of_output[j]
    for k, i in feeds:
        input_of_driven[driven_of_input[i]] = k

    flat_outputs = [f"{name}.{signal}" for name, (_, outputs, _, _) in interfaces.items() for signal in outputs]
    flat_input_units = [unit for (_, _, units, _) in interfaces.values() for unit in units]
    flat_output_units = [unit for (_, _, _, units) in interfaces.values() for unit in units]
    input_units = tuple(
        flat_input_units[input_index(interconnection.inputs[name][0], "")] if interconnection.inputs[name] else None
        for name in system_inputs
    )
    link_of_driven = np.full(len(driven), -1)
    link_of_driven[[driven_of_input[i] for _, i in links]] = np.arange(len(links))
    return Wiring(
        output_offsets=as_array([output_offset[name] for name in interfaces]),
        input_offsets=as_array([input_offset[name] for name in interfaces]),
        used_of_output=used_of_output,
        driven_of_input=driven_of_input,
        linked=as_array([driven_of_input[i] for _, i in links]),
        linked_source=as_array([used_of_output[j] for j, _ in links]),
        fed=as_array([driven_of_input[i] for _, i in feeds]),
        fed_by=as_array([k for k, _ in feeds]),
        source_of_driven=source_of_driven,
        input_of_driven=input_of_driven,
        system_output_rows=as_array([used_of_output[j] for j in reads]),
        link_of_driven=link_of_driven,
        output_names=tuple(flat_outputs[j] for j in used),
        input_units=input_units,
        output_units=tuple(flat_output_units[j] for j in reads),
    )


@dataclass(frozen=True, eq=False)
class Pieces:
    """What one component model adds to a system, for one wiring and one
    position in it: computed once per (model, wiring, position), as a
    candidate differs from its baseline in one component only."""

    wiring: Wiring
    feedthrough: tuple[np.ndarray, np.ndarray, np.ndarray]  # used row, driven column, value of D
    used_rows: np.ndarray  # used positions of the outputs read ...
    read: np.ndarray  # ... and which outputs they are (rows of C)
    driven_columns: np.ndarray  # driven positions of the inputs driven ...
    driving: np.ndarray  # ... and which inputs they are (columns of B)
    # For an update of the loop (fmu_moda.moda.assembly): the feedthrough
    # entries from a connection, as (row among used_rows, used position of
    # the source, value), and from a system input, as (row among used_rows,
    # system input, value); the used outputs that drive this component
    # through connections with B's columns they drive, and the system inputs
    # that drive it with theirs.
    loop: tuple[np.ndarray, np.ndarray, np.ndarray] = ()
    fed: tuple[np.ndarray, np.ndarray, np.ndarray] = ()
    drivers: np.ndarray | None = None
    B_linked: np.ndarray | None = None
    fed_inputs: np.ndarray | None = None
    B_fed: np.ndarray | None = None
    C_read: np.ndarray | None = None  # C's rows of the outputs read


#: The pieces of each component model, kept while the model lives.
_PIECES: weakref.WeakKeyDictionary[LinearModel, dict] = weakref.WeakKeyDictionary()


def pieces_of(model: LinearModel, wiring: Wiring, position: int) -> Pieces:
    by_place = _PIECES.setdefault(model, {})
    pieces = by_place.get((id(wiring), position))
    if pieces is None or pieces.wiring is not wiring:
        used = wiring.used_of_output[wiring.output_offsets[position] + np.arange(model.C.shape[0])]
        driven = wiring.driven_of_input[wiring.input_offsets[position] + np.arange(model.B.shape[1])]
        rows, columns = np.nonzero(model.D)
        keep = (used[rows] >= 0) & (driven[columns] >= 0)
        rows, columns = rows[keep], columns[keep]
        values, local = model.D[rows, columns], (np.cumsum(used >= 0) - 1)[rows]
        source, system_input = wiring.source_of_driven[driven[columns]], wiring.input_of_driven[driven[columns]]
        in_loop, fed = source >= 0, system_input >= 0
        driven_columns, driving = driven[driven >= 0], np.flatnonzero(driven >= 0)
        links = wiring.link_of_driven[driven_columns]
        via_link, fed_by = links >= 0, wiring.input_of_driven[driven_columns]
        read = np.flatnonzero(used >= 0)
        pieces = by_place[(id(wiring), position)] = Pieces(
            wiring,
            (used[rows], driven[columns], values),
            used[used >= 0],
            read,
            driven_columns,
            driving,
            loop=(local[in_loop], source[in_loop], values[in_loop]),
            fed=(local[fed], system_input[fed], values[fed]),
            drivers=wiring.linked_source[links[via_link]],
            B_linked=model.B[:, driving[via_link]],
            fed_inputs=fed_by[fed_by >= 0],
            B_fed=model.B[:, driving[fed_by >= 0]],
            C_read=model.C[read],
        )
    return pieces


def wiring_of(components: Mapping[str, LinearModel], interconnection: Interconnection) -> Wiring:
    """The interconnection's index maps for these component interfaces, built once per set of interfaces."""
    interfaces = {
        component: (model.inputs, model.outputs, model.input_units, model.output_units)
        for component, model in components.items()
    }
    key = tuple((component, *signature[:2]) for component, signature in interfaces.items())
    wiring = interconnection._wirings.get(key)
    if wiring is None:
        wiring = interconnection._wirings[key] = _build_wiring(interconnection, interfaces)
    return wiring
