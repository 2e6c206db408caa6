"""Output files that appear whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write", "write_json", "to_jsonable", "check_output_dir"]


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
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def check_output_dir(path: str | Path) -> Path:
    """Create the output folder before any work, or refuse it with a clear reason.

    Creating it first means a run is never spent on results that cannot be saved;
    files inside it are still written atomically, so a failed run leaves at most
    an empty folder.

    Raises
    ------
    UserInputError
        Naming the folder and why it cannot be used.
    """
    from .errors import UserInputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserInputError(f"output folder {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserInputError(
            f"output folder {path} cannot be created: {exc.strerror or exc}"
        ) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserInputError(f"output folder {path} is not writable")
    return path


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
