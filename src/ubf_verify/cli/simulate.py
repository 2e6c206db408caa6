"""``ubf-verify simulate``: one closed-loop run, its metrics and optionally its trajectory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ..simulation.settings import DEFAULT_MAX_STEPS, DEFAULT_TIME_LIMIT
from .common import BackendName, TimeLimitOption, fail, user_errors

if TYPE_CHECKING:  # pragma: no cover
    from ..case import Case

__all__ = ["simulate", "tail_note"]


def simulate(
    case: Annotated[str, typer.Option(help="Built-in case name or path to a case TOML file.")],
    method: Annotated[
        str,
        typer.Option(
            help="Controller id (pbf, pbf-noobs, tbf, tbf-obs, quadratic, quadratic-noobs, "
            "tangent, tangent-noobs; see `ubf-verify methods`) or a method file (.toml)."
        ),
    ] = "pbf",
    observer: Annotated[
        bool | None,
        typer.Option(
            "--observer/--no-observer",
            help="Disturbance observer; default: the method id's setting.",
            show_default=False,
        ),
    ] = None,
    backend: Annotated[
        BackendName,
        typer.Option(help="What integrates the loop: reference (python-control), fused, batch."),
    ] = BackendName.reference,
    t_final: Annotated[float | None, typer.Option(help="Horizon [s]; default the case's.")] = None,
    dt: Annotated[float, typer.Option(help="Output sample spacing [s].")] = 0.05,
    solver: Annotated[
        str | None,
        typer.Option(
            help="solve_ivp method (LSODA, BDF, Radau, RK45, DOP853), or Adams (compiled only)."
        ),
    ] = None,
    rtol: Annotated[float | None, typer.Option(help="Relative tolerance.")] = None,
    atol: Annotated[float | None, typer.Option(help="Absolute tolerance.")] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Folder for trajectory.csv and metrics.json.", file_okay=False),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
    fail_on_violation: Annotated[
        bool,
        typer.Option(
            "--fail-on-violation",
            help="Exit with code 1 when a bound is crossed (after printing and writing).",
        ),
    ] = False,
    max_steps: Annotated[
        int,
        typer.Option(min=1, max=10_000_000, help="Solver steps after which the run ends."),
    ] = DEFAULT_MAX_STEPS,
    time_limit: TimeLimitOption = DEFAULT_TIME_LIMIT,
) -> None:
    """Simulate one case with one controller and report its metrics."""
    from ..case import load_case
    from ..files import check_output_dir, staged_output, to_jsonable, write_json
    from ..simulation import simulate as run_simulation

    options = {
        k: v
        for k, v in {
            "solver_method": solver, "rtol": rtol, "atol": atol, "max_steps": max_steps
        }.items()
        if v is not None
    }
    with user_errors(time_limit):
        if out is not None:
            check_output_dir(out)
        from ..methods.registry import resolve_method

        choice = resolve_method(method)
        observer = choice.observer if observer is None else observer
        loaded = load_case(case, t_final=t_final)
        for note in loaded.warnings:
            typer.echo(f"warning: {note}", err=True)
        moved = tail_note(load_case(case), loaded) if t_final is not None else None
        traj = run_simulation(
            loaded, choice.method, observer, backend=backend.value, dt=dt, **options
        )
        metrics = traj.metrics()
        if out is not None:
            with staged_output(out) as stage:
                traj.to_csv(stage / "trajectory.csv")
                write_json(stage / "metrics.json", metrics)
    if as_json:
        # (the JSON carries tail_start itself; nothing else is printed, so it parses)
        typer.echo(json.dumps(to_jsonable(metrics), indent=2, allow_nan=False))
    else:
        _print_summary(metrics, out)
        if moved:
            typer.echo(f"note: {moved}")
    if fail_on_violation and metrics["violated"]:
        raise fail(
            f"bound crossed on axis {metrics['axis_violation']} at "
            f"t = {metrics['t_violation']:.6g} s (--fail-on-violation)",
            code=1,
        )


def tail_note(case: Case, shortened: Case) -> str | None:
    """What a changed horizon did to the metrics window (the tail), or ``None``.

    The tail of a case that keeps the default start (100 s, or ``t_final / 3`` if shorter;
    :func:`ubf_verify.case.default_tail_start`) follows ``--t-final``, so the tail metrics
    (``rms_tail``, ``max_abs_z1_tail``, ...) of a shorter run cover another window.
    """
    if shortened.tail_start == case.tail_start:
        return None
    return (f"--t-final {shortened.t_final:g} moves the tail (the window of rms_tail, "
            f"max_abs_z1_tail, ...) to t >= {shortened.tail_start:g} s, from the case's "
            f"{case.tail_start:g} s (t_final {case.t_final:g} s); the tail starts at 100 s, or "
            "at t_final / 3 when that is shorter")


def _print_summary(metrics: dict, out: Path | None) -> None:
    verdict = (
        f"VIOLATED on axis {metrics['axis_violation']} at t = {metrics['t_violation']:.4g} s"
        if metrics["violated"]
        else "constraints kept"
    )
    typer.echo(
        f"{metrics['case']} / {metrics['method']} "
        f"({'with' if metrics['observer'] else 'without'} observer): {verdict}"
    )
    for key in ("max_abs_E", "min_margin", "rms_tail", "max_abs_z1_tail", "max_abs_tau"):
        values = ", ".join("-" if v is None else f"{v:.4g}" for v in metrics[key])
        typer.echo(f"  {key:<18} [{values}]")
    typer.echo(f"  {'energy':<18} {metrics['energy']:.4g} N^2 s")
    typer.echo(f"  {'wall_time_s':<18} {metrics['wall_time_s']:.3f}")
    if out is not None:
        typer.echo(f"wrote {out / 'trajectory.csv'} and {out / 'metrics.json'}")
