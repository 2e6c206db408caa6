"""Falsification: search the uncertainty set for the smallest robustness ``rho``.

As in S-TaLiRo, Breach and PSY-TaLiRo, the search is an optimisation of the robustness
value (:mod:`.robustness`) over the set: :func:`scipy.optimize.differential_evolution`
on the unit cube of the set's coordinates, every population evaluated as one
generation of batched runs. Every simulation counts against the ``budget``; the
search stops when it is spent (the last generation may be evaluated in part). A
random-sampling baseline of the same budget (independent uniform points) shows
what the optimiser adds.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize

from .spec import Campaign

__all__ = [
    "BudgetSpent",
    "SearchTrace",
    "optimizer_rng",
    "differential_evolution_search",
    "first_reaching",
    "search_summary",
    "add_common_target",
    "search_comment",
]


class BudgetSpent(Exception):
    """Raised inside the objective when the simulation budget is used up."""


@dataclass
class SearchTrace:
    """Every evaluation of a search, in order: points and ``rho`` values."""

    points: list[np.ndarray] = field(default_factory=list)
    rho: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rho)


def optimizer_rng(seed: int, method: str) -> np.random.Generator:
    """Generator of the optimiser of ``method``: ``SeedSequence(seed, (3, hash(method)))``."""
    key = int.from_bytes(hashlib.sha256(method.encode()).digest()[:4], "little")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3, key)))


def differential_evolution_search(
    campaign: Campaign,
    method: str,
    evaluate: Callable[[int, np.ndarray], np.ndarray],
) -> SearchTrace:
    """Minimise ``rho`` over the unit cube with at most ``campaign.budget`` simulations.

    Parameters
    ----------
    campaign : Campaign
        Budget, population multiplier, seed and dimensions.
    method : str
        Method id (seeds the optimiser).
    evaluate : callable
        ``evaluate(first_index, points)`` simulates the members ``first_index,
        first_index + 1, ...`` at ``points`` (shape (n, n_dims)) and returns their
        ``rho``, shape (n,).

    Returns
    -------
    SearchTrace
        Every evaluation in order (exactly ``min(budget, evaluations the optimiser
        asked for)`` of them).
    """
    n_dims = len(campaign.dimensions)
    trace = SearchTrace()
    budget = campaign.budget

    def objective(x: np.ndarray) -> np.ndarray:
        pop = np.atleast_2d(np.asarray(x, float).T)  # (S, n_dims)
        left = budget - len(trace)
        if left <= 0:
            raise BudgetSpent
        take = pop[:left]
        rho = np.asarray(evaluate(len(trace), take), float)
        trace.points.extend(np.array(p) for p in take)
        trace.rho.extend(float(r) for r in rho)
        if len(take) < len(pop) or len(trace) >= budget:
            raise BudgetSpent
        return rho

    try:
        scipy.optimize.differential_evolution(
            objective, [(0.0, 1.0)] * n_dims, popsize=campaign.popsize,
            maxiter=budget, tol=0.0, atol=0.0, polish=False, init="latinhypercube",
            updating="deferred", vectorized=True, rng=optimizer_rng(campaign.seed, method),
        )  # fmt: skip
    except BudgetSpent:
        pass
    return trace


def first_reaching(values: list[float], target: float) -> int | None:
    """1-based index of the first value ``<= target`` (``None`` if never)."""
    for i, v in enumerate(values):
        if v <= target:
            return i + 1
    return None


def search_summary(values: list[float], violated: list[bool]) -> dict[str, Any]:
    """Best ``rho``, evaluations to reach it and to the first violation."""
    if not values:
        return {"runs": 0}
    best = float(min(values))
    first_violation = next((i + 1 for i, v in enumerate(violated) if v), None)
    return {
        "runs": len(values),
        "violations": int(sum(violated)),
        "best_rho": best,
        "evaluations_to_best": first_reaching(values, best),
        "evaluations_to_violation": first_violation,
    }


def add_common_target(
    optimizer: dict[str, Any], baseline: dict[str, Any], rho_opt: list[float],
    rho_base: list[float],
) -> None:
    """Add ``common_rho`` and ``evaluations_to_common`` to both search summaries.

    ``common_rho`` is the worse of the two best values, the best one both searches
    reached; ``evaluations_to_common`` is how many simulations each needed to reach it,
    the like-for-like comparison of the optimiser with random sampling.
    """
    if not rho_opt or not rho_base:
        return
    target = max(min(rho_opt), min(rho_base))
    for summary, values in ((optimizer, rho_opt), (baseline, rho_base)):
        summary["common_rho"] = float(target)
        summary["evaluations_to_common"] = first_reaching(values, target)


def search_comment(
    optimizer: dict[str, Any], baseline: dict[str, Any], population: int,
    rho_opt: list[float], rho_base: list[float],
) -> str:
    """One sentence on what the optimiser's search did, for the summary and the report.

    Parameters
    ----------
    optimizer, baseline : dict
        :func:`search_summary` of the optimiser and of the random baseline (with
        :func:`add_common_target`).
    population : int
        Size of the optimiser's initial population (its first ``population`` runs are a
        Latin hypercube, i.e. not yet optimised).
    rho_opt, rho_base : list of float
        ``rho`` of every run of each search, in order.

    Returns
    -------
    str
        Whether the optimiser's best came from its initial population or from its
        generations, and how it compares with random sampling of the same budget.
    """
    values = list(rho_opt) + list(rho_base)
    if not rho_opt or not rho_base:
        return "no search ran"
    if max(values) - min(values) <= 1e-12 * max(1.0, abs(min(values))):
        return (f"every run of both searches has rho = {values[0]:.6g}: the searched set does "
                "not change the outcome, so neither search tells anything about it")
    k = optimizer["evaluations_to_best"]
    if k is not None and k <= population:
        first = (f"the optimiser's best (rho {optimizer['best_rho']:.6g}) came at run {k}, in its "
                 f"initial population of {population} (Latin-hypercube points, not yet "
                 "optimised); its generations did not improve on it")
    else:
        first = (f"the optimiser improved on its initial population of {population} runs and "
                 f"reached its best (rho {optimizer['best_rho']:.6g}) at run {k}")
    bo, bb = optimizer["best_rho"], baseline["best_rho"]
    if bo < bb:
        second = (f"it found a lower rho than random sampling ({bo:.6g} against {bb:.6g}); to "
                  f"rho <= {bb:.6g} it needed {optimizer['evaluations_to_common']} runs, random "
                  f"sampling {baseline['evaluations_to_common']}")
    elif bo == bb:
        second = f"random sampling reached the same best rho ({bb:.6g})"
    else:
        second = (f"random sampling found a lower rho ({bb:.6g} against {bo:.6g}), so the "
                  "optimiser added nothing on this set at this budget")
    return f"{first}; {second}"
