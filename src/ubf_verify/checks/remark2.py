"""Claim ``remark2``: universality, ``V -> z^2/2`` as the bound tends to infinity (Remark 2).

For a barrier ``V = k^p f(E)`` with ``f = c E^m + c_j E^j + ...`` at 0 (``j`` the next
nonzero power), ``V(z, k) = c z^m k^(p-m) + c_j z^j k^(p-j) + ...`` for fixed ``z``: the
exact limit as ``k -> inf`` follows from the exact Taylor coefficients of the definition
(sympy). It is ``z^2/2`` (the barrier is universal: the same law serves unconstrained axes)
exactly when ``p = m = 2`` and ``c = 1/2``. The check derives the limit, and measures the rate
numerically: ``V - z^2/2 ~ c_j z^j k^(2-j)`` (``z^4/(4 k^2)`` for the universal barrier (8),
``pi^2 z^6/(24 k^4)`` for the tangent barrier), by a least-squares fit of
``log10 |V - z^2/2|`` against ``log10 k`` for ``k = 10^1 .. 10^8`` in 256-bit arithmetic,
the ratio to the leading term, and that the float kernel gives ``V(z, inf)`` equal to the
limit.

The traditional barrier ``(1/2) log(1/(1 - E^2))`` (``p = 0``) tends to ``z^2/(2 k^2) -> 0``
for every ``z``: it is not universal and loses positive definiteness, as Remark 2 says; the
check fails it with that limit as the counterexample (``expected_limit="zero"`` checks
Remark 2's statement about it instead).

The evidence names three parts with their own verdicts (``parts``): the ``exact limit``
(``proven``: for every fixed ``z``, from the Taylor coefficients, since ``V = k^p f(z/k)`` and
``f`` is analytic at 0), the ``measured rate`` and the ``float kernel at k = inf`` (tests at the
listed ``z`` and ``k``, ``passed``). The verdict is ``proven`` when the exact limit is the
stated one and neither test fails.

A model function ``V(E, k, ctx)`` (no definition) is checked numerically only: ``V - z^2/2``
must decay as a clean power law of ``k`` (any negative integer exponent, any coefficient).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy
from mpmath import mp, mpf

from ..kernels.vector import BarrierDomainError
from ..methods.definition import E
from ..sign_certificate import leading_term
from ..symbols import Z
from ._common import CheckResult, workprec
from ._models import BarrierModel, get_model
from ._subject import resolve_subject

__all__ = ["K_EXPONENTS", "RATE_TOLERANCE", "Z_VALUES", "check"]

#: Exponents ``j`` of the bounds ``k = 10^j``.
K_EXPONENTS: tuple[int, ...] = tuple(range(1, 9))
#: Errors ``z`` [unit] at which the limit is taken.
Z_VALUES: tuple[float, ...] = (0.1, 0.5, 2.0)
#: Largest accepted deviation of the fitted exponent from -2.
RATE_TOLERANCE: float = 0.01
#: Working precision [bits].
PRECISION: int = 256


def _fit(logk: np.ndarray, logd: np.ndarray) -> float:
    return float(np.polyfit(logk, logd, 1)[0])


def _check_model(barrier: BarrierModel, expected_limit: str | None) -> CheckResult:
    """The numeric check of a model function (see the module notes).

    A model has no definition to take exact limits from, so the limit is tested by its
    approach: ``V - target`` at ``k = 10^1 .. 10^8`` must be a power law ``c z^j k^a`` with an
    integer exponent ``a < 0`` (fitted to within :data:`RATE_TOLERANCE`) whose coefficient
    ``(V - target)/k^a`` agrees at the two largest ``k`` to within 1e-6, or vanish. No
    particular exponent or coefficient is assumed, so a barrier that the definition-based
    check proves universal with another rate or coefficient passes here too (as ``passed``:
    numeric, not a proof).

    Parameters
    ----------
    barrier : callable
        A model ``V(E, k, ctx)``.
    expected_limit : {"quadratic", "zero"}, optional
        The limit the claim states: ``z^2/2`` (universal, the default for it) or ``0``
        (traditional).

    Returns
    -------
    CheckResult
    """
    name, model = get_model(barrier)
    if expected_limit is None:
        expected_limit = "quadratic"
    per_z: list[dict[str, Any]] = []
    problems: list[dict[str, Any]] = []
    with workprec(PRECISION):
        for z in Z_VALUES:
            zz = mpf(z)
            target = zz * zz / 2 if expected_limit == "quadratic" else mpf(0)
            logk, logd, diffs = [], [], []
            for j in K_EXPONENTS:
                k = mpf(10) ** j
                diff = model(zz / k, k, mp) - target
                diffs.append(diff)
                logk.append(j)
                logd.append(float(mp.log10(abs(diff))) if diff != 0 else -math.inf)
            entry: dict[str, Any] = {"z": z, "difference_at_k_1e8": float(diffs[-1])}
            if all(d == 0 for d in diffs):
                entry["equals_limit"] = True
            elif all(np.isfinite(logd)):
                rate = _fit(np.array(logk, float), np.array(logd))
                a = round(rate)
                c7 = diffs[-2] / mpf(10) ** (a * K_EXPONENTS[-2])
                c8 = diffs[-1] / mpf(10) ** (a * K_EXPONENTS[-1])
                settled = c8 != 0 and abs(c7 / c8 - 1) <= mpf("1e-6")
                entry.update(fitted_exponent=rate, exponent=a,
                             coefficient_at_k_1e8=float(c8 / zz), coefficient_settled=bool(settled))
                if not (abs(rate - a) <= RATE_TOLERANCE and a < 0 and settled):
                    problems.append(entry)
            else:
                problems.append(entry | {"reason": "V equals the limit at some k but not all"})
            per_z.append(entry)
    rates = [p.get("fitted_exponent") for p in per_z]
    target_text = "z^2/2" if expected_limit == "quadratic" else "0"
    evidence: dict[str, Any] = {
        "k": [10.0**j for j in K_EXPONENTS], "z": list(Z_VALUES), "precision_bits": PRECISION,
        "rate_tolerance": RATE_TOLERANCE, "per_z": per_z,
        "method": "numeric (a model function has no definition): V - target fitted to a power "
                  "law c k^a with integer a < 0 in 256-bit arithmetic",
    }  # fmt: skip
    counterexample = None
    if not problems:
        verdict = "passed"
        evidence["finding"] = (f"V - {target_text} -> 0 like k^a: fitted exponents "
                               + ", ".join("exact" if r is None else f"{r:.4f}" for r in rates))
    else:
        verdict = "failed"
        evidence["finding"] = (f"V does not tend to {target_text} as k -> inf: "
                               f"{len(problems)} z value(s) where V - {target_text} is no "
                               "decaying power law of k")  # fmt: skip
        counterexample = {"per_z": problems[:3]}
    claim = ("The barrier tends to z^2/2 as k -> inf (universality)." if expected_limit ==
             "quadratic" else "The barrier tends to 0 as k -> inf for every z.")  # fmt: skip
    return CheckResult(claim=claim, reference="Remark 2", barrier=name, verdict=verdict,
                       evidence=evidence, counterexample=counterexample)  # fmt: skip


def _limit_terms(f: sympy.Expr) -> tuple[tuple[int, Any] | None, tuple[int, Any] | None]:
    """Leading term ``(m, c)`` of ``f`` at 0 and the next nonzero one ``(j, c_j)`` (exact)."""
    lead = leading_term(f)
    if lead is None:
        return None, None
    m, c = lead
    return lead, leading_term(sympy.expand(f - c * E**m))


def check(
    *, barrier: Any = "universal", expected_limit: str | None = None, **_: object
) -> CheckResult:
    """Derive the limit of the barrier as ``k -> inf`` and measure its rate.

    Parameters
    ----------
    barrier : str, Method or callable
        A barrier as the checks accept it (a built-in name, a method id or file), or a model
        ``V(E, k, ctx)`` (numeric check only).
    expected_limit : {"quadratic", "zero"}, optional
        The limit the claim states: ``z^2/2`` (universality, the default) or ``0`` (what
        Remark 2 says of the traditional barrier).

    Returns
    -------
    CheckResult
        ``proven`` when the exact limit is the stated one and the measured rate and the
        float kernel at ``k = inf`` agree with it; ``failed`` with the exact limit and the
        values that refute the statement.
    """
    if callable(barrier):
        return _check_model(barrier, expected_limit)
    expected_limit = expected_limit or "quadratic"
    if expected_limit not in ("quadratic", "zero"):
        raise ValueError(f"expected_limit must be 'quadratic' or 'zero', got {expected_limit!r}")
    sub = resolve_subject(barrier)
    d = sub.definition
    p = d.p
    zs_ = Z
    lead, nxt = _limit_terms(d.f.expr)
    if lead is None:
        limit: Any = sympy.Integer(0)
        m = None
    else:
        m, c = lead
        if m > p:
            limit = sympy.Integer(0)
        elif m == p:
            limit = c * zs_**m
        else:
            limit = sympy.sign(c) * sympy.oo
    target = zs_**2 / 2 if expected_limit == "quadratic" else sympy.Integer(0)
    exact_ok = sympy.simplify(limit - target) == 0 if limit.is_finite else False
    # the term the difference V - target decays like
    if expected_limit == "quadratic":
        rest = nxt if exact_ok else lead
        rest_is_lead = not exact_ok
    else:
        rest, rest_is_lead = lead, True
    if rest is None or (rest_is_lead and expected_limit == "quadratic"):
        # V equals the limit (no rate), or V does not tend to the target (no rate to measure)
        lead_text = "0 (V equals the limit)" if rest is None else "none (other limit)"
        exponent, lead_fn = None, None
    else:
        j, cj = rest
        exponent = float(p - j)
        lead_text = f"{cj}*z**{j}*k**({p - j})"
        cj_mp = mpf(str(sympy.N(cj, 80)))

        def lead_fn(z: Any, k: Any) -> Any:
            return cj_mp * z**j * k ** (mpf(p.p) / p.q - j)

    model = sub.model
    per_z: list[dict[str, Any]] = []
    rate_ok = True
    with workprec(PRECISION):
        for z in Z_VALUES:
            zz = mpf(z)
            logk, logd, ratios, diffs = [], [], [], []
            for jk in K_EXPONENTS:
                k = mpf(10) ** jk
                V = model(zz / k, k, mp)
                diff = V - (zz * zz / 2 if expected_limit == "quadratic" else 0)
                diffs.append(float(diff))
                logk.append(jk)
                logd.append(float(mp.log10(abs(diff))) if diff != 0 else -math.inf)
                if lead_fn is not None:
                    ratios.append(float(diff / lead_fn(zz, k)))
            entry: dict[str, Any] = {"z": z, "difference_at_k_1e8": diffs[-1]}
            if lead_fn is not None and all(np.isfinite(logd)):
                rate = _fit(np.array(logk, float), np.array(logd))
                entry["fitted_exponent"] = rate
                entry["ratio_to_leading_term_at_k_1e8"] = ratios[-1]
                rate_ok &= (abs(rate - exponent) <= RATE_TOLERANCE
                            and abs(ratios[-1] - 1) <= 1e-6)  # fmt: skip
            elif lead_fn is None and exact_ok:  # V equals the limit: zero up to rounding
                rate_ok &= all(abs(x) <= 2.0 ** (8 - PRECISION) * z * z for x in diffs)
            elif lead_fn is None:
                pass
            else:
                rate_ok = False
            per_z.append(entry)
    zf = np.array([-3.0, -0.5, 0.25, 2.0])
    lim_f = sympy.lambdify(zs_, limit, "numpy") if limit.is_finite else None
    want = np.broadcast_to(np.asarray(lim_f(zf), float), zf.shape) if lim_f else None
    try:
        V_inf: list[float] | None = np.asarray(sub.barrier.V(zf, np.inf), float).tolist()
        refused = None
    except BarrierDomainError as exc:  # V grows without bound as k -> inf (p > order of f)
        V_inf, refused = None, str(exc)
    if V_inf is None:  # the kernel refuses k = inf: right exactly when there is no limit
        impl_ok = want is None
    else:
        impl_ok = want is not None and bool(np.all(np.abs(np.asarray(V_inf) - want)
                                                   <= 4e-16 * np.abs(want)))  # fmt: skip
    float_limit = {"z": zf.tolist(), "V(z, inf)": V_inf, "equals_limit": impl_ok,
                   **({"refused": refused} if refused else {})}  # fmt: skip
    rates = [e.get("fitted_exponent") for e in per_z]
    evidence: dict[str, Any] = {
        "barrier": sub.describe(), "exact_limit_k_to_inf": str(limit),
        "series_at_0": None if lead is None else {
            "leading": f"{lead[1]}*E**{lead[0]}",
            "next": None if nxt is None else f"{nxt[1]}*E**{nxt[0]}"},
        "k": [10.0**j for j in K_EXPONENTS], "z": list(Z_VALUES), "precision_bits": PRECISION,
        "rate_tolerance": RATE_TOLERANCE, "expected_exponent": exponent,
        "leading_term": lead_text, "per_z": per_z, "float_implementation_at_k_inf": float_limit,
        "method": "exact limit from the Taylor coefficients of f (sympy); rate measured in "
                  "256-bit arithmetic",
    }  # fmt: skip
    target_text = "z^2/2" if expected_limit == "quadratic" else "0"
    evidence["parts"] = {
        "exact limit": {"verdict": "proven" if exact_ok else "failed",
                        "limit": str(limit), "expected": target_text,
                        "covered": "every fixed z, k -> inf (exact, sympy)"},
        "measured rate": {"verdict": "passed" if rate_ok else "failed",
                          "covered": f"z in {list(Z_VALUES)}, k = 10^{K_EXPONENTS[0]}.."
                                     f"10^{K_EXPONENTS[-1]} (a test)"},
        "float kernel at k = inf": {"verdict": "passed" if impl_ok else "failed",
                                    "covered": f"z in {zf.tolist()} (a test)"},
    }  # fmt: skip
    evidence["covered"] = ("proven: every fixed z as k -> inf (the exact limit); tested: the "
                           "rate and the float kernel at the listed z and k")  # fmt: skip
    counterexample = None
    if exact_ok and rate_ok and impl_ok:
        verdict = "proven"
        evidence["finding"] = (
            f"V -> {target_text} exactly; V - {target_text} ~ {lead_text}"
            + (f": fitted exponents {', '.join(f'{r:.4f}' for r in rates)}"
               if exponent is not None else "")
        )  # fmt: skip
    else:
        verdict = "failed"
        why = []
        if not exact_ok:
            why.append(f"the limit as k -> inf is {limit}, not {target_text}")
            if expected_limit == "quadratic" and limit == 0:
                why.append("V -> 0 for every z: the limit is not positive definite")
        if exact_ok and not rate_ok:
            why.append(f"the measured rate disagrees with {lead_text}")
        if not impl_ok:
            why.append(f"the float kernel gives V(z, inf) = {V_inf}" if refused is None else
                       f"the float kernel refuses k = inf: {refused}")  # fmt: skip
        prefix = "not universal: " if expected_limit == "quadratic" else ""
        evidence["finding"] = prefix + "; ".join(why)
        counterexample = {"exact_limit": str(limit), "expected": target_text,
                          "z": Z_VALUES[-1], "k": 10.0 ** K_EXPONENTS[-1],
                          "V_minus_expected_at_k_1e8": per_z[-1]["difference_at_k_1e8"],
                          "float_implementation_at_k_inf": float_limit}  # fmt: skip
    claim = ("The barrier tends to z^2/2 as k -> inf (universality)." if expected_limit ==
             "quadratic" else "The barrier tends to 0 as k -> inf for every z.")  # fmt: skip
    return CheckResult(claim=claim, reference="Remark 2", barrier=sub.name, verdict=verdict,
                       evidence=evidence, counterexample=counterexample)  # fmt: skip
