"""``ubf-verify compare``: the case x method matrix, its figures and the comparison report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from ..compare import count_steps, resolve_cases, resolve_methods, run_compare
from ..files import check_output_dir, staged_output
from ..simulation.settings import DEFAULT_TIME_LIMIT
from .common import TimeLimitOption, fail, user_errors
from .figures import DpiOption, FormatOption, TitlesOption, figure_options


def compare(
    cases: Annotated[
        list[str] | None,
        typer.Option(
            "--cases",
            help="'all' (the built-in cases), built-in case names or case TOML files; repeat "
            "the option or separate with commas.",
        ),
    ] = None,
    methods: Annotated[
        list[str] | None,
        typer.Option(
            "--methods",
            help="'all' (pbf, pbf-noobs, tbf, tbf-obs, quadratic), any method id (see "
            "`ubf-verify methods`: quadratic-noobs, tangent, ...) or method files (.toml); repeat "
            "or separate with commas.",
        ),
    ] = None,
    out: Annotated[Path, typer.Option(help="Output folder.", file_okay=False)] = Path("reports"),
    t_final: Annotated[
        float | None, typer.Option(help="Horizon [s]; default each case's (300 s built in).")
    ] = None,
    dt: Annotated[float, typer.Option(help="Output sample spacing [s].")] = 0.05,
    checks: Annotated[
        bool, typer.Option("--checks/--no-checks", help="Include `ubf-verify check` verdicts.")
    ] = True,
    time_limit: TimeLimitOption = DEFAULT_TIME_LIMIT,
    formats: FormatOption = "png",
    dpi: DpiOption = 130,
    titles: TitlesOption = True,
) -> None:
    """Compare universal and traditional barriers, with and without observer, across cases.

    Any set of methods works, method files included; the report is written for the methods
    compared.
    """

    def split(values: list[str] | None) -> list[str]:
        return [v.strip() for item in values or [] for v in item.split(",") if v.strip()]

    case_args = split(cases) or ["all"]
    method_args = split(methods) or None
    if cases and not split(cases) or methods and not split(methods):
        raise fail("--cases and --methods need at least one name when given")
    console = Console(stderr=True)
    with user_errors(time_limit):
        options = figure_options(formats, dpi, titles)
        check_output_dir(out)
        specs = resolve_methods(method_args)
        loaded = resolve_cases(case_args, t_final=t_final)
        n_cases = len(loaded)
        for case in loaded:
            for note in case.warnings:
                typer.echo(f"warning: {note}", err=True)
        with Progress(
            TextColumn("{task.description:<34}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        ) as bar:
            task = bar.add_task("starting", total=count_steps(n_cases, len(specs), checks))

            def step(message: str) -> None:
                bar.update(task, advance=1, description=message)

            with staged_output(out) as stage:
                result = run_compare(
                    case_args,
                    specs,  # resolved once: a method file's id is not a built-in name
                    stage,
                    t_final=t_final,
                    dt=dt,
                    checks=checks,
                    progress=step,
                    figure_options=options,
                )
    for m in result.runs:
        rms = ", ".join("-" if v is None else f"{v:.3g}" for v in m["rms_tail"])
        if m["violated"]:
            state = f"crossed ({m['axis_violation']})"
        elif all(v is None for v in m["min_normalized_margin"]):
            state = "none (no bounds)"
        else:
            state = "kept"
        typer.echo(f"{m['case']:<14} {m['method_id']:<10} bounds {state:<16} tail RMS z1 = [{rms}]")
    t = result.timings
    typer.echo(
        f"time: simulation {t['simulation']:.1f} s, checks {t['checks']:.1f} s, "
        f"figures {t['figures']:.1f} s, certificate {t.get('certificate', 0.0):.1f} s, "
        f"report {t['report']:.1f} s, total {t['total']:.1f} s"
    )
    typer.echo(f"wrote {len(result.files)} files to {out} (open {out / 'report.html'})")
