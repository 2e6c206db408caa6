"""Claim ``ultimate-bound``: the certified ultimate bound on each ``|z1_i|`` from (32).

From (32), ``V2(t) <= V2(0) exp(-beta1 t) + c``; on ``{V2 <= c}`` each barrier term is at
most ``c``, and inverting the barrier exactly on every ``k_i(t)`` bounds each ``|z1_i|``;
where it is tighter, the per-axis cascade (``|(R z2)_i|`` ultimately bounded by (32), then
each ``V_i`` driven below its level at ``Z_i / q_i``, :func:`ubf_verify.certify.box_region.
cascade_bound`) gives ``limsup |z1_i| <= ultimate_bound_z1[i]``, reported beside the paper's
radius ``sqrt(2 beta2/beta1)`` with (33)-(34) and the simulated tail maximum.
"""

from __future__ import annotations

from ._thm2_certificate import claim_check

__all__ = ["check"]

check = claim_check(
    "ultimate-bound",
    "limsup_t |z1_i(t)| <= the certified bound on every axis, from (32), the exact inverse "
    "of the barrier and the per-axis cascade.",
    "Theorem 2 ultimate bound certified",
    ("c", "ultimate_bound_z1", "ultimate_bound_z1_sqrt2c", "ultimate_bound_z2",
     "ultimate_bound_d_tilde", "paper_radius", "tail_max_abs_z1"),
    module=__name__,
    summary="The certified ultimate bounds (see the module notes).",
)  # fmt: skip
