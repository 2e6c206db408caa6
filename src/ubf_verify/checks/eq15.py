"""Claim ``eq15``: the paper's expression (15) for ``V1_dot`` is the total time derivative.

The true derivative of ``V_i(z1_i(t), k_i(t))`` is ``dV/dz z_dot + dV/dk k_dot``, computed by
sympy with ``z`` and ``k`` functions of ``t``; it is compared with the printed expression
(spec section 4) on each sign region, and with the chain rule in the coordinates ``(E, k)``
(``(dV/dE)|_k E_dot + (dV/dk)|_E k_dot``), which is what (15) says it computes. A nonzero
difference is reported with its simplified form and a numeric witness.

The paper prints (15) for the universal barrier only; for any other barrier (the traditional
one, a method file's) the check verifies the ``(E, k)`` chain rule that (15) names, with ``V``
from the barrier's definition.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._common import CheckResult
from ._subject import resolve_subject
from ._symbolic import REGIONS, axis_model, is_zero, numeric_point, simplest

__all__ = ["check"]


def check(*, barrier: Any = "universal", seed: int = 0, **_: object) -> CheckResult:
    """Decide whether (15) equals the true ``V1_dot`` identically (see the module notes)."""
    sub = resolve_subject(barrier)
    rng = np.random.default_rng(seed)
    regions: dict[str, Any] = {}
    counterexample: dict[str, Any] = {}
    for region, (_, side) in REGIONS.items():
        m = axis_model(sub, side)
        entry: dict[str, Any] = {"true_dV_dt": str(simplest(m.dV_dt))}
        chain_ok = is_zero(m.chain_E_k - m.dV_dt)
        entry["chain_rule_in_E_k_equals_true"] = chain_ok
        if not chain_ok:
            counterexample[region] = {"chain_rule_residual": str(simplest(m.chain_E_k - m.dV_dt))}
        if m.printed_15 is not None:
            residual = m.printed_15 - m.dV_dt
            same = is_zero(residual)
            entry["printed_15_equals_true"] = same
            if not same:
                res = simplest(residual)
                witness = numeric_point(residual, m, side, rng, want="nonzero")
                entry["residual_printed_minus_true"] = str(res)
                counterexample[region] = {"residual_printed_minus_true": str(res),
                                          "witness": witness}  # fmt: skip
        regions[region] = entry
    evidence: dict[str, Any] = {"regions": regions, "barrier": sub.describe(),
                                "method": "sympy, z(t) and k(t) functions of t",
                                "covered": "an identity in z, k, z_dot, k_dot: every "
                                           "0 < |z| < k, k > 0, on both sign regions"}  # fmt: skip
    if sub.paper == "universal":
        claim = "The printed (15) equals the total time derivative of V1 on both sign regions."
        if counterexample:
            first = next(iter(counterexample.values()))
            evidence["finding"] = (
                "(15) is not an identity: printed - true = "
                f"{first.get('residual_printed_minus_true')} per axis (its last sum repeats "
                "the k_dot part of the first); the (E, k) chain rule without that sum is exact"
            )
    else:
        claim = ("The (E, k) chain rule that (15) names gives the total time derivative of V "
                 "on both sign regions.")  # fmt: skip
        evidence["note"] = "(15) is printed for the universal barrier only"
    return CheckResult(claim=claim, reference="(15)", barrier=sub.name,
                       verdict="failed" if counterexample else "proven",
                       evidence=evidence, counterexample=counterexample or None)  # fmt: skip
