"""Rigorous sign of a function ``u(E)`` on the open set ``0 < |E| < 1``, for any barrier.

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
   ``|c_m| > sum_i |c_i| s^(i-m) + R s^(N-m)``. ``s`` is halved (down to ``2^-40``) until
   this holds (or the part is reported as resting on the leading term alone, not rigorous).
2. **Bisection**, ``s <= |E| <= 1 - delta``: boxes evaluated with :mod:`mpmath.iv`; a box
   whose enclosure has the required sign is proven, a box whose enclosure has the opposite
   sign is a certified counterexample, any other box is split.
3. **Boundary part**, ``1 - delta <= |E| < 1``, i.e. ``0 < d <= delta`` with ``d = 1 - |E|``:
   the closed form of ``u`` in ``d`` (substituted and rewritten without cancellation, as the
   barrier definition derives its own forms) is bisected on boxes of ``d`` split
   geometrically. The last box ``[0, b]`` reaches the boundary; it is proven by one of
   (a) an enclosure of ``u`` on ``[0, b]`` of the required sign (interval arithmetic extends
   ``log`` and ``1/d`` to ``[0, b]`` with infinite ends), (b) ``u(b)`` of the required sign and
   ``du/dd <= 0`` on ``[0, b]`` (``u`` does not decrease towards the boundary, so
   ``u(d) >= u(b)``), or (c) ``u(b)``, ``-u'(b)`` of the required sign and ``u'' >= 0`` on
   ``[0, b]``, or (d) the enclosure after the poles of ``cot`` and ``csc`` are split off:
   each ``cot(x)`` or ``csc(x)`` whose argument vanishes at ``d = 0`` is written ``1/x + s``
   with ``|s| <= |x|/2`` for ``|x| <= 1`` (``1/x - cot x`` and ``csc x - 1/x`` have positive
   series coefficients, and are ``0.358 x`` and ``0.188 x`` at ``x = 1``), and the rational
   parts are combined over one denominator, so that ``1/d`` terms cancel symbolically
   (the tangent barrier). Otherwise it is cut at ``b 10^-BOUNDARY_STEP_DECADES`` and the inner
   part tried again, down to ``d = 10^-BOUNDARY_MIN_DECADES``; what is left then is reported as not
   covered (the result is ``undecided``, never ``certified``).

``certified`` therefore means: on the whole of ``0 < |E| < 1`` on the requested sides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mpmath
import sympy
from mpmath import iv, mpf, nstr

from .interval import workprec
from .methods.definition import D, E, ctx_function
from .methods.definition import _boundary_form as boundary_form  # the definition's own forms
from .methods.definition import _tidy as tidy_in_d

__all__ = ["SignResult", "certify_boundary", "certify_sign", "leading_term"]

#: Largest operation count of the ``N``-th derivative used for the remainder.
MAX_DERIVATIVE_OPS: int = 6000
#: Series orders tried when looking for the leading term.
SERIES_ORDERS: tuple[int, ...] = (8, 16, 32)
#: Extra Taylor terms beyond the leading one.
EXTRA_TERMS: int = 4
#: Radii ``s`` tried for the Taylor part, halved from 1/2 to 2^-40: a small leading
#: coefficient (a candidate that dips below 0 at ``E = 0.01``) needs a small radius, and the
#: radius is where the bisection begins, so stopping early would leave ``(0, s]`` unexamined.
RADII: tuple[float, ...] = tuple(2.0**-j for j in range(1, 41))
#: Working precision of the interval evaluations [bits].
PRECISION: int = 96
#: Smallest box before an undecided box is given up.
MIN_WIDTH: float = 1e-12
#: Boundary part: decades cut off the last box ``[0, b]`` at each step.
BOUNDARY_STEP_DECADES: int = 8
#: Boundary part: the last box is given up at ``d = 10^-BOUNDARY_MIN_DECADES``.
BOUNDARY_MIN_DECADES: int = 400
#: Boundary part: budget of interval evaluations per side.
BOUNDARY_MAX_BOXES: int = 4000
#: Boundary part: smallest relative width ``(b - a)/a`` of a box of ``d`` before it is given up.
BOUNDARY_MIN_RELATIVE_WIDTH: float = 1e-9


@dataclass
class SignResult:
    """Outcome of :func:`certify_sign`.

    Attributes
    ----------
    status : str
        ``"certified"`` (rigorous on ``0 < |E| < 1``, the requested sides), ``"passed"`` (rigorous
        but short of that: the boundary part not attempted, or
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


def _enclose(fn: Any, x: Any) -> tuple[Any, Any] | None:
    """``(low, high)`` of the enclosure of ``fn`` on ``x`` (``None``: no valid enclosure)."""
    try:
        value = _enclosure(fn(x))
        low, high = mpf(value.a), mpf(value.b)
    except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
        return None
    if mpmath.isnan(low) or mpmath.isnan(high):
        return None
    return low, high


def _good(bounds: tuple[Any, Any] | None, strict: bool) -> bool:
    """Whether an enclosure has the required sign (``> 0``, or ``>= 0`` if not strict)."""
    if bounds is None:
        return False
    low = bounds[0]
    return bool(low > 0 or (low >= 0 and not strict))


def _bad(bounds: tuple[Any, Any] | None, strict: bool) -> bool:
    """Whether an enclosure certifies the opposite sign."""
    if bounds is None:
        return False
    high = bounds[1]
    return bool(mpmath.isfinite(high) and (high < 0 or (high <= 0 and strict)))


def _split_poles(form: sympy.Expr) -> tuple[Any, list[Any]] | None:
    """``form`` with ``cot(x)``, ``csc(x)`` (``x -> 0`` as ``d -> 0``) written ``1/x + s_i``, as
    an interval function of ``(d, s_1, ...)``, and the functions ``x_i(d)``; ``None`` if none."""
    atoms = sorted((a for a in form.atoms(sympy.cot, sympy.csc)
                    if sympy.simplify(a.args[0].subs(D, 0)) == 0), key=sympy.default_sort_key)
    if not atoms:
        return None
    syms = sympy.symbols(f"_s0:{len(atoms)}", real=True)
    split = form.xreplace({a: 1 / a.args[0] + s for a, s in zip(atoms, syms, strict=True)})
    num, den = sympy.fraction(sympy.cancel(sympy.together(split)))
    split = num / sympy.factor(den)  # a factored denominator keeps its sign in intervals
    fn = ctx_function((D, *syms), split, iv)
    return fn, [ctx_function((D,), a.args[0], iv) for a in atoms]


def _last_box(fns: list[Any], b: Any, strict: bool, poles: Any = None) -> str | None:
    """Try to prove the sign of ``u`` on ``(0, b]`` (module notes, boundary part (a)-(d))."""
    u, du, ddu = fns
    whole = iv.mpf([0, b])
    if _good(_enclose(u, whole), strict):
        return "enclosure of u on [0, b]"
    if poles is not None:
        fn, args = poles
        radii = []
        for x in args:
            bounds = _enclose(x, whole)
            if bounds is None:
                break
            radii.append(max(abs(bounds[0]), abs(bounds[1])))
        if len(radii) == len(args) and all(r <= 1 for r in radii):
            rests = [iv.mpf([-r / 2, r / 2]) for r in radii]
            if _good(_enclose(lambda d: fn(d, *rests), whole), strict):
                return "enclosure on [0, b] with cot x = 1/x + s, |s| <= |x|/2 split off"
    at_b = _enclose(u, iv.mpf(b))
    if not _good(at_b, strict) or du is None:
        return None
    d1 = _enclose(du, whole)
    if d1 is not None and d1[1] <= 0:
        return "u(b) of the sign, du/dd <= 0 on [0, b]"
    if ddu is None:
        return None
    d1b = _enclose(du, iv.mpf(b))
    d2 = _enclose(ddu, whole)
    if d1b is not None and d1b[1] <= 0 and d2 is not None and d2[0] >= 0:
        return "u(b) of the sign, du/dd(b) <= 0, d2u/dd2 >= 0 on [0, b]"
    return None


def certify_boundary(
    u: sympy.Expr,
    sign: int,
    *,
    strict: bool,
    delta: float,
    max_boxes: int = BOUNDARY_MAX_BOXES,
    form: sympy.Expr | None = None,
) -> dict[str, Any]:
    """Certify the sign of ``u`` on ``1 - delta <= sign E < 1`` in ``d = 1 - |E|`` (module
    notes, part 3).

    Parameters
    ----------
    u : sympy.Expr
        A function of :data:`~ubf_verify.methods.definition.E`.
    sign : {1, -1}
        The side of ``E``.
    strict : bool
        ``> 0`` or ``>= 0``.
    delta : float
        The part covers ``0 < d <= delta``.
    max_boxes : int
        Interval-evaluation budget.
    form : sympy.Expr, optional
        The closed form of ``u`` in :data:`~ubf_verify.methods.definition.D` on this side
        (default: derived from ``u`` as the definition derives its own).

    Returns
    -------
    dict
        ``status`` (``"certified"``, ``"failed"`` or ``"undecided"``), ``covered`` (the set
        proven, as text), ``uncovered`` (``None`` or the part left), ``witness`` (a box of
        ``d`` with the wrong sign) and counts.
    """
    side = "E > 0" if sign > 0 else "E < 0"
    out: dict[str, Any] = {"side": side, "status": "undecided", "witness": None,
                           "uncovered": f"0 < d <= {delta:g}"}  # fmt: skip
    try:
        form = boundary_form(u, sign) if form is None else form
        du = tidy_in_d(sympy.diff(form, D))
        ddu = tidy_in_d(sympy.diff(du, D))
        fns = [ctx_function((D,), e, iv) for e in (form, du, ddu)]
        poles = _split_poles(form)
    except Exception as exc:  # noqa: BLE001 - sympy can fail in many ways on user input
        out["reason"] = f"no closed form in d = 1 - |E|: {type(exc).__name__}"
        return out
    out["u(d)"] = str(form)
    proven = evaluations = 0
    undecided: list[list[str]] = []
    witness = None
    last_reason = None
    b = mpf(delta)
    stack: list[tuple[Any, Any]] = []
    floor = mpf(10) ** -BOUNDARY_MIN_DECADES
    with workprec(PRECISION):
        while True:  # the last box [0, b], cut towards the boundary
            evaluations += 3
            last_reason = _last_box(fns, b, strict, poles)
            if last_reason is not None:
                break
            if b <= floor or evaluations >= max_boxes:
                break
            cut = b * mpf(10) ** -BOUNDARY_STEP_DECADES
            stack.append((cut, b))
            b = cut
        while stack:
            a, c = stack.pop()
            if evaluations >= max_boxes:
                undecided.append([nstr(a, 6), nstr(c, 6)])
                undecided += [[nstr(x, 6), nstr(y, 6)] for x, y in stack[:4]]
                stack.clear()
                break
            evaluations += 1
            bounds = _enclose(fns[0], iv.mpf([a, c]))
            if _good(bounds, strict):
                proven += 1
                continue
            if _bad(bounds, strict):
                if witness is None:
                    witness = {"d": [nstr(a, 8), nstr(c, 8)],
                               "E": [float(sign * (1 - c)), float(sign * (1 - a))],
                               "value": [nstr(bounds[0], 6), nstr(bounds[1], 6)]}  # fmt: skip
                continue
            if c - a <= BOUNDARY_MIN_RELATIVE_WIDTH * a:
                if len(undecided) < 5:
                    undecided.append([nstr(a, 6), nstr(c, 6)])
                continue
            mid = mpmath.sqrt(a * c) if c > 4 * a else (a + c) / 2
            stack.extend([(mid, c), (a, mid)])
    out.update(evaluations=evaluations, proven_boxes=proven, precision_bits=PRECISION)
    if witness is not None:
        out.update(status="failed", witness=witness)
        return out
    if last_reason is None:
        undecided.insert(0, ["0", nstr(b, 6)])
    if undecided:
        out["undecided_d"] = undecided[:5]
        out["uncovered"] = "d in " + ", ".join(f"[{x}, {y}]" for x, y in undecided[:5])
        return out
    out.update(status="certified", uncovered=None, last_box=f"0 < d <= {nstr(b, 6)}",
               last_box_argument=last_reason, covered=f"1 - {delta:g} <= |E| < 1 ({side})")
    return out


def certify_sign(
    u: sympy.Expr,
    *,
    strict: bool,
    sides: tuple[int, ...] = (1, -1),
    delta: float = 1e-9,
    max_boxes: int = 20000,
    boundary: bool = True,
) -> SignResult:
    """Certify ``u(E) > 0`` (``strict``) or ``u(E) >= 0`` on ``0 < +-E < 1``.

    The Taylor part and the bisection in ``E`` cover ``0 < |E| <= 1 - delta``, the boundary
    part (:func:`certify_boundary`) ``1 - delta <= |E| < 1``; ``certified`` needs all three.

    Parameters
    ----------
    u : sympy.Expr
        A function of :data:`~ubf_verify.methods.definition.E` alone.
    strict : bool
        ``>`` or ``>=``.
    sides : tuple of int
        ``1`` for ``0 < E``, ``-1`` for ``E < 0``.
    delta : float
        The bisection in ``E`` ends at ``|E| = 1 - delta``, where the boundary part begins.
    max_boxes : int
        Budget of the bisection, per side.
    boundary : bool
        Whether to run the boundary part (``False``: the domain ends at ``1 - delta``, and
        the evidence says so).

    Returns
    -------
    SignResult
        ``evidence["covered"]`` is the set the certificate covers; ``evidence["uncovered"]``
        what is left of ``0 < |E| < 1`` (``None`` when nothing is).
    """
    names = ["E > 0" if s > 0 else "E < 0" for s in sides]
    evidence: dict[str, Any] = {"domain": "0 < |E| < 1" if boundary else
                                f"0 < |E| <= 1 - {delta:g}", "strict": strict,
                                "sides": names, "precision_bits": PRECISION,
                                "delta": delta}  # fmt: skip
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
    uncovered = []
    boundary_open = False
    if boundary:
        parts = {}
        for s in sides:
            name = "E > 0" if s > 0 else "E < 0"
            # the boundary part begins exactly where the bisection ended: ``1 - (1 - delta)``
            # is exact in binary, while ``1 - delta`` was rounded (a sliver of one ulp)
            part = certify_boundary(u, s, strict=strict, delta=1.0 - (1.0 - delta))
            parts[name] = {k: v for k, v in part.items() if k != "witness"}
            if part["status"] == "failed":
                evidence["boundary_part"] = parts
                return SignResult("failed", evidence, {"box": part["witness"],
                                                       "near": "|E| = 1"})  # fmt: skip
            if part["status"] != "certified":
                boundary_open = True
                uncovered.append(f"{name}: {part['uncovered']} (|E| = 1 - d)")
        evidence["boundary_part"] = parts
    else:
        uncovered += [f"{n}: 1 - {delta:g} < |E| < 1 (not attempted)" for n in names]
    if undecided:
        uncovered.append("undecided boxes of the bisection in E (see bisection)")
    if not taylor["rigorous"]:
        uncovered.append(f"0 < |E| <= {radius:g}: the Taylor part rests on the leading term")
    evidence["covered"] = f"0 < |E| < 1 ({', '.join(names)})" if not uncovered else None
    evidence["uncovered"] = uncovered or None
    if undecided or boundary_open:
        return SignResult("undecided", evidence)
    if not boundary:
        return SignResult("passed", evidence)
    return SignResult("certified" if taylor["rigorous"] else "passed", evidence)
