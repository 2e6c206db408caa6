"""Claim ``exp-bound``: Theorem 2's exponential bound (35) and its consequences.

    beta1 = min{2 H1_i, 2 lambda_min(H2 - I/2)/lambda_max(M), 2 (kappa1 - 1)/lambda_max(M)}  (33)
    beta2 = ||M||^2 U_dot^2 / 2                                                             (34)
    V2(t) <= V2(0) exp(-beta1 t) + beta2/beta1 = Delta(t)                                    (35)

``U_dot`` is a rigorous upper bound of ``sup_t ||d_dot(t)||`` on the horizon, from interval
arithmetic on the symbolic derivative of the case's disturbance
(:func:`~.interval.sup_norm`). Along runs of the barrier's controller *with* the observer (the
theorem's setting; the case and ``runs - 1`` drawn initial states, the case's whole horizon by
default) the check tests (35), ``||z2|| <= sqrt(2 Delta/lambda_min(M))``,
``||d_tilde|| <= sqrt(2 Delta/lambda_min(M))`` and the bound on ``|z1_i|`` that the barrier's
*own* lower bound gives (:mod:`._lower_bound`): ``V >= m k^(p-2) z^2`` certified on the open
set turns ``V_i <= Delta`` into ``|z1_i| <= k_i^((2-p)/2) sqrt(Delta/m)``, which is
``sqrt(2 Delta)`` for the universal barrier (Theorem 1) and ``k_i sqrt(2 Delta)`` for the
traditional one (``V_T >= z^2/(2 k^2)``); a barrier with no certified quadratic lower bound
gets no ``|z1|`` bound, and the evidence says so. The traditional barrier satisfies
``V_T <= (1/2) E^2/(1 - E^2)``, so the same ``beta1`` applies to it when it runs with the
observer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..certify.paper_constants import theorem2_constants
from ..interval import UnsupportedExpression
from ..simulation.layout import AXES
from ._common import CheckResult, backend_for
from ._lower_bound import quadratic_lower_bound, z1_bound
from ._runs import ClaimRuns, run_settings, trajectory_claim

__all__ = ["LOOSE_RATIO", "TOLERANCE", "check"]

#: Relative tolerance on the bounds (integration error of the runs, rtol 1e-8).
TOLERANCE: float = 1e-6
#: A largest ratio of value to bound below this is reported as a loose bound.
LOOSE_RATIO: float = 0.1


@trajectory_claim
def check(
    claim: ClaimRuns, *, beta1_factor: float = 1.0, beta2_factor: float = 1.0, **_: object
) -> CheckResult:
    """Check (35) and the derived bounds along runs with the observer.

    Parameters
    ----------
    beta1_factor, beta2_factor : float
        Multiply ``beta1`` and ``beta2`` (``1``: the paper's claim; other values test that the
        check can fail).
    """
    base, sub, horizon = claim.case, claim.subject, claim.horizon
    barrier = sub.name
    try:
        const = theorem2_constants(base, horizon)
    except UnsupportedExpression as exc:
        return CheckResult(
            claim="V2(t) <= V2(0) exp(-beta1 t) + beta2/beta1 along the runs.",
            reference="Theorem 2 (35)", barrier=barrier, verdict="inconclusive",
            evidence={"reason": f"no rigorous bound of ||d_dot||: {exc}"},
        )  # fmt: skip
    beta1 = const["beta1"] * beta1_factor
    beta2 = const["beta2"] * beta2_factor
    lower = quadratic_lower_bound(sub)
    evidence: dict[str, Any] = {"constants": const, **claim.settings(),
                                "lower_bound_of_V": lower,
                                "z1_bound_used": lower["z1_bound"],
                                "tolerance": TOLERANCE, "method": sub.method.name,
                                "observer": True, "backend": backend_for(sub.method),
                                "barrier": sub.describe(),
                                "factors": {"beta1": beta1_factor, "beta2": beta2_factor}}
    if not all(const["preconditions"].values()) or beta1 <= 0:
        evidence["reason"] = "Theorem 2's preconditions do not hold (beta1 <= 0)"
        return CheckResult(
            claim="V2(t) <= V2(0) exp(-beta1 t) + beta2/beta1 along the runs.",
            reference="Theorem 2 (35)", barrier=barrier, verdict="inconclusive",
            evidence=evidence,
        )  # fmt: skip
    lam_min = const["lambda_min_M"]
    z1_key = f"|z1_i|/({lower['z1_bound'] or 'no bound'})".replace("|z1_i| <= ", "")
    ratios = {"V2/Delta": 0.0, z1_key: [0.0, 0.0, 0.0],
              "||z2||/sqrt(2 Delta/lambda_min(M))": 0.0,
              "||d_tilde||/sqrt(2 Delta/lambda_min(M))": 0.0,
              "E_i^2/(1 - exp(-2 V2/k_i^2))": 0.0}  # fmt: skip
    counterexample = None
    end_ratio = 0.0
    k_max: float | None = None
    largest_abs_E = 0.0
    n_done = 0
    for traj in claim.simulate():
        n_done += 1
        kk = np.concatenate([traj.k_lower.ravel(), traj.k_upper.ravel()])
        kk = kk[np.isfinite(kk)]
        if kk.size:
            k_max = max(k_max or 0.0, float(kk.max()))
        Delta = traj.V2[0] * np.exp(-beta1 * traj.t) + beta2 / beta1
        r_V = traj.V2 / Delta
        k_side = np.where(traj.z1 > 0, traj.k_upper, traj.k_lower)
        with np.errstate(all="ignore"):
            r_z1 = np.abs(traj.z1) / z1_bound(lower, Delta, k_side)
        largest_abs_E = max(largest_abs_E, float(np.nanmax(np.abs(traj.E))))
        r_z2 = np.linalg.norm(traj.z2, axis=1) / np.sqrt(2 * Delta / lam_min)
        r_d = np.linalg.norm(traj.d - traj.d_hat, axis=1) / np.sqrt(2 * Delta / lam_min)
        k = np.where(traj.z1 > 0, traj.k_upper, traj.k_lower)
        with np.errstate(all="ignore"):
            cap = np.where(np.isfinite(k), 1 - np.exp(-2 * traj.V2[:, None] / k**2), 1.0)
            r_E = np.where(np.isfinite(k) & (cap > 0), traj.E**2 / cap, 0.0)
        ratios["V2/Delta"] = max(ratios["V2/Delta"], float(r_V.max()))
        end_ratio = max(end_ratio, float(r_V[-1]))
        ratios[z1_key] = np.maximum(ratios[z1_key], r_z1.max(axis=0)).tolist()
        ratios["||z2||/sqrt(2 Delta/lambda_min(M))"] = max(
            ratios["||z2||/sqrt(2 Delta/lambda_min(M))"], float(r_z2.max()))
        ratios["||d_tilde||/sqrt(2 Delta/lambda_min(M))"] = max(
            ratios["||d_tilde||/sqrt(2 Delta/lambda_min(M))"], float(r_d.max()))
        if sub.paper == "universal":
            ratios["E_i^2/(1 - exp(-2 V2/k_i^2))"] = max(
                ratios["E_i^2/(1 - exp(-2 V2/k_i^2))"], float(np.max(r_E)))
        checks = {"(35)": r_V, "||z2||": r_z2, "||d_tilde||": r_d}
        if lower["z1_bound"] is not None:
            checks["|z1| (" + lower["z1_bound"] + ")"] = r_z1.max(axis=1)
        for name, r in checks.items():
            i = int(np.argmax(r))
            if r[i] > 1 + TOLERANCE and counterexample is None:
                counterexample = {"bound": name, "case": traj.case.name, "t": float(traj.t[i]),
                                  "ratio": float(r[i]), "V2": float(traj.V2[i]),
                                  "Delta": float(Delta[i]), "case_toml": traj.case.to_toml()}
    evidence.update(run_settings(horizon, n_done))
    evidence["largest_ratio_to_bound"] = ratios
    evidence["largest_abs_E"] = largest_abs_E
    # the certificate of V >= m k^(p-2) z^2 covers |E| <= 1 - delta: every sample must lie there
    covered = lower["z1_bound"] is None or largest_abs_E <= 1 - 1e-9
    evidence["z1_bound_covers_every_sample"] = covered
    evidence["axes"] = list(AXES)
    evidence["preconditions_hold"] = True
    ratios["V2/Delta at t_final"] = end_ratio
    radius = float(np.sqrt(2 * beta2 / beta1))
    evidence["ultimate_radius_sqrt_2_beta2_over_beta1"] = radius
    # the barrier's own bound on |z1_i| as t -> inf (Delta -> beta2/beta1), at the largest bound
    ult = z1_bound(lower, np.array([beta2 / beta1]), np.array([[k_max or np.inf] * 3]))
    ultimate = float(ult[0, 0]) if np.isfinite(ult[0, 0]) else None
    evidence["ultimate_bound_on_abs_z1"] = ultimate
    evidence["largest_finite_bound_k"] = k_max
    if counterexample is None:
        z1r = max(ratios[z1_key])
        binding = min(const["beta1_terms"].items(),
                      key=lambda kv: min(kv[1]) if isinstance(kv[1], list) else kv[1])[0]
        useless = ultimate is not None and k_max is not None and ultimate > k_max
        loose = (lower["z1_bound"] is not None and z1r < LOOSE_RATIO) or useless
        evidence["finding"] = (
            f"(35) holds{' but is loose' if loose else ''}: V2/Delta is {end_ratio:.3g} at "
            f"t_final (at most {ratios['V2/Delta']:.3g}, near t = 0); "
            + (f"|z1_i| reaches at most {z1r:.3g} of the barrier's own bound "
               f"{lower['z1_bound']} (from {lower['statement']})" if lower["z1_bound"] else
               f"no bound on |z1_i| follows from this barrier ({lower['status']}: "
               f"{lower.get('reason', '')})")
            + f" over {n_done} runs of {horizon:g} s; sqrt(2 beta2/beta1) = {radius:.4g}"
            + (f", so the ultimate bound on |z1_i| is {ultimate:.4g}" if ultimate is not None
               else "")
            + (f", {ultimate / k_max:.3g} times the largest constraint bound {k_max:.3g}: it "
               "says nothing the constraint does not" if useless else "")
            + f"; beta1 = {beta1:.4g} 1/s is set by {binding}"
        )
    verdict = "failed" if counterexample else "passed"
    if not covered and verdict == "passed":
        verdict = "inconclusive"
        evidence["reason"] = ("a sample has |E| > 1 - 1e-9, outside the set on which the "
                              "barrier's lower bound is certified")  # fmt: skip
    return CheckResult(
        claim="V2(t) <= V2(0) exp(-beta1 t) + beta2/beta1 along the runs, and the bounds on "
              "||z2||, ||d_tilde|| and (from the barrier's own lower bound) |z1_i| it implies.",
        reference="Theorem 2 (35)", barrier=barrier, verdict=verdict, evidence=evidence,
        counterexample=counterexample,
    )  # fmt: skip
