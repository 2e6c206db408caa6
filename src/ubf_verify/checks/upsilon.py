"""Claim ``upsilon``: the gradient term of the control law is exactly ``dV_i/dz1_i``.

Universal barrier, Eq. (25): ``Upsilon_i = k_i^2 z1_i/(k_i^2 - z1_i^2) = z1_i/(1 - E_i^2)``;
traditional barrier, Eq. (40): ``Upsilon_T,i = E_i/(k_i (1 - E_i^2))``. The identity is
checked with sympy on each sign region (``k = k_u`` for ``z1 > 0``, ``k = k_l`` for
``z1 < 0``), and the float implementation :meth:`ubf_verify.barriers.Barrier.dV_dz` is compared
with a high-precision derivative of the barrier at points across the constraint set.

For any other barrier the gradient term is the one the law is built with,
``Upsilon = k^(p-1) f'(E)`` from the definition (spec section 8), and the identity is checked
against ``dV/dz`` of ``V(z, k)`` in the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mpmath import diff as mp_diff
from mpmath import mp, mpf

from ._common import CheckResult, workprec
from ._subject import resolve_subject
from ._symbolic import REGIONS, axis_model, is_zero, simplest

__all__ = ["IMPLEMENTATION_TOLERANCE", "check"]

#: Accepted relative error of the float gradient against the mpmath derivative.
IMPLEMENTATION_TOLERANCE: float = 1e-13


def check(*, barrier: Any = "universal", seed: int = 0, **_: object) -> CheckResult:
    """Prove ``Upsilon_i = dV_i/dz1_i`` symbolically and test the implementation."""
    sub = resolve_subject(barrier)
    regions: dict[str, Any] = {}
    proven = True
    for region, (_, side) in REGIONS.items():
        m = axis_model(sub, side)
        same = is_zero(m.dV_dz - m.Upsilon)
        regions[region] = {"dV_dz": str(simplest(m.dV_dz)), "Upsilon": str(m.Upsilon),
                           "identical": same}  # fmt: skip
        proven &= same
    rng = np.random.default_rng(seed)
    model = sub.model
    worst, where = 0.0, None
    impl = sub.barrier
    for _ in range(200):
        k = float(10.0 ** rng.uniform(-3, 3))
        E = float(rng.uniform(-1, 1) * (1 - 10.0 ** -rng.uniform(0, 8)))
        z = E * k
        if not abs(z) < k or z == 0.0:
            continue
        got = float(impl.dV_dz(z, k))
        with workprec(160):
            exact = mp_diff(lambda zz, k=k: model(zz / mpf(k), mpf(k), mp), mpf(z))
            err = float(abs((mpf(got) - exact) / exact))
        if err > worst:
            worst, where = err, {"z": z, "k": k, "E": E, "dV_dz_float": got,
                                 "dV_dz_exact": float(exact)}  # fmt: skip
    impl_ok = worst <= IMPLEMENTATION_TOLERANCE
    evidence = {"regions": regions, "implementation_worst_relative_error": worst,
                "implementation_worst_at": where, "tolerance": IMPLEMENTATION_TOLERANCE,
                "points": 200, "seed": seed, "barrier": sub.describe()}  # fmt: skip
    counterexample = None
    if not proven:
        counterexample = {"regions": regions}
    elif not impl_ok:
        counterexample = {"implementation": where}
    eq = {"universal": "(25)", "traditional": "(40)"}.get(sub.paper or "", "k^(p-1) f'(E)")
    return CheckResult(
        claim=f"The control law's gradient term {eq} equals dV_i/dz1_i on both sign regions.",
        reference="(22)", barrier=sub.name,
        verdict="failed" if counterexample else "proven",
        evidence=evidence, counterexample=counterexample,
    )  # fmt: skip
