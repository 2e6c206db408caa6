"""Claim ``bound-35-tightness``: how far the ultimate bound of (35) is from the runs.

As ``t -> inf``, (35) leaves ``V2 <= beta2/beta1``; with the barrier's own lower bound
``V >= m k^(p-2) z^2`` (:mod:`._lower_bound`) that is ``|z1_i| <= k_i^((2-p)/2)
sqrt(beta2/(m beta1))``: ``sqrt(2 beta2/beta1)`` for the universal barrier. Theorem 2
presents this as convergence of the tracking error to a small neighbourhood of the origin.
The check compares the bound, per constrained axis, with the constraint half-width
``min_t min(k_l,i, k_u,i)`` (a bound no smaller than the constraint says nothing the constraint
does not) and with the largest tail error ``max |z1_i(t)|, t >= tail_start`` of runs with the
observer (the case and drawn initial states, the case's whole horizon by default), reported as
the ratio of bound to tail error (the bound holds only as ``t -> inf``; (35) at finite ``t`` is
claim ``exp-bound``). ``passed`` when the bound lies inside the constraint on every
constrained axis; ``failed`` otherwise, with the axes where it does not.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..certify.paper_constants import theorem2_constants
from ..interval import UnsupportedExpression
from ..simulation.layout import AXES
from ._common import CheckResult
from ._lower_bound import quadratic_lower_bound, z1_bound
from ._runs import ClaimRuns, run_settings, trajectory_claim
from .exp_stability import half_widths

__all__ = ["CLAIM", "check"]

CLAIM = ("The ultimate bound of (35) on |z1_i| (sqrt(2 beta2/beta1) for the universal barrier) "
         "confines the tracking error to a neighbourhood inside the constraint set.")


@trajectory_claim
def check(claim: ClaimRuns, **_: object) -> CheckResult:
    """Compare the ultimate bound of (35) with the constraint and the runs (module notes)."""
    base, sub, horizon = claim.case, claim.subject, claim.horizon
    evidence: dict[str, Any] = {**claim.observer_evidence(), "axes": list(AXES)}
    try:
        const = theorem2_constants(base, horizon)
    except UnsupportedExpression as exc:
        evidence["reason"] = f"no rigorous bound of ||d_dot||: {exc}"
        return CheckResult(claim=CLAIM, reference="Theorem 2 (35) tightness", barrier=sub.name,
                           verdict="inconclusive", evidence=evidence)  # fmt: skip
    beta1, beta2 = const["beta1"], const["beta2"]
    lower = quadratic_lower_bound(sub)
    evidence.update({"beta1": beta1, "beta2": beta2, "lower_bound_of_V": lower["statement"],
                     "z1_bound_used": lower["z1_bound"]})  # fmt: skip
    if beta1 <= 0 or not all(const["preconditions"].values()) or lower["z1_bound"] is None:
        evidence["reason"] = ("Theorem 2's preconditions do not hold (beta1 <= 0)"
                              if lower["z1_bound"] is not None else
                              f"no bound on |z1| follows from this barrier ({lower['status']})")
        return CheckResult(claim=CLAIM, reference="Theorem 2 (35) tightness", barrier=sub.name,
                           verdict="inconclusive", evidence=evidence)  # fmt: skip
    widths = np.array(half_widths(base, horizon))
    t = np.linspace(0.0, horizon, 2001)
    k_big = np.max(np.maximum(base.lower.jet(t)[:, 0, :], base.upper.jet(t)[:, 0, :]), axis=0)
    # the bound on |z1_i| as t -> inf (Delta -> beta2/beta1); for p != 2 it grows with k, so
    # it is taken at the largest bound of the axis
    ultimate = z1_bound(lower, np.array([beta2 / beta1]), k_big[None, :])[0]
    radius = float(np.sqrt(2 * beta2 / beta1))
    tail_z1 = np.zeros(3)
    n_done = 0
    for traj in claim.simulate():
        n_done += 1
        tail = traj.t >= claim.tail_start
        if np.any(tail):
            tail_z1 = np.maximum(tail_z1, np.max(np.abs(traj.z1)[tail], axis=0))
    constrained = np.isfinite(widths)
    useless = [AXES[i] for i in range(3) if constrained[i] and not ultimate[i] < widths[i]]
    exceeded = [AXES[i] for i in range(3) if not tail_z1[i] <= ultimate[i]]
    evidence.update(run_settings(horizon, n_done))
    evidence.update({
        "radius_sqrt_2_beta2_over_beta1": radius, "ultimate_bound_on_abs_z1": ultimate.tolist(),
        "constraint_half_widths": widths.tolist(), "largest_bound_k": k_big.tolist(),
        "bound_over_half_width": [float(u / w) if np.isfinite(w) else None
                                  for u, w in zip(ultimate, widths, strict=True)],
        "tail_start_s": claim.tail_start, "tail_max_abs_z1": tail_z1.tolist(),
        "bound_over_tail_error": [float(u / e) if e > 0 else None
                                  for u, e in zip(ultimate, tail_z1, strict=True)],
        "axes_where_bound_is_not_inside_the_constraint": useless,
        "axes_where_a_tail_error_exceeds_the_ultimate_bound": exceeded,
    })  # fmt: skip
    per_axis = "; ".join(
        f"{AXES[i]}: bound {ultimate[i]:.3g} vs half-width {widths[i]:.3g}, tail error "
        f"{tail_z1[i]:.3g}" for i in range(3))  # fmt: skip
    verdict = "failed" if useless else "passed"
    if verdict == "failed":
        evidence["finding"] = (
            f"the ultimate bound of (35) does not lie inside the constraint on "
            f"{', '.join(useless)} (it says nothing the constraint does not); "
            f"sqrt(2 beta2/beta1) = {radius:.4g}; {per_axis} ({n_done} runs of {horizon:g} s)"
        )
    else:
        evidence["finding"] = (f"the bound lies inside the constraint: {per_axis} ({n_done} "
                               f"runs of {horizon:g} s)"
                               + (f"; the tail error still exceeds it on {', '.join(exceeded)} "
                                  "(the bound holds as t -> inf)" if exceeded else ""))
    counterexample = None
    if verdict == "failed":
        counterexample = {"axes": useless, "ultimate_bound_on_abs_z1":
                          ultimate.tolist(), "constraint_half_widths": widths.tolist(),
                          "tail_max_abs_z1": tail_z1.tolist()}  # fmt: skip
    return CheckResult(claim=CLAIM, reference="Theorem 2 (35) tightness", barrier=sub.name,
                       verdict=verdict, evidence=evidence,
                       counterexample=counterexample)  # fmt: skip
