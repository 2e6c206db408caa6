"""``ubf-verify bench``: timings of the simulators against a hand-fused SciPy baseline."""

from __future__ import annotations

import json
import os
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from ..bench import ROW_GROUPS, BenchOptions, BenchRow, count_ticks, run_bench
from ..files import to_jsonable
from .common import fail, user_errors


def _table(rows: list[BenchRow], opts: BenchOptions) -> Table:
    table = Table(
        title=(
            f"ubf-verify bench: case {opts.case}, t_final {opts.t_final:g} s, "
            f"medians of {opts.repeats} alternating runs, {os.cpu_count()} CPU(s)"
        )
    )
    for col in ("measurement", "against", "ratio", "times [s]", "difference", "notes"):
        table.add_column(col, overflow="fold")
    for r in rows:
        ratio = "-" if r.ratio is None else f"{r.ratio:.3g}x"
        times = ", ".join(f"{k} {v:.3g}" for k, v in r.times.items())
        diff = "-" if r.difference is None else f"{r.difference:.2e} ({r.difference_label})"
        table.add_row(r.numerator, r.denominator, ratio, times, diff, r.note)
    return table


def bench(
    repeats: Annotated[
        int, typer.Option(min=1, max=100, help="Alternating repeats per timing.")
    ] = 5,
    t_final: Annotated[float, typer.Option(help="Horizon [s].")] = 300.0,
    n_batch: Annotated[
        int, typer.Option(min=1, max=100_000, help="Members of the timed ensemble.")
    ] = 1024,
    n_serial: Annotated[
        int,
        typer.Option(
            min=1, max=10_000, help="Members also run serially (time scaled to n-batch)."
        ),
    ] = 16,
    n_memory: Annotated[
        int, typer.Option(min=1, max=100_000, help="Members of the memory batch.")
    ] = 4096,
    case: Annotated[str, typer.Option(help="Case name or TOML file.")] = "paper",
    quick: Annotated[
        bool,
        typer.Option(
            "--quick", help="Short smoke run (1 repeat, tiny batches, 2 s, compare without checks)."
        ),
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the rows as JSON.")] = False,
    only: Annotated[
        str | None,
        typer.Option(
            "--rows", help="Only these groups of rows, comma-separated: " + ", ".join(ROW_GROUPS)
            + " (default all; with --quick the smoke set)."),
    ] = None,
) -> None:
    """Time the interconnected, fast and batched simulators against a SciPy baseline."""
    if quick:
        opts = BenchOptions(case=case, repeats=1, t_final=2.0, n_batch=4, n_serial=2,
                            n_memory=8, compare_t_final=1.0, compare_checks=False,
                            quick=True)  # fmt: skip
    else:
        opts = BenchOptions(case=case, repeats=repeats, t_final=t_final, n_batch=n_batch,
                            n_serial=n_serial, n_memory=n_memory)  # fmt: skip
    chosen = None
    if only is not None:
        chosen = tuple(dict.fromkeys(v.strip() for v in only.split(",") if v.strip()))
        bad = [v for v in chosen if v not in ROW_GROUPS]
        if bad or not chosen:
            raise fail(f"--rows: unknown group {', '.join(map(repr, bad)) or 'none given'}; "
                       f"allowed: {', '.join(ROW_GROUPS)}")  # fmt: skip
    console = Console(stderr=True)
    with user_errors():
        with Progress(
            TextColumn("[progress.description]{task.description}"), BarColumn(),
            TimeElapsedColumn(), console=console, transient=True, disable=as_json,
        ) as progress:  # fmt: skip
            task = progress.add_task("bench", total=count_ticks(opts))

            def tick(message: str) -> None:
                progress.update(task, advance=1, description=message)

            # The smoke run leaves out the two child-process rows (a cold compile, a full
            # reproduction) and the certify rows, which take minutes.
            smoke = ("single", "batch", "memory", "compare", "campaign")
            rows = run_bench(opts, tick, chosen or (smoke if quick else None))
    if as_json:
        typer.echo(json.dumps(to_jsonable([r.as_dict() for r in rows]), indent=2))
        return
    Console(width=160).print(_table(rows, opts))
