"""``report.md`` and a self-contained ``report.html`` from one document structure.

The report answers first: a one-screen summary (the verdict on each claim of the paper, the
winning method per metric and why, the claims found false with their counterexample, one
figure), then the case-independent check results once, then the details in collapsible
sections. It is built as a list of blocks (:class:`Heading`, :class:`Para`, :class:`Bullets`,
:class:`Table`, :class:`Image`, :class:`Details`); :func:`to_markdown` and
:func:`to_html` render the same blocks through the templates of :mod:`.render`, so both
files hold the same tables and text. The HTML embeds every figure as a base64 PNG and needs
no network. Inline text may carry ``code`` in backticks, ``**strong**`` and ``*emphasis*``;
nothing else is interpreted.

All numbers come from :class:`ubf_verify.results.CompareResult` (metrics,
analyses, findings, check verdicts); this module chooses what to say about them, and the
wording is in ``templates/compare.j2``. Case and method ids are values of the result.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from ..analysis import PAPER_PAIR, WINNER_METRICS
from ..files import atomic_write
from ..results import CheckReport, CompareResult, Contrast, Winner
from ..simulation.metrics import library_versions
from .figures import FIGURES
from .render import html_page, labels, markdown_page, prose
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
    "metrics_table",
    "case_independent_claims",
    "build_report",
    "to_markdown",
    "to_html",
    "write_report",
]


@dataclass
class Heading:
    kind: ClassVar[str] = "heading"
    level: int
    text: str


@dataclass
class Para:
    kind: ClassVar[str] = "para"
    text: str


@dataclass
class Bullets:
    kind: ClassVar[str] = "bullets"
    items: list[str]


@dataclass
class Table:
    kind: ClassVar[str] = "table"
    header: list[str]
    rows: list[list[str]]


@dataclass
class Image:
    kind: ClassVar[str] = "image"
    path: str  #: relative to the report's folder
    caption: str
    small: bool = False  #: a thumbnail-sized figure (the summary's)
    alt: str | None = None  #: the image's alternative text (default: the caption)


@dataclass
class Side:
    """Blocks beside a figure (HTML: text left, figure right; Markdown: one after the other)."""

    kind: ClassVar[str] = "side"
    blocks: list  #: of Block
    image: Image


@dataclass
class Details:
    """A collapsible section: ``summary`` always shown, ``blocks`` on request."""

    kind: ClassVar[str] = "details"
    summary: str
    blocks: list  #: of Block


Block = Heading | Para | Bullets | Table | Image | Side | Details

#: Figure formats the HTML page can embed, in order of preference.
_EMBEDDABLE = (".png", ".svg")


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
# Rendering (the templates of :mod:`.render`)


def to_markdown(blocks: Sequence[Block]) -> str:
    """GitHub-flavoured Markdown of the blocks (a :class:`Details` as ``<details>``)."""
    return markdown_page(list(blocks))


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
    return html_page(list(blocks), base, title, toc)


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
    return _text("constraint_state", violated=m["violated"], axis=m["axis_violation"],
                 t=_f(m["t_violation"], 4),
                 bounded=not all(v is None for v in m["min_normalized_margin"]))  # fmt: skip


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


def _text(macro: str, /, **values: Any) -> str:
    """A piece of the report's wording (``templates/compare.j2``)."""
    return prose("compare", macro, **values)


def _heading(section: str) -> str:
    """A section's heading (``headings`` of ``templates/compare.j2``)."""
    return labels("compare", "headings")[section]


def _columns(table: str) -> list[str]:
    """A table's column headers (``columns`` of ``templates/compare.j2``)."""
    return list(labels("compare", "columns")[table])


def _table_section(level: int, section: str, text: str, rows: list[list[str]]) -> list[Block]:
    """A section of a heading, one paragraph ``text`` and the table of ``rows`` under the
    section's own column headers."""
    return [Heading(level, _heading(section)), Para(text), Table(_columns(section), rows)]


def _title(result: CompareResult) -> str:
    ids = [s.id for s in result.methods]
    what = ", ".join(ids) if len(ids) <= 5 else f"{len(ids)} methods"
    return _text("title", what=what)


def _intro(result: CompareResult) -> list[Block]:
    names = _ids([c.name for c in result.cases])
    horizons = sorted({m["t_final"] for m in result.runs})
    kinds = {c.kind for f in result.findings.values() for c in f.contrasts}
    paper = _paper_pair(result)
    text = [_text("intro", cases=names, methods=_ids([s.id for s in result.methods]),
                  horizons=", ".join(f"{h:g}" for h in horizons))]  # fmt: skip
    if paper is not None:
        text.append(_text("intro_paper", a=paper[0], b=paper[1]))
    for kind in ("barrier", "observer"):
        if kind not in kinds:
            text.append(_text("intro_unmeasured", kind=kind))
    text.append(_text("intro_files"))
    return [
        Heading(1, _title(result)),
        Para(" ".join(text)),
        Heading(2, _heading("methods")),
        Table(
            _columns("methods"),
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
    text = _text("headline", tails=", ".join(f"{t:g}" for t in tails))
    return _table_section(2, "headline", text, rows)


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
        Heading(3, _heading("winners")),
        Para(_text("winners", tie_pct=f"{100 * result.settings.tie:g}")),
        Table(header, rows),
        *_closest(result),
    ]


def _closest(result: CompareResult) -> list[Block]:
    items = []
    for case, f in result.findings.items():
        c = f.closest_approach
        if c.best is not None:
            items.append(_text("closest", case=case, best=_f(c.best),
                               methods=" = ".join(f"`{m}`" for m in c.methods)))  # fmt: skip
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
            items.append(_text("inside_na", case=case))
        else:
            items.append(_text("inside", case=case, verdict=c.verdict, a=a, b=b,
                               crossed=_ids(e["crossed"]) if e["crossed"] else "",
                               Ea=_f(e["max_abs_E"][a]), Eb=_f(e["max_abs_E"][b])))  # fmt: skip
    c = claims.get("pbf_more_precise")
    if c:
        ratio = c.evidence.get("ratio")
        items.append(_text("more_precise", case=case, verdict=c.verdict, a=a, b=b,
                           ratio=_axes3(ratio), below=f"{1 - result.settings.tie:g}"))
        share = effects.observer_share
        if share["observer_first"] is not None and share["barrier_first"] is not None:
            both = (share["observer_first"], share["barrier_first"])
            verdict = (
                "supported" if min(both) > 0.5 else "not supported" if max(both) < 0.5 else "mixed"
            )
            rest = ("observer alone" if min(both) > 1.0 else "observer worse"
                    if max(both) < 0.0 else "barrier")  # fmt: skip
            r = effects.ratios
            mid_o, mid_b = r["observer_traditional"].a, r["barrier_without_observer"].a
            items.append(_text("attribution", case=case, verdict=verdict, a=a, b=b,
                               first=_pct(both[0]), second=_pct(both[1]), mid_o=mid_o,
                               mid_b=mid_b, rest=rest))  # fmt: skip
        else:
            items.append(_text("attribution_unknown", case=case, a=a, b=b))
    c = claims.get("inputs_almost_equal")
    if c:
        e = c.evidence
        items.append(_text("inputs_equal", case=case, verdict=c.verdict, a=a, b=b,
                           window=_f(e["window"]), after=_axes3(e["rel_rms_after"]),
                           threshold=_f(e["threshold"]),
                           initial=_axes3(e["rel_rms_initial"])))  # fmt: skip
    return items


def _not_the_paper(result: CompareResult) -> str:
    a, b = (mid.upper() for mid in PAPER_PAIR)  # the paper's names of its two runs
    return _text("not_the_paper", methods=_ids([s.id for s in result.methods]), a=a, b=b)


def _claims(result: CompareResult) -> list[Block]:
    items = []
    for case in result.findings:
        items += _claim_items(result, case)
    s = result.settings
    heading = Heading(3, _heading("claims"))
    if not items:
        return [heading, Para(_not_the_paper(result))]
    return [
        heading,
        Para(_text("claims", almost_equal=f"{s.almost_equal:g}")),
        Bullets(items),
    ]


def _better_text(c: Contrast) -> str:
    return _text("better", better=c.better, tie_pct=f"{100 * c.tie:g}")


def _effects(result: CompareResult) -> list[Block]:
    rows = []
    for case, f in result.findings.items():
        for c in f.contrasts:
            rows.append([f"`{case}`", c.kind, f"`{c.a}` / `{c.b}`", c.isolates, _f(c.gmean),
                         _axes3(c.per_axis), _better_text(c)])  # fmt: skip
    if not rows:
        return [Heading(3, _heading("effects")), Para(_text("no_effects"))]
    items = []
    for case, f in result.findings.items():
        e = f.effects
        r = e.ratios
        if e.dominant is not None:
            items.append(_text("dominant", case=case, effect=e.dominant,
                               observer=_f(e.magnitude["observer"]),
                               barrier=_f(e.magnitude["barrier"]),
                               ratios="; ".join(f"`{x.a}` / `{x.b}` {_f(x.gmean)}"
                                                for x in r.values())))  # fmt: skip
    text = _text("effects", tie_pct=f"{100 * result.settings.tie:g}")
    return [
        *_table_section(3, "effects", text, rows),
        *([Para(_text("effects_factor")), Bullets(items)] if items else []),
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
    text = _text("inputs", windows=", ".join(f"{w:g}" for w in window))
    return _table_section(3, "inputs", text, rows)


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
        _columns("terms"),
        rows,
    )


def _remark6(result: CompareResult, figures: dict[str, list[Path]], base: Path) -> list[Block]:
    sym = [n for n, a in result.analyses.items() if a.bounds == "symmetric, time-varying"]
    free = [n for n, a in result.analyses.items() if not a.bounded]
    heading = Heading(2, _heading("remark6"))
    if not sym and not free:
        return [heading, Para(_text("remark6_none"))]
    blocks: list[Block] = [
        heading,
        Para(_text("remark6")),
        _terms_table(result, sym + free),
    ]
    look = _runs_by(result)
    items = []
    for case in sym:
        f = result.findings[case]
        kept = [mid for (c, mid), m in look.items() if c == case and not m["violated"]]
        crossed = [mid for (c, mid), m in look.items() if c == case and m["violated"]]
        barrier = [x for x in f.contrasts if x.kind == "barrier"]
        margins = ", ".join(f"`{mid}` {_f(_smallest(m.get('min_normalized_margin_tail') or []))}"
                            for (c, mid), m in look.items() if c == case)  # fmt: skip
        items.append(_text("symmetric_time_varying", case=case, kept=_ids(kept),
                           crossed=_ids(crossed), margins=margins,
                           ratios=[{"a": x.a, "b": x.b, "gmean": _f(x.gmean)}
                                   for x in barrier]))  # fmt: skip
    for case in free:
        d = result.findings[case].degeneracy
        for mid, t in d.terms.items():
            items.append(_text("unbounded_terms", case=case, method=mid,
                               upsilon=_axes3(t.max_abs_Upsilon_minus_z1),
                               v1_quadratic=_f(t.max_abs_V1_minus_quadratic),
                               v1=_f(t.max_abs_V1),
                               became=_text("became", kind=d.became.get(mid, "other"))))
        for p in result.analyses[case].pairs:
            if p.kind == "barrier":
                items.append(_text("unbounded_pair", case=case, a=p.a, b=p.b,
                                   isolates=p.isolates, tau=_axes3(p.max_abs_tau_diff),
                                   eta=_axes3(p.max_abs_eta_diff)))  # fmt: skip
    blocks.append(Bullets(items))
    for case in sym + free:
        path = next((p for p in _embeddable(figures.get(case, [])) if p.stem == "fig2_errors"),
                    None)  # fmt: skip
        if path is not None:
            blocks.append(Image(path.relative_to(base).as_posix(),
                                _text("errors_caption", case=case)))  # fmt: skip
    for case in free:
        for p in sorted((base / "figures").glob(f"degenerate_{case}.*")):
            if p.suffix in _EMBEDDABLE:
                blocks.append(Image(p.relative_to(base).as_posix(),
                                    _text("degenerate_caption", case=case)))  # fmt: skip
                break
    return blocks


#: The summary figures the report shows, in order (their captions are in the template).
_SUMMARY_STEMS = ("summary_tail_rms", "summary_margin", "summary_effort", "summary_effects")


def _summary(summary_files: Sequence[Path], base: Path) -> list[Block]:
    blocks: list[Block] = [Heading(2, _heading("summary"))]
    shown = _embeddable(summary_files)
    for p in shown:
        if p.stem in _SUMMARY_STEMS:
            blocks.append(Image(p.relative_to(base).as_posix(),
                                _text("summary_caption", stem=p.stem)))  # fmt: skip
    if not any(p.stem == "summary_effects" for p in shown):
        blocks.append(Para(_text("no_effects_figure")))
    return blocks


def case_independent_claims() -> tuple[str, ...]:
    """Claims of ``ubf-verify check`` whose verdict does not depend on the case: every
    registered claim that does not simulate the loop (not in ``SLOW_CLAIMS``), and those that
    simulate fixed cases of their own (``FIXED_CASE_CLAIMS``: the traditional barrier on
    symmetric bounds and without bounds); reported once, not per case."""
    from ..checks import CLAIMS, FIXED_CASE_CLAIMS, SLOW_CLAIMS

    return tuple(c for c in CLAIMS if c not in SLOW_CLAIMS or c in FIXED_CASE_CLAIMS)


def _verdict_cell(r: dict) -> str:
    mark = ""
    if r["verdict"] == "failed":
        if r.get("expected"):
            mark = "expected"
        elif r.get("claimed_by_paper") is False:
            mark = "unclaimed"
    return _text("verdict", verdict=r["verdict"], mark=mark)


def _check_rows(rows: Sequence[dict]) -> Table:
    return Table(
        _columns("checks"),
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
    note = _text("expected_note") if any(r.get("expected") for r in rows) else ""
    return [
        Heading(2, _heading("case_independent")),
        Para(_text("case_independent", refs=refs, note=note) + ("" if note else " ")),
        _check_rows(rows),
    ]  # fmt: skip


def _checks(result: CompareResult, case: str) -> list[Block]:
    c = result.checks.get(case, CheckReport("not run"))
    if c.status != "run" or not c.results:
        note = c.note or "no results"
        return [Para(_text("checks_not_run", status=c.status, note=note))]
    independent = case_independent_claims()
    rows = [r for r in c.results if r.get("id") not in independent]
    return [
        Para(_text("checks_per_case")),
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


def metrics_table(runs: Sequence[Mapping[str, Any]], run_labels: Sequence[str]) -> Table:
    """The per-run metrics as a table: one row per :data:`~ubf_verify.report.tables.METRIC_ROWS`
    entry (name, unit), one column per run (its :meth:`Trajectory.metrics` dict)."""
    rows = [[name, unit, *(fmt(m.get(key)) for m in runs)] for name, key, unit in METRIC_ROWS]
    return Table(["metric", "unit", *run_labels], rows)


def counterexample_table(data: Any) -> Table:
    """A counterexample as a short table: one row per sub-case (``where``), its values as
    ``name = value`` with numbers to 4 significant digits (not the raw JSON)."""
    if not isinstance(data, dict):
        return Table(_columns("counterexample"), [["—", _value_text(data)]])
    def values(pairs: list[tuple[str, Any]]) -> str:
        text = ", ".join(f"{n} = {_value_text(x)}" for n, x in pairs[:_CX_VALUES])
        more = len(pairs) - _CX_VALUES
        return text + (_text("more_values", n=more) if more > 0 else "")

    rows = []
    flat = [(k, v) for k, v in data.items() if not isinstance(v, dict)]
    if flat:
        rows.append(["—", values(flat)])
    for k, v in data.items():
        if isinstance(v, dict):
            rows.append([str(k), values(_leaves(v))])
    return Table(_columns("counterexample"), rows)


#: Values per row of a counterexample table; the rest are in ``findings.json``.
_CX_VALUES = 8


def _counterexample_line(r: dict) -> str:
    """A check's counterexample in one cell: ``where: name = value, ...`` per sub-case."""
    data = r.get("counterexample_data")
    if data is None:
        return r.get("counterexample") or "—"
    return "; ".join(v if w == "—" else f"{w}: {v}" for w, v in counterexample_table(data).rows)


#: The paper's claims of Section 4.2 in the summary's table, by their key in the findings.
_CLAIM_KEYS = ("inside_bounds", "pbf_more_precise", "inputs_almost_equal")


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
    return _text("ranking", case=case, best=head, rest=tail)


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
                who = _text("better_word", better=c.better)
                where = f" in `{case}`" if len(result.findings) > 1 else ""
                cells.append(f"{_f(c.gmean)}{where} ({who})")
            lines.append(f"`{a}` / `{b}` = " + "; ".join(cells))
            continue
        g = [c.gmean for _, c in rows if c.gmean is not None]
        who = [c.better for _, c in rows]
        counts = ", ".join(f"{_text('better_word', better=w)} in {who.count(w)}"
                           for w in dict.fromkeys(who))  # fmt: skip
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
            more = _text("best_in_each", n=len(cases), counts=", ".join(
                f"{b} in {best.count(b)}" for b in dict.fromkeys(best)))  # fmt: skip
        answer.append(_text("smallest_tail", ranks="; ".join(ranks) + more))
    for kind in ("barrier", "observer"):
        lines = _effect_lines(result, kind)
        if lines:
            answer.append(_text("effect", kind=kind, lines=". ".join(lines)))
        else:
            answer.append(_text("effect_unmeasured", kind=kind))
    paper = _paper_pair(result)
    if paper is not None:
        a, b = paper
        verdicts = [f.claims["pbf_more_precise"].verdict for f in result.findings.values()
                    if "pbf_more_precise" in f.claims]  # fmt: skip
        counts = ", ".join(f"{v} in {verdicts.count(v)}" for v in dict.fromkeys(verdicts))
        lines = _effect_lines(result, "paper")
        dominant = [f.effects.dominant for f in result.findings.values()
                    if f.effects.dominant is not None]  # fmt: skip
        work = _text("work_unknown")
        if dominant:
            name, first = next((c, f) for c, f in result.findings.items()
                               if f.effects.dominant is not None)  # fmt: skip
            r = first.effects.ratios
            obs, bar = r["observer_universal"], r["barrier_with_observer"]
            shares = ", the ".join(_text("work_share", effect=d, n=dominant.count(d))
                                   for d in dict.fromkeys(dominant))  # fmt: skip
            work = _text("work", shares=shares, n=len(dominant), case=name, obs_a=obs.a,
                         obs_b=obs.b, obs=_f(obs.gmean), bar_a=bar.a, bar_b=bar.b,
                         bar=_f(bar.gmean))  # fmt: skip
        answer.append(_text("paper_right", a=a, b=b, counts=counts, n=len(verdicts),
                            lines="; ".join(lines), work=work))  # fmt: skip
    else:
        answer.append(_text("paper_unknown", text=_not_the_paper(result)))
    answer.append(_text("tie_note", tie_pct=f"{100 * tie:g}"))
    figure = next((p for p in _embeddable(summary_files) if p.stem == "summary_tail_rms"), None)
    blocks: list[Block] = [Heading(2, _heading("glance"))]
    if figure is not None:
        blocks.append(Side([Bullets(answer)], Image(figure.relative_to(base).as_posix(),
                                                    _text("summary_caption",
                                                          stem="summary_tail_rms"))))
    else:
        blocks.append(Bullets(answer))
    rows = []
    for case, f in result.findings.items():
        if f.claims:
            rows.append([f"`{case}`", *("—" if f.claims.get(k) is None else f.claims[k].verdict
                                        for k in _CLAIM_KEYS)])  # fmt: skip
    if rows and paper is not None:
        first, second, third = labels("compare", "claim_columns")
        header = [first, second, _text("pair_column", a=paper[0], b=paper[1]), third]
        blocks.append(Table(header, rows))
    blocks += _false_claims(result)
    winners = _winners(result)
    blocks += winners[1:3]
    return blocks


def _false_claims(result: CompareResult) -> list[Block]:
    if not _checks_run(result):
        notes = sorted({c.note for c in result.checks.values() if c.note})
        return [Para(_text("claims_not_run", notes="; ".join(notes)))]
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
            Para(_text("false_claims")),
            Table(_columns("false_claims"),
                  [[f"{r['id']}: {r['claim']}", r["barrier"], _verdict_cell(r)]
                   for r in failed]),
        ]  # fmt: skip
        for r in failed:
            data = r.get("counterexample_data")
            if data is None:
                data = r["counterexample"] or r["evidence"]
            blocks += [Para(_text("counterexample_of", claim=r["id"], barrier=r["barrier"])),
                       counterexample_table(data)]  # fmt: skip
    else:
        blocks.append(Para(_text("none_false")))
    if by_design:
        blocks.append(Para(_text("by_design", claims=_ids([r["id"] for r in by_design]))))
    return blocks


def _per_case(result: CompareResult, figures: dict[str, list[Path]], base: Path) -> list[Block]:
    blocks: list[Block] = [Heading(2, _heading("cases"))]
    look = _runs_by(result)
    for case in result.cases:
        runs = [look[(case.name, s.id)] for s in result.methods if (case.name, s.id) in look]
        blocks += [
            Heading(3, f"{case.name}: {case.title}"),
            Para(_text("case_bounds", source=case.source,
                       lower=", ".join(f"`{x}`" for x in case.lower.texts),
                       upper=", ".join(f"`{x}`" for x in case.upper.texts))),
            Para(_text("per_axis_note")),
            metrics_table(runs, [f"`{m['method_id']}`" for m in runs]),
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
        items.append(_text("settings_case", case=case.name, t_final=f"{ms[0]['t_final']:g}",
                           dt=f"{ms[0]['dt']:g}", tail_start=f"{ms[0]['tail_start']:g}",
                           method=s["method"], rtol=f"{s['rtol']:g}", atol=f"{s['atol']:g}",
                           max_step=f"{s['max_step']:g}", H1=[float(v) for v in g.H1],
                           H2=[float(v) for v in g.H2], kappa1=f"{g.kappa1:g}",
                           beta=f"{g.beta:g}"))  # fmt: skip
    st = result.settings
    items += [
        _text("settings_simulator", simulator=result.simulator),
        _text("settings_analysis", window=st.initial_window, almost_equal=f"{st.almost_equal:g}",
              tie=f"{st.tie:g}"),
        _text("settings_libraries", versions=library_versions()),
    ]
    return [Heading(2, _heading("settings")), Bullets(items)]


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
        Para(_text("lead", cases=names, horizons=horizons,
                   methods=", ".join(f"`{s.id}`" for s in result.methods))),  # fmt: skip
        *_glance(result, summary_files, base),
        *_case_independent(result),
        Heading(2, _heading("details")),
        Details(_heading("how"), intro[1:]),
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
