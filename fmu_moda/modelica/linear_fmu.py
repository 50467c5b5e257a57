"""A linear FMU of a linear model: FMI 2.0 or 3.0, Model Exchange and Co-Simulation.

    der(x) = A (x - x0) + B (u - u0),    y = y0 + C (x - x0) + D (u - u0),

the states starting at x0 and the inputs at u0, every variable named and
with its unit (:mod:`fmu_moda.modelica.linear_description`). The FMU holds

    modelDescription.xml              its size grows with the states, inputs and outputs only
    resources/linear_model.bin        A, B, C, D in compressed sparse rows, x0, u0, y0 (:func:`resource_bytes`)
    sources/linear_fmi2.c or linear_fmi3.c, sources/linear_model.h    the runtime (``c/``)
    binaries/<platform>/<identifier>  compiled here from those sources by fmpy's build

The runtime reads the matrices at instantiation, from the resource location
the importer passes, and refuses a file that is missing, truncated, damaged
or another model's with an error status and the reason in its log. Its
co-simulation step is the exact solution with the inputs held over the
step, to within rounding (a truncated Taylor series with a stated bound,
see ``c/linear_model.h``).

The binary knows no model: it is compiled once per FMI version and
platform (about a second) and put in every linear FMU since under the
FMU's model identifier (:func:`_binary`). The whole FMU is kept too, under
a hash of its content, so a run whose matrices did not change writes the
FMU built before without building anything. Both are in the cache folder
(:func:`fmu_moda.cache_folder.cache_root`)::

    <cache>/linear-fmus/<content key>.fmu                   a linear FMU
    <cache>/linear-fmus/binaries/<runtime key><extension>   a compiled runtime

each with a signed record of its size and SHA-256 beside it
(:mod:`fmu_moda.cache_entries`): an entry that does not match its record is
built again.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .. import cache_entries, output_paths
from ..cache_folder import cache_root
from ..errors import UserError
from ..moda.linear_model import LinearModel
from ..version import __version__
from . import linear_description
from .fmu_file import build_description, is_exported_fmu, model_identifier_for, zip_files
from .linear_description import Experiment

__all__ = ["Experiment", "LinearFmu", "build_linear_fmu", "resource_bytes"]

#: Progress lines when the caller gives no ``progress`` callback (:mod:`fmu_moda.logs`).
_log = logging.getLogger(__name__)

RUNTIMES = {"2.0": "linear_fmi2.c", "3.0": "linear_fmi3.c"}
HEADER = "linear_model.h"
RESOURCE = "resources/linear_model.bin"

# The resource file's format, as c/linear_model.h reads it.
MAGIC = b"fmu-moda linear\n"
FORMAT = 1
GUID_BYTES = 40
MAX_DIMENSION = 2**24

CACHE_FOLDER = "linear-fmus"


@dataclass(frozen=True)
class LinearFmu:
    """What :func:`build_linear_fmu` wrote.

    Attributes
    ----------
    path : pathlib.Path
    fmi_version : str
    guid : str
        The GUID (FMI 2.0) or instantiation token (FMI 3.0).
    n_states, n_inputs, n_outputs : int
    stored_entries : int
        The entries of A, B, C and D that are not zero (those stored).
    reused : bool
        True where the FMU came whole from the cache.
    compiled : bool
        True where its binary was compiled for it (the first of its kind).
    """

    path: Path
    fmi_version: str
    guid: str
    n_states: int
    n_inputs: int
    n_outputs: int
    stored_entries: int
    reused: bool
    compiled: bool


def build_linear_fmu(
    model: LinearModel,
    output: str | Path,
    fmi_version: str = "2.0",
    experiment: Experiment | None = None,
    progress: Callable[[str], None] | None = None,
) -> LinearFmu:
    """Write the linear FMU of ``model`` to ``output``.

    Parameters
    ----------
    model : LinearModel
        Its ``x0``, ``u0`` and ``y0`` are the operating point (zeros where
        None); its ``name`` names the FMU and its model identifier.
    output : path-like
        The ``.fmu`` to write. A file there is replaced only if fmu-moda
        wrote it (:func:`fmu_moda.modelica.fmu_file.is_exported_fmu`).
    fmi_version : {"2.0", "3.0"}
    experiment : Experiment, optional
        The ``DefaultExperiment``; by default from time 0, with no stop time
        or step.
    progress : callable, optional
        Receives the line said before a binary is compiled; by default this
        module's logger, at INFO (:mod:`fmu_moda.logs`).

    Returns
    -------
    LinearFmu

    Raises
    ------
    UserError
        Where ``output`` may not be written, two variables would share a
        name, or the binary cannot be compiled.

    Examples
    --------
    >>> from fmu_moda.moda.linear_model import LinearModel
    >>> model = LinearModel([[-1.0]], [[1.0]], [[2.0]], [[0.0]], ["x"], ["u"], ["y"], name="lag")
    >>> build_linear_fmu(model, "lag.linear.fmu").guid  # doctest: +SKIP
    '{...}'
    """
    output = Path(output)
    output_paths.check(output, None, is_exported_fmu)  # before the work: never over a file of another's
    data, fields = _fmu_bytes(model, fmi_version, experiment, progress)
    written = output_paths.write_bytes(output, data, None, is_exported_fmu)
    return LinearFmu(written, **fields)


def _fmu_bytes(
    model: LinearModel, fmi_version: str, experiment: Experiment | None, progress: Callable[[str], None] | None
) -> tuple[bytes, dict]:
    """The bytes of the linear FMU of ``model`` (see :func:`build_linear_fmu`),
    and the fields of its :class:`LinearFmu` but the path: from the cache
    folder where it holds them, else built (and kept there)."""
    if fmi_version not in RUNTIMES:
        raise UserError(f"FMI version {fmi_version!r}: a linear FMU is FMI 2.0 or 3.0")
    n, m, p = model.shape
    if max(n, m, p) > MAX_DIMENSION:
        raise UserError(
            f"{model.name or 'the model'}: a linear FMU holds at most {MAX_DIMENSION} states, inputs and outputs"
        )
    experiment = experiment or Experiment()
    x0, u0, y0 = (
        np.zeros(size) if value is None else np.asarray(value, dtype=float)
        for value, size in ((model.x0, n), (model.u0, m), (model.y0, p))
    )
    identifier = model_identifier_for(model.name or "linear_model")
    content = _content_digest(model, x0, u0, y0, fmi_version, identifier, experiment)
    guid = f"{{{content[0:8]}-{content[8:12]}-{content[12:16]}-{content[16:20]}-{content[20:32]}}}"
    platform = _platform(fmi_version)
    entry = cache_root() / CACHE_FOLDER / f"{_digest(content, platform)}.fmu"
    stored = sum(int(np.count_nonzero(matrix)) for matrix in (model.A, model.B, model.C, model.D))
    fields = {"fmi_version": fmi_version, "guid": guid, "n_states": n, "n_inputs": m, "n_outputs": p}
    fields["stored_entries"] = stored
    cached = cache_entries.read(entry)
    if cached is not None:
        return cached, {**fields, "reused": True, "compiled": False}

    runtime = RUNTIMES[fmi_version]
    files = {
        "modelDescription.xml": linear_description.write(
            model, x0, u0, identifier, guid, fmi_version, [runtime], experiment
        ),
        RESOURCE: resource_bytes(model, x0, u0, y0, guid),
        **{f"sources/{name}": _runtime_file(name) for name in (runtime, HEADER)},
    }
    if fmi_version == "3.0":
        files["sources/buildDescription.xml"] = build_description(identifier, [runtime])
    binary, compiled = _binary(fmi_version, progress or _log.info)
    files[f"binaries/{platform}/{identifier}{_extension()}"] = binary
    data = zip_files(files)
    cache_entries.store(entry, data)
    return data, {**fields, "reused": False, "compiled": compiled}


# --------------------------------------------------------------------------- the resource file


def balancing(A: np.ndarray) -> np.ndarray:
    """Powers of 2 ``s`` that balance ``A`` (LAPACK's gebal through
    :func:`scipy.linalg.matrix_balance`, scaling only): the co-simulation
    step's substeps and error bound go by ``|S^-1 A S|_inf``, ``S = diag(s)``,
    which for a model whose states have unlike units is far below
    ``|A|_inf``. Ones where balancing does not lower the norm."""
    n = A.shape[0]
    ones = np.ones(n)
    if n == 0 or not A.any():
        return ones
    from scipy.linalg import matrix_balance

    _, (scale, _) = matrix_balance(A, permute=False, separate=True)
    scale = np.asarray(scale, dtype=float)
    if not (np.all(np.isfinite(scale)) and np.all(scale > 0)) or scaled_norm(A, scale) >= scaled_norm(A, ones):
        return ones
    return scale


def scaled_norm(A: np.ndarray, scale: np.ndarray) -> float:
    """``|S^-1 A S|_inf`` with ``S = diag(scale)``, as the runtime computes it."""
    return float(np.max(np.abs(A) @ scale / scale, initial=0.0))


def resource_bytes(
    model: LinearModel, x0: np.ndarray, u0: np.ndarray, y0: np.ndarray, guid: str, scale: np.ndarray | None = None
) -> bytes:
    """The bytes of ``resources/linear_model.bin``, in the format that
    ``c/linear_model.h`` documents and reads: a header (magic, format,
    dimensions, entries stored, GUID), A, B, C and D in compressed sparse
    rows (the entries that are not zero, columns increasing), x0, u0, y0,
    the balancing scales (:func:`balancing`, unless ``scale`` is given),
    and a CRC-32 of all that; every number little-endian."""
    import scipy.sparse

    n, m, p = model.shape
    matrices = [
        scipy.sparse.csr_array(np.asarray(matrix, dtype=np.float64)) for matrix in (model.A, model.B, model.C, model.D)
    ]
    for matrix in matrices:
        matrix.eliminate_zeros()
        matrix.sort_indices()
    if any(matrix.nnz >= 2**32 for matrix in matrices):
        raise UserError(f"{model.name or 'the model'}: a linear FMU stores fewer than 2^32 entries per matrix")
    token = guid.encode("ascii")
    if len(token) > GUID_BYTES:
        raise ValueError(f"a GUID of {len(token)} bytes; the format holds {GUID_BYTES}")
    parts = [
        MAGIC,
        struct.pack("<8I", FORMAT, n, m, p, *(matrix.nnz for matrix in matrices)),
        token.ljust(GUID_BYTES, b"\0"),
    ]
    for matrix in matrices:
        parts += [
            matrix.indptr.astype("<u4").tobytes(),
            matrix.indices.astype("<u4").tobytes(),
            matrix.data.astype("<f8").tobytes(),
        ]
    scale = balancing(np.asarray(model.A, dtype=float)) if scale is None else scale
    parts += [np.asarray(vector, dtype="<f8").tobytes() for vector in (x0, u0, y0, scale)]
    data = b"".join(parts)
    return data + struct.pack("<I", zlib.crc32(data))


# --------------------------------------------------------------------------- keys and the cache


def _runtime_file(name: str) -> bytes:
    return resources.files("fmu_moda.modelica").joinpath("c", name).read_bytes()


@functools.cache
def _code_digest(*, binary: bool) -> str:
    """A hash of what the FMU is made with: the runtime's C files (all a
    binary is made of) and, for the whole FMU, also this module, the model
    description's and fmu-moda's version."""
    digest = hashlib.sha256(__version__.encode())
    names = sorted({*RUNTIMES.values(), HEADER})
    for name in names:
        digest.update(_runtime_file(name))
    if not binary:
        package = resources.files("fmu_moda.modelica")
        for name in ("linear_fmu.py", "linear_description.py", "fmu_file.py"):
            digest.update(package.joinpath(name).read_bytes())
    return digest.hexdigest()


def _digest(*parts) -> str:
    """SHA-256 of ``parts`` (bytes, or anything as its ``str``), each prefixed by its length."""
    digest = hashlib.sha256()
    for part in parts:
        data = part if isinstance(part, bytes) else str(part).encode("utf-8")
        digest.update(len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()


def _content_digest(model, x0, u0, y0, fmi_version, identifier, experiment) -> str:
    """A hash of everything the FMU is made of but its binary's platform."""
    names = json.dumps(
        [
            model.name,
            model.states,
            model.inputs,
            model.outputs,
            model.state_units,
            model.input_units,
            model.output_units,
        ]
    )
    arrays = [np.ascontiguousarray(a, dtype="<f8") for a in (model.A, model.B, model.C, model.D, x0, u0, y0)]
    return _digest(
        _code_digest(binary=False),
        fmi_version,
        identifier,
        names,
        repr(experiment),
        *(f"{a.shape}".encode() + a.tobytes() for a in arrays),
    )


def _platform(fmi_version: str) -> str:
    import fmpy

    return fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple


def _extension() -> str:
    import fmpy

    return fmpy.sharedLibraryExtension


#: The binaries compiled or read in this process, by runtime key: a process
#: that writes bundles to several cache folders (the tests) compiles each once.
_binaries: dict[str, bytes] = {}


def clear_memory() -> None:
    """Forget the binaries this process holds (the cache folder's stay)."""
    _binaries.clear()


def compiled_name(fmi_version: str) -> str:
    """The model identifier the runtime is compiled under: one per FMI version."""
    return f"fmu_moda_linear_fmi{fmi_version[0]}"


def _binary(fmi_version: str, progress) -> tuple[bytes, bool]:
    """The runtime's binary for ``fmi_version`` on this platform: from this
    process, the cache folder, or compiled by fmpy's build
    (:func:`fmu_moda.fmu.build.build_platform_binary`). Returns it and
    whether it was compiled.

    The runtime knows no model, and its binary no model identifier: it is
    compiled once as :func:`compiled_name` and stored in each FMU under its
    own identifier, the library's file name, which is all an importer
    loads it by. (Two linear FMUs that a loader took for one library would
    still each read their own resources.)
    """
    import fmpy

    platform = _platform(fmi_version)
    build_code = resources.files("fmu_moda.fmu").joinpath("build.py").read_bytes()
    key = _digest(_code_digest(binary=True), build_code, fmi_version, platform, fmpy.__version__)
    if key in _binaries:
        return _binaries[key], False
    entry = cache_root() / CACHE_FOLDER / "binaries" / f"{key}{_extension()}"
    binary = cache_entries.read(entry)
    compiled = binary is None
    if compiled:
        progress(f"compiling the linear FMU's runtime for {platform} (once per cache folder) ...")
        binary = _compile(fmi_version, cache_root() / "logs" / f"linear-fmu-{key}.log")
        cache_entries.store(entry, binary)
    _binaries[key] = binary
    return binary, compiled


def _compile(fmi_version: str, log: Path) -> bytes:
    """Compile the runtime in a scratch FMU of one state, named :func:`compiled_name`."""
    from ..fmu import build

    identifier, runtime = compiled_name(fmi_version), RUNTIMES[fmi_version]
    model = LinearModel([[0.0]], [[0.0]], [[0.0]], [[0.0]], ["x"], ["u"], ["y"], name=identifier)
    zero = np.zeros(1)
    files = {
        "modelDescription.xml": linear_description.write(
            model,
            zero,
            zero,
            identifier,
            "{00000000-0000-0000-0000-000000000000}",
            fmi_version,
            [runtime],
            Experiment(),
        ),
        **{f"sources/{name}": _runtime_file(name) for name in (runtime, HEADER)},
    }
    if fmi_version == "3.0":
        files["sources/buildDescription.xml"] = build_description(identifier, [runtime])
    try:
        return build.compile_sources(files, f"the linear FMU runtime {identifier}", log)
    except UserError as problem:
        raise UserError(
            f"cannot build the linear FMU: {problem}; its C should always compile, so please report "
            "this (or leave the linear FMU out with --no-linear-fmu)"
        ) from None
