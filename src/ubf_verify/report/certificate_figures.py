"""The two figures of the certificate section of the comparison report.

1. :func:`fig_certified_bound`: per axis, the run's ``z1_i(t)`` inside the constraint band
   ``[-k_l,i(t), k_u,i(t)]`` with the certified ultimate band ``|z1_i| <= b_i`` of
   :func:`ubf_verify.certify` (top row, linear), and the same as ``|z1_i(t)|`` on a log
   scale (bottom row), where the runs, millimetres, and the bound, about a metre, can both
   be read.
2. :func:`fig_certified_region`: the certified sets in the plane of ``(z1_x, z1_y)``: the
   exact projection of ``{V2 <= c}`` (and of ``{V2 <= c*}`` where a region under actuator
   limits is certified) at ``t = 0``, which is ``{V_x + V_y <= level}`` (the other terms of
   ``V2`` are >= 0 and vanish together), with the constraint box, the run's path, its
   initial state and the falsifier's initial states outside the region.

The numbers come from :meth:`ubf_verify.certify.CertifyResult.as_dict`; nothing is
recomputed here except the barrier on a grid for the contour.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..barriers import select_bound  # noqa: E402
from ..simulation.trajectory import Trajectory  # noqa: E402
from .figures import _legend_outside, run_label  # noqa: E402

__all__ = ["fig_certified_bound", "fig_certified_region"]

_ERR = (r"$z_{1,x}$ [m]", r"$z_{1,y}$ [m]", r"$z_{1,\psi}$ [rad]")
_ABS = (r"$|z_{1,x}|$ [m]", r"$|z_{1,y}|$ [m]", r"$|z_{1,\psi}|$ [rad]")


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(float(x))


def fig_certified_bound(traj: Trajectory, cert: dict[str, Any]) -> Figure:
    """Certified ultimate bound on ``|z1_i|`` against the constraint band and the run.

    Parameters
    ----------
    traj : Trajectory
        The run of the certified method on the certified case.
    cert : dict
        :meth:`~ubf_verify.certify.CertifyResult.as_dict` of that case and method.

    Returns
    -------
    Figure
        Two rows of three axes: signed ``z1_i`` [m, m, rad] with the bands (linear) and
        ``|z1_i|`` with the bound, the constraint and the simulated tail maximum (log).
    """
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 6.2), sharex=True, layout="constrained")
    fig.suptitle(f"Certified ultimate bound (Theorem 2, (32)) against the constraint and the "
                 f"run\ncase '{cert['case']}', {run_label(traj)} ({cert['method']}): "
                 "c = beta2/beta1 = "
                 + (f"{cert['c']:.4g}" if _finite(cert.get("c")) else "not certified"),
                 fontsize=9)  # fmt: skip
    bound = cert["ultimate_bound_z1"]
    tail = cert.get("tail_max_abs_z1") or [None] * 3
    t = traj.t
    tail_start = traj.case.tail_start
    for i in range(3):
        lo, up = traj.k_lower[:, i], traj.k_upper[:, i]
        top, bottom = axes[0, i], axes[1, i]
        have_k = bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(up)))
        b = bound[i]
        if have_k:
            top.fill_between(t, -lo, up, color="0.88", lw=0, label=r"constraint $(-k_l, k_u)$")
            bottom.plot(t, up, "k--", lw=1.0, label=r"$k_u$")
            bottom.plot(t, lo, "k:", lw=1.0, label=r"$k_l$")
        if _finite(b):
            # the certified band, drawn within the constraint (the bound can exceed it)
            hi_b = np.minimum(b, up) if have_k else np.full_like(t, b)
            lo_b = np.maximum(-b, -lo) if have_k else np.full_like(t, -b)
            top.fill_between(t, lo_b, hi_b, facecolor="none", edgecolor="tab:green",
                             hatch="///", lw=0.0, label=r"certified $|z_1| \leq b$")  # fmt: skip
            bottom.axhline(b, color="tab:green", lw=1.4, label=r"certified bound $b$")
        else:
            top.text(0.5, 0.96, "no certified bound", transform=top.transAxes, ha="center",
                     va="top", fontsize=7)  # fmt: skip
        top.plot(t, traj.z1[:, i], color="tab:blue", lw=1.0, label=f"run ({cert['method']})")
        mag = np.abs(traj.z1[:, i])
        # log axis: exact zeros (a sample on the reference) are left out, not clipped
        bottom.plot(t, np.where(mag > 0, mag, np.nan), color="tab:blue", lw=1.0)
        if _finite(tail[i]):
            bottom.axhline(float(tail[i]), color="tab:orange", lw=1.0, ls="-.",
                           label="simulated tail max")  # fmt: skip
        bottom.axvspan(tail_start, t[-1], color="tab:orange", alpha=0.07, lw=0,
                       label="tail window")  # fmt: skip
        bottom.set_yscale("log")
        top.set_ylabel(_ERR[i])
        bottom.set_ylabel(_ABS[i])
        bottom.set_xlabel("t [s]")
        top.set_title(f"{'xy'[i] if i < 2 else 'psi'}: b = {b:.3g}" if _finite(b)
                      else f"{'xy'[i] if i < 2 else 'psi'}", fontsize=8)  # fmt: skip
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    _legend_outside(fig, axes.ravel())
    return fig


def _level_grid(method: Any, k_lo: np.ndarray, k_up: np.ndarray, n: int = 241):
    """``V_x + V_y`` on a grid of the open constraint box of ``(z1_x, z1_y)`` at ``t = 0``."""
    shrink = 1.0 - 1e-6
    zx = np.linspace(-k_lo[0] * shrink, k_up[0] * shrink, n)
    zy = np.linspace(-k_lo[1] * shrink, k_up[1] * shrink, n)
    X, Y = np.meshgrid(zx, zy)
    z1 = np.stack([X, Y, np.zeros_like(X)], axis=-1)
    k = select_bound(z1, np.broadcast_to(k_lo, z1.shape), np.broadcast_to(k_up, z1.shape))[0]
    V = method.barrier.V(z1, k, outside="zero")
    return X, Y, V[..., 0] + V[..., 1]


def fig_certified_region(traj: Trajectory, cert: dict[str, Any]) -> Figure:
    """The certified sets and the falsifier's points in the plane of ``(z1_x, z1_y)``.

    Parameters
    ----------
    traj : Trajectory
        The run of the certified method on the certified case (its method gives the barrier).
    cert : dict
        :meth:`~ubf_verify.certify.CertifyResult.as_dict` of that case and method.

    Returns
    -------
    Figure
        One axes [m] x [m]: the constraint box at ``t = 0``, the projections of
        ``{V2 <= c}`` and ``{V2 <= c*}``, the run's path, its ``z1(0)`` and the falsifier's
        initial states (marked by whether the run crossed the constraint).
    """
    case = traj.case
    fig, ax = plt.subplots(figsize=(6.6, 5.8), layout="constrained")
    fig.suptitle(f"Certified sets in the plane of (z1_x, z1_y) at t = 0 (projection of V2)\n"
                 f"case '{cert['case']}', {cert['method']}", fontsize=9)  # fmt: skip
    k_lo = np.asarray(case.lower.jet(0.0)[0], float)
    k_up = np.asarray(case.upper.jet(0.0)[0], float)
    box = bool(np.all(np.isfinite(k_lo[:2])) and np.all(np.isfinite(k_up[:2])))
    levels: list[tuple[float, str, str]] = []
    if _finite(cert.get("c")):
        levels.append((float(cert["c"]), "tab:green", f"ultimate set V2 <= c = {cert['c']:.3g}"))
    if _finite(cert.get("c_star")):
        levels.append((float(cert["c_star"]), "tab:purple",
                       f"certified region V2 <= c* = {cert['c_star']:.3g}"))  # fmt: skip
    notes = []
    if box:
        ax.add_patch(plt.Rectangle((-k_lo[0], -k_lo[1]), k_lo[0] + k_up[0], k_lo[1] + k_up[1],
                                   fill=False, ec="k", ls="--", lw=1.0,
                                   label=r"constraint $(-k_l, k_u)$ at t = 0"))  # fmt: skip
        X, Y, W = _level_grid(traj.settings.controller, k_lo, k_up)
        finite = W[np.isfinite(W)]
        for level, colour, label in levels:
            if finite.size and finite.min() < level < finite.max():
                ax.contourf(X, Y, W, levels=[finite.min(), level], colors=[colour], alpha=0.15)
                ax.contour(X, Y, W, levels=[level], colors=[colour], linewidths=1.4)
                ax.plot([], [], color=colour, lw=1.4, label=label)
            elif finite.size and level >= finite.max():
                notes.append(f"{label}: covers the whole box shown")
        ub = cert.get("ultimate_bound_z1") or [None, None]
        if _finite(ub[0]) and _finite(ub[1]):
            ax.add_patch(plt.Rectangle((-ub[0], -ub[1]), 2 * ub[0], 2 * ub[1], fill=False,
                                       ec="tab:olive", lw=1.4,
                                       label=f"certified limsup |z1| = ({ub[0]:.3g}, "
                                             f"{ub[1]:.3g}) m"))  # fmt: skip
        boxr = (cert.get("saturation") or {}).get("box_region") or {}
        full = boxr.get("region")
        if full:
            rx, ry = full["face_radius"][0], full["face_radius"][1]
            ax.add_patch(plt.Rectangle((-rx, -ry), 2 * rx, 2 * ry, fill=False,
                                       ec="tab:purple", ls="-.", lw=1.4,
                                       label="certified region, a level per axis (inner "
                                             "radius of its faces)"))  # fmt: skip
    else:
        notes.append("no finite constraint on x and y: no sets drawn")
    if cert.get("c_star") is None and cert.get("tau_max") is None:
        notes.append("no actuator limits: no region c*, no falsifier runs")
    elif cert.get("c_star") is None:
        notes.append("no region c* certified for these limits")
    ax.plot(traj.z1[:, 0], traj.z1[:, 1], color="tab:blue", lw=0.8,
            label=f"run ({cert['method']}), k(t) varies")  # fmt: skip
    ax.plot(traj.z1[0, 0], traj.z1[0, 1], "*", color="tab:blue", ms=11, label="run's z1(0)")
    ref0 = np.asarray(case.reference.jet(0.0)[0], float)
    fals = cert.get("falsified") or {}
    pts = [r for r in fals.get("outside_level", []) if "eta0" in r]
    for crossed, marker, colour, what in ((False, "o", "k", "kept"),
                                          (True, "x", "tab:red", "crossed")):  # fmt: skip
        sel = [np.asarray(r["eta0"], float) - ref0 for r in pts if bool(r.get("crossed"))
               == crossed]  # fmt: skip
        if sel:
            arr = np.array(sel)
            ax.plot(arr[:, 0], arr[:, 1], marker, color=colour, ms=6, ls="none",
                    mfc="none" if marker == "o" else colour,
                    label=f"falsifier z1(0), V2(0) = {fals.get('level', float('nan')):.3g}: "
                          f"{what}")  # fmt: skip
    if pts:
        notes.append("falsifier points: z1(0) of states with V2(0) at the level just outside; "
                     "z2(0) and d_tilde(0) carry the rest of V2, so a point's projection can "
                     "lie inside a set")  # fmt: skip
    if fals and not pts:
        notes.append("falsifier: no drawn state reached the level outside")
    own = fals.get("case_initial_state")
    if own and "margin_to_constraint" in own:
        limits = ", ".join(f"{v:g}" for v in own["tau_max"])
        notes.append(f"falsifier, the run's z1(0) with tau_max [{limits}]: "
                     f"{'crossed' if own.get('crossed') else 'kept'} the constraint, "
                     f"{'saturated' if own.get('saturated') else 'not saturated'}, closest "
                     f"approach 1 - max|E| = {own['margin_to_constraint']:.3g}")  # fmt: skip
    if notes:
        # above the axes (laid out with them), so that no note hides a point or a set
        wrapped = [textwrap.fill(n, 95) for n in notes]
        ax.set_title("\n".join(wrapped), fontsize=7, loc="left")
    ax.set_xlabel(r"$z_{1,x}$ [m]")
    ax.set_ylabel(r"$z_{1,y}$ [m]")
    ax.grid(alpha=0.3)
    if box:
        pad = 0.05
        ax.set_xlim(-k_lo[0] * (1 + pad), k_up[0] * (1 + pad))
        ax.set_ylim(-k_lo[1] * (1 + pad), k_up[1] * (1 + pad))
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=7, frameon=False)
    return fig
