"""Named linear state-space models: the data that flows from the FMU layer to
the engine.

A :class:`LinearModel` is plain data: the matrices of

    dx/dt = A x + B u,    y = C x + D u

with the names (and units, where known) of the states, inputs and outputs,
and, where known, the operating point it is linearised about: the matrices
are then of the deviations from it,

    d(x - x0)/dt = A (x - x0) + B (u - u0),    y - y0 = C (x - x0) + D (u - u0).

It converts to :class:`control.StateSpace` with signal names, and serialises
to JSON and to ``.npz``.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

#: The JSON and npz layout written by :meth:`LinearModel.to_json` (and
#: ``fmu-moda linearize --format json|npz``): what it is, and its version.
SCHEMA, SCHEMA_VERSION = "fmu-moda.linear-model", 1


def _matrix(value, rows: int, cols: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        array = np.zeros((rows, cols))
    array = array.reshape(rows, cols) if array.shape != (rows, cols) and array.size == rows * cols else array
    if array.shape != (rows, cols):
        raise ValueError(f"{name} has shape {array.shape}, expected {(rows, cols)}")
    return array


def _vector(value, length: int, name: str) -> np.ndarray | None:
    if value is None:
        return None
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (length,):
        raise ValueError(f"{name} has {array.size} values, expected {length}")
    return array


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linear time-invariant model with named signals.

    Parameters
    ----------
    A, B, C, D : array_like
        State, input, output and feedthrough matrices, of shapes (n, n),
        (n, m), (p, n) and (p, m).
    states, inputs, outputs : sequence of str
        Names of the n states, m inputs and p outputs.
    state_units, input_units, output_units : sequence of str or None, optional
        Units in the same order; ``None`` (or an empty sequence) where unknown.
    name : str, optional
        What the model is of, for messages and reports.
    x0, u0, y0 : array_like or None, optional
        The operating point: the states, inputs and outputs about which the
        model is linearised (n, m and p values); None where it is not known.
        :meth:`to_statespace` gives the model of the deviations from it.

    Examples
    --------
    >>> m = LinearModel([[-1.0]], [[1.0]], [[2.0]], [[0.0]], ["x"], ["u"], ["y"])
    >>> m.to_statespace().dcgain()
    np.float64(2.0)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    state_units: tuple[str | None, ...] = field(default=())
    input_units: tuple[str | None, ...] = field(default=())
    output_units: tuple[str | None, ...] = field(default=())
    name: str = ""
    x0: np.ndarray | None = None
    u0: np.ndarray | None = None
    y0: np.ndarray | None = None

    def __post_init__(self):
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        set_ = object.__setattr__
        set_(self, "states", tuple(self.states))
        set_(self, "inputs", tuple(self.inputs))
        set_(self, "outputs", tuple(self.outputs))
        set_(self, "A", _matrix(self.A, n, n, "A"))
        set_(self, "B", _matrix(self.B, n, m, "B"))
        set_(self, "C", _matrix(self.C, p, n, "C"))
        set_(self, "D", _matrix(self.D, p, m, "D"))
        set_(self, "x0", _vector(self.x0, n, "x0"))
        set_(self, "u0", _vector(self.u0, m, "u0"))
        set_(self, "y0", _vector(self.y0, p, "y0"))
        for label in ("A", "B", "C", "D", "x0", "u0", "y0"):
            matrix = getattr(self, label)
            if matrix is not None and not np.all(np.isfinite(matrix)):
                where = tuple(int(i) for i in np.argwhere(~np.isfinite(matrix))[0])
                raise UserError(
                    f"{self.name or 'a linear model'}: {label}[{','.join(str(i + 1) for i in where)}] is "
                    f"{matrix[where]}; a model's {'matrices' if label in 'ABCD' else 'operating point'} must be "
                    "finite: check the FMU's "
                    "parameters and operating point"
                )
        for units, names, label in (
            (self.state_units, self.states, "state_units"),
            (self.input_units, self.inputs, "input_units"),
            (self.output_units, self.outputs, "output_units"),
        ):
            units = tuple(units) if units else (None,) * len(names)
            if len(units) != len(names):
                raise ValueError(f"{label} has {len(units)} entries for {len(names)} names")
            set_(self, label, units)
        for names, label in ((self.states, "state"), (self.inputs, "input"), (self.outputs, "output")):
            if len(set(names)) != len(names):
                raise ValueError(f"duplicate {label} names in {names}")

    @classmethod
    def assembled(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        D: np.ndarray,
        states: tuple[str, ...],
        inputs: tuple[str, ...],
        outputs: tuple[str, ...],
        state_units: tuple,
        input_units: tuple,
        output_units: tuple,
        name: str = "",
    ) -> LinearModel:
        """A model of float arrays of the right shapes, with tuples of
        distinct names and of their units (one each), as an assembly of
        checked components makes it: only the finiteness of the matrices is
        checked here, by their sum (a NaN or Inf entry makes it non-finite;
        then, or where the sum merely overflows, every check of the
        constructor runs and says which entry it is)."""
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(A.sum() + B.sum() + C.sum() + D.sum())
        if not finite:
            return cls(A, B, C, D, states, inputs, outputs, state_units, input_units, output_units, name)
        model = object.__new__(cls)
        vars(model).update(
            A=A,
            B=B,
            C=C,
            D=D,
            states=states,
            inputs=inputs,
            outputs=outputs,
            state_units=state_units,
            input_units=input_units,
            output_units=output_units,
            name=name,
            x0=None,
            u0=None,
            y0=None,
        )
        return model

    @property
    def shape(self) -> tuple[int, int, int]:
        """(number of states, number of inputs, number of outputs)."""
        return len(self.states), len(self.inputs), len(self.outputs)

    def to_statespace(self):
        """Return a :class:`control.StateSpace` with the signal names set.

        Its signals are the deviations from the operating point
        (:attr:`x0`, :attr:`u0`, :attr:`y0`) where the model has one.
        python-control allows no '.' in a system's name (it separates
        subsystem and signal), so a '.' in :attr:`name` becomes '_'.
        """
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.states) or None,
            inputs=list(self.inputs) or None,
            outputs=list(self.outputs) or None,
            name=self.name.replace(".", "_") or None,
        )

    def to_dict(self) -> dict:
        """Plain JSON-ready data: ``schema`` and ``schema_version``
        (:data:`SCHEMA`, :data:`SCHEMA_VERSION`), then the keys A, B, C, D,
        states, inputs, outputs (and x0, u0, y0 where the operating point is
        known)."""
        data = {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "state_units": list(self.state_units),
            "input_units": list(self.input_units),
            "output_units": list(self.output_units),
        }
        for label in ("x0", "u0", "y0"):
            if getattr(self, label) is not None:
                data[label] = getattr(self, label).tolist()
        return data

    @classmethod
    def from_dict(cls, data: dict, source: str = "linear model") -> LinearModel:
        """Inverse of :meth:`to_dict`; ``source`` names the data in errors.
        Data of earlier versions (``"schema": 1``, before the schema named
        what it is) reads the same."""
        version = data.get("schema_version") if isinstance(data, dict) and data.get("schema") == SCHEMA else None
        if isinstance(version, int) and version > SCHEMA_VERSION:
            raise UserError(
                f"{source}: schema_version {version} is newer than this fmu-moda reads ({SCHEMA_VERSION}); "
                "upgrade fmu-moda"
            )
        try:
            return cls(
                A=data["A"],
                B=data["B"],
                C=data["C"],
                D=data["D"],
                states=data["states"],
                inputs=data["inputs"],
                outputs=data["outputs"],
                state_units=data.get("state_units") or (),
                input_units=data.get("input_units") or (),
                output_units=data.get("output_units") or (),
                name=data.get("name", ""),
                x0=data.get("x0"),
                u0=data.get("u0"),
                y0=data.get("y0"),
            )
        except KeyError as missing:
            raise UserError(f"{source}: key {missing} is missing; write it with 'fmu-moda linearize'") from None
        except (TypeError, ValueError) as problem:
            raise UserError(f"{source}: {problem}") from None

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_json(cls, text: str, source: str = "linear model") -> LinearModel:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as problem:
            raise UserError(f"{source}: not valid JSON ({problem})") from None
        return cls.from_dict(data, source)

    def to_npz_bytes(self) -> bytes:
        """The model as the bytes of an ``.npz`` archive (names as string arrays)."""
        buffer = io.BytesIO()

        def units(values):
            return np.array(["" if u is None else u for u in values], dtype=str)

        point = {label: getattr(self, label) for label in ("x0", "u0", "y0") if getattr(self, label) is not None}
        np.savez(
            buffer,
            A=self.A,
            B=self.B,
            C=self.C,
            D=self.D,
            states=np.array(self.states, dtype=str),
            inputs=np.array(self.inputs, dtype=str),
            outputs=np.array(self.outputs, dtype=str),
            state_units=units(self.state_units),
            input_units=units(self.input_units),
            output_units=units(self.output_units),
            name=np.array(self.name),
            schema=np.array(SCHEMA),
            schema_version=np.array(SCHEMA_VERSION),
            **point,
        )
        return buffer.getvalue()

    @classmethod
    def from_npz(cls, path: str | Path) -> LinearModel:
        with np.load(path, allow_pickle=False) as data:

            def units(key):
                return tuple(u or None for u in data[key].tolist())

            return cls(
                A=data["A"],
                B=data["B"],
                C=data["C"],
                D=data["D"],
                states=data["states"].tolist(),
                inputs=data["inputs"].tolist(),
                outputs=data["outputs"].tolist(),
                state_units=units("state_units"),
                input_units=units("input_units"),
                output_units=units("output_units"),
                name=str(data["name"]),
                **{label: data[label] for label in ("x0", "u0", "y0") if label in data.files},
            )


def format_text(model: LinearModel, digits: int = 6) -> str:
    """The four matrices as labelled tables, for people.

    Examples
    --------
    >>> print(format_text(LinearModel([[-1.0]], [[1.0]], [[2.0]], [[0.0]], ["x"], ["u"], ["y"])))
    states:  x
    inputs:  u
    outputs: y
    <BLANKLINE>
    A (dx/dt by x)
          x
      x  -1
    <BLANKLINE>
    B (dx/dt by u)
         u
      x  1
    <BLANKLINE>
    C (y by x)
         x
      y  2
    <BLANKLINE>
    D (y by u)
         u
      y  0
    """

    def labelled(names, units):
        return ", ".join(f"{n} [{u}]" if u else n for n, u in zip(names, units)) or "(none)"

    def table(title, matrix, rows, columns):
        if not rows or not columns:
            return [f"{title}: empty ({len(rows)} x {len(columns)})"]
        cells = [[f"{value:.{digits}g}" for value in row] for row in np.asarray(matrix)]
        width = max([len(c) for c in columns] + [len(c) for row in cells for c in row]) + 2
        label = max(len(r) for r in rows) + 2
        lines = [title, " " * label + "".join(c.rjust(width) for c in columns)]
        for name, row in zip(rows, cells):
            lines.append(f"  {name}".ljust(label) + "".join(c.rjust(width) for c in row))
        return lines

    lines = [
        f"states:  {labelled(model.states, model.state_units)}",
        f"inputs:  {labelled(model.inputs, model.input_units)}",
        f"outputs: {labelled(model.outputs, model.output_units)}",
        "",
    ]
    for title, matrix, rows, columns in (
        ("A (dx/dt by x)", model.A, model.states, model.states),
        ("B (dx/dt by u)", model.B, model.states, model.inputs),
        ("C (y by x)", model.C, model.outputs, model.states),
        ("D (y by u)", model.D, model.outputs, model.inputs),
    ):
        lines += table(title, matrix, rows, columns) + [""]
    return "\n".join(lines[:-1])
