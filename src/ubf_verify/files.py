"""Outputs that appear whole or not at all: single files and whole output folders.

:func:`atomic_write` writes one file through a temporary file and a rename.
:func:`staged_output` is the one mechanism every command that writes a folder uses: the run
writes into a fresh staging folder next to the output folder, and only when it completed are
the staged entries swapped in, so an interrupted or failed run leaves the previous results
intact, never a mixture of two runs. :func:`check_output_dir` refuses an unusable folder
before any work without creating anything.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write", "write_json", "to_jsonable", "check_output_dir", "staged_output"]


def atomic_write(path: str | Path, writer: Callable[[IO], None], *, binary: bool = False) -> Path:
    """Write a file through ``writer(handle)`` into a temporary file, then rename it.

    A failure while writing leaves no partial file behind: the temporary file is
    removed and ``path`` keeps its previous content (or stays absent).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        mode = "wb" if binary else "w"
        kwargs = {} if binary else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, mode, **kwargs) as fh:
            writer(fh)
        # mkstemp creates the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def check_output_dir(path: str | Path) -> Path:
    """Refuse an output folder that cannot be written, before any work; create nothing.

    The folder may exist (a directory) or not; then its nearest existing parent must be a
    writable directory. Nothing is created, so a rejected command leaves no folder behind.

    Raises
    ------
    UserInputError
        Naming the folder and why it cannot be used.
    """
    from .errors import UserInputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserInputError(f"output folder {path} exists and is not a folder")
    probe = path if path.exists() else path.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise UserInputError(f"output folder {path} cannot be created: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UserInputError(f"output folder {path} cannot be written: {probe} is not writable")
    if path.exists() and not os.access(path.parent, os.W_OK | os.X_OK):
        raise UserInputError(
            f"output folder {path} cannot be replaced: {path.parent} is not writable"
        )
    return path


@contextlib.contextmanager
def staged_output(path: str | Path) -> Iterator[Path]:
    """A fresh staging folder whose entries replace those of ``path`` when the block ends.

    The block writes every output into the yielded folder (created next to ``path``, on
    the same file system). When it ends normally, the staged folder takes the place of
    ``path`` by renames; entries of ``path`` the run did not write (another command's
    outputs, such as ``reports/paper`` inside ``reports``) are carried over. When the block
    raises (a failed run, Ctrl-C), the staging folder is removed and ``path`` is untouched;
    folders created for it are removed again.

    Yields
    ------
    Path
        The staging folder.
    """
    path = Path(path)
    check_output_dir(path)
    parent = path.parent
    created: list[Path] = []
    probe = parent
    while not probe.exists():
        created.append(probe)
        probe = probe.parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.staging-", dir=parent))
    try:
        os.chmod(staging, 0o777 & ~_umask())
        yield staging
        _publish(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        for folder in created:  # innermost first
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _publish(staging: Path, path: Path) -> None:
    """Swap ``staging`` in for ``path``, keeping the entries of ``path`` it does not hold."""
    if not path.exists():
        os.rename(staging, path)
        return
    written = set(os.listdir(staging))
    for entry in os.listdir(path):
        if entry not in written:
            os.rename(path / entry, staging / entry)
    old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
    os.rmdir(old)
    os.rename(path, old)
    try:
        os.rename(staging, path)
    except BaseException:
        os.rename(old, path)
        raise
    shutil.rmtree(old, ignore_errors=True)


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars and arrays to plain JSON data; non-finite floats become None."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if np.isfinite(v) else None
    return value


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; NaN and inf are never written."""
    text = json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(text))
