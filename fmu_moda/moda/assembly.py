"""Connect component models into one system model.

Each component is a :class:`~fmu_moda.moda.linear_model.LinearModel`

    dx_c/dt = A_c x_c + B_c u_c,    y_c = C_c x_c + D_c u_c

with named inputs and outputs. An
:class:`~fmu_moda.moda.wiring.Interconnection` says which component output
drives which component input, which component inputs the system inputs
drive, and which component outputs are the system outputs; its index maps
are in :mod:`fmu_moda.moda.wiring`. Component inputs that nothing drives are
held at their operating point, i.e. at zero perturbation.

Stacking all components, the wiring is u_c = M y_c + E u. Rigid (rank 0)
variants pass signals straight through D_c, so the outputs can depend on each
other algebraically. They are solved exactly, all at once, from

    (I - D_c M) y_c = C_c x + D_c E u,

and a singular loop (one with no unique solution) is reported with the
signals in it.

:func:`connect` assembles a system from scratch. An :class:`Assembler`
assembles IO-MODA's candidates as updates of their baseline: a candidate
changes one component, and so a few rows of the loop and a few blocks of
A, B and C.
"""

from __future__ import annotations

import dataclasses
import itertools
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..errors import UserError
from .linear_model import LinearModel
from .wiring import Interconnection, Pieces, Wiring, pieces_of, wiring_of


def _singular_loop_error(K: np.ndarray, names: Sequence[str]) -> UserError:
    null = scipy.linalg.null_space(K, rcond=1e-10)
    if null.size == 0:  # numerically singular only: name the weakest direction
        null = np.linalg.svd(K)[2][-1:].T
    involved = np.abs(null).max(axis=1) > 1e-8 * np.abs(null).max()
    signals = ", ".join(name for name, flag in zip(names, involved) if flag)
    return UserError(
        f"the algebraic loop through {signals} has no unique solution (I - D M is singular); "
        "make a component in it compliant or check the masses and signs of its rigid variants"
    )


def _solve_loop(K: scipy.sparse.csc_matrix, right: np.ndarray, names: Sequence[str]):
    """Solve K Y = right by sparse LU; a singular K is a singular algebraic
    loop. Returns Y and the factorization."""
    try:
        factor = scipy.sparse.linalg.splu(K)
    except RuntimeError:  # exactly singular
        raise _singular_loop_error(K.toarray(), names) from None
    pivots = np.abs(factor.U.diagonal())
    # A pivot this small relative to the largest means the loop is singular
    # to working precision (rigid masses that cancel, gains of exactly one).
    if pivots.min() <= K.shape[0] * np.finfo(float).eps * pivots.max():
        raise _singular_loop_error(K.toarray(), names)
    return factor.solve(right), factor


@dataclass(frozen=True, eq=False)
class _Solved:
    """A system assembled from scratch, with what an update from it needs
    (:class:`Assembler`)."""

    model: LinearModel
    wiring: Wiring
    components: tuple[LinearModel, ...]
    state_offsets: np.ndarray  # first state of each component, and the number of states
    solution: np.ndarray  # Y = (I - D_c M)^-1 [C_c  D_c E]: a row per used output
    factor: object  # the sparse LU of I - D_c M; None without used outputs
    linked_input: np.ndarray  # B_c at the inputs driven by connections: states x links


def connect(components: Mapping[str, LinearModel], interconnection: Interconnection, name: str = "") -> LinearModel:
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

    See Also
    --------
    Assembler : the same systems, updated from one another where they
        differ in a few components.
    """
    return _from_scratch(components, interconnection, name).model


def _from_scratch(components: Mapping[str, LinearModel], interconnection: Interconnection, name: str) -> _Solved:
    wiring = wiring_of(components, interconnection)
    models = list(components.values())
    m, n_used = len(interconnection.inputs), wiring.used
    state_offsets = np.cumsum([0] + [model.A.shape[0] for model in models])
    nx = int(state_offsets[-1])
    pieces = [pieces_of(model, wiring, position) for position, model in enumerate(models)]

    # The feedthrough of every component between used outputs and driven inputs.
    rows, columns, values = (np.concatenate(parts) for parts in zip(*(p.feedthrough for p in pieces)))
    source, fed_by = wiring.source_of_driven, wiring.input_of_driven
    in_loop = source[columns] >= 0
    fed = fed_by[columns] >= 0

    # y = C_c x + D_c (M y + E u)  =>  (I - D_c M) y = C_c x + D_c E u
    diagonal = np.arange(n_used)
    K = scipy.sparse.csc_matrix(
        (
            np.concatenate([np.ones(n_used), -values[in_loop]]),
            (np.concatenate([diagonal, rows[in_loop]]), np.concatenate([diagonal, source[columns[in_loop]]])),
        ),
        shape=(n_used, n_used),
    )
    right = np.zeros((n_used, nx + m))
    np.add.at(right, (rows[fed], nx + fed_by[columns[fed]]), values[fed])

    A = np.zeros((nx, nx))
    B_c = np.zeros((nx, len(source)))
    for model, x0, piece in zip(models, state_offsets, pieces):
        n = model.A.shape[0]
        if n:
            A[x0 : x0 + n, x0 : x0 + n] = model.A
            right[piece.used_rows, x0 : x0 + n] = model.C[piece.read]
            B_c[x0 : x0 + n, piece.driven_columns] = model.B[:, piece.driving]

    Y, factor = _solve_loop(K, right, wiring.output_names) if n_used else (right, None)
    Y_x, Y_u = Y[:, :nx], Y[:, nx:]
    B_linked = B_c[:, wiring.linked]
    A += B_linked @ Y_x[wiring.linked_source]
    B = B_linked @ Y_u[wiring.linked_source]
    np.add.at(B.T, wiring.fed_by, B_c[:, wiring.fed].T)
    C, D = Y_x[wiring.system_output_rows], Y_u[wiring.system_output_rows]
    states = [f"{component}.{state}" for component, model in components.items() for state in model.states]
    state_units = [unit for model in models for unit in model.state_units]
    model = LinearModel(
        A,
        B,
        C,
        D,
        states,
        list(interconnection.inputs),
        list(interconnection.outputs),
        state_units=state_units,
        input_units=wiring.input_units,
        output_units=wiring.output_units,
        name=name,
    )
    return _Solved(model, wiring, tuple(models), state_offsets, Y, factor, B_linked)


class Assembler:
    """Assemble systems that each differ from a nearby one in a few components.

    IO-MODA's candidates each raise one component of their baseline by one
    rank. Assembled from scratch, every candidate builds the whole system
    again; here a candidate is an update of its baseline instead. Only the
    changed component's rows of the loop matrix K = I - D_c M change, by
    ΔK, so with W = K⁻¹ E (E selecting those rows) and S = I + ΔK W,

        K'⁻¹ E = W S⁻¹,    Y' = Y - W S⁻¹ ΔK Y  (other components' columns),

    and A, B, C and D change by products of rank at most the changed
    component's number of outputs. A baseline is always assembled from
    scratch, so no error accumulates over a chain of updates.
    (python-control and scipy assemble from scratch; no library updates an
    interconnection in place, hence this code.)

    Parameters
    ----------
    interconnection : Interconnection
        The wiring of every system this assembler connects.
    baselines : int, optional
        How many baselines to keep, each with its loop's solution, the
        inverse of its loop matrix (used outputs squared) and B_linked K⁻¹.

    Examples
    --------
    >>> assembler = Assembler(wiring)                        # doctest: +SKIP
    >>> rigid = assembler.connect({"Tire": tire[0], "Body": body[0]})  # doctest: +SKIP
    >>> assembler.connect({"Tire": tire[1], "Body": body[0]},
    ...                   baseline={"Tire": tire[0], "Body": body[0]})  # doctest: +SKIP
    """

    def __init__(self, interconnection: Interconnection, baselines: int = 4):
        self.interconnection = interconnection
        self.capacity = baselines
        self._baselines: dict[tuple, _Baseline] = {}  # by the ids of their component models, oldest first
        self._changes: dict[tuple, tuple] = {}  # by the ids of the models replaced and replacing, wiring, position
        self.updates = 0  # systems updated from a baseline
        self.from_scratch = 0  # systems (and baselines) assembled from scratch

    def connect(
        self, components: Mapping[str, LinearModel], name: str = "", baseline: Mapping[str, LinearModel] | None = None
    ) -> LinearModel:
        """The system model of ``components``, as :func:`connect` returns it.

        Parameters
        ----------
        components : mapping of str to LinearModel
            Component name -> its model.
        name : str, optional
            Name of the system model.
        baseline : mapping of str to LinearModel, optional
            The components of a system that differs from this one in a few
            components (same names, same order); the system is then updated
            from that one's solution, assembled once from scratch.

        Returns
        -------
        LinearModel
            Equal to ``connect(components, interconnection, name)`` to
            rounding (the tests hold it to 1e-12 relative).
        """
        if baseline is None or list(baseline) != list(components):
            return self._scratch(components, name).model
        try:
            known = self._baseline(baseline)
        except UserError:  # e.g. the baseline's loop is singular: this system may not be
            return self._scratch(components, name).model
        solved, models = known.solved, tuple(components.values())
        changed = list(itertools.compress(itertools.count(), map(operator.is_not, solved.components, models)))
        if any(
            models[j].inputs != solved.components[j].inputs or models[j].outputs != solved.components[j].outputs
            for j in changed
        ):  # other signals: another wiring
            return self._scratch(components, name).model
        if not changed:
            return dataclasses.replace(solved.model, name=name)
        if len(changed) > max(3, len(models) // 3):  # an update would cost as much as a new assembly
            return self._scratch(components, name).model
        changes = [self._change(solved.components[j], models[j], solved.wiring, j) for j in changed]
        model = _update(known, components, changed, changes, self.interconnection, name)
        if model is None:  # the new loop is (nearly) singular: let the assembly from scratch say so
            return self._scratch(components, name).model
        self.updates += 1
        return model

    def _change(self, old: LinearModel, new: LinearModel, wiring: Wiring, position: int) -> _Change:
        """What replacing ``old`` by ``new`` at ``position`` changes in the
        loop, computed once per pair (the models kept with it, so that their
        ids stay theirs)."""
        key = (id(old), id(new), id(wiring), position)
        known = self._changes.get(key)
        if known is None:
            inputs = len(self.interconnection.inputs)
            change = _change_of(pieces_of(old, wiring, position), pieces_of(new, wiring, position), inputs)
            known = self._changes[key] = (old, new, wiring, change)
        return known[3]

    def _scratch(self, components: Mapping[str, LinearModel], name: str) -> _Solved:
        self.from_scratch += 1
        return _from_scratch(components, self.interconnection, name)

    def _baseline(self, components: Mapping[str, LinearModel]) -> _Baseline:
        key = tuple(map(id, components.values()))  # ids are safe: a kept baseline holds its models
        known = self._baselines.pop(key, None)
        if known is None:
            solved = self._scratch(components, "baseline")
            inverse = solved.factor.solve(np.eye(solved.wiring.used)) if solved.factor is not None else np.zeros((0, 0))
            coupling = scipy.sparse.csr_matrix(solved.linked_input) @ inverse[solved.wiring.linked_source]
            known = _Baseline(solved, np.hstack([inverse.T, coupling.T]))
            if len(self._baselines) >= self.capacity:
                del self._baselines[next(iter(self._baselines))]
        self._baselines[key] = known  # the most recently used last
        return known


@dataclass(frozen=True, eq=False)
class _Baseline:
    """A baseline's assembly with the inverse of its loop matrix, computed
    once for the many candidates updated from it."""

    solved: _Solved
    # [K^-T, (B_linked K^-1[links])^T], K = I - D_c M: a row per used output,
    # its column of K^-1 and how a change of it reaches the states (G).
    right_sides: np.ndarray


@dataclass(frozen=True, eq=False)
class _Change:
    """What replacing one component's model by another changes in the loop,
    at one position of one wiring: the same for every baseline, so computed
    once per pair of models (:meth:`Assembler._change`).

    ``columns`` are the used outputs whose column of ΔK (the change of
    K = I - D_c M on the component's rows) may be nonzero, ``block`` ΔK
    there; ``sources`` those that are nonzero, ``delta_sources`` ΔK at
    them; ``delta_R`` the change of D_c E on those rows.
    """

    old: Pieces
    new: Pieces
    columns: np.ndarray
    block: np.ndarray
    sources: np.ndarray
    delta_sources: np.ndarray
    delta_R: np.ndarray


def _change_of(old: Pieces, new: Pieces, m: int) -> _Change:
    """ΔK and Δ(D_c E) on a component's rows, from the feedthrough entries of
    its new model (added) and its old one (taken away), in that order."""
    p = len(new.used_rows)
    columns = np.union1d(new.loop[1], old.loop[1]).astype(int)
    block, delta_R = np.zeros((p, columns.size)), np.zeros((p, m))
    for pieces, sign in ((new, 1.0), (old, -1.0)):
        local, source, values = pieces.loop
        if values.size:
            np.add.at(block, (local, np.searchsorted(columns, source)), -sign * values)
        local, system_input, values = pieces.fed
        if values.size:
            np.add.at(delta_R, (local, system_input), sign * values)
    nonzero = block.any(axis=0)
    return _Change(old, new, columns, block, columns[nonzero], block[:, nonzero], delta_R)


def _runs(blocks: Sequence[slice], states: int) -> list[slice]:
    """The state ranges before, between and after ``blocks`` (in order) of ``states`` states."""
    bounds = [0] + [bound for block in blocks for bound in (block.start, block.stop)] + [states]
    return [slice(bounds[k], bounds[k + 1]) for k in range(0, len(bounds), 2)]


def _update(
    baseline: _Baseline,
    components: Mapping[str, LinearModel],
    changed: Sequence[int],
    changes: Sequence[_Change],
    interconnection: Interconnection,
    name: str,
) -> LinearModel | None:
    """The system of ``components``: the baseline with the components at
    positions ``changed`` replaced (what each replacement changes in the
    loop: ``changes``); None if the new loop is near singular.

    Each changed component's part of the loop, of B and of C comes from its
    :class:`~fmu_moda.moda.wiring.Pieces`, computed once per model and
    position, and its change of the loop from its :class:`_Change`, once
    per pair of models, so that an update costs a few products of the
    changed rows and columns.
    """
    solved = baseline.solved
    wiring, base = solved.wiring, solved.model
    models = list(components.values())
    new = [change.new for change in changes]
    nx_old, m, n_used = base.A.shape[0], len(interconnection.inputs), wiring.used

    # The loop's rows that change: the used outputs of the changed
    # components, each component's at an offset among them.
    if len(new) == 1:
        rows, offsets = new[0].used_rows, (0,)
    else:
        rows = np.concatenate([pieces.used_rows for pieces in new]).astype(int)
        offsets = np.cumsum([0] + [len(pieces.used_rows) for pieces in new[:-1]])
    p = len(rows)
    delta_K = np.zeros((p, n_used))  # ΔK on those rows
    for change, offset in zip(changes, offsets):
        delta_K[offset : offset + len(change.new.used_rows), change.columns] = change.block
    if len(changes) == 1:
        sources, delta_sources, delta_R = changes[0].sources, changes[0].delta_sources, changes[0].delta_R
    else:
        sources = np.flatnonzero(delta_K.any(axis=0))
        delta_sources, delta_R = delta_K[:, sources], np.concatenate([change.delta_R for change in changes])

    # W = K^-1 E (E selects the changed rows) and G = B_linked W[links];
    # with S = I + ΔK W, K'^-1 E = W S^-1 (push-through identity), so both
    # are multiplied by S^-1 from the right, in one LU solve of S^T.
    right_sides = baseline.right_sides[rows]  # [W^T, G^T]
    W, G = np.ascontiguousarray(right_sides[:, :n_used].T), right_sides[:, n_used:].T
    if p:
        S = np.eye(p) + delta_K @ W
        lu, pivots, info = scipy.linalg.lapack.dgetrf(S)
        if info != 0 or scipy.linalg.lapack.dgecon(lu, np.abs(S).sum(axis=0).max())[0] < 1e-8:
            return None
        solved_rows, info = scipy.linalg.lapack.dgetrs(lu, pivots, right_sides, trans=1)
        W, G = solved_rows[:, :n_used].T, solved_rows[:, n_used:].T
    # ΔK is zero but where the changed components' inputs come from (sources).
    T = delta_sources @ solved.solution[sources]  # ΔK Y: Y' = Y - W' T outside the changed components' states
    T_x, U = T[:, :nx_old], delta_R - T[:, nx_old:]  # and Y'_u = Y_u + W' U

    # The new state layout: the changed components' blocks resized, the
    # others shifted by the change in size of the blocks before them.
    offsets_x = solved.state_offsets
    old_blocks, blocks, shift = [], [], 0
    for j in changed:
        old_block = slice(int(offsets_x[j]), int(offsets_x[j + 1]))
        start = old_block.start + shift
        blocks.append(slice(start, start + models[j].A.shape[0]))
        old_blocks.append(old_block)
        shift = blocks[-1].stop - old_block.stop
    nx = nx_old + shift
    if len(blocks) == 1:  # before and after the one changed block
        (old_block,), (block,) = old_blocks, blocks
        before = (slice(0, old_block.start), slice(0, block.start))
        runs = [before, (slice(old_block.stop, nx_old), slice(block.stop, nx))]
    else:
        runs = list(zip(_runs(old_blocks, nx_old), _runs(blocks, nx)))
    # Y' in a changed component's new state columns is W' times its C at its rows.
    if len(new) == 1:
        C_blocks = [new[0].C_read]
    else:
        C_blocks = []
        for j, pieces, offset in zip(changed, new, offsets):
            C_block = np.zeros((p, models[j].A.shape[0]))
            C_block[offset : offset + len(pieces.used_rows)] = pieces.C_read
            C_blocks.append(C_block)

    def moved_rows(old_matrix: np.ndarray, columns: int) -> np.ndarray:
        """``old_matrix`` with its state rows in the new layout; zero in the
        changed components' blocks."""
        result = np.zeros((nx, columns))
        for old_rows, new_rows in runs:
            result[new_rows] = old_matrix[old_rows]
        return result

    def moved_columns(old_matrix: np.ndarray) -> np.ndarray:
        """``old_matrix`` with its state columns in the new layout."""
        result = np.zeros((old_matrix.shape[0], nx))
        for old_columns, new_columns in runs:
            result[:, new_columns] = old_matrix[:, old_columns]
        return result

    def with_blocks(matrix: np.ndarray, factor: np.ndarray) -> np.ndarray:
        """Add ``factor`` (W' or G at some rows) times each changed component's
        C, in that component's new state columns."""
        for block, C_block in zip(blocks, C_blocks):
            matrix[:, block] += factor @ C_block
        return matrix

    def solution_x(at: np.ndarray) -> np.ndarray:
        """Y'_x at the used rows ``at``, in the new layout."""
        return with_blocks(moved_columns(solved.solution[at, :nx_old] - W[at] @ T_x), W[at])

    G_moved = moved_rows(G, p)
    A = np.zeros((nx, nx))
    for old_rows, new_rows in runs:
        for old_columns, new_columns in runs:
            A[new_rows, new_columns] = base.A[old_rows, old_columns]
    A -= G_moved @ moved_columns(T_x)
    with_blocks(A, G_moved)
    B = moved_rows(base.B + G @ U, m)
    # The changed components' own rows: their A, and B_c over the new solution.
    for j, pieces, block in zip(changed, new, blocks):
        A[block, block] += models[j].A
        drivers = pieces.drivers  # the used outputs that drive this component
        A[block] += pieces.B_linked @ solution_x(drivers)
        B[block] += pieces.B_linked @ (solved.solution[drivers, nx_old:] + W[drivers] @ U)
        if pieces.fed_inputs.size:  # driven by system inputs too
            np.add.at(B[block].T, pieces.fed_inputs, pieces.B_fed.T)  # a view: adds into B
    outputs = wiring.system_output_rows
    C = solution_x(outputs)
    D = base.D + W[outputs] @ U

    states, state_units = list(base.states), list(base.state_units)
    names = list(components)
    for j, old_block in reversed(list(zip(changed, old_blocks))):  # from the last: earlier offsets still hold
        states[old_block] = [f"{names[j]}.{state}" for state in models[j].states]
        state_units[old_block] = models[j].state_units
    return LinearModel.assembled(
        A,
        B,
        C,
        D,
        tuple(states),
        base.inputs,
        base.outputs,
        tuple(state_units),
        base.input_units,
        base.output_units,
        name,
    )
