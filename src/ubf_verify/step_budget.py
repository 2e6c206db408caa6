"""The step budget of a run: when a shrinking step size means the solver is stuck.

One rule for every integrator, the SciPy ones watched from Python
(:class:`ubf_verify.simulation.events.StepMonitor`) and the compiled ones of
:mod:`ubf_verify.ode`, which call the same functions compiled by numba, so a run is
judged stuck by the same test whichever backend integrates it.

Every :data:`WINDOW` accepted steps the time reached is marked. From three marks on, the
mean step of the last window ``h`` projects the steps the rest of the horizon needs,
``remaining = (t_final - t) / h``. A run whose projection exceeds
``COLLAPSE_FACTOR * max_steps`` five windows in a row (from the
:data:`COLLAPSE_MIN_STEPS`-th step on), or ``STALL_FACTOR * max_steps`` two windows in a
row (the solver is stuck, not stiff), is ended; steps that grow again (``h`` more than
1.5 times the window before) clear both counts. Plain Python on scalars, no imports: the
compiled integrators compile it where they call it.
"""

from __future__ import annotations

__all__ = [
    "COLLAPSE_FACTOR",
    "COLLAPSE_MIN_STEPS",
    "STALL_FACTOR",
    "WINDOW",
    "collapsed",
    "watch_window",
]

#: Accepted steps between two marks of the time reached.
WINDOW = 100
#: Steps after which a projection beyond ``COLLAPSE_FACTOR * max_steps`` counts.
COLLAPSE_MIN_STEPS = 1000
#: See the module docstring.
COLLAPSE_FACTOR = 50
#: See the module docstring.
STALL_FACTOR = 1e6
_GROWTH = 1.5
_STRIKES = 5
_STALLS = 2


def watch_window(
    steps: int, t: float, t_mark: float, t_mark_before: float, t_final: float,
    max_steps: int, strikes: int, stalls: int,
) -> tuple[int, int, float, float]:  # fmt: skip
    """Update the counts at a mark.

    Parameters
    ----------
    steps : int
        Accepted steps so far (a multiple of :data:`WINDOW`).
    t, t_mark, t_mark_before : float
        Time reached now, one window and two windows ago [s].
    t_final : float
        End of the horizon [s].
    max_steps : int
        The run's step budget.
    strikes, stalls : int
        The counts before this mark.

    Returns
    -------
    strikes, stalls : int
        The counts after it (:func:`collapsed` says whether the run must end).
    h : float
        Mean step of the last window [s].
    remaining : float
        Steps the rest of the horizon needs at that step size.
    """
    h = (t - t_mark) / WINDOW
    h_before = (t_mark - t_mark_before) / WINDOW
    remaining = (t_final - t) / max(h, 1e-300)
    if h > _GROWTH * h_before:  # the steps grow again: a stiff stretch, not a collapse
        return 0, 0, h, remaining
    projected = steps + remaining
    stalls = stalls + 1 if projected > STALL_FACTOR * max_steps else 0
    collapsing = steps >= COLLAPSE_MIN_STEPS and projected > COLLAPSE_FACTOR * max_steps
    strikes = strikes + 1 if collapsing else 0
    return strikes, stalls, h, remaining


def collapsed(strikes: int, stalls: int) -> bool:
    """Whether the counts of :func:`watch_window` end the run."""
    return stalls >= _STALLS or strikes >= _STRIKES
