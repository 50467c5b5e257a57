"""Proof that fmu-moda wrote a file: a keyed digest (HMAC-SHA256).

A manifest listing a folder's files with their SHA-256 proves nothing about
who wrote it: anyone can write one, and then fmu-moda would replace the
folder. Manifests and cache entries therefore carry an HMAC of their content
with a key only fmu-moda's cache folder holds (``<cache>/provenance.key``,
32 random bytes, created with mode 0600 on first use). A signature that does
not verify means fmu-moda did not write it, or wrote it with another cache
folder's key: the folder is refused, the cache entry computed again.

The standard library's :mod:`hmac` and :mod:`secrets` do the cryptography;
this module only keeps the key.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from pathlib import Path

KEY_FILE = "provenance.key"
KEY_BYTES = 32

_keys: dict[str, bytes] = {}


def _key() -> bytes:
    """The key of the current cache folder, created on first use.

    Where the cache folder cannot be written, a key for this process only:
    what it signs then verifies within the run and never after it, which
    refuses more, never less.
    """
    from .cache_folder import cache_root

    root = cache_root()
    known = _keys.get(str(root))
    if known is not None:
        return known
    path = root / KEY_FILE
    key = _read(path)
    if key is None:
        try:
            root.mkdir(parents=True, exist_ok=True)
            descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
            with os.fdopen(descriptor, "wb") as file:
                file.write(secrets.token_bytes(KEY_BYTES))
        except FileExistsError:
            pass  # another process created it first: read theirs
        except OSError:
            pass
        key = _read(path)
    if key is None:
        key = secrets.token_bytes(KEY_BYTES)
    _keys[str(root)] = key
    return key


def _read(path: Path) -> bytes | None:
    """The key in ``path``: a regular file of exactly :data:`KEY_BYTES` bytes, else None."""
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    with os.fdopen(descriptor, "rb") as file:
        data = file.read(KEY_BYTES + 1)
    return data if len(data) == KEY_BYTES else None


def file_digest(path) -> str:
    """The SHA-256 of a file's content in hexadecimal, read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        while chunk := stream.read(2**20):
            digest.update(chunk)
    return digest.hexdigest()


def canonical(value) -> bytes:
    """The bytes a signature covers: JSON with sorted keys, no spaces
    (non-finite floats as Python's json writes them)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":")).encode("utf-8")


def sign(value) -> str:
    """The HMAC-SHA256 of ``value``'s canonical JSON, in hexadecimal."""
    return hmac.new(_key(), canonical(value), hashlib.sha256).hexdigest()


def verify(value, signature) -> bool:
    """Whether ``signature`` is :func:`sign` of ``value`` (in constant time)."""
    if not isinstance(signature, str):
        return False
    try:
        expected = sign(value)
    except (TypeError, ValueError):
        return False
    return hmac.compare_digest(expected, signature)


def write_signed(path, value, schema: str | None = None, schema_version: int = 1) -> None:
    """Write ``{"value": value, "signature": sign(value)}`` as JSON, atomically;
    a document of fmu-moda's outputs starts with its ``schema`` and
    ``schema_version`` (the signature covers the value, which
    :func:`read_signed` returns)."""
    from . import atomic

    tag = {"schema": schema, "schema_version": schema_version} if schema else {}
    atomic.write_text(path, json.dumps({**tag, "value": value, "signature": sign(value)}))


def read_signed(path, limit: int = 16 * 2**20):
    """The value :func:`write_signed` wrote at ``path`` if its signature
    verifies; None if it is missing, larger than ``limit`` bytes, not such a
    file, or not signed with this cache folder's key."""
    try:
        with open(path, "rb") as stream:
            text = stream.read(limit + 1)
        if len(text) > limit:
            return None
        data = json.loads(text)
        value, signature = data["value"], data["signature"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return value if verify(value, signature) else None


def forget() -> None:
    """Forget the keys read (tests that change the cache folder)."""
    _keys.clear()
