"""How figures are written: formats, resolution, titles (no matplotlib here).

The command line validates these before any work, so this module imports nothing heavy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import UserInputError

__all__ = ["FIGURE_FORMATS", "FigureOptions", "parse_formats"]

#: Formats a figure can be written in.
FIGURE_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")


@dataclass(frozen=True)
class FigureOptions:
    """How figures are written.

    Attributes
    ----------
    formats : tuple of str
        Any of :data:`FIGURE_FORMATS`, each figure written once per format. PDF and SVG are
        vector (``dpi`` only sets their nominal size in points: nothing in them is raster).
    dpi : int
        Resolution of PNG files [dots per inch], 30 to 1200.
    titles : bool
        Whether a figure carries its title (``Fig. N ...``, the case); without, the captions
        of the report or README say what it is.
    """

    formats: tuple[str, ...] = ("png",)
    dpi: int = 130
    titles: bool = True

    def __post_init__(self) -> None:
        bad = [f for f in self.formats if f not in FIGURE_FORMATS]
        if bad or not self.formats:
            raise UserInputError(
                f"figure format {', '.join(bad) or '(none)'!s} is not one of "
                f"{', '.join(FIGURE_FORMATS)}; give one or more, separated by commas"
            )
        if not 30 <= int(self.dpi) <= 1200:
            raise UserInputError(f"--dpi must be an integer in [30, 1200], got {self.dpi}")


def parse_formats(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"png,pdf"`` (or a list of such strings) as a tuple of formats, repeats dropped.

    Raises
    ------
    UserInputError
        For a format not in :data:`FIGURE_FORMATS` or none at all.
    """
    items = [text] if isinstance(text, str) else list(text)
    out = tuple(dict.fromkeys(
        p.strip().lower().lstrip(".") for item in items for p in item.split(",") if p.strip()
    ))  # fmt: skip
    FigureOptions(formats=out)  # validates
    return out
