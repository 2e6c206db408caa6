"""Claim ``eq22``: inequality (22) holds along the closed loop, symbolically.

With the true derivative of ``V_i`` along the closed loop (``z_dot = (R z2)_i - (H1_i +
Hbar1_i) z - n_i``, see :mod:`._symbolic`), the difference

    D = V1_dot - [ -sum_i H1_i k_i^2 E_i^2/(1 - E_i^2) + Upsilon^T R z2 ]        (22)

is computed per axis and sign region, simplified, and proven ``<= 0`` by
:func:`._symbolic.nonpositive_certificate`. For the traditional barrier with (39)-(40)
the analogue is ``V_T_dot <= -sum_i H1_i z1_i Upsilon_T,i + Upsilon_T^T R z2``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._common import CheckResult
from ._symbolic import REGIONS, axis_model, nonpositive_certificate, numeric_point, simplest

__all__ = ["check"]


def check(*, barrier: str = "universal", seed: int = 0, h1_factor: float = 1.0,
          **_: object) -> CheckResult:  # fmt: skip
    """Prove or refute (22) (or its traditional analogue) for the controller as designed.

    Parameters
    ----------
    barrier : {"universal", "traditional"}
    seed : int
        Seed of the numeric witness search.
    h1_factor : float
        Multiplies ``H1`` in the right side (``1``: the paper's claim; larger values test
        that the check can fail).
    """
    import sympy

    from ._symbolic import H1

    rng = np.random.default_rng(seed)
    regions: dict[str, Any] = {}
    refuted: dict[str, Any] = {}
    unproven = False
    for region, (_, side) in REGIONS.items():
        m = axis_model(barrier, side)
        rhs = m.rhs_22.subs(H1, sympy.nsimplify(h1_factor) * H1)
        D = simplest(m.dV_dt_loop - rhs)
        cert = nonpositive_certificate(D, m)
        entry = {"V_dot_minus_rhs": str(D), "certificate": cert}
        if not cert["proven"]:
            witness = numeric_point(D, m, side, rng, want="positive")
            entry["witness"] = witness
            if witness is not None:
                refuted[region] = {"V_dot_minus_rhs": str(D), "witness": witness}
            else:
                unproven = True
        regions[region] = entry
    rhs_text = ("-sum H1_i k_i^2 E_i^2/(1-E_i^2) + Upsilon^T R z2" if barrier == "universal"
                else "-sum H1_i z1_i Upsilon_T,i + Upsilon_T^T R z2")  # fmt: skip
    evidence: dict[str, Any] = {"rhs": rhs_text, "h1_factor": h1_factor, "regions": regions,
                                "method": "sympy; one axis with w = (R z2)_i"}  # fmt: skip
    if refuted:
        verdict = "failed"
    elif unproven:
        verdict = "inconclusive"
    else:
        verdict = "proven"
        evidence["finding"] = "; ".join(f"{r}: V_dot - rhs = {e['V_dot_minus_rhs']}"
                                        for r, e in regions.items())  # fmt: skip
    return CheckResult(
        claim=f"Along the closed loop, V1_dot <= {rhs_text} on both sign regions.",
        reference="(22)", barrier=barrier, verdict=verdict, evidence=evidence,
        counterexample=refuted or None,
    )  # fmt: skip
