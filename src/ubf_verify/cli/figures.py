"""The figure options shared by ``reproduce`` and ``compare``: ``--format``, ``--dpi``,
``--no-titles``."""

from __future__ import annotations

from typing import Annotated

import typer

from ..report.options import FIGURE_FORMATS, FigureOptions, parse_formats

__all__ = ["DpiOption", "FormatOption", "TitlesOption", "figure_options"]

FormatOption = Annotated[
    str,
    typer.Option(
        "--format",
        help=f"Figure formats, comma-separated: {', '.join(FIGURE_FORMATS)} (PDF and SVG are "
        "vector).",
    ),
]
DpiOption = Annotated[int, typer.Option("--dpi", help="Resolution of PNG figures [dpi].")]
TitlesOption = Annotated[
    bool,
    typer.Option(
        "--titles/--no-titles",
        help="Titles on the figures (without: the captions of the report say what each is).",
    ),
]


def figure_options(formats: str, dpi: int, titles: bool) -> FigureOptions:
    """The options of the command line, validated (``UserInputError`` names what is wrong)."""
    return FigureOptions(formats=parse_formats(formats), dpi=dpi, titles=titles)
