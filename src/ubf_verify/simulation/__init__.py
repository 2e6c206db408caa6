"""Simulation of the closed loop, shaped like scipy's ``integrate/_ivp``.

==================  ==================================================================
module              topic
==================  ==================================================================
``settings``        :class:`SimulationSettings`, solver options, resolution of defaults
``layout``          the state ``[eta, nu, x2_hat]`` and the flat jet of a case's signals
``loop_parts``      the loop's scalar parts shared by every backend: margin, ``Hbar1``,
                    noise, observer output, saturation, the barrier's generated terms
``events``          margin ``min_i (1 - |E_i|)``, crossing axis and time, run limits
``names``           names and units of every signal, the closed loop's inputs/states/outputs
``systems``         python-control ``nlsys`` blocks: vessel, disturbance, observer, controller,
                    the output-only monitor
``backends``        :data:`BACKENDS`: every backend behind one interface (:class:`Backend`)
``reference``       backend ``"reference"``: the python-control interconnection
``fused``           one fused right-hand side for single runs, on scalars (Python or numba)
``compiled``        backends ``"fused"`` / ``"batch"``: the fused loop compiled with numba
``vectorized``      the compiled loop at many points: a run's samples, an ensemble's members
``ensemble``        backend ``"batch"``: N stacked loops
``trajectory``      :class:`Trajectory`, every signal of a run
``metrics``         summary metrics of a run
``driver``          :func:`simulate` and :func:`simulate_ensemble`
==================  ==================================================================

The names below load on first access (PEP 562), so that a command that only needs
``settings`` or ``events`` (the command line's option types and error handling) does not
import python-control, numba and the integrators with them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:  # pragma: no cover - for type checkers only
    from .backends import BACKENDS, Backend, uses_compiled
    from .driver import ensemble_metrics, simulate, simulate_ensemble
    from .ensemble import EnsembleResult, initial_states_inside
    from .events import DEFAULT_TIME_LIMIT, time_limit
    from .reference import build_closed_loop
    from .settings import (
        DEFAULT_MAX_STEPS,
        MAX_SAMPLES,
        SimulationSettings,
        SolverStepLimit,
        WallClockLimit,
        resolve_settings,
    )
    from .trajectory import Trajectory

#: Public name -> the submodule that defines it.
_EXPORTS: dict[str, str] = {
    "BACKENDS": ".backends",
    "Backend": ".backends",
    "uses_compiled": ".backends",
    "ensemble_metrics": ".driver",
    "simulate": ".driver",
    "simulate_ensemble": ".driver",
    "EnsembleResult": ".ensemble",
    "initial_states_inside": ".ensemble",
    "DEFAULT_TIME_LIMIT": ".events",
    "time_limit": ".events",
    "build_closed_loop": ".reference",
    "DEFAULT_MAX_STEPS": ".settings",
    "MAX_SAMPLES": ".settings",
    "SimulationSettings": ".settings",
    "SolverStepLimit": ".settings",
    "WallClockLimit": ".settings",
    "resolve_settings": ".settings",
    "Trajectory": ".trajectory",
}

__all__ = [
    "BACKENDS",
    "Backend",
    "DEFAULT_MAX_STEPS",
    "DEFAULT_TIME_LIMIT",
    "EnsembleResult",
    "MAX_SAMPLES",
    "SimulationSettings",
    "SolverStepLimit",
    "Trajectory",
    "WallClockLimit",
    "build_closed_loop",
    "ensemble_metrics",
    "initial_states_inside",
    "resolve_settings",
    "simulate",
    "simulate_ensemble",
    "uses_compiled",
    "time_limit",
]


__getattr__, __dir__ = lazy_attributes(__name__, _EXPORTS)
