"""Closed-loop runs for the trajectory claims: cases with drawn bounds and initial states."""

from __future__ import annotations

import numpy as np

from ..case import Case
from ..signals import VectorSignal
from ..strategies import sample_bound_functions, sample_initial_states

__all__ = ["TRAJECTORY_T_FINAL", "EXAMPLES_PER_RUN", "runs_for", "with_state", "drawn_cases"]

#: Default horizon of the trajectory claims [s].
TRAJECTORY_T_FINAL: float = 20.0
#: Pointwise examples that count as one simulated run (``examples`` -> number of runs).
EXAMPLES_PER_RUN: int = 50


def runs_for(examples: int) -> int:
    """Number of drawn runs for an ``examples`` budget: ``max(1, examples // 50)``."""
    return max(1, int(examples) // EXAMPLES_PER_RUN)


def with_state(case: Case, eta0: np.ndarray, nu0: np.ndarray, name: str | None = None) -> Case:
    """``case`` with another initial state (and optionally name)."""
    changes = {"eta0": np.asarray(eta0, float), "nu0": np.asarray(nu0, float)}
    if name is not None:
        changes["name"] = name
    return case.replace(**changes)


def drawn_cases(case: Case, n: int, seed: int, *, vary_bounds: bool) -> list[Case]:
    """``n`` variants of ``case`` with initial states drawn inside the constraint set.

    With ``vary_bounds`` the bounds are drawn as well, cycling through the families
    (asymmetric/symmetric x time-varying/constant; ``inf`` axes allowed).
    """
    rng = np.random.default_rng(seed)
    out = []
    families = [(False, True), (True, True), (False, False), (True, False)]
    for j in range(n):
        c = case
        if vary_bounds:
            sym, tv = families[j % len(families)]
            lower, upper = sample_bound_functions(rng, symmetric=sym, time_varying=tv)
            c = c.replace(
                lower=VectorSignal.from_texts(lower, where="drawn.lower", allow_inf=True),
                upper=VectorSignal.from_texts(upper, where="drawn.upper", allow_inf=True),
                eta0=c.reference.value(0.0), nu0=np.zeros(3),
            )  # fmt: skip
        eta0, nu0 = sample_initial_states(c, 1, rng)
        out.append(with_state(c, eta0[0], nu0[0], name=f"{case.name}-drawn-{seed}-{j}"))
    return out
