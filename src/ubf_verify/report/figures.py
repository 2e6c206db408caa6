"""The paper's five figures (Section 4.1), for one or several runs overlaid.

1. tracking in the x-y plane with the desired path;
2. each position error ``z1_i`` with its bounds ``-k_l,i`` and ``k_u,i``;
3. each component of ``eta`` against ``eta_d``;
4. each disturbance component and its estimates;
5. each control input.

Every function takes a list of :class:`~ubf_verify.simulation.trajectory.Trajectory` of the
same case and returns a :class:`matplotlib.figure.Figure`; :func:`save_paper_figures`
writes all five atomically, in the formats and at the resolution of a
:class:`FigureOptions` (PNG at 130 dpi by default; PDF and SVG are vector: lines and text,
no raster). Legends sit outside the axes and notes above them, so neither covers data.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..files import atomic_write  # noqa: E402
from ..methods.registry import presentation  # noqa: E402
from ..parallel import fork_map  # noqa: E402
from ..simulation.trajectory import Trajectory  # noqa: E402
from .options import FIGURE_FORMATS, FigureOptions, parse_formats  # noqa: E402

__all__ = [
    "FIGURE_FORMATS",
    "FigureOptions",
    "parse_formats",
    "method_style",
    "run_label",
    "fig_tracking",
    "fig_errors",
    "fig_pose",
    "fig_disturbance",
    "fig_inputs",
    "save_figure",
    "save_figure_as",
    "save_paper_figures",
    "FIGURES",
]

_POS_LABELS = (r"$x$ [m]", r"$y$ [m]", r"$\psi$ [rad]")
# Signal names of ubf_verify.simulation.names (z1_x, ..., tau_u, ..., d_u, ...) in TeX.
_ERR_LABELS = (r"$z_{1,x}$ [m]", r"$z_{1,y}$ [m]", r"$z_{1,\psi}$ [rad]")
_FORCE_LABELS = (r"$\tau_u$ [N]", r"$\tau_v$ [N]", r"$\tau_r$ [N m]")
_DIST_LABELS = (r"$d_u$ [N]", r"$d_v$ [N]", r"$d_r$ [N m]")
_FORCE_NAMES = ("tau_u", "tau_v", "tau_r")

def run_label(traj: Trajectory) -> str:
    """Legend label of a run (the paper's names for its two configurations), from the method
    registry."""
    return presentation(traj.method, traj.observer)[1]


def method_style(traj: Trajectory) -> dict:
    """Line style of a run, from the method registry."""
    return dict(presentation(traj.method, traj.observer)[2])


def _style(traj: Trajectory) -> dict:
    return dict(method_style(traj), lw=1.2)


def _mark_violation(ax, traj: Trajectory, axis: int | None = None) -> None:
    """A vertical line at a run's crossing; on the crossing's own axis, named above the axes
    (where it cannot cover a trace)."""
    if not traj.violated:
        return
    colour = _style(traj).get("color", "k")
    ax.axvline(traj.t_violation, color=colour, lw=0.8, alpha=0.6, ls="-.")
    if axis is None or axis == (traj.axis_violation or 0):
        note = f"{run_label(traj)} crosses at t = {traj.t_violation:.4g} s (dash-dot)"
        old = ax.get_title(loc="left")
        ax.set_title(f"{old}; {note}" if old else note, loc="left", fontsize=7)


def _legend_outside(fig: Figure, axes) -> None:
    """One legend below the axes, so that it never hides a curve (the k_u peak, a note)."""
    seen: dict[str, object] = {}
    for ax in np.atleast_1d(axes):
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside lower center",
                   ncol=min(len(seen), 5), fontsize=7, frameon=False)  # fmt: skip


def _title(fig: Figure, trajs: Sequence[Trajectory], what: str, titles: bool = True) -> None:
    if not titles:
        return
    case = trajs[0].case
    fig.suptitle(f"{what}\ncase '{case.name}': {case.title}", fontsize=9)


def fig_tracking(trajs: Sequence[Trajectory], titles: bool = True) -> Figure:
    """Figure 1: the vessel's path in the x-y plane against the desired path.

    Beside the plane, the position error in the plane over the last 10 s of the runs, where
    a 120 m plot cannot separate errors of centimetres; every run is drawn there, the later
    ones thinner, so that runs that coincide still show.
    """
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(9.6, 5.2), layout="constrained",
                                   gridspec_kw={"width_ratios": [1.6, 1.0]})  # fmt: skip
    ref = trajs[0]
    t_dense = np.linspace(0.0, ref.settings.t_final, 4001)
    eta_d = ref.case.reference.jet(t_dense)[:, 0, :]
    ax.plot(eta_d[:, 1], eta_d[:, 0], color="k", lw=2.0, alpha=0.35, label=r"desired $\eta_d$")
    for tr in trajs:
        ax.plot(tr.eta[:, 1], tr.eta[:, 0], label=run_label(tr), **_style(tr))
        end = "x" if tr.violated else "s"
        ax.plot(tr.eta[-1, 1], tr.eta[-1, 0], end, color=_style(tr)["color"], ms=6, mfc="none")
    ax.plot(ref.eta[0, 1], ref.eta[0, 0], "ko", ms=4, label="start")
    ax.plot([], [], "ks", ms=6, mfc="none", ls="none", label="end of a run")
    if any(tr.violated for tr in trajs):
        ax.plot([], [], "kx", ms=6, ls="none", label="run stopped at a crossing")
    ax.set_xlabel(r"$y$ (east) [m]")
    ax.set_ylabel(r"$x$ (north) [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    _end_errors(zoom, trajs)
    _legend_outside(fig, [ax])
    _title(fig, trajs, "Fig. 1 tracking in the plane", titles)
    return fig


def _end_errors(ax, trajs: Sequence[Trajectory]) -> None:
    """Position error ``(y - y_d, x - x_d)`` over the last 10 s common to the runs [m]."""
    t_end = min(float(tr.t[-1]) for tr in trajs)
    t0 = max(0.0, t_end - 10.0)
    n = len(trajs)
    for i, tr in enumerate(trajs):
        sel = (tr.t >= t0) & (tr.t <= t_end)
        if sel.sum() < 1:
            continue
        err = tr.eta[sel, :2] - tr.eta_d[sel, :2]
        style = dict(_style(tr), lw=1.0 + 1.2 * (n - 1 - i) / max(n - 1, 1))
        ax.plot(err[:, 1], err[:, 0], **style)
        ax.plot(err[-1:, 1], err[-1:, 0], "x" if tr.violated else "s",
                color=style["color"], ms=5, mfc="none")  # fmt: skip
    ax.plot(0.0, 0.0, "k+", ms=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(r"$y - y_d$ [m]", fontsize=8)
    ax.set_ylabel(r"$x - x_d$ [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(f"position error, t = {t0:.4g} to {t_end:.4g} s", fontsize=8)
    ax.grid(alpha=0.3)


def _three_axes(title_fig: str, trajs: Sequence[Trajectory], titles: bool = True):
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True, layout="constrained")
    _title(fig, trajs, title_fig, titles)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig, axes


def _against_reference(title_fig: str, trajs: Sequence[Trajectory], titles: bool,
                       reference: str, reference_label: str, ylabels: Sequence[str],
                       draw: Callable[[Any, Trajectory, int], None]):  # fmt: skip
    """Three axes, each with the first run's ``reference`` signal (a wide grey line) and
    what ``draw(ax, run, axis)`` plots of every run; ``(figure, axes)``."""
    fig, axes = _three_axes(title_fig, trajs, titles)
    ref = trajs[0]
    for i, ax in enumerate(axes):
        ax.plot(ref.t, getattr(ref, reference)[:, i], color="k", lw=2.0, alpha=0.35,
                label=reference_label)  # fmt: skip
        for tr in trajs:
            draw(ax, tr, i)
        ax.set_ylabel(ylabels[i])
    return fig, axes


def fig_errors(trajs: Sequence[Trajectory], titles: bool = True) -> Figure:
    """Figure 2: each position error with its lower and upper bound (Eq. (6))."""
    fig, axes = _three_axes("Fig. 2 position errors and their bounds", trajs, titles)
    ref = trajs[0]
    t_dense = np.linspace(0.0, ref.settings.t_final, 4001)
    lo = ref.case.lower.jet(t_dense)[:, 0, :]
    up = ref.case.upper.jet(t_dense)[:, 0, :]
    for i, ax in enumerate(axes):
        for tr in trajs:
            ax.plot(tr.t, tr.z1[:, i], label=run_label(tr), **_style(tr))
            _mark_violation(ax, tr, i)
        if np.all(np.isfinite(up[:, i])):
            ax.plot(t_dense, up[:, i], "k--", lw=1.0, label=r"$k_u$")
        if np.all(np.isfinite(lo[:, i])):
            ax.plot(t_dense, -lo[:, i], "k:", lw=1.0, label=r"$-k_l$")
        if not (np.all(np.isfinite(up[:, i])) and np.all(np.isfinite(lo[:, i]))):
            ax.set_title("no bound drawn: bound is infinite", loc="right", fontsize=7)
        ax.set_ylabel(_ERR_LABELS[i])
    _legend_outside(fig, axes)
    return fig


def fig_pose(trajs: Sequence[Trajectory], titles: bool = True) -> Figure:
    """Figure 3: each component of ``eta`` against ``eta_d``."""

    def draw(ax, tr: Trajectory, i: int) -> None:
        ax.plot(tr.t, tr.eta[:, i], label=run_label(tr), **_style(tr))

    fig, axes = _against_reference(r"Fig. 3 pose $\eta$ against $\eta_d$", trajs, titles,
                                   "eta_d", r"$\eta_d$", _POS_LABELS, draw)  # fmt: skip
    _legend_outside(fig, axes)
    return fig


def fig_disturbance(trajs: Sequence[Trajectory], titles: bool = True) -> Figure:
    """Figure 4: each disturbance component and the observer's estimates (Eq. (24))."""

    def draw(ax, tr: Trajectory, i: int) -> None:
        if tr.observer:
            ax.plot(tr.t, tr.d_hat[:, i], label=r"$\hat d$, " + run_label(tr), **_style(tr))

    fig, axes = _against_reference(r"Fig. 4 disturbance $d$ and estimate $\hat d$", trajs,
                                   titles, "d", r"$d$", _DIST_LABELS, draw)  # fmt: skip
    if not any(tr.observer for tr in trajs):
        axes[0].set_title("no run with observer: no estimate drawn", loc="right", fontsize=7)
    _legend_outside(fig, axes)
    return fig


def fig_inputs(trajs: Sequence[Trajectory], titles: bool = True) -> Figure:
    """Figure 5: each control input (Eq. (28) / Eq. (40))."""
    fig, axes = _three_axes(r"Fig. 5 control inputs $\tau$", trajs, titles)
    for i, ax in enumerate(axes):
        for tr in trajs:
            ax.plot(tr.t, tr.tau[:, i], label=run_label(tr), **_style(tr))
        ax.set_ylabel(_FORCE_LABELS[i])
        # The initial transient dwarfs the rest; scale to the run after it, note the peak.
        after = [tr.tau[tr.t >= min(10.0, 0.1 * tr.settings.t_final), i] for tr in trajs]
        after = [a for a in after if a.size]
        if after:
            lo = min(float(a.min()) for a in after)
            hi = max(float(a.max()) for a in after)
            peak = max(float(np.max(np.abs(tr.tau[:, i]))) for tr in trajs)
            pad = 0.15 * (hi - lo + 1e-9)
            if peak > 3 * max(abs(lo), abs(hi)):
                ax.set_ylim(lo - pad, hi + pad)
                # above the axes, where no trace can be
                ax.set_title(f"initial peak |{_FORCE_NAMES[i]}| = {peak:.3g}, off the scale",
                             loc="right", fontsize=7)  # fmt: skip
    _legend_outside(fig, axes)
    return fig


#: File stem and builder of each of the paper's figures.
FIGURES = (
    ("fig1_tracking", fig_tracking),
    ("fig2_errors", fig_errors),
    ("fig3_pose", fig_pose),
    ("fig4_disturbance", fig_disturbance),
    ("fig5_inputs", fig_inputs),
)


def _prepare(fig: Figure, dpi: int) -> None:
    """Lay a figure out at ``dpi`` once and drop its layout engine.

    ``savefig`` would otherwise draw the whole figure once more (without rendering) only to
    lay it out, for every file. The files are the same, for about a tenth less time.
    """
    engine = fig.get_layout_engine()
    if engine is not None:
        fig.set_dpi(dpi)
        engine.execute(fig)
        # None, not "none": a placeholder engine would still make savefig draw twice.
        with matplotlib.rc_context(
            {"figure.autolayout": False, "figure.constrained_layout.use": False}
        ):
            fig.set_layout_engine(None)


#: Metadata of vector files: no creation date or tool version, so a rerun writes the same bytes.
_METADATA = {"pdf": {"CreationDate": None, "Producer": None, "Creator": "ubf-verify"},
             "svg": {"Date": None, "Creator": "ubf-verify"}, "png": {}}  # fmt: skip


def save_figure(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Save a figure atomically in the format its suffix names (``.png``, ``.pdf``, ``.svg``)
    and close it."""
    try:
        _prepare(fig, dpi)
        return _write(fig, Path(path), dpi)
    finally:
        plt.close(fig)


def _write(fig: Figure, path: Path, dpi: int) -> Path:
    fmt = path.suffix.lstrip(".")
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"unknown figure format {path.suffix!r}")
    with matplotlib.rc_context({"svg.hashsalt": "ubf-verify", "pdf.fonttype": 42}):
        return atomic_write(
            path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi, metadata=_METADATA[fmt]),
            binary=True,
        )


def save_figure_as(fig: Figure, stem: str | Path, options: FigureOptions | None = None
                   ) -> list[Path]:  # fmt: skip
    """Save a figure as ``stem.<format>`` for each format of ``options``, atomically; close it.

    Returns
    -------
    list of Path
        The files, in the order of ``options.formats``.
    """
    options = options or FigureOptions()
    stem = Path(stem)
    try:
        _prepare(fig, options.dpi)
        return [_write(fig, stem.with_name(f"{stem.name}.{f}"), options.dpi)
                for f in options.formats]  # fmt: skip
    finally:
        plt.close(fig)


def save_paper_figures(
    trajs: Sequence[Trajectory], out_dir: str | Path, prefix: str = "",
    processes: int | None = 1, options: FigureOptions | None = None,
) -> list[Path]:
    """Write the five figures for runs of one case into ``out_dir``; returns the paths.

    Each figure is written once per format of ``options`` (default PNG at 130 dpi, with
    titles). ``processes > 1`` (or ``None``: the usable cores) draws them in that many forked
    processes (:func:`~ubf_verify.parallel.fork_map`); the files are the same.
    """
    out_dir = Path(out_dir)
    options = options or FigureOptions()

    def draw(i: int) -> list[Path]:
        stem, build = FIGURES[i]
        return save_figure_as(build(trajs, titles=options.titles), out_dir / f"{prefix}{stem}",
                              options)  # fmt: skip

    return [p for paths in fork_map(draw, len(FIGURES), processes) for p in paths]
