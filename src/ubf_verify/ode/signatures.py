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
    "RhsType",
    "STATUS_MESSAGES",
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
STATUS_MESSAGES = {
    SUCCESS: "the end of the interval was reached",
    TERMINAL_EVENT: "a terminal event occurred",
    STEP_LIMIT: "max_steps accepted steps were taken before the end of the interval",
    STEP_TOO_SMALL: "the step size fell below ten ulps of t",
    NOT_FINITE: "the right-hand side is not finite at the initial point",
    TOLERANCE_TOO_SMALL: "the tolerance is below the rounding error of the state",
}
