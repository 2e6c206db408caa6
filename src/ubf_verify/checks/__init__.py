"""Checks of the paper's claims, one module per claim.

Each check returns a :class:`CheckResult` with a verdict:

``proven``
    a symbolic proof (sympy) for every case the claim covers;
``certified``
    a rigorous interval-arithmetic proof on a stated domain;
``passed``
    tested (search, sweep or simulation), no counterexample found;
``failed``
    a counterexample, given in ``counterexample``;
``inconclusive``
    neither (undecided points, unmet preconditions, budget exhausted).

=================  ============================  ==========================================
id                 reference                     module
=================  ============================  ==========================================
barrier            barrier property (8)          :mod:`.barrier`
thm1-9             Theorem 1 (9)                 :mod:`.thm1_9`
thm1-10            Theorem 1 (10)                :mod:`.thm1_10`
thm1-certified     Theorem 1 (10) certified      :mod:`.thm1_certified`
remark2            Remark 2                      :mod:`.remark2`
remark3            Remark 3                      :mod:`.remark3`
upsilon            (22) (gradient term (25))     :mod:`.upsilon`
eq15               (15)                          :mod:`.eq15`
eq22               (22)                          :mod:`.eq22`
eq22-traj          (22) along trajectories       :mod:`.eq22_traj`
invariance         Theorem 2 invariance          :mod:`.invariance`
exp-bound          Theorem 2 (35)                :mod:`.exp_bound`
exp-stability      Theorem 2 exp. stability      :mod:`.exp_stability`
bound-35-tightness Theorem 2 (35) tightness      :mod:`.bound35_tightness`
tbf-symmetric      Section 4.2 symmetric         :mod:`.tbf_claims`
tbf-unconstrained  Section 4.2 no constraint     :mod:`.tbf_claims`
thm2-certified     Theorem 2 (32) certified      :mod:`.thm2_certified`
ultimate-bound     Theorem 2 ultimate bound      :mod:`.ultimate_bound`
saturation-region  Theorem 2, actuator limits    :mod:`.saturation_region`
=================  ============================  ==========================================
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from ..case import Case, load_case
from ..errors import UserInputError
from . import barrier as barrier_claim
from . import (
    bound35_tightness,
    eq15,
    eq22,
    eq22_traj,
    exp_bound,
    exp_stability,
    invariance,
    remark2,
    remark3,
    saturation_region,
    tbf_claims,
    thm1_9,
    thm1_10,
    thm1_certified,
    thm2_certified,
    ultimate_bound,
    upsilon,
)
from ._common import (
    BARRIER_NAMES,
    REFERENCES,
    VERDICTS,
    CheckResult,
    Progress,
    check_barrier_name,
)
from ._runs import DEFAULT_RUNS, MAX_RUNS, run_count
from ._subject import Subject, barrier_choices, resolve_subject

__all__ = [
    "BARRIER_NAMES",
    "CLAIMS",
    "FIXED_CASE_CLAIMS",
    "REFERENCES",
    "SLOW_CLAIMS",
    "VERDICTS",
    "CheckResult",
    "DEFAULT_RUNS",
    "MAX_EXAMPLES",
    "MAX_RUNS",
    "Subject",
    "barrier_choices",
    "check_barrier_name",
    "parse_claims",
    "resolve_subject",
    "run_checks",
]

#: Largest accepted examples budget per search (bounds a check to minutes, not days).
MAX_EXAMPLES = 10_000

#: Claim ids and the functions that check them, in presentation order.
CLAIMS: dict[str, Callable[..., CheckResult]] = {
    "barrier": barrier_claim.check,
    "thm1-9": thm1_9.check,
    "thm1-10": thm1_10.check,
    "thm1-certified": thm1_certified.check,
    "remark2": remark2.check,
    "remark3": remark3.check,
    "upsilon": upsilon.check,
    "eq15": eq15.check,
    "eq22": eq22.check,
    "eq22-traj": eq22_traj.check,
    "invariance": invariance.check,
    "exp-bound": exp_bound.check,
    "exp-stability": exp_stability.check,
    "bound-35-tightness": bound35_tightness.check,
    "tbf-symmetric": tbf_claims.check_symmetric,
    "tbf-unconstrained": tbf_claims.check_unconstrained,
    "thm2-certified": thm2_certified.check,
    "ultimate-bound": ultimate_bound.check,
    "saturation-region": saturation_region.check,
}

#: Claims that simulate the closed loop or solve the certificate (slow).
SLOW_CLAIMS: tuple[str, ...] = (
    "eq22-traj", "invariance", "exp-bound", "exp-stability", "bound-35-tightness",
    "tbf-symmetric", "tbf-unconstrained", "thm2-certified", "ultimate-bound",
    "saturation-region",
)  # fmt: skip

#: Slow claims that simulate fixed cases of their own, whatever the case asked for (the
#: traditional barrier on ``symmetric-tv``/``symmetric-ti`` and on ``unconstrained``).
FIXED_CASE_CLAIMS: tuple[str, ...] = ("tbf-symmetric", "tbf-unconstrained")


def parse_claims(claims: str | Iterable[str] | None) -> list[str]:
    """Claim ids from a list and/or comma-separated strings; ``None`` means all.

    Raises
    ------
    UserInputError
        If an id is not one of :data:`CLAIMS`.
    """
    if claims is None:
        return list(CLAIMS)
    if isinstance(claims, str):
        claims = [claims]
    out: list[str] = []
    for item in claims:
        for part in str(item).split(","):
            cid = part.strip()
            if not cid:
                continue
            if cid not in CLAIMS:
                raise UserInputError(
                    f"unknown claim {cid!r}; allowed: {', '.join(CLAIMS)}"
                )
            if cid not in out:
                out.append(cid)
    if not out:
        raise UserInputError(f"no claim given; allowed: {', '.join(CLAIMS)}")
    return out


def run_checks(
    case: str | Case = "paper",
    barrier: Any = "universal",
    claims: str | Iterable[str] | None = None,
    examples: int = 200,
    seed: int = 0,
    *,
    t_final: float | None = None,
    runs: int | None = None,
    progress: Progress | None = None,
) -> list[CheckResult]:
    """Check the paper's claims for one barrier.

    Parameters
    ----------
    case : str, path or Case
        Case of the trajectory claims (built-in name, TOML file or :class:`Case`).
    barrier : str, path, Method or MethodChoice
        A built-in barrier name (``universal``, ``traditional``, ``quadratic``, ``tangent``:
        the trajectory claims use its built-in controller, pbf, tbf, quadratic, tangent), a
        built-in method id (``pbf-noobs``, ...) or a method file: its barrier, with its law
        and observer setting.
    claims : str or iterable of str, optional
        Claim ids (see :data:`CLAIMS`; comma-separated strings allowed); all by default.
    examples : int
        Budget: examples per side for the searches.
    seed : int
        Seed; the results are a deterministic function of the arguments.
    t_final : float, optional
        Horizon of the trajectory claims [s] (default: the case's whole horizon).
    runs : int, optional
        Runs of each trajectory claim, the case's own and drawn ones
        (default :data:`~._runs.DEFAULT_RUNS`, 100); recorded as ``runs`` in the evidence.
    progress : callable, optional
        Receives short progress messages.

    Returns
    -------
    list of CheckResult
        In the order of :data:`CLAIMS`.

    Raises
    ------
    UserInputError
        For an unknown claim or barrier, a bad case, ``examples < 1``, a bad horizon or a bad
        number of runs.
    """
    ids = parse_claims(claims)
    check_barrier_name(barrier)
    if not 1 <= int(examples) <= MAX_EXAMPLES:
        raise UserInputError(
            f"examples must be an integer in [1, {MAX_EXAMPLES}] (MAX_EXAMPLES), got {examples}"
        )
    subject = resolve_subject(barrier)
    if int(examples) < 1:
        raise UserInputError(f"examples must be a positive integer, got {examples}")
    if t_final is not None and not (float(t_final) > 0 and float(t_final) < float("inf")):
        raise UserInputError(f"t_final must be a positive number of seconds, got {t_final}")
    n_runs = run_count(runs)
    # Loaded (and so validated) even when only claims that need no run are selected:
    # a broken case file is an error whatever is checked.
    loaded = load_case(case)
    the_case = loaded if any(c in SLOW_CLAIMS for c in ids) else None
    results = []
    for cid in [c for c in CLAIMS if c in ids]:
        if progress is not None:
            progress(f"checking {cid} ({subject.name})")
        kwargs = {"barrier": subject, "examples": int(examples), "seed": int(seed),
                  "t_final": t_final, "runs": n_runs, "progress": progress}  # fmt: skip
        if the_case is not None:
            kwargs["case"] = the_case
        result = CLAIMS[cid](**kwargs)
        result.claim_id = cid
        results.append(result)
    return results
