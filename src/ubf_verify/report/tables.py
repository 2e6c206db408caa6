"""The metric rows of the reports and the formatting of their values (shared by
``reproduce`` and ``compare``; the tables are rendered by :mod:`.render`)."""

from __future__ import annotations

from typing import Any

__all__ = ["METRIC_ROWS", "fmt"]


def fmt(value: Any, digits: int = 4) -> str:
    """Format a metric for a table: ``None`` as an em dash, floats to ``digits`` significant."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(fmt(v, digits) for v in value)
    return str(value)


METRIC_ROWS = (
    ("max |E_i|", "max_abs_E", "-"),
    ("smallest margin to a bound", "min_margin", "m, m, rad"),
    ("smallest normalised margin 1-|E_i|", "min_normalized_margin", "-"),
    ("RMS z1_i, tail", "rms_tail", "m, m, rad"),
    ("max |z1_i|, tail", "max_abs_z1_tail", "m, m, rad"),
    ("max |tau_i|", "max_abs_tau", "N, N, N m"),
    ("control energy int |tau|^2 dt", "energy", "N^2 s"),
    ("RMS d_i - d_hat_i, tail", "dhat_rms_error_tail", "N, N, N m"),
    ("constraint violated", "violated", ""),
    ("time of violation", "t_violation", "s"),
)
# No wall time: a committed report must not change when it is regenerated on another machine.
