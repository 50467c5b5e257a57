"""Connect component models into one system model.

Each component is a :class:`~fmu_moda.linear_model.LinearModel`

    dx_c/dt = A_c x_c + B_c u_c,    y_c = C_c x_c + D_c u_c

with named inputs and outputs. An :class:`Interconnection` says which
component output drives which component input, which component inputs the
system inputs drive, and which component outputs are the system outputs.
Component inputs that nothing drives are held at their operating point, i.e.
at zero perturbation.

Stacking all components, the wiring is u_c = M y_c + E u. Rigid (rank 0)
variants pass signals straight through D_c, so the outputs can depend on each
other algebraically. They are solved exactly, all at once, from

    (I - D_c M) y_c = C_c x + D_c E u,

and a singular loop (one with no unique solution) is reported with the
signals in it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from .errors import UserError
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
class _Wiring:
    """The interconnection as index maps, for one set of component interfaces."""

    used_outputs: np.ndarray        # indices into the stacked y_c that are read
    driven_inputs: np.ndarray       # indices into the stacked u_c that are driven
    M: scipy.sparse.csr_matrix      # driven u_c <- used y_c
    E: scipy.sparse.csr_matrix      # driven u_c <- system inputs
    S: scipy.sparse.csr_matrix      # system outputs <- used y_c
    output_names: tuple[str, ...]   # "component.output" of each used y_c
    input_units: tuple
    output_units: tuple


def _split(reference: str, interfaces: Mapping[str, tuple], kind: str, where: str) -> tuple[str, str]:
    """Split "component.signal" at the longest matching component name."""
    matches = [name for name in interfaces if reference.startswith(name + ".")]
    if not matches:
        raise UserError(f"{where}: {reference!r} names no component; write 'component.{kind}' with one of "
                        f"{', '.join(interfaces)}")
    component = max(matches, key=len)
    signal = reference[len(component) + 1:]
    names = interfaces[component][0 if kind == "input" else 1]
    if signal not in names:
        raise UserError(f"{where}: component {component} has no {kind} {signal!r}; its {kind}s are "
                        f"{', '.join(names) or 'none'}")
    return component, signal


def _build_wiring(interconnection: Interconnection, interfaces: Mapping[str, tuple]) -> _Wiring:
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
            raise UserError(f"{where}: {target} is driven twice, by {driver[index]} and by {by}; "
                            "drive each component input from one source")
        driver[index] = by
        return index

    links = [(output_index(source, f"connection {source} -> {target}"),
              drive(target, source, f"connection {source} -> {target}"))
             for source, target in interconnection.connections]
    system_inputs = list(interconnection.inputs)
    feeds = [(k, drive(target, f"system input {name}", f"system input {name}"))
             for k, name in enumerate(system_inputs) for target in interconnection.inputs[name]]
    system_outputs = list(interconnection.outputs)
    reads = [(k, output_index(interconnection.outputs[name], f"system output {name}"))
             for k, name in enumerate(system_outputs)]

    used = np.array(sorted({j for j, _ in links} | {j for _, j in reads}), dtype=int)
    driven = np.array(sorted(driver), dtype=int)
    used_at = {j: k for k, j in enumerate(used)}
    driven_at = {i: k for k, i in enumerate(driven)}

    def sparse(entries, shape):
        rows = [r for r, _ in entries]
        cols = [c for _, c in entries]
        return scipy.sparse.csr_matrix((np.ones(len(entries)), (rows, cols)), shape=shape)

    M = sparse([(driven_at[i], used_at[j]) for j, i in links], (len(driven), len(used)))
    E = sparse([(driven_at[i], k) for k, i in feeds], (len(driven), len(system_inputs)))
    S = sparse([(k, used_at[j]) for k, j in reads], (len(system_outputs), len(used)))

    flat_outputs = [f"{name}.{signal}" for name, (_, outputs, _, _) in interfaces.items() for signal in outputs]
    flat_input_units = [unit for (_, _, units, _) in interfaces.values() for unit in units]
    flat_output_units = [unit for (_, _, _, units) in interfaces.values() for unit in units]
    input_units = tuple(flat_input_units[input_index(interconnection.inputs[name][0], "")]
                        if interconnection.inputs[name] else None for name in system_inputs)
    output_units = tuple(flat_output_units[j] for _, j in reads)
    return _Wiring(used, driven, M, E, S, tuple(flat_outputs[j] for j in used), input_units, output_units)


def _block_diagonal(blocks: Sequence[np.ndarray], rows: int, cols: int) -> np.ndarray:
    matrix = np.zeros((rows, cols))
    r = c = 0
    for block in blocks:
        matrix[r:r + block.shape[0], c:c + block.shape[1]] = block
        r, c = r + block.shape[0], c + block.shape[1]
    return matrix


def _singular_loop_error(K: np.ndarray, names: Sequence[str]) -> UserError:
    null = scipy.linalg.null_space(K, rcond=1e-10)
    if null.size == 0:  # numerically singular only: name the weakest direction
        null = np.linalg.svd(K)[2][-1:].T
    involved = np.abs(null).max(axis=1) > 1e-8 * np.abs(null).max()
    signals = ", ".join(name for name, flag in zip(names, involved) if flag)
    return UserError(f"the algebraic loop through {signals} has no unique solution (I - D M is singular); "
                     "make a component in it compliant or check the masses and signs of its rigid variants")


def connect(components: Mapping[str, LinearModel], interconnection: Interconnection,
            name: str = "") -> LinearModel:
    """Assemble the system model of connected components.

    Parameters
    ----------
    components : mapping of str to LinearModel
        Component name -> its model (one variant). States, inputs and
        outputs are the component's own names, e.g. ``delta``, ``v_base``.
    interconnection : Interconnection
        The wiring; the same object may serve every candidate, and caches its
        index maps per set of component interfaces.
    name : str, optional
        Name of the system model.

    Returns
    -------
    LinearModel
        States ``"component.state"`` in component order, inputs and outputs
        named as in ``interconnection``.

    Raises
    ------
    UserError
        If a reference names no component or signal, an input is driven
        twice, or an algebraic loop is singular.
    """
    interfaces = {component: (model.inputs, model.outputs, model.input_units, model.output_units)
                  for component, model in components.items()}
    key = tuple((component, *signature[:2]) for component, signature in interfaces.items())
    wiring = interconnection._wirings.get(key)
    if wiring is None:
        wiring = interconnection._wirings[key] = _build_wiring(interconnection, interfaces)

    models = list(components.values())
    nx = sum(model.A.shape[0] for model in models)
    nu = sum(model.B.shape[1] for model in models)
    ny = sum(model.C.shape[0] for model in models)
    A_c = _block_diagonal([model.A for model in models], nx, nx)
    B_c = _block_diagonal([model.B for model in models], nx, nu)[:, wiring.driven_inputs]
    C_c = _block_diagonal([model.C for model in models], ny, nx)[wiring.used_outputs, :]
    D_c = _block_diagonal([model.D for model in models], ny, nu)[np.ix_(wiring.used_outputs, wiring.driven_inputs)]

    # y = C_c x + D_c (M y + E u)  =>  (I - D_c M) y = C_c x + D_c E u
    D_sparse = scipy.sparse.csr_matrix(D_c)
    K = (scipy.sparse.identity(len(wiring.used_outputs), format="csc") - D_sparse @ wiring.M).tocsc()
    right = np.hstack([C_c, (D_sparse @ wiring.E).toarray()])
    if K.shape[0] == 0:
        Y = right
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", scipy.sparse.linalg.MatrixRankWarning)
                factor = scipy.sparse.linalg.splu(K)
        except (RuntimeError, scipy.sparse.linalg.MatrixRankWarning):
            raise _singular_loop_error(K.toarray(), wiring.output_names) from None
        pivots = np.abs(factor.U.diagonal())
        # A pivot this small relative to the largest means the loop is singular
        # to working precision (rigid masses that cancel, gains of exactly one).
        if pivots.min() <= K.shape[0] * np.finfo(float).eps * pivots.max():
            raise _singular_loop_error(K.toarray(), wiring.output_names)
        Y = factor.solve(right)
    Y_x, Y_u = Y[:, :nx], Y[:, nx:]

    B_wired = B_c @ wiring.M
    A = A_c + B_wired @ Y_x
    B = B_wired @ Y_u + B_c @ wiring.E
    C = wiring.S @ Y_x
    D = wiring.S @ Y_u
    states = [f"{component}.{state}" for component, model in components.items() for state in model.states]
    state_units = [unit for model in models for unit in model.state_units]
    return LinearModel(A, B, C, D, states, list(interconnection.inputs), list(interconnection.outputs),
                       state_units=state_units, input_units=wiring.input_units,
                       output_units=wiring.output_units, name=name)
