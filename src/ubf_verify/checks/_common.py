"""Shared machinery of the claim checks: the result record, searches, intervals, simulations.

Nothing here decides a verdict on its own; each claim module combines these pieces and states
its tolerances in the evidence it returns.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from mpmath import mpf

from ..interval import workprec
from ..methods.barrier import BARRIERS
from ._subject import Subject, resolve_subject

if TYPE_CHECKING:  # pragma: no cover
    from ..case import Case
    from ..methods.registry import Method
    from ..simulation.trajectory import Trajectory

__all__ = [
    "BARRIER_NAMES",
    "REFERENCES",
    "VERDICTS",
    "CheckResult",
    "Progress",
    "SearchOutcome",
    "Subject",
    "backend_for",
    "hypothesis_search",
    "interval_precision",
    "iv_sign",
    "method_for",
    "resolve_subject",
    "simulate_each",
    "simulate_many",
    "workprec",
]

Verdict = Literal["proven", "certified", "passed", "failed", "inconclusive"]

#: Allowed verdicts: ``proven`` (symbolic proof), ``certified`` (rigorous interval proof),
#: ``passed`` (tested, no counterexample), ``failed`` (counterexample), ``inconclusive``.
VERDICTS: tuple[str, ...] = ("proven", "certified", "passed", "failed", "inconclusive")

#: Allowed references to the paper.
REFERENCES: tuple[str, ...] = (
    "Theorem 1 (9)",
    "Theorem 1 (10)",
    "Theorem 1 (10) certified",
    "Remark 2",
    "Remark 3",
    "(15)",
    "(22)",
    "(22) along trajectories",
    "Theorem 2 invariance",
    "Theorem 2 (35)",
    "barrier property (8)",
    "Theorem 2 exponential stability",
    "Theorem 2 (35) tightness",
    "Section 4.2 symmetric constraints",
    "Section 4.2 no constraint",
    "Theorem 2 (32) certified",
    "Theorem 2 ultimate bound certified",
    "Theorem 2 under actuator limits",
)

#: Built-in barrier names a check can be run for (besides method ids and method files).
BARRIER_NAMES: tuple[str, ...] = BARRIERS

#: Progress callback: receives one short message.
Progress = Callable[[str], None]


def _short(value: Any, width: int | None) -> str:
    text = value if isinstance(value, str) else json.dumps(value, default=str)
    return text if width is None or len(text) <= width else text[: width - 3] + "..."


@dataclass
class CheckResult:
    """Outcome of checking one claim of the paper for one barrier.

    Attributes
    ----------
    claim : str
        The claim, one sentence.
    reference : str
        Where the paper states it, one of :data:`REFERENCES`.
    barrier : str
        The barrier's name (``"universal"``, ``"traditional"``, ``"tangent"``, a method
        file's barrier name, ...).
    verdict : str
        One of :data:`VERDICTS`.
    evidence : dict
        Examples tried, seed, worst slack and where, settings and tolerances used.
    counterexample : dict or None
        A witness that refutes the claim, when the verdict is ``"failed"``.
    claim_id : str
        Short id of the claim (a key of :data:`ubf_verify.checks.CLAIMS`).
    """

    claim: str
    reference: str
    barrier: str
    verdict: Verdict
    evidence: dict[str, Any] = field(default_factory=dict)
    counterexample: dict[str, Any] | None = None
    claim_id: str = ""

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ValueError(f"unknown reference {self.reference!r}; allowed: {REFERENCES}")
        if self.verdict not in VERDICTS:
            raise ValueError(f"unknown verdict {self.verdict!r}; allowed: {VERDICTS}")

    @property
    def failed(self) -> bool:
        """Whether the claim was refuted."""
        return self.verdict == "failed"

    def __repr__(self) -> str:
        """One line: claim, reference, barrier, verdict and the evidence in short."""
        return (f"<CheckResult {self.claim_id or '?'} ({self.reference}), {self.barrier}: "
                f"{self.verdict}; {self.evidence_summary(width=100)}>")  # fmt: skip

    def evidence_summary(self, width: int | None = 160) -> str:
        """One line of evidence for tables: the finding, or the budget that was tried.

        ``width=None`` keeps the whole text. The finding of an ``inconclusive`` verdict (why
        it is not decided) is never shortened, whatever ``width``.
        """
        if self.verdict == "inconclusive":
            width = None
        e = self.evidence
        if "finding" in e:
            return _short(e["finding"], width)
        keys = ("examples_per_side", "examples", "boxes", "runs", "horizon_s", "samples", "delta",
                "seed")  # fmt: skip
        parts = [f"{k}={e[k]}" for k in keys if k in e]
        return ", ".join(parts) or _short(e, width)

    def worst_summary(self, width: int = 120) -> str:
        """One line for tables: the counterexample, or the tightest case tried."""
        if self.counterexample:
            return _short(self.counterexample, width)
        e = self.evidence
        sides = {s: e[s]["worst"] for s in ("lower", "upper")
                 if isinstance(e.get(s), dict) and e[s].get("worst")}  # fmt: skip
        if sides:
            return _short({s: {k: w[k] for k in ("E", "k", "slack") if k in w}
                           for s, w in sides.items()}, width)  # fmt: skip
        for key in ("worst", "where"):
            if e.get(key):
                w = {k: v for k, v in e[key].items() if k not in ("case_toml", "lower", "upper")}
                return _short(w, width)
        return "-"

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe plain data (non-finite floats become ``None``)."""
        from ..files import to_jsonable

        return to_jsonable(
            {
                "id": self.claim_id,
                "claim": self.claim,
                "reference": self.reference,
                "barrier": self.barrier,
                "verdict": self.verdict,
                "evidence": self.evidence,
                "counterexample": self.counterexample,
            }
        )


def check_barrier_name(barrier: Any) -> str:
    """Validate what a check is given as ``barrier`` and return the barrier's name.

    Raises
    ------
    UserInputError
        If ``barrier`` names no built-in barrier, built-in method or readable method file.
    """
    return resolve_subject(barrier).name


def method_for(barrier: Any) -> Method:
    """The controller built on ``barrier``: ``pbf`` (17), (28) for the universal barrier,
    ``tbf`` (39)-(40) for the traditional one, a method file's own law for its barrier."""
    return resolve_subject(barrier).method


# ----------------------------------------------------------------------------------------------
# Interval arithmetic helpers
# ----------------------------------------------------------------------------------------------


def interval_precision(E: float, base: int = 96, order: int = 2) -> int:
    """Working precision [bits] for an interval evaluation near ``E``.

    The differences of Theorem 1 are of relative size ``E^order`` near ``E = 0`` (``order =
    2`` for the universal barrier), so the precision grows with ``order |log2 E|``.
    """
    if E == 0.0 or not math.isfinite(E):
        return base
    return base + int(1.1 * max(2, order) * max(0.0, -math.log2(abs(E))))


def iv_sign(x: Any) -> int | None:
    """``1`` if the interval ``x`` is ``> 0``, ``0`` if it is ``[0, 0]``, ``-1`` if ``< 0``.

    ``None`` when the interval contains ``0`` and another number (undecided).
    """
    lo, hi = mpf(x.a), mpf(x.b)
    if lo > 0:
        return 1
    if hi < 0:
        return -1
    if lo == 0 and hi == 0:
        return 0
    return None


# ----------------------------------------------------------------------------------------------
# Property search with hypothesis
# ----------------------------------------------------------------------------------------------


@dataclass
class SearchOutcome:
    """Result of :func:`hypothesis_search`.

    Attributes
    ----------
    tried : int
        Examples evaluated (including shrinking).
    worst : dict or None
        The example with the smallest relative slack among those that satisfied the
        property, with that slack.
    counterexample : dict or None
        The shrunk failing example (``None`` if none was found).
    undecided : list of dict
        Examples whose sign could not be decided at the largest precision tried.

    Notes
    -----
    ``worst["relative_slack"]`` is whatever number ``evaluate`` returns for ranking (smaller is
    tighter), e.g. a logarithm.
    """

    tried: int = 0
    worst: dict[str, Any] | None = None
    counterexample: dict[str, Any] | None = None
    undecided: list[dict[str, Any]] = field(default_factory=list)


class _Refuted(AssertionError):
    """Raised inside the property when an example refutes it."""


def hypothesis_search(
    strategy: Any,
    evaluate: Callable[[Any], tuple[str, float, dict[str, Any]]],
    *,
    examples: int,
    seed: int,
) -> SearchOutcome:
    """Search ``strategy`` for an example that refutes a property.

    Parameters
    ----------
    strategy : hypothesis strategy
        Draws the examples.
    evaluate : callable
        ``evaluate(example) -> (status, relative_slack, info)`` with status ``"ok"``,
        ``"fail"`` (a counterexample, decided rigorously) or ``"undecided"``.
    examples : int
        ``max_examples`` of the search (hypothesis adds shrinking calls after a failure).
    seed : int
        Seed of the search; the outcome is a deterministic function of it.

    Returns
    -------
    SearchOutcome
    """
    from hypothesis import HealthCheck, Phase, Verbosity, given, settings
    from hypothesis import seed as hseed

    out = SearchOutcome()

    @settings(
        max_examples=max(1, int(examples)), database=None, deadline=None,
        verbosity=Verbosity.quiet, suppress_health_check=list(HealthCheck),
        phases=(Phase.generate, Phase.shrink), derandomize=False, print_blob=False,
    )  # fmt: skip
    @hseed(int(seed))
    @given(strategy)
    def prop(example: Any) -> None:
        out.tried += 1
        status, slack, info = evaluate(example)
        if status == "fail":
            out.counterexample = info
            raise _Refuted
        if status == "undecided":
            if len(out.undecided) < 5:
                out.undecided.append(info)
            return
        if out.worst is None or slack < out.worst["relative_slack"]:
            out.worst = {**info, "relative_slack": slack}

    try:
        prop()
    except _Refuted:
        pass
    return out


# ----------------------------------------------------------------------------------------------
# Simulations
# ----------------------------------------------------------------------------------------------


def backend_for(method: Method | str) -> str:
    """How :func:`simulate_many` runs ``method`` (recorded in the evidence)."""
    return "ensemble backend, barrier kernels generated from the definition"


def simulate_each(
    cases: Sequence[Case],
    method: Method | str,
    observer: bool | None,
    *,
    t_final: float,
    dt: float = 0.05,
    progress: Progress | None = None,
) -> Iterator[Trajectory]:
    """Simulate several cases (each with its own initial state) with one controller.

    Runs them as one ensemble (:func:`ubf_verify.simulation.simulate_ensemble`, the compiled
    backend: each member with its own step sizes) and yields the trajectories one at a time,
    in the order of ``cases``, so that a claim over many long runs keeps one trajectory in
    memory, not all of them.

    Parameters
    ----------
    cases : sequence of Case
        The cases, initial states included.
    method : Method or str
        The controller (a Method, a built-in id or a method file).
    observer : bool or None
        Observer setting (``None``: the method's default).
    t_final : float
        Horizon [s].
    dt : float
        Output sample spacing [s].
    progress : callable, optional
        Receives one message before the simulations start.

    Yields
    ------
    Trajectory
    """
    from ..methods.registry import load_method

    cases = list(cases)
    m = load_method(method)
    if progress is not None:
        what = "with" if observer else ("default" if observer is None else "without")
        progress(f"simulating {len(cases)} run(s) of {m.name} ({what} observer), {t_final:g} s, "
                 f"{backend_for(m)}")  # fmt: skip
    from ..simulation import simulate_ensemble

    result = simulate_ensemble(cases, m, observer, t_final=t_final, dt=dt)
    for i in range(len(result)):
        yield result.trajectory(i)


def simulate_many(
    cases: Sequence[Case], method: Method | str, observer: bool | None, **options: Any
) -> list[Trajectory]:
    """The trajectories of :func:`simulate_each` as a list (same parameters: ``t_final``
    [s], ``dt`` [s] and ``progress`` as keywords)."""
    return list(simulate_each(cases, method, observer, **options))
