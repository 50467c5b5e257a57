"""Compile a source FMU for this platform with fmpy's build tooling.

fmpy's :func:`fmpy.build.build_platform_binary` runs CMake and a C compiler
and writes the library into ``binaries/<platform>`` of an unzipped FMU. It
prints the compiler's output to the process's standard streams; here that
output goes to a build log instead, named in the error when the build fails.
"""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import fmpy

from ..errors import UserError
from .. import atomic
from . import archive
from .description import FmuInterface


def _identifier(interface: FmuInterface) -> str:
    """The model identifier fmu-moda loads: Model Exchange's, else Co-Simulation's."""
    kind = interface.model_exchange or interface.co_simulation
    if kind is None:
        raise UserError(f"{interface.source}: declares neither Model Exchange nor Co-Simulation; fmu-moda "
                        "cannot load it")
    return kind.model_identifier


def library_path(folder: str | Path, interface: FmuInterface) -> Path:
    """Where fmpy loads the library of this FMU from (Model Exchange's, else Co-Simulation's)."""
    identifier = _identifier(interface)
    return Path(folder) / "binaries" / interface.binary_platform / (identifier + fmpy.sharedLibraryExtension)


def has_platform_binary(names: list[str], interface: FmuInterface) -> bool:
    """Whether the FMU's files (as listed) hold this platform's library."""
    identifier = _identifier(interface)
    wanted = f"binaries/{interface.binary_platform}/{identifier}{fmpy.sharedLibraryExtension}"
    return wanted in names


def build_platform_binary(folder: str | Path, interface: FmuInterface, log: str | Path) -> Path:
    """Compile the sources in the unzipped FMU ``folder`` for this platform.

    Parameters
    ----------
    folder : path-like
        An unzipped FMU that ships sources (it is modified in place).
    interface : FmuInterface
        Its interface, for the model identifier and messages.
    log : path-like
        Where the compiler's output goes.

    Returns
    -------
    pathlib.Path
        The compiled library.
    """
    from fmpy.build import build_platform_binary as fmpy_build

    folder = Path(folder)
    source = interface.source
    build_description = folder / "sources" / "buildDescription.xml"
    if build_description.is_file():
        # fmpy parses it with lxml's defaults: check it first, as for the model description.
        archive.parse_xml(build_description.read_bytes(), source, "sources/buildDescription.xml")
    log = Path(log)
    log.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic.scratch_directory("build") as build_dir, _output_to(log), _cmake_on_path():
            fmpy_build(folder, build_dir=str(build_dir))
    except FileNotFoundError as missing:
        raise UserError(f"{source}: has no binary for {interface.binary_platform}, and compiling its sources "
                        f"needs CMake and a C compiler ({missing.filename or missing} not found)") from None
    except subprocess.CalledProcessError:
        raise UserError(f"{source}: compiling its sources for {interface.binary_platform} failed"
                        f"{_first_error(log)}; see the build log {log}") from None
    except UserError:
        raise
    except Exception as problem:
        raise UserError(f"{source}: cannot compile its sources ({' '.join(str(problem).split())})") from None
    library = library_path(folder, interface)
    if not library.is_file():
        raise UserError(f"{source}: compiling its sources did not produce {library.name}; see the build log {log}")
    version = "2.0" if interface.major_version == 2 else "3.0"
    exported = archive.library_exports(library.read_bytes())
    if version not in exported:
        said = f"the FMI {' and '.join(exported)} functions" if exported else "no FMI functions"
        raise UserError(f"{source}: has no binary for {interface.binary_platform}, so fmu-moda compiled its "
                        f"sources, but the library exports {said}, not those of FMI {version} that its "
                        "modelDescription.xml declares; the sources do not implement this FMU")
    return library


@contextmanager
def _cmake_on_path():
    """Put the CMake of the ``cmake`` package (a dependency) on PATH for fmpy,
    which runs plain ``cmake``: an environment used without activating it
    (``.venv/bin/fmu-moda``) has it installed but not on PATH."""
    try:
        import cmake
    except ImportError:
        yield
        return
    saved = os.environ.get("PATH")
    os.environ["PATH"] = os.pathsep.join(p for p in (saved, cmake.CMAKE_BIN_DIR) if p)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("PATH", None)
        else:
            os.environ["PATH"] = saved


@contextmanager
def _output_to(log: Path):
    # fmpy runs CMake with the inherited standard streams: point the file
    # descriptors themselves (not just sys.stdout) at the log for the build.
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(log, "wb") as out:
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for descriptor in saved:
                os.close(descriptor)


def _first_error(log: Path) -> str:
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    for line in lines:
        if "error" in line.lower():
            return f" ({line.strip()[:200]})"
    return ""
