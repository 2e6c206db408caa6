"""Ultimate bounds from a certified level ``c``: ``{V2 <= c}`` inverted axis by axis.

On ``{V2 <= c}`` every ``V_i = V(z1_i, k_i(t)) <= c`` (each term of ``V2`` is nonnegative),
so ``|z1_i| <= z_c(k) = k E_c(k)`` with ``f(E_c) = c / k^p`` (``V = k^p f(E)`` increasing in
``|E|``, certified in :mod:`.barrier_part`); for the universal barrier
``z_c(k) = k sqrt(1 - exp(-2 c / k^2))``. The bound over every ``t`` is the largest
``z_c(k)`` over the range of ``k_i(t)`` on each side, found and proven by interval arithmetic:
on a box of ``k`` a candidate ``z`` is proven when ``V(z, k) >= c`` on the whole box (then no
point with ``V <= c`` reaches ``|z|``), otherwise the box is split; a candidate at or above the
box's largest ``k`` is replaced by the constraint itself. Also ``|z2_i| <= sqrt(2 c (M^-1)_ii)``
and ``|d_tilde_i| <= sqrt(2 c (P^-1)_ii)`` (the largest ``|x_i|`` on an ellipsoid).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import sympy
from mpmath import iv, mpf

from ..interval import workprec
from ..methods.definition import E
from .horizon import Horizon, inf_bound

__all__ = [
    "MONOTONE_DELTA",
    "ellipsoid_box",
    "invert_barrier",
    "k_range",
    "rotated_z2_bound",
    "z1_bound",
]

#: The bisection of the certificate of ``dV/dk <= 0`` ends at ``|E| = 1 - MONOTONE_DELTA``
#: (its boundary part or the lemma of :mod:`.barrier_part` covers the rest); the bound also
#: carries the factor ``1 / (1 - MONOTONE_DELTA)`` as a margin.
MONOTONE_DELTA = 1e-6


def ellipsoid_box(c: float, W: np.ndarray) -> list[float]:
    """``max |x_i|`` on ``{x^T W x / 2 <= c}``: ``sqrt(2 c (W^-1)_ii)`` (rounded up)."""
    Wi = np.linalg.inv(np.asarray(W, float))
    return [math.nextafter(math.sqrt(2 * c * float(Wi[i, i])) * (1 + 1e-12), math.inf)
            for i in range(Wi.shape[0])]  # fmt: skip


def rotated_z2_bound(c: float, W: np.ndarray) -> list[float]:
    """``max |(R(psi) z2)_i|`` over ``{z2^T W z2 / 2 <= c}`` and every heading [m/s, m/s, rad/s].

    x and y: ``sqrt(2 c lambda_max((W^-1)_xy))`` (the norm of ``(z2_u, z2_v)``), psi:
    ``sqrt(2 c (W^-1)_33)``; rounded up.
    """
    Wi = np.linalg.inv(np.asarray(W, float))
    xy = math.sqrt(2 * c * float(np.max(np.linalg.eigvalsh(Wi[:2, :2]))))
    psi = math.sqrt(2 * c * float(Wi[2, 2]))
    return [math.nextafter(v * (1 + 1e-12), math.inf) for v in (xy, xy, psi)]


@functools.lru_cache(maxsize=128)
def k_range(k_expr: sympy.Expr, horizon: Horizon) -> tuple[float, float]:
    """Rigorous ``[min_t k(t), max_t k(t)]`` over the horizon (``min`` floored at 1e-300).

    Interval branch and bound (:func:`~.horizon.inf_bound`), cached per bound and horizon:
    the certificate asks for the same range at every level it tries.
    """
    k_lo, _ = inf_bound(k_expr, horizon, 64, 40)
    k_hi_neg, _ = inf_bound(-k_expr, horizon, 64, 40)
    return max(k_lo, 1e-300), -k_hi_neg


def invert_barrier(defn: Any, c: float, k: float, side: int) -> float:
    """``E_c`` in ``(0, 1]`` (``side`` sign) with ``k^p f(E_c) = c``, by bisection in floats.

    A candidate only (the bound is proven by :func:`z1_bound`); 1.0 when ``f`` stays below
    ``c / k^p`` on the side.
    """
    f = _f_np(defn)
    target = c / k**defn.p
    lo, hi = 0.0, 1.0
    with np.errstate(all="ignore"):
        top = f(side * (1 - 1e-15))
        if np.isfinite(top) and top < target:
            return 1.0
        for _ in range(60):
            m = (lo + hi) / 2
            v = f(side * m)
            if np.isfinite(v) and v < target:
                lo = m
            else:
                hi = m
    return hi


@functools.lru_cache(maxsize=32)
def _f_np(defn: Any) -> Any:
    return sympy.lambdify(E, defn.f.expr, "numpy")


@functools.lru_cache(maxsize=32)
def _decreasing_in_k(defn: Any, side: int) -> dict[str, Any]:
    """Whether ``h = p f - E f' <= 0`` on the side (certified): then ``dV/dk <= 0``."""
    from .barrier_part import BarrierSettings, sign_on_open_set

    if defn.h.is_zero:
        return {"certified": True, "h": "0"}
    res = sign_on_open_set(-defn.h.expr, side, strict=False,
                           settings=BarrierSettings(delta=MONOTONE_DELTA))  # fmt: skip
    return {"certified": res["status"] == "certified", "status": res["status"],
            "domain": "0 < |E| < 1"}


@functools.lru_cache(maxsize=32)
def _f_mp(defn: Any) -> Any:
    return sympy.lambdify(E, defn.f.expr, "mpmath")


def _V_interval(defn: Any, z: float, ka: float, kb: float) -> Any:
    k = iv.mpf([ka, kb])
    return defn.mp_V(iv.mpf(z) / k, k, iv)


def _v_at_least(defn: Any, c: float, z: float, ka: float, kb: float) -> bool:
    """Whether ``V(z, k) >= c`` is proven for every ``k`` in ``[ka, kb]`` (interval
    arithmetic at the caller's working precision); ``False`` where the interval fails."""
    try:
        return bool(mpf(_V_interval(defn, z, ka, kb).a) >= c)
    except (ValueError, ZeroDivisionError, OverflowError, TypeError):
        return False


def z1_bound(
    defn: Any, c: float, k_expr: sympy.Expr, side: int, horizon: Horizon, max_boxes: int = 400
) -> dict[str, Any]:
    """Certified ``sup |z1|`` on one side of one axis over ``{V <= c}`` and every ``t``.

    Returns
    -------
    dict
        ``bound`` [m or rad], ``k_range``, ``boxes``, ``certified``.
    """
    k_expr = sympy.sympify(k_expr)
    if k_expr == sympy.oo:
        c0 = defn.V_inf_coeff
        if defn.p != 2 or not c0:
            return {"bound": math.inf, "certified": False, "reason": "no quadratic limit"}
        return {"bound": math.nextafter(math.sqrt(c / c0), math.inf), "certified": True,
                "k_range": [math.inf, math.inf]}  # fmt: skip
    k_lo, k_hi = k_range(k_expr, horizon)
    mono = _decreasing_in_k(defn, side)
    if mono["certified"]:
        # V(z, k) decreasing in k at fixed z: z_c(k) increasing, the bound is z_c(max k)
        cand = k_hi * invert_barrier(defn, c, k_hi, side) * (1 + 1e-9)
        # a margin of 1 / (1 - delta) on the candidate (see MONOTONE_DELTA)
        if cand / (1 - MONOTONE_DELTA) < k_hi:
            with workprec(96):
                ok = _v_at_least(defn, c, side * cand, k_hi, k_hi)
            if ok:
                return {"bound": math.nextafter(cand / (1 - MONOTONE_DELTA), math.inf),
                        "certified": True,
                        "k_range": [k_lo, k_hi], "boxes": 1,
                        "argument": "dV/dk = k^(p-1) h(E) <= 0 (certified): the bound is "
                                    "z_c at the largest k"}  # fmt: skip
    # the target: the largest z_c(k) on a grid (not a proof; the boxes below prove a bound)
    grid = np.linspace(k_lo, k_hi, 257)
    z_star = max(float(k) * invert_barrier(defn, c, float(k), side) for k in grid) * (1 + 1e-6)
    stack = [(k_lo, k_hi)]
    best = 0.0
    boxes = 0
    with workprec(96):
        while stack:
            ka, kb = stack.pop()
            boxes += 1
            if kb <= z_star * (1 + 1e-9):
                best = max(best, kb)  # |z| < k <= kb: the constraint itself is below the target
                continue
            if boxes > max_boxes:
                return {"bound": max(best, k_hi), "certified": True, "k_range": [k_lo, k_hi],
                        "boxes": boxes, "note": "budget: the constraint's largest k is used"}
            cand = max(ka * invert_barrier(defn, c, ka, side), kb * invert_barrier(defn, c, kb,
                                                                                      side))
            cand = max(cand, z_star) * (1 + 1e-6)  # slack so boxes near the maximum close
            if cand >= ka:
                # k in [ka, cand']: |z| < k <= cand' (the constraint); the rest needs V
                edge = cand * (1 + 1e-9)
                best = max(best, edge)
                if edge < kb:
                    stack.append((edge, kb))
                continue
            if _v_at_least(defn, c, side * cand, ka, kb):
                best = max(best, cand)
                continue
            m = (ka + kb) / 2
            stack += [(ka, m), (m, kb)]
    return {"bound": math.nextafter(best, math.inf), "certified": True, "k_range": [k_lo, k_hi],
            "boxes": boxes}  # fmt: skip


