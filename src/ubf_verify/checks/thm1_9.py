"""Claim ``thm1-9``: Theorem 1, inequality (9), both sides, on the open constraint set."""

from __future__ import annotations

from ._common import CheckResult
from ._theorem1 import check_theorem1

__all__ = ["check"]


def check(*, barrier: str = "universal", examples: int = 200, seed: int = 0,
          **_: object) -> CheckResult:  # fmt: skip
    """``z^2/2 <= V(z, k) <= (k^2/2) z^2/(k^2 - z^2)`` for ``|z| < k``, Eq. (9).

    Points ``(z, k)`` are drawn by construction (``z = k E``, ``k`` from 1e-200 to 1e200) and
    each side's sign is decided with interval arithmetic (see :mod:`._theorem1`).
    """
    return check_theorem1("9", barrier, examples=examples, seed=seed)
