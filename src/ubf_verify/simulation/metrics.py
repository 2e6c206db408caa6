"""Summary metrics of a run; the keys are a stable contract for JSON and CSV.

Per-axis entries are lists in the order ``[x, y, psi]``. A value that does not
exist (a margin to an absent bound, a tail window the run never reached, the
estimation error of a run without observer) is ``None``, never NaN or inf.
"""

from __future__ import annotations

import functools
import math
import platform
from typing import Any

import numpy as np

from .layout import AXES

__all__ = [
    "A_SIZE",
    "PER_AXIS_KEYS",
    "accumulator_metrics",
    "fold_axis",
    "fold_samples",
    "fold_totals",
    "library_versions",
    "new_accumulators",
    "trajectory_metrics",
    "without_wall_time",
]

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

    from .._version import __version__

    return {
        "ubf_verify": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": control.__version__,
        "sympy": sympy.__version__,
        "matplotlib": matplotlib.__version__,
    }


# The metric accumulator: one row of floats that a run's samples are folded into, one
# sample at a time (fold_axis, fold_totals), streamed by the compiled loop
# (ubf_verify.simulation.compiled.stream_metrics) or run over a trajectory's stored samples
# (trajectory_metrics); accumulator_metrics turns it into the metrics. Offsets and length:
_A_MAX_E, _A_MIN_MARGIN, _A_MIN_NMARGIN, _A_SUM_Z2, _A_MAX_Z, _A_MAX_TAU = 0, 3, 6, 9, 12, 15
_A_ENERGY, _A_PREV_T, _A_PREV_TAU2, _A_N_TAIL, _A_SUM_DERR2, _A_N = 18, 19, 20, 21, 22, 25
_A_TAIL_START, _A_SATURATED, _A_T_MIN_NMARGIN = 26, 27, 30
#: Floats in a metric accumulator.
A_SIZE = 33


def new_accumulators(tail_starts) -> np.ndarray:
    """Empty accumulators, one row per run, for the tail windows ``tail_starts`` [s]."""
    tail_starts = np.atleast_1d(np.asarray(tail_starts, dtype=np.float64))
    acc = np.zeros((tail_starts.size, A_SIZE))
    acc[:, _A_MIN_MARGIN : _A_MIN_MARGIN + 6] = np.inf
    acc[:, _A_TAIL_START] = tail_starts
    return acc


def fold_axis(acc, i, t, z, kl, ku, E, tau, tail, observer, d, d_hat) -> None:
    """Fold one axis of the sample at ``t`` into the accumulator.

    ``z`` the tracking error ``z1_i``, ``kl``, ``ku`` its bounds, ``E`` the normalised
    error, ``tau`` the applied input, ``tail`` whether ``t`` is in the tail window,
    ``d``, ``d_hat`` the disturbance and its estimate (used with ``observer``).
    """
    acc[_A_MAX_E + i] = max(acc[_A_MAX_E + i], abs(E))
    m = min(z + kl, ku - z)
    if math.isfinite(m):
        acc[_A_MIN_MARGIN + i] = min(acc[_A_MIN_MARGIN + i], m)
    if math.isfinite(kl) or math.isfinite(ku):
        if 1.0 - abs(E) < acc[_A_MIN_NMARGIN + i]:
            acc[_A_MIN_NMARGIN + i] = 1.0 - abs(E)
            acc[_A_T_MIN_NMARGIN + i] = t
    acc[_A_MAX_TAU + i] = max(acc[_A_MAX_TAU + i], abs(tau))
    if tail:
        acc[_A_SUM_Z2 + i] += z * z
        acc[_A_MAX_Z + i] = max(acc[_A_MAX_Z + i], abs(z))
        if observer:
            e = d - d_hat
            acc[_A_SUM_DERR2 + i] += e * e


def fold_totals(acc, t, tau0, tau1, tau2, sat0, sat1, sat2, tail) -> None:
    """Fold what the sample at ``t`` adds over the axes: the trapezoidal ``int |tau|^2 dt``
    of the applied ``tau``, the axes where the command saturates (``sat_i``), the counts."""
    if sat0:
        acc[_A_SATURATED] += 1.0
    if sat1:
        acc[_A_SATURATED + 1] += 1.0
    if sat2:
        acc[_A_SATURATED + 2] += 1.0
    tau_sq = tau0 * tau0 + tau1 * tau1 + tau2 * tau2
    if acc[_A_N] > 0.0:
        acc[_A_ENERGY] += 0.5 * (acc[_A_PREV_TAU2] + tau_sq) * (t - acc[_A_PREV_T])
    acc[_A_PREV_T] = t
    acc[_A_PREV_TAU2] = tau_sq
    acc[_A_N] += 1.0
    if tail:
        acc[_A_N_TAIL] += 1.0


def fold_samples(acc, t, z1, k_lower, k_upper, E, tau, cmd, tau_max, d, d_hat, observer):
    """Fold stored samples (rows of the ``(N, 3)`` arrays at the times ``t``) into ``acc``,
    as the compiled loop folds them while it runs."""
    for j in range(t.size):
        tj = t[j]
        tail = tj >= acc[_A_TAIL_START]
        for i in range(3):
            fold_axis(acc, i, tj, z1[j, i], k_lower[j, i], k_upper[j, i], E[j, i], tau[j, i],
                      tail, observer, d[j, i], d_hat[j, i])  # fmt: skip
        fold_totals(acc, tj, tau[j, 0], tau[j, 1], tau[j, 2], abs(cmd[j, 0]) > tau_max[0],
                    abs(cmd[j, 1]) > tau_max[1], abs(cmd[j, 2]) > tau_max[2], tail)  # fmt: skip


#: The fold functions, compiled by numba where they are called (:func:`register_folds`).
FOLDS = (fold_axis, fold_totals)


@functools.cache
def register_folds() -> None:
    """Make :data:`FOLDS` callable from numba-compiled code (once per process)."""
    from numba.extending import register_jitable

    for f in FOLDS:
        register_jitable(f)


@functools.cache
def _fold_samples_compiled():
    """:func:`fold_samples` compiled (cached on disk), or the Python function without numba."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return fold_samples
    register_folds()
    return numba.njit(cache=True, nogil=True)(fold_samples)


def accumulator_metrics(
    case: Any, settings: Any, acc: np.ndarray, t_end: float, n: int,
    t_violation: float | None, axis: int | None, wall: float, success: bool, message: str,
) -> dict[str, Any]:  # fmt: skip
    """The metrics (see :func:`trajectory_metrics`) of an accumulator of ``n`` samples.

    ``method`` is the run's method id as ``--method`` takes it (``pbf-noobs``: the controller
    with the run's observer setting), for a stored trajectory and a streamed run alike.
    """
    from ..methods.registry import choice_id

    absE = acc[_A_MAX_E : _A_MAX_E + 3].copy()
    nmargin = acc[_A_MIN_NMARGIN : _A_MIN_NMARGIN + 3]
    if t_violation is not None and settings.stop_at_crossing:
        absE[axis] = max(absE[axis], 1.0)
    n_tail = acc[_A_N_TAIL]
    has_tail = n_tail > 0
    tail = (lambda v: _finite_or_none(v)) if has_tail else (lambda v: [None, None, None])
    dhat = None
    if settings.observer and has_tail:
        dhat = _finite_or_none(np.sqrt(acc[_A_SUM_DERR2 : _A_SUM_DERR2 + 3] / n_tail))
    saturated = None
    if case.active_actuator is not None:
        saturated = [float(v) / max(n, 1) for v in acc[_A_SATURATED : _A_SATURATED + 3]]
    return {
        "case": case.name,
        "method": choice_id(settings.controller, settings.observer),
        "observer": bool(settings.observer),
        "t_final": float(settings.t_final),
        "t_end": float(t_end),
        "tail_start": float(case.tail_start),
        "max_abs_E": _finite_or_none(absE),
        "min_margin": _finite_or_none(acc[_A_MIN_MARGIN : _A_MIN_MARGIN + 3]),
        "min_normalized_margin": _finite_or_none(nmargin),
        "t_min_normalized_margin": [
            float(acc[_A_T_MIN_NMARGIN + i]) if math.isfinite(nmargin[i]) else None
            for i in range(3)
        ],
        "rms_tail": tail(np.sqrt(acc[_A_SUM_Z2 : _A_SUM_Z2 + 3] / max(n_tail, 1.0))),
        "max_abs_z1_tail": tail(acc[_A_MAX_Z : _A_MAX_Z + 3]),
        "max_abs_tau": _finite_or_none(acc[_A_MAX_TAU : _A_MAX_TAU + 3]),
        "energy": float(acc[_A_ENERGY]),
        "dhat_rms_error_tail": dhat,
        "saturated_fraction": saturated,
        "violated": t_violation is not None,
        "t_violation": t_violation,
        "axis_violation": None if axis is None else AXES[axis],
        "solver": {**settings.solver.as_dict(), "backend": settings.backend},
        "dt": float(settings.dt),
        "max_steps": int(settings.max_steps),
        "wall_time_s": float(wall),
        "solver_success": success,
        "solver_message": message,
        "n_samples": int(n),
    }


def trajectory_metrics(traj: Any) -> dict[str, Any]:
    """Metrics of a run (``traj``: a :class:`~.trajectory.Trajectory`; not imported here, since
    the trajectory module imports this one), its samples folded into an accumulator
    (:func:`fold_samples`) as the compiled loop folds them while it runs.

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
        (``int |tau|^2 dt`` [N^2 s], trapezoidal), ``dhat_rms_error_tail`` [3] (RMS of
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
    t = np.ascontiguousarray(traj.t, dtype=np.float64)
    s = traj.settings
    actuator = traj.case.active_actuator
    cmd = traj.tau if traj.tau_cmd is None else traj.tau_cmd
    tau_max = np.full(3, np.inf) if actuator is None else np.broadcast_to(actuator.tau_max, 3)
    d_hat = traj.d_hat if traj.observer else np.zeros_like(traj.z1)
    acc = new_accumulators(traj.case.tail_start)[0]
    arrays = (traj.z1, traj.k_lower, traj.k_upper, traj.E, traj.tau, cmd)
    _fold_samples_compiled()(
        acc, t, *(np.ascontiguousarray(a, dtype=np.float64) for a in arrays),
        np.ascontiguousarray(tau_max, dtype=np.float64),
        np.ascontiguousarray(traj.d, dtype=np.float64),
        np.ascontiguousarray(d_hat, dtype=np.float64), bool(traj.observer),
    )  # fmt: skip
    metrics = accumulator_metrics(
        traj.case, s, acc, float(t[-1]), int(t.size), traj.t_violation,
        traj.axis_violation,
        float(traj.wall_time_s), bool(traj.solver_success), traj.solver_message,
    )  # fmt: skip
    metrics["warnings"] = list(traj.case.warnings)
    return metrics


def without_wall_time(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` without ``wall_time_s``, for files that must not change from one run to
    the next (``reports/``): the wall time describes the machine, not the result."""
    return {k: v for k, v in metrics.items() if k != "wall_time_s"}
