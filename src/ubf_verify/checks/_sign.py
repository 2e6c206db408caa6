"""Rigorous sign of a function ``u(E)`` on ``0 < |E| <= 1 - delta``, for any barrier.

Several claims reduce, for a barrier ``V = k^p f(E)``, to the sign of one function of ``E``
alone: ``f > 0`` (the barrier property), ``f - E^2/2 >= 0`` (Theorem 1's lower bound with
``p = 2``), ``E f'(E) >= 0`` (inequality (22)). Such a function usually vanishes at ``E = 0``
to some order ``m``, where interval arithmetic alone cannot decide its sign (the enclosure of
a difference of two terms of size ``E^2`` is wider than the difference ``~ E^m``). The
certificate therefore has two parts:

1. **Taylor part**, ``0 < |E| <= s``: with the exact Taylor coefficients ``c_m, ..., c_{N-1}``
   (sympy) and the Lagrange remainder ``|u^(N)(xi)| / N!`` bounded by interval arithmetic on
   ``[-s, s]``, ``u(E) = E^m (c_m + sum_i c_i E^(i-m) + theta R E^(N-m))`` with
   ``|theta| <= 1``, so ``u`` has the sign of ``c_m E^m`` on ``0 < |E| <= s`` when
   ``|c_m| > sum_i |c_i| s^(i-m) + R s^(N-m)``. ``s`` is halved until this holds (or the
   part is reported as resting on the leading term alone, not rigorous).
2. **Bisection**, ``s <= |E| <= 1 - delta``: boxes evaluated with :mod:`mpmath.iv`; a box
   whose enclosure has the required sign is proven, a box whose enclosure has the opposite
   sign is a certified counterexample, any other box is split.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mpmath
import sympy
from mpmath import iv, mpf, nstr

from ..interval import workprec
from ..methods.definition import E, ctx_function

__all__ = ["SignResult", "certify_sign", "leading_term"]

#: Largest operation count of the ``N``-th derivative used for the remainder.
MAX_DERIVATIVE_OPS: int = 6000
#: Series orders tried when looking for the leading term.
SERIES_ORDERS: tuple[int, ...] = (8, 16, 32)
#: Extra Taylor terms beyond the leading one.
EXTRA_TERMS: int = 4
#: Radii ``s`` tried for the Taylor part.
RADII: tuple[float, ...] = (0.5, 0.25, 0.125, 1 / 16, 1 / 32, 1 / 64)
#: Working precision of the interval evaluations [bits].
PRECISION: int = 96
#: Smallest box before an undecided box is given up.
MIN_WIDTH: float = 1e-12


@dataclass
class SignResult:
    """Outcome of :func:`certify_sign`.

    Attributes
    ----------
    status : str
        ``"certified"`` (rigorous on the stated domain), ``"passed"`` (bisection rigorous but
        the Taylor part rests on the leading term), ``"failed"`` (a certified point or box of
        the wrong sign, in ``witness``), ``"identically zero"`` (``u = 0``) or
        ``"undecided"``.
    evidence : dict
        Leading term, Taylor part, bisection counts, domain.
    witness : dict or None
        Where the sign is wrong.
    """

    status: str
    evidence: dict[str, Any] = field(default_factory=dict)
    witness: dict[str, Any] | None = None


def leading_term(u: sympy.Expr) -> tuple[int, sympy.Expr] | None:
    """``(m, c_m)`` with ``u = c_m E^m + O(E^(m+1))`` at 0 (exact), or ``None`` when ``u``
    vanishes to every order tried."""
    for order in SERIES_ORDERS:
        s = sympy.series(u, E, 0, order).removeO()
        poly = sympy.Poly(sympy.expand(s), E)
        terms = sorted((power, c) for (power,), c in poly.terms() if c != 0)
        if terms:
            return terms[0]
    return None


def _enclosure(value: Any) -> Any:
    """An interval from what a lambdified expression returns (a constant is a plain number)."""
    return value if hasattr(value, "a") else iv.mpf(value)


def _iv_const(c: sympy.Expr) -> Any:
    """A rigorous enclosure of the exact real constant ``c``."""
    if c.is_Rational:
        return iv.mpf(int(c.p)) / int(c.q)
    x = mpf(str(sympy.N(c, 60)))
    eps = abs(x) * mpf(10) ** -50 + mpf(10) ** -300
    return iv.mpf([x - eps, x + eps])


def _taylor_part(u: sympy.Expr, m: int) -> dict[str, Any]:
    N = m + EXTRA_TERMS
    s = sympy.series(u, E, 0, N).removeO()
    poly = sympy.Poly(sympy.expand(s), E)
    coeffs = {int(power): c for (power,), c in poly.terms()}
    out: dict[str, Any] = {"terms": N - m, "rigorous": False}
    try:
        der = sympy.diff(u, E, N)
        if sympy.count_ops(der) > MAX_DERIVATIVE_OPS:
            out["reason"] = f"the {N}-th derivative is too large for the remainder bound"
            return out
        fn = ctx_function((E,), der, iv)
    except Exception as exc:  # noqa: BLE001 - sympy can fail in many ways on user input
        out["reason"] = f"no remainder bound: {type(exc).__name__}"
        return out
    with workprec(PRECISION):
        cm = _iv_const(coeffs[m])
        others = [(i, _iv_const(c)) for i, c in coeffs.items() if i > m]
        for radius in RADII:
            r = mpf(radius)
            try:
                value = _enclosure(fn(iv.mpf([-r, r])))
                bound = max(abs(mpf(value.a)), abs(mpf(value.b)))
            except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
                continue
            if not mpmath.isfinite(bound):
                continue
            R = iv.mpf(bound) / math.factorial(N)
            tail = R * iv.mpf(r) ** (N - m)
            for i, c in others:
                tail += abs(c) * iv.mpf(r) ** (i - m)
            margin = abs(cm) - tail
            if mpf(margin.a) > 0:
                out.update(rigorous=True, radius=radius, remainder_bound=nstr(mpf(R.b), 6),
                           margin=nstr(mpf(margin.a), 6))  # fmt: skip
                return out
    out["reason"] = "the remainder bound does not close at any radius tried"
    return out


def _bisect(fn: Any, lo: float, hi: float, sign: int, strict: bool, max_boxes: int) -> dict:
    """Bisect ``[lo, hi]``: every box of ``sign * u`` must be ``> 0`` (``>= 0`` if not strict)."""
    proven = failed = undecided = evaluations = 0
    witness = None
    undecided_boxes: list[list[float]] = []
    stack = [(mpf(lo), mpf(hi))]
    with workprec(PRECISION):
        while stack:
            a, b = stack.pop()
            if evaluations >= max_boxes:
                undecided += 1 + len(stack)
                undecided_boxes.append([float(a), float(b)])
                break
            evaluations += 1
            try:
                value = _enclosure(sign * fn(iv.mpf([a, b])))
                low, high = mpf(value.a), mpf(value.b)
                ok = mpmath.isfinite(low) and mpmath.isfinite(high)
            except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
                ok = False
            if ok and (low > 0 or (low >= 0 and not strict)):
                proven += 1
                continue
            if ok and (high < 0 or (high <= 0 and strict)):
                failed += 1
                if witness is None:
                    witness = {"E": [float(a), float(b)], "value": [nstr(sign * low, 6),
                                                                    nstr(sign * high, 6)]}
                continue
            if b - a < MIN_WIDTH:
                undecided += 1
                if len(undecided_boxes) < 5:
                    undecided_boxes.append([float(a), float(b)])
                continue
            mid = (a + b) / 2
            stack.extend([(mid, b), (a, mid)])
    return {"proven_boxes": proven, "failed_boxes": failed, "undecided_boxes": undecided,
            "evaluations": evaluations, "undecided_examples": undecided_boxes,
            "witness": witness}  # fmt: skip


def _point_witness(fn: Any, m: int, sign_side: int, want: int) -> dict[str, Any] | None:
    """A certified point ``E = sign_side 2^-j`` where ``u`` has the sign opposite to ``want``."""
    for j in range(1, 40):
        e = sign_side * mpf(2) ** -j
        with workprec(PRECISION + 8 * j * max(1, m)):
            try:
                value = _enclosure(want * fn(iv.mpf(e)))
            except (ZeroDivisionError, ValueError, OverflowError, TypeError):
                continue
            if mpf(value.b) < 0:
                return {"E": float(e), "value": nstr(want * mpf(value.b), 6)}
    return None


def certify_sign(
    u: sympy.Expr,
    *,
    strict: bool,
    sides: tuple[int, ...] = (1, -1),
    delta: float = 1e-9,
    max_boxes: int = 20000,
) -> SignResult:
    """Certify ``u(E) > 0`` (``strict``) or ``u(E) >= 0`` on ``0 < +-E <= 1 - delta``.

    Parameters
    ----------
    u : sympy.Expr
        A function of :data:`~ubf_verify.methods.definition.E` alone.
    strict : bool
        ``>`` or ``>=``.
    sides : tuple of int
        ``1`` for ``0 < E``, ``-1`` for ``E < 0``.
    delta : float
        The domain ends at ``|E| = 1 - delta``.
    max_boxes : int
        Budget of the bisection, per side.

    Returns
    -------
    SignResult
    """
    evidence: dict[str, Any] = {"domain": f"0 < |E| <= 1 - {delta:g}", "strict": strict,
                                "sides": ["E > 0" if s > 0 else "E < 0" for s in sides],
                                "precision_bits": PRECISION}  # fmt: skip
    if sympy.simplify(u) == 0:
        evidence["u"] = "0"
        return SignResult("identically zero", evidence)
    fn = ctx_function((E,), u, iv)
    lead = leading_term(u)
    if lead is None:
        evidence["leading_term"] = f"none up to E**{SERIES_ORDERS[-1]}"
        taylor = {"rigorous": False, "radius": RADII[-1], "reason": "no leading term"}
        m = SERIES_ORDERS[-1]
    else:
        m, c = lead
        evidence["leading_term"] = f"{c}*E**{m}"
        for s in sides:
            side_sign = sympy.sign(c) * (1 if s > 0 or m % 2 == 0 else -1)
            if side_sign < 0:
                w = _point_witness(fn, m, s, 1)
                return SignResult("failed", evidence, {
                    "near_E_0": f"u ~ {c}*E**{m} is negative for {'E > 0' if s > 0 else 'E < 0'}",
                    **({"point": w} if w else {}),
                })  # fmt: skip
        taylor = _taylor_part(u, m)
    evidence["taylor_part"] = taylor
    radius = taylor.get("radius", RADII[-1]) if taylor["rigorous"] else RADII[-1]
    evidence["taylor_radius"] = radius
    bis: dict[str, Any] = {}
    witness = None
    undecided = False
    for s in sides:
        lo, hi = (radius, 1 - delta) if s > 0 else (-(1 - delta), -radius)
        res = _bisect(fn, lo, hi, 1, strict, max_boxes)
        bis["E > 0" if s > 0 else "E < 0"] = {k: v for k, v in res.items() if k != "witness"}
        witness = witness or res["witness"]
        undecided |= res["undecided_boxes"] > 0
    evidence["bisection"] = bis
    if witness is not None:
        return SignResult("failed", evidence, {"box": witness})
    if undecided:
        return SignResult("undecided", evidence)
    return SignResult("certified" if taylor["rigorous"] else "passed", evidence)
