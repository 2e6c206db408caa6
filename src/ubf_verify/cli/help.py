"""Help pages that fit an 80-column terminal: one column of option names, one of help.

Typer's Rich help lays an option out over six columns (required mark, long name, short name,
negative long, negative short, type) beside its help, and lets Rich squeeze all seven into
the terminal: at 80 columns it cuts names with an ellipsis (``--fail-on-viola…``), breaks
metavars in the middle (``<reference|fuse`` / ``d|batch>``) and shows ``<bool>`` for every
flag. This module replaces that one table with two columns: the names and the value type,
never wrapped (``--observer/--no-observer``, ``--backend <reference|fused|batch>``), and the
help, wrapped, with a number range or a default appended to it. Flags take no value, so
they show none. The rest of the page (usage, panels, markup) is Typer's.
"""

from __future__ import annotations

from typing import Any

__all__ = ["install", "option_label"]


def option_label(param: Any, ctx: Any) -> str:
    """The left column of an option's row: its names and, unless a flag, its value type."""
    if getattr(param, "param_type_name", "") == "argument":
        label = getattr(param, "display_name_raw", None) or param.human_readable_name
        return label
    names = sorted(param.opts, key=lambda s: (s.startswith("--"), s))  # -h before --help
    label = ", ".join(names)
    if param.secondary_opts:
        label += "/" + ", ".join(param.secondary_opts)
    if not getattr(param, "is_flag", False) and not getattr(param, "count", False):
        kind = param.display_type_rich(ctx=ctx)
        if kind:
            label += f" {kind}"
    return label


def install() -> None:
    """Replace Typer's options table by the two-column one (idempotent; a Typer without
    the hook keeps its own layout)."""
    from typer import rich_utils

    if getattr(rich_utils, "_ubf_two_columns", False):
        return
    if not all(hasattr(rich_utils, n) for n in ("_print_options_panel", "_get_parameter_help")):
        return
    original = rich_utils._print_options_panel

    def print_options_panel(*, name, params, ctx, markup_mode, console, **extra) -> None:
        from rich import box
        from rich.padding import Padding
        from rich.panel import Panel
        from rich.table import Table
        from rich.text import Text

        try:
            rows = []
            for param in params:
                label = Text(option_label(param, ctx), style=rich_utils.STYLE_OPTION)
                if param.required:
                    label = Text.assemble(
                        (rich_utils.REQUIRED_SHORT_STRING + " ", rich_utils.STYLE_REQUIRED_SHORT),
                        label,
                    )
                text = rich_utils._get_parameter_help(param=param, ctx=ctx,
                                                      markup_mode=markup_mode)  # fmt: skip
                numbers = param._get_number_range_help_str() if hasattr(
                    param, "_get_number_range_help_str") else None  # fmt: skip
                if numbers:
                    text.renderables.append(Text(f"[{numbers}]", style="dim"))
                rows.append((label, text))
        except (AttributeError, TypeError):  # a Typer whose internals differ: its own layout
            return original(name=name, params=params, ctx=ctx, markup_mode=markup_mode,
                            console=console, **extra)  # fmt: skip
        if not rows:
            return None
        width = console.width - 4  # the panel's border and padding
        left = max(len(label.plain) for label, _ in rows)
        table = Table(show_header=False, expand=True, box=None, pad_edge=False, padding=(0, 1))
        if left <= width // 2:
            table.add_column(no_wrap=True, width=left)
            table.add_column(ratio=1, overflow="fold")
            for label, text in rows:
                table.add_row(label, text)
        else:  # names too long for a column: each on its own line, the help below it
            table.add_column(ratio=1, overflow="fold")
            for label, text in rows:
                table.add_row(label)
                table.add_row(Padding(text, (0, 0, 0, 4)))
        console.print(Panel(table, border_style=rich_utils.STYLE_OPTIONS_PANEL_BORDER,
                            title=name, title_align=rich_utils.ALIGN_OPTIONS_PANEL,
                            box=box.ROUNDED))  # fmt: skip
        return None

    rich_utils._print_options_panel = print_options_panel
    rich_utils._ubf_two_columns = True
