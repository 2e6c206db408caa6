"""Claim ``exp-stability``: "all error variables are exponentially stable" (Theorem 2).

The claim as printed is about the origin ``(z1, z2, d_tilde) = 0`` of the error dynamics. With
the observer, (30) reads ``d_tilde_dot = d_dot - kappa1 M^-1 d_tilde``: at ``d_tilde = 0`` the
estimation error moves with ``d_dot(t)``, so when the disturbance varies (``d_dot != 0``
somewhere on the horizon) the origin is not an equilibrium and cannot be exponentially
stable. What Theorem 2 does give is exponential convergence to a ball, (35):
``V2(t) <= V2(0) exp(-beta1 t) + beta2/beta1`` (uniform ultimate boundedness), with radius
``sqrt(2 beta2/beta1)`` on ``sqrt(2 V2)``.

The check decides the claim from the case's disturbance: ``sup_t |d_dot_i(t)|`` by interval
arithmetic on its symbolic derivative (:func:`~ubf_verify.interval.sup_norm`, per axis; the
``lower`` value is attained at a stated time). A value ``> 0`` refutes the claim (the
counterexample is that time and ``d_dot`` there). The runs with the observer (the case and
drawn initial states, the case's whole horizon by default) give the evidence: the tail of
``|d_tilde_i|`` (``t >= tail_start``) against the steady state ``M_ii U_dot_i / kappa1`` that
(30) predicts for a slowly varying ``d_dot``, the tail of ``|z1_i|``, and the radius of (35)
against the constraint half-widths. With a constant disturbance (``U_dot = 0``, so
``beta2 = 0``) the origin is an equilibrium, (35) is exponential stability, and the check
tests ``V2(t) <= V2(0) exp(-beta1 t)`` at every sample of the runs (``passed`` when it holds).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..case import Case
from ..certify.paper_constants import theorem2_constants
from ..interval import UnsupportedExpression, sup_norm
from ..simulation.layout import AXES
from ._common import CheckResult
from ._runs import ClaimRuns, run_settings, trajectory_claim
from .exp_bound import TOLERANCE

__all__ = ["CLAIM", "check", "disturbance_rate_per_axis", "half_widths"]

CLAIM = ("All error variables (z1, z2, d_tilde) are exponentially stable: they converge to 0 "
         "exponentially (Theorem 2, as printed).")  # fmt: skip


def disturbance_rate_per_axis(case: Case, t_final: float) -> list[dict[str, Any]]:
    """``sup_t |d_dot_i(t)|`` on ``[0, t_final]`` per axis (rigorous ``upper``; ``lower``
    attained at ``t_at_lower``), scaled by the case's disturbance scale."""
    s = abs(float(case.disturbance_scale))
    out = []
    for comp in case.disturbance.components:
        r = sup_norm([comp.derivatives[1]], 0.0, float(t_final))
        upper = float(r["upper"])
        if s == 0:
            upper = 0.0  # no disturbance reaches the vessel
        elif s != 1:
            upper = math.nextafter(s * upper, math.inf)  # rounded up: stays rigorous
        out.append({"upper": upper, "lower": s * float(r["lower"]),
                    "t_at_lower": float(r.get("t_at_lower", math.nan))})  # fmt: skip
    return out


def half_widths(case: Case, t_final: float, n: int = 2001) -> list[float]:
    """Smallest constraint half-width ``min_t min(k_l,i, k_u,i)`` per axis on a grid [unit]."""
    t = np.linspace(0.0, float(t_final), n)
    lo, up = case.lower.jet(t)[:, 0, :], case.upper.jet(t)[:, 0, :]
    return [float(v) for v in np.min(np.minimum(lo, up), axis=0)]


@trajectory_claim
def check(claim: ClaimRuns, **_: object) -> CheckResult:
    """Decide the claim as printed and report what holds instead (see the module notes).

    The case's disturbance decides whether the origin is an equilibrium; the barrier's
    controller runs with the observer.
    """
    base, sub, horizon = claim.case, claim.subject, claim.horizon
    evidence: dict[str, Any] = {**claim.observer_evidence(), "tolerance": TOLERANCE}
    try:
        const = theorem2_constants(base, horizon)
        rates = disturbance_rate_per_axis(base, horizon)
    except UnsupportedExpression as exc:
        evidence["reason"] = f"no rigorous bound of d_dot: {exc}"
        return CheckResult(claim=CLAIM, reference="Theorem 2 exponential stability",
                           barrier=sub.name, verdict="inconclusive", evidence=evidence)
    g = base.gains
    M = base.vessel.M
    predicted = [float(M[i, i]) * r["upper"] / g.kappa1 for i, r in enumerate(rates)]
    beta1, beta2 = const["beta1"], const["beta2"]
    radius = float(np.sqrt(2 * beta2 / beta1)) if beta1 > 0 else None
    widths = half_widths(base, horizon)
    evidence.update({
        "beta1": beta1, "beta2": beta2, "U_dot_per_axis": rates, "kappa1": g.kappa1,
        "predicted_tail_d_tilde_M_ii_U_dot_i_over_kappa1": predicted,
        "radius_sqrt_2_beta2_over_beta1": radius, "constraint_half_widths": widths,
        "preconditions": const["preconditions"], "axes": list(AXES),
    })  # fmt: skip
    moving = [i for i, r in enumerate(rates) if r["lower"] > 0]
    constant = all(r["upper"] == 0 for r in rates)
    tail_d = np.zeros(3)
    tail_z1 = np.zeros(3)
    worst_decay = 0.0
    n_done = 0
    for traj in claim.simulate():
        n_done += 1
        tail = traj.t >= claim.tail_start
        if np.any(tail):
            tail_d = np.maximum(tail_d, np.max(np.abs(traj.d - traj.d_hat)[tail], axis=0))
            tail_z1 = np.maximum(tail_z1, np.max(np.abs(traj.z1)[tail], axis=0))
        if beta1 > 0 and traj.V2[0] > 0:
            envelope = traj.V2[0] * np.exp(-beta1 * traj.t)
            with np.errstate(all="ignore"):
                r = np.where(envelope > 0, traj.V2 / envelope, np.where(traj.V2 > 0, np.inf, 0))
            worst_decay = max(worst_decay, float(np.max(r)))
    evidence.update(run_settings(horizon, n_done))
    evidence["tail_start_s"] = claim.tail_start
    evidence["tail_max_abs_d_tilde"] = tail_d.tolist()
    evidence["tail_d_tilde_over_prediction"] = [
        float(a / b) if b > 0 else None for a, b in zip(tail_d, predicted, strict=True)]
    evidence["tail_max_abs_z1"] = tail_z1.tolist()
    evidence["largest_V2_over_V2_0_exp_minus_beta1_t"] = worst_decay
    uub = (f"what holds is exponential convergence to the ball V2 <= beta2/beta1 (35), "
           f"uniform ultimate boundedness with sqrt(2 beta2/beta1) = {radius:.4g} against "
           f"constraint half-widths {', '.join(f'{w:.3g}' for w in widths)}"
           if radius is not None else "beta1 <= 0: not even (35) applies")  # fmt: skip
    counterexample = None
    if moving:
        i = moving[0]
        verdict = "failed"
        counterexample = {
            "axis": AXES[i], "t": rates[i]["t_at_lower"], "abs_d_dot_at_least": rates[i]["lower"],
            "why": "at z1 = z2 = d_tilde = 0, (30) gives d_tilde_dot = d_dot(t) != 0: the origin "
                   "is not an equilibrium",
            "tail_max_abs_d_tilde": tail_d.tolist(),
        }  # fmt: skip
        evidence["finding"] = (
            f"not exponentially stable: d_dot != 0 (|d_dot_{AXES[i]}| reaches "
            f"{rates[i]['lower']:.3g} at t = {rates[i]['t_at_lower']:.4g} s), so the origin is "
            f"not an equilibrium; the tail of |d_tilde| over {n_done} runs is "
            f"{', '.join(f'{v:.3g}' for v in tail_d)} against M_ii U_dot_i/kappa1 = "
            f"{', '.join(f'{v:.3g}' for v in predicted)}"
            + (" (ratios " + ", ".join(f"{a / b:.2g}" for a, b in zip(tail_d, predicted,
                                                                     strict=True))
               + "): it stays of the order of the prediction instead of decaying to 0"
               if all(b > 0 and a > 0.1 * b for a, b in zip(tail_d, predicted, strict=True))
               else "") + f"; {uub}"
        )
    elif constant and beta1 > 0 and all(const["preconditions"].values()):
        ok = worst_decay <= 1 + TOLERANCE
        verdict = "passed" if ok else "failed"
        evidence["finding"] = (
            f"constant disturbance (d_dot = 0): the origin is an equilibrium and V2(t) <= V2(0) "
            f"exp(-beta1 t) {'holds' if ok else 'fails'} along {n_done} runs (largest ratio "
            f"{worst_decay:.3g}); tail |d_tilde| {', '.join(f'{v:.3g}' for v in tail_d)}"
        )
        if not ok:
            counterexample = {"largest_V2_over_V2_0_exp_minus_beta1_t": worst_decay}
    else:
        verdict = "inconclusive"
        evidence["reason"] = ("Theorem 2's preconditions do not hold" if beta1 <= 0 or not
                              all(const["preconditions"].values()) else
                              "d_dot could not be shown to vanish or not on the horizon")
        evidence["finding"] = evidence["reason"] + "; " + uub
    return CheckResult(claim=CLAIM, reference="Theorem 2 exponential stability",
                       barrier=sub.name, verdict=verdict, evidence=evidence,
                       counterexample=counterexample)  # fmt: skip
