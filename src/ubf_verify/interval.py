"""Rigorous enclosures of time functions: a sympy-to-``mpmath.iv`` evaluator, a sup bound and
certificates of finiteness and positivity on a horizon.

:func:`interval_function` walks a sympy expression of ``t`` (the grammar of
:mod:`ubf_verify.expressions`) and returns a function that maps an interval of ``t`` to an
interval containing every value of the expression on it. :func:`sup_norm` bounds
``sup_t ||f(t)||_2`` of a vector of such expressions over ``[t0, t1]`` by branch and bound.
:func:`certify` proves by bisection that one expression is finite, bounded in magnitude and
(optionally) above a floor on ``[t0, t1]``, or finds a time where it is not.

The module sits below the case validation and the claim checks, which both use it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import sympy
from mpmath import iv, mp, mpf

from .expressions import TIME

__all__ = [
    "UnsupportedExpression",
    "Certificate",
    "certify",
    "interval_function",
    "sup_norm",
    "workprec",
]


@contextlib.contextmanager
def workprec(bits: int) -> Iterator[None]:
    """Set the precision of both :data:`mpmath.mp` and :data:`mpmath.iv` to ``bits``."""
    old_iv, old_mp = iv.prec, mp.prec
    iv.prec = mp.prec = int(bits)
    try:
        yield
    finally:
        iv.prec, mp.prec = old_iv, old_mp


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


def _sign(x: Any) -> Any:
    lo, hi = mpf(x.a), mpf(x.b)
    return iv.mpf([int(mp.sign(lo)), int(mp.sign(hi))])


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
    sympy.sign: _sign,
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




@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify` for one expression on ``[t0, t1]``.

    Attributes
    ----------
    status : {"proven", "refuted", "inconclusive"}
        ``proven``: every value on the horizon is finite, within ``limit`` in magnitude and
        above ``floor``; ``refuted``: at ``t`` the value (``value``, ``None`` when it is not
        a real number) is not; ``inconclusive``: neither was shown within the budget.
    t : float or None
        Time of the failure [s] (``refuted``).
    value : float or None
        Value at ``t`` (``refuted``; ``None`` for no real value, ``inf`` for overflow).
    interval : tuple of float
        The smallest box examined that contains ``t`` (``refuted``), or the span of the
        boxes left unproven (``inconclusive``); the whole horizon when ``proven``.
    reason : str
        What fails there: ``"not real"``, ``"not finite"``, ``"too large"`` or
        ``"below floor"`` (empty when ``proven``).
    boxes : int
        Interval evaluations spent.
    """

    status: Literal["proven", "refuted", "inconclusive"]
    t: float | None
    value: float | None
    interval: tuple[float, float]
    reason: str
    boxes: int


def _enclosure(f: IntervalFn, a: float, b: float) -> tuple[Any, Any] | None:
    """Endpoints of ``f([a, b])``, ``None`` where the interval extension has no real value."""
    try:
        v = f(iv.mpf([a, b]))
    except (ValueError, ZeroDivisionError, ArithmeticError):
        return None
    return mpf(v.a), mpf(v.b)


def _box_reason(ends: tuple[Any, Any] | None, limit: float, floor: float | None) -> str:
    """Why an enclosure does not prove the box ("" when it does)."""
    if ends is None:
        return "not real"
    lo, hi = ends
    if not (mp.isfinite(lo) and mp.isfinite(hi)):
        return "not finite"
    if max(abs(lo), abs(hi)) > limit:
        return "too large"
    if floor is not None and lo < floor:
        return "below floor"
    return ""


def certify(
    expr: sympy.Expr,
    t0: float,
    t1: float,
    *,
    limit: float,
    floor: float | None = None,
    max_boxes: int = 4000,
    max_work: int = 400_000,
) -> Certificate:
    """Prove ``f`` finite, ``|f| <= limit`` and (optionally) ``f >= floor`` on ``[t0, t1]``.

    Bisection, depth first from ``t0``: a box is proven when the interval enclosure of
    ``f`` on it satisfies the conditions; otherwise the value at its midpoint is enclosed,
    and a midpoint that fails them refutes the claim (an exact counterexample, up to the
    53-bit enclosure of one point); otherwise the box is split. Boxes narrower than
    ``1e-12 (1 + |t|)`` or beyond ``max_boxes`` evaluations stay unproven.

    Parameters
    ----------
    expr : sympy.Expr
        Expression in :data:`~ubf_verify.expressions.TIME`.
    t0, t1 : float
        Horizon [s], ``t0 <= t1``.
    limit : float
        Largest accepted magnitude.
    floor : float, optional
        Smallest accepted value (for bounds that must stay positive).
    max_boxes : int
        Budget of interval evaluations.
    max_work : int
        Budget of node evaluations: a large tree gets fewer boxes (at least 20).

    Returns
    -------
    Certificate
    """
    try:
        f = interval_function(expr)
    except UnsupportedExpression:
        return Certificate("inconclusive", None, None, (t0, t1), "no interval extension", 0)
    nodes = sum(1 for _ in sympy.preorder_traversal(expr))
    max_boxes = max(20, min(max_boxes, max_work // nodes))
    with workprec(53):
        start = _enclosure(f, float(t0), float(t0))
        reason = _box_reason(start, limit, floor)
        if reason:
            return Certificate("refuted", float(t0), _point_value(start, reason), (t0, t0),
                               reason, 1)  # fmt: skip
        cert = _search(f, float(t0), float(t1), limit, floor, max_boxes)
        spent = cert.boxes
        # move a refutation to the earliest failing time that a short search finds
        while cert.status == "refuted" and spent < 2 * max_boxes + 100:
            a = cert.interval[0]
            earlier = _search(f, a, float(cert.t), limit, floor, min(60, max_boxes))
            spent += earlier.boxes
            if earlier.status != "refuted" or earlier.t >= cert.t:
                break
            cert = earlier
    return dataclasses.replace(cert, boxes=spent)


def _point_value(point: tuple[Any, Any] | None, reason: str) -> float | None:
    if point is None:
        return None
    value = float(mp.mpf((point[0] + point[1]) / 2))
    if not math.isfinite(value) and reason == "too large":
        value = math.copysign(math.inf, value)
    return value


def _search(f: IntervalFn, t0: float, t1: float, limit: float, floor: float | None,
            max_boxes: int) -> Certificate:  # fmt: skip
    """Depth-first bisection of :func:`certify` on ``[t0, t1]``, leftmost boxes first."""
    boxes = 0
    unproven: list[tuple[float, float]] = []
    stack = [(t0, t1)]
    while stack:
        a, b = stack.pop()
        boxes += 1
        if not _box_reason(_enclosure(f, a, b), limit, floor):
            continue
        m = a + (b - a) / 2
        point = _enclosure(f, m, m)
        reason = _box_reason(point, limit, floor)
        if reason:
            return Certificate("refuted", m, _point_value(point, reason), (a, b), reason, boxes)
        if boxes >= max_boxes or b - a <= 1e-12 * (1.0 + abs(m)):
            unproven.append((a, b))
            if boxes >= max_boxes:
                unproven.extend(stack)
                break
            continue
        stack.append((m, b))
        stack.append((a, m))
    if unproven:
        span = (min(u[0] for u in unproven), max(u[1] for u in unproven))
        return Certificate("inconclusive", None, None, span, "unproven", boxes)
    return Certificate("proven", None, None, (t0, t1), "", boxes)
