"""Ensembles: many members of one compiled system, each integrated with its own step sizes.

Every member is an independent run of one compiled integrator
(:data:`~.single.METHODS`: :func:`.dopri5.integrate` or :func:`.adams.integrate`) with its own
initial state and parameter vector (the same compiled right-hand side), so a
member's non-smooth point or near-crossing shrinks only its own steps. Members
run in parallel over numba's thread pool (``prange``, scheduled in chunks of
one member so that slow members do not hold up a static block). By default
each member streams its samples into a metric accumulator (a row of floats)
instead of keeping its trajectory, so memory grows with the number of members
times the accumulator's width, not with the horizon.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np
from numba import types
from numpy.typing import ArrayLike, NDArray

from .adams import integrate as adams_integrate
from .dopri5 import integrate as dopri5_integrate
from .driver import loop_tag
from .signatures import EventType, RhsType
from .single import (
    DEFAULT_MAX_STEPS,
    METHODS,
    check_grid,
    check_method,
    no_event,
    no_metric,
    step_options,
    watchdog,
)

__all__ = ["EnsembleResult", "solve_ensemble"]


def _ensemble(
    rhs, event, metric, t0, t1, Y0, P, t_eval, rtol, atol, max_step, first_step, max_steps,
    use_event, direction, terminal, use_metric, store, Ys, ACC, T_EV, Y_EV, STATUS, T_END,
    N_OUT, N_EV, COUNTERS, Y_END, use_adams, halt, DIAG,
):  # fmt: skip
    for i in nb.prange(Y0.shape[0]):
        if use_adams:
            status, t_end, k, n_ev = adams_integrate(
                rhs, event, metric, t0, t1, Y0[i], P[i], t_eval, rtol, atol, max_step,
                first_step, max_steps, use_event, direction, terminal, use_metric, store, Ys[i],
                ACC[i], T_EV[i], Y_EV[i], COUNTERS[i], Y_END[i], halt, DIAG[i],
            )  # fmt: skip
        else:
            status, t_end, k, n_ev = dopri5_integrate(
                rhs, event, metric, t0, t1, Y0[i], P[i], t_eval, rtol, atol, max_step,
                first_step, max_steps, use_event, direction, terminal, use_metric, store, Ys[i],
                ACC[i], T_EV[i], Y_EV[i], COUNTERS[i], Y_END[i], halt, DIAG[i],
            )  # fmt: skip
        STATUS[i] = status
        T_END[i] = t_end
        N_OUT[i] = k
        N_EV[i] = n_ev


_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_F3 = types.float64[:, :, ::1]
_ENSEMBLE_SIGNATURE = types.void(
    RhsType, EventType, RhsType, types.float64, types.float64, _F2, _F2, _F1, _F1, _F1,
    types.float64, types.float64, types.int64, types.boolean, types.float64, types.boolean,
    types.boolean, types.boolean, _F3, _F2, _F2, _F3, types.int64[::1], _F1,
    types.int64[::1], types.int64[::1], types.int64[:, ::1], _F2, types.boolean, _F1, _F2,
)  # fmt: skip


@functools.cache
def _ensemble_parallel():
    """The parallel ensemble loop, compiled (or loaded from the disk cache) on first use."""
    _ensemble.__qualname__ = f"_ensemble_{loop_tag()}"  # it holds the integrators: see loop_tag
    return nb.njit(_ENSEMBLE_SIGNATURE, cache=True, parallel=True, nogil=True)(_ensemble)


@dataclass(frozen=True)
class EnsembleResult:
    """Result of :func:`solve_ensemble`, one row per member.

    Attributes
    ----------
    status : ndarray of int, shape (N,)
        Status codes as in :class:`~ubf_verify.ode.OdeResult`.
    t_reached : ndarray, shape (N,)
        Time at which each member ended.
    y_end : ndarray, shape (N, n)
        State at ``t_reached``.
    acc : ndarray, shape (N, m)
        Metric accumulators after the run.
    n_samples : ndarray of int, shape (N,)
        Samples of ``t_eval`` each member reached.
    t_events, y_events : ndarray, shape (N, max_events) and (N, max_events, n)
        Located events (valid up to ``min(n_events, max_events)`` per member).
    n_events : ndarray of int, shape (N,)
        Events found per member.
    nfev, n_accepted, n_rejected : ndarray of int, shape (N,)
        Right-hand-side evaluations and steps per member.
    h_last, steps_needed : ndarray, shape (N,)
        As :class:`~ubf_verify.ode.OdeResult` per member (NaN where they do not apply).
    y : ndarray or None
        Samples, shape (N, len(t_eval), n), only when asked for.
    """

    status: NDArray[np.int64]
    t_reached: NDArray[np.float64]
    y_end: NDArray[np.float64]
    acc: NDArray[np.float64]
    n_samples: NDArray[np.int64]
    t_events: NDArray[np.float64]
    y_events: NDArray[np.float64]
    n_events: NDArray[np.int64]
    nfev: NDArray[np.int64]
    n_accepted: NDArray[np.int64]
    n_rejected: NDArray[np.int64]
    y: NDArray[np.float64] | None
    h_last: NDArray[np.float64] | None = None
    steps_needed: NDArray[np.float64] | None = None


def solve_ensemble(
    rhs: Callable,
    t_span: tuple[float, float],
    y0: ArrayLike,
    p: ArrayLike,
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
    max_events: int = 1,
    metric: Callable | None = None,
    acc0: ArrayLike | None = None,
    store: bool = False,
    workers: int | None = None,
    method: str = "RK45",
    deadline: float | None = None,
) -> EnsembleResult:
    """Integrate ``N`` members ``dy/dt = rhs(t, y, p_i)``, each with its own steps, in parallel.

    Parameters
    ----------
    rhs, event, metric, direction, terminal, t_span, t_eval, rtol, atol, max_step, first_step,
    max_steps
        As for :func:`~ubf_verify.ode.solve`, shared by all members.
    y0 : array_like, shape (N, n) or (n,)
        Initial states (one shared state is broadcast to every member of ``p``).
    p : array_like, shape (N, m)
        Parameters of each member.
    max_events : int
        Events stored per member.
    acc0 : array_like, shape (N, k) or (k,)
        Initial metric accumulators (copied; the result holds the final ones).
    store : bool
        Keep every member's samples (``N * len(t_eval) * n`` floats).
    workers : int, optional
        Threads (default: numba's, all cores).
    method : {"RK45", "Adams"}
        Integrator of every member (:data:`~.single.METHODS`).
    deadline : float, optional
        ``time.monotonic()`` time after which every member still running stops
        (status -6).

    Returns
    -------
    EnsembleResult
    """
    check_method(method)
    t0, t1 = float(t_span[0]), float(t_span[1])
    te = check_grid(t0, t1, t_eval)
    P = np.array(np.atleast_2d(np.asarray(p, dtype=np.float64)), order="C")
    N = P.shape[0]
    Y0 = np.asarray(y0, dtype=np.float64)
    Y0 = np.array(np.broadcast_to(Y0, (N, Y0.shape[-1])) if Y0.ndim == 1 else Y0, order="C")
    if Y0.shape[0] != N or not np.all(np.isfinite(Y0)) or Y0.shape[1] == 0:
        raise ValueError(f"y0 must be finite with one row per member ({N}), got {Y0.shape}")
    n = Y0.shape[1]
    rt, at, max_step, fs = step_options(n, rtol, atol, max_step, first_step, max_steps, False)
    use_metric = metric is not None
    if acc0 is None:
        ACC = np.zeros((N, 0))
    else:
        a = np.asarray(acc0, dtype=np.float64)
        ACC = np.array(np.broadcast_to(a, (N, a.shape[-1])) if a.ndim == 1 else a, order="C")
        if ACC.shape[0] != N:
            raise ValueError(f"acc0 must have one row per member ({N}), got {ACC.shape}")
    cap = max(int(max_events), 0)
    Ys = np.empty((N, te.size if store else 0, n))
    T_EV = np.full((N, cap), np.nan)
    Y_EV = np.full((N, cap, n), np.nan)
    STATUS = np.zeros(N, dtype=np.int64)
    T_END = np.zeros(N)
    N_OUT = np.zeros(N, dtype=np.int64)
    N_EV = np.zeros(N, dtype=np.int64)
    COUNTERS = np.zeros((N, 3), dtype=np.int64)
    Y_END = np.zeros((N, n))
    previous = nb.get_num_threads()
    if workers is not None:
        nb.set_num_threads(max(1, min(int(workers), nb.config.NUMBA_NUM_THREADS)))
    DIAG = np.full((N, 2), np.nan)
    try:
        with nb.parallel_chunksize(1), watchdog(deadline) as flag:
            _ensemble_parallel()(
                rhs, no_event if event is None else event, metric if use_metric else no_metric,
                t0, t1, Y0, P, te, rt, at, max_step, fs, int(max_steps), event is not None,
                float(direction), bool(terminal), use_metric, bool(store), Ys, ACC, T_EV, Y_EV,
                STATUS, T_END, N_OUT, N_EV, COUNTERS, Y_END, METHODS[method] is adams_integrate,
                flag, DIAG,
            )  # fmt: skip
    finally:
        nb.set_num_threads(previous)
    return EnsembleResult(
        status=STATUS, t_reached=T_END, y_end=Y_END, acc=ACC, n_samples=N_OUT, t_events=T_EV,
        y_events=Y_EV, n_events=N_EV, nfev=COUNTERS[:, 0].copy(),
        n_accepted=COUNTERS[:, 1].copy(), n_rejected=COUNTERS[:, 2].copy(),
        y=Ys if store else None, h_last=DIAG[:, 0].copy(), steps_needed=DIAG[:, 1].copy(),
    )  # fmt: skip
