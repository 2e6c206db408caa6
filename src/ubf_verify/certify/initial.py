"""The case's initial state in the error coordinates of the certificate.

``z1(0) = eta(0) - eta_d(0)``, ``z2(0) = nu(0) - alpha(0)`` (Eq. (17) at ``t = 0``) and, as
the simulator starts its observer from ``x2_hat(0) = 0``, ``d_hat(0) = kappa1 nu(0)`` and
``d_tilde(0) = d(0) - kappa1 nu(0)`` (Eq. (24)).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from mpmath import mpf

from ..case import Case

__all__ = ["initial_V2", "initial_parts"]


def _start(case: Any, method: Any) -> tuple[Any, np.ndarray]:
    """The control terms of the case's start at ``t = 0`` and ``d_tilde(0)`` [N, N, N m].

    ``d_tilde(0) = d(0) - kappa1 nu(0)``: the simulator starts from ``x2_hat(0) = 0``.
    """
    from ..control_law import control_terms

    ref = case.reference.jet(0.0)
    lo, up = case.lower.jet(0.0), case.upper.jet(0.0)
    ct = control_terms(method, case.vessel, case.eta0, case.nu0, np.zeros(3), ref, lo, up,
                       case.gains.H1, case.gains.H2, case.gains.beta)  # fmt: skip
    d0 = case.disturbance_scale * case.disturbance.value(0.0)
    return ct, d0 - case.gains.kappa1 * np.asarray(case.nu0, float)


def initial_V2(case: Case, method: Any, observer: bool, P: np.ndarray) -> dict[str, Any]:
    """``V2(0)`` of the case's initial state: ``z1(0)``, ``z2(0) = nu(0) - alpha(0)``,
    ``d_tilde(0) = d(0) - d_hat(0)`` with ``d_hat(0) = kappa1 (nu(0) - x2_hat(0))`` and
    ``x2_hat(0) = 0`` (the simulator's start, Eq. (24))."""
    from ..control_law import barrier_sum

    ct, dt0 = _start(case, method)
    V1 = float(barrier_sum(method.barrier, ct.z1, ct.k))
    z2 = np.asarray(ct.z2, float)
    V2 = V1 + 0.5 * float(z2 @ case.vessel.M @ z2)
    if observer:
        V2 += 0.5 * float(dt0 @ P @ dt0)
    return {"V2": V2, "V1": V1, "z1": ct.z1.tolist(), "z2": z2.tolist(),
            "d_tilde": dt0.tolist() if observer else None}  # fmt: skip


def initial_parts(case: Any, choice: Any) -> dict[str, Any]:
    """Per-axis ``V_i(0)``, ``z2(0)`` and ``d_tilde(0)`` of the case's start (``x2_hat(0) = 0``)."""
    m = choice.method
    ct, dt0 = _start(case, m)
    defn = m.barrier.definition
    k = np.asarray(ct.k, float)
    V = []
    for i in range(3):
        z = float(ct.z1[i])
        if not math.isfinite(k[i]):
            V.append((defn.V_inf_coeff or math.inf) * z * z)
        else:
            V.append(float(defn.mp_V(mpf(z / k[i]), mpf(k[i]))) if abs(z) < k[i] else math.inf)
    return {"V_i": V, "z2": np.asarray(ct.z2, float), "d_tilde": dt0}


