"""Closed-loop runs for the trajectory claims: cases with drawn bounds and initial states.

Every trajectory claim simulates, by default, the case's whole horizon (``case.t_final``) and
:data:`DEFAULT_RUNS` runs: the case as given and variants whose initial states are drawn
strictly inside the constraint set (and, for ``invariance``, whose bounds are drawn from the
families of :func:`ubf_verify.strategies.sample_bound_functions`). The settings used are
recorded in each result's evidence as ``horizon_s`` and ``runs`` (:func:`run_settings`).
:func:`trajectory_claim` gives a claim's check its keyword interface (case, barrier, seed,
horizon, runs, progress) and hands it these settings as one :class:`ClaimRuns`.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..case import Case, load_case
from ..errors import UserInputError
from ..signals import VectorSignal
from ..strategies import sample_bound_functions, sample_initial_states
from ._common import CheckResult, Progress, backend_for, simulate_each
from ._subject import Subject, resolve_subject

if TYPE_CHECKING:  # pragma: no cover
    from ..simulation.trajectory import Trajectory

__all__ = [
    "BOUND_DRAWS",
    "DEFAULT_RUNS",
    "MAX_RUNS",
    "ClaimRuns",
    "drawn_cases",
    "horizon_for",
    "run_count",
    "run_settings",
    "split_runs",
    "tail_start_for",
    "trajectory_claim",
    "with_state",
]

#: Runs a trajectory claim simulates by default (the case's own and drawn ones, every
#: observer setting the claim uses counted).
DEFAULT_RUNS: int = 100
#: Largest accepted number of runs per claim (bounds a check's time and memory).
MAX_RUNS: int = 5000
#: Bound sets drawn for the claims that vary the bounds, cycling through the families
#: asymmetric/symmetric x time-varying/constant; the drawn initial states are spread over
#: them. Each distinct set of bound functions is one generated (compiled) loop module, so
#: this, not the number of runs, sets the compile time of a first run.
BOUND_DRAWS: int = 4


def horizon_for(case: Case, t_final: float | None) -> float:
    """Horizon of a trajectory claim [s]: ``t_final``, or the case's whole horizon."""
    return float(case.t_final) if t_final is None else float(t_final)


def tail_start_for(case: Case, horizon: float) -> float:
    """Start of the tail window [s]: the case's, or the default for a horizon that ends
    before it (:func:`ubf_verify.case.model.default_tail_start`)."""
    from ..case.model import default_tail_start

    start = float(case.tail_start)
    return start if start < horizon else default_tail_start(horizon)


def run_count(runs: int | None) -> int:
    """Number of runs of a trajectory claim: ``runs``, or :data:`DEFAULT_RUNS`.

    Raises
    ------
    UserInputError
        If ``runs`` is not an integer in ``[1, MAX_RUNS]``.
    """
    if runs is None:
        return DEFAULT_RUNS
    if isinstance(runs, bool) or int(runs) != runs or not 1 <= int(runs) <= MAX_RUNS:
        raise UserInputError(
            f"runs must be an integer in [1, {MAX_RUNS}] (MAX_RUNS), got {runs!r}"
        )
    return int(runs)


def run_settings(horizon: float, runs: int, **more: object) -> dict[str, object]:
    """The settings of a trajectory claim as recorded in its evidence (``horizon_s``,
    ``runs``, and ``t_final`` for older readers)."""
    return {"horizon_s": float(horizon), "runs": int(runs), "t_final": float(horizon), **more}


def with_state(case: Case, eta0: np.ndarray, nu0: np.ndarray, name: str | None = None) -> Case:
    """``case`` with another initial state (and optionally name)."""
    changes = {"eta0": np.asarray(eta0, float), "nu0": np.asarray(nu0, float)}
    if name is not None:
        changes["name"] = name
    return case.replace(**changes)


def drawn_cases(
    case: Case, n: int, seed: int, *, vary_bounds: bool, bound_draws: int = BOUND_DRAWS
) -> list[Case]:
    """``n`` variants of ``case`` with initial states drawn inside the constraint set.

    With ``vary_bounds``, ``bound_draws`` bound sets are drawn as well, cycling through the
    families (asymmetric/symmetric x time-varying/constant; ``inf`` axes allowed), and variant
    ``j`` uses set ``j % bound_draws``.
    """
    rng = np.random.default_rng(seed)
    out = []
    families = [(False, True), (True, True), (False, False), (True, False)]
    bound_sets: list[Case] = []
    if vary_bounds and n > 0:
        for j in range(max(1, min(int(bound_draws), n))):
            sym, tv = families[j % len(families)]
            lower, upper = sample_bound_functions(rng, symmetric=sym, time_varying=tv)
            bound_sets.append(case.replace(
                lower=VectorSignal.from_texts(lower, where="drawn.lower", allow_inf=True),
                upper=VectorSignal.from_texts(upper, where="drawn.upper", allow_inf=True),
                eta0=case.reference.value(0.0), nu0=np.zeros(3),
            ))  # fmt: skip
    for j in range(n):
        c = bound_sets[j % len(bound_sets)] if bound_sets else case
        eta0, nu0 = sample_initial_states(c, 1, rng)
        out.append(with_state(c, eta0[0], nu0[0], name=f"{case.name}-drawn-{seed}-{j}"))
    return out


def split_runs(runs: int, settings: int) -> int:
    """Cases per observer setting so that ``settings`` settings give at least ``runs`` runs."""
    return max(1, math.ceil(int(runs) / max(1, int(settings))))


@dataclass(frozen=True)
class ClaimRuns:
    """The settings every trajectory claim runs with (:func:`trajectory_claim`).

    Attributes
    ----------
    case : Case
        The loaded case.
    subject : Subject
        The barrier and its controller.
    horizon : float
        Horizon of the runs [s] (:func:`horizon_for`).
    runs : int
        Runs asked for (:func:`run_count`).
    seed : int
        Seed of the drawn initial states and bounds.
    progress : callable or None
        Receives short progress messages.
    """

    case: Case
    subject: Subject
    horizon: float
    runs: int
    seed: int
    progress: Progress | None

    @property
    def tail_start(self) -> float:
        """Start of the tail window [s] (:func:`tail_start_for`)."""
        return tail_start_for(self.case, self.horizon)

    def settings(self, runs: int | None = None) -> dict[str, object]:
        """The evidence of the settings: :func:`run_settings` (with ``runs`` runs, default
        :attr:`runs`) and the seed."""
        return {**run_settings(self.horizon, self.runs if runs is None else runs),
                "seed": self.seed}  # fmt: skip

    def observer_evidence(self) -> dict[str, Any]:
        """:meth:`settings` and the controller of runs with the observer, as the evidence
        opens with them."""
        method = self.subject.method
        return {**self.settings(), "method": method.name, "observer": True,
                "backend": backend_for(method), "barrier": self.subject.describe()}  # fmt: skip

    def cases(self) -> list[Case]:
        """The case as given and ``runs - 1`` variants with drawn initial states."""
        return [self.case, *drawn_cases(self.case, self.runs - 1, self.seed, vary_bounds=False)]

    def simulate(self, observer: bool | None = True, *, dt: float = 0.05) -> Iterator[Trajectory]:
        """The runs of :meth:`cases` with the barrier's controller over the horizon.

        Parameters
        ----------
        observer : bool or None
            Observer setting (``None``: the method's default).
        dt : float
            Output sample spacing [s].
        """
        return simulate_each(self.cases(), self.subject.method, observer, t_final=self.horizon,
                             dt=dt, progress=self.progress)  # fmt: skip


#: The parameters :func:`trajectory_claim` gives every trajectory claim (numpydoc).
_CLAIM_PARAMETERS = """\
case : str or Case
    The case (built-in name, TOML file or :class:`~ubf_verify.case.Case`).
barrier : str, Method or Subject
    The barrier whose controller runs (a built-in barrier or method id, a method file).
seed : int
    Seed of the drawn initial states (and bounds).
t_final : float, optional
    Horizon [s]; default the case's whole horizon.
runs : int, optional
    Runs in all, every observer setting counted (default :data:`~._runs.DEFAULT_RUNS`).
progress : callable, optional
    Receives short progress messages."""


def trajectory_claim(body: Callable[..., CheckResult]) -> Callable[..., CheckResult]:
    """The check of a trajectory claim: ``body(claim, **more)`` with a keyword interface.

    The check returned takes ``case`` (default ``"paper"``), ``barrier`` (default
    ``"universal"``), ``seed`` (default 0), ``t_final`` [s], ``runs``, ``progress`` and the
    keywords of ``body``; it loads the case, resolves the barrier, settles the horizon and the
    number of runs and calls ``body`` with them as a :class:`ClaimRuns`. Its docstring is
    ``body``'s with these parameters added to its ``Parameters`` section.

    Raises
    ------
    UserInputError
        (From the check) for a bad case, barrier or number of runs.
    """

    def check(
        *,
        case: str | Case = "paper",
        barrier: Any = "universal",
        seed: int = 0,
        t_final: float | None = None,
        runs: int | None = None,
        progress: Progress | None = None,
        **more: Any,
    ) -> CheckResult:
        base = load_case(case)
        subject = resolve_subject(barrier)
        claim = ClaimRuns(case=base, subject=subject, horizon=horizon_for(base, t_final),
                          runs=run_count(runs), seed=seed, progress=progress)  # fmt: skip
        return body(claim, **more)

    doc = inspect.cleandoc(body.__doc__ or "")
    header = "Parameters\n----------\n"
    if header in doc:
        doc = doc.replace(header, header + _CLAIM_PARAMETERS + "\n", 1)
    else:
        doc = doc + "\n\n" + header + _CLAIM_PARAMETERS
    check.__doc__ = doc
    check.__module__ = body.__module__
    check.__name__ = check.__qualname__ = body.__name__
    return check
