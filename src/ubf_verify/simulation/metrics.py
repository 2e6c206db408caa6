"""Summary metrics of a run; the keys are a stable contract for JSON and CSV.

Per-axis entries are lists in the order ``[x, y, psi]``. A value that does not
exist (a margin to an absent bound, a tail window the run never reached, the
estimation error of a run without observer) is ``None``, never NaN or inf.
"""

from __future__ import annotations

import platform
from typing import Any

import numpy as np

from .layout import AXES

__all__ = ["trajectory_metrics", "PER_AXIS_KEYS", "library_versions", "without_wall_time"]

#: Metrics that hold one value per axis.
PER_AXIS_KEYS = (
    "max_abs_E",
    "min_margin",
    "min_normalized_margin",
    "t_min_normalized_margin",
    "rms_tail",
    "max_abs_z1_tail",
    "max_abs_tau",
    "dhat_rms_error_tail",
    "saturated_fraction",
)


def _finite_or_none(values) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in np.atleast_1d(values)]


def library_versions() -> dict[str, str]:
    """Versions of the numerical libraries, recorded with every result."""
    import control
    import matplotlib
    import scipy
    import sympy

    from .. import __version__

    return {
        "ubf_verify": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": control.__version__,
        "sympy": sympy.__version__,
        "matplotlib": matplotlib.__version__,
    }


def trajectory_metrics(traj: Any) -> dict[str, Any]:
    """Metrics of a run (``traj``: a :class:`~.trajectory.Trajectory`; not imported here, since
    the trajectory module imports this one).

    Returns
    -------
    dict
        ``case``, ``method`` (the method id, as ``--method`` takes it: ``pbf-noobs`` for
        the universal controller without observer), ``observer``, ``t_final`` [s]
        (requested), ``t_end`` [s]
        (reached), ``tail_start`` [s], ``max_abs_E`` [3] (largest ``|E_i|``; 1.0 on
        the axis that crossed), ``min_margin`` [3] (smallest distance of ``z1_i``
        to the nearer bound [m, m, rad]), ``min_normalized_margin`` [3] (smallest
        ``1 - |E_i|``), ``t_min_normalized_margin`` [3] (the first sample time where it
        occurs [s]; ``None`` on an axis without bounds), ``rms_tail`` [3] and
        ``max_abs_z1_tail`` [3] (over
        ``t >= tail_start``), ``max_abs_tau`` [3] [N, N, N m], ``energy``
        (``int |tau|^2 dt`` [N^2 s]), ``dhat_rms_error_tail`` [3] (RMS of
        ``d - d_hat`` in the tail, ``None`` without observer), ``saturated_fraction`` [3]
        (share of the samples where the law's command exceeded the actuator's limit,
        ``|tau_cmd_i| > tau_max_i``; ``None`` for a case without actuator limits),
        ``violated``,
        ``t_violation`` [s], ``axis_violation`` (``"x"``, ``"y"``, ``"psi"``),
        ``solver`` (method, rtol, atol, max_step and the ``backend`` that integrated the
        loop), ``dt`` [s], ``max_steps``, ``wall_time_s``,
        ``solver_success``, ``solver_message``, ``n_samples``, ``warnings`` (the case's
        validation notes: what could not be proven, where Theorem 2's assumptions fail).
    """
    t = traj.t
    s = traj.settings
    tail_start = traj.case.tail_start
    tail = t >= tail_start
    has_tail = bool(np.any(tail))

    absE = np.max(np.abs(traj.E), axis=0)
    if traj.violated and traj.settings.stop_at_crossing:
        absE[traj.axis_violation] = max(absE[traj.axis_violation], 1.0)
    margin = np.minimum(traj.z1 + traj.k_lower, traj.k_upper - traj.z1)
    margin = np.where(np.isfinite(margin), margin, np.inf)
    norm_margin = np.where(
        np.isfinite(traj.k_lower) | np.isfinite(traj.k_upper), 1.0 - np.abs(traj.E), np.inf
    )
    tau_sq = np.sum(traj.tau**2, axis=1)
    j_min = np.argmin(norm_margin, axis=0)
    t_min = [
        float(t[j]) if np.isfinite(norm_margin[j, i]) else None for i, j in enumerate(j_min)
    ]

    def tail_stat(f) -> list[float | None]:
        if not has_tail:
            return [None, None, None]
        return _finite_or_none(f(traj.z1[tail]))

    if traj.observer and has_tail:
        d_err = traj.d[tail] - traj.d_hat[tail]
        dhat_rms = _finite_or_none(np.sqrt(np.mean(d_err**2, axis=0)))
    else:
        dhat_rms = None

    saturated = None
    actuator = traj.case.active_actuator
    if actuator is not None:
        cmd = traj.tau if traj.tau_cmd is None else traj.tau_cmd
        saturated = [float(v) for v in np.mean(np.abs(cmd) > actuator.tau_max, axis=0)]

    return {
        "case": traj.case.name,
        # the id the user passes to --method (pbf-noobs, not the controller's name pbf)
        "method": traj.method_id,
        "observer": bool(s.observer),
        "t_final": float(s.t_final),
        "t_end": float(t[-1]),
        "tail_start": float(tail_start),
        "max_abs_E": _finite_or_none(absE),
        "min_margin": _finite_or_none(np.min(margin, axis=0)),
        "min_normalized_margin": _finite_or_none(np.min(norm_margin, axis=0)),
        "t_min_normalized_margin": t_min,
        "rms_tail": tail_stat(lambda z: np.sqrt(np.mean(z**2, axis=0))),
        "max_abs_z1_tail": tail_stat(lambda z: np.max(np.abs(z), axis=0)),
        "max_abs_tau": _finite_or_none(np.max(np.abs(traj.tau), axis=0)),
        "energy": float(np.trapezoid(tau_sq, t)) if t.size > 1 else 0.0,
        "dhat_rms_error_tail": dhat_rms,
        "saturated_fraction": saturated,
        "violated": traj.violated,
        "t_violation": traj.t_violation,
        "axis_violation": None if traj.axis_violation is None else AXES[traj.axis_violation],
        "solver": {**s.solver.as_dict(), "backend": s.backend},
        "dt": float(s.dt),
        "max_steps": int(s.max_steps),
        "wall_time_s": float(traj.wall_time_s),
        "solver_success": bool(traj.solver_success),
        "solver_message": traj.solver_message,
        "n_samples": int(t.size),
        "warnings": list(traj.case.warnings),
    }


def without_wall_time(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` without ``wall_time_s``, for files that must not change from one run to
    the next (``reports/``): the wall time describes the machine, not the result."""
    return {k: v for k, v in metrics.items() if k != "wall_time_s"}
