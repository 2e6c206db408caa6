"""Sample sizes and confidence intervals of Monte Carlo campaigns.

Randomized algorithms for robust control (Tempo, Calafiore, Dabbene, *Randomized
Algorithms for Analysis and Control of Uncertain Systems*, 2013) turn "no violation in
N independent runs" into a probabilistic statement: if N >= ln(1/delta) / ln(1/(1 -
epsilon)) and none of the N runs violates the constraint, then with confidence at least
1 - delta the probability of a violation under the sampling distribution is at most
epsilon (the one-sided Chernoff / "rule of three" bound ``(1 - epsilon)^N <= delta``).
"""

from __future__ import annotations

import math

import scipy.stats

from ..errors import UserInputError

__all__ = ["sample_size", "clopper_pearson", "certificate_statement"]


def _open_unit(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise UserInputError(f"{name} must lie in (0, 1), got {value!r}")
    return value


def sample_size(epsilon: float, delta: float) -> int:
    """Runs needed for a certificate: ``N = ceil(ln(1/delta) / ln(1/(1 - epsilon)))``.

    Parameters
    ----------
    epsilon : float
        Largest violation probability to certify, in (0, 1).
    delta : float
        Probability that the certificate is wrong (1 - confidence), in (0, 1).

    Returns
    -------
    int
        The smallest ``N`` with ``(1 - epsilon)^N <= delta``.
    """
    epsilon = _open_unit(epsilon, "epsilon")
    delta = _open_unit(delta, "delta")
    n = math.ceil(math.log(1.0 / delta) / -math.log1p(-epsilon))
    # guard the rounding of the quotient: the defining inequality decides
    while n > 1 and (n - 1) * math.log1p(-epsilon) <= math.log(delta):
        n -= 1
    while n * math.log1p(-epsilon) > math.log(delta):
        n += 1
    return int(n)


def clopper_pearson(violations: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided interval of a binomial proportion.

    Parameters
    ----------
    violations : int
        Runs that violated the constraint, ``0 <= violations <= runs``.
    runs : int
        Independent runs, > 0.
    confidence : float
        Coverage of the interval, in (0, 1).

    Returns
    -------
    lo, hi : float
        ``lo = Beta(alpha/2; k, n - k + 1)`` (0 for ``k = 0``) and
        ``hi = Beta(1 - alpha/2; k + 1, n - k)`` (1 for ``k = n``), ``alpha = 1 - confidence``.
    """
    k, n = int(violations), int(runs)
    if n <= 0 or not 0 <= k <= n:
        raise UserInputError(f"need 0 <= violations <= runs and runs > 0, got {k} of {n}")
    alpha = 1.0 - _open_unit(confidence, "confidence")
    lo = 0.0 if k == 0 else float(scipy.stats.beta.ppf(alpha / 2.0, k, n - k + 1))
    hi = 1.0 if k == n else float(scipy.stats.beta.ppf(1.0 - alpha / 2.0, k + 1, n - k))
    return lo, hi


def certificate_statement(runs: int, epsilon: float, delta: float) -> str:
    """The claim a violation-free campaign of ``runs`` independent samples supports."""
    return (
        f"no violation in {runs} independent runs: with confidence >= {1.0 - delta:.6g}, "
        f"the probability of a constraint violation over the uncertainty set (under its "
        f"sampling distribution) is <= {epsilon:.6g}"
    )
