"""Typed results of a comparison, shared by the layer that computes and the one that words them.

:mod:`ubf_verify.analysis` fills these from the runs, :mod:`ubf_verify.compare`
gathers them into a :class:`CompareResult`, and :mod:`ubf_verify.report` only
reads them; so they live below all three. Every type has ``as_dict()``, the
plain data written to ``findings.json`` (key order and content as the file has
always had). Per-axis values are lists ``[x, y, psi]`` (``[u, v, r]`` for
``tau``); a value that does not exist is ``None``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .case import Case

__all__ = [
    "CaseAnalysis",
    "CaseFindings",
    "CheckReport",
    "Claim",
    "CompareResult",
    "CompareSettings",
    "ControllerTerms",
    "Degeneracy",
    "Contrast",
    "EffectRatio",
    "Effects",
    "PairComparison",
    "Violation",
    "Winner",
]

PerAxis = list[float | None]


def _field_values(result: Any) -> dict[str, Any]:
    """Field name -> value of a dataclass, in the order of its fields."""
    return {f.name: getattr(result, f.name) for f in fields(result)}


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
        Relative difference within which two values are a tie [-]: a metric's winner, the
        better method of a pair and an axis on which a claim "reproduces" are named only
        beyond it (two runs of methods that differ by less are reported as a tie).
    """

    initial_window: float | None = None
    almost_equal: float = 0.10
    tie: float = 0.02

    def window(self, t_final: float) -> float:
        """Initial window for a horizon ``t_final`` [s]."""
        if self.initial_window is not None:
            return float(self.initial_window)
        return min(10.0, 0.1 * float(t_final))


@dataclass(frozen=True)
class ControllerTerms:
    """Largest values of the barrier-dependent terms along one run: what the controller became.

    Attributes
    ----------
    max_abs_V1 : float
        ``max |V1|`` [-].
    max_abs_V1_minus_quadratic : float
        ``max |V1 - sum z1_i^2 / 2|``.
    max_abs_Upsilon, max_abs_Upsilon_minus_z1, max_abs_n, max_abs_Hbar1, max_abs_z1 : list
        Per axis (``Upsilon - z1`` is 0 when the cross term equals the quadratic one).
    """

    max_abs_V1: float
    max_abs_V1_minus_quadratic: float
    max_abs_Upsilon: list[float]
    max_abs_Upsilon_minus_z1: list[float]
    max_abs_n: list[float]
    max_abs_Hbar1: list[float]
    max_abs_z1: list[float]

    def as_dict(self) -> dict[str, Any]:
        return _field_values(self)


@dataclass(frozen=True)
class PairComparison:
    """Sample-by-sample comparison of two runs ``a`` and ``b`` of one case.

    Attributes
    ----------
    a, b : str
        Method ids.
    isolates : str
        What the pair isolates (barrier, observer or both).
    rel_rms_tau_initial, rel_rms_tau_after : list
        Relative RMS difference of ``tau`` before and after the initial window [-].
    max_abs_tau_diff : list
        Largest ``|tau_a - tau_b|`` [N, N, N m].
    max_abs_eta_diff : list
        Largest ``|eta_a - eta_b|`` [m, m, rad].
    rms_z1_initial : list
        RMS of ``z1`` over the initial window for a and b (each per axis or ``None``).
    t_common : float
        End of the common samples [s].
    kind : str
        ``"barrier"`` (same observer setting, another controller), ``"observer"`` (same
        controller, with against without observer) or ``"paper"`` (the paper's PBF against
        its TBF: both change); see :func:`ubf_verify.analysis.pairings`.
    """

    a: str
    b: str
    isolates: str
    rel_rms_tau_initial: PerAxis
    rel_rms_tau_after: PerAxis
    max_abs_tau_diff: list[float]
    max_abs_eta_diff: list[float]
    rms_z1_initial: list[list[float] | None]
    t_common: float
    kind: str = ""

    def as_dict(self) -> dict[str, Any]:
        # the file has always named the kind right after the pair
        return {"a": self.a, "b": self.b, "kind": self.kind} | _field_values(self)


@dataclass(frozen=True)
class CaseAnalysis:
    """Controller terms of every run of one case and the comparisons of its pairs.

    Attributes
    ----------
    case : str
        Case name.
    bounded : bool
        Whether the case has a finite bound on some axis.
    bounds : str
        What the bounds are: ``"none"``, ``"symmetric, time-varying"``, ``"symmetric,
        constant"``, ``"asymmetric, time-varying"``, ``"asymmetric, constant"`` (over the
        bounded axes; see :func:`ubf_verify.analysis.bound_kind`).
    initial_window : float
        Initial phase excluded from the input comparison [s].
    terms : dict
        Method id -> :class:`ControllerTerms`.
    pairs : list of PairComparison
        The pairs present in the matrix.
    """

    case: str
    bounded: bool
    initial_window: float
    terms: dict[str, ControllerTerms]
    pairs: list[PairComparison]
    bounds: str = ""

    def pair(self, a: str, b: str) -> PairComparison | None:
        """The comparison of ``a`` against ``b``, if both ran."""
        return next((p for p in self.pairs if (p.a, p.b) == (a, b)), None)

    def as_dict(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "bounded": self.bounded,
            "bounds": self.bounds,
            "initial_window": self.initial_window,
            "terms": {mid: t.as_dict() for mid, t in self.terms.items()},
            "pairs": [p.as_dict() for p in self.pairs],
        }


@dataclass(frozen=True)
class EffectRatio:
    """Tail-RMS ratio of method ``a`` over method ``b`` (< 1: ``a`` is more precise).

    ``per_axis`` is ``None`` when a run is missing; ``gmean`` is the geometric mean over
    the axes (``None`` unless every axis has a positive ratio).
    """

    a: str
    b: str
    per_axis: PerAxis | None
    gmean: float | None

    def as_dict(self) -> dict[str, Any]:
        return {"a": self.a, "b": self.b, "per_axis": self.per_axis, "gmean": self.gmean}


@dataclass(frozen=True)
class Contrast:
    """Tail-RMS ratio of one pair of methods and which of the two tracks better.

    Attributes
    ----------
    kind : str
        ``"barrier"``, ``"observer"`` or ``"paper"`` (as :attr:`PairComparison.kind`).
    a, b : str
        Method ids; the ratio is ``a / b`` (< 1: ``a`` has the smaller tail error).
    isolates : str
        What the pair isolates, in words.
    per_axis : list or None
        ``rms_tail(a) / rms_tail(b)`` per axis x, y, psi [-].
    gmean : float or None
        Geometric mean of ``per_axis`` over the axes [-].
    better : str or None
        ``"mixed"`` when one axis favours ``a`` and another ``b``, each beyond the tie
        tolerance; else ``"tie"`` when the geometric mean is within the tolerance of 1, else
        ``a`` or ``b``, whichever has the smaller error; ``None`` when a ratio does not exist.
    tie : float
        The tolerance used [-] (:attr:`CompareSettings.tie`).
    """

    kind: str
    a: str
    b: str
    isolates: str
    per_axis: PerAxis | None
    gmean: float | None
    better: str | None
    tie: float

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "a": self.a, "b": self.b, "isolates": self.isolates,
                "per_axis": self.per_axis, "gmean": self.gmean, "better": self.better,
                "tie": self.tie}  # fmt: skip


@dataclass(frozen=True)
class Effects:
    """The PBF/TBF tail-RMS ratio of one case, split into observer and barrier effects.

    Attributes
    ----------
    ratios : dict
        ``paper``, ``barrier_with_observer``, ``barrier_without_observer``,
        ``observer_universal``, ``observer_traditional`` -> :class:`EffectRatio`.
    observer_share : dict
        ``observer_first`` / ``barrier_first`` -> fraction of ``log(paper)`` due to the
        observer along that path, or ``None``.
    magnitude : dict
        ``observer`` / ``barrier`` -> mean ``|log gmean|`` of its two ratios, or ``None``.
    dominant : str or None
        ``"observer"`` or ``"barrier"``.
    """

    ratios: dict[str, EffectRatio]
    observer_share: dict[str, float | None]
    magnitude: dict[str, float | None]
    dominant: str | None

    def as_dict(self) -> dict[str, Any]:
        return {
            **{name: r.as_dict() for name, r in self.ratios.items()},
            "observer_share": dict(self.observer_share),
            "magnitude": dict(self.magnitude),
            "dominant": self.dominant,
        }


@dataclass(frozen=True)
class Winner:
    """Best value of one metric in one case and the methods that reach it (within the tie)."""

    best: float | None
    methods: list[str]
    label: str | None = None

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {} if self.label is None else {"label": self.label}
        return {**out, "best": self.best, "methods": self.methods}


@dataclass(frozen=True)
class Claim:
    """Verdict on one claim of the paper's Section 4.2, with the numbers behind it.

    ``verdict`` is ``reproduces``, ``partly reproduces``, ``does not reproduce``,
    ``undetermined`` or ``not applicable``; ``evidence`` holds the claim's own numbers
    (ratios, thresholds, crossed methods), written after the verdict.
    """

    verdict: str
    evidence: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, **self.evidence}


@dataclass(frozen=True)
class Violation:
    """A run that crossed its constraint: method id, axis name and time [s]."""

    method_id: str
    axis: str | None
    t: float | None

    def as_dict(self) -> dict[str, Any]:
        return {"method_id": self.method_id, "axis": self.axis, "t": self.t}


@dataclass(frozen=True)
class Degeneracy:
    """For a case without bounds: what each method's controller became.

    ``terms`` are the largest barrier terms along each run; ``became`` says, per method id,
    what they show: ``"quadratic backstepping"`` (``Upsilon = z1`` and ``V1 = sum z1^2/2``
    along the run, to ``1e-9``), ``"no barrier and no cross term"`` (``V1 = 0`` and
    ``Upsilon = 0``: the law lost its z1 part) or ``"other"``.
    """

    terms: dict[str, ControllerTerms]
    became: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"terms": {mid: t.as_dict() for mid, t in self.terms.items()},
                "became": dict(self.became)}  # fmt: skip


@dataclass(frozen=True)
class CaseFindings:
    """Findings of one case, computed from the metrics and the analysis only.

    Attributes
    ----------
    winners : dict
        Metric key -> :class:`Winner` (with its label).
    closest_approach : Winner
        Smallest tail margin and the methods that reach it.
    claims : dict
        ``inside_bounds``, ``pbf_more_precise``, ``inputs_almost_equal`` -> :class:`Claim`
        (those that apply).
    effects : Effects
        The paper's PBF/TBF ratio split into barrier and observer effects (ratios that do
        not exist for the methods compared are ``None``).
    contrasts : list of Contrast
        Every barrier, observer and paper pair of the methods compared, with the better one.
    violations : list of Violation
        Runs that crossed.
    degeneracy : Degeneracy or None
        For a case without bounds.
    """

    winners: dict[str, Winner]
    closest_approach: Winner
    claims: dict[str, Claim]
    effects: Effects
    violations: list[Violation]
    degeneracy: Degeneracy | None
    contrasts: list[Contrast] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "winners": {k: w.as_dict() for k, w in self.winners.items()},
            "closest_approach": self.closest_approach.as_dict(),
            "claims": {k: c.as_dict() for k, c in self.claims.items()},
            "effects": self.effects.as_dict(),
            "contrasts": [c.as_dict() for c in self.contrasts],
            "violations": [v.as_dict() for v in self.violations],
            "degeneracy": None if self.degeneracy is None else self.degeneracy.as_dict(),
        }


@dataclass(frozen=True)
class CheckReport:
    """Claim-check verdicts of one case in a comparison.

    ``status`` is ``run``, ``not run`` or ``failed``; ``results`` holds one row per claim
    and barrier of the methods compared (``id``, ``claim``, ``reference``, ``barrier``,
    ``verdict``, ``expected``: the verdict the built-in expectation ``paper`` records,
    ``claimed_by_paper``: whether that expectation covers the barrier at all, ``evidence``,
    ``counterexample``: one line, ``counterexample_data``: the counterexample itself);
    ``note`` says why nothing ran, or what failed.
    """

    status: str
    results: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"status": self.status, "results": self.results, "note": self.note}

    def __repr__(self) -> str:
        verdicts = ", ".join(f"{r.get('claim')}: {r.get('verdict')}" for r in self.results)
        return f"<CheckReport {self.status}: {verdicts or self.note or 'no results'}>"


@dataclass
class CompareResult:
    """What :func:`ubf_verify.compare.run_compare` produced.

    Attributes
    ----------
    runs : list of dict
        Metrics of every run (:func:`ubf_verify.simulation.metrics.trajectory_metrics` plus
        ``min_normalized_margin_tail``, ``method_id``, ``barrier``, ``case_title`` and
        ``case_source``): the rows of ``metrics.json``.
    analyses : dict
        Case name -> :class:`CaseAnalysis`.
    findings : dict
        Case name -> :class:`CaseFindings`.
    checks : dict
        Case name -> :class:`CheckReport`.
    cases : list of Case
        The cases, in order.
    methods : list of MethodChoice
        The columns (:class:`ubf_verify.methods.registry.MethodChoice`), in order.
    out_dir : Path
        Output folder.
    simulator : str
        The simulation function used.
    settings : CompareSettings
        Thresholds of the analysis.
    files : list of Path
        Every file written.
    timings : dict
        Wall-clock seconds of ``simulation``, ``checks``, ``figures``, ``report`` and ``total``.
    """

    runs: list[dict[str, Any]]
    analyses: dict[str, CaseAnalysis]
    findings: dict[str, CaseFindings]
    checks: dict[str, CheckReport]
    cases: list[Case]
    methods: list[Any]
    out_dir: Path
    simulator: str
    settings: CompareSettings = field(default_factory=CompareSettings)
    files: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def __repr__(self) -> str:
        """One line: cases, methods, runs, output folder (the data: ``runs``, ``analyses``)."""
        cases = ", ".join(c.name for c in self.cases)
        methods = ", ".join(str(getattr(m, "id", m)) for m in self.methods)
        return (f"<CompareResult {len(self.cases)} case(s) ({cases}) x {len(self.methods)} "
                f"method(s) ({methods}): {len(self.runs)} runs, {len(self.files)} files in "
                f"{self.out_dir}>")  # fmt: skip

    def findings_dict(self) -> dict[str, Any]:
        """The content of ``findings.json``."""
        return {
            "analyses": {name: a.as_dict() for name, a in self.analyses.items()},
            "findings": {name: f.as_dict() for name, f in self.findings.items()},
            "checks": {name: c.as_dict() for name, c in self.checks.items()},
        }
