"""The comparison matrix: cases x methods, with a fair ablation of barrier and observer.

:func:`run_compare` simulates every case with every selected method, runs the
claim checks of :mod:`ubf_verify.checks` where that package provides them,
writes ``metrics.csv``, ``metrics.json``, ``findings.json``, the paper's five
figures per case with all methods overlaid, summary figures across cases, and
``report.md`` / ``report.html``.

The paper's comparison changes barrier and observer together (PBF = universal
barrier + observer, TBF = traditional barrier without observer). The matrix adds
the two missing corners, so that each effect is measured at equal setting of
the other:

- barrier effect: universal against traditional at equal observer setting;
- observer effect: with against without observer at equal barrier.

Along either path from TBF to PBF the log of the tail-RMS ratio splits exactly
into an observer part and a barrier part (:func:`ubf_verify.analysis.effects`).

Every finding is computed from the runs in :mod:`ubf_verify.analysis`
(re-exported here); :mod:`ubf_verify.report.document` only renders them.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .analysis import (
    DEFAULT_METHODS,
    PAIRS,
    CompareSettings,
    analyse_case,
    effects,
    findings,
    pairings,
    tail_margin,
)
from .case import BUILTIN_CASES, Case, load_case
from .errors import UserInputError
from .files import atomic_write, write_json
from .methods.registry import Method, MethodChoice, resolve_method
from .results import CheckReport, CompareResult
from .simulation import simulate
from .simulation.layout import AXES
from .simulation.metrics import PER_AXIS_KEYS, without_wall_time
from .simulation.settings import check_backend
from .simulation.trajectory import Trajectory

__all__ = [
    "DEFAULT_METHODS",
    "PAIRS",
    "CompareSettings",
    "CompareResult",
    "resolve_methods",
    "resolve_cases",
    "analyse_case",
    "effects",
    "findings",
    "pairings",
    "tidy_rows",
    "run_compare",
    "simulate_matrix",
    "tail_margin",
    "count_steps",
    "check_subjects",
    "COMPARE_BACKEND",
]


# ---------------------------------------------------------------------------------------
# Selection


def resolve_methods(
    methods: Sequence[str | os.PathLike[str] | Method | MethodChoice] | None,
) -> list[MethodChoice]:
    """The columns for the given methods (``None`` or ``["all"]``: the default five).

    A method is an id: a built-in controller with its default observer setting (``pbf``),
    with the other (``pbf-noobs``, ``tbf-obs``, ``quadratic-noobs``, ...); a method file
    (a path, ``.toml``); a :class:`~ubf_verify.methods.registry.Method`; or an already
    resolved :class:`~ubf_verify.methods.registry.MethodChoice`. Repeats are dropped.

    Raises
    ------
    UserInputError
        On an unknown id or a bad method file; the message names the allowed ids.
    """
    if not methods or (len(methods) == 1 and isinstance(methods[0], str) and methods[0] == "all"):
        return [resolve_method(m) for m in DEFAULT_METHODS]
    out: list[MethodChoice] = []
    for name in methods:
        choice = resolve_method(name)
        if choice.id not in {c.id for c in out}:
            out.append(choice)
    return out


def resolve_cases(cases: Sequence[str | Path | Case], t_final: float | None = None) -> list[Case]:
    """Load the cases: ``"all"`` expands to the built-in ones; names, paths and Cases as is.

    Raises
    ------
    UserInputError
        On an unknown name, unreadable or invalid file, or two cases with one name.
    """
    names: list[str | Path | Case] = []
    for c in cases or ("all",):
        if isinstance(c, str) and c == "all":
            names.extend(BUILTIN_CASES)
        else:
            names.append(c)
    loaded: list[Case] = []
    for c in names:
        case = load_case(c, t_final=t_final)
        if any(other.name == case.name for other in loaded):
            if any(other == case for other in loaded):
                continue
            raise UserInputError(
                f"two different cases are named {case.name!r}; give one of them another name"
            )
        loaded.append(case)
    return loaded


#: Backend of the comparison runs unless the caller chooses: the fused right-hand side,
#: which reproduces the reference interconnection to solver tolerance several times faster.
COMPARE_BACKEND = "fused"


def _simulator(
    backend: str, simulator: Callable[..., Trajectory] | None
) -> tuple[Callable[..., Trajectory], str]:
    """The simulation function of a matrix and its description for the report."""
    if simulator is not None:
        return simulator, f"{simulator.__module__}.{simulator.__qualname__}"
    check_backend(backend)

    def sim(*args, **kwargs) -> Trajectory:
        return simulate(*args, backend=backend, **kwargs)

    return sim, f"ubf_verify.simulate(backend={backend!r})"


def check_subjects(specs: Sequence[MethodChoice]) -> list[tuple[str, Any]]:
    """The barriers of the methods compared, once each: ``(barrier name, run_checks subject)``.

    A built-in controller is checked by its barrier's name (the checks use its built-in law);
    a method file's by its :class:`~ubf_verify.methods.registry.MethodChoice` (its law and
    observer setting).
    """
    out: list[tuple[str, Any]] = []
    for spec in specs:
        builtin = spec.method.specification.source.startswith("builtin:")
        subject = spec.barrier if builtin else spec
        if all(name != spec.barrier for name, _ in out):
            out.append((spec.barrier, subject))
    return out


def _run_checks(
    case: Case, options: dict[str, Any], specs: Sequence[MethodChoice]
) -> CheckReport:
    """Verdicts of :func:`ubf_verify.checks.run_checks` for each barrier of the methods."""
    try:
        from .checks import run_checks
    except ImportError:
        return CheckReport(
            "not run", note="ubf_verify.checks.run_checks is not available in this installation"
        )
    from .checks.expectations import load_expectation

    results = []
    whole = 10**6  # the report wraps long cells; nothing is cut
    try:
        for name, subject in check_subjects(specs):
            # the paper's verdicts: a failure listed there is a known result, marked as such
            try:
                expected, claimed = load_expectation("paper", name), True
            except UserInputError:  # a barrier the paper says nothing about
                expected, claimed = {}, False
            for r in run_checks(case, barrier=subject, **options):
                results.append(
                    {
                        "id": r.claim_id,
                        "claim": str(r.claim),
                        "reference": str(r.reference),
                        "barrier": name,
                        "verdict": str(r.verdict),
                        "expected": r.verdict in expected.get(r.claim_id, ()),
                        "claimed_by_paper": claimed,
                        "evidence": r.evidence_summary(width=whole),
                        "counterexample": None
                        if r.counterexample is None
                        else r.worst_summary(width=whole),
                        "counterexample_data": r.counterexample,
                    }
                )
    except Exception as exc:  # noqa: BLE001 - reported in the report, not hidden
        return CheckReport("failed", results, f"run_checks raised {type(exc).__name__}: {exc}")
    return CheckReport("run", results)


# ---------------------------------------------------------------------------------------
# Files


#: Scalar metrics repeated on every row of the tidy CSV.
_SCALAR_COLUMNS = (
    "energy",
    "violated",
    "t_violation",
    "axis_violation",
    "t_final",
    "t_end",
    "tail_start",
)


def tidy_rows(runs: list[dict]) -> tuple[list[str], list[list[Any]]]:
    """``metrics.csv`` as header and rows: one row per case, method and axis."""
    per_axis_keys = (*PER_AXIS_KEYS, "min_normalized_margin_tail")
    header = ["case", "method_id", "method", "observer", "axis", *per_axis_keys, *_SCALAR_COLUMNS]
    rows = []
    for m in runs:
        for i, axis in enumerate(AXES):
            per_axis = [(m.get(k) or [None] * 3)[i] for k in per_axis_keys]
            rows.append(
                [
                    m["case"],
                    m["method_id"],
                    m["method"],
                    m["observer"],
                    axis,
                    *per_axis,
                    *(m[k] for k in _SCALAR_COLUMNS),
                ]
            )
    return header, rows


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _write_csv(path: Path, runs: list[dict]) -> Path:
    header, rows = tidy_rows(runs)

    def write(fh):
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([_csv_value(v) for v in row])

    return atomic_write(path, write)


def _tick(progress, message: str) -> None:
    if progress is not None:
        progress(message)


def run_compare(
    cases: Sequence[str | Path | Case] = ("all",),
    methods: Sequence[str | os.PathLike[str] | Method | MethodChoice] | None = None,
    out_dir: str | Path = "reports",
    *,
    t_final: float | None = None,
    dt: float = 0.05,
    checks: bool = True,
    check_options: dict[str, Any] | None = None,
    settings: CompareSettings | None = None,
    progress: Callable[[str], None] | None = None,
    backend: str = COMPARE_BACKEND,
    simulator: Callable[..., Trajectory] | None = None,
    figure_options: Any = None,
    **solver_options: Any,
) -> CompareResult:
    """Run the case x method matrix and write the comparison report.

    Parameters
    ----------
    cases : sequence of str, path or Case
        ``"all"`` (the built-in cases), built-in names, TOML case files or Cases.
    methods : sequence of str, path, Method or MethodChoice, optional
        Method ids, method files, methods or resolved choices (see
        :func:`resolve_methods`); default the five of
        :data:`~ubf_verify.analysis.DEFAULT_METHODS`.
    out_dir : path
        Output folder (created); files are replaced atomically, one by one, after
        every simulation has finished, so a failing run writes nothing.
    t_final : float, optional
        Horizon [s]; default each case's own (300 s for the built-in cases). The
        tail window follows a shortened horizon (see :func:`ubf_verify.case.load_case`).
    dt : float
        Output sample spacing [s].
    checks : bool
        Run :func:`ubf_verify.checks.run_checks` per case and barrier, where available.
    check_options : dict, optional
        Extra keyword arguments of ``run_checks`` (``examples``, ``seed``, ...).
    settings : CompareSettings, optional
        Thresholds of the analysis.
    progress : callable, optional
        Called with a short message after each step; :func:`count_steps` gives
        the number of calls.
    backend : str
        Backend of :func:`ubf_verify.simulate` (default :data:`COMPARE_BACKEND`).
    simulator : callable, optional
        A simulation function with the signature of :func:`ubf_verify.simulate`
        to use instead (tests).
    figure_options : FigureOptions, optional
        Formats, resolution and titles of the figures
        (:class:`ubf_verify.report.figures.FigureOptions`; default PNG at 130 dpi with
        titles). The HTML report embeds PNG (else SVG): when neither is asked for, PNG files
        are written as well.
    **solver_options
        ``solver_method``, ``rtol``, ``atol``, ``max_step`` overrides.

    Returns
    -------
    CompareResult
        Runs, analyses, findings, check verdicts, files and the timing split.
    """
    # The report layer loads matplotlib: imported when a report is written, not with the CLI.
    from .report.document import write_report
    from .report.figures import FigureOptions, save_paper_figures
    from .report.summary import save_summary_figures

    started = time.perf_counter()
    options = figure_options or FigureOptions()
    if not {"png", "svg"} & set(options.formats):  # the page embeds PNG or SVG
        options = replace(options, formats=(*options.formats, "png"))
    settings = settings or CompareSettings()
    specs = resolve_methods(methods)
    loaded = resolve_cases(cases, t_final=t_final)
    sim, sim_name = _simulator(backend, simulator)
    out_dir = Path(out_dir)
    timings = dict.fromkeys(("simulation", "checks", "figures", "report"), 0.0)

    t0 = time.perf_counter()
    runs, all_trajs = simulate_matrix(
        loaded, specs, dt=dt, simulator=sim, progress=progress, **solver_options
    )
    pairs = pairings(specs)
    analyses = {c.name: analyse_case(c, all_trajs[c.name], settings, pairs) for c in loaded}
    found = findings(runs, analyses, settings)
    timings["simulation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    check_results: dict[str, CheckReport] = {}
    for case in loaded:
        if checks:
            check_results[case.name] = _run_checks(case, dict(check_options or {}), specs)
            _tick(progress, f"checked {case.name}")
        else:
            check_results[case.name] = CheckReport(
                "not run", note="checks were switched off (--no-checks)"
            )
    timings["checks"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    files: list[Path] = []
    figures: dict[str, list[Path]] = {}
    for case in loaded:
        trajs = list(all_trajs[case.name].values())
        figures[case.name] = save_paper_figures(
            trajs, out_dir / "figures" / case.name, options=options
        )
        files.extend(figures[case.name])
        _tick(progress, f"figures of {case.name}")
    summary_files = save_summary_figures(
        runs, all_trajs, analyses, found, specs, out_dir / "figures", options
    )
    files.extend(summary_files)
    _tick(progress, "summary figures")
    timings["figures"] = time.perf_counter() - t0

    # Theorem 2 certified by the checks: a section and two figures per case in the report
    from .report.certificate import certificate_sections, section_blocks

    t0 = time.perf_counter()
    certificates = certificate_sections(loaded, all_trajs, runs, check_results,
                                        out_dir / "figures")
    files.extend(p for c in certificates for p in c.figures)
    timings["certificate"] = time.perf_counter() - t0

    result = CompareResult(
        runs=runs,
        analyses=analyses,
        findings=found,
        checks=check_results,
        cases=loaded,
        methods=specs,
        out_dir=out_dir,
        simulator=sim_name,
        settings=settings,
        files=files,
        timings=timings,
    )
    t0 = time.perf_counter()
    # Wall times describe the machine, not the result: they are in the returned result
    # and the console, not in the files, so a regenerated reports/ matches its commit.
    stored = [without_wall_time(m) for m in runs]
    files.append(_write_csv(out_dir / "metrics.csv", stored))
    files.append(write_json(out_dir / "metrics.json", stored))
    files.append(write_json(out_dir / "findings.json", result.findings_dict()))
    files.extend(write_report(result, figures, summary_files,
                              section_blocks(certificates, out_dir)))  # fmt: skip
    _tick(progress, "report")
    timings["report"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - started
    return result


def simulate_matrix(
    cases: Sequence[Case],
    specs: Sequence[MethodChoice],
    *,
    dt: float = 0.05,
    backend: str = COMPARE_BACKEND,
    simulator: Callable[..., Trajectory] | None = None,
    progress: Callable[[str], None] | None = None,
    **solver_options: Any,
) -> tuple[list[dict[str, Any]], dict[str, dict[str, Trajectory]]]:
    """Simulate every case with every method; no files are written.

    Returns
    -------
    runs : list of dict
        Metrics as in :attr:`CompareResult.runs`, case-major order.
    trajectories : dict
        ``{case name: {method id: Trajectory}}``.
    """
    sim, _ = _simulator(backend, simulator)
    all_trajs: dict[str, dict[str, Trajectory]] = {}
    runs: list[dict[str, Any]] = []
    for case in cases:
        trajs: dict[str, Trajectory] = {}
        for spec in specs:
            tr = sim(case, spec.method, spec.observer, dt=dt, **solver_options)
            trajs[spec.id] = tr
            m = tr.metrics()
            m.update(
                min_normalized_margin_tail=tail_margin(tr),
                method_id=spec.id,
                barrier=spec.barrier,
                case_title=case.title,
                case_source=case.source,
            )
            runs.append(m)
            _tick(progress, f"simulated {case.name} / {spec.id}")
        all_trajs[case.name] = trajs
    return runs, all_trajs


def count_steps(n_cases: int, n_methods: int, checks: bool = True) -> int:
    """Number of ``progress`` calls of :func:`run_compare` for a matrix of that size."""
    return n_cases * n_methods + (n_cases if checks else 0) + n_cases + 2
