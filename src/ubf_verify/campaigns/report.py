"""``report.md`` and a self-contained ``report.html`` of a campaign; reads the stored rows only.

Both are rendered from the same document blocks by :mod:`ubf_verify.report.render` (the
renderer of ``compare`` and ``reproduce``), so the HTML embeds its figures and shows ``code``
in backticks as code; the wording is in ``report/templates/campaign.j2``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write
from ..report.document import Block, Heading, Image, Para, Table, to_html, to_markdown
from ..report.render import labels, prose
from ..simulation.layout import AXES
from .robustness import TAU_CHANNELS, metric_columns
from .spec import Campaign

__all__ = ["write_report"]

#: The distribution figure's rows: metric, what it is, and the unit of each of its columns.
_METRIC_PANELS = (
    ("min_normalized_margin", "smallest 1 - |E_i|", ("-", "-", "-")),
    ("rms_tail", "tail RMS of z1", ("m", "m", "rad")),
    ("max_abs_tau", "peak |tau|", ("N", "N", "N m")),
)
#: A value is marked as an outlier beyond this many interquartile ranges from the quartiles.
OUTLIER_IQR = 3.0
#: Bins are logarithmic when the positive values span more than this ratio (two decades).
LOG_BINS_FROM = 100.0


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _outliers(values: np.ndarray) -> np.ndarray:
    """Values farther than :data:`OUTLIER_IQR` interquartile ranges outside the quartiles."""
    q1, q3 = np.percentile(values, [25.0, 75.0])
    spread = OUTLIER_IQR * (q3 - q1)
    return values[(values > q3 + spread) | (values < q1 - spread)]


def _bins(values: list[np.ndarray]) -> tuple[np.ndarray, bool]:
    """Common bin edges of the methods' values; log-spaced when they span decades."""
    every = np.concatenate(values)
    lo, hi = float(every.min()), float(every.max())
    if lo > 0.0 and hi / lo > LOG_BINS_FROM:
        return np.geomspace(lo, hi, 31), True
    if hi == lo:
        lo, hi = lo - 0.5 * max(abs(lo), 1e-12), hi + 0.5 * max(abs(hi), 1e-12)
    return np.linspace(lo, hi, 31), False


def _distributions(c: Campaign, traces: dict[str, dict[str, list[dict]]]):
    """Histograms of the per-member metrics: one row per metric, one column per axis or
    channel of tau; returns the matplotlib figure."""
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    fig, axes = plt.subplots(3, 3, figsize=(11, 8.5), constrained_layout=True)
    for row, (key, what, units) in enumerate(_METRIC_PANELS):
        columns = metric_columns(key)
        for col, (column, unit) in enumerate(zip(columns, units, strict=True)):
            ax = axes[row, col]
            name = column.removeprefix("max_abs_") if key == "max_abs_tau" else AXES[col]
            per_method = {}
            for method, phases in traces.items():
                vals = [r.get(column) for r in phases["montecarlo"]]
                vals = np.array([v for v in vals if v is not None], float)
                if vals.size:
                    per_method[method] = vals
            ax.set_title(f"{what}, {name}", fontsize=9)
            ax.set_xlabel(f"{what} [{unit}]", fontsize=8)
            ax.set_ylabel("members", fontsize=8)
            ax.tick_params(labelsize=8)
            if not per_method:
                ax.text(0.5, 0.5, "no bound on this axis" if key == "min_normalized_margin"
                        else "no values", ha="center", va="center", transform=ax.transAxes,
                        fontsize=8)  # fmt: skip
                continue
            edges, log = _bins(list(per_method.values()))
            marked = 0
            mark = blended_transform_factory(ax.transData, ax.transAxes)
            for i, (method, vals) in enumerate(per_method.items()):
                colour = f"C{i}"
                ax.hist(vals, bins=edges, alpha=0.5, label=method, color=colour)
                out = _outliers(vals)
                if out.size:
                    marked += out.size
                    ax.plot(out, np.full(out.size, 0.95), "v", color=colour, ms=6, mec="k",
                            mew=0.5, transform=mark, clip_on=False)  # fmt: skip
            if log:
                ax.set_xscale("log")
            if marked:
                every = np.concatenate(list(per_method.values()))
                ax.set_title(f"{what}, {name}\n{marked} outlier(s) marked v, max "
                             f"{every.max():.4g} {unit}", fontsize=9)  # fmt: skip
                # headroom, so the markers at the top sit above the bars
                ax.set_ylim(top=ax.get_ylim()[1] * 1.15)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    for ax in axes.flat:
        if not labels:
            handles, labels = ax.get_legend_handles_labels()
    if labels:
        fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(f"{c.name}: distributions over {c.samples} members per method "
                 f"(outliers: beyond {OUTLIER_IQR:g} IQR of the quartiles)")  # fmt: skip
    return fig


def _figures(c: Campaign, out: Path, traces: dict[str, dict[str, list[dict]]]) -> list[Image]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    if c.mode == "montecarlo":
        fig = _distributions(c, traces)
        fig.savefig(folder / "distributions.png", dpi=110)
        plt.close(fig)
        return [Image("figures/distributions.png", _text("distributions_caption"))]
    fig, axes = plt.subplots(1, len(traces), figsize=(5.5 * len(traces), 4), squeeze=False,
                             constrained_layout=True)  # fmt: skip
    for ax, (method, phases) in zip(axes[0], traces.items(), strict=True):
        for phase, style in (("optimizer", "-"), ("random", "--")):
            rho = np.array([r["rho"] for r in phases[phase]], float)
            if rho.size:
                ax.step(np.arange(1, rho.size + 1), np.minimum.accumulate(rho), style,
                        where="post", label=f"{phase} (best {rho.min():.4g})")  # fmt: skip
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("simulations")
        ax.set_ylabel("best rho so far [-]")
        ax.set_title(method)
        ax.legend(fontsize=8)
    fig.savefig(folder / "search.png", dpi=110)
    plt.close(fig)
    return [Image("figures/search.png", _text("search_caption"))]


def _text(macro: str, /, **values: Any) -> str:
    """A piece of the report's wording (``templates/campaign.j2``)."""
    return prose("campaign", macro, **values)


def _table(head: list[Any], rows: list[list[Any]]) -> Table:
    return Table([str(h) for h in head], [[str(x) for x in r] for r in rows])


def _blocks(c: Campaign, summary: list[dict], executor: str) -> list[Block]:
    """The report as document blocks, from the campaign and its stored summary."""
    blocks: list[Block] = [
        Heading(1, _text("title", name=c.name)),
        Para(c.description or c.title),
        Para(_text("setup", mode=c.mode, case=c.case.name, t_final=c.case.t_final, dt=c.dt,
                   seed=c.seed, executor=executor)),
        Para(_text("uncertainty", dimensions=c.dimensions)),
        Para(_text("rho")),
    ]  # fmt: skip
    if c.sizing:
        blocks.insert(3, Para(_text("sized", sizing=c.sizing)))
    columns = labels("campaign", "columns")
    head = list(columns["summary"])
    rows = [[s["method"], s["runs"], s["violations"], _fmt(s["violation_rate"]),
             f"[{s['interval'][0]:.4g}, {s['interval'][1]:.4g}]", _fmt(s["worst_rho"]),
             _fmt(s["worst_time"]), s["worst_axis"]] for s in summary]  # fmt: skip
    blocks.append(_table(head, rows))
    for s in summary:
        blocks.append(Heading(2, s["method"]))
        blocks.append(Para(_text("counts_of", what=s["statistics_of"])))
        sat = s.get("saturation")
        if sat is not None:
            shares = ", ".join(f"{ch} {f:.3g}" for ch, f in
                               zip(TAU_CHANNELS, sat["max_fraction"], strict=True))  # fmt: skip
            blocks.append(Para(_text("saturation", saturated=sat["runs_saturated"],
                                     runs=sat["runs"], shares=shares, dt=s["dt"])))  # fmt: skip
        if s["mode"] == "montecarlo" and "epsilon" in s:
            if s.get("certificate"):
                blocks.append(Para(_text("certificate", text=s["certificate"])))
            else:
                blocks.append(Para(_text("no_certificate", epsilon=s["epsilon"],
                                         delta=s["delta"], violations=s["violations"],
                                         failures=s["solver_failures"], runs=s["runs"])))
        if s["mode"] == "falsify":
            o, b = s["optimizer"], s["baseline"]
            random_search = labels("campaign", "random_search")
            blocks.append(_table(
                [*columns["searches"][:5], _text("to_common", rho=_fmt(o.get("common_rho"))),
                 *columns["searches"][5:]],
                [[_text("search_name", name=o["name"], popsize=o["popsize"]), o["runs"],
                  o["violations"], _fmt(o["best_rho"]), _fmt(o["evaluations_to_best"]),
                  _fmt(o.get("evaluations_to_common")), _fmt(o["evaluations_to_violation"])],
                 [random_search, b["runs"], b["violations"], _fmt(b["best_rho"]),
                  _fmt(b["evaluations_to_best"]), _fmt(b.get("evaluations_to_common")),
                  _fmt(b["evaluations_to_violation"])]],
            ))  # fmt: skip
        for note in s.get("notes", []):
            blocks.append(Para(_text("note", text=note)))
        point = ", ".join(f"{k} = {v:.6g}" for k, v in s["worst_point"].items())
        blocks.append(Para(_text("worst", phase=s["worst_phase"], member=s["worst_member"],
                                 point=point, file=s["worst_case_file"],
                                 command=s["reproduce"])))  # fmt: skip
    return blocks


def write_report(c: Campaign, out: Path, summary: list[dict], traces, executor: str) -> None:
    """Write ``report.md``, ``report.html`` and ``figures/`` into the campaign folder."""
    figures = _figures(c, out, traces)
    doc = [*_blocks(c, summary, executor), *figures]
    # the HTML embeds the figures (data URIs), so the page alone is the whole report
    md, page = to_markdown(doc), to_html(doc, out, _text("title", name=c.name))
    atomic_write(out / "report.md", lambda fh: fh.write(md))
    atomic_write(out / "report.html", lambda fh: fh.write(page))
