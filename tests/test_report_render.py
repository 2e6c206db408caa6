"""The one renderer of the reports: templates in the package, Markdown and HTML from the same
blocks, values escaped in the HTML, and no case or method id in the templates."""

from __future__ import annotations

import re
from importlib.resources import files

from ubf_verify.case.builtin import BUILTIN_CASES
from ubf_verify.methods.registry import method_ids
from ubf_verify.report.document import (
    Bullets,
    Details,
    Heading,
    Para,
    Table,
    to_html,
    to_markdown,
)
from ubf_verify.report.render import prose

TEMPLATES = files("ubf_verify.report") / "templates"

#: Ids that are also words of the prose ("the paper", "quadratic backstepping"): only their
#: quoted or code forms would be an id written into a template.
_WORDS = {"paper", "quadratic", "unconstrained"}


def _blocks():
    return [
        Heading(1, "Title `x`"),
        Para("A <script>alert(1)</script> & **strong** `a|b`"),
        Heading(2, "Part 'one'"),
        Bullets(["first *item*", "second"]),
        Table(["h|1", "h2"], [["a", "b\nc"]]),
        Details("More <b>", [Para("inside")]),
    ]


def test_markdown_and_html_from_the_same_blocks():
    md = to_markdown(_blocks())
    assert md.startswith("# Title `x`\n\nA <script>") and md.endswith("</details>\n")
    assert "| h\\|1 | h2 |\n|---|---|\n| a | b c |" in md
    assert "<summary>More &lt;b&gt;</summary>\n\ninside\n\n</details>" in md
    page = to_html(_blocks(), TEMPLATES, "T <1>")
    assert "<title>T &lt;1&gt;</title>" in page and "<style>" in page
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt; &amp;" in page
    assert "<strong>strong</strong> <code>a|b</code>" in page
    assert "<nav><a href=\"#part-one\">Part 'one'</a></nav>" in page
    assert "<li>first <em>item</em></li>" in page
    assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>\n")


def test_prose_joins_the_template_lines_and_keeps_those_of_values():
    text = prose("compare", "tie_note", tie_pct="1")
    assert text == ("Tie: values within 1 % of each other; mixed: one axis favours each method "
                    "by more than that.")  # fmt: skip
    text = prose("certificate", "cannot_handle", method="'m'", error="first\n  second")
    assert text == "the certificate cannot handle 'm' on this case: first\n  second"


def test_templates_ship_with_the_package_and_name_no_case_or_method():
    names = {p.name for p in TEMPLATES.iterdir()}
    assert {"document.md.j2", "document.html.j2", "document.css", "compare.j2",
            "certificate.j2", "campaign.j2", "reproduce.j2"} <= names  # fmt: skip
    ids = set(method_ids()) | set(BUILTIN_CASES)
    for p in TEMPLATES.iterdir():
        text = p.read_text(encoding="utf-8")
        for i in ids:
            quoted = re.search(rf"[`'\"]{re.escape(i)}[`'\"]", text)
            word = i not in _WORDS and re.search(rf"(?<![\w-]){re.escape(i)}(?![\w-])", text)
            assert not quoted and not word, f"{p.name} names {i!r}"
