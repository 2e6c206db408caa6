"""``ubf-verify check``: verify the paper's claims and print a table of verdicts."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from ..checks import CLAIMS, run_checks
from ..simulation.settings import DEFAULT_TIME_LIMIT
from .common import TimeLimitOption, user_errors

__all__ = ["check", "terminal_width", "verdict_table"]

#: Width of the table when standard output is not a terminal and COLUMNS is unset.
PIPE_WIDTH = 160


def terminal_width() -> int:
    """Columns of the terminal (``COLUMNS`` first), :data:`PIPE_WIDTH` for a pipe or file."""
    import shutil

    return max(40, shutil.get_terminal_size((PIPE_WIDTH, 24)).columns)


def verdict_table(results, title: str, width: int, colour: bool = False) -> str:
    """The verdicts as a table of at most ``width`` columns, every cell wrapped, none cut.

    The evidence is printed whole (an inconclusive verdict's reason is never shortened);
    the worst case is a short summary of the counterexample (the whole one is in ``--json``).
    ``colour``: ANSI colours for the failed and inconclusive verdicts (a terminal).
    """
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, expand=True, show_lines=True)
    table.add_column("claim", overflow="fold", ratio=2, min_width=12)
    table.add_column("reference", overflow="fold", width=14)
    table.add_column("verdict", no_wrap=True, width=12)
    table.add_column("evidence", overflow="fold", ratio=4, min_width=16)
    table.add_column("worst case", overflow="fold", ratio=3, min_width=12)
    colours = {"failed": "red", "inconclusive": "yellow"}
    for r in results:
        verdict = r.verdict
        if verdict in colours:
            verdict = f"[{colours[verdict]}]{verdict}[/]"
        table.add_row(f"{r.claim_id}:\n{r.claim}", r.reference, verdict,
                      r.evidence_summary(width=None), r.worst_summary())  # fmt: skip
    buffer = io.StringIO()
    console = Console(width=width, file=buffer, force_terminal=colour, highlight=False,
                      color_system="standard" if colour else None)  # fmt: skip
    console.print(table)
    return buffer.getvalue()


def check(
    case: Annotated[
        str, typer.Option(help="Built-in case name or case TOML file (trajectory claims).")
    ] = "paper",
    barrier: Annotated[
        str,
        typer.Option(
            help="Barrier whose claims are checked: a built-in barrier (universal, "
            "traditional, quadratic, tangent), a built-in method id (pbf, tbf-obs, ...) or a "
            "method file (.toml); the trajectory claims use its controller."
        ),
    ] = "universal",
    claims: Annotated[
        list[str] | None,
        typer.Option(
            "--claims",
            help="Claim id(s), repeatable or comma-separated; default all: " + ", ".join(CLAIMS),
        ),
    ] = None,
    examples: Annotated[int, typer.Option(help="Examples per search.")] = 200,
    runs: Annotated[
        int | None,
        typer.Option(help="Runs of each trajectory claim (case's own and drawn); default 100."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed; results are deterministic for a seed.")] = 0,
    t_final: Annotated[
        float | None,
        typer.Option(help="Horizon of the trajectory claims [s]; default the case's horizon."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    time_limit: TimeLimitOption = DEFAULT_TIME_LIMIT,
    expect: Annotated[
        str | None,
        typer.Option(
            "--expect",
            help="Expected verdicts: a TOML or JSON file (claim id = verdict or list of "
            "verdicts) or a built-in name ('paper'). Exit 0 when every verdict is as "
            "expected, 1 otherwise; an unlisted claim is expected not to fail.",
        ),
    ] = None,
    write_expect: Annotated[
        Path | None,
        typer.Option("--write-expect", help="Record the verdicts of this run (.toml or .json)."),
    ] = None,
) -> None:
    """Check the paper's claims (Theorems 1-2, Remarks 2-3, Eqs. (15), (22), (35)).

    For any barrier (--barrier: a built-in name, method id or method file), with the barrier
    property itself (claim 'barrier').

    Exit code 0 when no claim failed (with --expect: every verdict as expected), 1 when a
    claim failed (with --expect: a verdict not as expected), 2 for bad input.
    """
    from ..checks import resolve_subject
    from ..checks.expectations import (
        check_expectation_path,
        compare_verdicts,
        load_expectation,
        write_expectation,
    )

    with user_errors(time_limit):
        subject = resolve_subject(barrier)
        expected = None if expect is None else load_expectation(expect, subject.name)
        if write_expect is not None:
            check_expectation_path(write_expect)
        results = run_checks(
            case=case, barrier=subject, claims=claims, examples=examples, seed=seed,
            t_final=t_final, runs=runs, progress=lambda m: typer.echo(m, err=True),
        )  # fmt: skip
        if write_expect is not None:
            header = (f"ubf-verify check --case {case} --barrier {barrier} "
                      f"--examples {examples} --seed {seed}"
                      + ("" if t_final is None else f" --t-final {t_final:g}")
                      + ("" if runs is None else f" --runs {runs}"))  # fmt: skip
            write_expectation(write_expect, results, header=f"verdicts of {header}")
    mismatches = None if expected is None else compare_verdicts(results, expected)
    if as_json:
        rows = [r.as_dict() for r in results]
        if mismatches is not None:
            bad = {m.claim_id for m in mismatches}
            for row in rows:
                row["expected"] = list(expected.get(row["id"], ())) or None
                row["as_expected"] = row["id"] not in bad
        typer.echo(json.dumps(rows, indent=2, allow_nan=False))
    else:
        title = f"ubf-verify check: {subject.name} barrier ({subject.method_id}), case {case}, " \
                f"seed {seed}"  # fmt: skip
        colour = sys.stdout.isatty()
        typer.echo(verdict_table(results, title, terminal_width(), colour), nl=False)
    if write_expect is not None:
        typer.echo(f"wrote the verdicts to {write_expect}", err=as_json)
    if mismatches is None:
        if any(r.failed for r in results):
            raise typer.Exit(1)
        return
    if not mismatches:
        typer.echo(f"all {len(results)} verdicts as expected ({expect})", err=as_json)
        return
    typer.echo(f"{len(mismatches)} unexpected verdict(s) against {expect}:", err=as_json)
    for m in mismatches:
        typer.echo(f"  {m.describe()}", err=as_json)
    raise typer.Exit(1)
