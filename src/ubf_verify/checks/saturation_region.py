"""Claim ``saturation-region``: a region certified under the case's actuator limits.

The largest ``c*`` such that the law (28) stays within ``[actuator] tau_max`` on
``{V2 <= c*}`` at every ``t`` and ``c = beta2/beta1 < c*`` (:mod:`ubf_verify.certify.
saturation`), or else the largest box with a level per axis proven forward invariant on which
it does (:mod:`ubf_verify.certify.box_region`): from every initial state in the region the
actuator never saturates, so (32) and the constraint hold under saturation. A case without
limits is ``inconclusive``.
"""

from __future__ import annotations

from ._thm2_certificate import claim_check

__all__ = ["check"]

check = claim_check(
    "saturation-region",
    "|tau_i| <= tau_max_i at every t along every run from the certified region ({V2 <= c*}, "
    "c* > beta2/beta1, or a per-axis invariant box).",
    "Theorem 2 under actuator limits",
    ("c", "c_star", "V2_initial", "initial_inside", "tau_max", "tau_max_min_for_initial",
     "region_kind", "tau_max_min_for_region", "falsified"),
    module=__name__,
    summary="The region certified under the case's actuator limits (see the module notes).",
)  # fmt: skip
