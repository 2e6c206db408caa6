"""One certificate of Theorem 2 per (case, controller) for the three claims built on it.

``thm2-certified``, ``ultimate-bound`` and ``saturation-region`` are three verdicts of the same
:func:`ubf_verify.certify.run.certify` call; it is made once per process for a case and a
controller (the case's ``[actuator]`` gives the limits of the region).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..case import Case, load_case
from ._common import CheckResult, Progress
from ._subject import resolve_subject

__all__ = ["certificate", "claim_check", "claim_result"]

_CACHE: dict[tuple[Any, ...], Any] = {}


def certificate(case: str | Case, barrier: Any, progress: Progress | None = None) -> Any:
    """The :class:`~ubf_verify.certify.result.CertifyResult` of ``case`` and ``barrier``."""
    from ..certify.run import certify
    from ..methods.registry import MethodChoice

    the_case = load_case(case)
    sub = resolve_subject(barrier)
    key = (the_case, sub.method, sub.observer)
    if key not in _CACHE:
        choice = MethodChoice(sub.method_id, sub.method, sub.observer)
        # the claims report the constants and bounds; the runs column is `certify`'s
        _CACHE[key] = certify(the_case, choice, simulate_tail=False, progress=progress)
    return _CACHE[key]


def claim_result(claim_id: str, claim: str, reference: str, case: str | Case, barrier: Any,
                 progress: Progress | None, fields: tuple[str, ...]) -> CheckResult:  # fmt: skip
    """The :class:`CheckResult` of one of the three claims."""
    res = certificate(case, barrier, progress)
    data = res.as_dict()
    sub = resolve_subject(barrier)
    part = res.verdicts.get(claim_id)
    if part is None:
        return CheckResult(claim=claim, reference=reference, barrier=sub.name,
                           verdict="inconclusive",
                           evidence={"reason": "the case has no actuator limits; run "
                                               "`ubf-verify certify --tau-max A,B,C`"})  # fmt: skip
    evidence = {"covers": part.covers, **{k: data.get(k) for k in fields},
                "finding": _finding(claim_id, data, part)}  # fmt: skip
    evidence["settings"] = {k: data["evidence"].get(k, {}).get("settings")
                            for k in ("barrier_part", "quadratic_part")}  # fmt: skip
    evidence["assumption1_box"] = data["evidence"].get("assumption1_box")
    return CheckResult(claim=claim, reference=reference, barrier=sub.name,
                       verdict=part.verdict,  # type: ignore[arg-type]
                       evidence=evidence, counterexample=part.witness)  # fmt: skip


def claim_check(claim_id: str, claim: str, reference: str, fields: tuple[str, ...], *,
                module: str, summary: str) -> Callable[..., CheckResult]:  # fmt: skip
    """The ``check`` of module ``module`` for one of the three claims (:func:`claim_result`
    with evidence ``fields``); ``summary`` is its docstring.

    The check takes ``case`` (default ``"paper"``), ``barrier`` (default ``"universal"``) and
    ``progress``; other keywords are ignored.
    """

    def check(*, case: str | Case = "paper", barrier: Any = "universal",
              progress: Progress | None = None, **_: object) -> CheckResult:  # fmt: skip
        return claim_result(claim_id, claim, reference, case, barrier, progress, fields)

    check.__doc__ = summary
    check.__module__ = module
    return check


def _g(x: Any) -> str:
    if isinstance(x, list):
        return "[" + ", ".join("-" if v is None else f"{v:.4g}" for v in x) + "]"
    return "-" if x is None else f"{x:.4g}"


def _finding(claim_id: str, d: dict[str, Any], part: Any) -> str:
    if part.verdict != "certified":
        return part.reason or part.covers
    if claim_id == "thm2-certified":
        return (f"beta1 = {_g(d['beta1'])} 1/s, beta2 = {_g(d['beta2'])}, c = {_g(d['c'])} "
                f"(paper's (33)-(34): c = {_g(d['paper'].get('c'))})")
    if claim_id == "ultimate-bound":
        return (f"|z1| <= {_g(d['ultimate_bound_z1'])} (sqrt(2c) = "
                f"{_g(d['ultimate_bound_z1_sqrt2c'])}; paper radius {_g(d['paper_radius'])}; "
                f"simulated tail max {_g(d['tail_max_abs_z1'])})")
    return (f"c* = {_g(d.get('c_star'))}, V2(0) = {_g(d.get('V2_initial'))}, initial state "
            f"inside: {d.get('initial_inside')}")
