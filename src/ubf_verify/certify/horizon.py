"""The time set a certificate covers, and rigorous bounds of time functions on it.

Theorem 2 is a statement for every ``t >= 0``. A case's signals are sympy expressions of ``t``;
when every one a part of the proof needs is a sum of sinusoids ``sin(a t + b)``,
``cos(a t + b)`` with rational frequencies (and constants), it is periodic with period
``T = 2 pi / gcd(a)``, and a bound over ``[0, T]`` is a bound for every ``t >= 0``. Otherwise
the certificate covers the case's horizon ``[0, t_final]`` only, and says so.

Bounds are interval enclosures (:mod:`ubf_verify.interval`) on a partition of the time set,
refined where the enclosure is widest, so they are rigorous upper (or lower) bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy
from mpmath import iv, mpf

from ..expressions import TIME
from ..interval import interval_function, sup_norm, workprec

__all__ = [
    "Horizon",
    "common_period",
    "horizon_for",
    "inf_bound",
    "sup_abs_bound",
]

#: Largest denominator accepted for a frequency written as a decimal (``0.02 = 1/50``).
MAX_DENOMINATOR = 10**6


@dataclass(frozen=True)
class Horizon:
    """The time set a bound covers.

    Attributes
    ----------
    t0, t1 : float
        The interval bounded [s].
    periodic : bool
        Whether the signals are periodic with period ``t1 - t0`` (then the bound holds for
        every ``t >= 0``).
    period : float or None
        ``T`` [s] when periodic.
    """

    t0: float
    t1: float
    periodic: bool
    period: float | None

    def describe(self) -> str:
        if self.periodic:
            return (f"every t >= 0 (signals periodic with T = {self.period:.6g} s, bounded on "
                    "[0, T])")
        return f"t in [{self.t0:g}, {self.t1:g}] s (the case's horizon; signals not periodic)"

    def as_dict(self) -> dict[str, Any]:
        return {"t0": self.t0, "t1": self.t1, "periodic": self.periodic, "period": self.period,
                "covers": self.describe()}  # fmt: skip


def _frequency(arg: sympy.Expr) -> Fraction | None:
    """``a`` of ``a t + b`` as an exact fraction, ``None`` if ``arg`` is not affine in ``t``."""
    poly = sympy.Poly(sympy.expand(arg), TIME) if arg.has(TIME) else None
    if poly is None:
        return Fraction(0)
    if poly.degree() != 1:
        return None
    a = poly.coeff_monomial(TIME)
    if a.free_symbols:
        return None
    try:
        return Fraction(str(sympy.nsimplify(a, rational=True))).limit_denominator(MAX_DENOMINATOR)
    except (ValueError, TypeError):
        return None


def common_period(exprs: list[sympy.Expr]) -> float | None:
    """The common period ``2 pi / gcd(a)`` of expressions built from ``sin``/``cos(a t + b)``.

    Returns ``None`` when some expression depends on ``t`` otherwise (``t`` outside a
    sinusoid, a non-affine argument). Expressions free of ``t`` are no obstacle; when none
    depends on ``t``, any period works and ``2 pi`` is returned.
    """
    freqs: list[Fraction] = []
    for expr in exprs:
        expr = sympy.sympify(expr)
        if expr == sympy.oo or not expr.has(TIME):
            continue
        trig = [e for e in sympy.preorder_traversal(expr) if isinstance(e, (sympy.sin, sympy.cos))]
        stripped = expr
        for i, e in enumerate(trig):
            stripped = stripped.xreplace({e: sympy.Symbol(f"_s{i}")})
        if stripped.has(TIME):
            return None
        for e in trig:
            a = _frequency(e.args[0])
            if a is None:
                return None
            if a != 0:
                freqs.append(abs(a))
    if not freqs:
        return 2 * math.pi
    num = 0
    den = 1
    for f in freqs:
        num = math.gcd(num, f.numerator)
        den = den * f.denominator // math.gcd(den, f.denominator)
    g = Fraction(num, den)
    return float(2 * math.pi / g)


def horizon_for(exprs: list[sympy.Expr], t_final: float, max_period: float = 1e5) -> Horizon:
    """The set covered by bounds of ``exprs``: one period if periodic, else ``[0, t_final]``.

    ``max_period`` [s] caps the period (a long common period would cost many boxes).
    """
    T = common_period(exprs)
    if T is not None and T <= max_period:
        return Horizon(0.0, T, True, T)
    return Horizon(0.0, float(t_final), False, None)


def sup_abs_bound(expr: sympy.Expr, horizon: Horizon, rtol: float = 1e-3) -> float:
    """Rigorous upper bound of ``sup |expr(t)|`` on the horizon.

    Raises
    ------
    UnsupportedExpression
        When ``expr`` has no interval extension.
    """
    expr = sympy.sympify(expr)
    if not expr.has(TIME):
        value = float(abs(expr))
        return math.nextafter(value, math.inf)
    out = sup_norm([expr], horizon.t0, horizon.t1, rtol=rtol)
    return float(out["upper"])


def inf_bound(
    expr: sympy.Expr, horizon: Horizon, boxes: int = 256, refine: int = 400, precision: int = 64
) -> tuple[float, float]:
    """Rigorous lower bound of ``inf_t expr(t)`` on the horizon, and a time near the minimum.

    ``boxes`` equal boxes are enclosed, then the box with the smallest lower bound is split
    ``refine`` times (branch and bound).

    Returns
    -------
    lower : float
        ``expr(t) >= lower`` for every ``t`` of the horizon.
    t_at : float
        Midpoint of the box with the smallest lower bound [s].
    """
    expr = sympy.sympify(expr)
    if not expr.has(TIME):
        v = float(expr)
        return math.nextafter(v, -math.inf), horizon.t0
    import heapq

    f = interval_function(expr)  # UnsupportedExpression propagates to the caller

    with workprec(precision):
        heap: list[tuple[float, float, float]] = []
        width = (horizon.t1 - horizon.t0) / boxes
        for j in range(boxes):
            a = horizon.t0 + j * width
            b = horizon.t1 if j == boxes - 1 else a + width
            v = f(iv.mpf([a, b]))
            heapq.heappush(heap, (float(mpf(v.a)), a, b))
        for _ in range(refine):
            low, a, b = heapq.heappop(heap)
            m = (a + b) / 2
            for lo, hi in ((a, m), (m, b)):
                v = f(iv.mpf([lo, hi]))
                heapq.heappush(heap, (float(mpf(v.a)), lo, hi))
        low, a, b = heap[0]
    return math.nextafter(low, -math.inf), (a + b) / 2
