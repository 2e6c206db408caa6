"""Names of a package that load on first access (PEP 562), for packages whose submodules
import heavy libraries (python-control, numba, SciPy, sympy).

A package lists its public names and the submodule of each, and installs the pair of
module functions this returns::

    __getattr__, __dir__ = lazy_attributes(__name__, {"simulate": ".driver", ...})

A name is imported from its submodule when first asked for and then kept in the package;
any submodule (``package.reference``) is importable as an attribute, as it is after an
eager import.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for the package named ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict
        Public name -> the submodule that defines it, relative (``".driver"``).
    """

    def __getattr__(name: str) -> Any:
        namespace = sys.modules[package].__dict__
        if name in exports:
            value = getattr(importlib.import_module(exports[name], package), name)
            namespace[name] = value
            return value
        try:  # a submodule used as an attribute, e.g. ubf_verify.simulation.reference
            return importlib.import_module(f"{package}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{package}.{name}":
                raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*sys.modules[package].__dict__, *exports})

    return __getattr__, __dir__
