"""Markdown tables of metrics (shared by ``reproduce`` and ``compare``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["METRIC_ROWS", "fmt", "markdown_table", "metrics_table"]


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


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table (pipes inside cells are escaped)."""
    def cell(v: Any) -> str:
        return fmt(v).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]  # fmt: skip
    for row in rows:
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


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


def metrics_table(runs: Sequence[dict], labels: Sequence[str]) -> str:
    """One column per run, one row per metric (per-axis metrics as ``x, y, psi``)."""
    header = ["metric", "unit", *labels]
    rows = [[name, unit, *(m.get(key) for m in runs)] for name, key, unit in METRIC_ROWS]
    return markdown_table(header, rows)
