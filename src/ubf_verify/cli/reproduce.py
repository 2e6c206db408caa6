"""``ubf-verify reproduce``: the paper's simulation, figures, metrics and README."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..files import check_output_dir
from ..reproduce import reproduce_paper
from .common import user_errors


def reproduce(
    out: Annotated[
        Path, typer.Option(help="Output folder.", file_okay=False)
    ] = Path("reports/paper"),
    t_final: Annotated[float | None, typer.Option(help="Horizon [s]; default 300.")] = None,
    dt: Annotated[float, typer.Option(help="Output sample spacing [s].")] = 0.05,
) -> None:
    """Reproduce the paper's simulation (PBF vs TBF) with its five figures."""
    with user_errors():
        check_output_dir(out)
        result = reproduce_paper(out, t_final=t_final, dt=dt, progress=lambda m: typer.echo(m))
    for m in result["runs"]:
        rms = ", ".join("-" if v is None else f"{v:.3g}" for v in m["rms_tail"])
        state = "VIOLATED" if m["violated"] else "kept"
        typer.echo(
            f"{m['method']:<9} observer={str(m['observer']):<5} constraints {state}; "
            f"tail RMS z1 = [{rms}]; {m['wall_time_s']:.2f} s"
        )
    typer.echo(f"wrote {len(result['files'])} files to {out}")
