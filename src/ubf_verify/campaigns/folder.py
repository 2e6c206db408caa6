"""The life of a campaign folder: one writer at a time, staged, swapped in whole.

A campaign is written into a staging folder next to its output folder,
``<out>.staging``, and renamed to ``<out>`` only once its summary and report are
written. An interrupted or failed run (an error, Ctrl-C, a kill, a full disk, the
wall-clock limit) therefore leaves ``<out>`` exactly as it was before the run, or
absent, and its finished part files in the staging folder, where ``--resume``
continues. Resuming a finished campaign copies it into a staging folder first, so the
finished folder stays whole until the new one replaces it.

While a campaign writes, it holds ``<out>.lock``: an advisory lock
(:func:`fcntl.flock`) on a file that records the owner's pid and host. A second
campaign on the same folder is refused, naming the owner. The kernel drops the lock
when its process dies however it dies, so a lock file left by a killed run is stale:
it is detected (no process holds the lock) and taken over. Off POSIX (no ``fcntl``)
the lock is a file created exclusively, stale when its pid no longer runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

from ..errors import UserInputError

__all__ = ["folder_lock", "lock_path", "staging_path", "swap_in", "target_path"]

_LOCK_BYTES = 4096


def target_path(out: str | os.PathLike[str]) -> Path:
    """``out`` made absolute and normal (``a/./b/..`` -> ``a``); refuses a root folder."""
    target = Path(os.path.abspath(os.fspath(out)))
    if not target.name:
        raise UserInputError(f"--out {out}: a campaign folder cannot be a root folder")
    return target


def staging_path(out: Path) -> Path:
    """``<out>.staging``, the folder a campaign is written in until it is complete."""
    return out.with_name(out.name + ".staging")


def lock_path(out: Path) -> Path:
    """``<out>.lock``, held while a campaign writes ``<out>`` or its staging folder."""
    return out.with_name(out.name + ".lock")


def _owner(path: Path) -> dict:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return {}
    try:
        data = os.read(fd, _LOCK_BYTES)
    finally:
        os.close(fd)
    try:
        owner = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return {}
    return owner if isinstance(owner, dict) else {}


def _busy(out: Path, path: Path, owner: dict) -> UserInputError:
    who = f"process {owner.get('pid', '?')}"
    if owner.get("host") and owner.get("host") != socket.gethostname():
        who += f" on {owner['host']}"
    return UserInputError(
        f"campaign folder {out} is being written by {who} (lock {path}); wait for it to "
        "finish, or write this campaign to another --out"
    )


def _pid_alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[bool]:
    """Hold ``<out>.lock`` for the block; yields whether a stale lock was taken over.

    Raises
    ------
    UserInputError
        Another process holds the lock (it is named), or the lock cannot be created.
    """
    path = lock_path(out)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserInputError(f"output folder {out} cannot be created: {exc.strerror}") from None
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    stale = False
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
        except OSError as exc:
            raise UserInputError(f"cannot create the lock {path}: {exc.strerror}") from None
        if fcntl is None:  # pragma: no cover - not POSIX
            os.close(fd)
            owner = _owner(path)
            if owner and _pid_alive(owner.get("pid")):
                raise _busy(out, path, owner)
            stale = bool(owner)
            fd = os.open(path, os.O_RDWR | os.O_TRUNC)
            break
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _busy(out, path, _owner(path)) from None
        # The file may have been removed (and another created) between open and flock.
        try:
            same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            stale = os.fstat(fd).st_size > 0  # a previous owner died without removing it
            break
        os.close(fd)
    try:
        record = {"pid": os.getpid(), "host": socket.gethostname()}
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(record).encode())
        yield stale
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def swap_in(stage: Path, out: Path) -> None:
    """Rename the finished ``stage`` to ``out``, replacing what ``out`` held.

    ``out`` is moved aside (``.<name>.old-<pid>``) and removed only after ``stage`` has
    taken its place, so no moment leaves a half-written campaign under ``out``.
    """
    if out.is_dir() and not any(out.iterdir()):
        out.rmdir()
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    try:
        os.replace(stage, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
