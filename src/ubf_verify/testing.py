"""Assertions and hypothesis profiles for a user's own test suite.

Three assertions, each raising :class:`AssertionError` with a message that names what failed
and its counterexample, so a failing test reads as a finding:

- :func:`assert_barrier` -- the barrier-level claims (Theorem 1 (9), Remarks 2 and 3) for a
  built-in barrier or a model function ``V(E, k, ctx)``;
- :func:`assert_invariant` -- closed-loop runs of a case from initial states drawn inside its
  constraint set never cross a bound (Theorem 2 invariance);
- :func:`assert_claims` -- the verdicts of ``ubf-verify check`` for a case and a controller
  match an expectation (a built-in name, a file or a mapping; by default: nothing fails).

The hypothesis profiles :data:`PROFILES` (``ubf-ci``, ``ubf-thorough``) are registered by the
package's pytest plugin (entry point ``pytest11``), so in any project with ubf-verify
installed ``pytest --hypothesis-profile=ubf-thorough`` selects the long sweep.

Example
-------
>>> from ubf_verify.testing import assert_barrier
>>> def test_universal_barrier():
...     assert_barrier("universal")
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from hypothesis import HealthCheck, settings

if TYPE_CHECKING:  # pragma: no cover
    from .case import Case
    from .checks import CheckResult

__all__ = [
    "BARRIER_CLAIMS",
    "PROFILES",
    "assert_barrier",
    "assert_claims",
    "assert_invariant",
    "register_profiles",
]

#: Hypothesis settings profiles: ``ubf-ci`` fits a CI budget (derandomized, so a run is
#: repeatable), ``ubf-thorough`` is the long sweep. Both disable the deadline, since one
#: example of a closed-loop property can take seconds.
PROFILES: dict[str, dict[str, Any]] = {
    "ubf-ci": {"max_examples": 40, "deadline": None, "derandomize": True,
               "suppress_health_check": [HealthCheck.too_slow]},
    "ubf-thorough": {"max_examples": 2000, "deadline": None,
                     "suppress_health_check": [HealthCheck.too_slow]},
}  # fmt: skip

#: Claims about the barrier alone (no controller, no case), in the order they are run.
BARRIER_CLAIMS: tuple[str, ...] = ("barrier", "remark2", "remark3", "thm1-9")

#: Barrier-level claims a model function ``V(E, k, ctx)`` can be checked against (Remark 3
#: needs the barrier's compensation term n, which a bare function does not define).
MODEL_CLAIMS: tuple[str, ...] = ("remark2", "thm1-9")


def register_profiles() -> None:
    """Register :data:`PROFILES` with hypothesis (idempotent; the pytest plugin calls it)."""
    for name, values in PROFILES.items():
        settings.register_profile(name, **values)


def _short(value: Any, width: int = 400) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= width else text[: width - 3] + "..."


def _failure_message(what: str, results: Sequence[CheckResult], bad: Sequence[Any]) -> str:
    lines = [f"{what}: {len(bad)} of {len(results)} claim(s) not as expected"]
    for item in bad:
        lines.append(f"  {item}")
    return "\n".join(lines)


def _describe_failed(r: CheckResult) -> str:
    finding = r.evidence.get("finding")
    line = f"{r.claim_id} ({r.reference}) {r.verdict}: {r.claim}"
    if finding:
        line += f" Finding: {finding}."
    if r.counterexample:
        line += f" Counterexample: {_short(r.counterexample)}"
    return line


def assert_barrier(
    barrier: str | Callable[[Any, Any, Any], Any],
    *,
    claims: Iterable[str] | None = None,
    examples: int = 200,
    seed: int = 0,
) -> list[CheckResult]:
    """Assert the barrier-level claims for a barrier: it is a universal barrier.

    Runs, by default, :data:`BARRIER_CLAIMS`: the barrier property, Remark 2 as universality
    (``V -> z^2/2`` as ``k -> inf``), Remark 3 (the compensation term ``n`` finite and
    continuous at ``z1 = 0``) and Theorem 1 (9) (``z^2/2 <= V <= (z^2/2)/(1 - E^2)`` on
    ``|z| < k``). For a barrier named as ``ubf-verify check --barrier`` takes it (a built-in
    barrier, a method id or a method file) the results are those of
    :func:`ubf_verify.checks.run_checks`, so the verdicts are the CLI's; any claim that needs
    no closed-loop run may be asked for. A model function is checked numerically (it has no
    definition to prove from): Remark 2 by the measured rate of ``V - z^2/2``, whatever its
    exponent and coefficient, and Theorem 1 (9) by the interval search.

    Parameters
    ----------
    barrier : str, path or callable
        A built-in barrier name (``"universal"``, ``"traditional"``, ``"quadratic"``,
        ``"tangent"``), a method id, a method file, or a model ``V(E, k, ctx)`` written with
        the operations of an mpmath context ``ctx`` (``E = z/k`` [-], ``k`` [unit]); a model
        gets :data:`MODEL_CLAIMS`.
    claims : iterable of str, optional
        A subset of the claims to run.
    examples : int
        Examples per search.
    seed : int
        Seed of the searches (results are deterministic for a seed).

    Returns
    -------
    list of CheckResult
        The results, when every claim held.

    Raises
    ------
    AssertionError
        Naming each claim that failed (or was inconclusive) with its finding and
        counterexample.
    """
    from .checks import CLAIMS, SLOW_CLAIMS, check_barrier_name, run_checks

    if isinstance(barrier, (str, os.PathLike)):
        name = check_barrier_name(str(barrier))
        applicable = [c for c in CLAIMS if c not in SLOW_CLAIMS]
        default = [c for c in BARRIER_CLAIMS if c in CLAIMS]
    elif callable(barrier):
        name = getattr(barrier, "__name__", "custom")
        applicable = default = list(MODEL_CLAIMS)
    else:
        raise TypeError(f"barrier must be a built-in name or a model V(E, k, ctx), got {barrier!r}")
    ids = default if claims is None else list(claims)
    unknown = [c for c in ids if c not in applicable]
    if unknown:
        raise ValueError(
            f"claim(s) {', '.join(unknown)} do not apply to barrier {name!r}; "
            f"allowed: {', '.join(applicable)}"
        )
    if isinstance(barrier, (str, os.PathLike)):
        # exactly what `ubf-verify check --barrier BARRIER --claims ...` runs
        results = run_checks(barrier=os.fspath(barrier), claims=ids, examples=int(examples),
                             seed=int(seed))  # fmt: skip
        order = {c: i for i, c in enumerate(ids)}
        results.sort(key=lambda r: order[r.claim_id])
    else:
        results = []
        for cid in ids:
            result = CLAIMS[cid](barrier=barrier, examples=int(examples), seed=int(seed))
            result.claim_id = cid
            results.append(result)
    bad = [_describe_failed(r) for r in results if r.verdict in ("failed", "inconclusive")]
    if bad:
        raise AssertionError(_failure_message(f"barrier {name!r}", results, bad))
    return results


def assert_invariant(
    case: str | os.PathLike[str] | Case = "paper",
    method: str = "pbf",
    *,
    examples: int = 8,
    seed: int = 0,
    observer: bool | None = None,
    t_final: float | None = None,
) -> None:
    """Assert that runs from initial states drawn inside the constraint set never cross it.

    Simulates the case as given and ``examples`` variants whose initial states are drawn
    strictly inside the constraint set (``|E_i(0)| < 0.9``, seeded), all with one controller,
    and fails on the first crossing of ``|E_i| = 1`` or a run the solver could not finish
    (Theorem 2: invariance of the constraint set).

    Parameters
    ----------
    case : str, path or Case
        Built-in case name, case TOML file or :class:`~ubf_verify.case.Case`.
    method : {"pbf", "tbf", "quadratic"}
        Controller.
    examples : int
        Number of drawn initial states besides the case's own.
    seed : int
        Seed of the draws.
    observer : bool, optional
        Observer setting (default: the method's).
    t_final : float, optional
        Horizon [s] (default: the case's).

    Raises
    ------
    AssertionError
        Naming the run (its initial state), the time [s] and axis of the crossing.
    """
    from .case import load_case
    from .checks._common import simulate_many
    from .checks._runs import drawn_cases
    from .simulation.layout import AXES

    base = load_case(case)
    horizon = float(base.t_final if t_final is None else t_final)
    cases = [base, *drawn_cases(base, int(examples), int(seed), vary_bounds=False)]
    trajs = simulate_many(cases, method, observer, t_final=horizon)
    problems = []
    for c, traj in zip(cases, trajs, strict=True):
        eta0 = ", ".join(f"{v:.6g}" for v in c.eta0)
        nu0 = ", ".join(f"{v:.6g}" for v in c.nu0)
        state = f"eta0 = [{eta0}] [m, m, rad], nu0 = [{nu0}] [m/s, m/s, rad/s]"
        if traj.violated:
            problems.append(
                f"{c.name} ({state}) crossed the bound on axis {AXES[traj.axis_violation or 0]} "
                f"at t = {traj.t_violation:.6g} s"
            )
        elif not traj.solver_success:
            problems.append(f"{c.name} ({state}) did not finish: {traj.solver_message}")
    if problems:
        raise AssertionError(
            f"invariance of case {base.name!r} under {method}: {len(problems)} of "
            f"{len(cases)} run(s) over {horizon:g} s failed\n  " + "\n  ".join(problems)
        )


def assert_claims(
    case: str | os.PathLike[str] | Case = "paper",
    method: str | os.PathLike[str] = "pbf",
    expect: str | os.PathLike[str] | Mapping[str, str | Sequence[str]] | None = None,
    *,
    claims: Iterable[str] | None = None,
    examples: int = 200,
    seed: int = 0,
    t_final: float | None = None,
    runs: int | None = None,
) -> list[CheckResult]:
    """Assert that the verdicts of ``ubf-verify check`` are the expected ones.

    Parameters
    ----------
    case : str, path or Case
        Case of the trajectory claims.
    method : str or path
        Whatever ``ubf-verify check --barrier`` takes: a built-in barrier (``universal``,
        ``traditional``, ``quadratic``, ``tangent``), a method id (``pbf``, ``tbf-obs``,
        ``tangent-noobs``, ...) or a method file; its barrier's claims are checked with its
        law and observer setting.
    expect : str, path or mapping, optional
        A built-in expectation (``"paper"``), a TOML/JSON expectation file, or a mapping of
        claim id to verdict(s). ``None``: no claim may fail.
    claims : iterable of str, optional
        Claim ids to run (default: all).
    examples, seed, t_final, runs
        As for :func:`ubf_verify.checks.run_checks`.

    Returns
    -------
    list of CheckResult

    Raises
    ------
    AssertionError
        Naming each claim whose verdict is not expected: the expected and actual verdict and
        the counterexample.
    """
    from .checks import resolve_subject, run_checks
    from .checks.expectations import _parse, compare_verdicts, load_expectation

    subject = resolve_subject(os.fspath(method) if isinstance(method, os.PathLike) else method)
    barrier = subject.name
    if expect is None:
        expected: Mapping[str, Sequence[str]] = {}
    elif isinstance(expect, Mapping):
        expected = _parse(dict(expect), "expect", barrier)
    else:
        expected = load_expectation(expect, barrier)
    results = run_checks(case=case, barrier=subject, claims=claims, examples=examples,
                         seed=seed, t_final=t_final, runs=runs)  # fmt: skip
    mismatches = compare_verdicts(results, expected)
    if mismatches:
        what = f"claims of {method} ({barrier} barrier)"
        raise AssertionError(_failure_message(what, results, [m.describe() for m in mismatches]))
    return results
