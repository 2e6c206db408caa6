"""Claim ``invariance``: Theorem 2 keeps ``|E_i(t)| < 1`` for all ``t`` (the constraint set).

Runs of the barrier's controller (pbf for the universal barrier, tbf for the traditional one)
over the case's whole horizon (by default), from the case as given and from initial states
drawn inside the constraint set, a tenth of them for the case's own bounds and the rest for
:data:`~._runs.BOUND_DRAWS` bound sets drawn from the families of
:func:`ubf_verify.strategies.sample_bound_functions` (asymmetric and symmetric, time-varying
and constant, finite and infinite), each with and without the observer: ``runs`` runs in all
(:data:`~._runs.DEFAULT_RUNS`). A crossing of ``|E_i| = 1`` is a counterexample, reported with
its case TOML.

Theorem 2 assumes a bounded disturbance with bounded rate and its gain conditions; the paper
runs the traditional controller without the observer, which the theorem does not cover, so
those runs report what happens rather than what is promised.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..simulation.layout import AXES
from ._common import CheckResult, backend_for, method_for, simulate_each
from ._runs import ClaimRuns, drawn_cases, run_settings, split_runs, trajectory_claim

__all__ = ["check"]


@trajectory_claim
def check(claim: ClaimRuns, **_: object) -> CheckResult:
    """Search closed-loop runs for a constraint crossing (see the module notes)."""
    base, seed, horizon = claim.case, claim.seed, claim.horizon
    per_setting = split_runs(claim.runs, 2)
    own = max(0, (per_setting - 1) // 10)  # drawn states for the case's own bounds
    cases = [base, *drawn_cases(base, own, seed, vary_bounds=False),
             *drawn_cases(base, per_setting - 1 - own, seed + 1, vary_bounds=True)]
    sub = claim.subject
    method = method_for(sub)
    label = getattr(method, "name", str(method))
    per_run: list[dict[str, Any]] = []
    crossings: list[dict[str, Any]] = []
    unsolved = 0
    worst_margin = np.inf
    worst_at: dict[str, Any] | None = None
    for observer in (True, False):
        trajs = simulate_each(cases, method, observer, t_final=horizon, progress=claim.progress)
        for c, traj in zip(cases, trajs, strict=True):
            absE = np.abs(traj.E)
            finite = np.isfinite(absE)
            margin = float(1.0 - np.max(np.where(finite, absE, 0.0)))
            entry = {"case": c.name, "observer": observer, "crossed": traj.violated,
                     "t_end": float(traj.t[-1]), "min_margin_1_minus_abs_E": margin}  # fmt: skip
            per_run.append(entry)
            if traj.violated:
                crossings.append({
                    "case": c.name, "observer": observer, "method": label,
                    "t_violation": traj.t_violation, "axis": AXES[traj.axis_violation or 0],
                    "lower": list(c.lower.texts), "upper": list(c.upper.texts),
                    "eta0": c.eta0.tolist(), "nu0": c.nu0.tolist(), "case_toml": c.to_toml(),
                })  # fmt: skip
            elif not traj.solver_success:
                unsolved += 1
                entry["solver_message"] = traj.solver_message
            if not traj.violated and margin < worst_margin:
                worst_margin = margin
                i = int(np.argmax(np.max(np.where(finite, absE, 0.0), axis=1)))
                worst_at = {"case": c.name, "observer": observer, "t": float(traj.t[i]),
                            "E": traj.E[i].tolist(), "lower": list(c.lower.texts),
                            "upper": list(c.upper.texts)}  # fmt: skip
    with_obs = [r for r in per_run if r["observer"]]
    without = [r for r in per_run if not r["observer"]]
    evidence: dict[str, Any] = {
        **run_settings(horizon, len(per_run)), "seed": seed, "method": label,
        "bound_sets": sorted({(tuple(c.lower.texts), tuple(c.upper.texts)) for c in cases}),
        "backend": backend_for(method), "barrier": sub.describe(),
        "crossings_with_observer": sum(r["crossed"] for r in with_obs),
        "crossings_without_observer": sum(r["crossed"] for r in without),
        "unsolved_runs": unsolved, "smallest_margin_of_kept_runs": worst_margin
        if np.isfinite(worst_margin) else None, "where": worst_at, "per_run": per_run,
    }  # fmt: skip
    if crossings:
        verdict = "failed"
        evidence["finding"] = (
            f"{len(crossings)} of {len(per_run)} runs crossed the constraint "
            f"({evidence['crossings_with_observer']} with observer, "
            f"{evidence['crossings_without_observer']} without)"
        )
    elif unsolved:
        verdict = "inconclusive"
    else:
        verdict = "passed"
        evidence["finding"] = (
            f"no crossing in {len(per_run)} runs of {horizon:g} s ({len(cases)} initial states "
            f"and bound sets, with and without the observer); smallest margin 1 - |E_i| "
            f"{worst_margin:.3g}"
        )
    return CheckResult(
        claim="|E_i(t)| < 1 for all t along runs from initial states inside the set, for drawn "
              "bound functions, with and without the observer.",
        reference="Theorem 2 invariance", barrier=sub.name, verdict=verdict, evidence=evidence,
        counterexample={"crossings": crossings[:3]} if crossings else None,
    )  # fmt: skip
