"""A barrier as one expression, and every term of the control law derived from it.

A barrier is written once, as text: ``V`` as a function of the normalised error
``E = z1 / k`` (Eq. (7)) and the selected bound ``k`` (Eq. (6)), or of ``z`` and ``k``. The
text goes through the whitelist parser of :mod:`ubf_verify.expressions` (never evaluated as
Python). From the sympy expression everything else is derived here, symbolically:

- the factorisation ``V = k^p f(E)`` (every barrier of the literature has it: the
  traditional log barrier ``p = 0``, the universal barrier of Eq. (8), the integral and
  tangent barriers and the quadratic ``p = 2``);
- ``Upsilon = dV/dz = k^(p-1) f'(E)`` (Eq. (25)), ``dV/dk = k^(p-1) h(E)`` with
  ``h = p f - E f'`` (the partial at fixed ``z``, section 8 of the spec);
- the compensation of Remark 3, ``n = k_dot (dV/dk) / (dV/dz) = k_dot g(E)`` with
  ``g = h / f'``, its limit at ``E = 0`` (by series: a barrier whose ``n`` has no finite
  limit is refused), and ``n_dot = k_ddot g + k_dot g'(E) E_dot``;
- the exact limits as ``k -> inf`` (no bound) of ``V`` and ``Upsilon``, from the series;
- for each of ``f, f', h, g, g'``: its power series at ``E = 0`` (from one sympy series of
  ``f``; the others by exact series arithmetic) and its closed forms in ``d = 1 - |E|`` on
  each side, rewritten so that ``1 - E^2`` and its relatives are formed without
  cancellation (``1 - (1 - d)^2 = d (2 - d)``).

The numerical kernels (:mod:`ubf_verify.kernels`) are generated from these pieces; the
checks (:mod:`ubf_verify.checks`) use the symbolic expressions and the mpmath evaluators.
"""

from __future__ import annotations

import functools
import hashlib
import math
import pickle
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mpmath
import sympy

from ..cache import read_entry, write_entry
from ..errors import UserInputError
from ..expressions import ALLOWED_FUNCTIONS, ExpressionError, parse_expression
from ..symbols import D, E, K, Z  # the barrier's symbols, presented here
from . import budget, taylor
from .budget import MAX_DERIVED_NODES, MAX_INPUT_NODES, Budget, check_size

__all__ = [
    "E",
    "K",
    "Z",
    "D",
    "BarrierDefinition",
    "BarrierDefinitionError",
    "Univariate",
    "ctx_function",
    "define_barrier",
]

#: Powers of ``E`` in the series of ``f`` (enough for the switch points of the kernels).
SERIES_ORDER = 120
#: Decimal digits of the series coefficients before rounding to double.
_COEFF_DPS = 40
#: Accepted powers ``p`` of ``V = k^p f(E)``: integers in this closed range (the barriers of
#: the literature have 0 or 2; the kernels evaluate ``k^(p-1)`` in double precision).
P_RANGE: tuple[int, int] = (-4, 4)
#: Largest magnitude of ``V``, ``dV/dz``, ``dV/dk``, ``n / k_dot`` and its derivative on
#: ``|E| <= 0.9`` for ``k = 1`` accepted (the generated kernels multiply them by bounds, rates
#: and gains in double precision, whose range ends near 1.8e308).
MAX_KERNEL_MAGNITUDE = 1e100
#: Smallest nonzero magnitude of ``dV/dz`` at ``|E| = 0.5``, ``k = 1`` accepted (below it the
#: barrier's terms underflow in the products of the law).
MIN_KERNEL_MAGNITUDE = 1e-100


class BarrierDefinitionError(UserInputError):
    """A barrier text that cannot define a control law; the message names where and why."""


@dataclass(frozen=True)
class Univariate:
    """One function ``u(E)`` on ``|E| < 1``, in the forms its kernels evaluate.

    Attributes
    ----------
    name : str
        ``"f"``, ``"fp"`` (``f'``), ``"h"``, ``"g"`` or ``"gp"`` (``g'``).
    expr : sympy.Expr
        Closed form in :data:`E`.
    valuation : int
        ``m``: ``u(E) = E^m P(E^step)`` near 0 with ``P(0) != 0`` (``m = 0`` and ``P = 0``
        for a function that vanishes identically).
    step : int
        ``u(E) / E^m`` is a series in ``E^step``: 4, 2 (even) or 1.
    coeffs : tuple of float
        Coefficients of ``P``, lowest power first.
    coeffs_mp : tuple of mpmath.mpf
        The same to :data:`_COEFF_DPS` digits (for error estimates).
    plus, minus : sympy.Expr
        Closed forms in :data:`D` for ``E = 1 - d`` and ``E = -(1 - d)``.
    parity : int
        ``+1`` where ``u(-E) = u(E)``, ``-1`` where ``u(-E) = -u(E)``, 0 otherwise, from the
        two forms (derived once with the definition and kept in its cache, since the
        symbolic simplification costs about half a second per barrier).
    """

    name: str
    expr: sympy.Expr
    valuation: int
    step: int
    coeffs: tuple[float, ...]
    coeffs_mp: tuple[Any, ...] = field(repr=False)
    plus: sympy.Expr
    minus: sympy.Expr
    parity: int = field(init=False)

    def __post_init__(self) -> None:
        if self.expr == 0 and not any(self.coeffs_mp):
            parity = 1
        elif budget.if_small(
            lambda: sympy.simplify(self.minus - self.plus) == 0,
            self.minus - self.plus,
            False,
            limit=2 * budget.TIDY_NODES,
            max_calls=2 * budget.SIMPLIFY_CALLS,
        ):
            parity = 1
        elif budget.if_small(
            lambda: sympy.simplify(self.minus + self.plus) == 0,
            self.minus + self.plus,
            False,
            limit=2 * budget.TIDY_NODES,
            max_calls=2 * budget.SIMPLIFY_CALLS,
        ):
            parity = -1
        else:
            parity = 0
        object.__setattr__(self, "parity", parity)

    @property
    def is_zero(self) -> bool:
        """Whether ``u`` vanishes identically."""
        return not any(self.coeffs_mp) and self.expr == 0

    def terms_for(self, switch: float, tol: float = 2.0**-56) -> int:
        """Number of series terms whose truncation is below ``tol`` relative at ``|E| = switch``.

        The tail is estimated from the coefficients beyond the cut-off (at least three
        consecutive terms under ``tol`` times the sum), which is safe for the series of
        functions analytic on the unit disc that barriers are.
        """
        x = mpmath.mpf(switch) ** self.step
        total = mpmath.fsum(abs(c) * x**j for j, c in enumerate(self.coeffs_mp))
        if total == 0:
            return 1
        run = 0
        for j, c in enumerate(self.coeffs_mp):
            if abs(c) * x**j <= tol * total:
                run += 1
                if run >= 3:
                    return max(1, j - 2)
            else:
                run = 0
        if len(self.coeffs_mp) * self.step < SERIES_ORDER - 8:
            return len(self.coeffs_mp)  # a polynomial: every term is kept
        raise BarrierDefinitionError(
            f"series of {self.name} converges too slowly at |E| = {switch}"
        )


def _ops(expr: sympy.Expr) -> int:
    return int(sympy.count_ops(expr, visual=False))


def _guard(expr: sympy.Expr, where: str, what: str, limit: int = MAX_DERIVED_NODES) -> sympy.Expr:
    """``expr`` if it has at most ``limit`` nodes (checked before the next step uses it)."""
    return check_size(expr, what, limit)


def _boundary_form(u: sympy.Expr, sign: int) -> sympy.Expr:
    """``u`` at ``E = sign (1 - d)``, rewritten so nothing cancels as ``d -> 0``.

    Function arguments are expanded (``tan(pi (1 - d)^2 / 2)`` becomes ``-cot(...)``),
    and polynomial and rational subexpressions of ``d`` are factored (``1 - (1 - d)^2``
    becomes ``-d (d - 2)``).
    """
    x = u.subs(E, sign * (1 - D))
    x = x.replace(
        lambda e: isinstance(e, sympy.Function),
        lambda e: e.func(*[sympy.expand(a) for a in e.args]),
    )
    return _tidy(x)


def _tidy(x: sympy.Expr) -> sympy.Expr:
    """:func:`_tidy_form` of ``x``, or ``x`` itself when it is larger than
    :data:`~ubf_verify.methods.budget.TIDY_NODES` (the rewriting only improves accuracy near
    ``d = 0``; ``x`` is the same function)."""
    check_size(x, "a closed form in d = 1 - |E|")
    return budget.if_small(lambda: _tidy_form(x), x, limit=budget.TIDY_NODES)


def _tidy_form(x: sympy.Expr) -> sympy.Expr:
    """Rewrite a form in ``d`` so that terms growing like ``1/d`` cancel symbolically.

    The outermost transcendental subexpressions (``log(...)``, ``cot(...)``) are held as
    symbols, the rest is brought to one fraction whose numerator is collected by powers of
    them with factored coefficients: ``-c1 c6 + 2 c4 + ...`` of a raw derivative becomes
    ``((d - 1)^2 + (-d^2 + 2 d - 2) L) / (d - 1)^2``, which does not cancel as ``d -> 0``.
    """

    def rational(e: sympy.Expr) -> bool:
        return bool(e.free_symbols) and e.is_rational_function(D)

    check_size(x, "a closed form in d = 1 - |E|")
    budget.check()

    x = x.replace(lambda e: (e.is_Add or e.is_Mul or e.is_Pow) and rational(e), sympy.factor)
    atoms = list(x.atoms(sympy.Function))
    outer = [a for a in atoms if not any(a != b and b.has(a) for b in atoms)]
    outer.sort(key=sympy.default_sort_key)
    syms = sympy.symbols(f"_a0:{len(outer)}")
    y = sympy.cancel(sympy.together(x.xreplace(dict(zip(outer, syms, strict=True)))))
    num, den = sympy.fraction(y)
    if syms:
        parts = sympy.collect(sympy.expand(num), syms, evaluate=False)
        num = sympy.Add(*(sympy.factor(c) * m for m, c in parts.items()))
    else:
        num = sympy.factor(num)
    out = (num / sympy.factor(den)).xreplace(dict(zip(syms, outer, strict=True)))
    return out if _ops(out) <= _ops(x) * 4 + 20 else x


def _boundary_forms(
    f: sympy.Expr, p: sympy.Rational, derive_n: bool
) -> dict[str, tuple[sympy.Expr, sympy.Expr]]:
    """Closed forms in ``d`` of ``f, f', h, g, g'`` on each side, built from that of ``f``.

    With ``E = s (1 - d)``, ``d/dE = -s d/dd``; deriving in ``d`` from the cancellation-free
    form of ``f`` keeps the derived forms free of cancellation too (no re-simplification of
    the expressions in ``E``, which can reintroduce it).
    """
    out: dict[str, list[sympy.Expr]] = {key: [] for key in ("f", "fp", "h", "g", "gp")}
    for s in (1, -1):
        side = "E = 1 - d" if s == 1 else "E = -(1 - d)"
        budget.step(f"closed form of f in d ({side})")
        fb = _boundary_form(f, s)
        budget.step(f"closed form of f' in d ({side})")
        fpb = _tidy(-s * sympy.diff(fb, D))
        budget.step(f"closed form of h in d ({side})")
        hb = _tidy(p * fb - s * (1 - D) * fpb)
        budget.step(f"closed form of n / k_dot in d ({side})")
        gb = _tidy(hb / fpb) if derive_n else sympy.Integer(0)
        budget.step(f"closed form of its derivative in d ({side})")
        gpb = _tidy(-s * sympy.diff(gb, D)) if derive_n else sympy.Integer(0)
        for key, form in zip(("f", "fp", "h", "g", "gp"), (fb, fpb, hb, gb, gpb), strict=True):
            out[key].append(form)
    return {key: (forms[0], forms[1]) for key, forms in out.items()}


def _mp(c: sympy.Expr) -> Any:
    value = sympy.N(c, _COEFF_DPS)
    if not value.is_real or not value.is_finite:
        raise ValueError(f"coefficient {c} is not a finite real number")
    return mpmath.mpf(str(value))


def _series_coefficients(f: sympy.Expr, order: int) -> list[Any]:
    """Taylor coefficients ``c_0 .. c_{order-1}`` of ``f(E)`` at 0, as mpmath numbers.

    By truncated series arithmetic (:mod:`ubf_verify.methods.taylor`); sympy's ``series``
    only for a function that module does not expand.
    """
    try:
        coeffs = taylor.taylor_coefficients(f, E, order)
    except taylor.NoTaylorSeries as exc:
        raise ValueError(f"no Taylor series ({exc})") from None
    except taylor.Unsupported:
        pass
    else:
        return [mpmath.mpf(mpmath.nstr(c, _COEFF_DPS)) if c else mpmath.mpf(0) for c in coeffs]
    s = sympy.series(f, E, 0, order)
    if s.has(sympy.Order):
        s = s.removeO()
    s = sympy.expand(s)
    if s.has(sympy.log, sympy.Abs, sympy.sign) or any(
        p.exp < 0 or not p.exp.is_integer for p in s.atoms(sympy.Pow) if p.base == E
    ):
        raise ValueError("no Taylor series (a logarithm, pole or branch point at E = 0)")
    poly = sympy.Poly(s, E)
    coeffs = [mpmath.mpf(0)] * order
    for (power,), c in poly.terms():
        if power < order:
            coeffs[power] = _mp(c)
    return coeffs


def _trim(coeffs: list[Any]) -> tuple[int, list[Any]]:
    """Valuation and the coefficients from it on."""
    for m, c in enumerate(coeffs):
        if c != 0:
            return m, coeffs[m:]
    return 0, []


def _divide(num: list[Any], den: list[Any], terms: int) -> tuple[int, list[Any]]:
    """Laurent valuation and coefficients of ``num / den`` (both power series from E^0)."""
    vn, a = _trim(num)
    vd, b = _trim(den)
    if not b:
        raise ZeroDivisionError("division by a series that vanishes")
    if not a:
        return 0, []
    out: list[Any] = []
    with mpmath.workdps(_COEFF_DPS + 10):
        for j in range(terms):
            budget.check()
            acc = a[j] if j < len(a) else mpmath.mpf(0)
            for i in range(1, min(j, len(b) - 1) + 1):
                acc -= b[i] * out[j - i]
            out.append(acc / b[0])
    return vn - vd, out


def _univariate(
    name: str,
    expr: sympy.Expr,
    valuation: int,
    coeffs: list[Any],
    boundary: tuple[sympy.Expr, sympy.Expr],
) -> Univariate:
    """Package a function of ``E`` with its series ``E^valuation * sum coeffs_j E^j``."""
    # the series runs in E^step: step = 4, 2 or 1, the largest dividing every power present
    step = 1
    for candidate in (4, 2):
        if len(coeffs) > candidate and all(c == 0 for j, c in enumerate(coeffs) if j % candidate):
            step = candidate
            break
    kept = coeffs[::step]
    # drop trailing zeros beyond the accurate part
    while kept and kept[-1] == 0:
        kept = kept[:-1]
    if not kept:
        valuation, kept = 0, []
    if _ops(expr) < 200:
        raw = expr
        expr = budget.if_small(lambda: sympy.simplify(raw), raw)
    return Univariate(
        name=name,
        expr=expr,
        valuation=valuation,
        step=step,
        coeffs=tuple(float(c) for c in kept),
        coeffs_mp=tuple(kept),
        plus=boundary[0],
        minus=boundary[1],
    )


def _derivative(coeffs: list[Any], valuation: int) -> tuple[int, list[Any]]:
    """Series of ``d/dE (E^valuation sum c_j E^j)`` as (valuation, coefficients from E^0)."""
    full = [mpmath.mpf(0)] * valuation + list(coeffs)
    der = [j * c for j, c in enumerate(full)][1:]
    return 0, der


def _shift(valuation: int, coeffs: list[Any]) -> list[Any]:
    return [mpmath.mpf(0)] * valuation + list(coeffs)


@dataclass(frozen=True, eq=False)
class BarrierDefinition:
    """A barrier ``V(E, k) = k^p f(E)`` and everything derived from it.

    Build one with :func:`define_barrier`. Equality and hashing are by :attr:`V` (the
    canonical expression in ``E`` and ``k``).

    Attributes
    ----------
    name : str
        Identifier (the method file's barrier name, e.g. ``"universal"``).
    text : str
        The text it was parsed from.
    V : sympy.Expr
        ``V`` in :data:`E` and :data:`K`.
    V_z : sympy.Expr
        ``V`` in :data:`Z` and :data:`K` (``E = z / k`` substituted).
    p : sympy.Rational
        The power of ``k`` in ``V = k^p f(E)``.
    f, fp, h, g, gp : Univariate
        ``f``, ``f'``, ``h = p f - E f'``, ``g = h / f'`` and ``g'``.
    singular : bool
        Whether ``V -> inf`` as ``|E| -> 1`` (a barrier in the sense of the constraint: the
        law exists only on ``|E| < 1``); otherwise the law is defined everywhere.
    V_inf_coeff, Upsilon_inf_coeff : float or None
        ``V -> c z^p`` and ``Upsilon -> p c z^(p-1)`` as ``k -> inf`` (``p`` an integer), or 0
        where they vanish; ``None`` where ``V`` has no finite limit (such a barrier cannot
        serve an axis without a bound).
    inf_reason : str
        Why the limit does not exist (empty when it does).
    """

    name: str
    text: str
    V: sympy.Expr
    V_z: sympy.Expr
    p: sympy.Rational
    f: Univariate
    fp: Univariate
    h: Univariate
    g: Univariate
    gp: Univariate
    singular: bool
    V_inf_coeff: float | None
    Upsilon_inf_coeff: float | None
    inf_reason: str = ""

    def __eq__(self, other: object) -> bool:
        return isinstance(other, BarrierDefinition) and sympy.simplify(self.V - other.V) == 0

    def __hash__(self) -> int:
        return hash(sympy.srepr(self.V))

    # -- symbolic pieces for the checks ---------------------------------------------------------

    @functools.cached_property
    def dV_dz_z(self) -> sympy.Expr:
        """``dV/dz`` in ``z`` and ``k`` (Eq. (25))."""
        return sympy.diff(self.V_z, Z)

    @functools.cached_property
    def dV_dk_z(self) -> sympy.Expr:
        """``dV/dk`` at fixed ``z``, in ``z`` and ``k``."""
        return sympy.diff(self.V_z, K)

    @functools.cached_property
    def n_over_kdot_z(self) -> sympy.Expr:
        """``n / k_dot = (dV/dk) / (dV/dz)`` in ``z`` and ``k`` (Remark 3)."""
        return sympy.simplify(self.dV_dk_z / self.dV_dz_z)

    @property
    def p_int(self) -> int | None:
        """``p`` as an int when it is one."""
        return int(self.p) if self.p.is_integer else None

    # -- evaluators in any mpmath context -------------------------------------------------------

    def mp_V(self, E_value: Any, k_value: Any, ctx: Any = mpmath.mp) -> Any:
        """``V(E, k)`` evaluated in the mpmath context ``ctx`` (``mp`` or ``iv``)."""
        return self._evaluate("V", E_value, k_value, ctx)

    def mp_dV_dE(self, E_value: Any, k_value: Any, ctx: Any = mpmath.mp) -> Any:
        """``dV/dE`` at fixed ``k`` in the mpmath context ``ctx``."""
        return self._evaluate("dV_dE", E_value, k_value, ctx)

    def _evaluate(self, key: str, E_value: Any, k_value: Any, ctx: Any) -> Any:
        return _ctx_lambdify(self, key, ctx)(E_value, k_value)

    def __repr__(self) -> str:
        return f"BarrierDefinition({self.name!r}, V={self.text!r})"


_CTX_FUNCS = ("log", "exp", "sqrt", "sin", "cos", "tan", "atan", "sinh", "cosh", "tanh", "cot",
              "sec", "csc", "log1p", "expm1", "asin", "acos")  # fmt: skip


def _interval_extensions() -> dict[str, Callable[[Any], Any]]:
    """Rigorous :mod:`mpmath.iv` versions of the functions ``iv`` lacks (``atan``, ``sinh``,
    ``cosh``, ``tanh``, ``sign``), from :mod:`ubf_verify.interval`; without them a lambdified
    expression falls back to mpmath's point function, which for a point interval returns a
    rounded number that would be taken for an exact enclosure."""
    from ..interval import _FUNCS

    def lift(fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
        return lambda x: fn(x if hasattr(x, "a") else mpmath.iv.mpf(x))

    def none(name: str) -> Callable[[Any], Any]:
        def refuse(x: Any) -> Any:
            raise ValueError(f"no interval extension of {name}")

        return refuse

    out = {f.__name__: lift(fn) for f, fn in _FUNCS.items()
           if f in (sympy.atan, sympy.sinh, sympy.cosh, sympy.tanh, sympy.sign)}  # fmt: skip
    return out | {name: none(name) for name in _CTX_FUNCS
                  if name not in out and not hasattr(mpmath.iv, name)}  # fmt: skip


def _ctx_namespace(ctx: Any) -> dict[str, Any]:
    """Names a lambdified expression uses, bound to the mpmath context ``ctx`` (for
    :data:`mpmath.iv`, every function is a rigorous interval extension or refuses)."""
    namespace: dict[str, Any] = {"pi": ctx.pi, "Abs": abs, "abs": abs, "mpf": ctx.mpf}
    for fn in _CTX_FUNCS:
        if hasattr(ctx, fn):
            namespace[fn] = getattr(ctx, fn)
    if ctx is mpmath.iv:
        namespace |= _interval_extensions()
    return namespace


def _ctx_lambdify(defn: BarrierDefinition, key: str, ctx: Any) -> Callable[..., Any]:
    cache = _ctx_cache.setdefault(id(ctx), {})
    fkey = (defn.name, sympy.srepr(defn.V), key)
    if fkey not in cache:
        expr = {"V": defn.V, "dV_dE": sympy.diff(defn.V, E)}[key]
        cache[fkey] = sympy.lambdify((E, K), expr, modules=[_ctx_namespace(ctx), "mpmath"])
    return cache[fkey]


_ctx_cache: dict[int, dict[tuple, Callable[..., Any]]] = {}


def _separate(V: sympy.Expr, where: str) -> tuple[sympy.Rational, sympy.Expr]:
    """``V(E, k) = k^p f(E)``: the power ``p`` and ``f``, or a refusal naming why not."""
    if not V.has(K):
        return sympy.Integer(0), V
    budget.step("separating V = k**p f(E)")
    raw = _guard(K * sympy.diff(V, K) / V, where, "k dV/dk / V")
    quick = _separate_numerically(V, raw)
    if quick is not None:
        return quick
    ratio = sympy.simplify(raw)
    if ratio.free_symbols or not ratio.is_number:
        raise BarrierDefinitionError(
            f"{where}: V must be k**p times a function of E alone (as every barrier of the "
            f"literature is, e.g. (k**2/2)*log(1/(1-E**2)) or log(1/(1-E**2))/2); here "
            f"k*dV/dk / V = {_shown(ratio)} depends on E or k"
        )
    lo, hi = P_RANGE
    allowed = f"an integer from {lo} to {hi}"
    try:
        value = complex(sympy.N(ratio, 30))
    except (TypeError, ValueError, OverflowError):
        value = complex(math.nan)
    if value.imag != 0 or not math.isfinite(value.real):
        raise BarrierDefinitionError(
            f"{where}: the power p of k in V = k**p f(E) must be {allowed}; here p = "
            f"{_shown(ratio)}"
        )
    p_int = round(value.real)
    inexact = ratio.is_Float and ratio != p_int  # k**1e-300: not an integer power at all
    if inexact or abs(value.real - p_int) > 1e-12 or not lo <= p_int <= hi:
        raise BarrierDefinitionError(
            f"{where}: the power p of k in V = k**p f(E) must be {allowed}; here p = "
            f"{_shown(ratio)}"
        )
    p = sympy.Integer(p_int)
    f = sympy.simplify(_guard(sympy.powsimp(V / K**p), where, "V / k**p"))
    if f.has(K):
        raise BarrierDefinitionError(
            f"{where}: V / k**{p} still depends on k (the power p of k must be {allowed})"
        )
    return p, f


def _separate_numerically(
    V: sympy.Expr, raw: sympy.Expr
) -> tuple[sympy.Integer, sympy.Expr] | None:
    """``(p, f)`` without simplifying ``k dV/dk / V`` when it is evidently an integer in
    :data:`P_RANGE` (equal at three points to 30 digits) and ``V / k**p`` cancels ``k`` by
    plain power arithmetic; ``None`` leaves the decision to the symbolic path."""
    fn = sympy.lambdify((E, K), raw, modules="mpmath")
    values = []
    with mpmath.workdps(40):
        for e_value, k_value in (("0.3", "0.7"), ("-0.55", "1.9"), ("0.45", "3.1")):
            try:
                values.append(mpmath.mpmathify(fn(mpmath.mpf(e_value), mpmath.mpf(k_value))))
            except (ZeroDivisionError, ValueError, OverflowError, TypeError):
                return None
        if any(not isinstance(v, mpmath.mpf) or not mpmath.isfinite(v) for v in values):
            return None
        p_int = int(mpmath.nint(values[0]))
        if any(abs(v - p_int) > mpmath.mpf(10) ** -30 for v in values):
            return None
    if not P_RANGE[0] <= p_int <= P_RANGE[1]:
        return None
    f0 = sympy.powsimp(sympy.expand_power_base(V / K**p_int, force=True))
    if f0.has(K):
        return None
    return sympy.Integer(p_int), budget.if_small(lambda: sympy.simplify(f0), f0)


def _shown(expr: sympy.Expr) -> str:
    text = str(expr)
    return text if len(text) <= 60 else text[:57] + "..."


def _finite_on_open_set(
    u: sympy.Expr, where: str, what: str, forms: tuple[sympy.Expr, sympy.Expr] | None = None
) -> None:
    """Refuse ``u`` that is not finite on the open set ``|E| < 1`` (a pole inside the set).

    Interval arithmetic (:mod:`mpmath.iv`) on a bisection: a box whose enclosure is finite
    proves ``u`` finite on it; a box narrower than ``1e-9`` whose enclosure is not finite is
    a pole (refused, with its location). The closed form in ``E`` is bounded on
    ``0.01 <= |E| <= 0.9``, the forms in ``d = 1 - |E|`` on ``1e-9 <= d <= 0.1`` (where a
    closed form in ``E`` may be a removable ``inf / inf``); near ``E = 0`` the series, whose
    existence is established separately, is what the kernels evaluate. An inconclusive
    search (more boxes than the budget) is accepted: the checks and run-time guards remain.
    """
    iv = mpmath.iv
    names = [_ctx_namespace(iv), "mpmath"]
    parts = [(sympy.lambdify(E, u, modules=names), ((-0.9, -0.01), (0.01, 0.9)), 1)]
    if forms is not None:
        for sign, form in zip((1, -1), forms, strict=True):
            parts.append((sympy.lambdify(D, form, modules=names), ((1e-9, 0.1),), sign))
    for fn, ranges, sign in parts:
        for mid in _unproven_boxes(fn, ranges, mpmath.isfinite, 1e-9, 2000, check_budget=True):
            at = mid if forms is None or fn is parts[0][0] else sign * (1 - mid)
            raise BarrierDefinitionError(
                f"{where}: {what} is not finite near E = {float(at):.6g}, inside the "
                f"constraint set |E| < 1"
            )


def _unproven_boxes(
    fn: Callable[[Any], Any],
    ranges: tuple[tuple[float, float], ...],
    accept: Callable[[Any], bool],
    width: float,
    boxes_left: int,
    *,
    check_budget: bool = False,
) -> Iterator[Any]:
    """Midpoints of the boxes narrower than ``width`` on which interval arithmetic
    (:mod:`mpmath.iv`) cannot prove ``accept`` of both ends of ``fn``'s enclosure.

    ``fn`` takes an interval of ``E`` (or ``d``); ``ranges`` are the ``(lo, hi)`` boxes to
    start from. A wider unproven box is bisected; the search stops after ``boxes_left``
    boxes (an inconclusive search yields nothing more). ``check_budget`` checks the
    derivation's time budget every 64 boxes.
    """
    iv = mpmath.iv
    boxes = [(mpmath.mpf(lo), mpmath.mpf(hi)) for lo, hi in ranges]
    while boxes and boxes_left:
        lo, hi = boxes.pop()
        boxes_left -= 1
        if check_budget and boxes_left % 64 == 0:
            budget.check()
        try:
            value = fn(iv.mpf([lo, hi]))
            ends = (value.a, value.b) if hasattr(value, "a") else (mpmath.mpf(value),)
            ok = all(accept(x) for x in ends)
        except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
            ok = False
        if ok:
            continue
        mid = (lo + hi) / 2
        if hi - lo < width:
            yield mid
        else:
            boxes += [(lo, mid), (mid, hi)]


_TERM_NAMES = {"f": "f", "fp": "f'", "h": "h", "g": "n / k_dot", "gp": "its derivative"}


def _in_double_range(u: sympy.Expr, where: str, what: str, *, upper_only: bool = False) -> None:
    """Refuse ``u`` (at ``k = 1``) whose size puts the generated kernels out of double range.

    On ``0.01 <= |E| <= 0.9`` an interval bisection (:mod:`mpmath.iv`) proves
    ``|u| <= MAX_KERNEL_MAGNITUDE`` box by box; a box of width below ``1e-3`` whose enclosure
    is not within the bound is decided at its midpoint, which refuses ``u`` if it exceeds
    the bound there (a constant factor such as ``1e300`` or ``exp(1000)``). Unless
    ``upper_only``, ``u`` must also reach :data:`MIN_KERNEL_MAGNITUDE` at ``|E|`` in
    ``{0.25, 0.5, 0.75}`` (a factor such as ``1e-300`` underflows the law's products).
    """
    fn_iv = sympy.lambdify(E, u, modules=[_ctx_namespace(mpmath.iv), "mpmath"])
    fn_mp = sympy.lambdify(E, u, modules="mpmath")
    bound = mpmath.mpf(MAX_KERNEL_MAGNITUDE)
    limits = f"{MIN_KERNEL_MAGNITUDE:g} to {MAX_KERNEL_MAGNITUDE:g}"

    def within(x: Any) -> bool:
        return mpmath.isfinite(x) and abs(x) <= bound

    for mid in _unproven_boxes(fn_iv, ((-0.9, -0.01), (0.01, 0.9)), within, 1e-3, 400):
        try:
            at = abs(mpmath.mpf(fn_mp(mid)))
        except (ZeroDivisionError, ValueError, OverflowError, TypeError):
            continue  # a pole is for _finite_on_open_set to name
        if at > bound:
            raise BarrierDefinitionError(
                f"{where}: {what} reaches {mpmath.nstr(at, 3)} at E = {float(mid):.3g} "
                f"(k = 1); the constant factors of V must keep every generated kernel "
                f"within {MAX_KERNEL_MAGNITUDE:g} on |E| <= 0.9 (double precision)"
            )
    if upper_only:
        return
    sizes = []
    for point in (0.25, 0.5, 0.75, -0.25, -0.5, -0.75):
        try:
            sizes.append(abs(mpmath.mpf(fn_mp(mpmath.mpf(point)))))
        except (ZeroDivisionError, ValueError, OverflowError, TypeError):
            sizes.append(mpmath.inf)
    if max(sizes) < MIN_KERNEL_MAGNITUDE:
        raise BarrierDefinitionError(
            f"{where}: {what} is at most {mpmath.nstr(max(sizes), 3)} at |E| = 0.25, 0.5, "
            f"0.75 (k = 1); the constant factors of V must keep every generated kernel within "
            f"{limits} in magnitude (double precision)"
        )


def _limit_at_boundary(f: sympy.Expr) -> bool:
    """Whether ``f(E) -> inf`` as ``E -> 1-`` or ``E -> -1+`` (numerically, in mpmath)."""
    fn = sympy.lambdify(E, f, modules="mpmath")
    with mpmath.workdps(40):
        out = []
        for sign in (1, -1):
            try:
                v1 = fn(sign * (1 - mpmath.mpf(10) ** -8))
                v2 = fn(sign * (1 - mpmath.mpf(10) ** -16))
                out.append(mpmath.isinf(v2) or (abs(v2) > abs(v1) * 1.5 and abs(v2) > 10))
            except (ZeroDivisionError, ValueError, OverflowError):
                out.append(True)
    return all(out)


def define_barrier(
    text: str, *, name: str = "barrier", where: str | None = None, derive_n: bool = True
) -> BarrierDefinition:
    """Parse a barrier text and derive every term of the law from it.

    Parameters
    ----------
    text : str
        ``V`` in ``E`` and ``k`` (``E = z1 / k``), or in ``z`` and ``k``; same grammar as
        case expressions, with these variables instead of ``t``.
    name : str
        Identifier used in reports.
    where : str, optional
        Origin of the text for error messages, e.g. ``"my.toml: barrier.V"``.
    derive_n : bool
        Whether the law uses the derived ``n`` of Remark 3 (then its limit at ``E = 0`` must
        be finite) or ``n = 0``.

    Returns
    -------
    BarrierDefinition

    Raises
    ------
    BarrierDefinitionError
        A text that is unsafe or malformed, uses another variable, is not of the form
        ``k^p f(E)``, is not defined (has no Taylor series) near ``E = 0``, is not finite on
        ``|E| < 1``, or whose ``n`` has no finite limit at ``E = 0``.
    """
    if not isinstance(name, str) or not name or len(name) > 80 or not name.isprintable():
        raise BarrierDefinitionError(
            f"barrier name {name!r}: must be 1 to 80 printable characters (no NUL or other "
            f"control characters)"
        )
    if not isinstance(text, str) or "\0" in text:
        raise BarrierDefinitionError(f"{where or name}: the barrier text must be a string "
                                     "without NUL characters")  # fmt: skip
    return _define(text, name, where or f"barrier {name!r}: V", derive_n)


def _cache_name(text: str, name: str, derive_n: bool) -> str:
    """The derivation cache entry of this text (:mod:`ubf_verify.cache`, folder ``barriers``).

    The key covers the text, the options, this module's source and sympy's and mpmath's
    versions, so a change to any of them derives anew.
    """
    key = hashlib.sha256()
    for part in (text, name, str(derive_n), sympy.__version__, mpmath.__version__,
                 _module_source()):  # fmt: skip
        key.update(part.encode("utf-8"))
        key.update(b"\0")
    return f"{key.hexdigest()[:32]}.pickle"


@functools.cache
def _module_source() -> str:
    return Path(__file__).read_text(encoding="utf-8") + Path(budget.__file__).read_text(
        encoding="utf-8"
    )


@functools.lru_cache(maxsize=64)
def _define(text: str, name: str, where: str, derive_n: bool) -> BarrierDefinition:
    entry = _cache_name(text, name, derive_n)
    payload = read_entry("barriers", entry)
    if payload is not None:
        # authenticated: written by this user's own process under its cache key (see
        # ubf_verify.cache), so unpickling it runs nothing that process did not write
        try:
            cached = pickle.loads(payload)  # noqa: S301
            if isinstance(cached, BarrierDefinition) and cached.text == text:
                return cached
        except Exception:  # noqa: BLE001 - a stale entry (another sympy): derive anew
            pass
    label = where if where.startswith(f"barrier {name!r}") else f"barrier {name!r} ({where})"
    with Budget(label):
        defn = _derive(text, name, where, derive_n)
    try:
        data = pickle.dumps(defn, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError, RecursionError):
        return defn  # an unpicklable expression: derive next time again
    write_entry("barriers", entry, data)
    return defn


def _derive(text: str, name: str, where: str, derive_n: bool) -> BarrierDefinition:
    try:
        V_in = parse_expression(text, where=where, variables={"E": E, "k": K, "z": Z})
    except ExpressionError as exc:
        shown = exc.text if len(exc.text) <= 80 else exc.text[:77] + "..."
        at = f" (column {exc.column})" if exc.column is not None else ""
        raise BarrierDefinitionError(
            f"{where}: invalid barrier {shown!r}: {exc.reason}{at}; allowed are numbers, the "
            f"variables E and k (or z and k), the constant pi, the operators + - * / ** with "
            f"parentheses, and the one-argument functions {', '.join(ALLOWED_FUNCTIONS)}"
        ) from None
    if V_in.has(E) and V_in.has(Z):
        raise BarrierDefinitionError(f"{where}: write V in E and k, or in z and k, not both")
    _guard(V_in, where, "V", MAX_INPUT_NODES)
    budget.step("simplifying V")
    V_sub = V_in.subs(Z, E * K)
    V = budget.if_small(lambda: sympy.simplify(V_sub), V_sub) if V_in.has(Z) else V_in
    if not V.has(E):
        raise BarrierDefinitionError(f"{where}: V does not depend on the error (E or z)")
    p, f = _separate(V, where)
    _guard(f, where, "f(E) = V / k**p", MAX_INPUT_NODES)
    budget.step("dV/dz and dV/dk")
    fp_expr = _guard(sympy.diff(f, E), where, "dV/dz")
    h_expr = _guard(p * f - E * fp_expr, where, "dV/dk")
    if fp_expr == 0:
        raise BarrierDefinitionError(f"{where}: dV/dz vanishes identically")
    budget.step("range of V and dV/dz in double precision")
    _in_double_range(f, where, "V", upper_only=True)
    _in_double_range(fp_expr, where, "dV/dz (Upsilon, Eq. (25))")
    _in_double_range(h_expr, where, "dV/dk", upper_only=True)
    forms = _boundary_forms(f, p, derive_n)
    budget.step("interval check that V and dV/dz are finite on |E| < 1")
    _finite_on_open_set(f, where, "V", forms["f"])
    _finite_on_open_set(fp_expr, where, "dV/dz (Upsilon, Eq. (25))", forms["fp"])

    budget.step(f"power series of f ({SERIES_ORDER} terms)")
    try:
        cf = _series_coefficients(f, SERIES_ORDER)
    except (ValueError, NotImplementedError, TypeError, sympy.PoleError) as exc:
        raise BarrierDefinitionError(
            f"{where}: V is not defined (has no Taylor series) near E = 0: {exc}"
        ) from None
    vf, cf_trim = _trim(cf)
    cfp = [j * c for j, c in enumerate(cf)][1:]
    vfp, cfp_trim = _trim(cfp)
    ch = [p_mp(p) * c - (j * c) for j, c in enumerate(cf)]
    vh, ch_trim = _trim(ch)
    terms = SERIES_ORDER - 2
    if not cfp_trim:
        raise BarrierDefinitionError(f"{where}: dV/dz vanishes near E = 0")

    budget.step("n / k_dot = (dV/dk) / (dV/dz)")
    g_raw = h_expr / fp_expr
    g_expr = budget.if_small(lambda: sympy.simplify(g_raw), g_raw) if derive_n else sympy.Integer(0)
    if derive_n:
        _guard(g_expr, where, "n")
        budget.step("power series of n / k_dot")
        vg, cg = _divide(ch, cfp, terms)
        if cg and vg < 0:
            raise BarrierDefinitionError(
                f"{where}: n = k_dot (dV/dk)/(dV/dz) has no finite limit at z = 0 "
                f'(it grows like E**{vg}); use n = "zero" or another V'
            )
        cg_full = _shift(vg, cg) if cg else []
        _, cgp = _derivative(cg_full, 0) if cg_full else (0, [])
        vg2, cg_trim = _trim(cg_full)
        vgp, cgp_trim = _trim(cgp)
        budget.step("interval check that n / k_dot is finite on |E| < 1")
        _finite_on_open_set(g_expr, where, "n / k_dot (Remark 3)", forms["g"])
        _in_double_range(g_expr, where, "n / k_dot (Remark 3)", upper_only=True)
    else:
        vg2, cg_trim, vgp, cgp_trim = 0, [], 0, []
    budget.step("n_dot")
    gp_expr = _guard(sympy.diff(g_expr, E), where, "n_dot") if derive_n else sympy.Integer(0)

    budget.step("limits at the boundary and as k -> inf")
    singular = _limit_at_boundary(f)
    V_inf = Ups_inf = None
    reason = ""
    p_i = int(p) if p.is_integer else None
    if vf < p:
        reason = (
            f"V = k**{p} f(E) with f ~ E**{vf} grows without bound as k -> inf; the barrier "
            f"cannot be used on an axis without a bound"
        )
    elif p_i is not None and vf == p_i:
        V_inf = float(cf[p_i])
        Ups_inf = float(p_i * cf[p_i])
    else:
        V_inf = Ups_inf = 0.0

    budget.step("V in z and k")
    V_z_raw = V.subs(E, Z / K)
    V_z = budget.if_small(lambda: sympy.simplify(V_z_raw), V_z_raw)
    parts = {}
    for key, expr, val, coeffs in (("f", f, vf, cf_trim), ("fp", fp_expr, vfp, cfp_trim),
                                   ("h", h_expr, vh, ch_trim), ("g", g_expr, vg2, cg_trim),
                                   ("gp", gp_expr, vgp, cgp_trim)):  # fmt: skip
        budget.step(f"simplifying {_TERM_NAMES[key]} and its parity")
        parts[key] = _univariate(key, expr, val, coeffs, forms[key])
    return BarrierDefinition(
        name=name,
        text=text,
        V=V,
        V_z=V_z,
        p=p,
        **parts,
        singular=singular,
        V_inf_coeff=V_inf,
        Upsilon_inf_coeff=Ups_inf,
        inf_reason=reason,
    )


def p_mp(p: sympy.Rational) -> Any:
    """``p`` as an mpmath number."""
    return mpmath.mpf(p.p) / p.q


def ctx_function(args: tuple[sympy.Symbol, ...], expr: sympy.Expr, ctx: Any) -> Callable[..., Any]:
    """``expr`` as a function of ``args`` evaluated in the mpmath context ``ctx`` (``mp`` or
    ``iv``: rigorous enclosures), with the names of the whitelist grammar bound to ``ctx``."""
    return sympy.lambdify(args, expr, modules=[_ctx_namespace(ctx), "mpmath"])
