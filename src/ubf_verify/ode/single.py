"""One run of the compiled integrator from Python: argument checks, arrays in, a result out."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .adams import integrate as adams_integrate
from .dopri5 import integrate as dopri5_integrate
from .signatures import (
    EVENT_SIGNATURE,
    RHS_SIGNATURE,
    STATUS_MESSAGES,
    SUCCESS,
    TERMINAL_EVENT,
)

__all__ = [
    "DEFAULT_MAX_STEPS",
    "METHODS",
    "OdeResult",
    "compile_event",
    "compile_rhs",
    "no_event",
    "no_metric",
    "solve",
    "step_options",
    "tolerance_vector",
    "watchdog",
]

#: Accepted steps after which a run stops with ``STEP_LIMIT``.
DEFAULT_MAX_STEPS: int = 100_000

#: The compiled integrators by name: ``"RK45"`` Dormand-Prince 5(4) (:mod:`.dopri5`, the
#: method of SciPy's RK45), ``"Adams"`` variable-order Adams-Bashforth-Moulton PECE
#: (:mod:`.adams`, Shampine and Gordon's DE/STEP). Same arguments, results and status codes.
METHODS = {"RK45": dopri5_integrate, "Adams": adams_integrate}


def check_method(method: str) -> str:
    """``method`` if it names a compiled integrator (:data:`METHODS`), else ``ValueError``."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method


def compile_rhs(func: Callable) -> Callable:
    """Compile ``func(t, y, p, out)`` as a right-hand side (or a metric), cached on disk.

    The same signature serves metrics ``metric(t, y, p, acc)``, which update an
    accumulator ``acc`` from a sample.
    """
    return nb.njit(RHS_SIGNATURE, cache=True, nogil=True)(func)


def compile_event(func: Callable) -> Callable:
    """Compile ``func(t, y, p) -> float`` as an event function, cached on disk."""
    return nb.njit(EVENT_SIGNATURE, cache=True, nogil=True)(func)


@contextlib.contextmanager
def watchdog(deadline: float | None) -> Iterator[NDArray[np.float64]]:
    """The stop flag of the compiled integrators, set at the ``time.monotonic()`` ``deadline``.

    The integrators read ``flag[0]`` before every step and end with status ``DEADLINE``
    once it is nonzero; they release the GIL, so a timer thread can set it while they
    run. ``None`` sets no deadline; one already past sets the flag at once.
    """
    flag = np.zeros(1)
    if deadline is None:
        yield flag
        return
    remaining = float(deadline) - time.monotonic()
    if remaining <= 0.0:
        flag[0] = 1.0
        yield flag
        return
    timer = threading.Timer(remaining, flag.fill, (1.0,))
    timer.daemon = True
    timer.start()
    try:
        yield flag
    finally:
        timer.cancel()


def _no_event(t, y, p):
    return 1.0


def _no_metric(t, y, p, acc):
    return None


#: Placeholders passed when a run has no event or no metric.
no_event = compile_event(_no_event)
no_metric = compile_rhs(_no_metric)


@dataclass(frozen=True)
class OdeResult:
    """Result of :func:`solve`.

    Attributes
    ----------
    t, y : ndarray
        Samples reached, shape (k,) and (k, n) (``y`` empty when not stored).
    status : int
        0 end reached, 1 terminal event, -1 ``max_steps`` hit, -2 step size
        below ten ulps of ``t``, -3 right-hand side not finite at the start, -4
        tolerance below the rounding error of the state (Adams), -5 step size
        collapsed (:mod:`ubf_verify.step_budget`), -6 wall-clock deadline passed.
    message : str
        The meaning of ``status``.
    t_reached : float
        Time at which the integration ended.
    y_end : ndarray
        State at ``t_reached``.
    t_events, y_events : ndarray
        Located events (at most ``max_events`` of them), shape (m,) and (m, n).
    n_events : int
        Number of events found (may exceed ``max_events``).
    nfev, n_accepted, n_rejected : int
        Right-hand-side evaluations (events excluded), accepted steps and rejected
        step attempts.
    h_last : float
        Mean step of the last window [s] (status -5) or the step tried (-2); else NaN.
    steps_needed : float
        Steps the rest of the interval would need at ``h_last`` (status -5); else NaN.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    status: int
    message: str
    t_reached: float
    y_end: NDArray[np.float64]
    t_events: NDArray[np.float64]
    y_events: NDArray[np.float64]
    n_events: int
    nfev: int
    n_accepted: int
    n_rejected: int
    h_last: float = math.nan
    steps_needed: float = math.nan

    @property
    def success(self) -> bool:
        """Whether the run reached its end or a terminal event."""
        return self.status in (SUCCESS, TERMINAL_EVENT)


def tolerance_vector(value: float | ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    """A tolerance as a contiguous vector of length ``n``, checked positive and finite."""
    v = np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)), order="C")
    if not np.all(np.isfinite(v)) or np.any(v <= 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    if name == "rtol" and np.any(v < 100 * np.finfo(float).eps):
        raise ValueError(f"rtol must be at least 100 * machine epsilon (2.2e-14), got {value!r}")
    return v


def step_options(
    n: int,
    rtol: float | ArrayLike,
    atol: float | ArrayLike,
    max_step: float,
    first_step: float | None,
    max_steps: int,
    check_first_step: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """The step options of a run of ``n`` states, checked, as the integrators take them.

    Returns ``(rtol, atol, max_step, first_step)``: the tolerances as vectors
    (:func:`tolerance_vector`), ``max_step`` [s] checked positive, ``first_step`` [s]
    with ``0.0`` for ``None`` (the integrator's own choice), checked positive and finite
    when ``check_first_step`` (otherwise a value that is not positive means ``None``);
    ``ValueError`` for a ``max_steps`` below 1.
    """
    rt = tolerance_vector(rtol, n, "rtol")
    at = tolerance_vector(atol, n, "atol")
    max_step = float(max_step)
    if not max_step > 0.0:
        raise ValueError(f"max_step must be positive, got {max_step!r}")
    fs = 0.0 if first_step is None else float(first_step)
    if check_first_step and first_step is not None and not (fs > 0.0 and math.isfinite(fs)):
        raise ValueError(f"first_step must be positive and finite, got {first_step!r}")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    return rt, at, max_step, fs


def check_grid(t0: float, t1: float, t_eval: ArrayLike | None) -> NDArray[np.float64]:
    """``t_eval`` as a sorted contiguous vector inside ``[t0, t1]`` (empty when ``None``)."""
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"t_span must be finite with t1 > t0, got ({t0!r}, {t1!r})")
    if t_eval is None:
        return np.empty(0)
    te = np.array(t_eval, dtype=np.float64, order="C").ravel()
    if te.size and (np.any(np.diff(te) < 0) or te[0] < t0 or te[-1] > t1):
        raise ValueError("t_eval must be sorted and inside t_span")
    if not np.all(np.isfinite(te)):
        raise ValueError("t_eval must be finite")
    return te


def solve(
    rhs: Callable,
    t_span: tuple[float, float],
    y0: ArrayLike,
    p: ArrayLike | None = None,
    *,
    t_eval: ArrayLike | None = None,
    rtol: float | ArrayLike = 1e-3,
    atol: float | ArrayLike = 1e-6,
    max_step: float = math.inf,
    first_step: float | None = None,
    max_steps: int = DEFAULT_MAX_STEPS,
    event: Callable | None = None,
    direction: float = 0.0,
    terminal: bool = False,
    max_events: int = 64,
    metric: Callable | None = None,
    acc: NDArray[np.float64] | None = None,
    store: bool = True,
    method: str = "RK45",
    deadline: float | None = None,
) -> OdeResult:
    """Integrate ``dy/dt = rhs(t, y, p)`` over ``t_span`` with a compiled integrator.

    Parameters
    ----------
    rhs : numba function
        Right-hand side compiled with :func:`compile_rhs`.
    t_span : (float, float)
        Start and end time, ``t1 > t0``.
    y0 : array_like, shape (n,)
        Initial state.
    p : array_like, optional
        Parameters passed to ``rhs``, ``event`` and ``metric`` (float64).
    t_eval : array_like, optional
        Sorted sample times in ``t_span`` (from the dense output).
    rtol, atol : float or array_like
        Relative and absolute tolerance, scalar or per component.
    max_step : float
        Largest step.
    first_step : float, optional
        First step; by default chosen as in Hairer-Norsett-Wanner II.4.
    max_steps : int
        Accepted steps after which the run stops (status -1).
    event : numba function, optional
        ``event(t, y, p) -> float`` compiled with :func:`compile_event`.
    direction : float
        Only crossings with this sign of slope count (0: both).
    terminal : bool
        Whether the first event ends the run.
    max_events : int
        Events stored (all are counted).
    metric : numba function, optional
        ``metric(t, y, p, acc)`` called at each sample, updating ``acc`` in place.
    acc : ndarray, optional
        The metric's accumulator (float64, contiguous), updated in place.
    store : bool
        Whether the samples are kept in the result.
    method : {"RK45", "Adams"}
        Integrator (:data:`METHODS`): Dormand-Prince 5(4), or variable-order Adams.
    deadline : float, optional
        ``time.monotonic()`` time after which the run stops (status -6).

    Returns
    -------
    OdeResult
    """
    integrate = METHODS[check_method(method)]
    t0, t1 = float(t_span[0]), float(t_span[1])
    te = check_grid(t0, t1, t_eval)
    y0 = np.ascontiguousarray(np.asarray(y0, dtype=np.float64).ravel()).copy()
    n = y0.size
    if n == 0 or not np.all(np.isfinite(y0)):
        raise ValueError("y0 must be a non-empty finite vector")
    pv = np.array([] if p is None else p, dtype=np.float64, order="C").ravel()
    rt, at, max_step, fs = step_options(n, rtol, atol, max_step, first_step, max_steps, True)
    use_metric = metric is not None
    acc_arr = np.empty(0) if acc is None else acc
    if use_metric and (acc_arr.dtype != np.float64 or not acc_arr.flags.c_contiguous):
        raise ValueError("acc must be a contiguous float64 array")
    Y = np.empty((te.size if store else 0, n))
    cap = max(int(max_events), 0)
    t_ev = np.empty(cap)
    y_ev = np.empty((cap, n))
    counters = np.zeros(3, dtype=np.int64)
    y_end = np.empty(n)
    diag = np.full(2, np.nan)
    with watchdog(deadline) as flag:
        status, t_reached, k, n_ev = integrate(
            rhs, no_event if event is None else event, metric if use_metric else no_metric,
            t0, t1, y0, pv, te, rt, at, max_step, fs, int(max_steps),
            event is not None, float(direction), bool(terminal), use_metric, bool(store),
            Y, acc_arr, t_ev, y_ev, counters, y_end, flag, diag,
        )  # fmt: skip
    m = min(n_ev, cap)
    return OdeResult(
        t=te[:k].copy(), y=Y[:k] if store else Y, status=int(status),
        message=STATUS_MESSAGES[int(status)], t_reached=float(t_reached), y_end=y_end,
        t_events=t_ev[:m].copy(), y_events=y_ev[:m].copy(), n_events=int(n_ev),
        nfev=int(counters[0]), n_accepted=int(counters[1]), n_rejected=int(counters[2]),
        h_last=float(diag[0]), steps_needed=float(diag[1]),
    )  # fmt: skip
