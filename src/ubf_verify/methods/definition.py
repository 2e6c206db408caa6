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
import os
import pickle
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mpmath
import sympy

from ..errors import UserInputError
from ..expressions import ALLOWED_FUNCTIONS, ExpressionError, parse_expression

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

#: Normalised error ``E = z / k`` [-] (Eq. (7)).
E = sympy.Symbol("E", real=True)
#: Selected bound ``k`` (Eq. (6)) [m or rad].
K = sympy.Symbol("k", positive=True)
#: Position error of one axis ``z = z1_i`` [m or rad].
Z = sympy.Symbol("z", real=True)
#: Distance to the boundary ``d = 1 - |E|`` [-].
D = sympy.Symbol("d", positive=True)

#: Powers of ``E`` in the series of ``f`` (enough for the switch points of the kernels).
SERIES_ORDER = 120
#: Decimal digits of the series coefficients before rounding to double.
_COEFF_DPS = 40
#: Largest accepted size (operation count) of a derived expression.
MAX_DERIVED_OPS = 4000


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
        elif sympy.simplify(self.minus - self.plus) == 0:
            parity = 1
        elif sympy.simplify(self.minus + self.plus) == 0:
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


def _guard(expr: sympy.Expr, where: str, what: str) -> sympy.Expr:
    if _ops(expr) > MAX_DERIVED_OPS:
        raise BarrierDefinitionError(
            f"{where}: {what} has more than {MAX_DERIVED_OPS} operations; simplify V"
        )
    return expr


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
    """Rewrite a form in ``d`` so that terms growing like ``1/d`` cancel symbolically.

    The outermost transcendental subexpressions (``log(...)``, ``cot(...)``) are held as
    symbols, the rest is brought to one fraction whose numerator is collected by powers of
    them with factored coefficients: ``-c1 c6 + 2 c4 + ...`` of a raw derivative becomes
    ``((d - 1)^2 + (-d^2 + 2 d - 2) L) / (d - 1)^2``, which does not cancel as ``d -> 0``.
    """

    def rational(e: sympy.Expr) -> bool:
        return bool(e.free_symbols) and e.is_rational_function(D)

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
        fb = _boundary_form(f, s)
        fpb = _tidy(-s * sympy.diff(fb, D))
        hb = _tidy(p * fb - s * (1 - D) * fpb)
        gb = _tidy(hb / fpb) if derive_n else sympy.Integer(0)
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
    """Taylor coefficients ``c_0 .. c_{order-1}`` of ``f(E)`` at 0, as mpmath numbers."""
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
        if len(coeffs) > candidate and all(
            c == 0 for j, c in enumerate(coeffs) if j % candidate
        ):
            step = candidate
            break
    kept = coeffs[::step]
    # drop trailing zeros beyond the accurate part
    while kept and kept[-1] == 0:
        kept = kept[:-1]
    if not kept:
        valuation, kept = 0, []
    expr = sympy.simplify(expr) if _ops(expr) < 200 else expr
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
    ratio = sympy.simplify(K * sympy.diff(V, K) / V)
    if ratio.free_symbols or not ratio.is_number:
        raise BarrierDefinitionError(
            f"{where}: V must be k**p times a function of E alone (as every barrier of the "
            f"literature is, e.g. (k**2/2)*log(1/(1-E**2)) or log(1/(1-E**2))/2); here "
            f"k*dV/dk / V = {ratio} depends on E or k"
        )
    p = sympy.nsimplify(ratio)
    f = sympy.simplify(V / K**p)
    if f.has(K):
        raise BarrierDefinitionError(f"{where}: V / k**{p} still depends on k")
    return p, f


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
        boxes = [(mpmath.mpf(lo), mpmath.mpf(hi)) for lo, hi in ranges]
        budget = 2000
        while boxes and budget:
            lo, hi = boxes.pop()
            budget -= 1
            try:
                value = fn(iv.mpf([lo, hi]))
                ends = (value.a, value.b) if hasattr(value, "a") else (mpmath.mpf(value),)
                ok = all(mpmath.isfinite(x) for x in ends)
            except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
                ok = False
            if ok:
                continue
            if hi - lo < 1e-9:
                mid = (lo + hi) / 2
                at = mid if forms is None or fn is parts[0][0] else sign * (1 - mid)
                raise BarrierDefinitionError(
                    f"{where}: {what} is not finite near E = {float(at):.6g}, inside the "
                    f"constraint set |E| < 1"
                )
            mid = (lo + hi) / 2
            boxes += [(lo, mid), (mid, hi)]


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
    return _define(text, name, where or f"barrier {name!r}: V", derive_n)


def _cache_file(text: str, name: str, derive_n: bool) -> Path | None:
    """Where the derivation of this text is kept between processes (``None``: no cache).

    The key covers the text, the options, this module's source and sympy's version, so a
    change to any of them derives anew. ``UBF_VERIFY_CACHE`` names the folder (default
    ``~/.cache/ubf-verify``); ``UBF_VERIFY_CACHE=off`` disables it.
    """
    root = os.environ.get("UBF_VERIFY_CACHE", "")
    if root.lower() in ("off", "0", "none"):
        return None
    folder = Path(root) if root else Path.home() / ".cache" / "ubf-verify"
    key = hashlib.sha256()
    for part in (text, name, str(derive_n), sympy.__version__, mpmath.__version__,
                 Path(__file__).read_text(encoding="utf-8")):  # fmt: skip
        key.update(part.encode("utf-8"))
        key.update(b"\0")
    return folder / "barriers" / f"{key.hexdigest()[:32]}.pickle"


@functools.lru_cache(maxsize=64)
def _define(text: str, name: str, where: str, derive_n: bool) -> BarrierDefinition:
    path = _cache_file(text, name, derive_n)
    if path is not None:
        try:
            with path.open("rb") as fh:
                cached = pickle.load(fh)  # noqa: S301 - the user's own cache folder
            if isinstance(cached, BarrierDefinition) and cached.text == text:
                return cached
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, TypeError):
            pass
    defn = _derive(text, name, where, derive_n)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            with tmp.open("wb") as fh:
                pickle.dump(defn, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except (OSError, pickle.PicklingError, TypeError, AttributeError):
            pass  # a read-only home or an unpicklable expression: derive next time again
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
    V = sympy.simplify(V_in.subs(Z, E * K)) if V_in.has(Z) else V_in
    if not V.has(E):
        raise BarrierDefinitionError(f"{where}: V does not depend on the error (E or z)")
    p, f = _separate(V, where)
    _guard(f, where, "f(E) = V / k**p")
    fp_expr = _guard(sympy.diff(f, E), where, "dV/dz")
    h_expr = _guard(p * f - E * fp_expr, where, "dV/dk")
    if fp_expr == 0:
        raise BarrierDefinitionError(f"{where}: dV/dz vanishes identically")
    forms = _boundary_forms(f, p, derive_n)
    _finite_on_open_set(f, where, "V", forms["f"])
    _finite_on_open_set(fp_expr, where, "dV/dz (Upsilon, Eq. (25))", forms["fp"])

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

    g_expr = sympy.simplify(h_expr / fp_expr) if derive_n else sympy.Integer(0)
    if derive_n:
        _guard(g_expr, where, "n")
        vg, cg = _divide(ch, cfp, terms)
        if cg and vg < 0:
            raise BarrierDefinitionError(
                f"{where}: n = k_dot (dV/dk)/(dV/dz) has no finite limit at z = 0 "
                f"(it grows like E**{vg}); use n = \"zero\" or another V"
            )
        cg_full = _shift(vg, cg) if cg else []
        _, cgp = _derivative(cg_full, 0) if cg_full else (0, [])
        vg2, cg_trim = _trim(cg_full)
        vgp, cgp_trim = _trim(cgp)
        _finite_on_open_set(g_expr, where, "n / k_dot (Remark 3)", forms["g"])
    else:
        vg2, cg_trim, vgp, cgp_trim = 0, [], 0, []
    gp_expr = _guard(sympy.diff(g_expr, E), where, "n_dot") if derive_n else sympy.Integer(0)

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

    return BarrierDefinition(
        name=name,
        text=text,
        V=V,
        V_z=sympy.simplify(V.subs(E, Z / K)),
        p=p,
        f=_univariate("f", f, vf, cf_trim, forms["f"]),
        fp=_univariate("fp", fp_expr, vfp, cfp_trim, forms["fp"]),
        h=_univariate("h", h_expr, vh, ch_trim, forms["h"]),
        g=_univariate("g", g_expr, vg2, cg_trim, forms["g"]),
        gp=_univariate("gp", gp_expr, vgp, cgp_trim, forms["gp"]),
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
