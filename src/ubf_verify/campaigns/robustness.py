"""Robustness of a run: how close it came to a bound, as one signed number.

    rho = min over samples t and bounded axes i of (1 - |E_i(t)|)        (E of Eq. (7))

``rho > 0`` means the run stayed inside the constraint set with that normalised margin
to spare; ``rho <= 0`` means a crossing (Remark 1). The quadratic law is defined
beyond the bounds and its runs continue, so their ``rho`` is negative after a crossing
(the deepest excursion). The barrier laws are undefined at ``|E_i| = 1`` and their
runs end at the crossing, so their ``rho`` is exactly ``0`` there: how far they would
have gone does not exist. An axis without a bound has ``E_i = z1_i / k_i = 0``
(``k_i = inf``, :func:`~ubf_verify.simulation.loop_parts.axis_margin`), so its margin is 1 at
every sample: a case with no bound at all (the built-in ``unconstrained``) has
``rho = 1``, and its worst point is the first sample on axis ``x`` (every sample and axis
tie, and ties go to the earlier time, then the first axis). The same definition
(:func:`rho_from_metrics`) is applied to the metrics of ``ubf-verify simulate``, so a
worst case written as a case file can be checked by simulating it again.
"""

from __future__ import annotations

from typing import Any

from ..simulation.layout import AXES

__all__ = ["ROW_METRICS", "metric_columns", "rho_from_metrics", "worst_point", "member_row"]

#: Per-axis metrics stored with every member, as ``<name>_<axis>`` columns.
ROW_METRICS = ("min_normalized_margin", "rms_tail", "max_abs_tau")
#: Control channels of the ``max_abs_tau_*`` and ``saturated_fraction_*`` columns.
TAU_CHANNELS = ("tau_u", "tau_v", "tau_r")


def metric_columns(key: str) -> tuple[str, str, str]:
    """Column names of the per-axis metric ``key`` of :data:`ROW_METRICS`.

    The error metrics are per pose axis (``rms_tail_x``, ``_y``, ``_psi``); the control
    effort is per channel of tau, named as everywhere else (``max_abs_tau_u``, ``_v``,
    ``_r``).
    """
    if key == "max_abs_tau":
        return tuple(f"max_abs_{ch}" for ch in TAU_CHANNELS)  # type: ignore[return-value]
    return tuple(f"{key}_{axis}" for axis in AXES)  # type: ignore[return-value]


def rho_from_metrics(metrics: dict[str, Any]) -> float:
    """``rho`` of a run from its :meth:`Trajectory.metrics` (see the module docstring).

    An axis without a bound contributes its margin 1 (``E_i = 0``); a case without any
    bound has ``rho = 1``.
    """
    margins = [m for m in metrics["min_normalized_margin"] if m is not None]
    rho = float(min(margins, default=1.0))
    if metrics["violated"]:
        rho = min(rho, 0.0)
    return rho


def worst_point(metrics: dict[str, Any], stop_at_crossing: bool) -> tuple[float, str]:
    """Time [s] and axis of the smallest ``1 - |E_i|`` (the crossing, for a run ended by one).

    From the metrics ``min_normalized_margin`` and ``t_min_normalized_margin`` (the first
    sample where the smallest value occurs); ties between axes go to the earlier time.
    Without any bound every sample ties at margin 1: the first sample, axis ``x``.
    """
    if metrics["violated"] and stop_at_crossing:
        return float(metrics["t_violation"]), str(metrics["axis_violation"])
    candidates = [
        (m, t, i)
        for i, (m, t) in enumerate(
            zip(metrics["min_normalized_margin"], metrics["t_min_normalized_margin"], strict=True)
        )
        if m is not None
    ]
    if not candidates:  # no bound: 1 - |E_i| = 1 everywhere, the first sample and axis
        return 0.0, AXES[0]
    _, t, i = min(candidates)
    return float(t), AXES[i]


def member_row(metrics: dict[str, Any], stop_at_crossing: bool) -> dict[str, Any]:
    """The stored outcome of one member from its metrics: ``rho``, where it occurred, and
    summary metrics (:data:`ROW_METRICS`).

    ``stop_at_crossing``: whether the method's runs end at a crossing (the barrier laws).
    Values that do not exist are ``None`` (never NaN or inf).
    """
    t_worst, axis_worst = worst_point(metrics, stop_at_crossing)
    row: dict[str, Any] = {
        "rho": rho_from_metrics(metrics),
        "worst_time": t_worst,
        "worst_axis": axis_worst,
        "violated": bool(metrics["violated"]),
        "t_violation": metrics["t_violation"],
        "axis_violation": metrics["axis_violation"],
        "t_end": metrics["t_end"],
        "solver_success": bool(metrics["solver_success"]),
        # why a run stopped early (a run limit, a solver failure); None for a run that ended
        "solver_message": None if metrics["solver_success"] else str(metrics["solver_message"]),
    }
    for key in ROW_METRICS:
        for column, value in zip(metric_columns(key), metrics[key], strict=True):
            row[column] = value
    saturated = metrics.get("saturated_fraction")
    if saturated is not None:  # a case with actuator limits: one column per channel
        for channel, value in zip(TAU_CHANNELS, saturated, strict=True):
            row[f"saturated_fraction_{channel}"] = value
    return row
