"""The one place where campaigns call the simulators.

Campaign code never imports a simulation module directly: :func:`run_members` is the
adapter, and :data:`METHOD_IDS` maps the method ids of campaign files to a controller
design and an observer setting. Pointing campaigns at another backend is a change of
this module only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..batch import simulate_batch
from ..case import Case
from ..errors import UserInputError

__all__ = ["METHOD_IDS", "resolve_method", "run_members"]

#: Method ids: ``(controller design, observer)``.
METHOD_IDS: dict[str, tuple[str, bool]] = {
    "pbf": ("pbf", True),
    "pbf-noobs": ("pbf", False),
    "tbf": ("tbf", False),
    "tbf-obs": ("tbf", True),
    "quadratic": ("quadratic", True),
    "quadratic-noobs": ("quadratic", False),
}


def resolve_method(method_id: str) -> tuple[str, bool]:
    """``(design, observer)`` of a method id."""
    try:
        return METHOD_IDS[method_id]
    except KeyError:
        raise UserInputError(
            f"unknown method {method_id!r}; methods: {', '.join(METHOD_IDS)}"
        ) from None


def run_members(
    cases: Sequence[Case], method_id: str, *, t_final: float, dt: float, **solver_options: Any
):
    """Simulate the members ``cases`` together with one controller.

    Parameters
    ----------
    cases : sequence of Case
        One case per member (initial state, disturbance, gains, vessel of each).
    method_id : str
        One of :data:`METHOD_IDS`.
    t_final : float
        Horizon [s].
    dt : float
        Output sample spacing [s].
    **solver_options
        Passed to the backend (``solver_method``, ``rtol``, ``atol``, ``max_step``).

    Returns
    -------
    BatchResult
        With ``trajectory(i)`` for member ``i``.
    """
    design, observer = resolve_method(method_id)
    return simulate_batch(
        list(cases), design, observer, t_final=t_final, dt=dt, chunk=len(cases), **solver_options
    )
