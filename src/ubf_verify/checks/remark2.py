"""Claim ``remark2``: the limits of the barriers as the bound tends to infinity (Remark 2).

Universal barrier: ``V -> z^2/2`` as ``k -> inf``. From the series lemma of
:mod:`.thm1_certified`, ``V - z^2/2 = (k^2/2) sum_{j>=2} E^(2j)/j``, so
``V - z^2/2 = z^4/(4 k^2) (1 + r)`` with ``0 <= r <= (2/3) E^2/(1 - E^2)``: the limit holds
with rate ``k^-2``. The check measures the exponent (least-squares fit of
``log10(V - z^2/2)`` against ``log10 k`` for ``k = 10^1 .. 10^8``) and verifies the
remainder bound at each point with high-precision arithmetic, and that the float
implementation gives ``V(z, inf) = z^2/2``.

Traditional barrier: ``V_T = (1/2) log(1/(1 - E^2)) = (z^2/(2 k^2)) phi(E^2)`` with
``1 <= phi(E^2) <= 1/(1 - E^2)``, so ``V_T -> 0`` for every ``z``: the limit function is not
positive definite. The check measures the exponent in the same way and verifies the float
implementation gives ``V_T(z, inf) = 0`` for ``z != 0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from mpmath import mp, mpf

from ..barriers import get_barrier
from ._common import CheckResult, workprec
from ._models import BarrierModel, get_model
from .thm1_certified import series_lemma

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


def check(
    *, barrier: str | BarrierModel = "universal", expected_limit: str | None = None,
    **_: object,
) -> CheckResult:  # fmt: skip
    """Measure the limit of the barrier as ``k -> inf`` and its rate.

    Parameters
    ----------
    barrier : str or callable
        ``"universal"``, ``"traditional"`` or a model ``V(E, k, ctx)``.
    expected_limit : {"quadratic", "zero"}, optional
        The limit the claim states: ``z^2/2`` (universal, the default for it) or ``0``
        (traditional).

    Returns
    -------
    CheckResult
    """
    name, model = get_model(barrier)
    if expected_limit is None:
        expected_limit = "zero" if name == "traditional" else "quadratic"
    builtin = isinstance(barrier, str)
    per_z: list[dict[str, Any]] = []
    problems: list[dict[str, Any]] = []
    with workprec(PRECISION):
        for z in Z_VALUES:
            zz = mpf(z)
            logk, logd, ratios = [], [], []
            for j in K_EXPONENTS:
                k = mpf(10) ** j
                E = zz / k
                V = model(E, k, mp)
                if expected_limit == "quadratic":
                    diff = V - zz * zz / 2
                    lead = zz**4 / (4 * k * k)
                    r_max = mpf(2) / 3 * E * E / (1 - E * E)
                else:
                    diff = V
                    lead = zz * zz / (2 * k * k)
                    r_max = E * E / (1 - E * E)
                r = diff / lead - 1
                ratios.append(float(diff / lead))
                if not (diff > 0 and -mpf(2) ** -200 <= r <= r_max * (1 + mpf(2) ** -100)):
                    problems.append({"z": z, "k": float(k), "difference": float(diff),
                                     "ratio_to_leading_term": float(diff / lead),
                                     "allowed_remainder": float(r_max)})  # fmt: skip
                logk.append(j)
                logd.append(float(mp.log10(abs(diff))) if diff != 0 else -math.inf)
            rate = _fit(np.array(logk, float), np.array(logd)) if all(
                np.isfinite(logd)) else math.nan  # fmt: skip
            per_z.append({"z": z, "fitted_exponent": rate,
                          "ratio_to_leading_term_at_k_1e8": ratios[-1],
                          "difference_at_k_1e8": 10.0 ** logd[-1]})  # fmt: skip
    rates = [p["fitted_exponent"] for p in per_z]
    rate_ok = all(np.isfinite(r) and abs(r + 2.0) <= RATE_TOLERANCE for r in rates)

    float_limit: dict[str, Any] = {}
    impl_ok = True
    if builtin:
        zs = np.array([-3.0, -0.5, 0.25, 2.0])
        V_inf = get_barrier(name).V(zs, np.inf)
        target = zs**2 / 2 if expected_limit == "quadratic" else np.zeros_like(zs)
        impl_ok = bool(np.array_equal(V_inf, target))
        float_limit = {"z": zs.tolist(), "V(z, inf)": np.asarray(V_inf).tolist(),
                       "equals_limit": impl_ok}  # fmt: skip

    lead = "z^4/(4 k^2)" if expected_limit == "quadratic" else "z^2/(2 k^2)"
    evidence: dict[str, Any] = {
        "k": [10.0**j for j in K_EXPONENTS], "z": list(Z_VALUES), "precision_bits": PRECISION,
        "rate_tolerance": RATE_TOLERANCE, "expected_exponent": -2.0,
        "leading_term": lead, "per_z": per_z, "remainder_bound_violations": problems,
        "float_implementation_at_k_inf": float_limit,
    }  # fmt: skip
    ok = rate_ok and not problems and impl_ok
    if expected_limit == "quadratic":
        claim = "The barrier tends to z^2/2 as k -> inf, the difference decaying like k^-2."
        lemma = series_lemma()["lower"]["holds"] if name == "universal" and builtin else False
        evidence["series_lemma_holds"] = lemma
        evidence["finding"] = (
            f"V - z^2/2 ~ {lead}: fitted exponents {', '.join(f'{r:.4f}' for r in rates)}"
        )
        verdict = ("proven" if lemma else "passed") if ok else "failed"
    else:
        claim = ("The traditional barrier tends to 0 as k -> inf for every z, so it loses "
                 "positive definiteness.")  # fmt: skip
        evidence["finding"] = (
            f"V_T ~ {lead} -> 0 for every z: fitted exponents "
            f"{', '.join(f'{r:.4f}' for r in rates)}; the limit is identically 0"
        )
        verdict = "passed" if ok else "failed"
    counterexample = None
    if not ok:
        evidence["finding"] = (
            f"not the claimed limit: fitted exponents {', '.join(f'{r:.4f}' for r in rates)} "
            f"(expected -2 +- {RATE_TOLERANCE}), {len(problems)} point(s) outside "
            f"the bound on {lead} (1 + r), float limit matches: {impl_ok}"
        )
        counterexample = {"rates": rates, "remainder_bound_violations": problems[:5],
                          "float_implementation_at_k_inf": float_limit}  # fmt: skip
    return CheckResult(claim=claim, reference="Remark 2", barrier=name, verdict=verdict,
                       evidence=evidence, counterexample=counterexample)  # fmt: skip
