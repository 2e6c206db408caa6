"""Generated source for the compiled integrators' callers: sympy expressions to numba text.

The modules are written, checked and imported by :func:`ubf_verify.kernels.generated.load_generated`
(re-exported here): each is a real, private file in the kernel cache named by a hash of its
text, compiled from the verified bytes, so numba's disk cache is reused by later processes
and tracebacks show the generated lines.

The text written is produced by sympy's printer from parsed expression trees and by the
project's own templates, never copied from user input.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy
from sympy.printing.pycode import PythonCodePrinter

from ..kernels.generated import kernels_dir, load_generated, module_name, seal_numba_cache

__all__ = [
    "expressions_function_source",
    "kernels_dir",
    "load_generated",
    "module_name",
    "seal_numba_cache",
]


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
