"""Claim ``thm1-certified``: a rigorous proof of Theorem 1, (10), on the open set ``|E| < 1``.

After division by ``k^2``, (10) for the universal barrier is a statement in ``w = E^2`` alone:

    w/2 <= (1/2) log(1/(1 - w)) <= (1/2) w/(1 - w),     0 <= w <= (1 - delta)^2.

The proof has two parts, both carried out by the code:

1. **Series lemma** (near ``E = 0``, where both sides touch). With ``L(w) = sum_{j>=1} w^j/j``
   and ``w/(1 - w) = sum_{j>=1} w^j`` (``0 <= w < 1``), each difference is a power series
   ``c_1 w + sum_{j>=2} c_j w^j``. The code checks with sympy that the series sums to the
   closed-form difference and that every coefficient is ``>= 0`` (``c_j`` for a symbolic
   integer ``j >= 2``), so the difference is ``>= 0`` for ``0 <= w < 1``; the lemma is used
   on ``|E| <= series_switch``.
2. **Interval bisection** on ``series_switch <= |E| <= 1 - delta``: each box of ``|E|`` is
   evaluated with :mod:`mpmath.iv`; a box whose differences have positive lower bounds is
   proven, any other box is split, and a box whose difference has a negative upper bound is a
   certified counterexample.
3. **Boundary part** on ``1 - delta <= |E| < 1``: the differences in ``d = 1 - |E|``, by
   :func:`~ubf_verify.sign_certificate.certify_boundary` (interval enclosures on boxes of
   ``d`` down to the boundary,
   closed by the sign of the derivative in ``d``).

The verdict is ``certified`` only when the three parts cover ``0 < |E| < 1``; the evidence
names the set covered (``covered``) and what is not (``uncovered``).

Any other barrier ``V = k^p f(E)`` with ``p = 2`` gives the statement
``E^2/2 <= f(E) <= (1/2) E^2/(1 - E^2)`` in ``E`` alone, proven for each side by
:func:`~ubf_verify.sign_certificate.certify_sign` (Taylor part with a rigorous remainder near 0,
bisection elsewhere; on both signs of ``E`` unless ``f`` is even). With ``p != 2`` (the traditional
barrier, ``p = 0``) the analogue ``k^2 E^2/2 <= V(E, k) <= (k^2/2) E^2/(1 - E^2)`` depends on
``k`` as well; the same bisection runs over boxes of ``(E, log10 k)`` and reports the boxes
where each side is certified to fail.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import sympy
from mpmath import iv, mpf, nstr

from ..methods.definition import E
from ..sign_certificate import certify_boundary, certify_sign
from ._common import CheckResult, workprec
from ._subject import resolve_subject

__all__ = [
    "DELTA",
    "SERIES_SWITCH",
    "BisectionResult",
    "bisect_1d",
    "bisect_2d",
    "check",
    "series_lemma",
]

#: Distance of the last box to ``|E| = 1``.
DELTA: float = 1e-6
#: ``|E|`` up to which the series lemma closes the proof.
SERIES_SWITCH: float = 0.5
#: Working precision of the interval evaluations [bits].
PRECISION: int = 80
#: Largest number of boxes evaluated per side.
MAX_BOXES: int = 20000
#: Budget of the two-dimensional map of the traditional barrier, per side.
MAX_BOXES_2D: int = 4000
#: Smallest box width before an undecided box is given up [in |E| or log10 k].
MIN_WIDTH: float = 1e-12
#: ``log10 k`` range of the traditional barrier's two-dimensional bisection.
LOG10_K_RANGE: tuple[float, float] = (-3.0, 3.0)

Slack = Callable[..., Any]


@dataclass
class BisectionResult:
    """Outcome of a bisection.

    Attributes
    ----------
    proven_boxes : int
        Boxes on which the difference is certified ``>= 0``.
    failed_boxes : list of dict
        Boxes on which it is certified ``< 0`` (at most ``keep`` of them, widest first).
    n_failed : int
        Number of such boxes.
    undecided_boxes : list of dict
        Boxes left undecided (budget or width exhausted).
    n_undecided : int
        Their number.
    evaluations : int
        Interval evaluations made.
    worst_lower_bound : str
        Smallest lower bound of the difference over the proven boxes.
    """

    proven_boxes: int = 0
    failed_boxes: list[dict[str, Any]] = field(default_factory=list)
    n_failed: int = 0
    undecided_boxes: list[dict[str, Any]] = field(default_factory=list)
    n_undecided: int = 0
    evaluations: int = 0
    worst_lower_bound: str = "inf"
    failed_area: float = 0.0
    extent: dict[str, list[float]] = field(default_factory=dict)
    _worst: Any = field(default=None, repr=False)

    def sort_box(self, value: Any) -> tuple[bool | None, Any, Any]:
        """Count the interval ``value`` of the difference on one box: ``True`` when it is
        certified ``>= 0`` (a proven box; its lower end is kept for :meth:`close`),
        ``False`` when certified ``< 0`` (counted in :attr:`n_failed`), ``None`` when
        undecided; with the two ends of ``value``."""
        low, high = mpf(value.a), mpf(value.b)
        if low >= 0:
            self.proven_boxes += 1
            self._worst = low if self._worst is None else min(self._worst, low)
            return True, low, high
        if high < 0:
            self.n_failed += 1
            return False, low, high
        return None, low, high

    def close(self) -> None:
        """Set :attr:`worst_lower_bound` from the proven boxes counted by :meth:`sort_box`."""
        self.worst_lower_bound = "inf" if self._worst is None else nstr(self._worst, 6)

    @property
    def certified(self) -> bool:
        return self.n_failed == 0 and self.n_undecided == 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "proven_boxes": self.proven_boxes, "n_failed": self.n_failed,
            "failed_boxes": self.failed_boxes[:5], "n_undecided": self.n_undecided,
            "undecided_boxes": self.undecided_boxes[:5], "evaluations": self.evaluations,
            "worst_lower_bound": self.worst_lower_bound, **({"failed_extent": self.extent}
                                                             if self.extent else {}),
        }  # fmt: skip


def bisect_1d(
    slack: Slack,
    lo: float,
    hi: float,
    *,
    max_boxes: int = MAX_BOXES,
    min_width: float = MIN_WIDTH,
    precision: int = PRECISION,
) -> BisectionResult:
    """Certify ``slack(E) >= 0`` for all ``E`` in ``[lo, hi]`` by interval bisection.

    Parameters
    ----------
    slack : callable
        ``slack(E_interval) -> interval`` written with :mod:`mpmath.iv` operations.
    lo, hi : float
        The range of ``E``.
    max_boxes, min_width, precision
        Budget, smallest box width and working precision [bits].

    Returns
    -------
    BisectionResult
    """
    out = BisectionResult()
    stack = [(mpf(lo), mpf(hi))]
    with workprec(precision):
        while stack:
            a, b = stack.pop()
            if out.evaluations >= max_boxes:
                out.n_undecided += 1 + len(stack)
                out.undecided_boxes.append({"E": [float(a), float(b)], "reason": "budget"})
                break
            out.evaluations += 1
            proven, low, high = out.sort_box(slack(iv.mpf([a, b])))
            if proven is False:
                if len(out.failed_boxes) < 20:
                    out.failed_boxes.append(
                        {"E": [float(a), float(b)], "difference": [nstr(low, 6), nstr(high, 6)]}
                    )
            elif proven is None and b - a < min_width:
                out.n_undecided += 1
                out.undecided_boxes.append({"E": [float(a), float(b)], "reason": "width"})
            elif proven is None:
                m = (a + b) / 2
                stack.extend([(m, b), (a, m)])
    out.close()
    return out


def bisect_2d(
    slack: Slack,
    box: tuple[tuple[float, float], tuple[float, float]],
    *,
    max_boxes: int = MAX_BOXES,
    min_width: float = 1e-3,
    precision: int = PRECISION,
) -> BisectionResult:
    """Map the sign of ``slack(E, log10k)`` over a box by interval bisection.

    Boxes are split widest-first (by the width of the difference's enclosure) until each is
    certified ``>= 0`` or ``< 0`` or narrower than ``min_width`` on both axes.

    Parameters
    ----------
    slack : callable
        ``slack(E_interval, log10k_interval) -> interval``.
    box : ((float, float), (float, float))
        Ranges of ``E`` and ``log10 k``.

    Returns
    -------
    BisectionResult
        ``failed_area`` is the fraction of the box certified to fail, ``extent`` the ranges
        of ``E`` and ``log10 k`` covered by failing boxes.
    """
    out = BisectionResult()
    (e0, e1), (l0, l1) = box
    area = (e1 - e0) * (l1 - l0)
    heap: list[tuple[float, int, tuple[Any, ...]]] = []
    counter = 0
    ext = {"E": [math.inf, -math.inf], "log10_k": [math.inf, -math.inf]}
    with workprec(precision):

        def push(bx: tuple[Any, ...]) -> None:
            nonlocal counter
            a, b, c, d = bx
            out.evaluations += 1
            proven, low, high = out.sort_box(slack(iv.mpf([a, b]), iv.mpf([c, d])))
            if proven is False:
                out.failed_area += float((b - a) * (d - c)) / area
                ext["E"] = [min(ext["E"][0], float(a)), max(ext["E"][1], float(b))]
                ext["log10_k"] = [min(ext["log10_k"][0], float(c)), max(ext["log10_k"][1],
                                                                         float(d))]
                out.failed_boxes.append({"E": [float(a), float(b)],
                                         "log10_k": [float(c), float(d)],
                                         "k": [10 ** float(c), 10 ** float(d)],
                                         "difference": [nstr(low, 6), nstr(high, 6)],
                                         "_size": float((b - a) * (d - c))})  # fmt: skip
            elif proven is None:
                counter += 1
                heapq.heappush(heap, (-float((b - a) * (d - c)), counter, bx))

        push((mpf(e0), mpf(e1), mpf(l0), mpf(l1)))
        while heap:
            if out.evaluations >= max_boxes:
                break
            _, _, (a, b, c, d) = heapq.heappop(heap)
            if b - a < min_width and d - c < min_width:
                out.n_undecided += 1
                if len(out.undecided_boxes) < 5:
                    out.undecided_boxes.append({"E": [float(a), float(b)],
                                                "log10_k": [float(c), float(d)]})  # fmt: skip
                continue
            if (b - a) >= (d - c) * 0.25:
                m = (a + b) / 2
                push((a, m, c, d))
                push((m, b, c, d))
            else:
                m = (c + d) / 2
                push((a, b, c, m))
                push((a, b, m, d))
        out.n_undecided += len(heap)
        for _, _, (a, b, c, d) in heap[:5]:
            out.undecided_boxes.append({"E": [float(a), float(b)],
                                        "log10_k": [float(c), float(d)]})  # fmt: skip
    out.failed_boxes.sort(key=lambda x: -x["_size"])
    for entry in out.failed_boxes:
        entry.pop("_size")
    out.failed_boxes = out.failed_boxes[:5]
    if out.n_failed:
        out.extent = ext
    out.close()
    return out


def series_lemma(lower_factor: float = 1.0, upper_factor: float = 1.0) -> dict[str, Any]:
    """Check the series lemma for both differences of (10) divided by ``k^2 / 2``.

    ``L(w) - f_l w = (1 - f_l) w + sum_{j>=2} w^j / j`` and
    ``f_u w/(1 - w) - L(w) = (f_u - 1) w + sum_{j>=2} (f_u - 1/j) w^j`` for ``0 <= w < 1``.

    Returns
    -------
    dict
        Per side: ``series_sums_to_closed_form`` (sympy), ``c1``, ``cj`` (as text),
        ``coefficients_nonnegative`` (``True``, or ``False`` with the first negative one),
        and ``holds``.
    """
    w = sympy.Symbol("w", positive=True)
    j = sympy.Symbol("j", integer=True, positive=True)
    m = sympy.Symbol("m", integer=True, nonnegative=True)
    fl = sympy.nsimplify(lower_factor)
    fu = sympy.nsimplify(upper_factor)
    L = -sympy.log(1 - w)
    sides = {
        "lower": (L - fl * w, 1 - fl, 1 / j),
        "upper": (fu * w / (1 - w) - L, fu - 1, fu - 1 / j),
    }
    out: dict[str, Any] = {}
    for name, (closed, c1, cj) in sides.items():
        total = _branch_inside(sympy.summation(cj * w**j, (j, 2, sympy.oo)), w)
        sums = sympy.simplify(c1 * w + total - closed) == 0
        cj_m = sympy.simplify(cj.subs(j, m + 2))
        nonneg_j = bool(cj_m.is_nonnegative)
        first_negative = None
        if not nonneg_j:
            for jj in range(2, 200):
                if cj.subs(j, jj) < 0:
                    first_negative = jj
                    break
        c1_ok = bool(c1 >= 0)
        out[name] = {
            "series_sums_to_closed_form": bool(sums),
            "c1": str(c1),
            "cj_for_j_ge_2": str(cj),
            "cj_nonnegative_for_all_j_ge_2": nonneg_j,
            "first_negative_cj": first_negative,
            "holds": bool(sums and nonneg_j and c1_ok),
        }
    return out


def _branch_inside(expr: sympy.Expr, w: sympy.Symbol) -> sympy.Expr:
    """Replace each ``Piecewise`` by its branch valid on ``0 < w < 1``.

    A branch is taken only if its condition is true at ``w = 1/4``, ``1/2`` and ``3/4`` and is
    an interval condition in ``w`` (as sympy's ``summation`` returns for these series).
    """

    def pick(*args: Any) -> sympy.Expr:
        for value, cond in args:
            if all(bool(cond.subs(w, sympy.Rational(n, 4))) for n in (1, 2, 3)):
                if cond is sympy.true or cond.free_symbols <= {w}:
                    return value
        raise ValueError("no branch of the summation is valid on 0 < w < 1")

    return expr.replace(lambda e: isinstance(e, sympy.Piecewise), lambda e: pick(*e.args))


def _L(E: Any) -> Any:
    return iv.log(1 / (1 - E * E))


def _universal_slacks(fl: float, fu: float) -> dict[str, Slack]:
    return {
        "lower": lambda E: _L(E) - fl * (E * E),
        "upper": lambda E: fu * (E * E) / (1 - E * E) - _L(E),
    }


def _two_dimensional_slacks(sub: Any) -> dict[str, Slack]:
    """The sides of (10) as functions of ``(E, log10 k)`` for a barrier of any ``p``."""

    def k_of(lk: Any) -> Any:
        return iv.exp(lk * iv.log(10))

    def V(E: Any, lk: Any) -> Any:
        return sub.definition.mp_V(E, k_of(lk), iv)

    return {
        "lower": lambda E, lk: V(E, lk) - k_of(lk) ** 2 * (E * E) / 2,
        "upper": lambda E, lk: k_of(lk) ** 2 * (E * E) / (2 * (1 - E * E)) - V(E, lk),
    }


def _point_witness(slack: Slack, E: float) -> dict[str, Any] | None:
    """A certified failing point ``E = 2^-j`` of a 1-D slack near 0, if any."""
    with workprec(PRECISION * 4):
        for jj in range(1, 60):
            e = mpf(2) ** -jj
            value = slack(iv.mpf(e))
            if mpf(value.b) < 0:
                return {"E": float(e), "difference": nstr(mpf(value.b), 6)}
    return None


def check(
    *,
    barrier: str = "universal",
    delta: float = DELTA,
    series_switch: float = SERIES_SWITCH,
    lower_factor: float = 1.0,
    upper_factor: float = 1.0,
    max_boxes: int = MAX_BOXES,
    progress: Callable[[str], None] | None = None,
    **_: object,
) -> CheckResult:
    """Prove (10) on ``0 < |E| < 1`` (universal), or map where its analogue fails.

    Parameters
    ----------
    barrier : str or Method
        A barrier as the checks accept it (a built-in name, a method id or file).
    delta : float
        The bisection in ``E`` ends at ``|E| = 1 - delta``; the boundary part covers the rest.
    series_switch : float
        ``|E|`` below which the series lemma is used (universal barrier).
    lower_factor, upper_factor : float
        Multiply the bounds (``1``: the paper's claim; other values test that the check can
        fail).
    max_boxes : int
        Interval-evaluation budget per side.

    Returns
    -------
    CheckResult
        ``certified`` with ``delta`` and the number of boxes, or ``failed`` with the box.
    """
    if progress is not None:
        progress("thm1-certified: interval bisection")
    sub = resolve_subject(barrier)
    if sub.definition.p != 2:
        return _two_dimensional(sub, delta, min(max_boxes, MAX_BOXES_2D))
    if sympy.srepr(sub.definition.V) != sympy.srepr(resolve_subject("universal").definition.V):
        return _generic(sub, delta, lower_factor, upper_factor, max_boxes)
    lemma = series_lemma(lower_factor, upper_factor)
    slacks = _universal_slacks(lower_factor, upper_factor)
    fl_s, fu_s = sympy.nsimplify(lower_factor), sympy.nsimplify(upper_factor)
    L = sympy.log(1 / (1 - E**2))
    boundary_slacks = {"lower": L / 2 - fl_s * E**2 / 2,
                       "upper": fu_s * E**2 / (2 * (1 - E**2)) - L / 2}  # fmt: skip
    sides: dict[str, Any] = {}
    counterexample: dict[str, Any] = {}
    undecided = False
    uncovered: list[str] = []
    for name, slack in slacks.items():
        res = bisect_1d(slack, series_switch, 1 - delta, max_boxes=max_boxes)
        entry = {"series_lemma": lemma[name], "bisection": res.as_dict()}
        if res.n_failed:
            counterexample[name] = {"box": res.failed_boxes[0]}
        if not lemma[name]["holds"]:
            witness = _point_witness(slack, series_switch)
            if witness is not None:
                counterexample.setdefault(name, {})["point_near_0"] = witness
            else:
                undecided = True
        if res.n_undecided:
            undecided = True
        # from exactly where the bisection ended (``1 - delta`` is rounded, ``1 - (1 - delta)``
        # is exact): no sliver between the two parts
        near = certify_boundary(boundary_slacks[name], 1, strict=False,
                                delta=1.0 - (1.0 - delta))  # fmt: skip
        entry["boundary_part"] = {k: v for k, v in near.items() if k != "witness"}
        if near["status"] == "failed":
            counterexample.setdefault(name, {})["near_boundary"] = near["witness"]
        elif near["status"] != "certified":
            undecided = True
            uncovered.append(f"{name} side: {near['uncovered']} (|E| = 1 - d)")
        sides[name] = entry
    evidence: dict[str, Any] = {
        "delta": delta, "series_switch": series_switch, "precision_bits": PRECISION,
        "max_boxes_per_side": max_boxes, "factors": {"lower": lower_factor, "upper": upper_factor},
        "boxes": sum(s["bisection"]["proven_boxes"] for s in sides.values()),
        "statement": "w/2 <= (1/2) log(1/(1-w)) <= (1/2) w/(1-w), w = E^2 < 1",
        "covered": None if uncovered or undecided else
        f"0 < |E| < 1, every k > 0 (series lemma on |E| <= {series_switch:g}, bisection on "
        f"[{series_switch:g}, 1 - {delta:g}], boundary part on 1 - {delta:g} <= |E| < 1; "
        "both signs of E, the sides being even in E)",
        "uncovered": uncovered or None,
        **sides,
    }  # fmt: skip
    if counterexample:
        verdict = "failed"
    elif undecided:
        verdict = "inconclusive"
    else:
        verdict = "certified"
    return CheckResult(
        claim="After division by k^2, (10) holds for every |E| < 1 "
              "(series lemma near E = 0, interval bisection, boundary part in d = 1 - |E|).",
        reference="Theorem 1 (10) certified", barrier=sub.name, verdict=verdict,
        evidence=evidence, counterexample=counterexample or None,
    )  # fmt: skip


def _generic(
    sub: Any, delta: float, fl: float, fu: float, max_boxes: int
) -> CheckResult:
    """(10) divided by ``k^2`` for a barrier ``V = k^2 f(E)``: sign certificates in ``E``."""
    d = sub.definition
    f = d.f.expr
    fl_s, fu_s = sympy.nsimplify(fl), sympy.nsimplify(fu)
    even = d.f.step == 2 and d.f.valuation % 2 == 0
    sides_E = (1,) if even else (1, -1)
    slacks = {"lower": f - fl_s * E**2 / 2, "upper": fu_s * E**2 / (2 * (1 - E**2)) - f}
    sides: dict[str, Any] = {}
    counterexample: dict[str, Any] = {}
    statuses = []
    signs = "both signs of E: f is even" if even else "E > 0 and E < 0"
    for name, u in slacks.items():
        res = certify_sign(u, strict=False, sides=sides_E, delta=delta, max_boxes=max_boxes)
        sides[name] = {"difference": str(u), "status": res.status, **res.evidence}
        statuses.append(res.status)
        if res.status == "failed":
            counterexample[name] = res.witness
    if counterexample:
        verdict = "failed"
    elif all(s in ("certified", "identically zero") for s in statuses):
        verdict = "certified"
    else:
        verdict = "inconclusive"
    evidence = {
        "barrier": sub.describe(), "delta": delta, "precision_bits": PRECISION,
        "factors": {"lower": fl, "upper": fu}, "f_even": even,
        "statement": "E^2/2 <= f(E) <= (1/2) E^2/(1-E^2) for 0 < |E| < 1, V = k^2 f(E)",
        "method": "Taylor part with a rigorous remainder near E = 0, interval bisection "
                  "(mpmath.iv), boundary part in d = 1 - |E|", **sides,
        "covered": (f"0 < |E| < 1, every k > 0 ({signs})" if verdict == "certified" else None),
        "uncovered": [u for n in slacks for u in (sides[n].get("uncovered") or [])] or None,
        "finding": "; ".join(f"{n} side: {s}" for n, s in zip(slacks, statuses, strict=True)),
    }  # fmt: skip
    return CheckResult(
        claim="After division by k^2, (10) holds for every |E| < 1.",
        reference="Theorem 1 (10) certified", barrier=sub.name, verdict=verdict,
        evidence=evidence, counterexample=counterexample or None,
    )  # fmt: skip


def _two_dimensional(sub: Any, delta: float, max_boxes: int) -> CheckResult:
    d = sub.definition
    even = d.f.step == 2 and d.f.valuation % 2 == 0
    box = ((0.0 if even else -(1.0 - delta), 1.0 - delta), LOG10_K_RANGE)
    sides: dict[str, Any] = {}
    counterexample: dict[str, Any] = {}
    for name, slack in _two_dimensional_slacks(sub).items():
        res = bisect_2d(slack, box, max_boxes=max_boxes)
        sides[name] = res.as_dict() | {"failed_fraction_of_box": res.failed_area}
        if res.n_failed:
            counterexample[name] = res.failed_boxes[0]
    findings = []
    for name in ("lower", "upper"):
        ext = sides[name].get("failed_extent")
        if ext:
            lk = ext["log10_k"]
            findings.append(
                f"{name} side certified to fail on boxes with k in "
                f"[{10 ** lk[0]:.4g}, {10 ** lk[1]:.4g}] "
                f"({100 * sides[name]['failed_fraction_of_box']:.1f}% of the box)"
            )
        else:
            findings.append(f"{name} side: no failing box found")
    evidence = {
        "barrier": sub.describe(),
        "statement": "k^2 E^2/2 <= V(E, k) <= (k^2/2) E^2/(1-E^2)",
        "box": {"E": list(box[0]), "log10_k": list(box[1])}, "delta": delta,
        "precision_bits": PRECISION, "max_boxes_per_side": max_boxes, **sides,
        "finding": "; ".join(findings),
    }  # fmt: skip
    return CheckResult(
        claim=f"(10) holds for this barrier (V = k^{d.p} f(E)) on |E| <= 1 - delta, "
              f"10^{LOG10_K_RANGE[0]:g} <= k <= 10^{LOG10_K_RANGE[1]:g}.",
        reference="Theorem 1 (10) certified", barrier=sub.name,
        verdict="failed" if counterexample else "inconclusive",
        evidence=evidence, counterexample=counterexample or None,
    )  # fmt: skip
