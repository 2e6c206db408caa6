"""The paper's constants of Theorem 2, (33)-(34), with a rigorous bound of ``U_dot``.

``beta1 = min{2 H1_i, 2 lambda_min(H2 - I/2) / lambda_max(M), 2 (kappa1 - 1) / lambda_max(M)}``
and ``beta2 = ||M||^2 U_dot^2 / 2`` (spec section 4); the certificate's optimised constants
(:mod:`.run`) are reported beside these.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..case import Case
from ..interval import sup_norm

__all__ = ["theorem2_constants"]


def theorem2_constants(case: Case, t_final: float) -> dict[str, Any]:
    """``beta1`` (33), ``beta2`` (34) with a rigorous ``U_dot``, and the preconditions."""
    g = case.gains
    M = case.vessel.M
    eig_M = np.linalg.eigvalsh(M)
    lam_min_M, lam_max_M = float(eig_M[0]), float(eig_M[-1])
    lam_H2 = float(np.min(g.H2 - 0.5))
    terms = {
        "2 H1_i": (2 * g.H1).tolist(),
        "2 lambda_min(H2 - I/2)/lambda_max(M)": 2 * lam_H2 / lam_max_M,
        "2 (kappa1 - 1)/lambda_max(M)": 2 * (g.kappa1 - 1) / lam_max_M,
    }
    beta1 = float(min(min(terms["2 H1_i"]), terms["2 lambda_min(H2 - I/2)/lambda_max(M)"],
                      terms["2 (kappa1 - 1)/lambda_max(M)"]))  # fmt: skip
    exprs = [c.derivatives[1] for c in case.disturbance.components]
    sup = sup_norm(exprs, 0.0, float(t_final))
    if case.disturbance_scale != 1.0:  # the vessel receives scale * d(t)
        s = case.disturbance_scale
        # rounded up, so the bound stays rigorous
        sup = {**sup, "upper": 0.0 if s == 0 else math.nextafter(s * sup["upper"], math.inf),
               "lower": s * sup["lower"]}  # fmt: skip
    norm_M = float(np.linalg.norm(M, 2))
    beta2 = 0.5 * norm_M**2 * sup["upper"] ** 2
    return {
        "beta1": beta1, "beta1_terms": terms, "beta2": beta2, "U_dot": sup,
        "norm_M": norm_M, "lambda_min_M": lam_min_M, "lambda_max_M": lam_max_M,
        "preconditions": {"H2 - I/2 > 0": bool(lam_H2 > 0), "kappa1 > 1": bool(g.kappa1 > 1)},
        "ultimate_bound_beta2_over_beta1": beta2 / beta1 if beta1 > 0 else None,
    }  # fmt: skip
