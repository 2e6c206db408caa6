"""Summary figures of the comparison matrix, across cases.

- ``summary_tail_rms.png``: tail RMS position error per axis, case and method;
- ``summary_margin.png``: smallest normalised margin ``min_i min_t (1 - |E_i|)``;
- ``summary_effort.png``: control energy and peak control inputs;
- ``summary_effects.png``: the tail-RMS ratio of every barrier, observer and paper pair of
  the methods compared (not written when no pair isolates an effect);
- ``degenerate_<case>.png``, for a case without bounds: the initial transient of every
  method and, when a quadratic-barrier method is compared, its control input minus that one's.

Each is written in the formats of a :class:`~ubf_verify.report.figures.FigureOptions`.

Colours and line styles are those of the paper figures (:mod:`ubf_verify.report.figures`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator

from ..results import CaseAnalysis, CaseFindings
from ..simulation.layout import AXES
from ..simulation.trajectory import Trajectory
from .figures import FigureOptions, save_figure_as

if TYPE_CHECKING:  # pragma: no cover
    from ..methods.registry import MethodChoice

__all__ = [
    "fig_tail_rms",
    "fig_margin",
    "fig_effort",
    "fig_effects",
    "fig_degenerate",
    "save_summary_figures",
]

_UNITS = ("m", "m", "rad")
_TAU_UNITS = ("N", "N", "N m")


def _color(spec: MethodChoice) -> str:
    return spec.style.get("color", "k")


def _case_names(runs: Sequence[dict]) -> list[str]:
    return list(dict.fromkeys(m["case"] for m in runs))


def _lookup(runs: Sequence[dict]) -> dict[tuple[str, str], dict]:
    return {(m["case"], m["method_id"]): m for m in runs}


def _grouped(ax, cases: list[str], specs: Sequence[MethodChoice], value, note=None) -> list[float]:
    """Grouped bars: one group per case, one bar per method; ``None`` values are annotated.

    Returns the values drawn.
    """
    drawn: list[float] = []
    width = 0.8 / max(len(specs), 1)
    x = np.arange(len(cases))
    for j, spec in enumerate(specs):
        pos = x - 0.4 + width * (j + 0.5)
        for xi, case in zip(pos, cases, strict=True):
            v = value(case, spec.id)
            if v is None:
                if note is not None:
                    text = note(case, spec.id)
                    if text:
                        ax.text(
                            xi,
                            0.02,
                            text,
                            transform=ax.get_xaxis_transform(),
                            rotation=90,
                            ha="center",
                            va="bottom",
                            fontsize=6,
                            color=_color(spec),
                        )
                continue
            drawn.append(v)
            ax.bar(
                xi,
                v,
                width=width * 0.95,
                color=_color(spec),
                edgecolor="k",
                lw=0.3,
                label=spec.id if xi == pos[0] else None,
            )
    ax.set_xticks(x, cases, fontsize=8)
    ax.set_xlim(-0.5, len(cases) - 0.5)
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.set_axisbelow(True)
    return drawn


def _plain_log(ax) -> None:
    """Log scale with ticks at 1, 2, 5 x 10^n labelled as plain numbers (0.05, not 5e-2)."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _scale(ax, values: Sequence[float]) -> None:
    """Linear bars from 0 unless the values span more than a factor 20, then log."""
    vals = [v for v in values if v is not None and v > 0]
    if vals and max(vals) / min(vals) > 20.0:
        _plain_log(ax)
    else:
        ax.set_ylim(bottom=0.0)


def _group_note(ax, cases: list[str], case: str, text: str) -> None:
    ax.text(
        cases.index(case),
        0.5,
        text,
        transform=ax.get_xaxis_transform(),
        ha="center",
        va="center",
        fontsize=8,
        color="0.3",
    )


def _legend(fig: Figure, specs: Sequence[MethodChoice]) -> None:
    handles = [plt.Rectangle((0, 0), 1, 1, color=_color(s), ec="k", lw=0.3) for s in specs]
    fig.legend(
        handles,
        [f"{s.id}: {s.description}" for s in specs],
        loc="outside lower center",
        ncol=2,
        fontsize=7,
        frameon=False,
    )


def _positive_or_none(v: Any) -> float | None:
    return float(v) if v is not None and v > 0 else None


def fig_tail_rms(runs: Sequence[dict], specs: Sequence[MethodChoice], titles: bool = True
                 ) -> Figure:  # fmt: skip
    """Tail RMS of ``z1_i`` per axis, case and method (log scale)."""
    cases, look = _case_names(runs), _lookup(runs)
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 7.0), layout="constrained", sharex=True)
    for i, ax in enumerate(axes):

        def value(case, mid, i=i):
            m = look.get((case, mid))
            return None if m is None else _positive_or_none(m["rms_tail"][i])

        def note(case, mid):
            m = look.get((case, mid))
            return "crossed" if m is not None and m["violated"] else None

        _scale(ax, _grouped(ax, cases, specs, value, note))
        ax.set_ylabel(f"RMS $z_{{1,{AXES[i]}}}$ [{_UNITS[i]}]")
    tail = {m["tail_start"] for m in runs}
    if titles:
        fig.suptitle("Tail RMS tracking error, t >= " + ", ".join(f"{t:g}" for t in sorted(tail))
                     + " s (lower is better)", fontsize=10)  # fmt: skip
    _legend(fig, specs)
    return fig


def fig_margin(runs: Sequence[dict], specs: Sequence[MethodChoice], titles: bool = True
               ) -> Figure:  # fmt: skip
    """Smallest normalised margin ``min_i min_t (1 - |E_i|)``, whole run and tail."""
    cases, look = _case_names(runs), _lookup(runs)
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 6.4), layout="constrained", sharex=True)
    panels = (
        ("min_normalized_margin", "whole run (t = 0 included: the initial error)"),
        ("min_normalized_margin_tail", "tail"),
    )
    for ax, (key, what) in zip(axes, panels, strict=True):

        def value(case, mid, key=key):
            m = look.get((case, mid))
            if m is None or m["violated"]:
                return None
            vals = [v for v in m.get(key) or [] if v is not None]
            return min(vals) if vals else None

        def note(case, mid, key=key):
            m = look.get((case, mid))
            if m is None:
                return None
            return f"crossed ({m['axis_violation']})" if m["violated"] else None

        _grouped(ax, cases, specs, value, note)
        for case in cases:
            ms = [m for (c, _), m in look.items() if c == case]
            if all(all(v is None for v in m.get(key) or [None]) for m in ms):
                _group_note(ax, cases, case, "no bounds")
        ax.set_ylim(0.0, 1.0)
        ax.set_ylabel(r"$\min_i \min_t (1 - |E_i|)$ [-]", fontsize=8)
        ax.set_title(what, fontsize=9)
    if titles:
        fig.suptitle("Smallest normalised margin to the bounds (higher is safer; 0 = on the "
                     "bound)", fontsize=10)  # fmt: skip
    _legend(fig, specs)
    return fig


def fig_effort(runs: Sequence[dict], specs: Sequence[MethodChoice], titles: bool = True
               ) -> Figure:  # fmt: skip
    """Control energy ``int |tau|^2 dt`` and peak ``|tau_i|`` per case and method."""
    cases, look = _case_names(runs), _lookup(runs)
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 6.8), layout="constrained")
    panels = [("energy", None, r"energy $\int |\tau|^2 dt$ [N$^2$ s]")] + [
        ("max_abs_tau", i, f"peak $|\\tau_{{{a}}}|$ [{u}]")
        for i, (a, u) in enumerate(zip(("u", "v", "r"), _TAU_UNITS, strict=True))
    ]
    for ax, (key, i, label) in zip(axes.flat, panels, strict=True):

        def value(case, mid, key=key, i=i):
            m = look.get((case, mid))
            if m is None:
                return None
            return _positive_or_none(m[key] if i is None else m[key][i])

        _scale(ax, _grouped(ax, cases, specs, value))
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
    if titles:
        fig.suptitle("Control effort over the whole run (peaks are set by the initial "
                     "transient)", fontsize=10)  # fmt: skip
    _legend(fig, specs)
    return fig


#: Colours of the pair kinds in :func:`fig_effects` (shades cycle within a kind).
_KIND_COLORS = {
    "paper": ("0.3", "0.55"),
    "barrier": ("tab:purple", "plum", "tab:brown", "rosybrown", "darkmagenta", "thistle"),
    "observer": ("tab:red", "tab:blue", "tab:orange", "tab:cyan", "tab:olive", "tab:pink"),
}


def fig_effects(found: dict[str, CaseFindings], titles: bool = True) -> Figure | None:
    """Geometric mean over the axes of the tail-RMS ratio of every pair (``None``: no pair).

    One bar per pair of :func:`ubf_verify.analysis.pairings` and case, from ratio 1: below
    the line the first method of the ratio tracks better.
    """
    cases = list(found)
    pairs = list(dict.fromkeys((c.kind, c.a, c.b) for f in found.values() for c in f.contrasts))
    if not pairs:
        return None
    fig, ax = plt.subplots(figsize=(8.5, 4.6), layout="constrained")
    width = 0.8 / len(pairs)
    x = np.arange(len(cases))
    shade: dict[str, int] = {}
    for j, (kind, a, b) in enumerate(pairs):
        colors = _KIND_COLORS.get(kind, ("0.5",))
        color = colors[shade.get(kind, 0) % len(colors)]
        shade[kind] = shade.get(kind, 0) + 1
        pos = x - 0.4 + width * (j + 0.5)
        label = f"{kind}: {a} / {b}"
        for xi, case in zip(pos, cases, strict=True):
            c = next((c for c in found[case].contrasts if (c.kind, c.a, c.b) == (kind, a, b)),
                     None)  # fmt: skip
            if c is None or c.gmean is None:
                ax.plot([xi], [1.0], marker="x", color=color, ms=5, ls="none")
                continue
            ax.bar(xi, c.gmean - 1.0, bottom=1.0, width=width * 0.95, color=color,
                   edgecolor="k", lw=0.3, label=label)  # fmt: skip
            label = None
        if label is not None:  # no bar anywhere: the legend still names the pair
            ax.bar([], [], color=color, label=f"{label} (no ratio)")
    ax.axhline(1.0, color="k", lw=0.8)
    _plain_log(ax)
    ax.set_xticks(x, cases, fontsize=8)
    ax.set_xlim(-0.5, len(cases) - 0.5)
    ax.set_ylabel("tail RMS ratio, geometric mean over x, y, psi [-]")
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.set_axisbelow(True)
    if titles:
        ax.set_title("Separated effects on the tail error (< 1: the first method of the ratio "
                     "is more precise)", fontsize=9)  # fmt: skip
    fig.legend(loc="outside lower center", ncol=2, fontsize=7, frameon=False)
    return fig


def _quadratic_reference(specs: Sequence[MethodChoice]) -> str | None:
    """Id of the plain-backstepping column (barrier ``quadratic``, observer preferred)."""
    quad = [s for s in specs if s.barrier == "quadratic"]
    quad.sort(key=lambda s: not s.observer)
    return quad[0].id if quad else None


def fig_degenerate(
    trajs: dict[str, Trajectory], specs: Sequence[MethodChoice], window: float,
    titles: bool = True,
) -> Figure:
    """A case without bounds: initial transient of ``z1`` and ``tau - tau_quadratic``."""
    from .figures import run_label

    horizon = min(3.0 * window, next(iter(trajs.values())).settings.t_final)
    ref_id = _quadratic_reference(specs)
    ref = None if ref_id is None else trajs.get(ref_id)
    ncol = 2 if ref is not None else 1
    fig, axes = plt.subplots(
        3,
        ncol,
        figsize=(11.0 if ncol == 2 else 7.0, 7.5),
        sharex=True,
        layout="constrained",
        squeeze=False,
    )
    by_id = {s.id: s for s in specs}
    for mid, tr in trajs.items():
        spec = by_id[mid]
        style = dict(spec.style, lw=1.3)
        keep = tr.t <= horizon
        for i in range(3):
            axes[i, 0].plot(tr.t[keep], tr.z1[keep, i], label=f"{mid}: {run_label(tr)}", **style)
            if ref is not None and mid != ref_id:
                n = min(tr.t.size, ref.t.size)
                k = keep[:n]
                axes[i, 1].plot(
                    tr.t[:n][k],
                    (tr.tau[:n] - ref.tau[:n])[k, i],
                    label=f"{mid} - {ref_id}",
                    **style,
                )
    for i in range(3):
        axes[i, 0].set_ylabel(f"$z_{{1,{AXES[i]}}}$ [{_UNITS[i]}]")
        if ncol == 2:
            axes[i, 1].set_ylabel(f"$\\Delta\\tau_{{{'uvr'[i]}}}$ [{_TAU_UNITS[i]}]")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title("position error, initial transient", fontsize=9)
    axes[0, 0].legend(fontsize=6, loc="best")
    if ncol == 2:
        axes[0, 1].set_title(f"control input minus {ref_id}'s", fontsize=9)
        axes[0, 1].legend(fontsize=6, loc="best")
    case = next(iter(trajs.values())).case
    if titles:
        fig.suptitle(f"No bounds (case '{case.name}'): what each barrier's controller becomes",
                     fontsize=10)  # fmt: skip
    return fig


def save_summary_figures(
    runs: Sequence[dict],
    trajs: dict[str, dict[str, Trajectory]],
    analyses: dict[str, CaseAnalysis],
    found: dict[str, CaseFindings],
    specs: Sequence[MethodChoice],
    out_dir: str | Path,
    options: FigureOptions | None = None,
) -> list[Path]:
    """Write the summary figures (and one degeneracy figure per unbounded case).

    Returns
    -------
    list of Path
        The files, in the order of the module notes, each in every format of ``options``.
    """
    out_dir = Path(out_dir)
    options = options or FigureOptions()
    titles = options.titles
    figures = [
        ("summary_tail_rms", fig_tail_rms(runs, specs, titles)),
        ("summary_margin", fig_margin(runs, specs, titles)),
        ("summary_effort", fig_effort(runs, specs, titles)),
        ("summary_effects", fig_effects(found, titles)),
    ]
    for name, analysis in analyses.items():
        if not analysis.bounded:
            fig = fig_degenerate(trajs[name], specs, analysis.initial_window, titles)
            figures.append((f"degenerate_{name}", fig))
    files: list[Path] = []
    for stem, fig in figures:
        if fig is not None:
            files += save_figure_as(fig, out_dir / stem, options)
    return files
