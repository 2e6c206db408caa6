"""``ubf-verify reproduce``: the paper's simulation, figures, metrics and README."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..simulation.settings import DEFAULT_TIME_LIMIT
from .common import TimeLimitOption, user_errors
from .figures import DpiOption, FormatOption, TitlesOption, figure_options


def reproduce(
    out: Annotated[
        Path, typer.Option(help="Output folder.", file_okay=False)
    ] = Path("reports/paper"),
    t_final: Annotated[float | None, typer.Option(help="Horizon [s]; default 300.")] = None,
    dt: Annotated[float, typer.Option(help="Output sample spacing [s].")] = 0.05,
    time_limit: TimeLimitOption = DEFAULT_TIME_LIMIT,
    formats: FormatOption = "png",
    dpi: DpiOption = 130,
    titles: TitlesOption = True,
    force: Annotated[
        bool, typer.Option("--force", help="Rewrite the files even when the run agrees with them.")
    ] = False,
) -> None:
    """Reproduce the paper's simulation (PBF vs TBF) with its five figures.

    The folder's metrics.json is the record: a run that agrees with it within 1e-6 relative
    or 1e-7 absolute (how far one computation moves across CPUs) keeps the record's files byte
    for byte and says so; a run that moved beyond that rewrites them and says which numbers
    moved. Progress (step, elapsed time) goes to stderr; the files hold no wall times.
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    from ..files import check_output_dir, staged_output
    from ..reproduce import REPRODUCE_STEPS, reproduce_paper

    with user_errors(time_limit):
        options = figure_options(formats, dpi, titles)
        check_output_dir(out)
        with Progress(
            SpinnerColumn(), TextColumn("{task.description:<36}"), BarColumn(),
            MofNCompleteColumn(), TimeElapsedColumn(), console=Console(stderr=True),
            transient=True,
        ) as bar:  # fmt: skip
            task = bar.add_task("loading the case", total=REPRODUCE_STEPS)
            steps = 0

            def step(message: str) -> None:
                nonlocal steps
                bar.update(task, completed=steps, description=message)
                steps += 1
                if not bar.console.is_terminal:  # a log (CI): one line per step
                    bar.console.print(f"[{steps}/{REPRODUCE_STEPS}] {message}", markup=False)

            with staged_output(out) as stage:
                result = reproduce_paper(stage, t_final=t_final, dt=dt, progress=step,
                                         figure_options=options, record_dir=out,
                                         force=force)  # fmt: skip
            bar.update(task, completed=REPRODUCE_STEPS, description="done")
    for m in result["runs"]:
        rms = ", ".join("-" if v is None else f"{v:.3g}" for v in m["rms_tail"])
        state = "VIOLATED" if m["violated"] else "kept"
        typer.echo(
            f"{m['method']:<9} observer={str(m['observer']):<5} constraints {state}; "
            f"tail RMS z1 = [{rms}]; {m['wall_time_s']:.2f} s"
        )
    typer.echo(f"record: {result['record']}")
    if result["kept"]:
        typer.echo(f"kept {len(result['kept'])} files of the record as they are "
                   f"({', '.join(result['kept'])}); --force rewrites them")  # fmt: skip
    typer.echo(f"wrote {len(result['files'])} files to {out}"
               + (f" ({', '.join(p.name for p in result['files'])})" if result["files"] else ""))
