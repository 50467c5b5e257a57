"""Compile a source FMU for this platform with fmpy's build tooling.

fmpy's :func:`fmpy.build.build_platform_binary` runs CMake and a C compiler
and writes the library into ``binaries/<platform>`` of an unzipped FMU. It
prints the compiler's output to the process's standard streams; here that
output goes to a build log instead, named in the error when the build fails.

Every build starts in a new build folder, where CMake would find out the
platform and its compilers again (about 0.7 s, half of a small model's
build). What it found in a process's first build is carried to the next
ones, as CMake itself keeps it in a build folder it configures again (see
:class:`_CompilerSetup`).

Sources may prefix the FMI function names (``FMI3_FUNCTION_PREFIX``,
``FMI2_FUNCTION_PREFIX``), as a source FMU does to be linked statically; a
shared library must export the plain names, which fmpy binds. fmpy's build
asks for them on Windows only; here every build does (see :data:`PLAIN_NAMES`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import fmpy

from .. import atomic
from ..errors import UserError
from . import archive
from .description import FmuInterface


def _identifier(interface: FmuInterface) -> str:
    """The model identifier fmu-moda loads: Model Exchange's, else Co-Simulation's."""
    kind = interface.model_exchange or interface.co_simulation
    if kind is None:
        raise UserError(
            f"{interface.source}: declares neither Model Exchange nor Co-Simulation; fmu-moda cannot load it"
        )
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
        with _one_build_at_a_time, _output_to(log), _cmake_on_path():
            _configure_and_build(fmpy_build, folder)
    except FileNotFoundError as missing:
        raise UserError(
            f"{source}: has no binary for {interface.binary_platform}, and compiling its sources "
            f"needs CMake and a C compiler ({missing.filename or missing} not found)"
        ) from None
    except subprocess.CalledProcessError:
        raise UserError(
            f"{source}: compiling its sources for {interface.binary_platform} failed"
            f"{_first_error(log)}; see the build log {log}"
        ) from None
    except UserError:
        raise
    except Exception as problem:
        raise UserError(f"{source}: cannot compile its sources ({' '.join(str(problem).split())})") from None
    library = library_path(folder, interface)
    if not library.is_file():
        raise UserError(f"{source}: compiling its sources did not produce {library.name}; see the build log {log}")
    version = "2.0" if interface.major_version == 2 else "3.0"
    data = library.read_bytes()
    exported = archive.library_exports(data)
    prefixed = f"{_identifier(interface)}_fmi{interface.major_version}GetVersion\0".encode()
    if version not in exported and prefixed in data:
        raise UserError(
            f"{source}: has no binary for {interface.binary_platform}, so fmu-moda compiled its "
            f"sources, but they prefix the FMI {version} function names with "
            f"'{_identifier(interface)}_' whatever the build defines (fmu-moda defines "
            f"{' and '.join(PLAIN_NAMES)}), and a library with prefixed names cannot be loaded; "
            "export the FMU with a binary for this platform"
        )
    if version not in exported:
        said = f"the FMI {' and '.join(exported)} functions" if exported else "no FMI functions"
        raise UserError(
            f"{source}: has no binary for {interface.binary_platform}, so fmu-moda compiled its "
            f"sources, but the library exports {said}, not those of FMI {version} that its "
            "modelDescription.xml declares; the sources do not implement this FMU"
        )
    return library


def compile_sources(files: dict[str, bytes], source: str, log: str | Path) -> bytes:
    """The library compiled from a source FMU made of ``files`` in a scratch folder.

    Parameters
    ----------
    files : dict of str to bytes
        The FMU's files by their path in it: ``modelDescription.xml`` and
        the sources it names under ``sources/``.
    source : str
        What the FMU is, for messages.
    log : path-like
        Where the compiler's output goes.

    Returns
    -------
    bytes
        The compiled library (:func:`build_platform_binary`, whose
        :class:`UserError` it raises).
    """
    from .description import parse_interface

    with atomic.scratch_directory("build-sources") as folder:
        for name, data in files.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(data)
        interface = parse_interface(files[archive.MODEL_DESCRIPTION], source)
        return build_platform_binary(folder, interface, log).read_bytes()


@dataclass(frozen=True)
class _CompilerSetup:
    """What CMake found out about the platform and its compilers in one build
    folder, to seed the next: the platform and compiler files of
    ``CMakeFiles/<CMake version>/`` and the cache entries that make CMake read
    them instead of detecting again.

    fmpy's tooling allows it: it takes cache entries (``cmake_options``) and a
    build folder of the caller's. CMake has no option of its own to share a
    detection between build folders; this is the state it leaves in a folder
    it has configured, which it trusts when it configures that folder again.
    """

    cache: dict[str, str]  # "NAME:TYPE" -> value
    files: dict[str, bytes]  # path relative to the build folder -> content

    #: The cache entries carried: the flag that the platform is known and the
    #: compilers found, which CMake checks against those of the files.
    CARRIED = ("CMAKE_PLATFORM_INFO_INITIALIZED", "CMAKE_C_COMPILER", "CMAKE_CXX_COMPILER")

    @classmethod
    def found_in(cls, build_dir: Path) -> _CompilerSetup | None:
        """The setup of a configured build folder, or None where it has not the expected layout."""
        cache = {}
        try:
            lines = (build_dir / "CMakeCache.txt").read_text(errors="replace").splitlines()
        except OSError:
            return None
        for line in lines:
            name, _, value = line.partition("=")
            if name.partition(":")[0] in cls.CARRIED:
                cache[name] = value
        systems = list((build_dir / "CMakeFiles").glob("*/CMakeSystem.cmake"))
        if len(systems) != 1 or "CMAKE_PLATFORM_INFO_INITIALIZED:INTERNAL" not in cache:
            return None
        files = {
            path.relative_to(build_dir).as_posix(): path.read_bytes()
            for path in [systems[0], *systems[0].parent.glob("CMake*Compiler.cmake")]
        }
        return cls(cache, files)

    def seed(self, build_dir: Path) -> dict[str, str]:
        """Write the files into ``build_dir``; return the cache entries for fmpy."""
        for name, data in self.files.items():
            (build_dir / name).parent.mkdir(parents=True, exist_ok=True)
            (build_dir / name).write_bytes(data)
        return dict(self.cache)


#: The preprocessor definitions of every build, that make the sources export
#: the FMI functions under their plain names: the FMI 3.0 headers' own switch
#: that drops any prefix the sources set, and the one that the Modelica
#: Association's Reference FMUs (and sources written after them) read, in
#: FMI 2.0 as in 3.0, before they set theirs. FMI 2.0 headers have no switch
#: of their own. fmpy's CMake project takes definitions from the FMU's build
#: description only, so they come in a CMake file that the project includes
#: (``CMAKE_PROJECT_INCLUDE``, a cache entry fmpy passes on).
PLAIN_NAMES = ("FMI3_OVERRIDE_FUNCTION_PREFIX", "DISABLE_PREFIX")


def _plain_names(build_dir: Path) -> dict[str, str]:
    """Write the CMake file of :data:`PLAIN_NAMES` into ``build_dir``; return its cache entry for fmpy."""
    include = build_dir / "fmu-moda-definitions.cmake"
    include.write_text(f"add_compile_definitions({' '.join(PLAIN_NAMES)})\n")
    return {"CMAKE_PROJECT_INCLUDE:FILEPATH": include.as_posix()}


#: A build redirects the process's standard streams and sets its PATH: in a
#: process whose threads compile (a Dask worker of several threads), one
#: build at a time.
_one_build_at_a_time = threading.Lock()

#: One setup per environment a build can run in, for this process.
_compiler_setups: dict[tuple, _CompilerSetup] = {}


def _environment() -> tuple:
    """What decides which compilers CMake finds: the cmake run, PATH, and
    the variables CMake and the compilers read."""
    names = {"PATH", "CC", "CXX", "CFLAGS", "CXXFLAGS", "CPPFLAGS", "LDFLAGS"}
    return (
        shutil.which("cmake"),
        *sorted((k, v) for k, v in os.environ.items() if k in names or k.startswith("CMAKE_")),
    )


def _configure_and_build(fmpy_build, folder: Path) -> None:
    """Run fmpy's build in a new build folder, seeded with this process's
    compiler setup when it has one; a seeded build that fails is run again
    from scratch, so that a setup that no longer holds costs time, never a
    build."""
    environment = _environment()
    setup = _compiler_setups.get(environment)
    if setup is not None:
        try:
            with atomic.scratch_directory("build") as build_dir:
                options = {**setup.seed(build_dir), **_plain_names(build_dir)}
                fmpy_build(folder, build_dir=str(build_dir), cmake_options=options)
            return
        except subprocess.CalledProcessError:
            del _compiler_setups[environment]
            os.write(
                1, b"fmu-moda: the build with the compiler setup of an earlier build failed; configuring from scratch\n"
            )  # into the log, where CMake writes
    with atomic.scratch_directory("build") as build_dir:
        fmpy_build(folder, build_dir=str(build_dir), cmake_options=_plain_names(build_dir))
        found = _CompilerSetup.found_in(build_dir)
    if found is not None:
        _compiler_setups[environment] = found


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
