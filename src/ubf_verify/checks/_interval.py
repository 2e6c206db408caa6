"""Rigorous enclosures of time functions: a sympy-to-``mpmath.iv`` evaluator and a sup bound.

:func:`interval_function` walks a sympy expression of ``t`` (the grammar of
:mod:`ubf_verify.expressions`) and returns a function that maps an interval of ``t`` to an
interval containing every value of the expression on it. :func:`sup_norm` bounds
``sup_t ||f(t)||_2`` of a vector of such expressions over ``[t0, t1]`` by branch and bound.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Sequence
from typing import Any

import sympy
from mpmath import iv, mp, mpf

from ..expressions import TIME
from ._common import workprec

__all__ = ["UnsupportedExpression", "interval_function", "sup_norm"]

IntervalFn = Callable[[Any], Any]


class UnsupportedExpression(ValueError):
    """The expression uses an operation without an interval extension here."""


def _monotone(f_point: Callable[[Any], Any], increasing: bool = True) -> IntervalFn:
    """Interval extension of a monotone function from its values at the endpoints."""

    def ext(x: Any) -> Any:
        with workprec(iv.prec + 20):
            a, b = f_point(mpf(x.a)), f_point(mpf(x.b))
        lo, hi = (a, b) if increasing else (b, a)
        pad = mpf(2) ** (-iv.prec + 4)
        return iv.mpf([lo - abs(lo) * pad - pad * mpf(2) ** -900, hi + abs(hi) * pad
                       + pad * mpf(2) ** -900])  # fmt: skip

    return ext


def _tanh(x: Any) -> Any:
    return _monotone(mp.tanh)(x)


def _sinh(x: Any) -> Any:
    return _monotone(mp.sinh)(x)


def _cosh(x: Any) -> Any:
    lo, hi = mpf(x.a), mpf(x.b)
    if lo >= 0:
        return _monotone(mp.cosh)(x)
    if hi <= 0:
        return _monotone(mp.cosh, increasing=False)(x)
    top = _monotone(mp.cosh)(iv.mpf([0, max(-lo, hi)]))
    return iv.mpf([1, mpf(top.b)])


def _abs(x: Any) -> Any:
    return abs(x)


_FUNCS: dict[type, IntervalFn] = {
    sympy.sin: iv.sin,
    sympy.cos: iv.cos,
    sympy.tan: iv.tan,
    sympy.exp: iv.exp,
    sympy.log: iv.log,
    sympy.atan: _monotone(mp.atan),
    sympy.sinh: _sinh,
    sympy.cosh: _cosh,
    sympy.tanh: _tanh,
    sympy.Abs: _abs,
}


def _build(expr: sympy.Expr) -> IntervalFn:
    if expr == TIME:
        return lambda t: t
    if expr.is_Number or expr.is_NumberSymbol:
        if expr.is_Rational:
            p, q = int(expr.p), int(expr.q)
            return lambda t: iv.mpf(p) / q
        if expr == sympy.pi:
            return lambda t: iv.pi
        if expr == sympy.E:
            return lambda t: iv.exp(1)
        if expr.is_Float:
            text = str(expr)
            return lambda t: iv.mpf(text)
        raise UnsupportedExpression(f"number {expr}")
    if isinstance(expr, sympy.Add):
        parts = [_build(a) for a in expr.args]
        return lambda t: sum((f(t) for f in parts[1:]), parts[0](t))
    if isinstance(expr, sympy.Mul):
        parts = [_build(a) for a in expr.args]

        def mul(t: Any) -> Any:
            out = parts[0](t)
            for f in parts[1:]:
                out = out * f(t)
            return out

        return mul
    if isinstance(expr, sympy.Pow):
        base = _build(expr.base)
        e = expr.exp
        if e.is_Integer:
            n = int(e)
            if n >= 0:
                return lambda t: base(t) ** n  # iv handles even powers of signed intervals
            return lambda t: 1 / (base(t) ** (-n))
        if e == sympy.Rational(1, 2):
            return lambda t: iv.sqrt(base(t))
        if e == sympy.Rational(-1, 2):
            return lambda t: 1 / iv.sqrt(base(t))
        ex = _build(e)
        return lambda t: iv.exp(ex(t) * iv.log(base(t)))
    func = _FUNCS.get(type(expr))
    if func is not None and len(expr.args) == 1:
        arg = _build(expr.args[0])
        return lambda t: func(arg(t))
    raise UnsupportedExpression(f"no interval extension for {type(expr).__name__} in {expr}")


def interval_function(expr: sympy.Expr) -> IntervalFn:
    """An interval extension of a sympy expression of ``t``.

    Raises
    ------
    UnsupportedExpression
        If an operation has no interval extension here.
    """
    return _build(sympy.sympify(expr))


def sup_norm(
    exprs: Sequence[sympy.Expr],
    t0: float,
    t1: float,
    *,
    rtol: float = 1e-4,
    max_boxes: int = 20000,
    precision: int = 64,
) -> dict[str, Any]:
    """Rigorous upper bound of ``sup_{t in [t0, t1]} ||(f_1(t), ..., f_m(t))||_2``.

    Branch and bound: boxes are refined in order of their upper bound until the largest upper
    bound is within ``rtol`` of the best value found at a box midpoint.

    Returns
    -------
    dict
        ``upper`` (rigorous bound), ``lower`` (attained at ``t_at_lower``), ``boxes``,
        ``converged`` (bool).
    """
    fns = [interval_function(e) for e in exprs]
    with workprec(precision):

        def bound(a: Any, b: Any) -> Any:
            box = iv.mpf([a, b])
            total = mpf(0)
            for f in fns:
                v = f(box)
                m = max(abs(mpf(v.a)), abs(mpf(v.b)))
                total += m * m
            return iv.sqrt(iv.mpf(total)).b

        def point(x: Any) -> Any:
            p = iv.mpf(x)
            total = mpf(0)
            for f in fns:
                v = f(p)
                total += mpf(v.mid) ** 2
            return mp.sqrt(total)

        a0, b0 = mpf(t0), mpf(t1)
        best = point((a0 + b0) / 2)
        best_t = (a0 + b0) / 2
        heap = [(-mpf(bound(a0, b0)), 0, a0, b0)]
        count = 1
        evaluations = 1
        while heap and evaluations < max_boxes:
            neg_up, _, a, b = heap[0]
            if -neg_up <= best * (1 + rtol):
                break
            heapq.heappop(heap)
            m = (a + b) / 2
            for lo, hi in ((a, m), (m, b)):
                evaluations += 1
                c = (lo + hi) / 2
                pv = point(c)
                if pv > best:
                    best, best_t = pv, c
                count += 1
                heapq.heappush(heap, (-mpf(bound(lo, hi)), count, lo, hi))
        upper = max(-h[0] for h in heap) if heap else best
        converged = bool(upper <= best * (1 + rtol))
    return {"upper": float(mp.mpf(upper) * (1 + 2.0**-50)), "lower": float(best),
            "t_at_lower": float(best_t), "boxes": evaluations, "converged": converged,
            "interval": [t0, t1], "rtol": rtol}  # fmt: skip


