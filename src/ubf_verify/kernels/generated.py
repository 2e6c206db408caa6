"""Generated source as real, private files, imported from there and checked before every use.

Every module the toolkit generates (a barrier's scalar and array kernels, a case's compiled
closed loop, its sample and stacked functions) goes through :func:`load_generated`:

- **A real file.** The text is written to ``<cache>/kernels/<stem>_<hash>.py``, named by a
  hash of the text (and of everything it relies on), and the module's code is compiled with
  that path as its file name, so tracebacks, profilers, debuggers and ``inspect`` show its
  lines, and numba's disk cache (keyed by the source file) works across processes.
- **Private.** The folder is :func:`ubf_verify.cache.private_dir` ``("kernels")`` (``0700``,
  this user's, not a symbolic link); where there is none (``UBF_VERIFY_CACHE=off``, or a
  folder that cannot be made private) a fresh ``tempfile.mkdtemp()`` folder of this process,
  never a predictable path in ``/tmp`` that another user could create first. A file is written
  ``0600`` through a temporary name and a rename (:func:`ubf_verify.cache.write_private_file`),
  so a concurrent process never reads half of one.
- **Checked, then compiled from what was checked.** A file is read back only through
  :func:`ubf_verify.cache.read_private_file` (regular file, owned by this user, not open to
  group or others, no-follow, non-blocking) and used only when its bytes are exactly the text
  generated in this process. That comparison is stronger than an HMAC: nothing but the
  expected text is accepted, whoever wrote it. A planted, tampered, truncated, foreign, wider
  than ``0600`` or non-regular file is replaced; the code that runs is compiled from the
  verified bytes, not re-read from the path (no window between check and use, and no
  ``__pycache__/*.pyc`` of Python's import system is ever consulted).
- **numba's own cache.** ``cache=True`` stores a generated function's machine code as pickles
  (``<cache path>/<stem>_<hash>.<function>-<line>.py3X.nbi`` and ``.nbc``, in the kernels
  folder's ``__pycache__`` unless ``NUMBA_CACHE_DIR`` says otherwise), and numba unpickles
  them when it compiles. They are sealed like the derivation cache: :func:`seal_numba_cache`
  (after compiling, and at exit) records the SHA-256 of each of the module's numba files in an
  entry authenticated by the user's HMAC key (:func:`ubf_verify.cache.write_entry`, kind
  ``"kernels"``, name ``<stem>_<hash>.numba``), and :func:`load_generated` removes every numba
  file of the module that is not sealed, before numba can read it. A file that cannot be
  removed turns numba's disk cache off for the module. What is not covered: a process of the
  same user that writes into the folders while a run is going on (it could as well edit the
  toolkit), and numba's cache of the toolkit's own compiled integrators
  (:mod:`ubf_verify.ode`), which numba keeps beside the installed package (or, for an install
  that is not writable, under ``~/.cache/numba``) with the package's own trust.

The text written is produced by sympy's printers from parsed expression trees and by the
project's own templates, never copied from user input.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import importlib.metadata
import json
import os
import re
import shutil
import stat
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from ..cache import (
    cache_key,
    private_dir,
    read_entry,
    read_private_file,
    write_entry,
    write_private_file,
)

__all__ = ["kernels_dir", "load_generated", "seal_numba_cache"]

#: Name of the package the generated modules are registered under in ``sys.modules``.
PACKAGE = "ubf_verify_generated"
_loaded: dict[str, ModuleType] = {}


@functools.cache
def _temporary_dir() -> Path:
    """A fresh private folder of this process (removed at exit)."""
    path = Path(tempfile.mkdtemp(prefix="ubf-verify-kernels-"))
    atexit.register(shutil.rmtree, path, True)
    return path


def kernels_dir() -> Path:
    """Folder of generated modules: ``private_dir("kernels")``, else a private temporary one."""
    folder = private_dir("kernels")
    return folder if folder is not None else _temporary_dir()


@functools.cache
def _versions() -> tuple[str, ...]:
    try:
        numba_version = importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - numba is a dependency
        numba_version = "-"
    return (numba_version, sys.version)


def label(name: str) -> str:
    """``name`` reduced to letters, digits, ``_``, ``.`` and ``-`` (for file names and the
    docstrings of generated modules: nothing of a user's text is written verbatim)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)[:60]


def _key(source: str, depends: Sequence[str]) -> str:
    h = hashlib.sha256()
    for part in (*_versions(), source, *depends):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:20]


def module_name(source: str, stem: str, depends: Sequence[str] = ()) -> str:
    """File stem ``<stem>_<hash>`` of the module :func:`load_generated` makes of ``source``."""
    return f"{stem}_{_key(source, depends)}"


def _place(path: Path, data: bytes) -> bool:
    """Whether ``path`` holds exactly ``data`` as a private file of this user (written if not)."""
    if read_private_file(path, len(data)) == data:
        return True
    if not write_private_file(path, data):
        return False
    return read_private_file(path, len(data)) == data


def load_generated(source: str, stem: str, depends: Sequence[str] = ()) -> ModuleType:
    """Import generated ``source`` from its file in :func:`kernels_dir` and return the module.

    Parameters
    ----------
    source : str
        Module text.
    stem : str
        Readable prefix of the file name (letters, digits, underscores).
    depends : sequence of str
        Texts the compiled code depends on besides ``source`` (for example the source
        of the functions it calls), so that a change in them gives a new file and a
        fresh compilation rather than a stale cached one.

    The module is built once per process; its ``__file__`` is the real file it was compiled
    from (see the module docstring for the checks).
    """
    name = module_name(source, stem, depends)
    qualified = f"{PACKAGE}.{name}"
    if qualified in sys.modules:
        return sys.modules[qualified]
    data = source.encode("utf-8")
    path = kernels_dir() / f"{name}.py"
    if not _place(path, data):
        path = _temporary_dir() / f"{name}.py"
        if not _place(path, data):  # pragma: no cover - a fresh private folder of ours
            raise OSError(f"cannot write the generated module {path}")
    code = compile(data, str(path), "exec", dont_inherit=True)
    module = ModuleType(qualified, f"Generated module {path.name}.")
    module.__file__ = str(path)
    sys.modules[qualified] = module
    try:
        exec(code, module.__dict__)  # noqa: S102 - the verified text generated in this process
    except BaseException:
        del sys.modules[qualified]
        raise
    _loaded[qualified] = module
    _check_numba_cache(module)
    return module


# ---------------------------------------------------------------------------------------
# numba's disk cache of a generated module


def _dispatchers(module: ModuleType) -> list:
    """The module's own numba functions with a disk cache."""
    numba = sys.modules.get("numba")
    if numba is None:
        return []
    from numba.core.dispatcher import Dispatcher

    return [
        v for v in vars(module).values()
        if isinstance(v, Dispatcher) and getattr(v.py_func, "__module__", None) == module.__name__
        and hasattr(getattr(v, "_cache", None), "_cache_path")
    ]  # fmt: skip


def _numba_files(module: ModuleType) -> tuple[list, list[Path]]:
    """``(dispatchers, files)``: the module's cached functions and their numba cache files."""
    dispatchers = _dispatchers(module)
    stem = Path(module.__file__).stem + "."
    files: dict[str, Path] = {}
    for folder in {Path(d._cache._cache_path) for d in dispatchers}:
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            if entry.name.startswith(stem) and entry.name.endswith((".nbi", ".nbc")):
                files[entry.path] = Path(entry.path)
    return dispatchers, sorted(files.values())


def _seal_name(module: ModuleType) -> str:
    return Path(module.__file__).stem + ".numba"


def _disable_disk_cache(dispatchers: list) -> None:
    from numba.core.caching import NullCache

    for d in dispatchers:
        d._cache = NullCache()


def _check_numba_cache(module: ModuleType) -> None:
    """Remove every numba cache file of ``module`` that is not sealed; if one cannot be
    removed (or there is no key to check them with), numba's disk cache is off for it."""
    dispatchers, files = _numba_files(module)
    if not dispatchers:
        return
    if cache_key() is None:
        _disable_disk_cache(dispatchers)
        return
    raw = read_entry("kernels", _seal_name(module))
    try:
        sealed = json.loads(raw) if raw is not None else {}
    except ValueError:
        sealed = {}
    if not isinstance(sealed, dict):
        sealed = {}
    for path in files:
        data = read_private_file(path)
        if data is not None and sealed.get(str(path)) == hashlib.sha256(data).hexdigest():
            continue
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        except OSError:
            _disable_disk_cache(dispatchers)
            return


def seal_numba_cache(module: ModuleType) -> None:
    """Record the numba cache files of a generated ``module`` as this user's (see the module
    docstring); called after compiling and, for every generated module, at exit."""
    dispatchers, files = _numba_files(module)
    if not dispatchers or read_entry("kernels", _seal_name(module)) is None and not files:
        return
    uid = os.getuid()
    sealed: dict[str, str] = {}
    for path in files:
        try:
            info = os.lstat(path)
            if not stat.S_ISREG(info.st_mode) or info.st_uid != uid:
                continue
            if info.st_mode & 0o077:
                os.chmod(path, 0o600)
        except OSError:
            continue
        data = read_private_file(path)
        if data is not None:
            sealed[str(path)] = hashlib.sha256(data).hexdigest()
    write_entry("kernels", _seal_name(module), json.dumps(sealed, sort_keys=True).encode())


@atexit.register
def _seal_all() -> None:
    for module in list(_loaded.values()):
        try:
            seal_numba_cache(module)
        except Exception:  # noqa: BLE001 - a cache is a speed-up: never fail an exit for it
            pass
