"""Claim ``thm1-10``: Theorem 1, inequality (10), both sides, for ``|E| < 1``."""

from __future__ import annotations

from ._common import CheckResult
from ._theorem1 import check_theorem1

__all__ = ["check"]


def check(*, barrier: str = "universal", examples: int = 200, seed: int = 0,
          **_: object) -> CheckResult:  # fmt: skip
    """``k^2 E^2/2 <= V <= (k^2/2) E^2/(1 - E^2)`` for ``|E| < 1``, ``k > 0``, Eq. (10).

    ``E`` and ``k`` are drawn independently (``E`` with weight near 0 and near +-1) and each
    side's sign is decided with interval arithmetic (see :mod:`._theorem1`).
    """
    return check_theorem1("10", barrier, examples=examples, seed=seed)
