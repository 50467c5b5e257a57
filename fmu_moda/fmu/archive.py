"""Safe access to an FMU's files: its zip archive or its unzipped folder.

An FMU comes from elsewhere and is not trusted. Before fmpy sees any of it,
this module checks the archive (zip-slip paths, symbolic links, zip bombs,
corruption) and the ``modelDescription.xml`` (bounded size, no DTD and
therefore no external or recursive entities). fmpy's own extraction and XML
reading do neither, so they are only ever handed a folder or a file that has
passed these checks.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import sys
import warnings
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from lxml import etree

from ..errors import UserError
from ..provenance import file_digest

#: Largest modelDescription.xml (or buildDescription.xml) read, in bytes.
MAX_XML_BYTES = 64 * 2**20
#: Largest binary whose exported functions are looked up, in bytes.
MAX_LIBRARY_BYTES = 256 * 2**20
#: Largest total uncompressed size of an archive, in bytes.
MAX_UNPACKED_BYTES = 4 * 2**30
#: Largest ratio of uncompressed to compressed size of a whole archive ...
MAX_COMPRESSION_RATIO = 200
#: ... once it unpacks to more than this many bytes (small archives of text
#: compress well, and are harmless whatever their ratio).
RATIO_FREE_BYTES = 64 * 2**20

MODEL_DESCRIPTION = "modelDescription.xml"


class FmuWarning(UserWarning):
    """Something about an FMU that the user should know but that did not stop the work."""


_CHUNK = 2**20


def describe(path: str | Path) -> str:
    """How a path is named in messages: as the user gave it."""
    return os.fspath(path)


#: What was read of an archive file, per (kind, device, inode, size, mtime):
#: one run asks for the same FMU's members, model description and digest
#: many times (workflow check, linearisation, SSP, bundle). The file is
#: known by its device and inode, which every path to it shares: one stat,
#: where resolving its path took a stat of every folder on the way (a batch's
#: client asked 700 times, 0.1 s).
_read: dict[tuple, object] = {}
_READ_LIMIT = 1024


def _once(kind: str, path: Path, read, status: os.stat_result | None = None):
    """``read()``, remembered for this file as long as it is unchanged
    (``status``: its ``stat``, where the caller has it)."""
    status = status or path.stat()
    key = (kind, status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns)
    if key not in _read:
        if len(_read) >= _READ_LIMIT:
            _read.pop(next(iter(_read)))
        _read[key] = read()
    return _read[key]


def content_digest(path: str | Path) -> str:
    """SHA-256 of an FMU's content, the key of every cache.

    For an archive this is the hash of its bytes; for a folder, the hash of
    every file's relative path and content, in sorted order.
    """
    path = Path(path)
    try:
        status = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        raise UserError(f"{describe(path)}: no such file or folder") from None
    if stat.S_ISDIR(status.st_mode):
        digest = hashlib.sha256()
        for relative in sorted(_folder_files(path)):
            digest.update(relative.encode("utf-8") + b"\0")
            digest.update(file_digest(path / relative).encode("ascii"))
        return "dir-" + digest.hexdigest()
    if not stat.S_ISREG(status.st_mode):
        raise UserError(f"{describe(path)}: is neither an FMU archive nor an FMU folder")
    return _once("digest", path, lambda: file_digest(path), status)


def listing(path: str | Path) -> list[str]:
    """The relative file names in an FMU (archive or folder), with '/' separators."""
    path = Path(path)
    if path.is_dir():
        return sorted(_folder_files(path))
    return [info.filename for info in checked_members(path) if not info.is_dir()]


#: The FMI function every binary of a version exports, as it appears in the
#: binary's table of symbol names.
_VERSION_SYMBOLS = {"2.0": b"fmi2GetVersion\0", "3.0": b"fmi3GetVersion\0"}
_NAME_BYTES = frozenset(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_")


def library_exports(library: bytes) -> list[str]:
    """The FMI versions whose functions a compiled library exports, read off
    its bytes: loading it would run its code.

    A name counts whole only: a prefixed one (``Model_fmi3GetVersion``, as
    sources compiled for static linking name the functions) is not what a
    shared library is loaded by.
    """
    return [version for version, symbol in _VERSION_SYMBOLS.items() if _has_whole_name(library, symbol)]


def _has_whole_name(library: bytes, name: bytes) -> bool:
    at = library.find(name)
    while at != -1:
        start = at - 1 if library[at - 1 : at] == b"_" else at  # Mach-O's leading underscore
        if start == 0 or library[start - 1] not in _NAME_BYTES:
            return True
        at = library.find(name, at + 1)
    return False


def exported_fmi_versions(path: str | Path, names: list[str]) -> list[str]:
    """The FMI versions that the binaries in an FMU export (see :func:`library_exports`)."""
    path = Path(path)
    found: set[str] = set()
    for name in names:
        if not (name.startswith("binaries/") and name.endswith((".so", ".dll", ".dylib"))):
            continue
        try:
            if path.is_dir():
                member = path / name
                data = member.read_bytes() if member.stat().st_size <= MAX_LIBRARY_BYTES else b""
            else:
                with zipfile.ZipFile(path) as archive:
                    info = archive.getinfo(name)
                    data = archive.read(info) if info.file_size <= MAX_LIBRARY_BYTES else b""
        except (OSError, KeyError, zipfile.BadZipFile, zlib.error):
            continue
        found.update(library_exports(data))
    return sorted(found)


def read_model_description(path: str | Path) -> bytes:
    """The bytes of an FMU's modelDescription.xml, read within the size bound."""
    path = Path(path)
    if path.is_dir():
        return _read_bounded_file(path / MODEL_DESCRIPTION, describe(path))
    path = _existing_file(path)
    return _once("model description", path, lambda: _read_model_description(path))


def _read_model_description(path: Path) -> bytes:
    members = {info.filename: info for info in checked_members(path)}
    info = members.get(MODEL_DESCRIPTION)
    if info is None:
        nested = [name for name in members if name.endswith("/" + MODEL_DESCRIPTION)]
        hint = (
            f" (found {nested[0]}: zip the folder's contents, not the folder)"
            if nested
            else "; an FMU has one at the root of its zip archive"
        )
        raise UserError(f"{describe(path)}: there is no {MODEL_DESCRIPTION} at the root of the archive{hint}")
    if info.file_size > MAX_XML_BYTES:
        raise UserError(
            f"{describe(path)}: {MODEL_DESCRIPTION} is {info.file_size} bytes, more than the "
            f"limit of {MAX_XML_BYTES}; this is not a model description fmu-moda can read"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            return archive.read(info)
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, NotImplementedError) as problem:
        raise UserError(f"{describe(path)}: is a corrupt zip archive ({problem}); export the FMU again") from None


def parse_xml(data: bytes, source: str, name: str = MODEL_DESCRIPTION) -> etree._ElementTree:
    """Parse untrusted XML: no DTD, no entities, no network, bounded size.

    Parameters
    ----------
    data : bytes
        The document.
    source : str
        The FMU it came from, for messages.
    name : str
        The file's name inside the FMU, for messages.

    Returns
    -------
    lxml.etree._ElementTree
    """
    if len(data) > MAX_XML_BYTES:
        raise UserError(f"{source}: {name} is {len(data)} bytes, more than the limit of {MAX_XML_BYTES}")
    if not data.strip():
        raise UserError(f"{source}: {name} is empty; export the FMU again")
    # A model description never needs a DTD. Refusing any DOCTYPE rules out
    # external and recursive entities for every later reader (fmpy included);
    # the parser below resolves none either, whatever the encoding.
    if b"<!DOCTYPE" in data:
        raise _doctype(source, name)
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, dtd_validation=False, huge_tree=False, remove_pis=True
    )
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser))
    except etree.XMLSyntaxError as problem:
        raise UserError(f"{source}: {name} is not well-formed XML ({problem}); export the FMU again") from None
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:
        raise _doctype(source, name)
    return tree


def _doctype(source: str, name: str) -> UserError:
    return UserError(
        f"{source}: {name} declares a DOCTYPE, which FMI does not use; "
        f"fmu-moda refuses it because it could define entities"
    )


def checked_members(path: str | Path) -> list[zipfile.ZipInfo]:
    """The members of an FMU archive, after every safety check.

    Refuses a file that is not a zip archive, an empty or corrupt one, member
    paths that leave the target folder, symbolic links, a name stored twice
    with different content, encrypted members and archives whose
    uncompressed size is out of all proportion to their size (zip bombs). A
    name stored twice with the same content is returned once, with an
    :class:`FmuWarning`.
    """
    path = _existing_file(Path(path))
    members, duplicated = _once("members", path, lambda: _checked_members(path))
    if duplicated:
        # Given at every read, so that every caller that records warnings
        # sees it; named after the caller's own line, so that Python's
        # default filter shows it once however many reads one call makes.
        warnings.warn(duplicated, FmuWarning, stacklevel=_caller_outside_the_package())
    return list(members)


#: The folder of the fmu_moda package, as its modules' code objects name their files.
_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


def _caller_outside_the_package() -> int:
    """The ``stacklevel`` that makes :func:`warnings.warn`, called by the
    caller of this function, name the first line outside fmu_moda that led
    to it (what ``skip_file_prefixes`` does from Python 3.12)."""
    frame, level = sys._getframe(1), 1
    while frame.f_back is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    return level


def _checked_members(path: Path) -> tuple[tuple[zipfile.ZipInfo, ...], str | None]:
    """The members of :func:`checked_members`, and the warning about
    members stored twice, if any."""
    source = describe(path)
    if not zipfile.is_zipfile(path):
        raise UserError(f"{source}: is not a zip archive; an FMU is a zip file with {MODEL_DESCRIPTION} at its root")
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as problem:
        raise UserError(f"{source}: is a corrupt zip archive ({problem}); export the FMU again") from None
    if not members:
        raise UserError(f"{source}: is an empty zip archive; an FMU holds at least {MODEL_DESCRIPTION}")
    seen: dict[str, zipfile.ZipInfo] = {}
    duplicates = []
    total = 0
    for info in members:
        name = info.filename
        if not _is_contained(name):
            raise UserError(
                f"{source}: archive member '{name}' would be written outside the "
                f"FMU's folder; fmu-moda refuses such archives"
            )
        if stat.S_ISLNK(info.external_attr >> 16):
            raise UserError(f"{source}: archive member '{name}' is a symbolic link; fmu-moda refuses FMUs with links")
        if info.flag_bits & 0x1:
            raise UserError(f"{source}: archive member '{name}' is encrypted; FMUs are not")
        total += info.file_size
        if name in seen:
            duplicates.append((seen[name], info))
        else:
            seen[name] = info
    compressed = max(path.stat().st_size, 1)
    if total > MAX_UNPACKED_BYTES or (total > RATIO_FREE_BYTES and total > MAX_COMPRESSION_RATIO * compressed):
        raise UserError(
            f"{source}: unpacks to {total} bytes from {compressed}, out of all proportion "
            f"(a zip bomb?); fmu-moda refuses it"
        )
    return tuple(seen.values()), _check_duplicates(path, duplicates) if duplicates else None


def _check_duplicates(path: Path, duplicates: list[tuple[zipfile.ZipInfo, zipfile.ZipInfo]]) -> str:
    """Accept members stored twice with the same content (some build tools
    write them so), returning the warning to give; refuse any whose copies differ."""
    source = describe(path)
    try:
        with zipfile.ZipFile(path) as archive:
            for first, again in duplicates:
                if _member_digest(archive, first) != _member_digest(archive, again):
                    raise UserError(
                        f"{source}: archive member '{first.filename}' appears twice with different "
                        "content; fmu-moda cannot tell which is meant: export the FMU again"
                    )
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, NotImplementedError, RuntimeError) as problem:
        raise UserError(f"{source}: is a corrupt zip archive ({problem}); export the FMU again") from None
    names = sorted({first.filename for first, _ in duplicates})
    return (
        f"{source}: the archive stores {', '.join(names[:6])}{' …' if len(names) > 6 else ''} twice "
        "with the same content; fmu-moda uses one copy"
    )


def _member_digest(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> str:
    digest = hashlib.sha256()
    with archive.open(info) as member:  # bounded by its declared size, its CRC checked
        while chunk := member.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def extract(path: str | Path, target: str | Path) -> Path:
    """Extract an FMU archive into the empty folder ``target``, safely.

    Every member passes :func:`checked_members` first, and every CRC is checked.

    Returns
    -------
    pathlib.Path
        ``target``.
    """
    path, target = Path(path), Path(target)
    source = describe(path)
    members = checked_members(path)
    root = target.resolve()
    try:
        with zipfile.ZipFile(path) as archive:
            for info in members:
                destination = (root / info.filename).resolve()
                if root != destination and root not in destination.parents:
                    raise UserError(
                        f"{source}: archive member '{info.filename}' would be written "
                        f"outside the FMU's folder; fmu-moda refuses such archives"
                    )
                if info.is_dir():
                    destination.mkdir(parents=True, exist_ok=True)
                    continue
                destination.parent.mkdir(parents=True, exist_ok=True)
                # zipfile yields at most the size a member declares (checked
                # against the bomb limits above) and verifies its CRC.
                with archive.open(info) as member, open(destination, "wb") as out:
                    shutil.copyfileobj(member, out, _CHUNK)
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, NotImplementedError, RuntimeError) as problem:
        raise UserError(f"{source}: is a corrupt zip archive ({problem}); export the FMU again") from None
    return target


def copy_folder(path: str | Path, target: str | Path) -> Path:
    """Copy an unzipped FMU folder into the empty folder ``target``."""
    path, target = Path(path), Path(target)
    for relative in _folder_files(path):
        destination = target / relative
        destination.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path / relative, destination)
    return target


def _is_contained(name: str) -> bool:
    # Zip names use '/', but some Windows tools write '\\': treat both as
    # separators, and refuse absolute paths, drive letters and '..'.
    parts = PurePosixPath(name.replace("\\", "/"))
    if parts.is_absolute() or not parts.parts:
        return False
    if ":" in parts.parts[0]:
        return False
    return ".." not in parts.parts


def _folder_files(folder: Path) -> list[str]:
    if not (folder / MODEL_DESCRIPTION).is_file():
        raise UserError(
            f"{describe(folder)}: is a folder but not an FMU (there is no {MODEL_DESCRIPTION} at "
            "its top level); give an .fmu file or an unzipped FMU folder"
        )
    files = []
    for directory, subdirectories, names in os.walk(folder):
        for name in subdirectories + names:
            full = Path(directory) / name
            if full.is_symlink():
                raise UserError(
                    f"{describe(folder)}: '{full.relative_to(folder).as_posix()}' is a "
                    f"symbolic link; fmu-moda refuses FMUs with links (copy the file in its place)"
                )
        files.extend((Path(directory) / name).relative_to(folder).as_posix() for name in names)
    return files


def _existing_file(path: Path) -> Path:
    if not path.exists():
        raise UserError(f"{describe(path)}: no such file or folder")
    if not path.is_file():
        raise UserError(f"{describe(path)}: is neither an FMU archive nor an FMU folder")
    return path


def _read_bounded_file(path: Path, source: str) -> bytes:
    if not path.is_file():
        raise UserError(
            f"{source}: there is no {MODEL_DESCRIPTION} in this folder; an unzipped FMU has one at its top level"
        )
    size = path.stat().st_size
    if size > MAX_XML_BYTES:
        raise UserError(f"{source}: {path.name} is {size} bytes, more than the limit of {MAX_XML_BYTES}")
    return path.read_bytes()
