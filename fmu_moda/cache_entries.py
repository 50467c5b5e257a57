"""Files kept in the cache folder, each with a signed record of its size and hash.

What fmu-moda builds once and uses again (a linear FMU, a compiled runtime)
is kept as a file beside a record of its name, size and SHA-256
(``<file>.json``), signed with the cache folder's key
(:mod:`fmu_moda.provenance`). An entry is read back only if it is what its
record says; anything else (missing, changed, a link, another's record) is
built again. A cache folder that cannot be written costs the next run time,
never its result.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from . import atomic, provenance

#: The largest entry read back.
MAX_BYTES = 2**31


def _record(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def read(path: str | Path) -> bytes | None:
    """The bytes of the entry at ``path``, if they are those its signed record names; else None."""
    path = Path(path)
    record = provenance.read_signed(_record(path))
    if not isinstance(record, dict) or record.get("name") != path.name:
        return None
    size = record.get("bytes")
    try:
        if not isinstance(size, int) or size > MAX_BYTES or path.is_symlink() or path.stat().st_size != size:
            return None
        with open(path, "rb") as stream:
            data = stream.read(size + 1)
    except OSError:
        return None
    return data if len(data) == size and hashlib.sha256(data).hexdigest() == record.get("sha256") else None


def store(path: str | Path, data: bytes) -> None:
    """Keep ``data`` at ``path`` with its signed record (nothing where the folder cannot be written)."""
    path = Path(path)
    try:
        atomic.write_bytes(path, data)
        record = {"name": path.name, "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        provenance.write_signed(_record(path), record)
    except OSError:
        pass
