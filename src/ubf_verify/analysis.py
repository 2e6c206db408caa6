"""Analysis of a comparison: the method matrix and findings computed from the runs.

The five default methods (:data:`DEFAULT_METHODS`) add to the paper's PBF and TBF the two
missing barrier/observer combinations, so that each effect is measured at equal
setting of the other. For any set of methods, :func:`pairings` derives the pairs that
isolate one effect from the methods' controllers and observer settings (a barrier pair:
same observer setting, another controller; an observer pair: same controller, with
against without observer; and the paper's own PBF/TBF pair when both are present).
:func:`analyse_case` compares the trajectories of one case sample by sample;
:func:`effects` splits the log tail-RMS ratio of PBF/TBF into an observer part and a
barrier part along either path; :func:`findings` turns the metrics into the statements of
the report. Nothing here simulates or writes files.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .case import Case
from .methods.registry import DEFAULT_MATRIX
from .results import (
    CaseAnalysis,
    CaseFindings,
    Claim,
    CompareSettings,
    Contrast,
    ControllerTerms,
    Degeneracy,
    EffectRatio,
    Effects,
    PairComparison,
    Violation,
    Winner,
)
from .simulation.layout import AXES
from .simulation.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from .methods.registry import MethodChoice

__all__ = [
    "DEFAULT_METHODS",
    "PAIRS",
    "PAPER_PAIR",
    "bound_kind",
    "contrasts",
    "pairings",
    "CompareSettings",
    "WINNER_METRICS",
    "analyse_case",
    "compare_pair",
    "controller_terms",
    "effects",
    "findings",
    "tail_margin",
]

#: Ids of the comparison's default columns (:data:`ubf_verify.methods.registry.DEFAULT_MATRIX`).
DEFAULT_METHODS: tuple[str, ...] = DEFAULT_MATRIX

#: The paper's own comparison (Section 4.1): its PBF against its TBF, method ids of the
#: registry. The Section 4.2 claims are about this pair; it changes barrier and observer.
PAPER_PAIR: tuple[str, str] = ("pbf", "tbf")

#: The pairs :func:`pairings` gives for the default matrix: (a, b, what the pair isolates).
PAIRS: tuple[tuple[str, str, str], ...] = (
    ("pbf", "tbf", "the paper's comparison (barrier and observer together)"),
    ("pbf", "tbf-obs", "barrier, with observer"),
    ("pbf-noobs", "tbf", "barrier, without observer"),
    ("pbf", "pbf-noobs", "observer, universal barrier"),
    ("tbf-obs", "tbf", "observer, traditional barrier"),
    ("pbf", "quadratic", "universal barrier against quadratic, with observer"),
    ("tbf-obs", "quadratic", "traditional barrier against quadratic, with observer"),
)


def pairings(specs: Sequence[MethodChoice]) -> list[tuple[str, str, str, str]]:
    """The pairs of the methods compared that isolate one effect: ``(a, b, kind, isolates)``.

    - ``"paper"``: the paper's PBF against its TBF (:data:`PAPER_PAIR`), when both are there;
    - ``"barrier"``: two different controllers with the same observer setting, in the order
      given (``a`` the earlier);
    - ``"observer"``: one controller with against without observer.

    Parameters
    ----------
    specs : sequence of MethodChoice
        The columns of the comparison, in report order.
    """
    ids = [s.id for s in specs]
    out: list[tuple[str, str, str, str]] = []
    if all(p in ids for p in PAPER_PAIR):
        out.append((*PAPER_PAIR, "paper", "the paper's comparison (barrier and observer together)"))
    for observer in (True, False):
        group = [s for s in specs if s.observer == observer]
        for i, a in enumerate(group):
            for b in group[i + 1 :]:
                if a.method != b.method:
                    out.append((a.id, b.id, "barrier",
                                f"barrier ({a.barrier} against {b.barrier}), observer "
                                f"{'on' if observer else 'off'}"))  # fmt: skip
    for i, a in enumerate(specs):
        for b in specs[i + 1 :]:
            if a.method == b.method and a.observer != b.observer:
                on, off = (a, b) if a.observer else (b, a)
                out.append((on.id, off.id, "observer", f"observer, {a.barrier} barrier"))
    return out


def bound_kind(case: Case) -> str:
    """What the case's bounds are, over its bounded axes.

    Returns
    -------
    str
        ``"none"`` (no finite bound), else ``"symmetric"`` or ``"asymmetric"`` (``k_l = k_u``
        on every bounded axis at 64 times over the horizon, or not) joined with
        ``"time-varying"`` or ``"constant"``.
    """
    t = np.linspace(0.0, float(case.t_final), 64)
    lo = case.lower.jet(t)[:, 0, :]
    up = case.upper.jet(t)[:, 0, :]
    finite = np.isfinite(lo) | np.isfinite(up)
    if not finite.any():
        return "none"
    cols = finite.all(axis=0)
    lo, up = lo[:, cols], up[:, cols]
    symmetric = bool(np.array_equal(lo, up))
    varying = bool(np.any(np.ptp(np.where(np.isfinite(lo), lo, 0.0), axis=0) > 0)
                   or np.any(np.ptp(np.where(np.isfinite(up), up, 0.0), axis=0) > 0))  # fmt: skip
    return f"{'symmetric' if symmetric else 'asymmetric'}, " + (
        "time-varying" if varying else "constant"
    )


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


def controller_terms(traj: Trajectory) -> ControllerTerms:
    """Largest values of the barrier-dependent terms of a run over the whole run.

    ``max_abs_V1_minus_quadratic`` is against ``sum z1_i^2 / 2`` and
    ``max_abs_Upsilon_minus_z1`` is 0 when the cross term equals the quadratic one.
    """
    return ControllerTerms(
        max_abs_V1=float(np.max(np.abs(traj.V1))),
        max_abs_V1_minus_quadratic=float(
            np.max(np.abs(traj.V1 - 0.5 * np.sum(traj.z1**2, axis=1)))
        ),
        max_abs_Upsilon=_max_abs(traj.Upsilon),
        max_abs_Upsilon_minus_z1=_max_abs(traj.Upsilon - traj.z1),
        max_abs_n=_max_abs(traj.n),
        max_abs_Hbar1=_max_abs(traj.Hbar1),
        max_abs_z1=_max_abs(traj.z1),
    )


def compare_pair(
    a: Trajectory,
    b: Trajectory,
    window: float,
    ids: tuple[str, str] = ("a", "b"),
    isolates: str = "",
    kind: str = "",
) -> PairComparison:
    """Sample-by-sample comparison of two runs of one case on their common samples.

    Parameters
    ----------
    a, b : Trajectory
        Runs on the same output grid (a run that stopped early is compared up to its end).
    window : float
        Initial phase [s]: ``rel_rms_tau_initial`` is over ``t < window``,
        ``rel_rms_tau_after`` over ``t >= window``.
    ids : tuple of str
        Method ids of ``a`` and ``b``, for the result.
    isolates : str
        What the pair isolates, for the result.
    kind : str
        ``"barrier"``, ``"observer"`` or ``"paper"`` (see :func:`pairings`).

    Returns
    -------
    PairComparison
        Relative RMS differences of ``tau`` (see :func:`_rel_rms_diff`), largest
        differences of ``tau`` and ``eta``, RMS of ``z1`` over ``t < window``, ``t_common``.
    """
    n = min(a.t.size, b.t.size)
    t = a.t[:n]
    ta, tb = a.tau[:n], b.tau[:n]
    early, late = t < window, t >= window
    return PairComparison(
        a=ids[0],
        b=ids[1],
        isolates=isolates,
        rel_rms_tau_initial=_rel_rms_diff(ta[early], tb[early]),
        rel_rms_tau_after=_rel_rms_diff(ta[late], tb[late]),
        max_abs_tau_diff=_max_abs(ta - tb),
        max_abs_eta_diff=_max_abs(a.eta[:n] - b.eta[:n]),
        rms_z1_initial=[
            [float(v) for v in _rms(a.z1[:n][early])] if early.any() else None,
            [float(v) for v in _rms(b.z1[:n][early])] if early.any() else None,
        ],
        t_common=float(t[-1]),
        kind=kind,
    )


def tail_margin(traj: Trajectory) -> list[float | None]:
    """Smallest normalised margin ``1 - |E_i|`` over the tail ``t >= tail_start`` [-].

    ``None`` on an axis without bounds or when the run did not reach the tail. The
    whole-run value of :mod:`ubf_verify.simulation.metrics` is usually set at ``t = 0`` by the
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
    case: Case,
    trajs: dict[str, Trajectory],
    settings: CompareSettings,
    pairs: Sequence[tuple[str, str, str, str]] | None = None,
) -> CaseAnalysis:
    """Controller terms of every run and the sample-by-sample comparison of each pair.

    ``pairs`` are those of :func:`pairings` (``(a, b, kind, isolates)``); default the
    :data:`PAIRS` of the default matrix present in ``trajs``.
    """
    t_final = next(iter(trajs.values())).settings.t_final
    window = settings.window(t_final)
    if pairs is None:
        kinds = ("paper", "barrier", "barrier", "observer", "observer", "barrier", "barrier")
        pairs = [(a, b, k, what) for (a, b, what), k in zip(PAIRS, kinds, strict=True)]
    compared = [
        compare_pair(trajs[a], trajs[b], window, (a, b), what, kind)
        for a, b, kind, what in pairs
        if a in trajs and b in trajs
    ]
    return CaseAnalysis(
        case=case.name,
        bounded=_bounded(case),
        initial_window=window,
        terms={mid: controller_terms(tr) for mid, tr in trajs.items()},
        pairs=compared,
        bounds=bound_kind(case),
    )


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


def effects(by_id: dict[str, dict]) -> Effects:
    """Separated effects on the tail RMS error of one case (ratios < 1: the first is better).

    ``paper = pbf / tbf`` factors exactly along two paths:
    ``paper = observer_traditional * barrier_with_observer``
    ``= barrier_without_observer * observer_universal``, with

    - ``barrier_with_observer = pbf / tbf-obs``, ``barrier_without_observer = pbf-noobs / tbf``;
    - ``observer_universal = pbf / pbf-noobs``, ``observer_traditional = tbf-obs / tbf``.

    Returns
    -------
    Effects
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
    ratios: dict[str, EffectRatio] = {}
    for name, (a, b) in defs.items():
        r = _ratio(g(a), g(b))
        ratios[name] = EffectRatio(a, b, r, None if r is None else _gmean(r))
    share: dict[str, float | None] = {}
    total = ratios["paper"].gmean
    for path, obs in (
        ("observer_first", "observer_traditional"),
        ("barrier_first", "observer_universal"),
    ):
        o = ratios[obs].gmean
        if total is None or o is None or abs(np.log(total)) < np.log(1.01):
            share[path] = None
        else:
            share[path] = float(np.log(o) / np.log(total))
    mags: dict[str, float | None] = {}
    for kind, keys in (
        ("observer", ("observer_universal", "observer_traditional")),
        ("barrier", ("barrier_with_observer", "barrier_without_observer")),
    ):
        vals = [ratios[k].gmean for k in keys]
        mags[kind] = None if None in vals else float(np.mean(np.abs(np.log(vals))))
    if None in mags.values():
        dominant = None
    else:
        dominant = "observer" if mags["observer"] > mags["barrier"] else "barrier"
    return Effects(ratios=ratios, observer_share=share, magnitude=mags, dominant=dominant)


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


def _claims(
    case_runs: dict[str, dict], analysis: CaseAnalysis, settings: CompareSettings
) -> dict[str, Claim]:
    """Verdicts on the three claims of the paper's Section 4.2 for one case.

    The claims compare the paper's PBF with its TBF (the ``"paper"`` pair of the analysis);
    without that pair there is nothing to judge and the result is empty. An axis counts for
    "more precise" only when its ratio is below ``1 - settings.tie`` (a tie is no gain).
    """
    pair = next((p for p in analysis.pairs if p.kind == "paper"), None)
    if pair is None or pair.a not in case_runs or pair.b not in case_runs:
        return {}
    a_id, b_id = pair.a, pair.b
    pa, pb = case_runs[a_id], case_runs[b_id]
    out: dict[str, Claim] = {}
    if not analysis.bounded:
        out["inside_bounds"] = Claim("not applicable", {"detail": "the case has no bounds"})
    else:
        crossed = [mid for mid, m in ((a_id, pa), (b_id, pb)) if m["violated"]]
        out["inside_bounds"] = Claim(
            "reproduces" if not crossed else "does not reproduce",
            {
                "crossed": crossed,
                "max_abs_E": {a_id: max(pa["max_abs_E"]), b_id: max(pb["max_abs_E"])},
            },
        )
    ratio = _ratio(pa, pb)
    if ratio is None or any(r is None for r in ratio):
        out["pbf_more_precise"] = Claim("undetermined", {"ratio": ratio})
    else:
        better = [AXES[i] for i, r in enumerate(ratio) if r < 1.0 - settings.tie]
        verdict = (
            "reproduces"
            if len(better) == 3
            else "does not reproduce"
            if not better
            else "partly reproduces"
        )
        out["pbf_more_precise"] = Claim(
            verdict, {"ratio": ratio, "better_axes": better, "tie": settings.tie}
        )
    after, initial = pair.rel_rms_tau_after, pair.rel_rms_tau_initial
    if any(v is None for v in after):
        verdict = "undetermined"
    else:
        equal = [AXES[i] for i, v in enumerate(after) if v <= settings.almost_equal]
        larger_early = all(i is not None and i > a for i, a in zip(initial, after, strict=True))
        verdict = (
            "reproduces"
            if len(equal) == 3 and larger_early
            else "partly reproduces"
            if equal
            else "does not reproduce"
        )
    out["inputs_almost_equal"] = Claim(
        verdict,
        {
            "rel_rms_after": after,
            "rel_rms_initial": initial,
            "threshold": settings.almost_equal,
            "window": analysis.initial_window,
        },
    )
    return out


#: Largest barrier-term deviation still read as "equal" in :func:`_degeneracy` [-].
_TERMS_EQUAL = 1e-9


def _degeneracy(analysis: CaseAnalysis) -> Degeneracy | None:
    """For a case without bounds: what each method's controller became, from its terms."""
    if analysis.bounded:
        return None
    became = {}
    for mid, t in analysis.terms.items():
        scale = max(1.0, max(t.max_abs_z1))
        if (max(t.max_abs_Upsilon_minus_z1) <= _TERMS_EQUAL * scale
                and t.max_abs_V1_minus_quadratic <= _TERMS_EQUAL * scale**2):  # fmt: skip
            became[mid] = "quadratic backstepping"
        elif t.max_abs_V1 == 0.0 and max(t.max_abs_Upsilon) == 0.0:
            became[mid] = "no barrier and no cross term"
        else:
            became[mid] = "other"
    return Degeneracy(terms=analysis.terms, became=became)


def contrasts(
    case_runs: dict[str, dict], analysis: CaseAnalysis, settings: CompareSettings
) -> list[Contrast]:
    """Tail-RMS ratio of every pair of the analysis and the better method beyond the tie."""
    out = []
    tie = settings.tie
    for p in analysis.pairs:
        r = _ratio(case_runs.get(p.a), case_runs.get(p.b))
        g = None if r is None else _gmean(r)
        if r is None or g is None or any(v is None for v in r):
            better = None
        elif any(v < 1.0 - tie for v in r) and any(v > 1.0 + tie for v in r):
            better = "mixed"
        elif abs(g - 1.0) <= tie:
            better = "tie"
        else:
            better = p.a if g < 1.0 else p.b
        out.append(Contrast(p.kind, p.a, p.b, p.isolates, r, g, better, tie))
    return out


def findings(
    runs: list[dict], analyses: dict[str, CaseAnalysis], settings: CompareSettings | None = None
) -> dict[str, CaseFindings]:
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
    dict of CaseFindings
        Per case name: ``winners`` (per metric: best value and the method ids that
        reach it within ``settings.tie``), ``closest_approach`` (smallest tail margin
        and the methods that reach it), ``claims``, ``effects``, ``violations`` and,
        for cases without bounds, ``degeneracy``.
    """
    settings = settings or CompareSettings()
    out: dict[str, CaseFindings] = {}
    for name, analysis in analyses.items():
        case_runs = [m for m in runs if m["case"] == name]
        by_id = {m["method_id"]: m for m in case_runs}
        winners = {}
        for key, label, value, lower in WINNER_METRICS:
            best, ids = _winners(case_runs, value, lower, settings.tie)
            winners[key] = Winner(best, ids, label)
        margin = next(fn for k, _, fn, _ in WINNER_METRICS if k == "min_normalized_margin_tail")
        best, ids = _winners(case_runs, margin, True, settings.tie)
        out[name] = CaseFindings(
            winners=winners,
            closest_approach=Winner(best, ids),
            claims=_claims(by_id, analysis, settings),
            effects=effects(by_id),
            violations=[
                Violation(m["method_id"], m["axis_violation"], m["t_violation"])
                for m in case_runs
                if m["violated"]
            ],
            degeneracy=_degeneracy(analysis),
            contrasts=contrasts(by_id, analysis, settings),
        )
    return out
