"""``ubf-verify certify``: Theorem 2 certified for one case and controller, with actuator limits."""

from __future__ import annotations

import json
import sys
import time
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from .common import TimeLimitOption, user_errors


class PMode(StrEnum):
    """Form of the weight ``P`` of ``d_tilde`` in ``V2``."""

    full = "full"
    diagonal = "diagonal"
    paper = "paper"


def certify(
    case: Annotated[str, typer.Option(help="Built-in case name or path to a case TOML file.")
                    ] = "paper",
    method: Annotated[str, typer.Option(
        help="Controller id (pbf, tbf-obs, tangent, ...; see `ubf-verify methods`) or a method "
             "file (.toml).")] = "pbf",
    tau_max: Annotated[str | None, typer.Option(
        "--tau-max", help="Actuator limits A,B,C [N, N, N m] for the certified region; default "
                          "the case's [actuator] (none: no region).")] = None,
    p_mode: Annotated[PMode, typer.Option(
        "--p", help="Weight P of d_tilde in V2: full, diagonal, or paper (P = M).")] = PMode.full,
    falsify: Annotated[bool, typer.Option(
        "--falsify/--no-falsify", help="Run the falsifier just outside a certified region.")
                       ] = True,
    seed: Annotated[int, typer.Option(help="Seed of the falsifier.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    out: Annotated[Path | None, typer.Option(
        help="Folder for certificate.json.", file_okay=False)] = None,
    time_limit: TimeLimitOption = 600.0,
) -> None:
    """Certify Theorem 2 (32) for the implemented loop, with optimised constants."""
    from ..files import check_output_dir, staged_output, to_jsonable, write_json

    start = time.perf_counter()

    def progress(message: str) -> None:
        typer.echo(f"[{time.perf_counter() - start:6.1f} s] {message}", err=True)

    with user_errors(time_limit):
        from ..case import load_case
        from ..certify.run import certify as run_certify
        from ..certify.run import parse_tau_max
        from ..methods.registry import resolve_method

        limits = parse_tau_max(tau_max)
        if out is not None:
            check_output_dir(out)
        loaded = load_case(case)
        choice = resolve_method(method)
        result = run_certify(loaded, choice, limits, p_mode=p_mode.value, falsify=falsify,
                             seed=seed, progress=progress)  # fmt: skip
        data = result.as_dict()
        if out is not None:
            with staged_output(out) as stage:
                write_json(stage / "certificate.json", data)
    if as_json:
        typer.echo(json.dumps(to_jsonable(data), indent=2, allow_nan=False))
    else:
        _print_summary(data, out)
    sys.stdout.flush()
    failed = [c for c, v in data["verdicts"].items() if v["verdict"] == "failed"]
    if failed:  # as `check`: a claim found false is exit 1, after printing and writing
        typer.echo(f"failed: {', '.join(failed)}", err=True)
        raise typer.Exit(1)


def _fmt(values: object) -> str:
    if isinstance(values, list):
        return "[" + ", ".join("-" if v is None else f"{v:.4g}" for v in values) + "]"
    return "-" if values is None else f"{values:.4g}"


def _print_summary(d: dict, out: Path | None) -> None:
    typer.echo(f"{d['case']} / {d['method']} ({'with' if d['observer'] else 'without'} observer)")
    for claim in ("thm2-certified", "ultimate-bound", "saturation-region"):
        if claim in d["verdicts"]:
            v = d["verdicts"][claim]
            typer.echo(f"  {claim:<18} {v['verdict']}" + (f": {v['reason']}" if v["reason"]
                                                          else ""))
    typer.echo(f"  beta1 {_fmt(d['beta1'])} 1/s, beta2 {_fmt(d['beta2'])}, c {_fmt(d['c'])}")
    typer.echo(f"  ultimate |z1| <= {_fmt(d['ultimate_bound_z1'])} (sqrt(2c) = "
               f"{_fmt(d['ultimate_bound_z1_sqrt2c'])}); paper radius {_fmt(d['paper_radius'])}")
    typer.echo(f"  simulated tail max |z1| {_fmt(d['tail_max_abs_z1'])}")
    if "c_star" in d:
        typer.echo(f"  c* {_fmt(d['c_star'])}, V2(0) {_fmt(d['V2_initial'])}, initial inside: "
                   f"{d['initial_inside']}, tau_max for it {_fmt(d['tau_max_min_for_initial'])}")
        box = (d.get("saturation") or {}).get("box_region") or {}
        if box.get("region"):
            r = box["region"]
            typer.echo(f"  region: a level per axis, V_i <= {_fmt(r['a'])}, z2'Qz2/2 <= 1, "
                       f"|d_tilde| <= {_fmt(r.get('d_tilde_box'))}; max |tau| "
                       f"{_fmt(r['tau_sup'])}")
        elif d.get("tau_max_min_for_region"):
            typer.echo(f"  a region is certified from tau_max "
                       f"{_fmt(d['tau_max_min_for_region'])} (along the ray of the given limits)")
    if out is not None:
        typer.echo(f"wrote {out / 'certificate.json'}")
