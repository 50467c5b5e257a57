"""The front library of the container FMU: the toolbox's runtime without its notices.

fmu-manipulation-toolbox 2.0's runtime logs the same lines at every
instantiation of any container (:data:`NOTICES`): its version and its
schedule as warnings, and as an error the set-up of a Model Exchange solver
that a container of Co-Simulation FMUs never uses. They come before it
reads the container's configuration, so nothing in the container can turn
them off, and an importer shows them as the container's warnings and errors.

The container therefore ships the runtime under another name
(:data:`RUNTIME`, beside it in ``binaries/<platform>/``) and, under its
model identifier, a front library of fmu-moda's own (``c/container_front.c``):
it loads the runtime, passes every FMI call on unchanged, and passes on
every log message but these notices during instantiation, which it turns
into fmi2OK messages when the importer asked for debug logging and leaves
out otherwise. The front is compiled here with fmpy's build, for this
platform only, once per cache folder (:mod:`fmu_moda.cache_entries`); it
needs the POSIX dynamic loader, so a container built on Windows, and the
binaries of other platforms in a container, keep the runtime as the
toolbox ships it.
"""

from __future__ import annotations

import hashlib
import logging
import sys
from collections.abc import Callable
from importlib import resources

from .. import cache_entries
from ..cache_folder import cache_root
from ..errors import UserError
from ..version import __version__

#: What the toolbox's runtime (2.0) logs at every instantiation, as (FMI
#: status, message); ``c/container_front.c`` holds the same list. The default
#: schedule, which fmu-moda builds, logs the third of its schedule lines.
NOTICES = (
    (1, "FMUContainer 'V2.0'"),
    (3, "Solver configure...."),
    (1, "Container use SEQUENTIAL mode."),
    (1, "Container use PARALLEL mode with MONO thread."),
    (1, "Container use PARALLEL mode with MULTI thread"),
)

SOURCE = "container_front.c"
IDENTIFIER = "fmu_moda_container_front"
CACHE_FOLDER = "container-front"

_log = logging.getLogger(__name__)

#: The front compiled or read in this process, by key.
_fronts: dict[str, bytes] = {}


def _extension() -> str:
    import fmpy

    return fmpy.sharedLibraryExtension


def runtime_name() -> str:
    """The runtime's file name in the container (not a C identifier, so no model identifier is it)."""
    return f"container-runtime{_extension()}"


def available() -> bool:
    """Whether a front can be built on this platform (it needs the POSIX dynamic loader)."""
    return sys.platform != "win32"


def _source() -> bytes:
    return resources.files("fmu_moda.bundle").joinpath("c", SOURCE).read_bytes()


def _build_description(guid: str) -> bytes:
    """The model description of the scratch source FMU the front is compiled in."""
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{IDENTIFIER}" guid="{guid}">\n'
        f'  <CoSimulation modelIdentifier="{IDENTIFIER}">\n'
        f'    <SourceFiles><File name="{SOURCE}"/></SourceFiles>\n'
        "  </CoSimulation>\n"
        "  <ModelVariables>\n"
        '    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous">\n'
        "      <Real/>\n"
        "    </ScalarVariable>\n"
        "  </ModelVariables>\n"
        "  <ModelStructure/>\n"
        "</fmiModelDescription>\n"
    ).encode()


def front_library(progress: Callable[[str], None] | None = None) -> bytes:
    """The front library for this platform: from this process, the cache folder, or compiled.

    Parameters
    ----------
    progress : callable, optional
        Receives the line said before the front is compiled (the module's
        logger by default).

    Returns
    -------
    bytes
        The shared library.

    Raises
    ------
    UserError
        If it cannot be compiled (no CMake or C compiler).
    """
    import fmpy

    build_code = resources.files("fmu_moda.fmu").joinpath("build.py").read_bytes()
    key = hashlib.sha256(b"\0".join([__version__.encode(), _source(), build_code, fmpy.platform.encode()]))
    key = key.hexdigest()
    if key in _fronts:
        return _fronts[key]
    entry = cache_root() / CACHE_FOLDER / f"{key}{_extension()}"
    library = cache_entries.read(entry)
    if library is None:
        said = f"compiling the container's front library for {fmpy.platform} (once per cache folder) ..."
        (progress or _log.info)(said)
        library = _compile(cache_root() / "logs" / f"container-front-{key}.log")
        cache_entries.store(entry, library)
    _fronts[key] = library
    return library


def _compile(log) -> bytes:
    from ..fmu import build

    files = {
        "modelDescription.xml": _build_description("{00000000-0000-0000-0000-000000000000}"),
        f"sources/{SOURCE}": _source(),
    }
    try:
        return build.compile_sources(files, "the container's front library", log)
    except UserError as problem:
        raise UserError(
            f"cannot build the container FMU's front library: {problem}; its C should always "
            "compile, so please report this (or leave the container out)"
        ) from None


def put_front(entries: dict[str, bytes], identifier: str, progress: Callable[[str], None] | None = None) -> bool:
    """Put the front in the container's files (path inside the FMU → bytes), in place.

    The runtime the toolbox put under ``identifier`` for this platform moves
    to :func:`runtime_name` beside it, and the front takes its place. Returns
    whether it did (False where the container has no binary for this
    platform, or no front can be built here).
    """
    import fmpy

    library = f"binaries/{fmpy.platform}/{identifier}{_extension()}"
    if not available() or library not in entries:
        return False
    front = front_library(progress)
    entries[f"binaries/{fmpy.platform}/{runtime_name()}"] = entries[library]
    entries[library] = front
    return True
