"""Tightness from the other side: runs just outside a certified region under saturation.

Beside the certified ``c*`` (:mod:`.saturation`) two families of runs of the saturated loop
(the case with ``[actuator] tau_max``, integrated by the simulator itself):

- initial states on ``{V2 = (1 + margin) c*}``, just outside the region: ``z1(0)`` drawn with
  ``|E_i(0)|`` up to ``e_max`` and ``z2(0)`` along a drawn direction scaled to reach the level
  (``d_tilde(0) = d(0) - kappa1 nu(0)``: the simulator starts from ``x2_hat(0) = 0``);
- the case's own initial state with ``tau_max`` slightly below the smallest certified
  ``tau_max`` along its ray (``(1 - margin)`` times).

Where no region is certified (``c*`` does not exist), the drawn states are on
``{V2 = (1 + margin) c}`` (just outside the ultimate set) and the case's own initial state
runs with the given ``tau_max``: the falsifier then looks for a crossing under saturation
that the certificate could not exclude.

For each run: the largest ``|tau_cmd_i| / tau_max_i`` (saturation reached when ``>= 1``), the
smallest distance to the constraint ``1 - max_i |E_i|`` and whether the constraint was
crossed. The closest approach is the smallest distance over the runs (negative: crossed).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .initial import initial_parts, initial_V2

__all__ = ["falsify_outside"]


def _run(case: Any, choice: Any, tau_max: np.ndarray, t_final: float) -> dict[str, Any]:
    from ..case.uncertainty import Actuator
    from ..simulation import simulate

    sat_case = case.replace(actuator=Actuator(np.asarray(tau_max, float)))
    try:
        traj = simulate(sat_case, choice.method, choice.observer, backend="fused",
                        t_final=t_final)  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - a run that cannot finish is reported, not raised
        return {"error": f"{type(exc).__name__}: {exc}"[:200]}
    cmd = traj.tau_cmd if traj.tau_cmd is not None else traj.tau
    ratio = float(np.max(np.abs(cmd) / tau_max))
    with np.errstate(invalid="ignore"):
        Emax = float(np.nanmax(np.abs(traj.E)))
    return {"max_tau_ratio": ratio, "saturated": bool(ratio >= 1.0),
            "margin_to_constraint": 1.0 - Emax, "crossed": traj.t_violation is not None,
            "t_violation": traj.t_violation}  # fmt: skip


def falsify_outside(
    case: Any, choice: Any, saturation: dict[str, Any], P: np.ndarray, *, c: float,
    runs: int = 4,
    seed: int = 0, margin: float = 0.05, e_max: float = 0.5, t_final: float = 30.0,
) -> dict[str, Any]:  # fmt: skip
    """Runs just outside the certified region (see the module notes)."""
    from ..control_law import control_terms

    rng = np.random.default_rng(seed)
    tau_max = np.asarray(saturation["tau_max"], float)
    out: dict[str, Any] = {"seed": seed, "margin": margin, "t_final": t_final, "runs": runs}
    if saturation.get("region_kind") == "box":
        return out | _outside_box(case, choice, saturation, tau_max, rng, runs, margin, t_final)
    m = choice.method
    c_star = saturation.get("c_star")
    ref = case.reference.jet(0.0)
    lo, up = case.lower.jet(0.0), case.upper.jet(0.0)
    outside = []
    skipped = 0
    d0 = case.disturbance_scale * case.disturbance.value(0.0)
    level = (1 + margin) * (c_star if c_star is not None else c)
    out["level"] = level
    out["outside"] = "c_star" if c_star is not None else "c (no region certified)"
    if math.isfinite(level):
        for _ in range(runs):
            E_draw = rng.uniform(0, e_max, 3) * np.where(rng.random(3) < 0.5, -1.0, 1.0)
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            # z1(0) is halved until the least V2 over nu(0) is below the level
            for _halving in range(30):
                kk = np.where(E_draw < 0, lo[0], up[0])
                z1 = np.where(np.isfinite(kk), E_draw * kk, E_draw)
                eta0 = ref[0] + z1
                ct = control_terms(m, case.vessel, eta0, np.zeros(3), np.zeros(3), ref, lo, up,
                                   case.gains.H1, case.gains.H2, case.gains.beta)  # fmt: skip
                # the nu(0) of least V2 for this z1(0): z2 = nu - alpha and, with the
                # observer, d_tilde = d(0) - kappa1 nu (x2_hat(0) = 0) both enter V2
                Mv = case.vessel.M
                if choice.observer:
                    k1 = case.gains.kappa1
                    base = np.linalg.solve(Mv + k1**2 * P, Mv @ ct.alpha + k1 * P @ d0)
                else:
                    base = np.asarray(ct.alpha, float)

                def V2_at(s: float, eta0: Any = eta0, u: Any = u, base: Any = base) -> float:
                    return initial_V2(case.replace(eta0=eta0, nu0=base + s * u), m,
                                      choice.observer, P)["V2"]  # fmt: skip

                if V2_at(0.0) < level:
                    break
                E_draw = E_draw / 2
            else:
                skipped += 1
                continue
            hi = 1.0
            while V2_at(hi) < level and hi < 1e6:
                hi *= 2
            lo_s = 0.0
            for _ in range(40):
                mid = (lo_s + hi) / 2
                lo_s, hi = (mid, hi) if V2_at(mid) < level else (lo_s, mid)
            nu0 = base + hi * u
            try:
                start = case.replace(eta0=eta0, nu0=nu0)
            except Exception:  # noqa: BLE001 - a drawn state the case refuses is skipped
                continue
            outside.append({"V2_0": level, "eta0": eta0.tolist(), "nu0": nu0.tolist(),
                            **_run(start, choice, tau_max, t_final)})  # fmt: skip
    out["outside_level"] = outside
    out["drawn_states_below_level_unreachable"] = skipped
    below = None
    tmin = saturation.get("tau_max_min_for_initial")
    if tmin is not None and all(math.isfinite(x) for x in tmin):
        t_below = (1 - margin) * np.asarray(tmin)
        below = {"tau_max": t_below.tolist(), **_run(case, choice, t_below, t_final)}
    out["below_tau_min"] = below
    if c_star is None:
        out["case_initial_state"] = {"tau_max": tau_max.tolist(),
                                     **_run(case, choice, tau_max, t_final)}  # fmt: skip
    out.update(_summary(outside, [below, out.get("case_initial_state")]))
    return out


def _summary(drawn: list[dict[str, Any]], others: list[Any]) -> dict[str, Any]:
    """The closest approach over the drawn runs and the ``others`` (``None`` skipped), and how
    many drawn runs saturated and crossed the constraint."""
    runs = drawn + [r for r in others if r is not None]
    margins = [r["margin_to_constraint"] for r in runs if "margin_to_constraint" in r]
    return {"closest_approach": min(margins) if margins else None,
            "saturated_runs": sum(bool(r.get("saturated")) for r in drawn),
            "crossed_runs": sum(bool(r.get("crossed")) for r in drawn)}  # fmt: skip


def _outside_box(case: Any, choice: Any, saturation: dict[str, Any], tau_max: np.ndarray,
                 rng: Any, runs: int, margin: float, t_final: float) -> dict[str, Any]:  # fmt: skip
    """Runs from just outside a per-axis box (:mod:`.box_region`).

    ``z1(0)`` is drawn on one drawn axis at ``(1 + margin)`` times the box's face radius, the
    others inside at a drawn fraction of theirs; ``nu(0) = alpha(0)`` (``z2(0) = 0``). The
    simulator starts its observer from ``x2_hat(0) = 0``, so ``d_tilde(0) = d(0) - kappa1
    nu(0)``; how far outside the box each start lies is its ``outside_by`` (the largest of
    ``V_i / a_i`` and ``|d_tilde_i| / delta_i``; ``W_z = 0`` as ``z2(0) = 0``).
    """
    from ..control_law import control_terms

    reg = saturation["box_region"]["region"]
    a = np.asarray(reg["a"], float)
    rho = np.asarray(reg["face_radius"], float)
    delta = reg.get("d_tilde_box")
    m = choice.method
    ref = case.reference.jet(0.0)
    lo, up = case.lower.jet(0.0), case.upper.jet(0.0)
    rows = []
    for _ in range(runs):
        axis = int(rng.integers(3))
        frac = rng.uniform(0.0, 1.0, 3)
        frac[axis] = 1.0 + margin
        z1 = frac * rho * np.where(rng.random(3) < 0.5, -1.0, 1.0)
        eta0 = ref[0] + z1
        ct = control_terms(m, case.vessel, eta0, np.zeros(3), np.zeros(3), ref, lo, up,
                           case.gains.H1, case.gains.H2, case.gains.beta)  # fmt: skip
        nu0 = np.asarray(ct.alpha, float)
        try:
            start = case.replace(eta0=eta0, nu0=nu0)
        except Exception:  # noqa: BLE001 - a drawn state the case refuses is skipped
            continue
        parts = initial_parts(start, choice)
        ratios = list(np.asarray(parts["V_i"]) / a)
        if delta is not None:
            ratios += list(np.abs(parts["d_tilde"]) / np.asarray(delta, float))
        rows.append({"axis": axis, "eta0": eta0.tolist(), "nu0": nu0.tolist(),
                     "outside_by": float(max(ratios)), **_run(start, choice, tau_max, t_final)})
    own = {"tau_max": tau_max.tolist(), **_run(case, choice, tau_max, t_final)}
    return {"outside": "per-axis box (face radius x (1 + margin) on one axis)",
            "outside_level": rows, "case_initial_state": own, "below_tau_min": None,
            **_summary(rows, [own])}  # fmt: skip
