"""Array kernels of a barrier's law terms for ensembles, generated as numpy source.

The batched right-hand side needs ``(Upsilon, n, n_dot)`` of Eqs. (17), (25) and Remark 3 for
every member and axis at once. This module writes that function from a
:class:`~ubf_verify.methods.definition.BarrierDefinition` with the same pieces as the scalar
kernel of :mod:`ubf_verify.kernels.scalar` (series below :data:`FAST_SWITCH` or an accurate
closed form, closed forms in ``d = 1 - |E|`` above), every branch evaluated on the whole
array and selected with ``numpy.where``; sympy's NumPy printer prints the forms. The accurate
(ulp-level) numpy kernels are :mod:`ubf_verify.kernels.vector`; these trade a few ulps for
fewer array passes, as the scalar kernel does, and are tested equal to them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import sympy
from numpy.typing import NDArray
from sympy.printing.numpy import NumPyPrinter

from .generated import label, load_generated
from .scalar import FAST_SWITCH, k_power_times_fp, n_lines, small_form, upsilon_at_infinity

if TYPE_CHECKING:
    from ..methods.definition import BarrierDefinition

__all__ = [
    "law_terms_array_function",
    "law_terms_array_module_source",
    "law_terms_array_source",
]

ArrayTerms = Callable[..., tuple[NDArray, NDArray, NDArray]]


def _printer() -> NumPyPrinter:
    return NumPyPrinter({"fully_qualified_modules": True})


def _forms(exprs: list[sympy.Expr], names: list[str], indent: str) -> list[str]:
    replacements, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("c_"))
    pr = _printer()
    lines = [f"{indent}{sym} = {pr.doprint(e)}" for sym, e in replacements]
    lines += [f"{indent}{n} = {pr.doprint(e)} + zero" for n, e in zip(names, reduced, strict=True)]
    return lines


def law_terms_array_source(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> str:
    """Source of ``law_terms(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` on broadcast arrays.

    ``k = inf`` is no bound (exact limits); outside the constraint set of a barrier that has
    one every term is evaluated as at ``z = 0`` (the ``outside="zero"`` convention).
    """
    p = definition.p_int
    if p is None:
        raise ValueError("the generated kernels need an integer power p in V = k^p f(E)")
    use_n = derive_n and not definition.g.is_zero
    names = ["fp"] + (["g", "gp"] if use_n else [])
    units = {"fp": definition.fp, "g": definition.g, "gp": definition.gp}
    pr = _printer()
    L = ["def law_terms(z, k, kd, kdd, zd):"]
    L.append("    inf = numpy.isinf(k)")
    L.append("    kf = numpy.where(inf, 1.0, k)")
    if definition.singular:
        L.append("    z = numpy.where(inf | (numpy.abs(z) < kf), z, 0.0)")
    L.append("    zf = numpy.where(inf, 0.0, z)")
    L.append("    zero = numpy.zeros(numpy.broadcast(zf, kf, kd, kdd, zd).shape)")
    L.append("    az = numpy.abs(zf)")
    L.append("    E = zf / kf")
    L.append(f"    small = az < {switch!r} * kf")
    L.append("    with numpy.errstate(all='ignore'):")
    L.append("        x = E * E")
    L.append("        x4 = x * x")
    for name in names:
        L.append(f"        {name}_s = {small_form(units[name], switch, pr)} + zero")
    L.append("        d = numpy.where(small, 0.5, (kf - az) / kf)")
    L += _forms([units[n].plus for n in names], [f"{n}_p" for n in names], " " * 8)
    parity = {n: units[n].parity for n in names}
    if all(parity.values()):
        # even or odd functions: the form at E = -(1 - d) is +-1 times the one at 1 - d
        L.append("        sgn = numpy.where(zf > 0.0, 1.0, -1.0)")
        for name in names:
            other = f"{name}_p" if parity[name] > 0 else f"sgn * {name}_p"
            L.append(f"        {name} = numpy.where(small, {name}_s, {other})")
    else:
        L += _forms([units[n].minus for n in names], [f"{n}_m" for n in names], " " * 8)
        L.append("        pos = zf > 0.0")
        for name in names:
            L.append(f"        {name} = numpy.where(small, {name}_s, numpy.where(pos, {name}_p, "
                     f"{name}_m))")  # fmt: skip
    inf_ups = upsilon_at_infinity(definition) or "numpy.nan"  # no limit: refused by the caller
    L.append(f"    ups = numpy.where(inf, {inf_ups}, {k_power_times_fp(p, 'kf')})")
    L += n_lines("kf", "numpy.where(inf, 0.0, {})") if use_n else []
    L.append("    return ups, n, n_dot" if use_n else "    return ups, zero, zero.copy()")
    return "\n".join(L) + "\n"


def law_terms_array_module_source(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> str:
    """The module :func:`law_terms_array_function` imports: :func:`law_terms_array_source`
    after a header naming the barrier and ``import numpy``."""
    return (
        f'"""Array law terms of the barrier {label(definition.name)}."""\n'
        "# Generated; do not edit.\n\n"
        "import numpy\n\n\n" + law_terms_array_source(definition, derive_n, switch)
    )


@functools.lru_cache(maxsize=64)
def law_terms_array_function(
    definition: BarrierDefinition, derive_n: bool = True, switch: float = FAST_SWITCH
) -> ArrayTerms:
    """The compiled :func:`law_terms_array_source`.

    Raises ``ValueError`` at evaluation where a bound is infinite for a barrier without a
    finite limit at ``k = inf`` (a NaN never leaves it).
    """
    source = law_terms_array_module_source(definition, derive_n, switch)
    inner = load_generated(source, "law_terms").law_terms
    no_limit = definition.Upsilon_inf_coeff is None

    def law_terms(z, k, kd, kdd, zd):
        if no_limit and np.isinf(k).any():
            raise ValueError(definition.inf_reason)
        return inner(z, k, kd, kdd, zd)

    law_terms.source = source  # type: ignore[attr-defined]
    return law_terms
