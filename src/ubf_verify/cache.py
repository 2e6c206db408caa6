"""Private, authenticated cache entries on disk (the derivation cache and its kin).

A cache is a speed-up, never a source of truth, and never a way into the process: what is
loaded from it must be exactly what this user's own process wrote. So:

- **Private folders.** :func:`private_dir` creates each folder ``0700``; an existing one is
  used only when it is a real folder (not a symbolic link) owned by the user with no access
  for group or others (a folder of the user's own that is wider is narrowed to ``0700``).
- **Private, whole entries.** An entry is written ``0600`` to a temporary name in its folder
  and renamed into place (``os.replace``), so a concurrent process never reads half of one.
- **Authenticated entries.** Each entry carries an HMAC-SHA256 of its kind, name and payload
  under a per-user key (:func:`cache_key`), stored ``0600`` in
  ``$XDG_STATE_HOME/ubf-verify/cache.key`` (``~/.local/state``), *outside* the cache folder.
  An entry is read through a non-blocking, no-follow open, and used only when it is a regular
  file owned by the user, not readable or writable by others, within its size cap, and its
  HMAC verifies; otherwise it is ignored (and rebuilt by the caller), never unpickled. A plain
  hash beside the entry would not do: whoever can plant an entry can write its hash too. The
  HMAC key is what such a person does not have: a cache folder restored from elsewhere (a CI
  cache of another branch, a copied home) brings entries made under another key, which fail.
- **Degrading.** A missing, read-only, foreign or full cache folder turns the cache off for
  the process with one warning on stderr; the work is then done without it.

``UBF_VERIFY_CACHE`` names the cache folder (default ``$XDG_CACHE_HOME/ubf-verify``, else
``~/.cache/ubf-verify``); ``UBF_VERIFY_CACHE=off`` turns it off.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import sys
import tempfile
from pathlib import Path

__all__ = [
    "MAX_ENTRY_BYTES",
    "cache_key",
    "cache_root",
    "private_dir",
    "read_entry",
    "read_private_file",
    "write_entry",
    "write_private_file",
]

#: Largest cache entry read back [bytes].
MAX_ENTRY_BYTES = 64 * 1024 * 1024
_MAGIC = b"ubf-verify cache entry v1\n"
_MAC_HEX = 64
_warned: set[str] = set()
_disabled: set[str] = set()


def _warn(message: str) -> None:
    """One line on stderr, once per process and message."""
    if message not in _warned:
        _warned.add(message)
        print(f"warning: {message}", file=sys.stderr)


def cache_root() -> Path | None:
    """The cache folder (``None``: turned off with ``UBF_VERIFY_CACHE=off``)."""
    root = os.environ.get("UBF_VERIFY_CACHE", "")
    if root.lower() in ("off", "0", "none"):
        return None
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ubf-verify"


def _state_root() -> Path:
    xdg = os.environ.get("XDG_STATE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".local" / "state") / "ubf-verify"


def _private_folder(path: Path) -> str:
    """Why ``path`` is not a private folder of this user ("" when it is one)."""
    try:
        info = os.lstat(path)
    except OSError as exc:
        return f"cannot be examined ({exc.strerror or exc})"
    if stat.S_ISLNK(info.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(info.st_mode):
        return "is not a folder"
    if info.st_uid != os.getuid():
        return f"belongs to another user (uid {info.st_uid})"
    if info.st_mode & 0o077:
        try:
            os.chmod(path, 0o700)
        except OSError as exc:
            return f"is open to other users and cannot be made private ({exc.strerror})"
    return ""


def _make_private_dir(path: Path) -> str:
    """Create ``path`` (and missing parents) ``0700``; why not ("" on success)."""
    missing = []
    probe = path
    while not os.path.lexists(probe) and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    try:
        for folder in reversed(missing):
            os.mkdir(folder, 0o700)
    except FileExistsError:
        pass  # a concurrent process made it: examined below
    except OSError as exc:
        return f"cannot be created ({exc.strerror or exc})"
    return _private_folder(path)


def private_dir(*parts: str) -> Path | None:
    """The private cache folder ``cache_root()/parts...``, or ``None`` (no cache).

    ``None`` comes with one warning when the folder cannot be made or is not private.
    """
    root = cache_root()
    if root is None:
        return None
    path = root.joinpath(*parts)
    key = str(path)
    if key in _disabled:
        return None
    why = _make_private_dir(path)
    if not why:
        for folder in (root, *(root.joinpath(*parts[:i]) for i in range(1, len(parts)))):
            why = _private_folder(folder)
            if why:
                path = folder
                break
    if why:
        _disabled.add(key)
        _warn(f"cache folder {path} {why}; working without a cache")
        return None
    return root.joinpath(*parts)


def cache_key() -> bytes | None:
    """This user's cache key (created on first use), or ``None`` when it cannot be kept."""
    folder = _state_root()
    why = _make_private_dir(folder)
    if why:
        _warn(f"cache key folder {folder} {why}; working without a cache")
        return None
    path = folder / "cache.key"
    raw = _read_private(path, 1024)
    if raw is not None and len(raw) == 64:
        try:
            return bytes.fromhex(raw.decode("ascii"))
        except ValueError:
            pass
    key = secrets.token_bytes(32)
    if not _write_private(path, key.hex().encode("ascii")):
        return None
    # a concurrent first use may have won the rename: use whatever is there now
    raw = _read_private(path, 1024)
    try:
        return bytes.fromhex(raw.decode("ascii")) if raw is not None else None
    except ValueError:
        return None


def _read_private(path: Path, max_bytes: int) -> bytes | None:
    """The bytes of ``path`` if it is a regular file of this user, private, within the cap."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        info = os.fstat(fd)
        if (
            not stat.S_ISREG(info.st_mode)
            or info.st_uid != os.getuid()
            or info.st_mode & 0o077
            or info.st_size > max_bytes
        ):
            return None
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > max_bytes:
                return None
        return b"".join(chunks)
    except OSError:
        return None
    finally:
        os.close(fd)


def read_private_file(
    path: str | os.PathLike[str], max_bytes: int = MAX_ENTRY_BYTES
) -> bytes | None:
    """The bytes of ``path`` if it is a regular file owned by this user, not open to group or
    others, and at most ``max_bytes`` (no-follow, non-blocking open), else ``None``.

    For a cache that checks its content otherwise (a generated module compared with the text
    it should hold): a FIFO, a link or a file planted by another user is never read.
    """
    return _read_private(Path(path), max_bytes)


def _write_private(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` ``0600`` through a temporary name and a rename."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        _disabled.add(str(path.parent))
        _warn(f"cache folder {path.parent} cannot be written ({exc.strerror}); "
              "working without a cache")  # fmt: skip
        return False
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o600)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        _disabled.add(str(path.parent))
        _warn(f"cache folder {path.parent} cannot be written ({exc.strerror}); "
              "working without a cache")  # fmt: skip
        return False
    return True


def write_private_file(path: str | os.PathLike[str], data: bytes) -> bool:
    """Write ``data`` to ``path`` ``0600`` through a temporary name in its folder and a rename
    (a concurrent reader sees the old file or the whole new one, never half of it).

    Returns whether it was written (``False`` with one warning: the folder is then treated as
    having no cache for the rest of the process).
    """
    return _write_private(Path(path), data)


def _mac(key: bytes, kind: str, name: str, payload: bytes) -> bytes:
    h = hmac.new(key, digestmod=hashlib.sha256)
    for part in (kind.encode(), name.encode(), payload):
        h.update(len(part).to_bytes(8, "big"))
        h.update(part)
    return h.hexdigest().encode("ascii")


def write_entry(kind: str, name: str, payload: bytes) -> bool:
    """Store ``payload`` as the entry ``name`` of the cache ``kind`` (a folder name).

    Returns whether it was stored (``False``: no cache, with a warning where it failed).
    """
    folder = private_dir(kind)
    key = cache_key() if folder is not None else None
    if folder is None or key is None:
        return False
    data = _MAGIC + _mac(key, kind, name, payload) + b"\n" + payload
    return _write_private(folder / name, data)


def read_entry(kind: str, name: str, max_bytes: int = MAX_ENTRY_BYTES) -> bytes | None:
    """The payload of the entry ``name`` of the cache ``kind``, or ``None``.

    ``None`` for a missing entry and for any entry that is not a regular private file of this
    user, is larger than ``max_bytes``, or whose HMAC does not verify (tampered, truncated,
    written under another key): the caller rebuilds it.
    """
    folder = private_dir(kind)
    if folder is None:
        return None
    raw = _read_private(folder / name, max_bytes + len(_MAGIC) + _MAC_HEX + 1)
    if raw is None or not raw.startswith(_MAGIC):
        return None
    mac = raw[len(_MAGIC) : len(_MAGIC) + _MAC_HEX]
    payload = raw[len(_MAGIC) + _MAC_HEX + 1 :]
    key = cache_key()
    if key is None or not hmac.compare_digest(mac, _mac(key, kind, name, payload)):
        return None
    return payload
