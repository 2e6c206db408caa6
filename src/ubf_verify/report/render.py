"""The one renderer of the reports: Jinja2 templates of the package (``templates/``).

Every document (``compare``'s ``report.md`` / ``report.html``, a campaign's report, the
reproduction's ``README.md``) is a list of blocks of :mod:`.document`; the templates
``document.md.j2`` and ``document.html.j2`` turn the same blocks into Markdown and into a
self-contained HTML page. The HTML environment escapes every value (autoescape); text is
marked up by the ``inline`` filter only (``code`` in backticks, ``**strong**``,
``*emphasis*``). The wording of the documents is in templates of macros too
(:func:`prose`), one file per document, so no case or method id is written in Python.
"""

from __future__ import annotations

import base64
import html
import re
from functools import cache
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup

__all__ = ["markdown_page", "html_page", "prose", "labels", "inline", "slug"]

#: MIME types of the figures the HTML page embeds.
MIME = {".png": "image/png", ".svg": "image/svg+xml"}

_CODE = re.compile(r"`([^`]+)`")
_STRONG = re.compile(r"\*\*([^*]+)\*\*")
_EM = re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])")


def inline(text: Any) -> Markup:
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
    return Markup("".join(out))


def slug(text: Any) -> str:
    """An HTML id of a heading: lower-case words joined by ``-``."""
    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-")


def _md_cell(text: Any) -> str:
    return str(text).replace("|", r"\|").replace("\n", " ")


def _attr_escape(text: Any) -> Markup:
    return Markup(html.escape(str(text)))


def _environment(autoescape: bool) -> Environment:
    env = Environment(
        loader=PackageLoader("ubf_verify.report", "templates"),
        autoescape=autoescape,
        keep_trailing_newline=True,
        undefined=StrictUndefined,
        extensions=["jinja2.ext.do"],
    )
    env.filters.update(md_cell=_md_cell, attr_escape=_attr_escape, inline=inline, slug=slug)
    return env


@cache
def _markdown_env() -> Environment:
    return _environment(autoescape=False)


@cache
def _html_env() -> Environment:
    return _environment(autoescape=True)


def markdown_page(blocks: list) -> str:
    """GitHub-flavoured Markdown of the blocks (``document.md.j2``)."""
    return _markdown_env().get_template("document.md.j2").render(document=list(blocks))


def html_page(blocks: list, base: Path, title: str, toc: list) -> str:
    """A self-contained HTML page of the blocks (``document.html.j2``).

    Parameters
    ----------
    blocks : list of Block
        The document.
    base : Path
        Folder that image paths are relative to (their bytes are embedded).
    title : str
        Page title.
    toc : list of Heading
        Headings linked from the bar under the first level-1 heading.
    """

    def embed(path: str) -> Markup:
        data = base64.b64encode((Path(base) / path).read_bytes()).decode("ascii")
        return Markup(f"data:{MIME.get(Path(path).suffix, 'image/png')};base64,{data}")

    env = _html_env().overlay()
    env.filters["embed"] = embed
    template = env.get_template("document.html.j2")
    return template.render(document=list(blocks), title=title, toc=list(toc))


_BREAK = re.compile(r"[ \t]*\n\s*")
#: Stands for a line break of a value while the template's own line breaks are joined.
_KEPT = "\x00"


def prose(document: str, name: str, /, **values: Any) -> str:
    """One piece of a document's wording: macro ``name`` of ``templates/<document>.j2``.

    A line break in the template is a space in the text (the macros are wrapped for reading);
    a line break inside a text value is kept. The text is inline-marked Markdown, escaped when
    the HTML page is rendered.
    """
    macro = getattr(_markdown_env().get_template(f"{document}.j2").module, name)
    kept = {k: v.replace("\n", _KEPT) if isinstance(v, str) else v for k, v in values.items()}
    return _BREAK.sub(" ", str(macro(**kept))).strip().replace(_KEPT, "\n")


def labels(document: str, name: str) -> Any:
    """A table of labels of a document: the top-level ``{% set name = ... %}`` of
    ``templates/<document>.j2`` (section headings, column headers)."""
    return getattr(_markdown_env().get_template(f"{document}.j2").module, name)
