"""``ubf-verify campaign``: run, list and show robustness campaigns."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from ..files import to_jsonable
from .common import user_errors

app = typer.Typer(
    help="Robustness campaigns: Monte Carlo certificates and falsification (`campaign run`).",
    no_args_is_help=True,
    rich_markup_mode="markdown",
    add_completion=False,
)


@app.command("list")
def list_() -> None:
    """List the built-in campaigns with a one-line description."""
    from ..campaigns import list_campaigns

    rows = list_campaigns()
    width = max(len(name) for name, _ in rows)
    for name, description in rows:
        typer.echo(f"{name:<{width}}  {description}")


@app.command("show")
def show(
    name: Annotated[str, typer.Argument(help="Built-in campaign (see `campaign list`).")],
) -> None:
    """Print a built-in campaign as documented TOML, ready to copy and edit."""
    from ..campaigns import campaign_text

    with user_errors():
        typer.echo(campaign_text(name), nl=False)


def _progress_display(quiet: bool):
    """A Rich progress bar on stderr: members done, violations, current worst rho."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    bar = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("violations {task.fields[violations]}"),
        TextColumn("worst rho {task.fields[worst]}"), TimeElapsedColumn(),
        console=console, disable=quiet or not console.is_terminal,
    )  # fmt: skip
    state = {"task": None}

    def update(p) -> None:
        worst = "-" if p.worst_rho is None else f"{p.worst_rho:.4g}"
        if state["task"] is None:
            state["task"] = bar.add_task(p.phase, total=p.total, violations=0, worst="-")
        bar.update(state["task"], completed=p.done, description=p.phase,
                   violations=p.violations, worst=worst)  # fmt: skip

    return bar, update


def run(
    campaign: Annotated[str, typer.Argument(help="Built-in campaign name or campaign TOML file.")],
    out: Annotated[
        Path | None,
        typer.Option(help="Campaign folder (default ./campaign-NAME).", file_okay=False),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Address of an existing Dask scheduler, e.g. tcp://127.0.0.1:8786."),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(help="Worker processes of the embedded cluster (0: in process, no Dask; "
                     "default: in process below the size where the cluster pays, else one "
                     "per core)."),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the campaign in --out; rerun only missing.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print summary.json.")] = False,
    budget: Annotated[
        int | None,
        typer.Option(help="Simulations per method of a falsify campaign (replaces "
                     "falsify.budget).", rich_help_panel="Size"),
    ] = None,
    samples: Annotated[
        int | None,
        typer.Option(help="Members of a montecarlo campaign (replaces montecarlo.samples "
                     "and [certificate]).", rich_help_panel="Size"),
    ] = None,
    t_final: Annotated[
        float | None,
        typer.Option("--t-final", help="Horizon \\[s] (replaces t_final).",
                     rich_help_panel="Size"),
    ] = None,
    epsilon: Annotated[
        float | None,
        typer.Option(help="Certificate: violation rate bound, in (0, 1) (montecarlo).",
                     rich_help_panel="Size"),
    ] = None,
    delta: Annotated[
        float | None,
        typer.Option(help="Certificate: confidence parameter, in (0, 1) (montecarlo).",
                     rich_help_panel="Size"),
    ] = None,
) -> None:
    """Run a campaign: members in process or on Dask, results to Parquet, summary and report.

    `--budget`, `--samples`, `--t-final`, `--epsilon` and `--delta` size a built-in or
    file campaign without editing it; the sizes used are printed and recorded in
    manifest.json, summary.json and the report.
    """
    from ..campaigns import load_campaign, run_campaign
    from ..campaigns.execution import choose_workers
    from ..campaigns.run import total_members

    with user_errors():
        c = load_campaign(campaign, budget=budget, samples=samples, t_final=t_final,
                          epsilon=epsilon, delta=delta)  # fmt: skip
        folder = out if out is not None else Path(f"campaign-{c.name}")
        chosen, why = choose_workers(total_members(c), c.case.t_final, scheduler, workers)
        bar, update = _progress_display(quiet=False)
        with bar:
            summary = run_campaign(c, folder, scheduler=scheduler, workers=workers,
                                   resume=resume, progress=update)  # fmt: skip
    if as_json:
        typer.echo(json.dumps(to_jsonable(summary), indent=2, allow_nan=False))
        return
    if c.sizing:
        typer.echo("sized on the command line: "
                   + ", ".join(f"{k} {v:g}" for k, v in c.sizing.items()))  # fmt: skip
    if why:
        typer.echo(f"ran {'in process' if chosen == 0 else 'on the embedded Dask cluster'}: {why}")
    for s in summary:
        lo, hi = s["interval"]
        typer.echo(
            f"{s['method']} ({s['mode']}): {s['violations']} violation(s) in {s['runs']} runs, "
            f"rate {s['violation_rate']:.4g}, 95 % interval [{lo:.4g}, {hi:.4g}]; worst rho "
            f"{s['worst_rho']:.6g} at t = {s['worst_time']:.4g} s on {s['worst_axis']}"
        )
        if s["mode"] == "falsify":
            o, b = s["optimizer"], s["baseline"]
            typer.echo(
                f"  optimiser best rho {o['best_rho']:.6g} after {o['evaluations_to_best']} of "
                f"{o['runs']} runs; random baseline best {b['best_rho']:.6g} after "
                f"{b['evaluations_to_best']} of {b['runs']}; to rho <= {o['common_rho']:.6g} "
                f"(both reached): optimiser {o['evaluations_to_common']}, random "
                f"{b['evaluations_to_common']}"
            )
        for note in s.get("notes", []):
            typer.echo(f"  note: {note}")
        if s.get("saturation"):
            sat = s["saturation"]
            typer.echo(f"  actuator saturation seen at the samples in {sat['runs_saturated']} of "
                       f"{sat['runs']} runs")  # fmt: skip
        if s.get("certificate"):
            typer.echo(f"  certificate: {s['certificate']}")
    typer.echo(f"wrote {folder}/summary.json, results.parquet, report.md, report.html")
    sys.stdout.flush()
