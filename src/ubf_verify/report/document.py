"""``report.md`` and a self-contained ``report.html`` from one document structure.

The report answers first: a one-screen summary (the verdict on each claim of the paper, the
winning method per metric and why, the claims found false with their counterexample, one
figure), then the case-independent check results once, then the details in collapsible
sections. It is built as a list of blocks (:class:`Heading`, :class:`Para`, :class:`Bullets`,
:class:`Table`, :class:`Image`, :class:`Details`); :func:`to_markdown` and
:func:`to_html` render the same blocks, so both files hold the same tables and
text. The HTML embeds every figure as a base64 PNG and needs no network.
Inline text may carry ``code`` in backticks, ``**strong**`` and ``*emphasis*``;
nothing else is interpreted.

All numbers come from :class:`ubf_verify.results.CompareResult` (metrics,
analyses, findings, check verdicts); this module only words them.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..analysis import WINNER_METRICS
from ..files import atomic_write
from ..results import CheckReport, Claim, CompareResult, Effects
from ..simulation.metrics import library_versions
from .figures import FIGURES
from .tables import METRIC_ROWS, fmt

__all__ = [
    "Heading",
    "Para",
    "Bullets",
    "Table",
    "Image",
    "Details",
    "build_report",
    "to_markdown",
    "to_html",
    "write_report",
]


@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Para:
    text: str


@dataclass
class Bullets:
    items: list[str]


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]


@dataclass
class Image:
    path: str  #: relative to the report's folder
    caption: str
    small: bool = False  #: a thumbnail-sized figure (the summary's)


@dataclass
class Details:
    """A collapsible section: ``summary`` always shown, ``blocks`` on request."""

    summary: str
    blocks: list  #: of Block


Block = Heading | Para | Bullets | Table | Image | Details


# ---------------------------------------------------------------------------------------
# Rendering


def _md_cell(text: str) -> str:
    return str(text).replace("|", r"\|").replace("\n", " ")


def to_markdown(blocks: Sequence[Block]) -> str:
    """GitHub-flavoured Markdown of the blocks (a :class:`Details` as ``<details>``)."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, Table):
            lines = [
                "| " + " | ".join(_md_cell(h) for h in b.header) + " |",
                "|" + "|".join("---" for _ in b.header) + "|",
            ]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
            out.append("\n".join(lines))
        elif isinstance(b, Image):
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*")
        elif isinstance(b, Details):
            inner = to_markdown(b.blocks).rstrip("\n")
            out.append(f"<details>\n<summary>{html.escape(b.summary)}</summary>\n\n"
                       f"{inner}\n\n</details>")  # fmt: skip
    return "\n\n".join(out) + "\n"


_CODE = re.compile(r"`([^`]+)`")
_STRONG = re.compile(r"\*\*([^*]+)\*\*")
_EM = re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])")


def _inline(text: str) -> str:
    """HTML of one line of text: ``code``, **strong** and *emphasis*; the rest is escaped."""
    parts = _CODE.split(str(text))
    out = []
    for i, part in enumerate(parts):
        if i % 2:
            out.append(f"<code>{html.escape(part, quote=False)}</code>")
        else:
            esc = html.escape(part, quote=False)
            esc = _STRONG.sub(r"<strong>\1</strong>", esc)
            out.append(_EM.sub(r"<em>\1</em>", esc))
    return "".join(out)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


_CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #1b1b1b; }
h1 { border-bottom: 2px solid #333; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 3px 7px; text-align: left; vertical-align: top;
         overflow-wrap: break-word; }
figure.small img { max-width: 560px; }
details { margin: .6em 0; border: 1px solid #ddd; padding: .3em .8em; }
details > summary { cursor: pointer; font-weight: 600; }
th { background: #eee; }
tr:nth-child(even) td { background: #fafafa; }
code { background: #f2f2f2; padding: 0 3px; border-radius: 3px; font-size: 0.92em; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #444; }
nav { font-size: 0.9em; background: #f7f7f7; padding: .5em 1em; border: 1px solid #ddd; }
"""


def _html_blocks(blocks: Sequence[Block], base: Path, toc: Sequence[Heading]) -> list[str]:
    body: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            body.append(f'<h{b.level} id="{_slug(b.text)}">{_inline(b.text)}</h{b.level}>')
            if b.level == 1 and toc:
                links = " · ".join(f'<a href="#{_slug(h.text)}">{_inline(h.text)}</a>' for h in toc)
                body.append(f"<nav>{links}</nav>")
        elif isinstance(b, Para):
            body.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{_inline(h)}</th>" for h in b.header)
            rows = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in b.rows
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif isinstance(b, Image):
            data = base64.b64encode((base / b.path).read_bytes()).decode("ascii")
            css = ' class="small"' if b.small else ""
            body.append(
                f'<figure{css}><img alt="{html.escape(b.caption)}" '
                f'src="data:image/png;base64,{data}"><figcaption>{_inline(b.caption)}'
                "</figcaption></figure>"
            )
        elif isinstance(b, Details):
            inner = "\n".join(_html_blocks(b.blocks, base, ()))
            body.append(f"<details><summary>{_inline(b.summary)}</summary>\n{inner}\n</details>")
    return body


def to_html(blocks: Sequence[Block], base: Path, title: str) -> str:
    """A self-contained HTML page: inline CSS, figures embedded as base64 PNG.

    Parameters
    ----------
    blocks : sequence of Block
        The document.
    base : Path
        Folder that image paths are relative to.
    title : str
        Page title.
    """
    toc = [b for b in blocks if isinstance(b, Heading) and b.level == 2]
    body = _html_blocks(blocks, base, toc)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )


# ---------------------------------------------------------------------------------------
# Wording helpers


def _f(v: Any, digits: int = 3) -> str:
    return fmt(v, digits)


def _axes3(values: Sequence[Any] | None, digits: int = 3) -> str:
    if values is None:
        return "—"
    return ", ".join(_f(v, digits) for v in values)


def _runs_by(result: CompareResult) -> dict[tuple[str, str], dict]:
    return {(m["case"], m["method_id"]): m for m in result.runs}


def _constraint_state(m: dict) -> str:
    if m["violated"]:
        return f"crossed on {m['axis_violation']} at t = {_f(m['t_violation'], 4)} s"
    if all(v is None for v in m["min_normalized_margin"]):
        return "no bounds"
    return "kept"


def _smallest(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.0f} %"


# ---------------------------------------------------------------------------------------
# Sections


def _intro(result: CompareResult) -> list[Block]:
    names = ", ".join(f"`{c.name}`" for c in result.cases)
    horizons = sorted({m["t_final"] for m in result.runs})
    return [
        Heading(1, "Universal against traditional barrier, with and without observer"),
        Para(
            f"Cases: {names}. Methods: {', '.join(f'`{s.id}`' for s in result.methods)}. "
            f"Horizon {', '.join(f'{h:g}' for h in horizons)} s. The paper (Zhang, Zhang, "
            "Zhang 2024, Section 4) compares the universal barrier with observer (PBF) to the "
            "traditional barrier without observer (TBF), which changes two things at once; "
            "this matrix adds the two missing corners so that the effect of the barrier and the "
            "effect of the observer are measured separately, and adds plain quadratic "
            "backstepping with observer as the unconstrained baseline. Every number and "
            "every finding below is computed from the runs in `metrics.json` and "
            "`findings.json` beside this file."
        ),
        Heading(2, "Methods"),
        Table(
            ["id", "controller", "barrier", "observer", "description"],
            [
                [f"`{s.id}`", s.method, s.barrier, "yes" if s.observer else "no", s.description]
                for s in result.methods
            ],
        ),
    ]


def _headline(result: CompareResult) -> list[Block]:
    rows = []
    for m in result.runs:
        rms = m["rms_tail"]
        rows.append(
            [
                f"`{m['case']}`",
                f"`{m['method_id']}`",
                *(_f(v, 4) for v in rms),
                _f(_smallest(m["min_normalized_margin"]), 4),
                _f(_smallest(m.get("min_normalized_margin_tail") or []), 4),
                _constraint_state(m),
                _f(m["energy"], 4),
            ]
        )
    tails = sorted({m["tail_start"] for m in result.runs})
    return [
        Heading(2, "Headline: tail tracking error and smallest margin"),
        Para(
            f"Tail RMS of z1 over t >= {', '.join(f'{t:g}' for t in tails)} s; smallest "
            "normalised margin = min over axes and time of 1 - |E_i| (1: far from the bounds, "
            "0: on a bound; it includes t = 0, where the initial error already uses part of the "
            "band); energy = integral of |tau|^2 over the whole run."
        ),
        Table(
            [
                "case",
                "method",
                "tail RMS x [m]",
                "tail RMS y [m]",
                "tail RMS psi [rad]",
                "smallest 1-|E|, whole run",
                "smallest 1-|E|, tail",
                "constraints",
                "energy [N^2 s]",
            ],
            rows,
        ),
    ]


def _winners(result: CompareResult) -> list[Block]:
    header = ["case", *(label for _, label, _, _ in WINNER_METRICS)]
    rows = []
    for case, f in result.findings.items():
        cells = [f"`{case}`"]
        for key, *_ in WINNER_METRICS:
            w = f.winners[key]
            cells.append("—" if w.best is None else f"{' = '.join(w.methods)} ({_f(w.best, 3)})")
        rows.append(cells)
    return [
        Heading(3, "Which method wins which metric"),
        Para(
            "Best value per case (lowest error and energy, largest margin; a run that crossed "
            "a bound has no margin). Methods joined by `=` tie within a relative "
            f"{result.settings.tie:g}."
        ),
        Table(header, rows),
        *_closest(result),
    ]


def _closest(result: CompareResult) -> list[Block]:
    items = []
    for case, f in result.findings.items():
        c = f.closest_approach
        if c.best is not None:
            items.append(
                f"`{case}`: closest approach to a bound in the tail: "
                f"{' = '.join(c.methods)} (smallest 1 - |E_i| = {_f(c.best)})."
            )
    return [Bullets(items)] if items else []


def _claim_items(case: str, claims: dict[str, Claim], effects: Effects) -> list[str]:
    items = []
    c = claims.get("inside_bounds")
    if c:
        e = c.evidence
        if c.verdict == "not applicable":
            items.append(f"`{case}`, both keep z1 inside the bounds: not applicable (no bounds).")
        else:
            detail = (
                "neither crossed" if not e["crossed"] else f"crossed: {', '.join(e['crossed'])}"
            )
            items.append(
                f"`{case}`, both keep z1 inside the bounds: **{c.verdict}** ({detail}; "
                f"largest |E_i| PBF {_f(e['max_abs_E']['pbf'])}, TBF {_f(e['max_abs_E']['tbf'])})."
            )
    c = claims.get("pbf_more_precise")
    if c:
        ratio = c.evidence.get("ratio")
        inv = None if ratio is None else [None if r is None else 1.0 / r for r in ratio]
        items.append(
            f"`{case}`, PBF tracks more precisely: **{c.verdict}** (tail RMS TBF / PBF per "
            f"axis x, y, psi: {_axes3(inv)}; > 1 means PBF is more precise)."
        )
        share = effects.observer_share
        if share["observer_first"] is not None and share["barrier_first"] is not None:
            both = (share["observer_first"], share["barrier_first"])
            verdict = (
                "supported" if min(both) > 0.5 else "not supported" if max(both) < 0.5 else "mixed"
            )
            if min(both) > 1.0:
                rest = (
                    "the observer alone gives more than the whole gain: changing the "
                    "barrier on its own makes the tail error larger"
                )
            elif max(both) < 0.0:
                rest = "the observer on its own makes the tail error larger"
            else:
                rest = "the rest of log(PBF/TBF) is due to the barrier"
            items.append(
                f"`{case}`, the paper attributes the gain to the observer: **{verdict}** — the "
                f"observer's share of log(PBF/TBF) (geometric mean over the axes) is "
                f"{_pct(both[0])} when it is added first (TBF -> traditional + observer -> PBF) "
                f"and {_pct(both[1])} when the barrier is changed first (TBF -> universal "
                f"without observer -> PBF); {rest}."
            )
        else:
            items.append(
                f"`{case}`, attribution to the observer: undetermined (PBF and TBF "
                "tail errors within 1 % or not all four corners run)."
            )
    c = claims.get("inputs_almost_equal")
    if c:
        e = c.evidence
        items.append(
            f"`{case}`, control inputs almost equal except in the initial phase: "
            f"**{c.verdict}** — relative RMS difference of tau between PBF and TBF after "
            f"t = {_f(e['window'])} s: {_axes3(e['rel_rms_after'])} (threshold "
            f"{_f(e['threshold'])}), in the first {_f(e['window'])} s: "
            f"{_axes3(e['rel_rms_initial'])} (u, v, r)."
        )
    return items


def _claims(result: CompareResult) -> list[Block]:
    items = []
    for case, f in result.findings.items():
        items += _claim_items(case, f.claims, f.effects)
    s = result.settings
    blocks: list[Block] = [
        Heading(3, "The paper's claims (Section 4.2), case by case"),
        Para(
            "Verdicts: *reproduces* (on every axis), *partly reproduces* (on some axes, or "
            "inputs equal after the initial phase but not more different during it), *does not "
            'reproduce*. "Almost equal" inputs: the relative RMS difference '
            "RMS(tau_PBF - tau_TBF) / sqrt((RMS(tau_PBF)^2 + RMS(tau_TBF)^2) / 2) after the "
            f"initial window is at most {s.almost_equal:g} on every axis, and larger during "
            "the window than after it."
        ),
    ]
    blocks.append(Bullets(items) if items else Para("PBF and TBF are not both in this matrix."))
    return blocks


_EFFECT_COLS = (
    ("paper", "PBF / TBF"),
    ("observer_traditional", "observer at traditional: tbf-obs / tbf"),
    ("barrier_with_observer", "barrier with observer: pbf / tbf-obs"),
    ("barrier_without_observer", "barrier without observer: pbf-noobs / tbf"),
    ("observer_universal", "observer at universal: pbf / pbf-noobs"),
)


def _effects(result: CompareResult) -> list[Block]:
    rows, items = [], []
    for case, f in result.findings.items():
        e = f.effects
        r = e.ratios
        rows.append(
            [
                f"`{case}`",
                *(f"{_f(r[k].gmean)} ({_axes3(r[k].per_axis)})" for k, _ in _EFFECT_COLS),
            ]
        )
        mag = e.magnitude
        if e.dominant is not None:
            items.append(
                f"`{case}`: the {e.dominant} dominates (mean |log ratio| observer "
                f"{_f(mag['observer'])}, barrier {_f(mag['barrier'])}); barrier effect "
                f"{_f(r['barrier_with_observer'].gmean)} with observer, "
                f"{_f(r['barrier_without_observer'].gmean)} without; observer effect "
                f"{_f(r['observer_universal'].gmean)} at the universal barrier, "
                f"{_f(r['observer_traditional'].gmean)} at the traditional one."
            )
    return [
        Heading(3, "Barrier effect and observer effect, separated"),
        Para(
            "Ratios of tail RMS error (first / second method): geometric mean over x, y, psi, "
            "per-axis values in brackets; < 1 means the first method is more precise. "
            "PBF / TBF = (observer at traditional) x (barrier with observer) = (barrier "
            "without observer) x (observer at universal), exactly."
        ),
        Table(["case", *(label for _, label in _EFFECT_COLS)], rows),
        Bullets(items) if items else Para("Not all four barrier/observer corners were run."),
    ]


def _inputs(result: CompareResult) -> list[Block]:
    rows = []
    for case, a in result.analyses.items():
        for p in a.pairs:
            rows.append(
                [
                    f"`{case}`",
                    f"`{p.a}` vs `{p.b}`",
                    p.isolates,
                    _axes3(p.rel_rms_tau_initial),
                    _axes3(p.rel_rms_tau_after),
                    _axes3(p.max_abs_tau_diff),
                ]
            )
    if not rows:
        return []
    window = sorted({a.initial_window for a in result.analyses.values()})
    return [
        Heading(3, "How different are the control inputs"),
        Para(
            f"Relative RMS difference of tau (u, v, r) before and after t = "
            f"{', '.join(f'{w:g}' for w in window)} s, and the largest absolute difference "
            "[N, N, N m] over the run."
        ),
        Table(
            [
                "case",
                "pair",
                "isolates",
                "rel. RMS diff, initial",
                "rel. RMS diff, after",
                "max |diff|",
            ],
            rows,
        ),
    ]


def _terms_table(result: CompareResult, cases: Sequence[str]) -> Table:
    rows = []
    for case in cases:
        for mid, t in result.analyses[case].terms.items():
            rows.append(
                [
                    f"`{case}`",
                    f"`{mid}`",
                    _f(t.max_abs_V1),
                    _f(t.max_abs_V1_minus_quadratic),
                    _axes3(t.max_abs_Upsilon),
                    _axes3(t.max_abs_Upsilon_minus_z1),
                    _axes3(t.max_abs_n),
                    _axes3(t.max_abs_Hbar1),
                ]
            )
    return Table(
        [
            "case",
            "method",
            "max |V1|",
            "max |V1 - sum z1^2/2|",
            "max |Upsilon|",
            "max |Upsilon - z1|",
            "max |n|",
            "max |Hbar1|",
        ],
        rows,
    )


def _remark6(result: CompareResult, figures: dict[str, list[Path]], base: Path) -> list[Block]:
    names = [c.name for c in result.cases]
    sym = [n for n in names if n == "symmetric-tv"]
    free = [n for n, a in result.analyses.items() if not a.bounded]
    blocks: list[Block] = [
        Heading(2, "Remark 6: symmetric time-varying bounds and no bounds"),
        Para(
            "The universal barrier V = (k^2/2) log(k^2/(k^2 - z^2)) has one form for "
            "asymmetric, symmetric and infinite bounds and tends to z^2/2 as k -> inf "
            "(Remark 2), so the same control law (28) applies everywhere. The traditional "
            "barrier (1/2) log(k^2/(k^2 - z^2)) tends to 0: at k = inf its V_T and Upsilon_T "
            "are identically 0, so its law (40) loses the cross term R^T Upsilon and its "
            "Lyapunov function loses the z1 part. The table shows what each controller "
            "actually computed along its run (largest absolute values)."
        ),
    ]
    if not sym and not free:
        blocks.append(
            Para("Neither the `symmetric-tv` case nor a case without bounds is in this matrix.")
        )
        return blocks
    blocks.append(_terms_table(result, sym + free))
    look = _runs_by(result)
    items = []
    for case in sym:
        f = result.findings[case]
        kept = [mid for (c, mid), m in look.items() if c == case and not m["violated"]]
        crossed = [mid for (c, mid), m in look.items() if c == case and m["violated"]]
        items.append(
            f"`{case}`: bounds kept by {', '.join(kept) or 'none'}"
            + (f"; crossed by {', '.join(crossed)}" if crossed else "")
            + ". Smallest normalised margin in the tail: "
            + ", ".join(
                f"{mid} {_f(_smallest(m.get('min_normalized_margin_tail') or []))}"
                for (c, mid), m in look.items()
                if c == case
            )
            + f". Universal vs traditional with observer, tail RMS ratio "
            f"{_f(f.effects.ratios['barrier_with_observer'].gmean)}. The universal law is the "
            "same code path as for asymmetric bounds (k_l = k_u selects the same k either side)."
        )
    for case in free:
        d = result.findings[case].degeneracy
        terms = d.terms
        if "pbf" in terms:
            t = terms["pbf"]
            items.append(
                f"`{case}`, universal barrier at k = inf: max |Upsilon - z1| = "
                f"{_axes3(t.max_abs_Upsilon_minus_z1)}, max |n| = {_axes3(t.max_abs_n)}, "
                f"max |V1 - sum z1^2/2| = {_f(t.max_abs_V1_minus_quadratic)}: the law is "
                "quadratic backstepping, and V1 stays positive definite, so Theorem 2's bound "
                "on |z1| still holds."
            )
        uq = d.universal_vs_quadratic
        if uq:
            items.append(
                f"`{case}`, `pbf` against `quadratic`: max |tau difference| = "
                f"{_axes3(uq['max_abs_tau_diff'])} [N, N, N m], max |eta difference| = "
                f"{_axes3(uq['max_abs_eta_diff'])} [m, m, rad] over the run."
            )
        for mid in ("tbf", "tbf-obs"):
            if mid in terms:
                t = terms[mid]
                items.append(
                    f"`{case}`, `{mid}` at k = inf: max |V1| = {_f(t.max_abs_V1)}, max "
                    f"|Upsilon| = {_axes3(t.max_abs_Upsilon)}: the traditional controller "
                    "has become backstepping without the cross term and without a barrier; its "
                    "V2 no longer contains z1, so the Theorem 2 argument gives no bound on z1."
                )
        tq = d.traditional_vs_quadratic
        if tq:
            z_t, z_q = tq["rms_z1_initial"]
            m_t, m_q = look.get((case, "tbf-obs")), look.get((case, "quadratic"))
            items.append(
                f"`{case}`, `tbf-obs` against `quadratic` (both with observer, so the only "
                f"difference is the missing cross term): max |tau difference| = "
                f"{_axes3(tq['max_abs_tau_diff'])}, RMS z1 in the initial window "
                f"{_axes3(z_t)} against {_axes3(z_q)}, tail RMS "
                f"{_axes3(m_t['rms_tail'] if m_t else None)} against "
                f"{_axes3(m_q['rms_tail'] if m_q else None)}."
            )
    blocks.append(Bullets(items))
    for case in sym + free:
        stem = "fig2_errors"
        path = next((p for p in figures.get(case, []) if p.stem == stem), None)
        if path is not None:
            blocks.append(
                Image(
                    path.relative_to(base).as_posix(),
                    f"Position errors and bounds, case {case}, all methods",
                )
            )
    for case in free:
        p = base / "figures" / f"degenerate_{case}.png"
        if p.exists():
            blocks.append(
                Image(
                    p.relative_to(base).as_posix(),
                    f"Case {case}: initial transient of every method and its control "
                    "input minus the quadratic controller's",
                )
            )
    return blocks


def _summary(summary_files: Sequence[Path], base: Path) -> list[Block]:
    captions = {
        "summary_tail_rms": "Tail RMS tracking error per axis, case and method",
        "summary_margin": "Smallest normalised margin to the bounds",
        "summary_effort": "Control energy and peak control inputs",
        "summary_effects": "Separated barrier and observer effects on the tail error",
    }
    blocks: list[Block] = [Heading(2, "Summary figures")]
    for p in summary_files:
        if p.stem in captions:
            blocks.append(Image(p.relative_to(base).as_posix(), captions[p.stem]))
    return blocks


#: Claims of ``ubf-verify check`` whose verdict does not depend on the case (the barrier alone,
#: the law symbolically, or the traditional barrier on its own fixed cases): reported once, not
#: per case.
CASE_INDEPENDENT: tuple[str, ...] = (
    "barrier", "thm1-9", "thm1-10", "thm1-certified", "remark2", "remark3", "upsilon", "eq15",
    "eq22", "tbf-symmetric", "tbf-unconstrained",
)  # fmt: skip

_EXPECTED_NOTE = (
    "A verdict marked *(expected)* is the one the built-in expectation `ubf-verify check "
    "--expect paper` records: Theorem 1 and Remark 2's limit z^2/2 are stated for the universal "
    "barrier, so the traditional barrier fails them by design; (15) as printed in the paper is "
    "refuted by this project's symbolic check (a finding, not a defect of the run)."
)


def _verdict_cell(r: dict) -> str:
    mark = " (expected)" if r.get("expected") and r["verdict"] == "failed" else ""
    return f"**{r['verdict']}**{mark}"


def _check_rows(rows: Sequence[dict]) -> Table:
    return Table(
        ["claim", "reference", "barrier", "verdict", "evidence", "counterexample"],
        [[r["claim"], r["reference"], r["barrier"], _verdict_cell(r), r["evidence"],
          r["counterexample"] or "—"] for r in rows],
    )  # fmt: skip


def _case_independent_rows(result: CompareResult) -> list[dict]:
    for case in result.cases:
        c = result.checks.get(case.name)
        if c is not None and c.status == "run" and c.results:
            return [r for r in c.results if r.get("id") in CASE_INDEPENDENT]
    return []


def _case_independent(result: CompareResult) -> list[Block]:
    rows = _case_independent_rows(result)
    if not rows:
        return []
    return [
        Heading(2, "Checks that do not depend on the case"),
        Para("Theorem 1, Remarks 2 and 3, the symbolic checks of (15), (22) and (25), and the "
             "traditional barrier on symmetric bounds and without bounds (its own runs of "
             "symmetric-tv, symmetric-ti and unconstrained): the same for every case. "
             + _EXPECTED_NOTE),
        _check_rows(rows),
    ]  # fmt: skip


def _checks(result: CompareResult, case: str) -> list[Block]:
    c = result.checks.get(case, CheckReport("not run"))
    if c.status != "run" or not c.results:
        note = c.note or "no results"
        return [Para(f"Checks of `ubf-verify check`: {c.status} ({note}).")]
    rows = [r for r in c.results if r.get("id") not in CASE_INDEPENDENT]
    return [
        Para("Verdicts of `ubf-verify check` along this case's trajectories (the checks that do "
             "not depend on the case are listed once, above):"),
        _check_rows(rows),
    ]  # fmt: skip


_CLAIM_COLUMNS = (
    ("inside_bounds", "both keep z1 inside the bounds"),
    ("pbf_more_precise", "PBF tracks more precisely"),
    ("inputs_almost_equal", "inputs almost equal after the initial phase"),
)


def _glance(result: CompareResult, summary_files: Sequence[Path], base: Path) -> list[Block]:
    """One screen: the paper's claims, who wins what and why, what is false, one figure."""
    blocks: list[Block] = [Heading(2, "At a glance")]
    rows = []
    for case, f in result.findings.items():
        cells = [f"`{case}`"]
        for key, _ in _CLAIM_COLUMNS:
            c = f.claims.get(key)
            cells.append("—" if c is None else c.verdict)
        rows.append(cells)
    if rows:
        blocks.append(Table(["case (Section 4.2)", *(label for _, label in _CLAIM_COLUMNS)], rows))
    items = []
    n_cases = len(result.findings)
    for key, label, _, lower in WINNER_METRICS:
        wins: dict[str, int] = {}
        for f in result.findings.values():
            for m in f.winners[key].methods if f.winners[key].best is not None else []:
                wins[m] = wins.get(m, 0) + 1
        if not wins:
            continue
        top = max(wins.values())
        best = [m for m, n in wins.items() if n == top]
        why = "lowest" if lower else "largest"
        paper = result.findings.get("paper")
        detail = ""
        if paper is not None and paper.winners[key].best is not None:
            detail = f"; paper case: {_f(paper.winners[key].best)}"
        items.append(f"{label}: **{' = '.join(best)}** ({why} value in {top} "
                     f"of {n_cases} case(s){detail})")  # fmt: skip
    if items:
        blocks += [Para("Winning method per metric, counted over the cases:"), Bullets(items)]
    independent = _case_independent_rows(result)
    # The paper's claims are about the universal barrier; the traditional barrier's failures of
    # Theorem 1 and Remark 2's limit are expected (it is not universal) and listed in one line.
    failed = [r for r in independent if r["verdict"] == "failed" and
              (r["barrier"] == "universal" or not r.get("expected"))]  # fmt: skip
    by_design = [r for r in independent if r["verdict"] == "failed" and r not in failed]
    for case in result.cases:
        c = result.checks.get(case.name)
        if c is not None and c.status == "run":
            failed += [
                {**r, "claim": f"{r['claim']} (case `{case.name}`)"}
                for r in c.results
                if r.get("id") not in CASE_INDEPENDENT and r["verdict"] == "failed"
            ]
    if failed:
        blocks += [
            Para("Claims found false by `ubf-verify check`, with their counterexample "
                 "(*expected*: recorded in `ubf-verify check --expect paper`):"),
            Table(["claim", "barrier", "verdict", "counterexample"],
                  [[f"{r['id']}: {r['claim']}", r["barrier"], _verdict_cell(r),
                    r["counterexample"] or r["evidence"]] for r in failed]),
        ]  # fmt: skip
    elif result.checks:
        blocks.append(Para("No claim of the paper checked by `ubf-verify check` was found false."))
    if by_design:
        ids = ", ".join(f"`{r['id']}`" for r in by_design)
        blocks.append(Para(f"As expected, the traditional barrier fails {ids}: Theorem 1 is "
                           "stated for the universal barrier (counterexamples below)."))
    for p in summary_files:
        if p.stem == "summary_tail_rms":
            blocks.append(Image(p.relative_to(base).as_posix(),
                                "Tail RMS tracking error per axis, case and method", small=True))
    return blocks


def _per_case(result: CompareResult, figures: dict[str, list[Path]], base: Path) -> list[Block]:
    blocks: list[Block] = [Heading(2, "Cases")]
    look = _runs_by(result)
    for case in result.cases:
        runs = [look[(case.name, s.id)] for s in result.methods if (case.name, s.id) in look]
        blocks += [
            Heading(3, f"{case.name}: {case.title}"),
            Para(
                f"Source `{case.source}`. Lower bounds k_l(t): "
                f"{', '.join(f'`{x}`' for x in case.lower.texts)}; upper bounds k_u(t): "
                f"{', '.join(f'`{x}`' for x in case.upper.texts)}."
            ),
            Para(
                "Per-axis values are x, y, psi (or u, v, r for tau); a dash means the "
                "quantity does not exist (no bound, no observer, or no tail reached)."
            ),
            Table(
                ["metric", "unit", *(f"`{m['method_id']}`" for m in runs)],
                [[name, unit, *(fmt(m.get(key)) for m in runs)] for name, key, unit in METRIC_ROWS],
            ),
            *_checks(result, case.name),
        ]
        stems = dict(FIGURES)
        for p in figures.get(case.name, []):
            label = stems.get(p.stem).__doc__.splitlines()[0] if p.stem in stems else p.stem
            blocks.append(Image(p.relative_to(base).as_posix(), f"{case.name}: {label}"))
    return blocks


def _settings(result: CompareResult) -> list[Block]:
    items = []
    for case in result.cases:
        ms = [m for m in result.runs if m["case"] == case.name]
        s = ms[0]["solver"]
        g = case.gains
        items.append(
            f"`{case.name}`: horizon {ms[0]['t_final']:g} s, output every {ms[0]['dt']:g} s, "
            f"tail t >= {ms[0]['tail_start']:g} s; solver scipy `solve_ivp` {s['method']}, "
            f"rtol {s['rtol']:g}, atol {s['atol']:g}, max_step {s['max_step']:g} s; gains "
            f"H1 = {[float(v) for v in g.H1]}, H2 = {[float(v) for v in g.H2]}, "
            f"kappa1 = {g.kappa1:g}, beta = {g.beta:g}"
        )
    st = result.settings
    items += [
        f"simulation function: `{result.simulator}`",
        f"initial window of the input comparison: {st.initial_window if st.initial_window is not None else 'min(10 s, t_final / 10)'}"  # noqa: E501
        f"; almost-equal threshold {st.almost_equal:g}; tie tolerance {st.tie:g}",
        "libraries: " + ", ".join(f"{k} {v}" for k, v in library_versions().items()),
    ]
    return [Heading(2, "Settings"), Bullets(items)]


def _collapsed(summary: str, blocks: list[Block]) -> list[Block]:
    """``blocks`` in a collapsible section (its first heading becomes the summary line)."""
    if not blocks:
        return []
    if isinstance(blocks[0], Heading):
        summary, blocks = blocks[0].text, blocks[1:]
    return [Details(summary, blocks)]


def build_report(
    result: CompareResult, figures: dict[str, list[Path]], summary_files: Sequence[Path]
) -> list[Block]:
    """The report as blocks: summary first, details collapsed (see the module notes)."""
    base = result.out_dir
    intro = _intro(result)
    per_case = _per_case(result, figures, base)
    cases: list[Block] = [per_case[0]]
    current: list[Block] = []
    for b in per_case[1:]:  # one collapsible section per case
        if isinstance(b, Heading) and b.level == 3 and current:
            cases += _collapsed("", current)
            current = []
        current.append(b)
    cases += _collapsed("", current)
    names = ", ".join(f"`{c.name}`" for c in result.cases)
    horizons = ", ".join(f"{h:g}" for h in sorted({m["t_final"] for m in result.runs}))
    return [
        intro[0],
        Para(f"Cases {names}; methods {', '.join(f'`{s.id}`' for s in result.methods)}; "
             f"horizon {horizons} s. The summary comes first; every section below it opens "
             "on a click."),  # fmt: skip
        *_glance(result, summary_files, base),
        *_case_independent(result),
        Heading(2, "Details"),
        Details("How the comparison is made, and the methods", intro[1:]),
        *_collapsed("", _headline(result)),
        *_collapsed("", _winners(result)),
        *_collapsed("", _claims(result)),
        *_collapsed("", _effects(result)),
        *_collapsed("", _inputs(result)),
        *_collapsed("", _remark6(result, figures, base)),
        *_collapsed("", _summary(summary_files, base)),
        *cases,
        *_collapsed("", _settings(result)),
    ]


def write_report(
    result: CompareResult, figures: dict[str, list[Path]], summary_files: Sequence[Path]
) -> list[Path]:
    """Write ``report.md`` and ``report.html`` into ``result.out_dir``, atomically."""
    blocks = build_report(result, figures, summary_files)
    md = to_markdown(blocks)
    page = to_html(blocks, result.out_dir, "ubf-verify comparison report")
    return [
        atomic_write(result.out_dir / "report.md", lambda fh: fh.write(md)),
        atomic_write(result.out_dir / "report.html", lambda fh: fh.write(page)),
    ]
