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
into an observer part and a barrier part (:func:`effects`).

Every finding is computed here from the runs (:func:`analyse_case`,
:func:`findings`); :mod:`ubf_verify.report.document` only renders them.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .case import BUILTIN_CASES, Case, load_case
from .errors import UserInputError
from .files import atomic_write, write_json
from .trajectory import AXES, Trajectory

__all__ = [
    "MethodSpec",
    "METHOD_IDS",
    "DEFAULT_METHODS",
    "PAIRS",
    "CompareSettings",
    "CompareResult",
    "resolve_methods",
    "resolve_cases",
    "analyse_case",
    "effects",
    "findings",
    "tidy_rows",
    "run_compare",
    "simulate_matrix",
    "tail_margin",
    "count_steps",
]


@dataclass(frozen=True)
class MethodSpec:
    """One column of the matrix: a controller and an observer setting.

    Attributes
    ----------
    id : str
        Identifier used on the command line and in the output files.
    method : str
        Controller of :mod:`ubf_verify.control_law` (``pbf``, ``tbf``, ``quadratic``).
    observer : bool
        Whether the disturbance observer of Eq. (24) is in the loop.
    barrier : str
        Barrier family (``universal``, ``traditional``, ``quadratic``).
    description : str
        One line for legends and tables.
    """

    id: str
    method: str
    observer: bool
    barrier: str
    description: str


#: The five methods of the comparison, in report order.
METHOD_IDS: dict[str, MethodSpec] = {
    s.id: s
    for s in (
        MethodSpec("pbf", "pbf", True, "universal", "universal barrier + observer (paper's PBF)"),
        MethodSpec("pbf-noobs", "pbf", False, "universal", "universal barrier, no observer"),
        MethodSpec(
            "tbf", "tbf", False, "traditional", "traditional barrier, no observer (paper's TBF)"
        ),
        MethodSpec("tbf-obs", "tbf", True, "traditional", "traditional barrier + observer"),
        MethodSpec(
            "quadratic",
            "quadratic",
            True,
            "quadratic",
            "quadratic V = z^2/2 (plain backstepping) + observer",
        ),
    )
}
DEFAULT_METHODS: tuple[str, ...] = tuple(METHOD_IDS)

#: Pairs whose control inputs and trajectories are compared sample by sample:
#: (a, b, what the pair isolates).
PAIRS: tuple[tuple[str, str, str], ...] = (
    ("pbf", "tbf", "the paper's comparison (barrier and observer together)"),
    ("pbf", "tbf-obs", "barrier, with observer"),
    ("pbf-noobs", "tbf", "barrier, without observer"),
    ("pbf", "pbf-noobs", "observer, universal barrier"),
    ("tbf-obs", "tbf", "observer, traditional barrier"),
    ("pbf", "quadratic", "universal barrier against quadratic, with observer"),
    ("tbf-obs", "quadratic", "traditional barrier against quadratic, with observer"),
)


@dataclass(frozen=True)
class CompareSettings:
    """Parameters of the analysis, stated in the report.

    Attributes
    ----------
    initial_window : float or None
        Length of the "initial phase" excluded from the control-input comparison
        [s]; ``None``: ``min(10 s, t_final / 10)``.
    almost_equal : float
        Largest relative RMS difference of ``tau`` (after the initial window, on
        every axis) for two runs' inputs to count as "almost equal" [-].
    tie : float
        Relative difference below which two metric values are a tie [-].
    """

    initial_window: float | None = None
    almost_equal: float = 0.10
    tie: float = 1e-9

    def window(self, t_final: float) -> float:
        """Initial window for a horizon ``t_final`` [s]."""
        if self.initial_window is not None:
            return float(self.initial_window)
        return min(10.0, 0.1 * float(t_final))


@dataclass
class CompareResult:
    """What :func:`run_compare` produced.

    Attributes
    ----------
    runs : list of dict
        Metrics of every run (:func:`ubf_verify.metrics.trajectory_metrics` plus
        ``min_normalized_margin_tail`` (:func:`tail_margin`), ``method_id``,
        ``barrier``, ``case_title`` and ``case_source``).
    analyses : dict
        Per case name, the sample-by-sample analysis of :func:`analyse_case`.
    findings : dict
        Cross-case findings of :func:`findings`.
    checks : dict
        Per case name, ``{"status": "run"|"not run"|"failed", "results": [...], "note": str}``.
    cases : list of Case
        The cases, in order.
    methods : list of MethodSpec
        The methods, in order.
    files : list of Path
        Every file written.
    timings : dict
        Wall-clock seconds of ``simulation``, ``checks``, ``figures``, ``report`` and ``total``.
    out_dir : Path
        Output folder.
    simulator : str
        Qualified name of the simulation function used.
    """

    runs: list[dict[str, Any]]
    analyses: dict[str, dict[str, Any]]
    findings: dict[str, Any]
    checks: dict[str, dict[str, Any]]
    cases: list[Case]
    methods: list[MethodSpec]
    out_dir: Path
    simulator: str
    settings: CompareSettings = field(default_factory=CompareSettings)
    files: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------
# Selection


def resolve_methods(methods: Sequence[str] | None) -> list[MethodSpec]:
    """Method specs for the given identifiers (``None`` or ``["all"]``: all five).

    Raises
    ------
    UserInputError
        On an unknown identifier; the message names the allowed ones.
    """
    if not methods or list(methods) == ["all"]:
        return list(METHOD_IDS.values())
    out: list[MethodSpec] = []
    for name in methods:
        if name not in METHOD_IDS:
            raise UserInputError(
                f"unknown method {name!r}; allowed: {', '.join(METHOD_IDS)} (or all)"
            )
        if METHOD_IDS[name] not in out:
            out.append(METHOD_IDS[name])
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


def _simulator() -> Callable[..., Trajectory]:
    """``ubf_verify.fast.simulate_fast`` when importable, else the interconnected model."""
    try:
        from .fast import simulate_fast
    except ImportError:
        from .closed_loop import simulate

        return simulate
    return simulate_fast


def _run_checks(case: Case, options: dict[str, Any]) -> dict[str, Any]:
    """Verdicts of :func:`ubf_verify.checks.run_checks` for both barriers, where available."""
    try:
        from .checks import run_checks
    except ImportError:
        return {
            "status": "not run",
            "results": [],
            "note": "ubf_verify.checks.run_checks is not available in this installation",
        }
    results = []
    try:
        for barrier in ("universal", "traditional"):
            for r in run_checks(case, barrier=barrier, **options):
                results.append(
                    {
                        "claim": str(r.claim),
                        "reference": str(r.reference),
                        "barrier": str(r.barrier),
                        "verdict": str(r.verdict),
                        "evidence": r.evidence_summary(),
                        "counterexample": None
                        if r.counterexample is None
                        else r.worst_summary(),
                    }
                )
    except Exception as exc:  # noqa: BLE001 - reported in the report, not hidden
        return {
            "status": "failed",
            "results": results,
            "note": f"run_checks raised {type(exc).__name__}: {exc}",
        }
    return {"status": "run", "results": results, "note": ""}


# ---------------------------------------------------------------------------------------
# Analysis of one case (needs the trajectories)


def _max_abs(a: np.ndarray) -> list[float]:
    return [float(v) for v in np.max(np.abs(a), axis=0)]


def _rms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(a**2, axis=0))


def _rel_rms_diff(a: np.ndarray, b: np.ndarray) -> list[float | None]:
    """``RMS(a - b) / sqrt((RMS(a)^2 + RMS(b)^2) / 2)`` per axis (``None`` if no samples)."""
    if a.shape[0] == 0:
        return [None, None, None]
    den = np.sqrt((_rms(a) ** 2 + _rms(b) ** 2) / 2.0)
    num = _rms(a - b)
    return [
        float(n / d) if d > 0 else (0.0 if n == 0 else None) for n, d in zip(num, den, strict=True)
    ]


def controller_terms(traj: Trajectory) -> dict[str, Any]:
    """Largest values of the barrier-dependent terms of a run: what the controller became.

    Returns
    -------
    dict
        ``max_abs_V1`` [-], ``max_abs_V1_minus_quadratic`` (against ``sum z1_i^2 / 2``),
        ``max_abs_Upsilon`` [3], ``max_abs_Upsilon_minus_z1`` [3]
        (0 when the cross term equals the quadratic one), ``max_abs_n`` [3] and
        ``max_abs_Hbar1`` [3] and ``max_abs_z1`` [3], over the whole run.
    """
    return {
        "max_abs_V1": float(np.max(np.abs(traj.V1))),
        "max_abs_V1_minus_quadratic": float(
            np.max(np.abs(traj.V1 - 0.5 * np.sum(traj.z1**2, axis=1)))
        ),
        "max_abs_Upsilon": _max_abs(traj.Upsilon),
        "max_abs_Upsilon_minus_z1": _max_abs(traj.Upsilon - traj.z1),
        "max_abs_n": _max_abs(traj.n),
        "max_abs_Hbar1": _max_abs(traj.Hbar1),
        "max_abs_z1": _max_abs(traj.z1),
    }


def compare_pair(a: Trajectory, b: Trajectory, window: float) -> dict[str, Any]:
    """Sample-by-sample comparison of two runs of one case on their common samples.

    Parameters
    ----------
    a, b : Trajectory
        Runs on the same output grid (a run that stopped early is compared up to its end).
    window : float
        Initial phase [s]: ``rel_rms_tau_initial`` is over ``t < window``,
        ``rel_rms_tau_after`` over ``t >= window``.

    Returns
    -------
    dict
        ``rel_rms_tau_initial`` [3], ``rel_rms_tau_after`` [3] (see :func:`_rel_rms_diff`),
        ``max_abs_tau_diff`` [3] [N, N, N m], ``max_abs_eta_diff`` [3] [m, m, rad],
        ``rms_z1_initial`` for a and b [3] (RMS of ``z1`` over ``t < window``
        [m, m, rad]), ``t_common`` [s].
    """
    n = min(a.t.size, b.t.size)
    t = a.t[:n]
    ta, tb = a.tau[:n], b.tau[:n]
    early, late = t < window, t >= window
    return {
        "rel_rms_tau_initial": _rel_rms_diff(ta[early], tb[early]),
        "rel_rms_tau_after": _rel_rms_diff(ta[late], tb[late]),
        "max_abs_tau_diff": _max_abs(ta - tb),
        "max_abs_eta_diff": _max_abs(a.eta[:n] - b.eta[:n]),
        "rms_z1_initial": [
            [float(v) for v in _rms(a.z1[:n][early])] if early.any() else None,
            [float(v) for v in _rms(b.z1[:n][early])] if early.any() else None,
        ],
        "t_common": float(t[-1]),
    }


def tail_margin(traj: Trajectory) -> list[float | None]:
    """Smallest normalised margin ``1 - |E_i|`` over the tail ``t >= tail_start`` [-].

    ``None`` on an axis without bounds or when the run did not reach the tail. The
    whole-run value of :mod:`ubf_verify.metrics` is usually set at ``t = 0`` by the
    initial error; this one shows how close the steady state runs to the bounds.
    """
    tail = traj.t >= traj.case.tail_start
    finite = np.isfinite(traj.k_lower) | np.isfinite(traj.k_upper)
    if not tail.any():
        return [None, None, None]
    return [
        float(np.min(1.0 - np.abs(traj.E[tail, i]))) if finite[tail, i].all() else None
        for i in range(3)
    ]


def _bounded(case: Case) -> bool:
    lo = case.lower.jet(np.array([0.0]))[0, 0, :]
    up = case.upper.jet(np.array([0.0]))[0, 0, :]
    return bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(up)))


def analyse_case(
    case: Case, trajs: dict[str, Trajectory], settings: CompareSettings
) -> dict[str, Any]:
    """Controller terms of every run and the comparisons of :data:`PAIRS` present in ``trajs``."""
    t_final = next(iter(trajs.values())).settings.t_final
    window = settings.window(t_final)
    pairs = []
    for a, b, what in PAIRS:
        if a in trajs and b in trajs:
            pairs.append(
                {"a": a, "b": b, "isolates": what, **compare_pair(trajs[a], trajs[b], window)}
            )
    return {
        "case": case.name,
        "bounded": _bounded(case),
        "initial_window": window,
        "terms": {mid: controller_terms(tr) for mid, tr in trajs.items()},
        "pairs": pairs,
    }


# ---------------------------------------------------------------------------------------
# Findings across cases (from metrics and analyses only)


def _gmean(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    if len(vals) != len(values) or any(v <= 0 for v in vals):
        return None
    return float(np.exp(np.mean(np.log(vals))))


def _ratio(a: dict | None, b: dict | None, key: str = "rms_tail") -> list[float | None] | None:
    if a is None or b is None:
        return None
    out: list[float | None] = []
    for x, y in zip(a[key], b[key], strict=True):
        out.append(None if x is None or y is None or y == 0 else float(x / y))
    return out


def effects(by_id: dict[str, dict]) -> dict[str, Any]:
    """Separated effects on the tail RMS error of one case (ratios < 1: the first is better).

    ``paper = pbf / tbf`` factors exactly along two paths:
    ``paper = observer_traditional * barrier_with_observer``
    ``= barrier_without_observer * observer_universal``, with

    - ``barrier_with_observer = pbf / tbf-obs``, ``barrier_without_observer = pbf-noobs / tbf``;
    - ``observer_universal = pbf / pbf-noobs``, ``observer_traditional = tbf-obs / tbf``.

    Returns
    -------
    dict
        Each ratio per axis and its geometric mean over the axes (``gmean``), plus
        ``observer_share`` for both paths: the fraction of ``log(paper)`` due to the
        observer (``None`` where the ratios do not exist or ``paper`` is within 1 % of 1),
        ``magnitude`` (mean ``|log gmean|`` of the two observer and the two barrier ratios)
        and ``dominant`` (the larger of the two, ``"observer"`` or ``"barrier"``).
    """
    g = by_id.get
    defs = {
        "paper": ("pbf", "tbf"),
        "barrier_with_observer": ("pbf", "tbf-obs"),
        "barrier_without_observer": ("pbf-noobs", "tbf"),
        "observer_universal": ("pbf", "pbf-noobs"),
        "observer_traditional": ("tbf-obs", "tbf"),
    }
    out: dict[str, Any] = {}
    for name, (a, b) in defs.items():
        r = _ratio(g(a), g(b))
        out[name] = {"a": a, "b": b, "per_axis": r, "gmean": None if r is None else _gmean(r)}
    share: dict[str, float | None] = {}
    total = out["paper"]["gmean"]
    for path, obs in (
        ("observer_first", "observer_traditional"),
        ("barrier_first", "observer_universal"),
    ):
        o = out[obs]["gmean"]
        if total is None or o is None or abs(np.log(total)) < np.log(1.01):
            share[path] = None
        else:
            share[path] = float(np.log(o) / np.log(total))
    out["observer_share"] = share
    mags = {}
    for kind, keys in (
        ("observer", ("observer_universal", "observer_traditional")),
        ("barrier", ("barrier_with_observer", "barrier_without_observer")),
    ):
        vals = [out[k]["gmean"] for k in keys]
        mags[kind] = None if None in vals else float(np.mean(np.abs(np.log(vals))))
    out["magnitude"] = mags
    if None in mags.values():
        out["dominant"] = None
    else:
        out["dominant"] = "observer" if mags["observer"] > mags["barrier"] else "barrier"
    return out


def _winners(runs: list[dict], value: Callable[[dict], float | None], lower: bool, tie: float):
    vals = [(m["method_id"], value(m)) for m in runs]
    vals = [(mid, v) for mid, v in vals if v is not None]
    if not vals:
        return None, []
    best = min(v for _, v in vals) if lower else max(v for _, v in vals)
    scale = max(abs(best), 1e-300)
    return best, [mid for mid, v in vals if abs(v - best) <= tie * scale]


def _min_or_none(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


#: Metrics whose winner is reported: (key, label, extractor, lower is better).
WINNER_METRICS: tuple[tuple[str, str, Callable[[dict], float | None], bool], ...] = (
    ("rms_tail_x", "tail RMS z1_x [m]", lambda m: m["rms_tail"][0], True),
    ("rms_tail_y", "tail RMS z1_y [m]", lambda m: m["rms_tail"][1], True),
    ("rms_tail_psi", "tail RMS z1_psi [rad]", lambda m: m["rms_tail"][2], True),
    (
        "min_normalized_margin_tail",
        "smallest normalised margin, tail [-]",
        lambda m: None if m["violated"] else _min_or_none(m["min_normalized_margin_tail"]),
        False,
    ),
    ("energy", "control energy [N^2 s]", lambda m: m["energy"], True),
)


def _claims(case_runs: dict[str, dict], analysis: dict, settings: CompareSettings) -> dict:
    """Verdicts on the three claims of the paper's Section 4.2 for one case."""
    pbf, tbf = case_runs.get("pbf"), case_runs.get("tbf")
    if pbf is None or tbf is None:
        return {}
    out: dict[str, Any] = {}
    if not analysis["bounded"]:
        out["inside_bounds"] = {"verdict": "not applicable", "detail": "the case has no bounds"}
    else:
        crossed = [mid for mid, m in (("pbf", pbf), ("tbf", tbf)) if m["violated"]]
        out["inside_bounds"] = {
            "verdict": "reproduces" if not crossed else "does not reproduce",
            "crossed": crossed,
            "max_abs_E": {"pbf": max(pbf["max_abs_E"]), "tbf": max(tbf["max_abs_E"])},
        }
    ratio = _ratio(pbf, tbf)
    if ratio is None or any(r is None for r in ratio):
        out["pbf_more_precise"] = {"verdict": "undetermined", "ratio": ratio}
    else:
        better = [AXES[i] for i, r in enumerate(ratio) if r < 1.0]
        verdict = (
            "reproduces"
            if len(better) == 3
            else "does not reproduce"
            if not better
            else "partly reproduces"
        )
        out["pbf_more_precise"] = {"verdict": verdict, "ratio": ratio, "better_axes": better}
    pair = next((p for p in analysis["pairs"] if (p["a"], p["b"]) == ("pbf", "tbf")), None)
    if pair is not None:
        after, initial = pair["rel_rms_tau_after"], pair["rel_rms_tau_initial"]
        if any(v is None for v in after):
            verdict = "undetermined"
        else:
            equal_after = all(v <= settings.almost_equal for v in after)
            larger_early = all(i is not None and i > a for i, a in zip(initial, after, strict=True))
            verdict = (
                "reproduces"
                if equal_after and larger_early
                else "partly reproduces"
                if equal_after
                else "does not reproduce"
            )
        out["inputs_almost_equal"] = {
            "verdict": verdict,
            "rel_rms_after": after,
            "rel_rms_initial": initial,
            "threshold": settings.almost_equal,
            "window": analysis["initial_window"],
        }
    return out


def _degeneracy(analysis: dict) -> dict[str, Any] | None:
    """For a case without bounds: what each barrier's controller became."""
    if analysis["bounded"]:
        return None
    terms = analysis["terms"]
    pairs = {(p["a"], p["b"]): p for p in analysis["pairs"]}
    out: dict[str, Any] = {"terms": terms}
    if ("pbf", "quadratic") in pairs:
        p = pairs[("pbf", "quadratic")]
        out["universal_vs_quadratic"] = {
            "max_abs_tau_diff": p["max_abs_tau_diff"],
            "max_abs_eta_diff": p["max_abs_eta_diff"],
        }
    if ("tbf-obs", "quadratic") in pairs:
        p = pairs[("tbf-obs", "quadratic")]
        out["traditional_vs_quadratic"] = {
            "max_abs_tau_diff": p["max_abs_tau_diff"],
            "max_abs_eta_diff": p["max_abs_eta_diff"],
            "rms_z1_initial": p["rms_z1_initial"],
        }
    return out


def findings(
    runs: list[dict], analyses: dict[str, dict], settings: CompareSettings | None = None
) -> dict[str, Any]:
    """Winners per metric and case, Section 4.2 claims, separated effects and degeneracies.

    Parameters
    ----------
    runs : list of dict
        Metrics with ``method_id`` (as in :attr:`CompareResult.runs`).
    analyses : dict
        Per case name, the output of :func:`analyse_case`.
    settings : CompareSettings, optional
        Thresholds (defaults of :class:`CompareSettings`).

    Returns
    -------
    dict
        Per case name: ``winners`` (per metric: best value and the method ids that
        reach it within ``settings.tie``), ``closest_approach`` (smallest tail margin
        and the methods that reach it), ``claims``, ``effects``, ``violations`` and,
        for cases without bounds, ``degeneracy``.
    """
    settings = settings or CompareSettings()
    out: dict[str, Any] = {}
    for name, analysis in analyses.items():
        case_runs = [m for m in runs if m["case"] == name]
        by_id = {m["method_id"]: m for m in case_runs}
        winners = {}
        for key, label, value, lower in WINNER_METRICS:
            best, ids = _winners(case_runs, value, lower, settings.tie)
            winners[key] = {"label": label, "best": best, "methods": ids}
        margin = next(fn for k, _, fn, _ in WINNER_METRICS if k == "min_normalized_margin_tail")
        best, ids = _winners(case_runs, margin, True, settings.tie)
        out[name] = {
            "winners": winners,
            "closest_approach": {"best": best, "methods": ids},
            "claims": _claims(by_id, analysis, settings),
            "effects": effects(by_id),
            "violations": [
                {"method_id": m["method_id"], "axis": m["axis_violation"], "t": m["t_violation"]}
                for m in case_runs
                if m["violated"]
            ],
            "degeneracy": _degeneracy(analysis),
        }
    return out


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
    "wall_time_s",
)


def tidy_rows(runs: list[dict]) -> tuple[list[str], list[list[Any]]]:
    """``metrics.csv`` as header and rows: one row per case, method and axis."""
    from .metrics import PER_AXIS_KEYS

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
    methods: Sequence[str] | None = None,
    out_dir: str | Path = "reports",
    *,
    t_final: float | None = None,
    dt: float = 0.05,
    checks: bool = True,
    check_options: dict[str, Any] | None = None,
    settings: CompareSettings | None = None,
    progress: Callable[[str], None] | None = None,
    simulator: Callable[..., Trajectory] | None = None,
    **solver_options: Any,
) -> CompareResult:
    """Run the case x method matrix and write the comparison report.

    Parameters
    ----------
    cases : sequence of str, path or Case
        ``"all"`` (the built-in cases), built-in names, TOML case files or Cases.
    methods : sequence of str, optional
        Identifiers of :data:`METHOD_IDS`; default all five.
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
    simulator : callable, optional
        Simulation function with the signature of :func:`ubf_verify.simulate`;
        default :func:`ubf_verify.fast.simulate_fast` when importable, else
        :func:`ubf_verify.simulate`.
    **solver_options
        ``solver_method``, ``rtol``, ``atol``, ``max_step`` overrides.

    Returns
    -------
    CompareResult
        Runs, analyses, findings, check verdicts, files and the timing split.
    """
    from .report.document import write_report
    from .report.figures import save_paper_figures
    from .report.summary import save_summary_figures

    started = time.perf_counter()
    settings = settings or CompareSettings()
    specs = resolve_methods(methods)
    loaded = resolve_cases(cases, t_final=t_final)
    sim = simulator or _simulator()
    out_dir = Path(out_dir)
    timings = dict.fromkeys(("simulation", "checks", "figures", "report"), 0.0)

    t0 = time.perf_counter()
    runs, all_trajs = simulate_matrix(
        loaded, specs, dt=dt, simulator=sim, progress=progress, **solver_options
    )
    analyses = {c.name: analyse_case(c, all_trajs[c.name], settings) for c in loaded}
    found = findings(runs, analyses, settings)
    timings["simulation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    check_results: dict[str, dict[str, Any]] = {}
    for case in loaded:
        if checks:
            check_results[case.name] = _run_checks(case, dict(check_options or {}))
            _tick(progress, f"checked {case.name}")
        else:
            check_results[case.name] = {
                "status": "not run",
                "results": [],
                "note": "checks were switched off (--no-checks)",
            }
    timings["checks"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    files: list[Path] = []
    figures: dict[str, list[Path]] = {}
    for case in loaded:
        trajs = list(all_trajs[case.name].values())
        figures[case.name] = save_paper_figures(trajs, out_dir / "figures" / case.name)
        files.extend(figures[case.name])
        _tick(progress, f"figures of {case.name}")
    summary_files = save_summary_figures(
        runs, all_trajs, analyses, found, specs, out_dir / "figures"
    )
    files.extend(summary_files)
    _tick(progress, "summary figures")
    timings["figures"] = time.perf_counter() - t0

    result = CompareResult(
        runs=runs,
        analyses=analyses,
        findings=found,
        checks=check_results,
        cases=loaded,
        methods=specs,
        out_dir=out_dir,
        simulator=f"{sim.__module__}.{sim.__name__}",
        settings=settings,
        files=files,
        timings=timings,
    )
    t0 = time.perf_counter()
    files.append(_write_csv(out_dir / "metrics.csv", runs))
    files.append(write_json(out_dir / "metrics.json", runs))
    files.append(
        write_json(
            out_dir / "findings.json",
            {"analyses": analyses, "findings": found, "checks": check_results},
        )
    )
    files.extend(write_report(result, figures, summary_files))
    _tick(progress, "report")
    timings["report"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - started
    return result


def simulate_matrix(
    cases: Sequence[Case],
    specs: Sequence[MethodSpec],
    *,
    dt: float = 0.05,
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
    sim = simulator or _simulator()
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
