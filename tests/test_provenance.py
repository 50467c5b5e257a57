"""Tests of the keyed digests that prove fmu-moda wrote a file."""

import hashlib
import hmac
import json
import os
import stat

import pytest

from fmu_moda import provenance
from fmu_moda.cache_folder import ENVIRONMENT_VARIABLE


@pytest.fixture
def cache_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, str(tmp_path / "cache"))
    provenance.forget()
    yield tmp_path / "cache"
    provenance.forget()


def test_the_key_is_created_once_with_mode_0600_and_kept(cache_folder):
    signature = provenance.sign({"a": 1})
    key_file = cache_folder / provenance.KEY_FILE
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    key = key_file.read_bytes()
    assert len(key) == provenance.KEY_BYTES
    # The signature is the standard HMAC-SHA256 of the canonical JSON with that key.
    assert signature == hmac.new(key, b'{"a":1}', hashlib.sha256).hexdigest()
    provenance.forget()
    assert provenance.sign({"a": 1}) == signature and key_file.read_bytes() == key


def test_a_signature_verifies_only_its_own_content(cache_folder):
    value = {"files": {"deduction.json": {"bytes": 2, "sha256": "ab"}}, "schema_version": 1}
    signature = provenance.sign(value)
    assert provenance.verify(value, signature)
    assert provenance.verify(dict(reversed(list(value.items()))), signature)  # key order is not content
    assert not provenance.verify({**value, "schema_version": 2}, signature)
    assert not provenance.verify(value, signature[:-1] + ("0" if signature[-1] != "0" else "1"))
    assert not provenance.verify(value, None) and not provenance.verify(value, 12)


def test_a_key_file_that_is_not_a_key_is_not_used(cache_folder):
    cache_folder.mkdir(parents=True)
    (cache_folder / provenance.KEY_FILE).write_bytes(b"short")
    first = provenance.sign({"a": 1})
    provenance.forget()
    # A process-only key each time: what one run signed does not verify in the next.
    assert provenance.sign({"a": 1}) != first


def test_a_symbolic_link_as_the_key_file_is_not_followed(cache_folder, tmp_path):
    cache_folder.mkdir(parents=True)
    planted = tmp_path / "planted"
    planted.write_bytes(b"k" * provenance.KEY_BYTES)
    os.symlink(planted, cache_folder / provenance.KEY_FILE)
    signature = provenance.sign({"a": 1})
    assert signature != hmac.new(b"k" * provenance.KEY_BYTES, b'{"a":1}', hashlib.sha256).hexdigest()


def test_a_signed_file_reads_back_only_as_written(cache_folder, tmp_path):
    path = tmp_path / "seal.json"
    provenance.write_signed(path, {"a.txt": "ab12"})
    assert provenance.read_signed(path) == {"a.txt": "ab12"}
    data = path.read_text().replace("ab12", "ab13")
    path.write_text(data)
    assert provenance.read_signed(path) is None  # the value changed, its signature did not
    path.write_text("not json")
    assert provenance.read_signed(path) is None and provenance.read_signed(tmp_path / "absent") is None
    provenance.write_signed(path, "x" * 100)
    assert provenance.read_signed(path, limit=50) is None


def test_a_signed_file_may_say_what_it_is_and_reads_the_same_either_way(cache_folder, tmp_path):
    tagged, plain = tmp_path / "tagged.json", tmp_path / "plain.json"
    provenance.write_signed(tagged, {"a.txt": "ab12"}, "fmu-moda.study-manifest")
    provenance.write_signed(plain, {"a.txt": "ab12"})
    data = json.loads(tagged.read_text())
    assert (data["schema"], data["schema_version"]) == ("fmu-moda.study-manifest", 1)
    assert "schema" not in json.loads(plain.read_text())
    assert provenance.read_signed(tagged) == provenance.read_signed(plain) == {"a.txt": "ab12"}
