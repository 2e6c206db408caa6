"""A barrier's own quadratic lower bound, ``V(z, k) >= m k^(p-2) z^2``, and the bound on |z1|
it turns (35) into.

Theorem 2 bounds ``V2(t) <= Delta(t)`` (35); since every ``V_i <= V1 <= V2``, a lower bound
``V_i >= m k_i^(p-2) z1_i^2`` on the open set gives

    |z1_i| <= k_i^((2-p)/2) sqrt(Delta/m).

For a barrier ``V = k^p f(E)`` this is ``f(E) >= m E^2`` on ``0 < |E| < 1``: the universal
barrier (8) has ``p = 2``, ``m = 1/2`` (Theorem 1's ``V >= z^2/2``, so
``|z1| <= sqrt(2 Delta)``), the traditional barrier ``p = 0``, ``m = 1/2``
(``V_T >= z^2/(2 k^2)``, so ``|z1| <= k sqrt(2 Delta)``). The constant is the barrier's own:
the leading Taylor coefficient ``c_2`` of ``f`` at 0 when ``f - c_2 E^2 >= 0`` is certified
(:func:`~ubf_verify.sign_certificate.certify_sign`: exact Taylor part with a rigorous
remainder near 0, interval bisection elsewhere, on ``0 < |E| <= 1 - delta``), else a sampled infimum
of ``f/E^2``
lowered by :data:`INF_MARGIN` and certified the same way. When ``f`` vanishes at 0 to an
order other than 2, or nothing is certified, no such bound follows and none is used.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy

from ..methods.definition import E
from ..sign_certificate import certify_sign, leading_term
from ._subject import Subject

__all__ = ["DELTA", "INF_MARGIN", "quadratic_lower_bound", "z1_bound"]

#: The certificate covers ``0 < |E| <= 1 - DELTA``.
DELTA: float = 1e-9
#: Relative margin below a sampled infimum of ``f/E^2`` before it is certified.
INF_MARGIN: float = 1e-3
#: Samples of ``|E|`` in ``(0, 1)`` for the sampled infimum.
SAMPLES: int = 2001


_CACHE: dict[tuple[str, str, bool], dict[str, Any]] = {}


def _certify(f: sympy.Expr, p_text: str, even: bool) -> dict[str, Any]:
    key = (sympy.srepr(f), p_text, even)
    if key not in _CACHE:
        if len(_CACHE) > 16:
            _CACHE.clear()
        _CACHE[key] = _certify_uncached(f, p_text, even)
    return _CACHE[key]


def _certify_uncached(f: sympy.Expr, p_text: str, even: bool) -> dict[str, Any]:
    sides = (1,) if even else (1, -1)
    lead = leading_term(f)
    out: dict[str, Any] = {"p": p_text, "f": str(f), "domain": f"0 < |E| <= 1 - {DELTA:g}"}
    if lead is None or lead[0] != 2 or not lead[1] > 0:
        out.update(m=None, status="none follows",
                   reason="f does not start with a positive multiple of E^2 at E = 0 "
                          f"(leading term {None if lead is None else f'{lead[1]}*E**{lead[0]}'}),"
                          " so inf f/E^2 over the open set is not positive")  # fmt: skip
        return out
    tried = []
    candidates = [lead[1]]
    fn = sympy.lambdify(E, f / E**2, "numpy")
    grid = np.linspace(1e-3, 1 - 1e-6, SAMPLES)
    with np.errstate(all="ignore"):
        vals = np.concatenate([np.broadcast_to(np.asarray(fn(g), float), g.shape)
                               for g in ((grid,) if even else (grid, -grid))])  # fmt: skip
    vals = vals[np.isfinite(vals)]
    if vals.size and float(vals.min()) < float(lead[1]):
        candidates.append(sympy.nsimplify(float(vals.min()) * (1 - INF_MARGIN), rational=True))
    for m in candidates:
        res = certify_sign(sympy.expand(f - m * E**2), strict=False, sides=sides, delta=DELTA)
        tried.append({"m": str(m), "status": res.status})
        if res.status in ("certified", "identically zero"):
            out.update(m=str(m), m_value=float(m), status="certified", tried=tried,
                       certificate=res.evidence)  # fmt: skip
            return out
    out.update(m=None, status="none certified", tried=tried,
               reason="f - m E^2 >= 0 could not be certified for the leading coefficient or "
                      "the sampled infimum of f/E^2")  # fmt: skip
    return out


def quadratic_lower_bound(sub: Subject) -> dict[str, Any]:
    """The barrier's certified ``m`` in ``V >= m k^(p-2) z^2`` and the bound on ``|z1|``.

    Returns
    -------
    dict
        ``m`` (exact text or ``None``), ``m_value`` [-], ``p``, ``status`` (``"certified"``,
        ``"none follows"``, ``"none certified"``), ``statement``, ``z1_bound`` (the formula
        used), ``domain`` and the certificate's evidence.
    """
    d = sub.definition
    even = d.f.step == 2 and d.f.valuation % 2 == 0
    out = dict(_certify(d.f.expr, str(d.p), bool(even)))
    p = sympy.Rational(d.p)
    out["p_value"] = float(p)
    if out["m"] is not None:
        m = sympy.Rational(out["m"])
        k_pow = "" if p == 2 else (" k^2" if p == 0 else f" k^({2 - p})")
        if m.p == 1:
            z_text = f"z^2/({m ** -1}{k_pow})" if k_pow else f"z^2/{m ** -1}"
        else:
            z_text = f"({m}) z^2" + (f"/{k_pow.strip()}" if k_pow else "")
        out["statement"] = f"V >= {z_text} on {out['domain']}"
        e = (2 - p) / 2
        root = "sqrt(2 Delta)" if m == sympy.Rational(1, 2) else f"sqrt(Delta/({m}))"
        out["z1_bound"] = "|z1_i| <= " + ("" if e == 0 else "k_i " if e == 1 else
                                          f"k_i^({e}) ") + root  # fmt: skip
    else:
        out["statement"] = None
        out["z1_bound"] = None
    return out


def z1_bound(lower: dict[str, Any], Delta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``k^((2-p)/2) sqrt(Delta/m)`` per sample and axis (``inf`` where it does not apply).

    Parameters
    ----------
    lower : dict
        :func:`quadratic_lower_bound`.
    Delta : ndarray, shape (N,)
        Right side of (35).
    k : ndarray, shape (N, 3)
        The bound on the side of ``z1`` (``inf`` on an axis without a bound: then only
        ``p = 2`` gives a bound).
    """
    m = lower.get("m_value")
    if m is None:
        return np.full(np.shape(k), np.inf)
    e = (2.0 - lower["p_value"]) / 2.0
    base = np.sqrt(Delta / m)[:, None]
    if e == 0.0:
        return np.broadcast_to(base, np.shape(k)).copy()
    with np.errstate(all="ignore"):
        out = np.asarray(k, float) ** e * base
    return np.where(np.isfinite(out), out, np.inf)
