"""Claim ``eq22-traj``: inequality (22) along simulated closed-loop trajectories.

``V1_dot`` is computed from the vessel state, independently of the controller's formulas: by
the chain rule ``sum_i (dV_i/dz1_i) z1_i_dot + (dV_i/dk_i) k_i_dot`` with
``z1_dot = R(psi) nu - eta_d_dot`` (Eq. (1)) and the bound rates from the case, and checked
against a fourth-order finite difference of the sampled ``V1(t)``. The right side of (22),
``-sum_i H1_i z1_i Upsilon_i + Upsilon^T R(psi) z2`` (which is
``-sum_i H1_i k_i^2 E_i^2/(1 - E_i^2) + ...`` for the universal barrier and the traditional
analogue with ``Upsilon_T``), is evaluated from the trajectory's ``z1`` and ``z2``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..barriers import select_bound
from ..kinematics import rotation
from ..simulation.layout import AXES
from ..simulation.trajectory import Trajectory
from ._common import CheckResult, backend_for
from ._runs import ClaimRuns, run_settings, trajectory_claim
from ._subject import resolve_subject

__all__ = ["FD_TOLERANCE", "SLACK_TOLERANCE", "check", "slack_along"]

#: Accepted violation of (22), relative to the size of its terms (float rounding).
SLACK_TOLERANCE: float = 1e-10
#: Largest accepted disagreement of the chain-rule ``V1_dot`` with the finite difference,
#: relative to the sum of the magnitudes of the terms of (22) at the same sample (the scale of
#: the slack); otherwise the run is inconclusive. Samples where ``V1_dot`` changes by more
#: than a tenth of its size between neighbouring samples of the stencil (a transient faster
#: than the output spacing resolves) are not compared.
FD_TOLERANCE: float = 1e-3
#: Output sample spacing of the runs [s]: (22) is tested at every sample, and the
#: fourth-order finite difference that cross-checks ``V1_dot`` agrees with it to about 5e-5 of
#: the terms at this spacing on the paper case (samples it does not resolve are left out and
#: counted, see :data:`FD_TOLERANCE`); 0.01 s gives 4e-6 at five times the cost.
DT: float = 0.05


def slack_along(traj: Trajectory, barrier: Any, h1_factor: float = 1.0) -> dict[str, Any]:
    """Slack of (22) at every sample of a trajectory.

    Returns
    -------
    dict
        ``slack`` (N,), ``scale`` (N,), ``V1_dot`` (N,), ``rhs`` (N,), ``fd_error`` (N,):
        ``|fd - V1_dot| / scale`` where the finite difference is resolved, NaN elsewhere,
        and ``fd_unresolved`` (int): samples left out because the samples do not resolve
        ``V1`` there (see :data:`FD_TOLERANCE`).
    """
    b = resolve_subject(barrier).barrier
    case = traj.case
    t = traj.t
    lower, upper = case.lower.jet(t), case.upper.jet(t)
    ref = case.reference.jet(t)
    R = rotation(traj.eta[:, 2])
    z1 = traj.eta - ref[:, 0, :]
    z1_dot = np.einsum("nij,nj->ni", R, traj.nu) - ref[:, 1, :]
    k, _, k_dot = select_bound(z1, lower[:, 0, :], upper[:, 0, :], (lower[:, 1, :], upper[:, 1, :]))
    Ups = b.dV_dz(z1, k)
    dVk = b.dV_dk(z1, k)
    V1_dot = np.sum(Ups * z1_dot + np.where(np.isfinite(k), dVk * k_dot, 0.0), axis=1)
    H1 = h1_factor * case.gains.H1
    Rz2 = np.einsum("nij,nj->ni", R, traj.z2)
    damp = H1 * z1 * Ups
    rhs = -np.sum(damp, axis=1) + np.sum(Ups * Rz2, axis=1)
    scale = (np.sum(np.abs(damp), axis=1) + np.sum(np.abs(Ups * Rz2), axis=1)
             + np.sum(np.abs(Ups * z1_dot), axis=1) + np.abs(V1_dot))  # fmt: skip
    V1 = np.sum(b.V(z1, k), axis=1)
    fd = np.full_like(V1, np.nan)
    unresolved = 0
    if t.size >= 5:
        h = t[1] - t[0]
        fd[2:-2] = (-V1[4:] + 8 * V1[3:-1] - 8 * V1[1:-3] + V1[:-4]) / (12 * h)
        # V is only C^1 where z1_i changes sign (the bound switches, Eq. (6)): the stencil is
        # not accurate across such a switch, so those samples are left out of the comparison.
        sign = z1 > 0
        switch = np.any(sign[1:] != sign[:-1], axis=1)
        near = np.zeros(t.size, bool)
        for shift in range(-2, 2):
            idx = np.nonzero(switch)[0] + 1 + shift
            near[idx[(idx >= 0) & (idx < t.size)]] = True
            idx = idx - 1
            near[idx[(idx >= 0) & (idx < t.size)]] = True
        fd[near] = np.nan
        # where V1_dot changes by more than a tenth of its size from one sample to the next
        # inside the stencil, the samples do not resolve V1 (a spike near a bound at the
        # start): the difference there says nothing about the chain rule
        windows = np.lib.stride_tricks.sliding_window_view
        jump = np.max(windows(np.abs(np.diff(V1_dot)), 4), axis=1)  # stencil i-2..i+2
        size = np.max(windows(np.abs(V1_dot), 5), axis=1)
        fast = np.zeros(t.size, bool)
        fast[2:-2] = jump > 0.1 * size + FD_TOLERANCE * scale[2:-2]
        unresolved = int(np.count_nonzero(fast & np.isfinite(fd)))
        fd[fast] = np.nan
    fd_err = np.abs(fd - V1_dot) / np.maximum(scale, 1e-300)
    return {"slack": rhs - V1_dot, "scale": scale, "V1_dot": V1_dot, "rhs": rhs,
            "fd_error": fd_err, "fd_unresolved": unresolved}  # fmt: skip


@trajectory_claim
def check(claim: ClaimRuns, *, dt: float = DT, h1_factor: float = 1.0, **_: object) -> CheckResult:
    """Check (22) at every output sample of closed-loop runs.

    Runs: the case as given and ``runs - 1`` variants with initial states drawn inside the
    constraint set, with the barrier's controller (pbf or tbf) and its default observer
    setting, over the case's whole horizon unless ``t_final`` is given.

    Parameters
    ----------
    dt : float
        Output sample spacing [s] (:data:`DT`).
    h1_factor : float
        Multiplies ``H1`` in the right side (``1``: the paper's claim; larger values test
        that the check can fail).
    """
    sub, horizon = claim.subject, claim.horizon
    method = sub.method
    trajs = claim.simulate(sub.observer, dt=dt)
    worst: dict[str, Any] | None = None
    fd_worst = 0.0
    fd_samples = 0
    fd_unresolved = 0
    samples = 0
    counterexample = None
    n_runs = 0
    for traj in trajs:
        n_runs += 1
        s = slack_along(traj, sub, h1_factor)
        rel = s["slack"] / np.maximum(s["scale"], 1e-300)
        samples += rel.size
        i = int(np.argmin(rel))
        fd = np.asarray(s["fd_error"], float)
        fd_finite = fd[np.isfinite(fd)]
        fd_samples += fd_finite.size
        fd_unresolved += s["fd_unresolved"]
        if fd_finite.size:
            fd_worst = max(fd_worst, float(fd_finite.max()))
        here = {"case": traj.case.name, "t": float(traj.t[i]), "relative_slack": float(rel[i]),
                "slack": float(s["slack"][i]), "V1_dot": float(s["V1_dot"][i]),
                "rhs": float(s["rhs"][i]), "E": traj.E[i].tolist(),
                "eta0": traj.case.eta0.tolist()}  # fmt: skip
        if worst is None or here["relative_slack"] < worst["relative_slack"]:
            worst = here
        if rel[i] < -SLACK_TOLERANCE and counterexample is None:
            counterexample = here | {"case_toml": traj.case.to_toml()}
    evidence: dict[str, Any] = {
        **run_settings(horizon, n_runs), "samples": samples, "seed": claim.seed,
        "method": sub.method_id, "observer": sub.observer, "backend": backend_for(method),
        "barrier": sub.describe(),
        "slack_tolerance": SLACK_TOLERANCE, "fd_tolerance": FD_TOLERANCE, "dt": dt,
        "relative_slack": "(rhs - V1_dot) / (sum of |terms|)",
        "worst": worst, "chain_rule_vs_finite_difference": fd_worst,
        "finite_difference_error": "|fd - V1_dot| / (sum of |terms|) at each sample",
        "finite_difference_samples": fd_samples,
        "finite_difference_unresolved_samples": fd_unresolved, "h1_factor": h1_factor,
        "axes": list(AXES),
    }  # fmt: skip
    if counterexample is not None:
        verdict = "failed"
    elif fd_samples == 0:
        verdict = "inconclusive"
        evidence["reason"] = "no sample where the finite difference could cross-check V1_dot"
    elif fd_worst > FD_TOLERANCE:
        verdict = "inconclusive"
        evidence["reason"] = "the chain-rule V1_dot disagrees with the finite difference"
    else:
        verdict = "passed"
        evidence["finding"] = (
            f"(22) holds at all {samples} samples of {n_runs} runs of {horizon:g} s (smallest "
            f"relative slack {worst['relative_slack']:.3g}); the chain-rule V1_dot agrees with "
            f"the finite difference to {fd_worst:.2g} of the terms"
        ) if worst is not None else "no sample"
    return CheckResult(
        claim="V1_dot <= -sum H1_i z1_i Upsilon_i + Upsilon^T R z2 at every sample of the runs.",
        reference="(22) along trajectories", barrier=sub.name, verdict=verdict,
        evidence=evidence, counterexample=counterexample,
    )  # fmt: skip
