"""Generated source as importable modules, so numba can compile and cache it across processes.

numba's disk cache is keyed by the source file of a function; code generated at run time
(sympy-printed jets of a case, barrier terms derived from a definition) therefore has to
live in a real file. :func:`load_generated` writes the text once into the cache directory
under a name derived from a hash of the text (and of everything the text relies on, passed
as ``depends``), imports it, and returns the module: the first process compiles, later
processes load the machine code.

The text written is produced by sympy's printer from parsed expression trees and by the
project's own templates, never copied from user input.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import numba
import sympy
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["cache_dir", "expressions_function_source", "load_generated"]

_ENV = "UBF_VERIFY_CACHE_DIR"


def cache_dir() -> Path:
    """Directory of generated kernel modules: ``$UBF_VERIFY_CACHE_DIR``, else the user cache.

    The user cache is ``$XDG_CACHE_HOME/ubf-verify`` (``~/.cache/ubf-verify``); where neither
    can be created, a directory in the system's temporary folder (then each machine user
    compiles once per boot, not once per process).
    """
    env = os.environ.get(_ENV)
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "ubf-verify"
    path = base / "kernels"
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError:
        path = Path(tempfile.gettempdir()) / f"ubf-verify-{os.getuid()}" / "kernels"
        path.mkdir(parents=True, exist_ok=True)
    return path


def _key(source: str, depends: Sequence[str]) -> str:
    h = hashlib.sha256()
    for part in (numba.__version__, sys.version, source, *depends):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:20]


def load_generated(source: str, stem: str, depends: Sequence[str] = ()) -> ModuleType:
    """Import generated ``source`` from a file in :func:`cache_dir` and return the module.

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
    """
    name = f"{stem}_{_key(source, depends)}"
    module_name = f"ubf_verify_generated.{name}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    path = cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        # Atomic: concurrent processes never import a half-written file.
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(source)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - a file path always has one
        raise ImportError(f"cannot import generated module {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def expressions_function_source(
    name: str, arg: sympy.Symbol, exprs: Sequence[sympy.Expr], decorator: str = ""
) -> str:
    """Source of ``def name(arg): ...; return (e_0, ..., e_m)`` after common subexpressions.

    Printed with sympy's Python printer (``math.*`` functions, ``math.inf`` for an absent
    bound), so the function runs on floats as plain Python and compiles with numba.
    """
    printer = PythonCodePrinter({"fully_qualified_modules": True})
    replacements, reduced = sympy.cse(list(exprs), symbols=sympy.numbered_symbols("c_"))
    lines = ([decorator] if decorator else []) + [f"def {name}({arg}):"]
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    values = ", ".join(f"float({printer.doprint(e)})" for e in reduced)
    lines.append(f"    return ({values},)")
    return "\n".join(lines) + "\n"
