"""The calling convention of the compiled integrators: numba signatures and status codes.

Kept apart from the integrators so that code which only compiles functions of these
signatures (the python-control controller block, generated loop modules) does not load
the integrators themselves.
"""

from __future__ import annotations

from numba import types

__all__ = [
    "EVENT_SIGNATURE",
    "EventType",
    "NOT_FINITE",
    "RHS_SIGNATURE",
    "RUN_LIMITS",
    "RhsType",
    "STATUS_MESSAGES",
    "DEADLINE",
    "STEP_COLLAPSED",
    "STEP_LIMIT",
    "STEP_TOO_SMALL",
    "SUCCESS",
    "TERMINAL_EVENT",
    "TOLERANCE_TOO_SMALL",
]

#: ``rhs(t, y, p, out) -> None``: writes ``dy/dt`` at ``(t, y)`` with parameters ``p`` into ``out``.
RHS_SIGNATURE = types.void(
    types.float64, types.float64[::1], types.float64[::1], types.float64[::1]
)
#: ``event(t, y, p) -> float``: an event occurs where the value crosses zero.
EVENT_SIGNATURE = types.float64(types.float64, types.float64[::1], types.float64[::1])
RhsType = types.FunctionType(RHS_SIGNATURE)
EventType = types.FunctionType(EVENT_SIGNATURE)

SUCCESS = 0
TERMINAL_EVENT = 1
STEP_LIMIT = -1
STEP_TOO_SMALL = -2
NOT_FINITE = -3
TOLERANCE_TOO_SMALL = -4
STEP_COLLAPSED = -5
DEADLINE = -6
#: Statuses of a run stopped by its budget (steps, step size, wall clock) rather than
#: ended by its problem: the callers turn them into a run-limit error.
RUN_LIMITS = (STEP_LIMIT, STEP_TOO_SMALL, STEP_COLLAPSED, DEADLINE)
STATUS_MESSAGES = {
    SUCCESS: "the end of the interval was reached",
    TERMINAL_EVENT: "a terminal event occurred",
    STEP_LIMIT: "max_steps accepted steps were taken before the end of the interval",
    STEP_TOO_SMALL: "the step size fell below ten ulps of t",
    NOT_FINITE: "the right-hand side is not finite at the initial point",
    TOLERANCE_TOO_SMALL: "the tolerance is below the rounding error of the state",
    STEP_COLLAPSED: "the step size collapsed (ubf_verify.step_budget): the rest of the "
    "interval needs far more than max_steps steps",
    DEADLINE: "the wall-clock deadline passed",
}
