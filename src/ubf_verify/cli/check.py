"""``ubf-verify check``: verify the paper's claims and print a table of verdicts."""

from __future__ import annotations

import json
from enum import StrEnum
from typing import Annotated

import typer

from ..checks import CLAIMS, run_checks
from .common import user_errors

__all__ = ["check", "BarrierName"]


class BarrierName(StrEnum):
    """Barriers whose claims can be checked."""

    universal = "universal"
    traditional = "traditional"


def check(
    case: Annotated[
        str, typer.Option(help="Built-in case name or case TOML file (trajectory claims).")
    ] = "paper",
    barrier: Annotated[
        BarrierName, typer.Option(help="Barrier whose claims are checked.")
    ] = BarrierName.universal,
    claims: Annotated[
        list[str] | None,
        typer.Option(
            "--claims",
            help="Claim id(s), repeatable or comma-separated; default all: " + ", ".join(CLAIMS),
        ),
    ] = None,
    examples: Annotated[
        int, typer.Option(help="Examples per search (trajectory runs: examples // 50).")
    ] = 200,
    seed: Annotated[int, typer.Option(help="Seed; results are deterministic for a seed.")] = 0,
    t_final: Annotated[
        float | None, typer.Option(help="Horizon of the trajectory claims [s]; default 20.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
) -> None:
    """Check the paper's claims (Theorems 1-2, Remarks 2-3, Eqs. (15), (22), (35)).

    Exit code 0 when no claim failed, 1 when a claim failed, 2 for bad input.
    """
    with user_errors():
        results = run_checks(
            case=case, barrier=barrier.value, claims=claims, examples=examples, seed=seed,
            t_final=t_final, progress=lambda m: typer.echo(m, err=True),
        )  # fmt: skip
    if as_json:
        typer.echo(json.dumps([r.as_dict() for r in results], indent=2, allow_nan=False))
    else:
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"ubf-verify check: {barrier.value} barrier, case {case}, seed {seed}")
        for col in ("claim", "reference", "verdict", "evidence", "worst case"):
            table.add_column(col, overflow="fold")
        colours = {"failed": "red", "inconclusive": "yellow"}
        for r in results:
            verdict = r.verdict
            if verdict in colours:
                verdict = f"[{colours[verdict]}]{verdict}[/]"
            table.add_row(f"{r.claim_id}: {r.claim}", r.reference, verdict,
                          r.evidence_summary(), r.worst_summary())  # fmt: skip
        Console(width=200).print(table)
    if any(r.failed for r in results):
        raise typer.Exit(1)
