"""Pointwise search for counterexamples to Theorem 1, inequalities (9) and (10).

Each side of the inequality is checked separately: ``lower <= V`` and ``V <= upper``. The sign
of each difference is decided with interval arithmetic (:mod:`mpmath.iv`) at a precision that
grows as ``E -> 0`` (where the sides touch), so float rounding can neither hide nor create a
counterexample; a point whose sign stays undecided at the largest precision is reported as
undecided, never as passing.

The tightest point reported (``worst``) is the one of smallest relative slack among the points
where the two sides differ measurably, ``log10(difference / (k^2 E^2/2)) >=
MEASURABLE_LOG10``: near ``E = 0`` both sides of (9)-(10) touch (the relative slack is about
``E^2/2``), so the smallest slack overall is always the draw closest to 0 and says nothing of
the bound; such points are counted (``touching``), not ranked.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hypothesis import strategies as st
from mpmath import iv, log10, mpf, nstr

from ..methods.definition import E
from ..sign_certificate import leading_term
from ..strategies import constrained_points, normalized_errors
from ._common import (
    CheckResult,
    SearchOutcome,
    hypothesis_search,
    interval_precision,
    iv_sign,
    workprec,
)
from ._models import BarrierModel, get_model
from ._subject import resolve_subject

__all__ = ["K_RANGE", "PRECISION_DOUBLINGS", "cancellation_order", "check_theorem1"]

#: Range of the bounds ``k`` drawn (log-uniform, endpoints included).
K_RANGE: tuple[float, float] = (1e-200, 1e200)
#: How many times the precision is doubled before a point is declared undecided.
PRECISION_DOUBLINGS: int = 4
#: Sides differ measurably where ``log10(relative slack)`` is at least this.
MEASURABLE_LOG10: float = -12.0

Side = Callable[[Any, Any, Any, Any], Any]


def _sides(model: BarrierModel, lower_factor: float, upper_factor: float) -> dict[str, Side]:
    """Slack functions ``(E, k, z, ctx) -> difference that the claim says is >= 0``."""

    def lower(E: Any, k: Any, z: Any, ctx: Any) -> Any:
        return model(E, k, ctx) - lower_factor * (z * z / 2)

    def upper(E: Any, k: Any, z: Any, ctx: Any) -> Any:
        return upper_factor * (k * k / 2 * (E * E) / (1 - E * E)) - model(E, k, ctx)

    return {"lower": lower, "upper": upper}


def _decide(
    side: Side, z: float, k: float, E_of: str, order: int = 2
) -> tuple[str, float, dict[str, Any]]:
    """Sign of one side's slack at a point, decided with intervals."""
    if E_of == "z":
        E_est = z / k
    else:
        E_est = z  # (10): the example is (E, k)
    if E_est == 0.0:
        return "ok", math.inf, {"E": 0.0, "equality": True}
    base = interval_precision(E_est, order=order)
    for doubling in range(PRECISION_DOUBLINGS + 1):
        prec = base * 2**doubling
        with workprec(prec):
            kk = iv.mpf(k)
            if E_of == "z":
                zz = iv.mpf(z)
                E = zz / kk
            else:
                E = iv.mpf(z)
                zz = kk * E
            if not (mpf(abs(E).b) < 1):
                return "undecided", math.nan, {"E": E_est, "reason": "|E| not < 1"}
            slack = side(E, kk, zz, iv)
            sign = iv_sign(slack)
            if sign is not None:
                value = mpf(slack.a) if sign >= 0 else mpf(slack.b)
                rel = _relative(E, kk, slack.mid) if sign > 0 else -math.inf
                info = {"E": E_est, "k": k, "slack": nstr(value, 6), "precision_bits": prec}
                if sign > 0:
                    info["log10_relative_slack"] = rel
                if E_of == "z":
                    info["z"] = z
                return ("ok" if sign >= 0 else "fail"), rel, info
    return "undecided", math.nan, {"E": E_est, "k": k, "precision_bits": prec}


def _relative(E: Any, k: Any, slack_mid: Any) -> float:
    """``log10(slack / (k^2 E^2 / 2))``: the difference relative to the lower bound of (10)."""
    bound = mpf(abs((k * k / 2) * (E * E)).mid)
    if bound == 0:
        return math.inf
    return float(log10(mpf(slack_mid) / bound))


def _search(
    sides: dict[str, Side], strategy: Any, E_of: str, examples: int, seed: int, order: int = 2
) -> tuple[dict[str, SearchOutcome], dict[str, int]]:
    """The search per side, and per side the number of points where the sides touch."""
    out = {}
    touching: dict[str, int] = {}
    for name, side in sides.items():
        touching[name] = 0

        def evaluate(ex: Any, side: Side = side, name: str = name) -> tuple[str, float, dict]:
            status, rel, info = _decide(side, ex[0], ex[1], E_of, order)
            if status == "ok" and not rel >= MEASURABLE_LOG10:
                touching[name] += 1
                return status, math.inf, info  # never ranked as the tightest point
            return status, rel, info

        res = hypothesis_search(strategy, evaluate, examples=examples, seed=seed)
        if res.worst is not None and res.worst["relative_slack"] == math.inf:
            res.worst = None  # every point touched: no measurable slack to report
        out[name] = res
    return out, touching


def _model_order(model: Any) -> int:
    """``cancellation_order`` of a model function, measured: the slope of
    ``log |V(E, 1) - E^2/2|`` (and of the upper side) between ``E = 1e-3`` and ``1e-4``, in
    512-bit arithmetic (no definition to expand)."""
    from mpmath import mp, mpf

    orders = [2]
    with workprec(512):
        for E1, E2 in ((mpf("1e-3"), mpf("1e-4")), (mpf("-1e-3"), mpf("-1e-4"))):
            for u in (lambda e: model(e, mpf(1), mp) - e * e / 2,
                      lambda e: e * e / (2 * (1 - e * e)) - model(e, mpf(1), mp)):
                try:
                    a, b = u(E1), u(E2)
                except (ArithmeticError, ValueError, TypeError):
                    continue
                if a != 0 and b != 0:
                    m = float(mp.log(abs(a / b)) / mp.log(abs(E1 / E2)))
                    if math.isfinite(m):
                        orders.append(int(round(m)) - 2)
    return max(orders)


def cancellation_order(barrier: Any) -> int:
    """Relative order ``m - 2`` of the differences of (10) at ``E = 0`` (``f - E^2/2 ~ E^m``),
    the larger of the two sides; measured for a model function."""
    if callable(barrier):
        return _model_order(barrier)
    d = resolve_subject(barrier).definition
    if d.p != 2:
        return 2
    f = d.f.expr
    orders = [2]
    for u in (f - E**2 / 2, E**2 / (2 * (1 - E**2)) - f):
        lead = leading_term(u)
        if lead is not None:
            orders.append(int(lead[0]) - 2)
    return max(orders)


def _identically_zero_sides(barrier: Any, fl: float, fu: float) -> set[str]:
    """Sides whose difference vanishes identically (the quadratic's lower side)."""
    if callable(barrier):
        return set()
    import sympy

    V = resolve_subject(barrier).definition.V
    from ..methods.definition import K

    diffs = {"lower": V - sympy.nsimplify(fl) * K**2 * E**2 / 2,
             "upper": sympy.nsimplify(fu) * K**2 * E**2 / (2 * (1 - E**2)) - V}  # fmt: skip
    return {s for s, u in diffs.items() if sympy.simplify(u) == 0}


def check_theorem1(
    which: str,
    barrier: Any = "universal",
    *,
    examples: int = 200,
    seed: int = 0,
    k_range: tuple[float, float] = K_RANGE,
    lower_factor: float = 1.0,
    upper_factor: float = 1.0,
) -> CheckResult:
    """Search for counterexamples to (9) or (10) on the open constraint set.

    (9): ``z^2/2 <= V(z, k) <= (k^2/2) z^2/(k^2 - z^2)``; (10): the same in ``E = z/k``,
    ``k^2 E^2/2 <= V <= (k^2/2) E^2/(1 - E^2)``, with ``V`` the chosen barrier.

    Parameters
    ----------
    which : {"9", "10"}
        The inequality.
    barrier : str, Method or callable
        A barrier as the checks accept it (a built-in name, a method id or file, see
        :mod:`._subject`) or a model ``V(E, k, ctx)``.
    examples : int
        Examples per side.
    seed : int
        Seed of the search.
    k_range : (float, float)
        Range of ``k`` [unit of ``z``].
    lower_factor, upper_factor : float
        Multiply the lower and upper bounds (``1`` is the paper's claim; other values are for
        testing that the check can fail).

    Returns
    -------
    CheckResult
    """
    name, model = get_model(barrier)
    sides = _sides(model, lower_factor, upper_factor)
    if which == "9":
        strategy = constrained_points(k_min=k_range[0], k_max=k_range[1])
        reference = "Theorem 1 (9)"
        claim = "z^2/2 <= V(z, k) <= (k^2/2) z^2/(k^2 - z^2) for all |z| < k, k > 0."
        E_of = "z"
    elif which == "10":
        lo, hi = math.log10(k_range[0]), math.log10(k_range[1])
        k = st.one_of(st.builds(lambda x: 10.0**x, st.floats(lo, hi)),
                      st.sampled_from([k_range[0], 1.0, k_range[1]]))  # fmt: skip
        strategy = st.tuples(normalized_errors(), k)
        reference = "Theorem 1 (10)"
        claim = "k^2 E^2/2 <= V <= (k^2/2) E^2/(1 - E^2) for all |E| < 1, k > 0."
        E_of = "E"
    else:  # pragma: no cover - internal
        raise ValueError(which)
    order = cancellation_order(barrier)
    exact = _identically_zero_sides(barrier, lower_factor, upper_factor)
    outcomes, touching = _search({s: f for s, f in sides.items() if s not in exact}, strategy,
                                 E_of, examples, seed, order)  # fmt: skip

    evidence: dict[str, Any] = {
        "examples_per_side": examples, "seed": seed, "k_range": list(k_range),
        "method": "hypothesis search; sign of each difference decided with mpmath.iv "
                  f"(precision grown up to {2**PRECISION_DOUBLINGS}x as E -> 0)",
        "relative_slack": "log10(difference / (k^2 E^2 / 2)); worst = smallest among the "
                          f"points where it is >= {MEASURABLE_LOG10:g} (the sides differ "
                          "measurably); points below are counted as touching",
        "measurable_log10": MEASURABLE_LOG10,
        "factors": {"lower": lower_factor, "upper": upper_factor},
        "cancellation_order": order,
    }  # fmt: skip
    if not callable(barrier):
        evidence["barrier"] = resolve_subject(barrier).describe()
    counterexample: dict[str, Any] | None = None
    undecided = 0
    for side in exact:
        evidence[side] = {"tried": 0, "holds": True,
                          "identically_zero": "the difference is 0 (sympy): equality"}
    for side, out in outcomes.items():
        entry: dict[str, Any] = {"tried": out.tried, "holds": out.counterexample is None,
                                 "touching": touching[side]}  # fmt: skip
        if out.worst is not None:
            entry["worst"] = out.worst
        else:
            entry["worst_note"] = "no point with a measurable difference"
        if out.counterexample is not None:
            entry["counterexample"] = out.counterexample
            counterexample = counterexample or {}
            counterexample[side] = out.counterexample
        if out.undecided:
            entry["undecided"] = out.undecided
            undecided += len(out.undecided)
        evidence[side] = entry
    if counterexample is not None:
        verdict = "failed"
        evidence["finding"] = "; ".join(
            f"{side} side fails, e.g. at E = {cx['E']:.6g}, k = {cx['k']:.6g} "
            f"(difference {cx['slack']})"
            if side in counterexample
            else f"{side} side: no counterexample in {outcomes[side].tried} examples"
            for side, cx in ((s, counterexample.get(s)) for s in outcomes)
        )
    elif undecided:
        verdict = "inconclusive"
    else:
        verdict = "passed"
    return CheckResult(claim=claim, reference=reference, barrier=name, verdict=verdict,
                       evidence=evidence, counterexample=counterexample)  # fmt: skip
