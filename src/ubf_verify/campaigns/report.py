"""``report.md`` and ``report.html`` of a campaign, with figures; reads the stored rows only."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write
from ..simulation.trajectory import AXES
from .robustness import TAU_CHANNELS
from .spec import Campaign

__all__ = ["write_report"]

_METRIC_PANELS = (
    ("min_normalized_margin", "smallest 1 - |E_i| [-]"),
    ("rms_tail", "tail RMS of z1_i [m, m, rad]"),
    ("max_abs_tau", "peak |tau_i| [N, N, N m]"),
)


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _figures(c: Campaign, out: Path, traces: dict[str, dict[str, list[dict]]]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    names = []
    if c.mode == "montecarlo":
        fig, axes = plt.subplots(3, 3, figsize=(11, 8), constrained_layout=True)
        for row, (key, label) in enumerate(_METRIC_PANELS):
            for col, axis in enumerate(AXES):
                ax = axes[row, col]
                for method, phases in traces.items():
                    vals = [r[f"{key}_{axis}"] for r in phases["montecarlo"]]
                    vals = np.array([v for v in vals if v is not None], float)
                    if vals.size:
                        ax.hist(vals, bins=30, alpha=0.5, label=method)
                ax.set_title(f"{label.split(' [')[0]}, {axis}", fontsize=9)
                ax.tick_params(labelsize=8)
        axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"{c.name}: distributions over {c.samples} members")
        fig.savefig(folder / "distributions.png", dpi=110)
        plt.close(fig)
        names.append("figures/distributions.png")
    else:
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
            ax.set_ylabel("best rho so far")
            ax.set_title(method)
            ax.legend(fontsize=8)
        fig.savefig(folder / "search.png", dpi=110)
        plt.close(fig)
        names.append("figures/search.png")
    return names


def _blocks(c: Campaign, summary: list[dict], executor: str) -> list[tuple[str, Any]]:
    blocks: list[tuple[str, Any]] = [
        ("h1", f"Campaign {c.name}"),
        ("p", c.description or c.title),
        (
            "p",
            f"Mode {c.mode}; case {c.case.name} (t_final {c.case.t_final:g} s, dt {c.dt:g} s); "
            f"seed {c.seed}; ran on {executor}.",
        ),  # fmt: skip
        (
            "p",
            "Uncertainty set: "
            + ", ".join(f"{d.name} in [{d.lo:g}, {d.hi:g}]" for d in c.dimensions),
        ),  # fmt: skip
        (
            "p",
            "rho = min over samples and bounded axes of (1 - |E_i|); rho <= 0 is a crossing "
            "(exactly 0 for barrier laws, whose runs end there).",
        ),  # fmt: skip
    ]
    head = ["method", "runs", "violations", "rate", "95 % interval", "worst rho", "at t [s]",
            "axis"]  # fmt: skip
    rows = [[s["method"], s["runs"], s["violations"], _fmt(s["violation_rate"]),
             f"[{s['interval'][0]:.4g}, {s['interval'][1]:.4g}]", _fmt(s["worst_rho"]),
             _fmt(s["worst_time"]), s["worst_axis"]] for s in summary]  # fmt: skip
    blocks.append(("table", (head, rows)))
    for s in summary:
        blocks.append(("h2", s["method"]))
        blocks.append(("p", f"Counts are of {s['statistics_of']}."))
        sat = s.get("saturation")
        if sat is not None:
            shares = ", ".join(f"{ch} {f:.3g}" for ch, f in
                               zip(TAU_CHANNELS, sat["max_fraction"], strict=True))
            blocks.append(("p", f"Actuator saturation: active at one output sample or more in "
                                f"{sat['runs_saturated']} of {sat['runs']} runs; largest share "
                                f"of samples per channel {shares} (saturation shorter than the "
                                f"sample spacing dt = {s['dt']:g} s does not show)."))  # fmt: skip
        if s["mode"] == "montecarlo" and "epsilon" in s:
            if s.get("certificate"):
                blocks.append(("p", "Certificate: " + s["certificate"] + "."))
            else:
                blocks.append(
                    (
                        "p",
                        f"No certificate (epsilon {s['epsilon']:g}, delta "
                        f"{s['delta']:g}): {s['violations']} violation(s) and "
                        f"{s['solver_failures']} solver failure(s) in {s['runs']} "
                        "runs; the interval above bounds the violation rate.",
                    )
                )
        if s["mode"] == "falsify":
            o, b = s["optimizer"], s["baseline"]
            blocks.append(("table", (
                ["search", "runs", "violations", "best rho", "runs to best",
                 f"runs to rho <= {_fmt(o.get('common_rho'))} (both reached)",
                 "to 1st crossing"],
                [[f"{o['name']} (popsize {o['popsize']})", o["runs"], o["violations"],
                  _fmt(o["best_rho"]), _fmt(o["evaluations_to_best"]),
                  _fmt(o.get("evaluations_to_common")), _fmt(o["evaluations_to_violation"])],
                 ["random sampling", b["runs"], b["violations"], _fmt(b["best_rho"]),
                  _fmt(b["evaluations_to_best"]), _fmt(b.get("evaluations_to_common")),
                  _fmt(b["evaluations_to_violation"])]],
            )))  # fmt: skip
        point = ", ".join(f"{k} = {v:.6g}" for k, v in s["worst_point"].items())
        blocks.append(("p", f"Worst member ({s['worst_phase']} {s['worst_member']}): {point}; "
                            f"written to {s['worst_case_file']}; reproduce with "
                            f"`{s['reproduce']}`."))  # fmt: skip
    return blocks


def _markdown(blocks, figures) -> str:
    out = []
    for kind, value in blocks:
        if kind == "h1":
            out.append(f"# {value}\n")
        elif kind == "h2":
            out.append(f"## {value}\n")
        elif kind == "p":
            out.append(f"{value}\n")
        elif kind == "table":
            head, rows = value
            out.append("| " + " | ".join(head) + " |")
            out.append("|" + "---|" * len(head))
            out += ["| " + " | ".join(str(x).replace("|", "\\|") for x in r) + " |" for r in rows]
            out.append("")
    out += [f"![{f}]({f})\n" for f in figures]
    return "\n".join(out)


def _html(blocks, figures, title: str) -> str:
    e = html.escape
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{e(title)}</title>"
           "<style>body{font-family:sans-serif;max-width:70em;margin:auto}"
           "td,th{border:1px solid #ccc;padding:2px 6px}table{border-collapse:collapse}"
           "</style></head><body>"]  # fmt: skip
    for kind, value in blocks:
        if kind in ("h1", "h2", "p"):
            out.append(f"<{kind}>{e(value)}</{kind}>")
        else:
            head, rows = value
            out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>")
            out += ["<tr>" + "".join(f"<td>{e(str(x))}</td>" for x in r) + "</tr>" for r in rows]
            out.append("</table>")
    out += [f"<p><img src='{e(f)}' alt='{e(f)}' style='max-width:100%'></p>" for f in figures]
    out.append("</body></html>")
    return "\n".join(out)


def write_report(c: Campaign, out: Path, summary: list[dict], traces, executor: str) -> None:
    """Write ``report.md``, ``report.html`` and ``figures/`` into the campaign folder."""
    figures = _figures(c, out, traces)
    blocks = _blocks(c, summary, executor)
    md, page = _markdown(blocks, figures), _html(blocks, figures, f"Campaign {c.name}")
    atomic_write(out / "report.md", lambda fh: fh.write(md))
    atomic_write(out / "report.html", lambda fh: fh.write(page))
