"""The one place where campaigns call the simulators and the method registry.

Campaign code never imports a simulation module directly: :func:`run_members` is the
adapter. Method ids are those of :mod:`ubf_verify.methods.registry` (``pbf``,
``pbf-noobs``, ``tbf``, ``tbf-obs``, ``quadratic``, ``quadratic-noobs``, ``tangent``, ...)
or method files. Pointing campaigns at another backend is a change of this module only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..case import Case
from ..methods.registry import MethodChoice, method_ids, resolve_method
from ..simulation import ensemble_metrics, simulate_ensemble, uses_compiled

__all__ = ["builtin_method_ids", "method_label", "resolve_method", "run_members"]


def builtin_method_ids() -> list[str]:
    """Ids of the built-in controller x observer combinations."""
    return method_ids()


def run_members(
    cases: Sequence[Case], method_id: str, *, t_final: float, dt: float, **solver_options: Any
) -> tuple[list[dict[str, Any]], bool]:
    """Simulate the members ``cases`` together with one controller; their metrics.

    Parameters
    ----------
    cases : sequence of Case
        One case per member (initial state, disturbance, gains, vessel, plant, noise,
        actuator of each).
    method_id : str
        A method id or method file (see :func:`ubf_verify.methods.registry.resolve_method`).
    t_final : float
        Horizon [s].
    dt : float
        Output sample spacing [s].
    **solver_options
        Passed to the backend (``solver_method``, ``rtol``, ``atol``, ``max_step``).

    Returns
    -------
    list of dict, bool
        :meth:`~ubf_verify.simulation.Trajectory.metrics` of each member, in order, and
        whether the method's runs end at a crossing. The compiled integrator streams the
        metrics from the samples (no trajectory is kept); with a SciPy ``solver_method``
        the members' trajectories are built and summarised.
    """
    choice: MethodChoice = resolve_method(method_id)
    stop = bool(choice.method.stop_at_crossing)
    if uses_compiled(solver_options):
        metrics = ensemble_metrics(
            list(cases), choice.method, choice.observer, t_final=t_final, dt=dt,
            **solver_options,
        )  # fmt: skip
        return metrics, stop
    result = simulate_ensemble(
        list(cases), choice.method, choice.observer, t_final=t_final, dt=dt, chunk=len(cases),
        **solver_options,
    )  # fmt: skip
    return result.metrics(), stop


def method_label(method_id: str) -> str:
    """A file-name-safe label of a method id (the stem of a method file)."""
    if method_id.endswith(".toml"):
        from pathlib import Path

        return Path(method_id).stem
    return method_id
