"""Claim ``upsilon``: the gradient term of the control law is exactly ``dV_i/dz1_i``.

Universal barrier, Eq. (25): ``Upsilon_i = k_i^2 z1_i/(k_i^2 - z1_i^2) = z1_i/(1 - E_i^2)``;
traditional barrier, Eq. (40): ``Upsilon_T,i = E_i/(k_i (1 - E_i^2))``. The identity is
checked with sympy on each sign region (``k = k_u`` for ``z1 > 0``, ``k = k_l`` for
``z1 < 0``), and the float implementation :meth:`ubf_verify.barriers.Barrier.dV_dz` is compared
with a high-precision derivative of the barrier at points across the constraint set.

For any other barrier the gradient term is the one the law is built with,
``Upsilon = k^(p-1) f'(E)`` from the definition (spec section 8), and the identity is checked
against ``dV/dz`` of ``V(z, k)`` in the same way. For the paper's barriers both the printed
form ((25), (40)) and the law's (the piece the kernels are generated from) are checked.

The result has two named parts with their own verdicts (``evidence["parts"]``): the
``symbolic identity`` (``proven``: every ``0 < |z| < k``, ``k > 0``, both sign regions) and the
``float kernel test`` (``passed``: :data:`POINTS` random points, relative error within
:data:`IMPLEMENTATION_TOLERANCE`). The verdict is ``proven`` when the identity is proven and
the kernel test does not fail; either failing fails the claim.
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
#: Random points of the float kernel test.
POINTS: int = 200


def check(*, barrier: Any = "universal", seed: int = 0, **_: object) -> CheckResult:
    """Prove ``Upsilon_i = dV_i/dz1_i`` symbolically and test the implementation."""
    sub = resolve_subject(barrier)
    regions: dict[str, Any] = {}
    proven = True
    for region, (_, side) in REGIONS.items():
        m = axis_model(sub, side)
        same = is_zero(m.dV_dz - m.Upsilon)
        regions[region] = {"dV_dz": str(simplest(m.dV_dz)), "Upsilon (law)": str(m.Upsilon),
                           "identical": same}  # fmt: skip
        if m.Upsilon_printed is not None:
            printed = is_zero(m.dV_dz - m.Upsilon_printed)
            regions[region] |= {"Upsilon (printed)": str(m.Upsilon_printed),
                                "printed_identical": printed}  # fmt: skip
            same &= printed
        proven &= same
    rng = np.random.default_rng(seed)
    model = sub.model
    worst, where = 0.0, None
    impl = sub.barrier
    for _ in range(POINTS):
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
    parts = {
        "symbolic identity": {
            "verdict": "proven" if proven else "failed", "method": "sympy, exact",
            "covered": "every 0 < |z| < k, k > 0, on both sign regions", "regions": regions},
        "float kernel test": {
            "verdict": "passed" if impl_ok else "failed",
            "method": "Barrier.dV_dz against a 160-bit mpmath derivative of V",
            "covered": f"{POINTS} random points, k = 10^-3..10^3, |E| < 1 (a test, not a "
                       "proof)", "points": POINTS, "seed": seed,
            "tolerance": IMPLEMENTATION_TOLERANCE, "worst_relative_error": worst,
            "worst_at": where},
    }  # fmt: skip
    evidence = {"parts": parts, "barrier": sub.describe(),
                "covered": "proven: every 0 < |z| < k, k > 0, both sign regions (the identity); "
                           f"tested: {POINTS} points (the float kernel)",
                "finding": f"symbolic identity: {parts['symbolic identity']['verdict']}; "
                           f"float kernel test: {parts['float kernel test']['verdict']} "
                           f"({POINTS} points, worst relative error {worst:.3g})"}  # fmt: skip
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
