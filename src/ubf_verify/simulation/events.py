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
- :class:`StepMonitor` (and :func:`step_guard`, which wraps an event with it) ends
  a run with :class:`~ubf_verify.simulation.settings.SolverStepLimit` when it needs
  more than ``max_steps`` steps, when its step size collapses so far that the rest of
  the horizon would need far more than that (found after about a thousand steps, not
  after the whole budget), or when the wall-clock limit set by :func:`time_limit` has
  passed; each message says which limit, at what simulated time, and how to raise it.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from ..case.uncertainty import MeasurementNoise
from ..step_budget import (
    COLLAPSE_FACTOR,
    COLLAPSE_MIN_STEPS,
    STALL_FACTOR,
    collapsed,
    watch_window,
)
from ..step_budget import WINDOW as _WINDOW
from .layout import LOWER, REFERENCE, UPPER
from .loop_parts import axis_margin
from .settings import DEFAULT_TIME_LIMIT, SimulationSettings, SolverStepLimit, WallClockLimit

__all__ = [
    "COLLAPSE_FACTOR",
    "COLLAPSE_MIN_STEPS",
    "STALL_FACTOR",
    "DEFAULT_TIME_LIMIT",
    "MarginEvent",
    "StepMonitor",
    "collapse_error",
    "deadline",
    "deadline_at",
    "step_floor_error",
    "wall_clock_error",
    "ROOT_TOL",
    "crossing_axis",
    "locate_crossing",
    "margin",
    "step_guard",
    "step_limit_error",
    "time_limit",
]

_DEADLINE: contextvars.ContextVar[tuple[float, float] | None] = contextvars.ContextVar(
    "ubf_verify_deadline", default=None
)


@contextlib.contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Every run started inside the block ends once ``seconds`` of wall-clock time passed.

    ``None`` sets no limit. The limit is checked at every solver step of every backend
    and raises :class:`~ubf_verify.simulation.settings.WallClockLimit`.
    """
    if seconds is None:
        yield
        return
    seconds = float(seconds)
    if not (math.isfinite(seconds) and seconds > 0):
        raise WallClockLimit(f"time limit must be a positive number of seconds, got {seconds}")
    token = _DEADLINE.set((time.monotonic() + seconds, seconds))
    try:
        yield
    finally:
        _DEADLINE.reset(token)

@contextlib.contextmanager
def deadline_at(when: float, seconds: float) -> Iterator[None]:
    """As :func:`time_limit`, for a limit of ``seconds`` that started elsewhere and ends at
    ``when`` (``time.monotonic()``): a campaign's limit carried to its worker processes."""
    token = _DEADLINE.set((float(when), float(seconds)))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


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


def crossing_axis(
    eta: Sequence[float], jet: Sequence[float], noise: MeasurementNoise | None = None,
    t: float = 0.0,
) -> int:
    """Axis with the smallest margin (the largest ``|E_i|``) of one pose.

    With the case's measurement ``noise``, of the true pose or of the measured one at
    ``t`` [s], whichever has the smaller margin (the pose whose crossing ended the run,
    :class:`MarginEvent`).
    """
    if noise is not None:
        seen = np.asarray(eta[:3], float) + noise.sample(float(t))[:3]
        if margin(seen, jet) < margin(eta, jet):
            eta = seen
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
    noise : MeasurementNoise, optional
        The case's measurement noise: the margin is then the smaller of the true pose's
        (the constraint) and the measured pose's (where a barrier law is undefined).
    """

    direction = -1.0

    def __init__(
        self, jets: Callable[[float], Sequence[float]], terminal: bool,
        noise: MeasurementNoise | None = None,
    ) -> None:  # fmt: skip
        self._jets = jets
        self.terminal = bool(terminal)
        self._noise = noise

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        jet = self._jets(float(t))
        m = margin(x[0:3], jet)
        if self._noise is not None:
            m = min(m, margin(x[0:3] + self._noise.sample(float(t))[:3], jet))
        return m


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


def step_limit_error(settings: SimulationSettings, t: float, h: float | None = None,
                     speed: float | None = None) -> SolverStepLimit:  # fmt: skip
    """The one-line error of a run that reached only ``t`` [s] within ``max_steps``."""
    last = f"; the last steps were {h:.3g} s" if h is not None else ""
    state = f"; largest body speed |nu_i| = {speed:.3g}" if speed is not None else ""
    return SolverStepLimit(
        f"run limit: the solver took more than max_steps = {settings.max_steps} steps and "
        f"reached t = {t:.6g} s of {settings.t_final:g} s{last}{state}; raise max_steps "
        "(simulate --max-steps) if the case is merely stiff"
    )


class StepMonitor:
    """Counts accepted steps and watches their size and the wall clock.

    Call :meth:`step` once per accepted solver step with the time reached (and the state,
    for the diagnosis). It raises :class:`SolverStepLimit` when ``max_steps`` is exceeded,
    when the step size has collapsed (see :data:`COLLAPSE_MIN_STEPS`), and
    :class:`WallClockLimit` past the deadline of :func:`time_limit`.
    """

    def __init__(self, settings: SimulationSettings) -> None:
        self.settings = settings
        self.steps = 0
        self._marks: list[float] = []  # t every _WINDOW steps
        self._strikes = 0
        self._stalls = 0
        self._deadline = _DEADLINE.get()

    def _speed(self, x: NDArray[np.float64] | None) -> float | None:
        if x is None or np.size(x) < 6:
            return None
        return float(np.max(np.abs(np.asarray(x)[3:6])))

    def step(self, t: float, x: NDArray[np.float64] | None = None) -> None:
        """Record one accepted step that reached ``t`` [s]."""
        self.steps += 1
        s = self.settings
        if self.steps > s.max_steps:
            h = self._recent_step(t)
            raise step_limit_error(s, t, h, self._speed(x))
        if self._deadline is not None and time.monotonic() > self._deadline[0]:
            raise wall_clock_error(self._deadline[1], t, s.t_final, self.steps)
        if self.steps % _WINDOW == 0:
            self._marks.append(float(t))
            if len(self._marks) >= 3:
                self._watch_collapse(t, x)

    def _recent_step(self, t: float) -> float | None:
        if not self._marks:
            return None
        n = self.steps - _WINDOW * len(self._marks)
        return (t - self._marks[-1]) / n if n > 0 else None

    def _watch_collapse(self, t: float, x: NDArray[np.float64] | None) -> None:
        s = self.settings
        self._strikes, self._stalls, h, remaining = watch_window(
            self.steps, t, self._marks[-2], self._marks[-3], s.t_final, s.max_steps,
            self._strikes, self._stalls,
        )  # fmt: skip
        if collapsed(self._strikes, self._stalls):
            raise collapse_error(s, t, h, self.steps, remaining, self._speed(x))


def collapse_error(settings: SimulationSettings, t: float, h: float, steps: int,
                   remaining: float, speed: float | None = None) -> SolverStepLimit:  # fmt: skip
    """The one-line error of a run whose step size collapsed (:mod:`ubf_verify.step_budget`)."""
    state = f"; largest body speed |nu_i| = {speed:.3g}" if speed is not None else ""
    return SolverStepLimit(
        f"run limit: the step size collapsed to {h:.3g} s at t = {t:.6g} s of "
        f"{settings.t_final:g} s after {steps} steps; at that rate the rest of the "
        f"horizon needs about {remaining:.2g} steps, beyond max_steps = "
        f"{settings.max_steps}{state}; raise max_steps (simulate --max-steps) to try anyway"
    )


def wall_clock_error(seconds: float, t: float, t_final: float, steps: int) -> WallClockLimit:
    """The one-line error of a run still going when the limit of :func:`time_limit` passed."""
    return WallClockLimit(
        f"run limit: the wall-clock limit of {seconds:g} s was reached at "
        f"t = {t:.6g} s of {t_final:g} s simulated ({steps} steps); raise it "
        "with --time-limit"
    )


def step_floor_error(settings: SimulationSettings, t: float, h: float, steps: int,
                     speed: float | None = None) -> SolverStepLimit:  # fmt: skip
    """The one-line error of a run whose step fell below ten ulps of ``t`` (compiled paths)."""
    state = f"; largest body speed |nu_i| = {speed:.3g}" if speed is not None else ""
    return SolverStepLimit(
        f"run limit: the step size fell to {h:.3g} s, below ten ulps of t, at t = {t:.6g} s "
        f"of {settings.t_final:g} s after {steps} steps{state}; the solver cannot go on "
        "(a state far outside the range the model was tuned for, or a law undefined there)"
    )


def deadline() -> tuple[float, float] | None:
    """``(time.monotonic() deadline, seconds)`` of the enclosing :func:`time_limit`, or ``None``."""
    return _DEADLINE.get()


def step_guard(event, settings: SimulationSettings):
    """Wrap a solve_ivp event (called once per accepted step) with a :class:`StepMonitor`.

    A creeping solver (a state far outside the range the model was tuned for, a force
    the vessel cannot follow) then ends with :class:`SolverStepLimit` naming the time
    reached, not a hang.
    """
    monitor = StepMonitor(settings)

    def guarded(t, x):
        monitor.step(float(t), x)
        return event(t, x)

    guarded.terminal = getattr(event, "terminal", False)
    guarded.direction = getattr(event, "direction", 0)
    guarded.monitor = monitor
    return guarded
