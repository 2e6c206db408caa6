"""``ubf-verify reproduce``: the paper's simulation, figures, metrics and README."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..simulation.settings import DEFAULT_TIME_LIMIT
from .common import TimeLimitOption, user_errors


def reproduce(
    out: Annotated[
        Path, typer.Option(help="Output folder.", file_okay=False)
    ] = Path("reports/paper"),
    t_final: Annotated[float | None, typer.Option(help="Horizon [s]; default 300.")] = None,
    dt: Annotated[float, typer.Option(help="Output sample spacing [s].")] = 0.05,
    time_limit: TimeLimitOption = DEFAULT_TIME_LIMIT,
) -> None:
    """Reproduce the paper's simulation (PBF vs TBF) with its five figures.

    Progress (step, elapsed time) goes to stderr; the files hold no wall times, so a rerun
    leaves them unchanged.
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
                result = reproduce_paper(stage, t_final=t_final, dt=dt, progress=step)
            bar.update(task, completed=REPRODUCE_STEPS, description="done")
    for m in result["runs"]:
        rms = ", ".join("-" if v is None else f"{v:.3g}" for v in m["rms_tail"])
        state = "VIOLATED" if m["violated"] else "kept"
        typer.echo(
            f"{m['method']:<9} observer={str(m['observer']):<5} constraints {state}; "
            f"tail RMS z1 = [{rms}]; {m['wall_time_s']:.2f} s"
        )
    typer.echo(f"wrote {len(result['files'])} files to {out}")
