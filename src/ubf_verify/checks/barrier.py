"""Claim ``barrier``: ``V`` is a barrier on the constraint set ``|E| < 1``.

Three properties (spec section 8; what makes (8) a barrier and gives Theorem 2's invariance):

1. ``V(0, k) = 0`` for every ``k > 0``: with ``V = k^p f(E)`` (the factorisation is exact,
   from the definition), the constant Taylor coefficient of ``f`` at 0 is 0 (sympy, exact).
2. ``V > 0`` for ``0 < |E| < 1``: ``k^p > 0``, so this is ``f(E) > 0``, certified on the
   whole open set by :func:`~ubf_verify.sign_certificate.certify_sign` (Taylor part with a
   rigorous remainder near 0, :mod:`mpmath.iv` bisection up to ``|E| = 1 - delta``, and the boundary
   part in
   ``d = 1 - |E|`` on ``0 < d <= delta``). A part of the set the certificate does not cover
   is named in the evidence (``uncovered``) and makes the verdict ``inconclusive``.
3. ``V -> inf`` as ``|E| -> 1`` from inside, on both sides: the limit ``d -> 0+`` of the
   definition's cancellation-free forms of ``f`` in ``d = 1 - |E|`` (sympy), cross-checked
   with interval enclosures of ``f`` at ``d = 10^-j``. A finite limit is a counterexample: the
   candidate stays bounded and cannot keep the error inside the set.
"""

from __future__ import annotations

from typing import Any

import sympy
from mpmath import iv, mpf, nstr

from ..methods.definition import D, E, ctx_function
from ..sign_certificate import certify_sign
from ._common import CheckResult, workprec
from ._subject import resolve_subject

__all__ = ["DELTA", "check"]

#: The bisection in ``E`` ends at ``|E| = 1 - DELTA``; the boundary part covers the rest.
DELTA: float = 1e-9
#: Distances ``d = 1 - |E|`` at which ``V`` is enclosed near the boundary.
BOUNDARY_DISTANCES: tuple[int, ...] = (2, 4, 8, 12, 16, 24, 32)

_RANK = {"proven": 3, "certified": 2, "passed": 1, "inconclusive": 0}


def _value_at_zero(f: sympy.Expr) -> dict[str, Any]:
    c0 = sympy.series(f, E, 0, 1).removeO()
    c0 = sympy.simplify(c0)
    ok = c0 == 0
    return {"f(0)": str(c0), "verdict": "proven" if ok else "failed",
            "method": "constant Taylor coefficient of f at E = 0 (sympy, exact)"}  # fmt: skip


def _boundary(sub: Any) -> dict[str, Any]:
    d = sub.definition
    out: dict[str, Any] = {"method": "sympy limit d -> 0+ of f in d = 1 - |E|; mpmath.iv "
                                     "enclosures of f at d = 10^-j"}  # fmt: skip
    sides: dict[str, Any] = {}
    verdicts = []
    for label, form in (("E -> 1-", d.f.plus), ("E -> -1+", d.f.minus)):
        entry: dict[str, Any] = {"f(d)": str(form)}
        try:
            lim = sympy.limit(form, D, 0, "+")
        except Exception as exc:  # noqa: BLE001 - sympy's limit can fail on user input
            lim = None
            entry["limit_error"] = type(exc).__name__
        entry["limit"] = None if lim is None else str(lim)
        fn = ctx_function((D,), form, iv)
        values = []
        with workprec(128):
            for j in BOUNDARY_DISTANCES:
                try:
                    v = fn(iv.mpf(10) ** -j)
                    v = v if hasattr(v, "a") else iv.mpf(v)
                    values.append((j, mpf(v.a), mpf(v.b)))
                except (ZeroDivisionError, ValueError, OverflowError, TypeError):
                    values.append((j, None, None))
        entry["f_at_d"] = {f"1e-{j}": None if lo is None else [nstr(lo, 8), nstr(hi, 8)]
                           for j, lo, hi in values}  # fmt: skip
        lows = [lo for _, lo, _ in values if lo is not None]
        pairs = zip(lows, lows[1:], strict=False)
        growing = len(lows) == len(values) and all(b > a for a, b in pairs)
        if lim is sympy.oo:
            verdicts.append("proven")
        elif lim is not None and lim.is_finite:
            verdicts.append("failed")
            entry["finding"] = (f"V -> {lim} k^{d.p} as {label.split()[0]} tends to the bound: "
                                "bounded, not a barrier")  # fmt: skip
        elif growing and lows[-1] > 2 * lows[3]:  # faster than any bounded approach
            verdicts.append("passed")
        else:
            verdicts.append("inconclusive")
        entry["verdict"] = verdicts[-1]
        sides[label] = entry
    out["sides"] = sides
    out["verdict"] = "failed" if "failed" in verdicts else min(verdicts, key=_RANK.get)
    return out


def _witness_side(witness: dict[str, Any] | None) -> str | None:
    """The side of ``E`` (``"E > 0"`` or ``"E < 0"``) a sign witness lies on, if it says."""
    if not witness:
        return None
    if "near_E_0" in witness:
        return "E > 0" if "for E > 0" in witness["near_E_0"] else "E < 0"
    where = witness.get("box", witness.get("point", {}))
    e = where.get("E") if isinstance(where, dict) else None
    if isinstance(e, (list, tuple)):
        e = e[0] if e[0] != 0 else e[-1]
    if not isinstance(e, (int, float)) or e == 0:
        return None
    return "E > 0" if e > 0 else "E < 0"


def check(*, barrier: Any = "universal", **_: object) -> CheckResult:
    """Check that ``V`` is a barrier: ``V(0) = 0``, ``V > 0`` elsewhere, ``V -> inf`` at the
    bound (see the module notes).

    Returns
    -------
    CheckResult
        ``proven`` or ``certified`` (by the weakest part), ``failed`` with the witness of the
        part that fails, ``inconclusive`` when a part is undecided.
    """
    sub = resolve_subject(barrier)
    d = sub.definition
    f = d.f.expr
    zero = _value_at_zero(f)
    pos = certify_sign(f, strict=True, delta=DELTA)
    positive = {"statement": "f(E) = V(E, k)/k^p > 0 for 0 < |E| < 1",
                "status": pos.status, **pos.evidence}  # fmt: skip
    positive["verdict"] = {"certified": "certified", "passed": "passed", "failed": "failed",
                           "identically zero": "failed"}.get(pos.status, "inconclusive")
    bound = _boundary(sub)
    parts = {"V(0) = 0": zero, "V > 0 on 0 < |E| < 1": positive, "V -> inf as |E| -> 1": bound}
    counterexample: dict[str, Any] = {}
    if zero["verdict"] == "failed":
        counterexample["V(0) = 0"] = {"E": 0.0, "V(0, k)/k^p": zero["f(0)"]}
    if positive["verdict"] == "failed":
        counterexample["V > 0"] = pos.witness or {"V": "identically 0"}
    if bound["verdict"] == "failed":
        counterexample["V -> inf"] = {
            side: {"limit_of_V_over_k^p": e["limit"], "f_at_d": e["f_at_d"]}
            for side, e in bound["sides"].items() if e["verdict"] == "failed"
        }  # fmt: skip
    verdicts = [p["verdict"] for p in parts.values()]
    if counterexample:
        verdict = "failed"
    else:
        verdict = min(verdicts, key=_RANK.get)
    from . import smt

    cross = {("E > 0" if s > 0 else "E < 0"): smt.barrier_condition(sub, s) for s in (1, -1)}
    positive["cross_check"] = {k: r.as_dict() for k, r in cross.items()}
    # a failure is on one side: only z3 on that side can contradict it (both when unknown)
    failed_on = _witness_side(pos.witness) if positive["verdict"] == "failed" else None
    disagree = [f"{k}: intervals say {positive['verdict']}, z3 says {r.status}"
                for k, r in cross.items() if smt.contradicts(positive["verdict"], r)
                and (failed_on is None or k == failed_on)]  # fmt: skip
    if positive["verdict"] == "failed" and failed_on is None and not all(
            r.status == "proven" for r in cross.values()):  # fmt: skip
        disagree = []  # a failure on an unknown side: contradicted only by proofs of both
    if disagree:
        positive["disagreement"] = "; ".join(disagree)
        verdict = "inconclusive"
    evidence: dict[str, Any] = {"barrier": sub.describe(), "delta": DELTA, "parts": parts,
                                "covered": {"V(0) = 0": "E = 0, every k > 0",
                                            "V > 0": pos.evidence.get("covered"),
                                            "V -> inf": "d -> 0+ on both sides (sympy limit)"
                                            if bound["verdict"] == "proven" else None},
                                "uncovered": pos.evidence.get("uncovered")}  # fmt: skip
    if counterexample:
        evidence["finding"] = "not a barrier: " + "; ".join(
            f"{k} fails" for k in counterexample)  # fmt: skip
    else:
        evidence["finding"] = "; ".join(f"{k}: {p['verdict']}" for k, p in parts.items())
    return CheckResult(
        claim="V(0) = 0, V > 0 for 0 < |E| < 1, and V -> inf as |E| -> 1 on both sides.",
        reference="barrier property (8)", barrier=sub.name, verdict=verdict,
        evidence=evidence, counterexample=counterexample or None,
    )  # fmt: skip
