"""The barrier part of Theorem 2's (32), per axis: ``B_i <= -beta1 V_i`` on the open set.

For a barrier ``V = k^p f(E)`` (:mod:`ubf_verify.methods.definition`) the barrier part of
``V2_dot`` on axis ``i`` (spec section 9; derived symbolically in :mod:`.lyapunov`) is

    B_i = - a(t) Upsilon z + [(dV/dk) k_dot - Upsilon n],      a(t) = H1 + [hbar1] Hbar1(t)

and, with ``Upsilon z = k^p E f'(E)``, ``dV/dk = k^(p-1) (p f - E f')``, ``b(t) = k_dot/k``:

- ``n`` derived (Remark 3): the bracket is 0, and ``B_i <= -beta1 V_i`` for every ``t`` as
  soon as ``H1 E f' >= beta1 f`` (``Hbar1 >= 0``), i.e. ``beta1 <= r H1`` with
  ``r = inf E f'(E) / f(E)`` over the open set (``r = 2`` for the universal barrier: Theorem
  1's (10));
- ``n = 0``: ``-B_i = k^p [(a + b) E f' - p b f]``; with ``a(t) + b(t) >= 0`` for every
  ``t`` this is ``>= beta1 k^p f`` when ``beta1 <= q(t) = r (a + b) - p b`` for every ``t``
  (a time function bounded from below by interval arithmetic over the period). Where
  ``a + b < 0`` the bracket wins near ``|E| = 1`` and (32) fails; the witness is returned.

``E f'(E) >= r f(E)`` is certified on each sign side by :func:`~ubf_verify.sign_certificate.
certify_sign` on ``0 < |E| <= 1 - delta`` (a Taylor part with a rigorous remainder near
``E = 0``, interval bisection elsewhere) and on ``1 - delta <= |E| < 1`` by a monotonicity
lemma: ``u = E f' - r f`` has ``du/dd <= 0`` in ``d = 1 - |E|`` on ``(0, delta]`` (interval
arithmetic on the cancellation-free form in ``d``, on boxes shrinking geometrically to
``d = 0``, the last of which contains 0), so ``u >= u(1 - delta) >= 0`` up to the boundary.
``f > 0`` is certified the same way (it makes ``V2`` positive definite and ``V`` increasing
in ``|z|``, which the inversion of the ultimate bound uses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np
import sympy
from mpmath import iv, mpf

from ..interval import workprec
from ..methods.definition import D, E, _boundary_form, ctx_function
from ..sign_certificate import certify_sign
from .horizon import Horizon, inf_bound

__all__ = ["AxisBarrierResult", "BarrierSettings", "axis_barrier_part", "rate_lower_bound"]


@dataclass(frozen=True)
class BarrierSettings:
    """Settings of the barrier part, recorded with the results.

    Attributes
    ----------
    delta : float
        ``certify_sign`` covers ``|E| <= 1 - delta``; the boundary lemma the rest.
    rate_shrink : float
        The certified rate is ``(1 - rate_shrink)`` times the sampled infimum of ``E f'/f``
        (a strict margin for the Taylor part) [-].
    boundary_levels : int
        Geometric boxes ``[delta 2^-(j+1), delta 2^-j]`` before the last box ``[0, .]``.
    max_boxes : int
        Bisection budget per side.
    time_boxes, time_refine : int
        Partition and refinements of the lower bound of ``q(t)``.
    """

    delta: float = 1e-3
    rate_shrink: float = 1e-6
    boundary_levels: int = 64
    max_boxes: int = 20000
    time_boxes: int = 48
    time_refine: int = 48

    def as_dict(self) -> dict[str, Any]:
        return {"delta": self.delta, "rate_shrink": self.rate_shrink,
                "boundary_levels": self.boundary_levels, "max_boxes": self.max_boxes,
                "time_boxes": self.time_boxes, "time_refine": self.time_refine}  # fmt: skip


@dataclass
class AxisBarrierResult:
    """Outcome for one axis.

    Attributes
    ----------
    status : {"certified", "failed", "inconclusive"}
    beta1_max : float
        Largest ``beta1`` [1/s] for which ``B_i <= -beta1 V_i`` is certified on the axis.
    rate : dict
        Per side: the certified ``r`` and its evidence.
    witness : dict or None
        ``t``, ``E``, ``z1`` and the value of ``B_i + beta1 V_i > 0`` where (32) fails.
    evidence : dict
    """

    status: str
    beta1_max: float
    rate: dict[str, Any] = field(default_factory=dict)
    witness: dict[str, Any] | None = None
    evidence: dict[str, Any] = field(default_factory=dict)
    reason: str = ""


def _boundary_lemma(u: sympy.Expr, side: int, settings: BarrierSettings) -> dict[str, Any]:
    """Certify ``d/dd u(side (1 - d)) <= 0`` for ``0 < d <= delta`` (so ``u`` grows to the
    boundary from its value at ``|E| = 1 - delta``, where the caller has certified its sign)."""
    up = sympy.factor(sympy.simplify(sympy.diff(u, E)))  # a form without cancelling poles
    G = _boundary_form(side * up, side)  # = -du/dd, cancellation-free in d
    try:
        fn = ctx_function((D,), G, iv)
    except Exception as exc:  # noqa: BLE001 - sympy/lambdify on user barriers
        return {"certified": False, "reason": f"no interval form: {type(exc).__name__}"}
    delta = mpf(settings.delta)
    boxes = [(delta * mpf(2) ** -(j + 1), delta * mpf(2) ** -j)
             for j in range(settings.boundary_levels)]  # fmt: skip
    boxes.append((mpf(0), delta * mpf(2) ** -settings.boundary_levels))
    worst = None
    with workprec(96):
        for a, b in boxes:
            stack = [(a, b)]
            tries = 0
            while stack:
                lo, hi = stack.pop()
                tries += 1
                try:
                    v = fn(iv.mpf([lo, hi]))
                    v = v if hasattr(v, "a") else iv.mpf(v)
                    low = mpf(v.a)
                    ok = not mpmath.isnan(low) and low >= 0
                except (ZeroDivisionError, ValueError, OverflowError, TypeError, AttributeError):
                    ok = False
                    low = None
                if ok:
                    worst = low if worst is None else min(worst, low)
                    continue
                if tries > 200 or hi - lo < mpf(2) ** -80 * max(hi, mpf(2) ** -200) or lo == 0:
                    return {"certified": False, "d_box": [float(lo), float(hi)],
                            "reason": "-du/dd not certified >= 0 near the boundary"}
                mid = (lo + hi) / 2
                stack += [(lo, mid), (mid, hi)]
    return {"certified": True, "domain": f"1 - {settings.delta:g} <= |E| < 1",
            "statement": "du/dd <= 0 in d = 1 - |E| (u increases towards |E| = 1)",
            "worst_lower_bound": float(worst) if worst is not None else None}  # fmt: skip


def rate_lower_bound(defn: Any, side: int, settings: BarrierSettings) -> dict[str, Any]:
    """Certified ``r`` (cached per barrier, side and settings; see :func:`_rate_lower_bound`)."""
    key = (sympy.srepr(defn.f.expr), side, settings)  # r depends on f alone
    if key not in _RATE_CACHE:
        _RATE_CACHE[key] = _rate_lower_bound(defn, side, settings)
    return _RATE_CACHE[key]


_RATE_CACHE: dict[tuple, dict[str, Any]] = {}


def _rate_lower_bound(defn: Any, side: int, settings: BarrierSettings) -> dict[str, Any]:
    """Certified ``r`` with ``E f'(E) >= r f(E)`` and ``f > 0`` on ``0 < side E < 1``.

    Returns
    -------
    dict
        ``r`` (float), ``certified`` (bool), the evidence of each step, or ``failed`` with a
        witness.
    """
    f, fp = defn.f.expr, defn.fp.expr
    fn_f = sympy.lambdify(E, f, "mpmath")
    fn_fp = sympy.lambdify(E, fp, "mpmath")
    grid = [side * x for x in np.linspace(0.02, 0.999, 200)]
    samples = []
    for e in grid:
        try:
            fv = fn_f(mpf(e))
            if fv > 0:
                samples.append(float(mpf(e) * fn_fp(mpf(e)) / fv))
        except (ZeroDivisionError, ValueError, OverflowError):
            continue
    m = defn.f.valuation
    r0 = float(min([float(m), *samples]))
    # the limit at E = 0 (the valuation of f) is exact; an interior infimum gets a margin
    r = float(m) if r0 >= m else r0 * (1 - settings.rate_shrink)
    out: dict[str, Any] = {"r": r, "sampled_inf": r0, "limit_at_0": m,
                           "side": "E > 0" if side > 0 else "E < 0"}  # fmt: skip
    if r <= 0:
        out.update(certified=False, reason="E f'(E)/f(E) is not bounded away from 0")
        return out
    rq = sympy.nsimplify(r, rational=True, tolerance=1e-15)
    out["r"] = float(rq)
    u = sympy.expand(E * fp - rq * f)
    pos = sign_on_open_set(f, side, strict=True, settings=settings)
    ineq = sign_on_open_set(u, side, strict=False, settings=settings)
    out["f_positive"] = pos
    out["E_fp_minus_r_f"] = {"u": str(u), **ineq}
    if ineq["status"] == "failed" or pos["status"] == "failed":
        out.update(certified=False, failed=True,
                   witness=ineq.get("witness") or pos.get("witness"),
                   reason="E f' >= r f or f > 0 fails")  # fmt: skip
        return out
    ok = pos["status"] == "certified" and ineq["status"] == "certified"
    out["certified"] = bool(ok)
    if not ok:
        out["reason"] = "; ".join(
            f"{name}: {part['status']}" + (f" ({part['reason']})" if part.get("reason") else "")
            for name, part in (("f > 0", pos), ("E f' >= r f", ineq))
            if part["status"] != "certified")  # fmt: skip
    return out


def sign_on_open_set(u: sympy.Expr, side: int, *, strict: bool,
                     settings: BarrierSettings) -> dict[str, Any]:  # fmt: skip
    """``u >= 0`` (``> 0`` if ``strict``) on ``0 < side E < 1``: :func:`certify_sign` with its
    boundary part, or, where that part does not close, :func:`certify_sign` up to
    ``|E| = 1 - delta`` and the monotonicity lemma of this module for the rest.

    Returns
    -------
    dict
        ``status`` (``certified``, ``failed`` with ``witness``, or ``undecided`` with
        ``reason``) and the evidence of each part.
    """
    full = certify_sign(u, strict=strict, sides=(side,), delta=settings.delta,
                        max_boxes=settings.max_boxes)  # fmt: skip
    if full.status in ("certified", "identically zero"):
        return {"status": "certified", "by": "certify_sign on 0 < |E| < 1", **full.evidence}
    if full.status == "failed":
        return {"status": "failed", "witness": full.witness, **full.evidence}
    inner = certify_sign(u, strict=strict, sides=(side,), delta=settings.delta,
                         max_boxes=settings.max_boxes, boundary=False)  # fmt: skip
    taylor_ok = bool(inner.evidence.get("taylor_part", {}).get("rigorous")) or sympy.simplify(
        u) == 0
    bis = inner.evidence.get("bisection", {})
    bis_ok = all(v.get("undecided_boxes", 1) == 0 and v.get("failed_boxes", 1) == 0
                 for v in bis.values()) and bool(bis)  # fmt: skip
    if inner.status == "failed":
        return {"status": "failed", "witness": inner.witness, **inner.evidence}
    lemma = _boundary_lemma(u, side, settings)
    out = {"inner": {"status": inner.status, **inner.evidence}, "boundary_lemma": lemma,
           "certify_sign_boundary_part": full.evidence.get("uncovered")}  # fmt: skip
    if taylor_ok and bis_ok and lemma["certified"]:
        return {"status": "certified", "by": "certify_sign on 0 < |E| <= 1 - delta and the "
                "monotonicity lemma on 1 - delta <= |E| < 1", **out}  # fmt: skip
    why = []
    if not taylor_ok:
        why.append("Taylor part not rigorous")
    if not bis_ok:
        why.append("bisection undecided")
    if not lemma["certified"]:
        why.append("near |E| = 1: " + lemma.get("reason", ""))
    return {"status": "undecided", "reason": "; ".join(why), **out}


def _rate_expr(k_sig: Any) -> sympy.Expr:
    return sympy.Integer(0) if k_sig.is_infinite else k_sig.derivatives[1] / k_sig.expr


def axis_barrier_part(
    defn: Any,
    *,
    derive_n: bool,
    use_hbar: bool,
    H1: float,
    beta: float,
    lower: Any,
    upper: Any,
    horizon: Horizon,
    settings: BarrierSettings = BarrierSettings(),
) -> AxisBarrierResult:
    """Largest certified ``beta1`` of one axis (see the module notes).

    Parameters
    ----------
    defn : BarrierDefinition
        The method's barrier.
    derive_n, use_hbar : bool
        The method's ``[law]`` choices.
    H1 : float
        Gain ``H1_i`` [1/s].
    beta : float
        Constant under the root of ``Hbar1`` [1/s^2].
    lower, upper : ScalarSignal
        ``k_l,i`` and ``k_u,i`` of the axis.
    horizon : Horizon
        Time set of the bound of ``q(t)``.
    """
    if lower.is_infinite and upper.is_infinite:
        c0 = defn.V_inf_coeff
        if defn.p != 2 or not c0 or c0 <= 0:
            return AxisBarrierResult("inconclusive", 0.0, reason="the barrier has no positive "
                                     "quadratic limit on an axis without a bound")  # fmt: skip
        return AxisBarrierResult("certified", 2.0 * H1, evidence={
            "unbounded_axis": True, "V": f"{c0:g} z^2 (k -> inf limit)",
            "statement": "Upsilon z = 2 V, k_dot = 0, n = 0: B = -a Upsilon z <= -2 H1 V"})
    rate: dict[str, Any] = {}
    beta1 = math.inf
    witness = None
    status = "certified"
    reasons = []
    hb = (sympy.sqrt(_rate_expr(lower) ** 2 + _rate_expr(upper) ** 2 + sympy.nsimplify(beta))
          if use_hbar else sympy.Integer(0))  # fmt: skip
    for key, side, k_sig in (("u", 1, upper), ("l", -1, lower)):
        if k_sig.is_infinite:
            rate[key] = {"unbounded_side": True}
            continue
        rr = rate_lower_bound(defn, side, settings)
        rate[key] = rr
        if not rr.get("certified"):
            status = "failed" if rr.get("failed") else "inconclusive"
            reasons.append(f"side {key}: {rr.get('reason', '')}")
            if rr.get("failed"):
                witness = {"side": key, **(rr.get("witness") or {})}
            continue
        r = rr["r"]
        if derive_n:
            b_side = H1 * r
            rr["time_part"] = {"statement": "bracket (dV/dk) k_dot - Upsilon n = 0 (n derived); "
                               "Hbar1 >= 0, so beta1 <= r H1 for every t"}  # fmt: skip
        else:
            a = sympy.nsimplify(H1) + hb
            b = _rate_expr(k_sig)
            p = sympy.nsimplify(defn.p)
            q = r * (a + b) - p * b
            try:
                apb, t_apb = inf_bound(a + b, horizon, settings.time_boxes, settings.time_refine)
                q_lo, t_q = inf_bound(q, horizon, settings.time_boxes, settings.time_refine)
            except Exception as exc:  # noqa: BLE001 - interval extension of user signals
                status = "inconclusive"
                reasons.append(f"side {key}: no interval bound of q(t): {exc}")
                continue
            rr["time_part"] = {"q(t)": "r (a + b) - p b", "a(t)": str(a), "b(t)": str(b),
                               "inf_a_plus_b_lower": apb, "inf_q_lower": q_lo, "t_at": t_q,
                               "horizon": horizon.as_dict()}  # fmt: skip
            if apb < 0:
                w = _witness_n_zero(defn, a + b, b, p, side, k_sig, horizon)
                if w is not None:
                    status, witness = "failed", {"side": key, **w}
                    reasons.append(f"side {key}: a(t) + k_dot/k < 0 at t = {w['t']:.6g}: the "
                                   "bracket (dV/dk) k_dot is not dominated near |E| = 1")
                    b_side = 0.0
                    beta1 = 0.0
                    continue
                status = "inconclusive" if status == "certified" else status
                reasons.append(f"side {key}: a + b not certified >= 0")
                continue
            b_side = q_lo
        beta1 = min(beta1, b_side)
    if status == "certified" and not (beta1 > 0):
        status = "failed" if witness else "inconclusive"
        reasons.append("no positive beta1")
    return AxisBarrierResult(status, float(beta1) if status == "certified" else 0.0, rate,
                             witness, {"H1": H1, "derive_n": derive_n, "use_hbar": use_hbar},
                             "; ".join(reasons))  # fmt: skip


def _witness_n_zero(defn: Any, apb: sympy.Expr, b: sympy.Expr, p: Any, side: int, k_sig: Any,
                    horizon: Horizon) -> dict[str, Any] | None:  # fmt: skip
    """A point ``(t, E)`` where ``B + beta1 V > 0`` for every ``beta1 >= 0`` (``n = 0``)."""
    from ..expressions import TIME

    fa = sympy.lambdify(TIME, apb, "mpmath")
    fb = sympy.lambdify(TIME, b, "mpmath")
    fk = sympy.lambdify(TIME, k_sig.expr, "mpmath")
    ts = np.linspace(horizon.t0, horizon.t1, 4001)
    vals = [float(fa(mpf(t))) for t in ts]
    j = int(np.argmin(vals))
    if vals[j] >= 0:
        return None
    t = float(ts[j])
    f = sympy.lambdify(E, defn.f.expr, "mpmath")
    fp = sympy.lambdify(E, defn.fp.expr, "mpmath")
    k = float(fk(mpf(t)))
    found = None
    with mpmath.workdps(60):
        for jj in range(1, 50):
            e = side * (1 - mpf(10) ** -jj)
            # -B / k^p = (a + b) E f' - p b f ; B > 0 means this is negative
            val = vals[j] * e * fp(e) - p * fb(mpf(t)) * f(e)
            B = -val * mpf(k) ** p
            if B > 0:
                found = {"t": t, "E": float(e), "one_minus_abs_E": 10.0**-jj,
                         "z1": float(e) * k, "k": k, "B": float(B),
                         "B_over_k^p_plus_beta1_f_at_beta1_0": float(-val)}  # fmt: skip
                if B > 1e6:
                    found["note"] = ("B > 1e6 here and grows without bound as |E| -> 1 at this "
                                     "t (a + b < 0), so no beta1 >= 0, beta2 satisfy (32)")
                    return found
    return found
