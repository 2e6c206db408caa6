"""Scalar kernels of a barrier's law terms, generated as Python source from its definition.

The fused right-hand side evaluates, per axis and per call, ``(n, n_dot, Upsilon)`` of
Eqs. (17), (25) and Remark 3 on Python floats. This module writes that function's source
from a :class:`~ubf_verify.methods.definition.BarrierDefinition`: the power series of ``f'``,
``g`` and ``g'`` (Horner, :data:`FAST_SWITCH` and enough terms for double precision there)
below the switch, and above it the closed forms in ``d = 1 - |E|`` printed by sympy's Python
code printer after common-subexpression elimination. The source uses only float arithmetic,
``if``/``else`` and the :mod:`math` module, so the same text compiles with numba.

The text is produced by sympy's printer from the parsed expression tree, never from the
user's text, and is imported from its own file in the kernel cache
(:func:`ubf_verify.kernels.generated.load_generated`), so a traceback shows its lines.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import mpmath
import sympy
from sympy.printing.pycode import PythonCodePrinter

from ..symbols import E
from .generated import label, load_generated

if TYPE_CHECKING:
    from ..methods.definition import BarrierDefinition, Univariate

__all__ = [
    "FAST_SWITCH",
    "axis_terms_function",
    "axis_terms_module_source",
    "axis_terms_source",
]


class KernelPrinter(PythonCodePrinter):
    """sympy's Python printer, with every integer or rational beyond ``2**53`` printed as the
    nearest double: numba types an integer literal as int64 and refuses a larger one (a
    barrier ``1e-300*...`` carries ``10**300`` in its closed forms)."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True})

    def _print_Integer(self, expr: sympy.Integer) -> str:
        if abs(int(expr)) > 2**53:
            return repr(float(expr))
        return super()._print_Integer(expr)

    def _print_Rational(self, expr: sympy.Rational) -> str:
        if abs(expr.p) > 2**53 or expr.q > 2**53:
            return repr(float(expr))
        return super()._print_Rational(expr)


#: ``|E|`` below which the generated scalar kernel sums the power series.
FAST_SWITCH: float = 0.15

AxisTerms = Callable[[float, float, float, float, float], tuple[float, float, float]]


def _horner(u: Univariate, var: str, switch: float) -> str:
    """``E^m P(x)`` as Python text (``x = E*E`` or ``E``)."""
    if u.is_zero:
        return "0.0"
    n = u.terms_for(switch)
    coeffs = u.coeffs[:n]
    body = repr(coeffs[-1])
    for c in coeffs[-2::-1]:
        body = f"({body} * {var} + {c!r})"
    if u.valuation == 0:
        return body
    power = "E" if u.valuation == 1 else f"E**{u.valuation}"
    return f"{power} * {body}"


def _closed_form_is_accurate(u: Univariate, switch: float) -> bool:
    """Whether ``u``'s closed form in ``E``, in floats, is within 4 ulps of mpmath below the
    switch (no cancellation there: ``E / (1 - E^2)`` is, ``(1 - E^2) L / E - E`` is not)."""
    if u.is_zero or u.expr.has(sympy.Abs):
        return False
    try:
        f_float = sympy.lambdify(E, u.expr, "math")
        f_mp = sympy.lambdify(E, u.expr, "mpmath")
        for x in (1e-300, 1e-150, 1e-30, 1e-8, 1e-3, 0.05, switch * 0.5, switch * 0.999):
            for s in (1.0, -1.0):
                e = s * x
                got = float(f_float(e))
                with mpmath.workdps(60):
                    ref = f_mp(mpmath.mpf(e))
                if not math.isfinite(got) or ref == 0:
                    return False
                if abs(got - float(ref)) > 4 * math.ulp(abs(float(ref))):
                    return False
    except (ValueError, ZeroDivisionError, OverflowError, TypeError):
        return False
    return True


def small_form(u: Univariate, switch: float, printer) -> str:
    """Text of ``u`` below the switch: its closed form where that is accurate, else its series
    (in ``E``, ``x = E^2`` or ``x4 = E^4``)."""
    if u.is_zero:
        return "0.0"
    if _closed_form_is_accurate(u, switch):
        return printer.doprint(u.expr)
    return _horner(u, {1: "E", 2: "x", 4: "x4"}[u.step], switch)


def upsilon_at_infinity(definition: BarrierDefinition) -> str | None:
    """Text of the exact ``k -> inf`` limit of ``Upsilon`` in ``z`` (``None``: no limit)."""
    p, coeff = definition.p_int, definition.Upsilon_inf_coeff
    if coeff is None:
        return None
    if coeff == 0.0 or p - 1 < 0:
        return "0.0"
    return f"{coeff!r} * z" if p - 1 == 1 else f"{coeff!r} * z**{p - 1}"


def k_power_times_fp(p: int, k: str) -> str:
    """Text of ``Upsilon = k^(p-1) f'`` with the bound named ``k``."""
    return {0: f"fp / {k}", 1: "fp", 2: f"{k} * fp"}.get(p, f"{k}**{p - 1} * fp")


def n_lines(k: str, wrap: str = "{}") -> list[str]:
    """Source lines of ``n = k_dot g`` and ``n_dot = k_ddot g + k_dot g' (z_dot - E k_dot) / k``
    (Remark 3) with the bound named ``k``, each right-hand side put in ``wrap``'s ``{}``."""
    terms = (("n", "kd * g"), ("n_dot", f"kdd * g + kd * gp * (zd - E * kd) / {k}"))
    return [f"    {name} = {wrap.format(text)}" for name, text in terms]


def _branch(forms: list[sympy.Expr], names: list[str], indent: str) -> list[str]:
    printer = KernelPrinter()
    replacements, reduced = sympy.cse(forms, symbols=sympy.numbered_symbols("c_"))
    lines = [f"{indent}{sym} = {printer.doprint(expr)}" for sym, expr in replacements]
    for name, expr in zip(names, reduced, strict=True):
        lines.append(f"{indent}{name} = {printer.doprint(sympy.Float(0) if expr == 0 else expr)}")
    return lines


def axis_terms_source(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> str:
    """Source of ``axis_terms(z, k, kd, kdd, zd) -> (n, n_dot, Upsilon)`` for one axis.

    ``z`` position error, ``k`` selected bound (``inf``: no bound), ``kd``, ``kdd`` its first
    and second time derivatives, ``zd`` the error rate. Outside the constraint set of a
    barrier that has one, every term is evaluated as at ``z = 0`` (the ``outside="zero"``
    convention of the numpy kernels).
    """
    p = definition.p_int
    if p is None:
        raise ValueError("the generated kernels need an integer power p in V = k^p f(E)")
    inf_ups = upsilon_at_infinity(definition)
    use_n = derive_n and not definition.g.is_zero
    lines = ["def axis_terms(z, k, kd, kdd, zd):"]
    lines.append("    if k == math.inf:")
    if inf_ups is None:
        lines.append("        raise ValueError('barrier has no limit at k = inf')")
    else:
        lines.append(f"        return 0.0, 0.0, {inf_ups}")
    lines.append("    az = abs(z)")
    if definition.singular:
        lines.append("    if not az < k:")
        lines.append("        return 0.0, 0.0, 0.0")
    lines.append("    E = z / k")
    fp, g, gp = definition.fp, definition.g, definition.gp
    lines.append(f"    if az < {switch!r} * k:")
    steps = {u.step for u in (fp, g, gp) if not u.is_zero}
    if steps & {2, 4}:
        lines.append("        x = E * E")
    if 4 in steps:
        lines.append("        x4 = x * x")
    printer = KernelPrinter()
    for name, u in (("fp", fp), ("g", g), ("gp", gp)):
        if name != "fp" and not use_n:
            continue
        lines.append(f"        {name} = {small_form(u, switch, printer)}")
    lines.append("    else:")
    lines.append("        d = (k - az) / k")
    names = ["fp"] + (["g", "gp"] if use_n else [])
    lines.append("        if z > 0.0:")
    lines += _branch([getattr(definition, n).plus for n in names], names, " " * 12)
    lines.append("        else:")
    lines += _branch([getattr(definition, n).minus for n in names], names, " " * 12)
    lines.append(f"    ups = {k_power_times_fp(p, 'k')}")
    lines += n_lines("k") if use_n else []
    lines.append("    return n, n_dot, ups" if use_n else "    return 0.0, 0.0, ups")
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=64)
def axis_terms_function(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> AxisTerms:
    """The compiled :func:`axis_terms_source` (a plain Python function)."""
    source = axis_terms_module_source(definition, derive_n, switch)
    fn = load_generated(source, "axis_terms").axis_terms
    fn.source = source  # type: ignore[attr-defined]
    return fn  # type: ignore[return-value]


def axis_terms_module_source(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> str:
    """The module :func:`axis_terms_function` imports: :func:`axis_terms_source` after a
    header naming the barrier and ``import math``."""
    return (
        f'"""Scalar law terms of the barrier {label(definition.name)}."""\n'
        "# Generated; do not edit.\n\n"
        "import math\n\n\n" + axis_terms_source(definition, derive_n, switch)
    )
