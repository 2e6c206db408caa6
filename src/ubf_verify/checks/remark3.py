"""Claim ``remark3``: the compensation term ``n_i`` of Remark 3 is finite and continuous.

``n = k_dot g(E)`` with ``g(E) = (1 - E^2) log(1/(1 - E^2))/E - E
= -sum_{j>=2} E^(2j-1)/(j (j-1))``. Since ``sum_{j>=2} 1/(j (j-1)) = 1``, the series gives
``|g(E)| <= |E|^3 < 1`` on ``|E| < 1``: ``n`` is bounded by ``|k_dot|`` on the whole constraint
set and tends to ``0`` as ``z1_i -> 0`` from either side, whichever bound (``k_l`` or
``k_u``) and rate the side selects.

The check tests the implementation :meth:`ubf_verify.barriers.Barrier.n` against these facts:

1. a hypothesis search over ``(z, k, k_dot)`` in the constraint set: ``n`` finite, within the
   bound ``|k_dot| |E|^3``, and equal to a high-precision evaluation of the closed form
   (``mpmath``, ``log1p``, precision growing as ``E -> 0``) within :data:`ULP_TOLERANCE`;
2. the one-sided limits at ``z = 0`` with ``k_l != k_u`` and ``k_dot_l != k_dot_u``;
3. the agreement of the series (used by the generated kernel near 0) with the
   closed form evaluated in floats, where the float closed form is well conditioned.

For any other barrier with the derived ``n = k_dot g(E)``, ``g = h / f'`` (spec section 8),
the limit at ``z = 0`` is decided from the exact Taylor series of ``g`` (sympy): ``g(0) = 0``
gives a continuous ``n`` with limit 0 from both sides; ``g(0) != 0`` a jump
``(k_dot_u - k_dot_l) g(0)`` wherever the two bounds move at different rates, which is the
counterexample. Parts 1 and 2 then run against the closed form ``k_dot g(E)`` evaluated in
mpmath (precision growing as ``E -> 0`` with the order of ``g``), with the bound
``|n| <= 2 |c| |k_dot| |E|^m`` from the leading term ``c E^m`` of ``g`` on ``|E| <= 0.01``.
A law with ``n = 0`` (as (39)) passes trivially: the implementation must give ``n = 0``.
"""

from __future__ import annotations

import math
from typing import Any

import mpmath
import numpy as np
import sympy
from hypothesis import strategies as st
from mpmath import log1p, mpf

from ..barriers import select_bound
from ..methods.definition import E as E_SYM
from ..methods.definition import ctx_function
from ..sign_certificate import leading_term
from ..strategies import constrained_points
from ._common import CheckResult, hypothesis_search, interval_precision, workprec
from ._subject import Subject, resolve_subject

__all__ = ["CONDITION_LIMIT", "ULP_TOLERANCE", "check"]

EPS = float(np.finfo(float).eps)
#: Accepted error of the float ``n`` against the exact value, in units of ``eps * |n|``.
ULP_TOLERANCE: float = 32.0
#: Absolute error accepted where the exact value is below the normal range [unit/s].
TINY: float = 1e-300
#: Smallest normal double; below it errors are absolute (``TINY``), not in ulps.
NORMAL_MIN: float = float(np.finfo(float).tiny)
#: Largest condition number of the float closed form for the comparison of part 3.
CONDITION_LIMIT: float = 100.0
#: ``|E|`` below which the leading-term bound of a general barrier's ``n`` is tested.
NEAR_ZERO: float = 1e-2
#: Bounds and rates of the continuity test at ``z = 0`` (``k_l, k_u, k_dot_l, k_dot_u``).
CONTINUITY_BOUNDS: tuple[float, float, float, float] = (0.9, 1.3, 0.2, -0.35)


def _g_exact(E: float | Any) -> Any:
    """``g(E)`` in mpmath (``E`` an mpf or float), accurate at the current precision."""
    E = mpf(E)
    w = E * E
    return (1 - w) * (-log1p(-w)) / E - E


class _Law:
    """What parts 1 and 2 need of one barrier's ``n``: exact values, the bound near 0."""

    def __init__(self, sub: Subject) -> None:
        self.sub = sub
        self.paper = sub.paper == "universal"
        self.g_expr = sub.definition.g.expr
        lead = leading_term(self.g_expr) if sub.derive_n else None
        self.m, self.c = (int(lead[0]), lead[1]) if lead is not None else (0, sympy.Integer(0))
        self.c_abs = float(abs(sympy.N(self.c, 30)))
        self._g = ctx_function((E_SYM,), self.g_expr, mpmath.mp)

    def g(self, E: Any) -> Any:
        """``g(E)`` at the current precision (the paper's log1p form for the universal)."""
        return _g_exact(E) if self.paper else self._g(mpf(E))

    def bits(self, E: float) -> int:
        return 2 * interval_precision(E, order=self.m + 1)

    def bound(self, E: Any) -> Any | None:
        """Upper bound of ``|g(E)|``: ``|E|^3`` (universal, everywhere), ``2 |c| |E|^m`` near 0."""
        if self.paper:
            return abs(E) ** 3
        if abs(E) <= NEAR_ZERO:
            return 2 * self.c_abs * abs(E) ** self.m
        return None


def _n_exact(law: _Law, z: float, k: float, k_dot: float) -> Any:
    with workprec(law.bits(z / k)):
        E = mpf(z) / mpf(k)
        return +(k_dot * law.g(E)) if z != 0 else mpf(0)


def _evaluate(law: _Law, example: tuple[tuple[float, float], float]):
    (z, k), k_dot = example
    sub = law.sub
    n = float(sub.barrier.n(z, k, k_dot))
    info: dict[str, Any] = {"z": z, "k": k, "k_dot": k_dot, "E": z / k, "n": n}
    if not math.isfinite(n):
        return "fail", math.nan, info | {"reason": "n is not finite"}
    if not sub.derive_n:
        ok = n == 0.0
        return ("ok" if ok else "fail"), 0.0, info | {"reason": "n must be 0 (n = zero)"}
    exact = _n_exact(law, z, k, k_dot)
    with workprec(law.bits(z / k)):
        g_bound = law.bound(mpf(z) / mpf(k))
        bound = None if g_bound is None else abs(mpf(k_dot)) * g_bound
        err = abs(mpf(n) - exact)
        allowed = ULP_TOLERANCE * EPS * abs(exact) + TINY
        within_bound = bound is None or abs(mpf(n)) <= bound * (1 + 4 * EPS) + TINY
        normal = abs(exact) >= NORMAL_MIN
        ulps = float(err / (EPS * abs(exact))) if normal else 0.0
    info["error_ulps"] = ulps
    if not within_bound:
        return "fail", math.nan, info | {"reason": "|n| above the bound near 0"}
    if err > allowed:
        return "fail", math.nan, info | {"reason": f"error {ulps:.3g} ulps > {ULP_TOLERANCE}"}
    return "ok", -ulps, info


def _continuity(law: _Law) -> dict[str, Any]:
    kl, ku, kdl, kdu = CONTINUITY_BOUNDS
    b = law.sub.barrier
    mags = 0.5 * 10.0 ** -np.arange(0, 301, dtype=float)
    out: dict[str, Any] = {"k_l": kl, "k_u": ku, "k_dot_l": kdl, "k_dot_u": kdu}
    ok = True
    for side, sign in (("from_above", 1.0), ("from_below", -1.0)):
        z = sign * mags
        k, _, kd = select_bound(z, kl, ku, (kdl, kdu))
        n = np.asarray(b.n(z, k, kd), float)
        absn = np.abs(n)
        E = np.abs(z / k)
        tested = E <= (1.0 if law.paper else NEAR_ZERO)
        coef, power = (1.0, 3) if law.paper else (2 * law.c_abs, law.m)
        monotone = bool(np.all(np.diff(absn[tested]) <= 0.0))
        bound_ok = bool(np.all(absn[tested] <= np.abs(kd[tested]) * coef * E[tested] ** power
                               * (1 + 4 * EPS) + TINY))  # fmt: skip
        out[side] = {"z": [float(z[i]) for i in (0, 5, 10, 100, 300)],
                     "n": [float(n[i]) for i in (0, 5, 10, 100, 300)],
                     "abs_n_nonincreasing_as_z_to_0": monotone,
                     "within_bound": bound_ok,
                     "bound": f"|k_dot| * {coef:.6g} * |E|^{power}",
                     "n_at_smallest_z": float(n[-1])}  # fmt: skip
        ok &= monotone and bound_ok and bool(np.all(np.isfinite(n)))
        if law.m >= 1 or not law.sub.derive_n:
            ok &= abs(float(n[-1])) <= TINY
    n0 = float(b.n(0.0, kl, kdl))
    out["n_at_0"] = n0
    out["holds"] = bool(ok and n0 == 0.0)
    return out


def _series_vs_closed_form(seed: int) -> dict[str, Any]:
    """``barriers.g`` (series near 0) against the closed form in mpmath and in floats."""
    rng = np.random.default_rng(seed)
    E = np.concatenate([rng.uniform(-1.0, 1.0, 400), 10.0 ** -rng.uniform(0, 300, 200),
                        1.0 - 10.0 ** -rng.uniform(0.1, 15.5, 100)])  # fmt: skip
    E = E[(E != 0.0) & (np.abs(E) < 1.0)]
    # g(E) = n / k_dot at k = 1: the generated kernel (series near 0, closed form in d above)
    gf = np.asarray(resolve_subject("universal").barrier.n(E, 1.0, 1.0), float)
    worst_mp = 0.0
    where_mp = None
    for e, gv in zip(E, gf, strict=True):
        with workprec(2 * interval_precision(float(e))):
            ex = _g_exact(float(e))
            if ex == 0:
                continue
            err = float(abs((mpf(gv) - ex) / ex)) / EPS if abs(ex) > 1e-290 else 0.0
        if err > worst_mp:
            worst_mp, where_mp = err, float(e)
    keep = np.abs(gf) >= NORMAL_MIN
    E, gf = E[keep], gf[keep]
    with np.errstate(all="ignore"):
        w = E * E
        L = -np.log1p(-w)
        closed = (1 - w) * L / E - E
        cond = (np.abs((1 - w) * L / E) + np.abs(E)) / np.abs(gf)
        rel = np.abs(closed - gf) / np.abs(gf)
    overlap = cond <= CONDITION_LIMIT
    tol = 8.0 * EPS * cond
    bad = overlap & (rel > tol)
    tiny = np.abs(E) < 1e-6
    return {
        "points": int(E.size),
        "float_g_vs_mpmath_worst_ulps": worst_mp, "at_E": where_mp,
        "overlap_region": f"condition number of the float closed form <= {CONDITION_LIMIT:g}",
        "overlap_points": int(overlap.sum()),
        "overlap_abs_E_range": [float(np.abs(E[overlap]).min()), float(np.abs(E[overlap]).max())]
        if overlap.any() else None,
        "float_closed_form_vs_g_worst_ratio_to_tolerance":
            float(np.max(rel[overlap] / tol[overlap])) if overlap.any() else None,
        "tolerance": "8 eps * condition number",
        "disagreements": int(bad.sum()),
        "naive_closed_form_relative_error_for_abs_E_below_1e-6":
            float(np.nanmax(rel[tiny])) if tiny.any() else None,
        "holds": bool(worst_mp <= ULP_TOLERANCE and not bad.any()),
    }  # fmt: skip


def _limit_at_zero(law: _Law) -> dict[str, Any]:
    """The exact limit of ``g = n / k_dot`` at ``E = 0`` from the Taylor series of ``g``."""
    if not law.sub.derive_n:
        return {"n": "0 by design (n = zero, as (39))", "holds": True}
    g0 = law.c if law.m == 0 else sympy.Integer(0)
    kl, ku, kdl, kdu = CONTINUITY_BOUNDS
    out = {"g_leading_term": f"{law.c}*E**{law.m}", "g(0)": str(g0),
           "method": "Taylor series of g = h/f' at E = 0 (sympy, exact)"}  # fmt: skip
    if g0 == 0:
        return out | {"holds": True, "limit_of_n_at_0": "0 from both sides"}
    jump = float(sympy.N(g0)) * (kdu - kdl)
    return out | {"holds": False, "limit_from_above": f"k_dot_u * {g0}",
                  "limit_from_below": f"k_dot_l * {g0}",
                  "jump_at_0_for_the_test_rates": jump}  # fmt: skip


def check(*, barrier: Any = "universal", examples: int = 200, seed: int = 0,
          **_: object) -> CheckResult:  # fmt: skip
    """Check Remark 3 for the implemented ``n`` (see the module notes).

    Returns
    -------
    CheckResult
        ``passed`` when no counterexample is found in any part, ``failed`` with the first.
    """
    sub = resolve_subject(barrier)
    law = _Law(sub)
    strategy = st.tuples(
        constrained_points(k_min=1e-6, k_max=1e6), st.floats(-1e3, 1e3, allow_subnormal=False)
    )
    search = hypothesis_search(
        strategy, lambda ex: _evaluate(law, ex), examples=examples, seed=seed
    )
    limit = _limit_at_zero(law)
    cont = _continuity(law)
    series = _series_vs_closed_form(seed) if law.paper else None
    bound_text = ("|n| <= |k_dot| |E|^3 (from the series; implies |n| < |k_dot|)" if law.paper
                  else f"|n| <= 2 |c| |k_dot| |E|^m on |E| <= {NEAR_ZERO:g}, "
                       f"g ~ {law.c}*E**{law.m}")  # fmt: skip
    evidence: dict[str, Any] = {
        "barrier": sub.describe(), "examples": search.tried, "seed": seed,
        "ulp_tolerance": ULP_TOLERANCE, "bound": bound_text if sub.derive_n else "n = 0",
        "limit_at_0": limit, "worst": search.worst, "continuity_at_0": cont,
        "covered": "tested (not proven): drawn points with 1e-6 <= k <= 1e6, |k_dot| <= 1e3 "
                   "in the constraint set, and the one-sided limits at z = 0",
    }  # fmt: skip
    if not sub.derive_n:
        evidence["note"] = ("the law has n = 0 (n = \"zero\", as (39)): nothing to bound; "
                            "the implementation is checked to give n = 0")  # fmt: skip
    if series is not None:
        evidence["series_vs_closed_form"] = series
        nt = series["naive_closed_form_relative_error_for_abs_E_below_1e-6"]
        evidence["finding"] = (
            f"float g within {series['float_g_vs_mpmath_worst_ulps']:.3g} ulps of mpmath; "
            f"the naive float closed form has relative error up to {nt:.3g} for |E| < 1e-6"
        )
    counterexample: dict[str, Any] | None = None
    if search.counterexample is not None:
        counterexample = {"search": search.counterexample}
    if not limit["holds"]:
        counterexample = (counterexample or {}) | {"limit_at_0": limit}
    if not cont["holds"]:
        counterexample = (counterexample or {}) | {"continuity_at_0": cont}
    if series is not None and not series["holds"]:
        counterexample = (counterexample or {}) | {"series_vs_closed_form": series}
    verdict = "failed" if counterexample else "passed"
    claim = ("n_i is finite on the whole constraint set, continuous at z1_i = 0 with limit 0 from "
             "both sides, and its series and closed forms agree.")  # fmt: skip
    if not sub.derive_n:
        claim = "The controller has no term n (n = 0, as (39)): n_i = 0 on the constraint set."
    return CheckResult(claim=claim, reference="Remark 3", barrier=sub.name, verdict=verdict,
                       evidence=evidence, counterexample=counterexample)  # fmt: skip
