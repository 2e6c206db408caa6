"""Reproduction of the paper's simulation (Section 4.1): PBF against TBF.

:func:`reproduce_paper` runs the universal barrier with observer ("PBF") and
the traditional barrier without observer ("TBF") on the ``paper`` case, and
writes the five figures, ``metrics.json`` and a ``README.md`` that records the
settings that produced them.

The folder's ``metrics.json``, when there is one, is the record. A run whose numbers
agree with it within :data:`RECORD_RTOL` relative or :data:`RECORD_ATOL` absolute (the
spread of one computation across CPUs) leaves the record's files byte for byte as they
are; only a run that moved beyond that, or ``force=True``, rewrites them, and the result
says which numbers moved (:func:`record_differences`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from .case import Case, load_case
from .files import atomic_write, to_jsonable, write_json
from .parallel import fork_map
from .report.document import Bullets, Heading, Image, Para, metrics_table, to_markdown
from .report.figures import FIGURES, FigureOptions, run_label, save_paper_figures
from .report.render import labels, prose
from .report.tables import fmt
from .simulation.metrics import library_versions, without_wall_time
from .simulation.reference import prepare as prepare_reference
from .simulation.reference import run as run_reference
from .simulation.settings import resolve_settings
from .simulation.trajectory import Trajectory

__all__ = [
    "reproduce_paper",
    "record_differences",
    "PAPER_RUNS",
    "REPRODUCE_STEPS",
    "RECORD_RTOL",
    "RECORD_ATOL",
]

#: Agreement with the committed record that keeps its files: relative, and absolute in the
#: metric's unit, whichever is larger. Runs of the same code and libraries on CPUs with other
#: vector instructions differ by up to about 1.2e-6 relative on millimetre-sized values and
#: 1e-7 elsewhere (README, "Reproducibility across CPUs").
RECORD_RTOL = 1e-6
RECORD_ATOL = 1e-7

#: The paper's two configurations: (method, observer).
PAPER_RUNS = (("pbf", True), ("tbf", False))
#: Steps reported to ``progress``: the runs (side by side where cores allow), the figures.
REPRODUCE_STEPS = 2


def _vec(values) -> list[float]:
    """Plain floats (rounded to 6 significant digits) for settings lines."""
    return [float(f"{float(x):.6g}") for x in values]


def _text(macro: str, /, **values: Any) -> str:
    """A piece of the README's wording (``templates/reproduce.j2``)."""
    return prose("reproduce", macro, **values)


def _settings_items(case: Case, trajs: list[Trajectory]) -> list[str]:
    g = case.gains
    s = trajs[0].settings
    return [
        _text("setting_case", case=case.name, source=case.source, t_final=f"{s.t_final:g}",
              dt=f"{s.dt:g}", tail_start=f"{case.tail_start:g}"),
        _text("setting_reference", texts=case.reference.texts),
        _text("setting_lower", texts=case.lower.texts),
        _text("setting_upper", texts=case.upper.texts),
        _text("setting_disturbance", texts=case.disturbance.texts),
        _text("setting_initial", eta0=_vec(case.eta0), nu0=_vec(case.nu0)),
        _text("setting_gains", H1=_vec(g.H1), H2=_vec(g.H2), kappa1=f"{g.kappa1:g}",
              beta=f"{g.beta:g}"),
        _text("setting_vessel", M=[_vec(row) for row in case.vessel.M]),
        _text("setting_model", backend=s.backend),
        _text("setting_solver", method=s.solver.method, rtol=f"{s.solver.rtol:g}",
              atol=f"{s.solver.atol:g}", max_step=f"{s.solver.max_step:g}"),
        _text("setting_libraries", versions=library_versions()),
    ]  # fmt: skip


def _findings(runs: list[dict]) -> list[str]:
    """What the run shows, for the runs of :data:`PAPER_RUNS` in that order (each named by
    its method id in capitals)."""
    (first, a), (second, b) = ((m["method"].upper(), m) for m in runs)
    lines = []
    for name, m in ((first, a), (second, b)):
        if m["violated"]:
            lines.append(_text("crossed", name=name, axis=m["axis_violation"],
                               t=m["t_violation"]))  # fmt: skip
        else:
            lines.append(_text("kept", name=name, largest=fmt(max(m["max_abs_E"])),
                               margin=fmt(m["min_margin"])))  # fmt: skip
    if a["rms_tail"][0] is not None and b["rms_tail"][0] is not None:
        ratios = [y / x if x > 0 else None for x, y in zip(a["rms_tail"], b["rms_tail"],
                                                          strict=True)]  # fmt: skip
        lines.append(_text("tail_ratios", first=first, second=second, ratios=fmt(ratios, 3)))
    lines.append(_text("effort", first=first, second=second, energy_first=a["energy"],
                       energy_second=b["energy"], peak_first=fmt(a["max_abs_tau"]),
                       peak_second=fmt(b["max_abs_tau"])))  # fmt: skip
    return lines


def _readme(case: Case, trajs: list[Trajectory], runs: list[dict], run_labels: list[str],
            figure_format: str) -> list:  # fmt: skip
    """The README as document blocks (rendered by :mod:`ubf_verify.report.render`)."""
    headings = labels("reproduce", "headings")
    return [
        Heading(1, _text("title", case=case.name)),
        Para(case.title),
        Heading(2, headings["metrics"]),
        Para(_text("metrics_note")),
        metrics_table(runs, run_labels),
        Heading(2, headings["findings"]),
        Bullets(_findings(runs)),
        Heading(2, headings["settings"]),
        Bullets(_settings_items(case, trajs)),
        Heading(2, headings["figures"]),
        *(Image(f"{stem}.{figure_format}", _text("caption", stem=stem), alt=stem)
          for stem, _ in FIGURES),
    ]  # fmt: skip


def _simulate_runs(
    case: Case,
    t_final: float | None,
    dt: float,
    solver_options: dict[str, Any],
    processes: int | None,
    progress: Callable[[str], None] | None,
) -> list[Trajectory]:
    """The :data:`PAPER_RUNS` on the python-control model, in parallel where possible.

    The settings are resolved here, as :func:`~ubf_verify.simulation.simulate` resolves
    them, before any child starts. A child returns its trajectory without ``case`` and
    ``settings`` (they hold generated functions that do not pickle); this process puts
    its own back.
    """
    case = load_case(case, t_final=t_final)
    settings = [
        resolve_settings(case, method, observer, backend="reference", dt=dt, **solver_options)
        for method, observer in PAPER_RUNS
    ]
    if progress:
        progress("simulating " + " and ".join(
            f"{m} ({'with' if o else 'without'} observer)" for m, o in PAPER_RUNS
        ))  # fmt: skip

    # The compiled laws load here, before any fork, so the children share them instead of
    # each starting numba and loading its law.
    for s in settings:
        prepare_reference(case, s)

    def run(i: int) -> Trajectory:
        return replace(run_reference(case, settings[i]), case=None, settings=None)

    trajs = fork_map(run, len(PAPER_RUNS), processes)
    return [replace(tr, case=case, settings=s) for tr, s in zip(trajs, settings, strict=True)]


def record_differences(
    new: Any, old: Any, rtol: float = RECORD_RTOL, atol: float = RECORD_ATOL, where: str = ""
) -> list[str]:
    """Where two ``metrics.json`` contents differ beyond ``max(rtol * |old|, atol)``.

    Numbers are compared with that tolerance, everything else (keys, strings, booleans,
    ``None``, list lengths) exactly; ``versions`` (the libraries of the recording run) is
    not compared. Returns one line per difference (``runs[0].rms_tail[1]: 0.0064 -> 0.0065``).
    """
    def num(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if num(new) and num(old):
        if abs(new - old) <= max(rtol * abs(old), atol):
            return []
        return [f"{where}: {old!r} -> {new!r}"]
    if isinstance(new, dict) and isinstance(old, dict):
        out = []
        for key in dict.fromkeys([*old, *new]):
            if key == "versions" and not where:
                continue
            path = f"{where}.{key}" if where else str(key)
            if key not in new or key not in old:
                out.append(f"{path}: only in the {'record' if key in old else 'new run'}")
            else:
                out += record_differences(new[key], old[key], rtol, atol, path)
        return out
    if isinstance(new, list) and isinstance(old, list):
        if len(new) != len(old):
            return [f"{where}: {len(old)} entries -> {len(new)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            out += record_differences(a, b, rtol, atol, f"{where}[{i}]")
        return out
    return [] if new == old else [f"{where}: {old!r} -> {new!r}"]


def _read_record(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def reproduce_paper(
    out_dir: str | Path = "reports/paper",
    *,
    case: str | Case = "paper",
    t_final: float | None = None,
    dt: float = 0.05,
    progress: Callable[[str], None] | None = None,
    processes: int | None = None,
    figure_options: FigureOptions | None = None,
    record_dir: str | Path | None = None,
    force: bool = False,
    **solver_options,
) -> dict[str, Any]:
    """Run PBF and TBF on the paper's case and write figures, metrics and a README.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    case : str or Case
        The case to run, default the paper's.
    t_final : float, optional
        Horizon [s]; default the case's (300 s).
    dt : float
        Output sample spacing [s].
    progress : callable, optional
        Called with a short message before each of the :data:`REPRODUCE_STEPS` steps.
    processes : int, optional
        The two runs, then the five figures, go to this many forked processes
        (:func:`~ubf_verify.parallel.fork_map`; default the usable cores, 1 runs everything
        here). The files are the same either way.
    figure_options : FigureOptions, optional
        Formats, dpi and titles of the figures (default PNG, 130 dpi, titles).
    record_dir : path, optional
        Folder of the record to compare with (default ``out_dir``; the command line writes
        into a staging folder and names the real one here).
    force : bool
        Rewrite every file even when the run agrees with the record.
    **solver_options
        Overrides of the case's solver settings (see :func:`ubf_verify.simulate`).

    Returns
    -------
    dict
        ``{"runs": [metrics, ...], "files": [paths written], "kept": [names of the record's
        files left as they are], "moved": [differences beyond the tolerance],
        "record": one line on the record, "trajectories": [...]}``.
    """
    out_dir = Path(out_dir)
    record_dir = out_dir if record_dir is None else Path(record_dir)
    options = figure_options or FigureOptions()
    case = load_case(case)
    trajs = _simulate_runs(case, t_final, dt, solver_options, processes, progress)
    runs = [tr.metrics() for tr in trajs]
    # Wall times are printed, not written: rerunning the reproduction leaves its files as they
    # were, so a committed reports/paper stays clean.
    payload = {
        "case": case.name,
        "runs": [without_wall_time(m) for m in runs],
        "settings": [tr.settings.as_dict() for tr in trajs],
        "vessel": case.vessel.as_dict(),
        "gains": {"H1": case.gains.H1, "H2": case.gains.H2, "kappa1": case.gains.kappa1,
                  "beta": case.gains.beta},
        "versions": library_versions(),
    }  # fmt: skip
    record = _read_record(record_dir / "metrics.json")
    moved: list[str] = []
    if record is None:
        note = f"no record in {record_dir}: wrote a new one"
        agrees = False
    else:
        moved = record_differences(json.loads(json.dumps(to_jsonable(payload))), record)
        agrees = not moved
        tol = f"{RECORD_RTOL:g} relative or {RECORD_ATOL:g} absolute"
        if agrees and not force:
            note = f"agrees with the record {record_dir / 'metrics.json'} within {tol}"
        elif agrees:
            note = f"agrees with the record within {tol}; rewrote it anyway (--force)"
        else:
            shown = "; ".join(moved[:3]) + (f"; and {len(moved) - 3} more" if len(moved) > 3
                                            else "")  # fmt: skip
            note = f"moved beyond {tol} from the record ({len(moved)} values: {shown})"
    keep = agrees and not force
    names = ["metrics.json", "README.md"] + [f"{stem}.{f}" for stem, _ in FIGURES
                                             for f in options.formats]  # fmt: skip
    kept = [n for n in names if keep and (record_dir / n).is_file()]
    files: list[Path] = []
    if progress:
        progress("writing figures")
    if not all(f"{stem}.{f}" in kept for stem, _ in FIGURES for f in options.formats):
        drawn = save_paper_figures(trajs, out_dir, processes=processes, options=options)
        for p in drawn:  # the record's own bytes stay where the numbers agree
            if p.name in kept:
                p.unlink()
            else:
                files.append(p)
    if "metrics.json" not in kept:
        files.append(write_json(out_dir / "metrics.json", payload))
    run_names = [run_label(tr) for tr in trajs]
    text = to_markdown(_readme(case, trajs, runs, run_names, options.formats[0]))
    if "README.md" not in kept:
        files.append(atomic_write(out_dir / "README.md", lambda fh: fh.write(text)))
    return {"runs": runs, "files": files, "kept": kept, "moved": moved, "record": note,
            "trajectories": trajs}  # fmt: skip
