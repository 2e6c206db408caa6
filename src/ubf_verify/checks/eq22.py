"""Claim ``eq22``: inequality (22) holds along the closed loop, symbolically.

With the true derivative of ``V_i`` along the closed loop the method defines (``z_dot =
(R z2)_i - (H1_i + [hbar1] Hbar1_i) z - [n derived] n_i``, :mod:`ubf_verify.loop_symbolic`:
the method's barrier, ``n`` and ``[law] hbar1``), the difference

    D = V1_dot - [ -sum_i H1_i k_i^2 E_i^2/(1 - E_i^2) + Upsilon^T R z2 ]        (22)

is computed per axis and sign region, simplified, and proven ``<= 0`` by
:func:`._symbolic.nonpositive_certificate`. For the traditional barrier with (39)-(40)
the analogue is ``V_T_dot <= -sum_i H1_i z1_i Upsilon_T,i + Upsilon_T^T R z2``.

For any other barrier ``V = k^p f(E)`` (spec section 8) the right side is
``-sum_i H1_i z1_i Upsilon_i + Upsilon^T R z2`` and ``D = A Hbar1 + B`` with
``A = -z Upsilon = -k^p E f'(E)``. With ``n`` derived the bracket
``(dV/dk) k_dot - Upsilon n`` cancels, ``B = 0`` exactly (sympy), and (22) holds iff
``E f'(E) >= 0`` on the region. With ``n = 0`` it does not cancel: ``B = k_dot k^(p-1) h(E)``,
and since ``Hbar1 >= |k_dot|/k`` (with equality for ``beta = 0`` and the other bound at
rest), (22) holds for every rate iff ``E f'(E) - |h(E)| >= 0``, i.e. ``2 E f' - p f >= 0``
and ``p f >= 0``. A law without ``Hbar1`` (``hbar1 = false``) has ``A = 0``: with ``n = 0``
(22) then holds for every rate iff ``h(E) = 0``, which the same two conditions express. Each
sign condition in ``E`` alone is decided by
:func:`~ubf_verify.sign_certificate.certify_sign` on the region's half of ``0 < |E| < 1`` (or by
sympy); a refuted condition gives an exact witness point (rational
``E``, ``k = 1``, ``k_dot = +-3``, the other bound at rest, ``beta = 0``) where ``D > 0``.

The evidence names the law (``law``) and the set covered (``covered``): one axis on both
sign regions, every ``0 < |z| < k``, ``k > 0``, rates ``k_l_dot``, ``k_u_dot``, ``beta >= 0``,
``H1 > 0`` and ``w``; that is every axis and every instant of the loop, since (22) is a sum
of one-axis terms.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..methods.definition import E
from ..sign_certificate import certify_sign
from ._common import CheckResult
from ._subject import resolve_subject
from ._symbolic import (
    HBAR,
    REGIONS,
    AxisModel,
    axis_model,
    is_zero,
    nonpositive_certificate,
    numeric_point,
    simplest,
)

#: The bisection of a sign condition in ``E`` ends at ``|E| = 1 - DELTA`` (the boundary part
#: of :func:`~ubf_verify.sign_certificate.certify_sign` covers the rest of the open set).
DELTA: float = 1e-9
#: Magnitude of the bound rate at a witness point [m/s].
WITNESS_RATE: int = 3
#: The set (22) is claimed on, per axis.
COVERED: str = ("every axis, both sign regions: 0 < |z| < k, k > 0, every k_l_dot, k_u_dot, "
                "beta >= 0, H1 > 0 and w = (R z2)_i real")


def _in_E(expr: Any, m: AxisModel, p: Any) -> Any:
    """``expr(z = E k, k) / k^p`` as a function of ``E`` alone (``None`` if it is not)."""
    import sympy

    from ._symbolic import Z

    out = sympy.simplify(expr.subs(Z, E * m.k) / m.k**p)
    return None if out.free_symbols - {E} else out


def _witness(D: Any, m: AxisModel, side: str, E_value: float) -> dict[str, Any] | None:
    """``D`` at an exact point: ``E`` (a nearby rational), ``k = 1``, ``k_dot = +-WITNESS_RATE``
    (the sign that makes ``D`` larger), the other bound at rest, ``beta = 0``, ``H1 = 1``,
    ``w = 0``; ``None`` when ``D <= 0`` at both."""
    import sympy

    from ._symbolic import BETA, H1, KL, KLD, KU, KUD, W, Z

    E_exact = sympy.Rational(E_value).limit_denominator(64)
    if not 0 < abs(E_exact) < 1:
        E_exact = sympy.Rational(E_value)  # the double itself, exactly
    if not 0 < abs(E_exact) < 1:
        return None
    best = None
    for kdot in (WITNESS_RATE, -WITNESS_RATE):
        vals = {KL: 1, KU: 1, KLD: 0, KUD: 0, H1: 1, BETA: 0, W: 0}
        vals[m.k_dot] = kdot
        vals[Z] = E_exact
        exact = sympy.nsimplify(sympy.simplify(D.subs(HBAR, m.Hbar1).subs(vals)))
        number = sympy.N(exact, 30)
        if not (number.is_real and number.is_finite):
            continue
        value = float(number)
        if best is None or value > best["value"]:
            best = {str(s): (str(v) if not isinstance(v, int) else v) for s, v in vals.items()}
            best |= {"E": str(E_exact), "value": value, "value_exact": str(exact)}
    return best if best is not None and best["value"] > 0 else None


def _generic_certificate(D: Any, m: AxisModel, sub: Any, side: str) -> dict[str, Any]:
    """The sign conditions of the module notes, for any barrier."""
    import sympy

    p = sub.definition.p
    q = sympy.expand(D)
    A = q.coeff(HBAR, 1)
    B = sympy.simplify(q - A * HBAR)
    sign = 1 if side == "u" else -1
    out: dict[str, Any] = {"A (coefficient of Hbar1)": str(A), "B": str(B), "proven": False}
    A_E = _in_E(-A, m, p)
    if A_E is None:
        out["reason"] = "-A / k^p is not a function of E alone"
        return out
    conditions = {"E f'(E) >= 0": A_E}
    if A == 0:
        out["Hbar1"] = "absent from the law (hbar1 = false): nothing dominates the bracket"
    if not is_zero(B):
        B_E = _in_E(B / m.k_dot, m, p - 1)
        if B_E is None:
            out["reason"] = "B / (k_dot k^(p-1)) is not a function of E alone"
            return out
        conditions = {"E f'(E) - h(E) >= 0": sympy.simplify(A_E - B_E),
                      "E f'(E) + h(E) >= 0": sympy.simplify(A_E + B_E)}  # fmt: skip
        out["bracket"] = "does not cancel (n = 0): Hbar1 >= |k_dot|/k must dominate it"
    else:
        out["bracket"] = "cancels exactly (n derived)"
    results: dict[str, Any] = {}
    statuses = []
    for name, u in conditions.items():
        if sympy.ask(sympy.Q.nonnegative(u), sympy.Q.real(E)) is True:
            results[name] = {"u": str(u), "status": "proven (sympy)"}
            statuses.append("proven")
            continue
        res = certify_sign(u, strict=False, sides=(sign,), delta=DELTA)
        results[name] = {"u": str(u), "status": res.status, **res.evidence}
        statuses.append(res.status)
        if res.status == "failed":
            w = res.witness or {}
            E_at = w.get("point", {}).get("E") if "point" in w else None
            if E_at is None and "box" in w:
                E_at = sum(w["box"]["E"]) / 2
            results[name]["witness"] = w
            if E_at is not None:
                out["witness"] = _witness(D, m, side, float(E_at))
    out["conditions"] = results
    out["statuses"] = statuses
    if "failed" in statuses:
        out["refuted"] = True
    elif all(s in ("proven", "identically zero") for s in statuses):
        out["proven"] = True
        out["strength"] = "proven"
    elif all(s in ("proven", "identically zero", "certified") for s in statuses):
        out["proven"] = True
        out["strength"] = "certified"
    else:
        out["reason"] = "a sign condition is undecided"
    return out

__all__ = ["check"]


def _cross_check(sub: Any, verdict: str, h1_factor: float, evidence: dict[str, Any],
                 refuted: dict[str, Any], diffs: dict[str, Any]) -> str:  # fmt: skip
    """The z3 question of :mod:`.smt` per region; a disagreement makes the verdict
    ``inconclusive`` and is named in the evidence, a z3 counterexample joins the witnesses."""
    from . import smt

    cross: dict[str, Any] = {}
    disagree = []
    for region, (_, side) in REGIONS.items():
        m, D = diffs[region]
        res = smt.eq22_condition(sub, side, h1_factor=h1_factor, model=m, difference=D)
        cross[region] = res.as_dict()
        # a refutation is per region: z3 on another region cannot contradict it
        if smt.contradicts(verdict, res) and (verdict != "failed" or region in refuted):
            disagree.append(f"{region}: sympy/intervals say {verdict}, z3 says {res.status}")
        if res.status == "refuted" and region in refuted:
            refuted[region]["z3_witness"] = {"point": res.model, "value": res.value_at_model}
    evidence["cross_check"] = cross
    if disagree:
        evidence["disagreement"] = "; ".join(disagree)
        return "inconclusive"
    return verdict


def check(*, barrier: Any = "universal", seed: int = 0, h1_factor: float = 1.0,
          **_: object) -> CheckResult:  # fmt: skip
    """Prove or refute (22) (or its traditional analogue) for the controller as designed.

    Parameters
    ----------
    barrier : str or Method
        A barrier as the checks accept it (a built-in name, a method id or file).
    seed : int
        Seed of the numeric witness search.
    h1_factor : float
        Multiplies ``H1`` in the right side (``1``: the paper's claim; larger values test
        that the check can fail).
    """
    import sympy

    from ._symbolic import H1

    sub = resolve_subject(barrier)
    rng = np.random.default_rng(seed)
    regions: dict[str, Any] = {}
    refuted: dict[str, Any] = {}
    diffs: dict[str, Any] = {}
    unproven = False
    strength = "proven"
    for region, (_, side) in REGIONS.items():
        m = axis_model(sub, side)
        rhs = m.rhs_22.subs(H1, sympy.nsimplify(h1_factor) * H1)
        D = simplest(m.dV_dt_loop - rhs)
        diffs[region] = (m, D)
        cert = nonpositive_certificate(D, m)
        entry = {"V_dot_minus_rhs": str(D), "certificate": cert, "law": m.loop.describe()}
        if not cert["proven"] and h1_factor == 1.0:
            gen = _generic_certificate(D, m, sub, side)
            entry["sign_conditions"] = gen
            if gen["proven"]:
                cert["proven"] = True
                if gen["strength"] == "certified":
                    strength = "certified"
            elif gen.get("refuted") and gen.get("witness"):
                refuted[region] = {"V_dot_minus_rhs": str(D), "witness": gen["witness"]}
                regions[region] = entry
                continue
        if not cert["proven"]:
            witness = numeric_point(D, m, side, rng, want="positive")
            entry["witness"] = witness
            if witness is not None:
                refuted[region] = {"V_dot_minus_rhs": str(D), "witness": witness}
            else:
                unproven = True
        regions[region] = entry
    rhs_text = {"universal": "-sum H1_i k_i^2 E_i^2/(1-E_i^2) + Upsilon^T R z2",
                "traditional": "-sum H1_i z1_i Upsilon_T,i + Upsilon_T^T R z2"}.get(
        sub.paper or "", "-sum H1_i z1_i Upsilon_i + Upsilon^T R z2")  # fmt: skip
    loop = m.loop
    evidence: dict[str, Any] = {"barrier": sub.describe(), "rhs": rhs_text,
                                "h1_factor": h1_factor, "regions": regions,
                                "law": {"hbar1": loop.use_hbar,
                                        "n": "derived" if loop.derive_n else "zero",
                                        "z1_dot": str(loop.z1_dot),
                                        "source": "ubf_verify.loop_symbolic (the method's "
                                                  "law, as control_terms integrates it)"},
                                "covered": COVERED, "delta_of_bisection": DELTA,
                                "method": "sympy; one axis with w = (R z2)_i"}  # fmt: skip
    if refuted:
        verdict = "failed"
    elif unproven:
        verdict = "inconclusive"
    else:
        verdict = strength
        evidence["finding"] = "; ".join(f"{r}: V_dot - rhs = {e['V_dot_minus_rhs']}"
                                        for r, e in regions.items())  # fmt: skip
    verdict = _cross_check(sub, verdict, h1_factor, evidence, refuted, diffs)
    if verdict not in ("proven", "certified"):  # the set is named only where it is proven
        evidence["covered"] = None
        evidence["claimed_on"] = COVERED
    return CheckResult(
        claim=f"Along the closed loop, V1_dot <= {rhs_text} on both sign regions.",
        reference="(22)", barrier=sub.name, verdict=verdict, evidence=evidence,
        counterexample=refuted or None,
    )  # fmt: skip
