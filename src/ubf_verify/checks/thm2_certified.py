"""Claim ``thm2-certified``: Theorem 2's (32) certified for the implemented loop.

``V2_dot <= -beta1 V2 + beta2`` with ``V2 = V1 + z2^T M z2/2 + d_tilde^T P d_tilde/2`` for
every ``z1`` with ``|E_i| < 1``, every ``z2``, ``d_tilde`` and every ``d_dot`` in the box of
Assumption 1, on every ``t`` of the signals' period, with ``beta1``, ``beta2`` and ``P``
optimised for the smallest ``c = beta2 / beta1`` (:mod:`ubf_verify.certify`).
"""

from __future__ import annotations

from ._thm2_certificate import claim_check

__all__ = ["check"]

check = claim_check(
    "thm2-certified",
    "V2_dot <= -beta1 V2 + beta2 on the whole constraint set, for every z2, d_tilde and "
    "d_dot in the Assumption 1 box, at every t, with optimised beta1, beta2 and P.",
    "Theorem 2 (32) certified",
    ("beta1", "beta2", "P", "c", "paper_radius", "paper"),
    module=__name__,
    summary="Certify (32) with optimised constants (see the module notes).",
)  # fmt: skip
