"""The derivation cache loads only what this user's own process wrote.

A planted pickle, a tampered or truncated entry, a FIFO, a file open to others or owned by
another user, and an entry written under another key are all ignored (never unpickled) and
rebuilt; a folder that cannot be used degrades to no cache with one warning.
"""

import os
import pickle
import stat
import time

import pytest

from ubf_verify import cache
from ubf_verify.methods import definition

TEXT = "k**2*E**2/2"


class _Payload:
    """Unpickling this writes a marker file: proof that a planted pickle ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture
def cache_dirs(tmp_path, monkeypatch):
    monkeypatch.setenv("UBF_VERIFY_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    monkeypatch.setattr(cache, "_warned", set())
    monkeypatch.setattr(cache, "_disabled", set())
    definition._define.cache_clear()
    yield tmp_path
    definition._define.cache_clear()


def _entry(tmp_path):
    return tmp_path / "cache" / "barriers" / definition._cache_name(TEXT, "q", True)


def _define():
    definition._define.cache_clear()
    return definition.define_barrier(TEXT, name="q")


def test_entries_are_private_and_reloaded(cache_dirs):
    first = _define()
    entry = _entry(cache_dirs)
    assert stat.S_IMODE(entry.stat().st_mode) == 0o600
    assert stat.S_IMODE(entry.parent.stat().st_mode) == 0o700
    key = cache_dirs / "state" / "ubf-verify" / "cache.key"
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert not str(key).startswith(str(cache_dirs / "cache"))
    second = _define()
    assert second is not first and second.V == first.V  # loaded from disk, not derived
    assert not [p for p in entry.parent.iterdir() if p.suffix == ".tmp"]


def test_a_planted_pickle_is_never_unpickled(cache_dirs):
    entry = _entry(cache_dirs)
    marker = cache_dirs / "ran"
    entry.parent.mkdir(parents=True, mode=0o700)
    (cache_dirs / "cache").chmod(0o700)
    # the raw pickle, and the pickle behind a forged header with a wrong MAC
    for planted in (
        pickle.dumps(_Payload(marker)),
        cache._MAGIC + b"0" * 64 + b"\n" + pickle.dumps(_Payload(marker)),
    ):
        entry.write_bytes(planted)
        entry.chmod(0o600)
        defn = _define()
        assert not marker.exists()
        assert defn.text == TEXT
        assert cache.read_entry("barriers", entry.name) is not None  # rebuilt, authentic


def test_a_tampered_or_truncated_entry_is_rebuilt(cache_dirs):
    good = _define()
    entry = _entry(cache_dirs)
    raw = entry.read_bytes()
    forged = pickle.loads(cache.read_entry("barriers", entry.name))
    # the coefficients of f times 5, re-pickled behind the authentic header and MAC
    object.__setattr__(forged.f, "coeffs", tuple(5 * c for c in forged.f.coeffs))
    tampered = raw[: len(cache._MAGIC) + 65] + pickle.dumps(forged)
    for bad in (tampered, raw[: len(raw) // 2]):
        entry.write_bytes(bad)
        assert cache.read_entry("barriers", entry.name) is None
        again = _define()
        assert again.f.coeffs == good.f.coeffs
        assert entry.read_bytes() != bad


def test_an_entry_under_another_key_is_ignored(cache_dirs):
    _define()
    entry = _entry(cache_dirs)
    key = cache_dirs / "state" / "ubf-verify" / "cache.key"
    key.write_text(os.urandom(32).hex())  # a cache restored from another machine or branch
    key.chmod(0o600)
    assert cache.read_entry("barriers", entry.name) is None
    _define()
    assert cache.read_entry("barriers", entry.name) is not None


def test_a_fifo_or_an_open_file_as_entry_is_ignored(cache_dirs):
    _define()
    entry = _entry(cache_dirs)
    entry.chmod(0o644)
    assert cache.read_entry("barriers", entry.name) is None
    entry.unlink()
    os.mkfifo(entry, 0o600)
    start = time.monotonic()
    defn = _define()
    assert time.monotonic() - start < 30 and defn.text == TEXT
    assert stat.S_ISREG(os.lstat(entry).st_mode)  # replaced by a real entry


@pytest.mark.skipif(os.getuid() != 0, reason="changing a file's owner needs root")
def test_an_entry_owned_by_another_user_is_ignored(cache_dirs):
    _define()
    entry = _entry(cache_dirs)
    os.chown(entry, 12345, -1)
    assert cache.read_entry("barriers", entry.name) is None


@pytest.mark.skipif(os.getuid() != 0, reason="changing a folder's owner needs root")
def test_a_foreign_cache_folder_degrades_with_one_warning(cache_dirs, capsys):
    folder = cache_dirs / "cache" / "barriers"
    folder.mkdir(parents=True)
    os.chown(folder, 12345, -1)
    _define()
    _define()
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "another user" in err
    assert not any(folder.iterdir())


def test_a_read_only_cache_folder_degrades_with_one_warning(cache_dirs, monkeypatch, capsys):
    monkeypatch.setenv("UBF_VERIFY_CACHE", "/proc/ubf-verify-cache")
    defn = _define()
    _define()
    assert defn.text == TEXT
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "working without a cache" in err


def test_cache_off_writes_nothing(cache_dirs, monkeypatch):
    monkeypatch.setenv("UBF_VERIFY_CACHE", "off")
    _define()
    assert not (cache_dirs / "cache").exists()


def test_read_private_file_refuses_what_another_could_have_planted(tmp_path):
    path = tmp_path / "module.py"
    path.write_bytes(b"x = 1\n")
    path.chmod(0o600)
    assert cache.read_private_file(path) == b"x = 1\n"
    path.chmod(0o644)
    assert cache.read_private_file(path) is None
    link = tmp_path / "link.py"
    link.symlink_to(path)
    path.chmod(0o600)
    assert cache.read_private_file(link) is None
    fifo = tmp_path / "fifo.py"
    os.mkfifo(fifo, 0o600)
    assert cache.read_private_file(fifo) is None


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_disk_degrades_with_one_warning(cache_dirs, monkeypatch, capsys):
    real_fdopen = os.fdopen

    def full(fd, *args, **kwargs):  # every write of an entry hits ENOSPC
        os.dup2(os.open("/dev/full", os.O_WRONLY), fd)
        return real_fdopen(fd, *args, **kwargs)

    monkeypatch.setattr(cache.os, "fdopen", full)
    assert not cache.write_entry("barriers", "a", b"x")
    assert not cache.write_entry("barriers", "b", b"y")
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "No space left" in err
    assert not [p for p in (cache_dirs / "cache" / "barriers").iterdir()]
