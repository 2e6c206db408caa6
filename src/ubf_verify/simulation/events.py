"""Events of a closed-loop integration: the constraint margin, a crossing, the step limit.

A constraint crossing (``|E_i| >= 1``, Remark 1) is the zero of the margin
``min_i (1 - |E_i|)``. Every backend watches that one function:

- :class:`MarginEvent` wraps it as a :func:`scipy.integrate.solve_ivp` event
  (falling through zero; terminal for the barrier laws, which are undefined
  beyond the set);
- :func:`locate_crossing` refines a crossing inside one solver step by a root
  find on the dense output, with the tolerance ``solve_ivp`` uses for its own
  events (the ensemble steps its solvers by hand and so has no events);
- :func:`crossing_axis` names the axis that crossed;
- :func:`step_guard` ends a run that needs more than ``max_steps`` steps with
  :class:`~ubf_verify.simulation.settings.SolverStepLimit` instead of a hang.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from .kernels import axis_margin
from .layout import LOWER, REFERENCE, UPPER
from .settings import SimulationSettings, SolverStepLimit

__all__ = [
    "MarginEvent",
    "ROOT_TOL",
    "crossing_axis",
    "locate_crossing",
    "margin",
    "step_guard",
    "step_limit_error",
]

#: Absolute and relative tolerance of a crossing time [s, -]: ``solve_ivp``'s own for events.
ROOT_TOL = 4 * np.finfo(float).eps


def margin(eta: Sequence[float], jet: Sequence[float]) -> float:
    """``min_i (1 - |E_i|)`` of one pose [-], zero at a crossing (Remark 1).

    Parameters
    ----------
    eta : sequence of 3 floats
        Pose [m, m, rad].
    jet : sequence of floats
        The flat jet of :mod:`~ubf_verify.simulation.layout` at the same instant.
    """
    return min(
        axis_margin(float(eta[i]) - jet[REFERENCE + i], jet[LOWER + i], jet[UPPER + i])
        for i in range(3)
    )


def crossing_axis(eta: Sequence[float], jet: Sequence[float]) -> int:
    """Axis with the smallest margin (the largest ``|E_i|``) of one pose."""
    m = [
        axis_margin(float(eta[i]) - jet[REFERENCE + i], jet[LOWER + i], jet[UPPER + i])
        for i in range(3)
    ]
    return int(np.argmin(m))


class MarginEvent:
    """The margin as a :func:`scipy.integrate.solve_ivp` event.

    Parameters
    ----------
    jets : callable
        ``jets(t)`` returns the flat jet at ``t`` [s].
    terminal : bool
        Whether the integration ends at the first crossing.
    """

    direction = -1.0

    def __init__(self, jets: Callable[[float], Sequence[float]], terminal: bool) -> None:
        self._jets = jets
        self.terminal = bool(terminal)

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        return margin(x[0:3], self._jets(float(t)))


def locate_crossing(
    margin_at: Callable[[float], float], t_old: float, t_new: float
) -> float:
    """Time [s] in ``[t_old, t_new]`` where ``margin_at`` falls through zero.

    ``margin_at(t_old) > 0 >= margin_at(t_new)``; the root is refined by
    :func:`scipy.optimize.brentq` to :data:`ROOT_TOL`, as ``solve_ivp`` does for events.
    """
    if margin_at(t_new) == 0.0:
        return float(t_new)
    return float(scipy.optimize.brentq(margin_at, t_old, t_new, xtol=ROOT_TOL, rtol=ROOT_TOL))


def step_limit_error(settings: SimulationSettings, t: float) -> SolverStepLimit:
    """The one-line error of a run that reached only ``t`` [s] within ``max_steps``."""
    return SolverStepLimit(
        f"the solver took more than {settings.max_steps} steps and reached only "
        f"t = {t:.6g} s of {settings.t_final:g} s; the case probably has a bound "
        "that reaches zero or an expression that is singular on the horizon "
        "(pass max_steps to allow more for a merely stiff case)"
    )


def step_guard(event, settings: SimulationSettings):
    """Wrap a solve_ivp event (called once per accepted step) to enforce ``max_steps``.

    A bound that touches zero between the validation grid's points, or an
    expression singular on the horizon, makes the solver creep; the run then
    ends with :class:`SolverStepLimit` naming the time reached, not a hang.
    """
    calls = 0

    def guarded(t, x):
        nonlocal calls
        calls += 1
        if calls > settings.max_steps:
            raise step_limit_error(settings, float(t))
        return event(t, x)

    guarded.terminal = getattr(event, "terminal", False)
    guarded.direction = getattr(event, "direction", 0)
    return guarded
