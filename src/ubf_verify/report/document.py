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
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..analysis import WINNER_METRICS
from ..files import atomic_write
from ..results import CheckReport, CompareResult, Contrast, Winner
from ..simulation.metrics import library_versions
from .figures import FIGURES
from .tables import METRIC_ROWS, fmt

__all__ = [
    "Heading",
    "Para",
    "Bullets",
    "Table",
    "Image",
    "Side",
    "Details",
    "counterexample_table",
    "case_independent_claims",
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
class Side:
    """Blocks beside a figure (HTML: text left, figure right; Markdown: one after the other)."""

    blocks: list  #: of Block
    image: Image


@dataclass
class Details:
    """A collapsible section: ``summary`` always shown, ``blocks`` on request."""

    summary: str
    blocks: list  #: of Block


Block = Heading | Para | Bullets | Table | Image | Side | Details

#: Figure formats the HTML page can embed, in order of preference.
_EMBEDDABLE = (".png", ".svg")
_MIME = {".png": "image/png", ".svg": "image/svg+xml"}


def _embeddable(paths: Sequence[Path]) -> list[Path]:
    """One file per figure stem that the page can embed (PNG preferred, else SVG)."""
    best: dict[str, Path] = {}
    for p in paths:
        if p.suffix in _EMBEDDABLE:
            old = best.get(p.stem)
            if old is None or _EMBEDDABLE.index(p.suffix) < _EMBEDDABLE.index(old.suffix):
                best[p.stem] = p
    return list(best.values())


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
        elif isinstance(b, Side):
            out.append(to_markdown([*b.blocks, b.image]).rstrip("\n"))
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
       margin: 1em auto; padding: 0 1em; line-height: 1.45; color: #1b1b1b; }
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
.side { display: flex; gap: 1.2em; align-items: flex-start; }
.side .text { flex: 1 1 52%; min-width: 0; font-size: 0.95em; }
.side .text ul { padding-left: 1.1em; margin-top: 0; }
.side .fig { flex: 1 1 48%; min-width: 0; }
.side .fig figure { margin: 0; }
h1 { font-size: 1.6em; margin: .3em 0; }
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
            mime = _MIME.get(Path(b.path).suffix, "image/png")
            body.append(
                f'<figure{css}><img alt="{html.escape(b.caption)}" '
                f'src="data:{mime};base64,{data}"><figcaption>{_inline(b.caption)}'
                "</figcaption></figure>"
            )
        elif isinstance(b, Side):
            left = "\n".join(_html_blocks(b.blocks, base, ()))
            right = "\n".join(_html_blocks([b.image], base, ()))
            body.append(f'<div class="side"><div class="text">{left}</div>'
                        f'<div class="fig">{right}</div></div>')  # fmt: skip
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


def _ids(ids: Sequence[str]) -> str:
    return ", ".join(f"`{i}`" for i in ids)


def _paper_pair(result: CompareResult) -> tuple[str, str] | None:
    """Ids of the paper's own pair (its PBF and TBF) when both are in the matrix."""
    for a in result.analyses.values():
        for p in a.pairs:
            if p.kind == "paper":
                return p.a, p.b
    return None


def _title(result: CompareResult) -> str:
    ids = [s.id for s in result.methods]
    what = ", ".join(ids) if len(ids) <= 5 else f"{len(ids)} methods"
    return f"Which method tracks better: {what}"


def _intro(result: CompareResult) -> list[Block]:
    names = _ids([c.name for c in result.cases])
    horizons = sorted({m["t_final"] for m in result.runs})
    kinds = {c.kind for f in result.findings.values() for c in f.contrasts}
    paper = _paper_pair(result)
    text = [
        f"Cases: {names}. Methods: {_ids([s.id for s in result.methods])}. "
        f"Horizon {', '.join(f'{h:g}' for h in horizons)} s. Each method is a controller (a "
        "barrier and the law (17)/(28) built on it) with or without the disturbance observer "
        "(24). Two methods with the same observer setting and different controllers measure "
        "the barrier effect; one controller with and without observer measures the observer "
        "effect."
    ]
    if paper is not None:
        text.append(
            f"The paper (Zhang, Zhang, Zhang 2024, Section 4) compares `{paper[0]}` with "
            f"`{paper[1]}`, which changes barrier and observer at once; the pairs above "
            "separate the two."
        )
    for kind in ("barrier", "observer"):
        if kind not in kinds:
            text.append(f"No pair of these methods isolates the {kind} effect, so it is not "
                        "measured here.")  # fmt: skip
    text.append("Every number and every finding below is computed from the runs in "
                "`metrics.json` and `findings.json` beside this file.")  # fmt: skip
    return [
        Heading(1, _title(result)),
        Para(" ".join(text)),
        Heading(2, "Methods"),
        Table(
            ["id", "controller", "barrier", "V", "observer", "description"],
            [
                [f"`{s.id}`", s.method.name, s.barrier, f"`{s.method.specification.V}`",
                 "yes" if s.observer else "no", s.description]
                for s in result.methods
            ],
        ),  # fmt: skip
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
        Heading(2, "Tail tracking error and smallest margin, every run"),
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


def _metric_value(result: CompareResult, case: str, mid: str, key: str) -> float | None:
    m = _runs_by(result).get((case, mid))
    fn = next(fn for k, _, fn, _ in WINNER_METRICS if k == key)
    return None if m is None else fn(m)


def _winner_cell(result: CompareResult, case: str, key: str, w: Winner) -> str:
    """The winner(s) of one metric, each with its own value; ties named."""
    if w.best is None:
        return "—"
    lower = next(low for k, _, _, low in WINNER_METRICS if k == key)
    vals = sorted(((mid, _metric_value(result, case, mid, key)) for mid in w.methods),
                  key=lambda x: x[1] if lower else -x[1])  # fmt: skip
    parts = [f"`{mid}` {_f(v, 3)}" for mid, v in vals]
    return " = ".join(parts) + (" (tie)" if len(parts) > 1 else "")


def _winners(result: CompareResult) -> list[Block]:
    header = ["case", *(label for _, label, _, _ in WINNER_METRICS)]
    rows = []
    for case, f in result.findings.items():
        rows.append([f"`{case}`", *(_winner_cell(result, case, key, f.winners[key])
                                     for key, *_ in WINNER_METRICS)])  # fmt: skip
    return [
        Heading(3, "Which method wins which metric"),
        Para(
            "Winning method per metric: the best value per case (lowest error and energy, "
            "largest margin; a run that crossed "
            "a bound has no margin), each next to its method. Methods joined by `=` tie: "
            f"their values differ by at most {100 * result.settings.tie:g} % of the best."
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
                f"{' = '.join(f'`{m}`' for m in c.methods)} (smallest 1 - |E_i| = {_f(c.best)})."
            )
    return [Bullets(items)] if items else []


def _claim_items(result: CompareResult, case: str) -> list[str]:
    f = result.findings[case]
    claims, effects = f.claims, f.effects
    pair = _paper_pair(result)
    if pair is None or not claims:
        return []
    a, b = pair
    items = []
    c = claims.get("inside_bounds")
    if c:
        e = c.evidence
        if c.verdict == "not applicable":
            items.append(f"`{case}`, both keep z1 inside the bounds: not applicable (no bounds).")
        else:
            detail = (
                "neither crossed" if not e["crossed"] else f"crossed: {_ids(e['crossed'])}"
            )
            items.append(
                f"`{case}`, both keep z1 inside the bounds: **{c.verdict}** ({detail}; "
                f"largest |E_i| `{a}` {_f(e['max_abs_E'][a])}, `{b}` {_f(e['max_abs_E'][b])})."
            )
    c = claims.get("pbf_more_precise")
    if c:
        ratio = c.evidence.get("ratio")
        items.append(
            f"`{case}`, `{a}` tracks more precisely than `{b}`: **{c.verdict}** (tail RMS "
            f"`{a}` / `{b}` per axis x, y, psi: {_axes3(ratio)}; an axis counts below "
            f"{1 - result.settings.tie:g})."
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
                rest = f"the rest of log(`{a}`/`{b}`) is due to the barrier"
            r = effects.ratios
            mid_o, mid_b = r["observer_traditional"].a, r["barrier_without_observer"].a
            items.append(
                f"`{case}`, the paper attributes the gain to the observer: **{verdict}** — the "
                f"observer's share of log(`{a}`/`{b}`) (geometric mean over the axes) is "
                f"{_pct(both[0])} when it is added first (`{b}` -> `{mid_o}` -> `{a}`) "
                f"and {_pct(both[1])} when the barrier is changed first (`{b}` -> `{mid_b}` -> "
                f"`{a}`); {rest}."
            )
        else:
            items.append(
                f"`{case}`, attribution to the observer: undetermined (`{a}` and `{b}` "
                "tail errors within 1 % or not all four barrier/observer corners run)."
            )
    c = claims.get("inputs_almost_equal")
    if c:
        e = c.evidence
        items.append(
            f"`{case}`, control inputs almost equal except in the initial phase: "
            f"**{c.verdict}** — relative RMS difference of tau between `{a}` and `{b}` after "
            f"t = {_f(e['window'])} s: {_axes3(e['rel_rms_after'])} (threshold "
            f"{_f(e['threshold'])}; *partly*: under it on some axes), in the first "
            f"{_f(e['window'])} s: {_axes3(e['rel_rms_initial'])} (u, v, r)."
        )
    return items


def _not_the_paper(result: CompareResult) -> str:
    return ("The paper's Section 4.2 claims compare its PBF (universal barrier with observer) "
            "with its TBF (traditional barrier without observer); "
            f"this matrix ({_ids([s.id for s in result.methods])}) does not hold both, so "
            "they are left out.")  # fmt: skip


def _claims(result: CompareResult) -> list[Block]:
    items = []
    for case in result.findings:
        items += _claim_items(result, case)
    s = result.settings
    heading = Heading(3, "The paper's claims (Section 4.2), case by case")
    if not items:
        return [heading, Para(_not_the_paper(result))]
    return [
        heading,
        Para(
            "Verdicts: *reproduces* (on every axis), *partly reproduces* (on some axes, or "
            "inputs equal after the initial phase but not more different during it), *does not "
            'reproduce*. "Almost equal" inputs: the relative RMS difference '
            "RMS(tau_a - tau_b) / sqrt((RMS(tau_a)^2 + RMS(tau_b)^2) / 2) after the "
            f"initial window is at most {s.almost_equal:g} on every axis, and larger during "
            "the window than after it."
        ),
        Bullets(items),
    ]


def _better_text(c: Contrast) -> str:
    if c.better is None:
        return "undetermined"
    if c.better == "tie":
        return f"tie (within {100 * c.tie:g} %)"
    if c.better == "mixed":
        return "mixed (axes disagree)"
    return f"`{c.better}`"


def _effects(result: CompareResult) -> list[Block]:
    rows = []
    for case, f in result.findings.items():
        for c in f.contrasts:
            rows.append([f"`{case}`", c.kind, f"`{c.a}` / `{c.b}`", c.isolates, _f(c.gmean),
                         _axes3(c.per_axis), _better_text(c)])  # fmt: skip
    heading = Heading(3, "Barrier effect and observer effect, separated")
    if not rows:
        return [heading, Para("No two of these methods differ only in the barrier or only in "
                              "the observer: no effect can be separated.")]  # fmt: skip
    items = []
    for case, f in result.findings.items():
        e = f.effects
        r = e.ratios
        if e.dominant is not None:
            items.append(
                f"`{case}`: the {e.dominant} dominates (mean |log ratio| observer "
                f"{_f(e.magnitude['observer'])}, barrier {_f(e.magnitude['barrier'])}); "
                + "; ".join(f"`{x.a}` / `{x.b}` {_f(x.gmean)}" for x in r.values())
                + "."
            )
    return [
        heading,
        Para(
            "Ratios of tail RMS error (first / second method): geometric mean over x, y, psi "
            "and per axis; < 1 means the first method is more precise. The better method is "
            f"named only beyond a tie tolerance of {100 * result.settings.tie:g} %."
        ),
        Table(["case", "kind", "ratio", "isolates", "geometric mean", "x, y, psi", "better"],
              rows),  # fmt: skip
        *([Para("With all four barrier/observer corners of the paper's pair the paper's ratio "
                "factors exactly into a barrier and an observer ratio, along either path:"),
           Bullets(items)] if items else []),
    ]  # fmt: skip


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


_BECAME = {
    "quadratic backstepping": "the law is quadratic backstepping, and V1 stays positive "
    "definite, so Theorem 2's bound on |z1| still holds",
    "no barrier and no cross term": "the controller has become backstepping without the cross "
    "term and without a barrier; its V2 no longer contains z1, so the Theorem 2 argument gives "
    "no bound on z1",
    "other": "neither quadratic backstepping nor without a barrier",
}


def _remark6(result: CompareResult, figures: dict[str, list[Path]], base: Path) -> list[Block]:
    sym = [n for n, a in result.analyses.items() if a.bounds == "symmetric, time-varying"]
    free = [n for n, a in result.analyses.items() if not a.bounded]
    heading = Heading(2, "Remark 6: symmetric time-varying bounds and no bounds")
    if not sym and not free:
        return [heading, Para("No case of this matrix has symmetric time-varying bounds or no "
                              "bounds, so Remark 6 is not examined.")]  # fmt: skip
    blocks: list[Block] = [
        heading,
        Para(
            "A universal barrier has one form for asymmetric, symmetric and infinite bounds and "
            "tends to z^2/2 as k -> inf (Remark 2), so the same control law (28) applies "
            "everywhere; the traditional barrier (1/2) log(k^2/(k^2 - z^2)) tends to 0 and its "
            "law loses the cross term. The table shows what each controller actually computed "
            "along its run (largest absolute values)."
        ),
        _terms_table(result, sym + free),
    ]
    look = _runs_by(result)
    items = []
    for case in sym:
        f = result.findings[case]
        kept = [mid for (c, mid), m in look.items() if c == case and not m["violated"]]
        crossed = [mid for (c, mid), m in look.items() if c == case and m["violated"]]
        barrier = [x for x in f.contrasts if x.kind == "barrier"]
        items.append(
            f"`{case}` (symmetric, time-varying bounds): bounds kept by {_ids(kept) or 'none'}"
            + (f"; crossed by {_ids(crossed)}" if crossed else "")
            + ". Smallest normalised margin in the tail: "
            + ", ".join(
                f"`{mid}` {_f(_smallest(m.get('min_normalized_margin_tail') or []))}"
                for (c, mid), m in look.items()
                if c == case
            )
            + "."
            + ("".join(f" Tail RMS `{x.a}` / `{x.b}` {_f(x.gmean)}." for x in barrier))
        )
    for case in free:
        d = result.findings[case].degeneracy
        for mid, t in d.terms.items():
            items.append(
                f"`{case}`, `{mid}` at k = inf: max |Upsilon - z1| = "
                f"{_axes3(t.max_abs_Upsilon_minus_z1)}, max |V1 - sum z1^2/2| = "
                f"{_f(t.max_abs_V1_minus_quadratic)}, max |V1| = {_f(t.max_abs_V1)}: "
                f"{_BECAME[d.became.get(mid, 'other')]}."
            )
        for p in result.analyses[case].pairs:
            if p.kind == "barrier":
                items.append(
                    f"`{case}`, `{p.a}` against `{p.b}` ({p.isolates}): max |tau difference| = "
                    f"{_axes3(p.max_abs_tau_diff)} [N, N, N m], max |eta difference| = "
                    f"{_axes3(p.max_abs_eta_diff)} [m, m, rad] over the run."
                )
    blocks.append(Bullets(items))
    for case in sym + free:
        path = next((p for p in _embeddable(figures.get(case, [])) if p.stem == "fig2_errors"),
                    None)  # fmt: skip
        if path is not None:
            blocks.append(Image(path.relative_to(base).as_posix(),
                                f"Position errors and bounds, case {case}, all methods"))
    for case in free:
        for p in sorted((base / "figures").glob(f"degenerate_{case}.*")):
            if p.suffix in _EMBEDDABLE:
                blocks.append(Image(p.relative_to(base).as_posix(),
                                    f"Case {case}: initial transient of every method and its "
                                    "control input minus the quadratic controller's"))
                break
    return blocks


_SUMMARY_CAPTIONS = {
    "summary_tail_rms": "Tail RMS tracking error per axis, case and method",
    "summary_margin": "Smallest normalised margin to the bounds",
    "summary_effort": "Control energy and peak control inputs",
    "summary_effects": "Separated barrier and observer effects on the tail error",
}


def _summary(summary_files: Sequence[Path], base: Path) -> list[Block]:
    blocks: list[Block] = [Heading(2, "Summary figures")]
    shown = _embeddable(summary_files)
    for p in shown:
        if p.stem in _SUMMARY_CAPTIONS:
            blocks.append(Image(p.relative_to(base).as_posix(), _SUMMARY_CAPTIONS[p.stem]))
    if not any(p.stem == "summary_effects" for p in shown):
        blocks.append(Para("No effects figure: no two of these methods differ only in the "
                           "barrier or only in the observer."))  # fmt: skip
    return blocks


def case_independent_claims() -> tuple[str, ...]:
    """Claims of ``ubf-verify check`` whose verdict does not depend on the case: every
    registered claim that does not simulate the loop (not in ``SLOW_CLAIMS``), and those that
    simulate fixed cases of their own (``FIXED_CASE_CLAIMS``: the traditional barrier on
    symmetric bounds and without bounds); reported once, not per case."""
    from ..checks import CLAIMS, FIXED_CASE_CLAIMS, SLOW_CLAIMS

    return tuple(c for c in CLAIMS if c not in SLOW_CLAIMS or c in FIXED_CASE_CLAIMS)


_EXPECTED_NOTE = (
    "A verdict marked *(expected)* is the one the built-in expectation `ubf-verify check "
    "--expect paper` records for that barrier (for instance, Theorem 1 is stated for the "
    "universal barrier, so the traditional barrier fails it by design)."
)


def _verdict_cell(r: dict) -> str:
    mark = ""
    if r["verdict"] == "failed":
        if r.get("expected"):
            mark = " (expected)"
        elif r.get("claimed_by_paper") is False:
            mark = " (no claim of the paper)"
    return f"**{r['verdict']}**{mark}"


def _check_rows(rows: Sequence[dict]) -> Table:
    return Table(
        ["claim", "reference", "barrier", "verdict", "evidence", "counterexample"],
        [[r["claim"], r["reference"], r["barrier"], _verdict_cell(r), r["evidence"],
          _counterexample_line(r)] for r in rows],
    )  # fmt: skip


def _checks_run(result: CompareResult) -> bool:
    return any(c.status == "run" for c in result.checks.values())


def _case_independent_rows(result: CompareResult) -> list[dict]:
    if not _checks_run(result):
        return []
    independent = case_independent_claims()
    for case in result.cases:
        c = result.checks.get(case.name)
        if c is not None and c.status == "run" and c.results:
            return [r for r in c.results if r.get("id") in independent]
    return []


def _case_independent(result: CompareResult) -> list[Block]:
    rows = _case_independent_rows(result)
    if not rows:
        return []
    refs = ", ".join(dict.fromkeys(r["reference"] for r in rows))
    note = _EXPECTED_NOTE if any(r.get("expected") for r in rows) else ""
    return [
        Heading(2, "Checks that do not depend on the case"),
        Para(f"The claims checked on the barrier and the law alone, or on fixed cases of their "
             f"own ({refs}): the same for every case. " + note),
        _check_rows(rows),
    ]  # fmt: skip


def _checks(result: CompareResult, case: str) -> list[Block]:
    c = result.checks.get(case, CheckReport("not run"))
    if c.status != "run" or not c.results:
        note = c.note or "no results"
        return [Para(f"Checks of `ubf-verify check`: {c.status} ({note}).")]
    independent = case_independent_claims()
    rows = [r for r in c.results if r.get("id") not in independent]
    return [
        Para("Verdicts of `ubf-verify check` along this case's trajectories (the checks that do "
             "not depend on the case are listed once, above):"),
        _check_rows(rows),
    ]  # fmt: skip


def _value_text(v: Any) -> str:
    if isinstance(v, float):
        return _f(v, 4)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, str) and re.search(r"[*/()]", v):
        return f"`{v}`"
    return str(v)


def _leaves(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaves(v, "" if k == "witness" else f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def counterexample_table(data: Any) -> Table:
    """A counterexample as a short table: one row per sub-case (``where``), its values as
    ``name = value`` with numbers to 4 significant digits (not the raw JSON)."""
    if not isinstance(data, dict):
        return Table(["where", "values"], [["—", _value_text(data)]])
    def values(pairs: list[tuple[str, Any]]) -> str:
        text = ", ".join(f"{n} = {_value_text(x)}" for n, x in pairs[:_CX_VALUES])
        more = len(pairs) - _CX_VALUES
        return text + (f", and {more} more (`findings.json`)" if more > 0 else "")

    rows = []
    flat = [(k, v) for k, v in data.items() if not isinstance(v, dict)]
    if flat:
        rows.append(["—", values(flat)])
    for k, v in data.items():
        if isinstance(v, dict):
            rows.append([str(k), values(_leaves(v))])
    return Table(["where", "values"], rows)


#: Values per row of a counterexample table; the rest are in ``findings.json``.
_CX_VALUES = 8


def _counterexample_line(r: dict) -> str:
    """A check's counterexample in one cell: ``where: name = value, ...`` per sub-case."""
    data = r.get("counterexample_data")
    if data is None:
        return r.get("counterexample") or "—"
    return "; ".join(v if w == "—" else f"{w}: {v}" for w, v in counterexample_table(data).rows)


_CLAIM_COLUMNS = (
    ("inside_bounds", "both keep z1 inside the bounds"),
    ("pbf_more_precise", "the first tracks more precisely"),
    ("inputs_almost_equal", "inputs almost equal after the initial phase"),
)


def _gmean_rms(m: dict) -> float | None:
    vals = m["rms_tail"]
    if any(v is None or v <= 0 for v in vals):
        return None
    return float(math.exp(sum(math.log(v) for v in vals) / len(vals)))


def _ranking(result: CompareResult, case: str, best_only: bool = False) -> str | None:
    """One line: the methods of a case from the smallest tail error up, with factors (or,
    ``best_only``, the best method(s) alone)."""
    tie = result.settings.tie
    vals = [(s.id, _runs_by(result).get((case, s.id))) for s in result.methods]
    vals = [(mid, _gmean_rms(m)) for mid, m in vals if m is not None]
    vals = sorted([(mid, v) for mid, v in vals if v is not None], key=lambda x: x[1])
    if not vals:
        return None
    best = vals[0][1]
    tied = [mid for mid, v in vals if v <= best * (1 + tie)]
    rest = [(mid, v / best) for mid, v in vals if mid not in tied]
    head = " = ".join(f"`{mid}`" for mid in tied) + (" (tie)" if len(tied) > 1 else "")
    if best_only:
        return head
    tail = ", ".join(f"`{mid}` x{r:.3g}" for mid, r in rest)
    return f"`{case}`: best {head}" + (f"; then {tail}" if tail else "")


def _effect_lines(result: CompareResult, kind: str) -> list[str]:
    """One line per pair of this kind across the cases: its ratio and who is better."""
    by_pair: dict[tuple[str, str], list[tuple[str, Contrast]]] = {}
    for case, f in result.findings.items():
        for c in f.contrasts:
            if c.kind == kind:
                by_pair.setdefault((c.a, c.b), []).append((case, c))
    lines = []
    for (a, b), rows in by_pair.items():
        if len(rows) <= 2:
            cells = []
            for case, c in rows:
                who = {None: "undetermined", "tie": "tie", "mixed": "mixed"}.get(
                    c.better, f"`{c.better}` better")
                where = f" in `{case}`" if len(result.findings) > 1 else ""
                cells.append(f"{_f(c.gmean)}{where} ({who})")
            lines.append(f"`{a}` / `{b}` = " + "; ".join(cells))
            continue
        g = [c.gmean for _, c in rows if c.gmean is not None]
        who = [c.better for _, c in rows]
        counts = ", ".join(
            f"{'`' + w + '` better' if w not in (None, 'tie', 'mixed') else w or 'undetermined'}"
            f" in {who.count(w)}" for w in dict.fromkeys(who))
        first_case, first = rows[0]
        span = f", {_f(min(g))} to {_f(max(g))} over {len(rows)} cases" if g else ""
        lines.append(f"`{a}` / `{b}` = {_f(first.gmean)} in `{first_case}`{span} ({counts})")
    return lines


def _glance(result: CompareResult, summary_files: Sequence[Path], base: Path) -> list[Block]:
    """One screen: which method is better, by how much, was the paper right; one figure."""
    tie = result.settings.tie
    answer: list[str] = []
    cases = list(result.findings)
    ranks = [r for r in (_ranking(result, case) for case in cases[:2]) if r]
    if ranks:
        more = ""
        if len(cases) > 2:
            best = [_ranking(result, c, best_only=True) for c in cases]
            best = [b for b in best if b]
            more = "; the best in each of the " + f"{len(cases)} cases: " + ", ".join(
                f"{b} in {best.count(b)}" for b in dict.fromkeys(best))
        answer.append("**Smallest tail error** (RMS of z1, geometric mean over x, y, psi; "
                      "x = times the best's): " + "; ".join(ranks) + more + ".")  # fmt: skip
    for kind, what in (("barrier", "same observer setting, another controller"),
                       ("observer", "same controller, with / without observer")):  # fmt: skip
        lines = _effect_lines(result, kind)
        if lines:
            answer.append(f"**{kind.capitalize()} effect** ({what}; tail RMS ratio, < 1: the "
                          "first is better): " + ". ".join(lines) + ".")  # fmt: skip
        else:
            answer.append(f"**{kind.capitalize()} effect**: not measured (no pair of these "
                          f"methods isolates it).")  # fmt: skip
    paper = _paper_pair(result)
    if paper is not None:
        a, b = paper
        verdicts = [f.claims["pbf_more_precise"].verdict for f in result.findings.values()
                    if "pbf_more_precise" in f.claims]  # fmt: skip
        counts = ", ".join(f"{v} in {verdicts.count(v)}" for v in dict.fromkeys(verdicts))
        lines = _effect_lines(result, "paper")
        dominant = [f.effects.dominant for f in result.findings.values()
                    if f.effects.dominant is not None]  # fmt: skip
        work = ("The paper's pair changes barrier and observer together; the two effects "
                "above say which of them does the work.")
        if dominant:
            name, first = next((c, f) for c, f in result.findings.items()
                               if f.effects.dominant is not None)  # fmt: skip
            r = first.effects.ratios
            obs, bar = r["observer_universal"], r["barrier_with_observer"]
            shares = ", the ".join(f"{d} does most of the work in {dominant.count(d)}"
                                   for d in dict.fromkeys(dominant))  # fmt: skip
            work = (f"It changes barrier and observer together: the {shares} of "
                    f"{len(dominant)} case(s) (in `{name}`: observer `{obs.a}` / `{obs.b}` = "
                    f"{_f(obs.gmean)}, barrier `{bar.a}` / `{bar.b}` = {_f(bar.gmean)}).")
        answer.append(f"**Was the paper right?** `{a}` tracks more precisely than `{b}`: "
                      f"{counts} of {len(verdicts)} case(s) ({'; '.join(lines)}). "
                      + work)  # fmt: skip
    else:
        answer.append("**Was the paper right?** " + _not_the_paper(result))
    answer.append(f"Tie: values within {100 * tie:g} % of each other; mixed: one axis favours "
                  "each method by more than that.")
    figure = next((p for p in _embeddable(summary_files) if p.stem == "summary_tail_rms"), None)
    blocks: list[Block] = [Heading(2, "At a glance")]
    if figure is not None:
        blocks.append(Side([Bullets(answer)], Image(figure.relative_to(base).as_posix(),
                                                    _SUMMARY_CAPTIONS["summary_tail_rms"])))
    else:
        blocks.append(Bullets(answer))
    rows = []
    for case, f in result.findings.items():
        if f.claims:
            rows.append([f"`{case}`", *("—" if f.claims.get(k) is None else f.claims[k].verdict
                                        for k, _ in _CLAIM_COLUMNS)])  # fmt: skip
    if rows and paper is not None:
        header = ["case (Section 4.2)", "both keep z1 inside the bounds",
                  f"`{paper[0]}` tracks more precisely than `{paper[1]}`",
                  "inputs almost equal after the initial phase"]  # fmt: skip
        blocks.append(Table(header, rows))
    blocks += _false_claims(result)
    winners = _winners(result)
    blocks += winners[1:3]
    return blocks


def _false_claims(result: CompareResult) -> list[Block]:
    if not _checks_run(result):
        notes = sorted({c.note for c in result.checks.values() if c.note})
        return [Para("Claim checks of `ubf-verify check` were not run"
                     + (f": {'; '.join(notes)}" if notes else "")
                     + ". Nothing is said here about which claims hold.")]  # fmt: skip
    independent = _case_independent_rows(result)
    ids = case_independent_claims()
    # A failure the built-in expectation records for a barrier the paper does not claim it for
    # (Theorem 1 for the traditional barrier) is listed in one line; every other one in full.
    failed = [r for r in independent if r["verdict"] == "failed" and
              (r["barrier"] == "universal" or not r.get("expected"))]  # fmt: skip
    by_design = [r for r in independent if r["verdict"] == "failed" and r not in failed]
    for case in result.cases:
        c = result.checks.get(case.name)
        if c is not None and c.status == "run":
            failed += [
                {**r, "claim": f"{r['claim']} (case `{case.name}`)"}
                for r in c.results
                if r.get("id") not in ids and r["verdict"] == "failed"
            ]
    blocks: list[Block] = []
    if failed:
        blocks += [
            Para("Claims found false by `ubf-verify check` (*expected*: recorded in "
                 "`ubf-verify check --expect paper`; *no claim of the paper*: a barrier the "
                 "paper says nothing about), each with its counterexample below:"),
            Table(["claim", "barrier", "verdict"],
                  [[f"{r['id']}: {r['claim']}", r["barrier"], _verdict_cell(r)]
                   for r in failed]),
        ]  # fmt: skip
        for r in failed:
            data = r.get("counterexample_data")
            if data is None:
                data = r["counterexample"] or r["evidence"]
            blocks += [Para(f"Counterexample of `{r['id']}` ({r['barrier']}):"),
                       counterexample_table(data)]  # fmt: skip
    else:
        blocks.append(Para("No claim checked by `ubf-verify check` was found false for the "
                           "barriers compared."))  # fmt: skip
    if by_design:
        blocks.append(Para(f"As expected, the traditional barrier fails "
                           f"{_ids([r['id'] for r in by_design])}: Theorem 1 is stated for the "
                           "universal barrier (counterexamples under the case-independent "
                           "checks)."))  # fmt: skip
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
        for p in _embeddable(figures.get(case.name, [])):
            doc = stems[p.stem].__doc__ if p.stem in stems else None
            label = doc.splitlines()[0].replace("``", "`") if doc else p.stem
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
    result: CompareResult, figures: dict[str, list[Path]], summary_files: Sequence[Path],
    extra: Sequence[Block] = (),
) -> list[Block]:  # fmt: skip
    """The report as blocks: summary first, details collapsed (see the module notes).

    ``extra`` is a further section (its first block a heading), collapsed and placed before
    the settings: the certificate of Theorem 2 (:mod:`.certificate`).
    """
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
        *([Details(extra[0].text, list(extra[1:]))] if extra else []),
        *_collapsed("", _settings(result)),
    ]


def write_report(
    result: CompareResult, figures: dict[str, list[Path]], summary_files: Sequence[Path],
    extra: Sequence[Block] = (),
) -> list[Path]:  # fmt: skip
    """Write ``report.md`` and ``report.html`` into ``result.out_dir``, atomically
    (``extra``: see :func:`build_report`)."""
    blocks = build_report(result, figures, summary_files, extra)
    md = to_markdown(blocks)
    page = to_html(blocks, result.out_dir, _title(result))
    return [
        atomic_write(result.out_dir / "report.md", lambda fh: fh.write(md)),
        atomic_write(result.out_dir / "report.html", lambda fh: fh.write(page)),
    ]
