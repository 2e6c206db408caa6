"""``ubf-verify campaign``: run, list and show robustness campaigns."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from ..files import to_jsonable
from .common import TimeLimitOption, add_show_command, echo_rows, user_errors

#: ``--time-limit`` default of ``campaign run`` [s] (a campaign is many runs).
CAMPAIGN_TIME_LIMIT = 3600.0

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

    echo_rows(list_campaigns())


def _campaign_text(name: str) -> str:
    from ..campaigns import campaign_text

    return campaign_text(name)


add_show_command(
    app,
    _campaign_text,
    help="Print a built-in campaign as documented TOML, ready to copy and edit.",
    name_help="Built-in campaign (see `campaign list`).",
)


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


def _pem_option(what: str) -> Any:
    """The option of a PEM file of the TLS connection to a ``--scheduler``, holding ``what``."""
    return typer.Option(help=f"tls:// --scheduler: {what} (PEM).", dir_okay=False)


def _size_option(help: str, *names: str) -> Any:
    """An option of the campaign's size (help panel "Size"), replacing a value of its file."""
    return typer.Option(*names, help=help, rich_help_panel="Size")


def run(
    campaign: Annotated[str, typer.Argument(help="Built-in campaign name or campaign TOML file.")],
    out: Annotated[
        Path | None,
        typer.Option(help="Campaign folder (default ./campaign-NAME).", file_okay=False),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Address of an existing Dask scheduler you trust (it runs what it is sent), "
            "tcp://HOST:PORT or tls://HOST:PORT."
        ),
    ] = None,
    tls_ca_file: Annotated[Path | None, _pem_option("CA certificate of the cluster")] = None,
    tls_cert: Annotated[Path | None, _pem_option("this client's certificate")] = None,
    tls_key: Annotated[Path | None, _pem_option("this client's private key")] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Worker processes of the embedded cluster (0: in process, no Dask; "
            "default: in process below the size where the cluster pays, else one "
            "per core)."
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the campaign in --out; rerun only missing.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print summary.json.")] = False,
    time_limit: TimeLimitOption = CAMPAIGN_TIME_LIMIT,
    budget: Annotated[
        int | None,
        _size_option("Simulations per method of a falsify campaign (replaces falsify.budget)."),
    ] = None,
    samples: Annotated[
        int | None,
        _size_option(
            "Members of a montecarlo campaign (replaces montecarlo.samples and [certificate])."
        ),
    ] = None,
    t_final: Annotated[
        float | None, _size_option("Horizon \\[s] (replaces t_final).", "--t-final")
    ] = None,
    epsilon: Annotated[
        float | None, _size_option("Certificate: violation rate bound, in (0, 1) (montecarlo).")
    ] = None,
    delta: Annotated[
        float | None, _size_option("Certificate: confidence parameter, in (0, 1) (montecarlo).")
    ] = None,
) -> None:
    """Run a campaign: members in process or on Dask, results to Parquet, summary and report.

    `--budget`, `--samples`, `--t-final`, `--epsilon` and `--delta` size a built-in or
    file campaign without editing it; the sizes used are printed and recorded in
    manifest.json, summary.json and the report. The folder is written as OUT.staging and
    renamed to OUT when complete; an interrupted run leaves OUT as it was, and `--resume`
    continues it. OUT.lock keeps a second run from writing the same folder at once.
    """
    from ..campaigns.cluster import (
        DEFAULT_CONNECT_TIMEOUT,
        SchedulerSecurity,
        check_execution,
        probe_scheduler,
    )

    def warn(message: str) -> None:
        typer.echo(f"warning: {message}", err=True)

    with user_errors(time_limit):
        security = SchedulerSecurity(tls_ca_file, tls_cert, tls_key)
        # the options first: a bad --workers or --scheduler is refused before the campaign
        # (and its barriers) is loaded
        client_security = check_execution(scheduler, workers, security)
        if scheduler is not None:
            probe_scheduler(scheduler, client_security, DEFAULT_CONNECT_TIMEOUT)
        from ..campaigns import load_campaign, run_campaign
        from ..campaigns.execution import choose_workers
        from ..campaigns.run import total_members

        c = load_campaign(campaign, budget=budget, samples=samples, t_final=t_final,
                          epsilon=epsilon, delta=delta)  # fmt: skip
        folder = out if out is not None else Path(f"campaign-{c.name}")
        chosen, why = choose_workers(total_members(c), c.case.t_final, scheduler, workers)
        bar, update = _progress_display(quiet=False)
        with bar:
            summary = run_campaign(c, folder, scheduler=scheduler, workers=workers,
                                   resume=resume, progress=update, security=security,
                                   warn=warn)  # fmt: skip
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
        if s.get("solver_failed_members"):
            first = s["solver_failed_members"][0]
            typer.echo(f"  solver failures: {s['solver_failures']} of the counted runs; first "
                       f"stopped early: {first['phase']} member {first['member']}: "
                       f"{first['message']}")  # fmt: skip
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
