"""Taylor coefficients of a barrier's ``f(E)`` at ``E = 0`` by truncated power-series arithmetic.

sympy's ``series`` expands symbolically and slows down sharply with the order and with
nested transcendental functions: the exponential barrier ``exp(E^2/(1-E^2)) - 1`` does not
finish 120 terms in minutes. The kernels need only the numbers, so this module walks the
expression tree once and carries, at every node, the first terms of its Laurent series as
mpmath numbers of :data:`WORK_DPS` digits:

- ``+``, ``*`` and integer or real powers by the usual convolutions and J. C. P. Miller's
  recurrence for ``u^r``;
- ``exp``, ``log``, ``sin``, ``cos``, ``sinh``, ``cosh`` by the recurrences of their
  differential equations (``g' = u' g`` for ``exp``, ...), ``tan``, ``tanh``, ``cot``, ...
  as quotients, ``atan`` as the integral of ``u' / (1 + u^2)``;
- any subexpression free of ``E`` as one number (``pi``, ``sqrt(2)``, ``exp(3)``).

Each node costs ``O(N^2)`` operations for ``N`` terms (about 0.1 s for 120 terms). A node
with no Taylor series at 0 (``log`` of a series vanishing there, ``|E|``, a non-integer power
of ``E``) is refused with :class:`NoTaylorSeries`; a function this module does not know
raises :class:`Unsupported` (the caller then falls back to sympy). Leading coefficients that
cancel to below ``10**-(WORK_DPS - 20)`` of the largest one are taken as exact zeros, which is
what they are for every expression whose leading terms cancel symbolically.
"""

from __future__ import annotations

from typing import Any

import mpmath
import sympy

from . import budget

__all__ = ["NoTaylorSeries", "Unsupported", "WORK_DPS", "taylor_coefficients"]

#: Working precision of the series arithmetic [decimal digits].
WORK_DPS = 60
#: Extra terms carried beyond the order asked for (Laurent shifts consume some).
_MARGIN = 16


class NoTaylorSeries(ValueError):
    """The expression has no Taylor series at ``E = 0`` (a pole, logarithm or branch point)."""


class Unsupported(Exception):
    """A node the series arithmetic does not know (the caller falls back to sympy)."""


class _Series:
    """``sum_j c[j] E^(v + j)``, known for powers below ``v + len(c)``."""

    __slots__ = ("v", "c")

    def __init__(self, v: int, c: list[Any]) -> None:
        self.v, self.c = v, c

    @property
    def order(self) -> int:
        return self.v + len(self.c)

    def at(self, power: int) -> Any:
        j = power - self.v
        return self.c[j] if 0 <= j < len(self.c) else mpmath.mpf(0)

    def normalised(self) -> _Series:
        """Leading (near-)zero terms dropped into the valuation."""
        if not self.c:
            return self
        scale = max(abs(x) for x in self.c)
        tiny = scale * mpmath.mpf(10) ** (-(WORK_DPS - 20))
        j = 0
        while j < len(self.c) and abs(self.c[j]) <= tiny:
            j += 1
        return _Series(self.v + j, self.c[j:])

    def regular(self, order: int | None = None) -> list[Any]:
        """Coefficients of ``E^0 ..`` (``v >= 0`` required), up to the known order."""
        s = self.normalised() if self.v < 0 else self
        if s.v < 0:
            raise NoTaylorSeries("a pole at E = 0")
        out = [mpmath.mpf(0)] * s.v + list(s.c)
        return out if order is None else out[:order]


def _const(x: Any, n: int) -> _Series:
    return _Series(0, [mpmath.mpf(x)] + [mpmath.mpf(0)] * (n - 1))


def _add(a: _Series, b: _Series) -> _Series:
    v, o = min(a.v, b.v), min(a.order, b.order)
    return _Series(v, [a.at(k) + b.at(k) for k in range(v, o)])


def _mul(a: _Series, b: _Series) -> _Series:
    a, b = a.normalised(), b.normalised()
    if not a.c or not b.c:
        v = a.v + b.v
        return _Series(v, [mpmath.mpf(0)] * max(0, min(a.order + b.v, b.order + a.v) - v))
    v = a.v + b.v
    n = min(len(a.c), len(b.c))
    out = []
    for k in range(n):
        if k % 32 == 0:
            budget.check()
        out.append(mpmath.fdot(a.c[: k + 1], b.c[k::-1]))
    return _Series(v, out)


def _scale(a: _Series, x: Any) -> _Series:
    return _Series(a.v, [x * c for c in a.c])


def _power(a: _Series, r: Any, integer: bool) -> _Series:
    """``a^r`` by Miller's recurrence on the normalised series."""
    a = a.normalised()
    if not a.c:
        if integer and r > 0:
            return _Series(a.v * int(r), [])
        raise NoTaylorSeries("a power of a function vanishing identically near E = 0")
    u0 = a.c[0]
    if integer:
        v = a.v * int(r)
    else:
        if a.v % 2 or (a.v * r) % 2:
            raise NoTaylorSeries("a non-integer power of E at E = 0 (a branch point)")
        if u0 < 0:
            raise NoTaylorSeries("a non-integer power of a negative number near E = 0")
        v = int(a.v * r)
    n = len(a.c)
    g = [u0**r]
    for k in range(1, n):
        if k % 32 == 0:
            budget.check()
        acc = mpmath.fsum(((r + 1) * i - k) * a.c[i] * g[k - i] for i in range(1, k + 1))
        g.append(acc / (k * u0))
    return _Series(v, g)


def _derivative(c: list[Any]) -> list[Any]:
    return [j * c[j] for j in range(1, len(c))]


def _integral(c: list[Any], c0: Any) -> list[Any]:
    return [c0] + [c[j] / (j + 1) for j in range(len(c))]


def _exp_like(a: _Series, kind: str) -> tuple[list[Any], list[Any] | None]:
    """Coefficients of ``exp(a)`` or of the pair ``(sin, cos)`` / ``(sinh, cosh)`` of ``a``."""
    u = a.regular()
    if a.v < 0:
        raise NoTaylorSeries("an essential singularity at E = 0")
    n = len(u)
    du = [j * u[j] for j in range(n)]  # j u_j
    if kind == "exp":
        g = [mpmath.exp(u[0])]
        for k in range(1, n):
            if k % 32 == 0:
                budget.check()
            g.append(mpmath.fdot(du[1 : k + 1], g[k - 1 :: -1] if k > 0 else []) / k)
        return g, None
    sign = -1 if kind == "trig" else 1
    s = [mpmath.sin(u[0]) if kind == "trig" else mpmath.sinh(u[0])]
    c = [mpmath.cos(u[0]) if kind == "trig" else mpmath.cosh(u[0])]
    for k in range(1, n):
        if k % 32 == 0:
            budget.check()
        s.append(mpmath.fdot(du[1 : k + 1], c[k - 1 :: -1]) / k)
        c.append(sign * mpmath.fdot(du[1 : k + 1], s[k - 1 :: -1]) / k)
    return s, c


def _log(a: _Series) -> _Series:
    a = a.normalised()
    if not a.c or a.v != 0:
        raise NoTaylorSeries("a logarithm of a function vanishing at E = 0")
    if a.c[0] < 0:
        raise NoTaylorSeries("a logarithm of a negative number near E = 0")
    u = a.c
    n = len(u)
    g = [mpmath.log(u[0])]
    for k in range(1, n):
        if k % 32 == 0:
            budget.check()
        acc = k * u[k] - mpmath.fsum(i * g[i] * u[k - i] for i in range(1, k))
        g.append(acc / (k * u[0]))
    return _Series(0, g)


def _inverse(a: _Series) -> _Series:
    return _power(a, -1, True)


def _atan(a: _Series) -> _Series:
    u = a.regular()
    if a.v < 0:
        raise NoTaylorSeries("a pole at E = 0")
    s = _Series(0, u)
    one = _const(1, len(u))
    q = _mul(_Series(0, _derivative(u)), _inverse(_add(one, _mul(s, s))))
    return _Series(0, _integral(q.regular(len(u) - 1), mpmath.atan(u[0])))


def _walk(expr: sympy.Expr, var: sympy.Symbol, n: int, memo: dict) -> _Series:
    if expr in memo:
        return memo[expr]
    budget.check()
    out = _node(expr, var, n, memo)
    memo[expr] = out
    return out


def _node(expr: sympy.Expr, var: sympy.Symbol, n: int, memo: dict) -> _Series:
    if expr == var:
        return _Series(0, [mpmath.mpf(0), mpmath.mpf(1)] + [mpmath.mpf(0)] * (n - 2))
    if not expr.has(var):
        value = sympy.N(expr, WORK_DPS + 5)
        if not (value.is_real and value.is_finite):
            raise NoTaylorSeries(f"the constant {expr} is not a finite real number")
        return _const(mpmath.mpf(str(value)), n)
    args = [_walk(a, var, n, memo) for a in expr.args] if not expr.is_Pow else []
    if expr.is_Add:
        out = args[0]
        for a in args[1:]:
            out = _add(out, a)
        return out
    if expr.is_Mul:
        out = args[0]
        for a in args[1:]:
            out = _mul(out, a)
        return out
    if expr.is_Pow:
        base, exponent = expr.args
        if exponent.has(var):
            return _walk(sympy.exp(exponent * sympy.log(base)), var, n, memo)
        b = _walk(base, var, n, memo)
        if exponent.is_Integer:
            return _power(b, int(exponent), True)
        value = sympy.N(exponent, WORK_DPS + 5)
        if not value.is_real:
            raise NoTaylorSeries(f"the exponent {exponent} is not real")
        return _power(b, mpmath.mpf(str(value)), False)
    if len(args) != 1:
        raise Unsupported(type(expr).__name__)
    (a,) = args
    fn = type(expr)
    if fn is sympy.exp:
        g, _ = _exp_like(a, "exp")
        return _Series(0, g)
    if fn in (sympy.sin, sympy.cos, sympy.tan, sympy.cot, sympy.sec, sympy.csc):
        s, c = _exp_like(a, "trig")
        return _quotient(fn, _Series(0, s), _Series(0, c), n)
    if fn in (sympy.sinh, sympy.cosh, sympy.tanh, sympy.coth, sympy.sech, sympy.csch):
        s, c = _exp_like(a, "hyp")
        return _quotient(fn, _Series(0, s), _Series(0, c), n)
    if fn is sympy.log:
        return _log(a)
    if fn is sympy.atan:
        return _atan(a)
    if fn is sympy.Abs:
        a = a.normalised()
        if not a.c:
            return a
        if a.v % 2:
            raise NoTaylorSeries("|.| of a function with a simple zero at E = 0")
        return a if a.c[0] > 0 else _scale(a, -1)
    raise Unsupported(fn.__name__)


def _quotient(fn: type, s: _Series, c: _Series, n: int) -> _Series:
    name = fn.__name__
    if name in ("sin", "sinh"):
        return s
    if name in ("cos", "cosh"):
        return c
    if name in ("tan", "tanh"):
        return _mul(s, _inverse(c))
    if name in ("cot", "coth"):
        return _mul(c, _inverse(s))
    if name in ("sec", "sech"):
        return _inverse(c)
    return _inverse(s)  # csc, csch


def taylor_coefficients(expr: sympy.Expr, var: sympy.Symbol, order: int) -> list[Any]:
    """Taylor coefficients ``c_0 .. c_{order-1}`` of ``expr`` at ``var = 0`` (mpmath numbers).

    Raises
    ------
    NoTaylorSeries
        If ``expr`` has a pole, logarithm or branch point at 0.
    Unsupported
        If ``expr`` holds a function this module does not expand.
    """
    n = order + _MARGIN
    for _ in range(3):
        with mpmath.workdps(WORK_DPS):
            series = _walk(expr, var, n, {})
            if series.normalised().v < 0:
                raise NoTaylorSeries("a pole at E = 0")
            if series.order >= order:
                coeffs = series.regular(order)
                scale = max((abs(x) for x in coeffs), default=mpmath.mpf(0))
                tiny = scale * mpmath.mpf(10) ** (-(WORK_DPS - 20))
                return [mpmath.mpf(0) if abs(x) <= tiny else +x for x in coeffs]
        n += order - series.order + _MARGIN
    raise Unsupported("the series loses too many terms to cancellation")
