"""The one integration loop of the compiled integrators: events, samples, metrics, limits.

As :func:`scipy.integrate.solve_ivp` runs every :class:`~scipy.integrate.OdeSolver`, the
loop :func:`drive` runs every compiled method; a method supplies three numba functions
and its state (a tuple of arrays it allocates):

* ``start(rhs, t0, t1, y0, p, rtol, atol, max_step, first_step, counters)
  -> (state, finite, h)``: evaluates ``f(t0, y0)`` and, when it is finite, the first
  step size ``h``;
* ``advance(state, rhs, p, t, h, t1, rtol, atol, max_step, counters)
  -> (code, t_new, h_next, y, interpolant)``: one attempt from ``t`` with the step
  ``h``, never past ``t1``: :data:`~.signatures.SUCCESS` (accepted: ``interpolant`` is
  the step's continuous extension), :data:`RETRY` (rejected, try again with ``h_next``)
  or a failure status (``h_next`` the step tried); ``y`` is the solution at the last
  point reached (``t_new`` after a success);
* ``evaluate(interpolant, t, out)``: the continuous extension at ``t``, into ``out``.

``counters = [nfev, n_accepted, n_rejected]``: the method counts evaluations and
rejected attempts, the loop accepted steps. The loop does the rest, the same for every
method: samples on ``t_eval`` (stored and streamed to the metric), event location on
the interpolant by the root finder of :mod:`.roots`, and the run budget: ``max_steps``, the
wall-clock flag (read before every attempt) and the step-size collapse rule of
:mod:`ubf_verify.step_budget`.

:func:`drive`, ``start`` and ``advance`` are inlined into each method's compiled entry
point (``inline="always"``), made by :func:`compile_entry`, where the method's functions
are globals: calls to them are direct, and numba caches the entry point on disk (a
function passed as a value to a compiled function that is not inlined is a dynamic
global, which numba does not cache). Every argument of an inlined call is one more
reference count of each of its arrays, so a method keeps its state to a few arrays and
``evaluate`` (called at every sample) is a plain compiled function. The entry points are
named with :func:`loop_tag`, a hash of the integrators' source files, so that numba's
disk cache never serves an integrator compiled from an older loop.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from types import FunctionType

import numba as nb
import numpy as np
from numba import types

from ..step_budget import WINDOW, collapsed, watch_window
from .roots import MAX_ITERATIONS, closed, crosses, trial, update
from .signatures import (
    DEADLINE,
    NOT_FINITE,
    STEP_COLLAPSED,
    STEP_LIMIT,
    SUCCESS,
    TERMINAL_EVENT,
    EventType,
    RhsType,
)

__all__ = ["INTEGRATE_SIGNATURE", "RETRY", "compile_entry", "drive", "locate", "loop_tag"]

#: Code of ``advance`` for a rejected attempt (not a status of a run).
RETRY = 2

_jit = nb.njit(cache=True, nogil=True)
#: The step-budget rule of :mod:`ubf_verify.step_budget`, compiled (one definition).
_watch = _jit(watch_window)
_stuck = _jit(collapsed)
_inline = nb.njit(cache=True, nogil=True, inline="always")


@_inline
def locate(evaluate, interpolant, event, p, ta, ga, tb, gb, ytmp):
    """Root of ``event`` on ``evaluate(interpolant, t, out)`` between ``ta`` and ``tb``
    (``ga gb <= 0``).

    The root finder of :mod:`.roots`; ``ytmp`` is scratch.
    """
    if ga == 0.0:
        return ta
    if gb == 0.0:
        return tb
    side = 0
    for _ in range(MAX_ITERATIONS):
        if closed(ta, tb):
            break
        tc = trial(ta, ga, tb, gb)
        evaluate(interpolant, tc, ytmp)
        gc = event(tc, ytmp, p)
        if gc == 0.0:
            return tc
        ta, ga, tb, gb, side = update(ta, ga, tb, gb, side, tc, gc)
    return ta + 0.5 * (tb - ta)


@_inline
def drive(
    start, advance, evaluate,
    rhs, event, metric, t0, t1, y0, p, t_eval, rtol, atol, max_step, first_step, max_steps,
    use_event, direction, terminal, use_metric, store, Y, acc, t_events, y_events, counters,
    y_end, halt, diag,
):  # fmt: skip
    """Integrate ``dy/dt = rhs(t, y, p)`` from ``t0`` to ``t1`` (``t1 > t0``) by one method.

    ``start``, ``advance`` and ``evaluate`` are the method's (module
    docstring). Outputs go into the arrays passed: ``Y[k]`` the state at ``t_eval[k]``
    (when ``store``), ``metric(t_eval[k], y, p, acc)`` called at each sample (when
    ``use_metric``), the first ``len(t_events)`` events in ``t_events`` and
    ``y_events``, ``counters = [nfev, n_accepted, n_rejected]`` and the final state in
    ``y_end``. The run stops with ``DEADLINE`` once ``halt[0]`` is nonzero (the caller's
    watchdog sets it; it is read before every attempt), with ``STEP_COLLAPSED`` by
    :func:`ubf_verify.step_budget.watch_window`; ``diag`` gets the last mean step [s] and
    the steps the rest would need (collapse), or the step tried (a failed step).

    Returns ``(status, t_reached, n_samples, n_events)``.
    """
    n = y0.size
    n_eval = t_eval.size
    cap = t_events.size
    ytmp = np.empty(n)
    y_ev = np.empty(n)
    counters[0] = 0
    counters[1] = 0
    counters[2] = 0
    state, finite, h = start(rhs, t0, t1, y0, p, rtol, atol, max_step, first_step, counters)
    y_new = y0  # the solution at the last point reached
    n_acc = 0
    n_ev = 0
    k = 0
    t = t0
    status = SUCCESS
    stop = False
    while k < n_eval and t_eval[k] <= t0:
        if store:
            Y[k, :] = y0
        if use_metric:
            metric(t_eval[k], y0, p, acc)
        k += 1
    if not finite:
        status = NOT_FINITE
    else:
        g_old = event(t0, y0, p) if use_event else 1.0
        mark_now = mark = mark_before = t0  # time reached every WINDOW steps
        n_marks = 0
        strikes = 0
        stalls = 0
        while t < t1:
            if n_acc >= max_steps:
                status = STEP_LIMIT
                break
            if halt[0] != 0.0:  # set by the caller's watchdog at the wall-clock deadline
                status = DEADLINE
                break
            code, t_new, h_next, y_new, interpolant = advance(
                state, rhs, p, t, h, t1, rtol, atol, max_step, counters
            )
            if code == RETRY:
                h = h_next
                continue
            if code != SUCCESS:
                status = code
                diag[0] = h_next
                break
            n_acc += 1
            t_stop = t_new
            if use_event:
                g_new = event(t_new, y_new, p)
                if crosses(g_old, g_new, direction):
                    t_root = locate(evaluate, interpolant, event, p, t, g_old, t_new, g_new, ytmp)
                    evaluate(interpolant, t_root, y_ev)
                    if n_ev < cap:
                        t_events[n_ev] = t_root
                        y_events[n_ev, :] = y_ev
                    n_ev += 1
                    if terminal:
                        t_stop = t_root
                        stop = True
                g_old = g_new
            while k < n_eval and t_eval[k] <= t_stop:
                tk = t_eval[k]
                if tk == t_new:
                    ytmp[:] = y_new
                else:
                    evaluate(interpolant, tk, ytmp)
                if store:
                    Y[k, :] = ytmp
                if use_metric:
                    metric(tk, ytmp, p, acc)
                k += 1
            if stop:
                t = t_stop
                status = TERMINAL_EVENT
                break
            t = t_new
            h = h_next
            if n_acc % WINDOW == 0:
                mark_before = mark
                mark = mark_now
                mark_now = t
                n_marks += 1
                if n_marks >= 3:
                    strikes, stalls, h_mean, rest = _watch(
                        n_acc, mark_now, mark, mark_before, t1, max_steps, strikes, stalls
                    )
                    if _stuck(strikes, stalls):
                        diag[0] = h_mean
                        diag[1] = rest
                        status = STEP_COLLAPSED
                        break
    counters[1] = n_acc
    if stop:
        y_end[:] = y_ev
    else:
        y_end[:] = y_new
    return status, t, k, n_ev


#: Signature of every compiled integrator's entry point (:func:`drive` without the
#: method's three functions; a call of more than 30 arguments is not inlined).
INTEGRATE_SIGNATURE = types.Tuple((types.int64, types.float64, types.int64, types.int64))(
    RhsType, EventType, RhsType,
    types.float64, types.float64, types.float64[::1], types.float64[::1], types.float64[::1],
    types.float64[::1], types.float64[::1], types.float64, types.float64, types.int64,
    types.boolean, types.float64, types.boolean, types.boolean, types.boolean,
    types.float64[:, ::1], types.float64[::1], types.float64[::1], types.float64[:, ::1],
    types.int64[::1], types.float64[::1], types.float64[::1], types.float64[::1],
)  # fmt: skip


#: The files whose code the compiled integrators hold: the methods, this loop and what it
#: calls (in this package, and the step budget of :mod:`ubf_verify.step_budget`).
_SOURCES = ("adams.py", "dopri5.py", "driver.py", "roots.py", "signatures.py", "tableaux.py",
            "../step_budget.py")  # fmt: skip


@functools.cache
def loop_tag() -> str:
    """A short hash of the source files of the compiled integrators (:data:`_SOURCES`).

    Part of the name of each compiled entry point that holds an integrator (the methods'
    ``integrate`` and the ensemble loop), hence of its numba cache file: numba checks only
    the entry point's own file before it loads the entry point from its disk cache, and
    a compiled caller holds a copy of what it calls, so an edit of any of these files
    compiles them again instead of loading them as they were.
    """
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for name in _SOURCES:
        try:
            digest.update((here / name).read_bytes())
        except OSError:  # no source beside the package: the name stays the same
            pass
    return digest.hexdigest()[:12]


def _entry(
    rhs, event, metric, t0, t1, y0, p, t_eval, rtol, atol, max_step, first_step, max_steps,
    use_event, direction, terminal, use_metric, store, Y, acc, t_events, y_events, counters,
    y_end, halt, diag,
):  # fmt: skip
    """Integrate ``dy/dt = rhs(t, y, p)`` from ``t0`` to ``t1`` (``t1 > t0``) by one method.

    The loop :func:`drive` with the method's ``start``, ``advance`` and ``evaluate``, the
    globals of each copy :func:`compile_entry` makes: arguments
    (:data:`INTEGRATE_SIGNATURE`), outputs and return value as there.
    """
    return drive(
        start, advance, evaluate,  # noqa: F821 (globals of each copy: compile_entry)
        rhs, event, metric, t0, t1, y0, p, t_eval, rtol, atol, max_step, first_step,
        max_steps, use_event, direction, terminal, use_metric, store, Y, acc, t_events,
        y_events, counters, y_end, halt, diag,
    )  # fmt: skip


def compile_entry(start: Callable, advance: Callable, evaluate: Callable) -> Callable:
    """The compiled integrator entry point of the method of ``start``, ``advance`` and
    ``evaluate`` (module docstring).

    A copy of :func:`_entry` (its code, in this file) whose globals are :func:`drive` and
    the method's three functions, so that numba inlines them into it as it does functions
    of a module, and caches it on disk: a closure over them would not be loaded again
    (numba keys its cache of a closure by the pickled cell contents, and a dispatcher
    pickles with an id drawn anew in each process). Of :data:`INTEGRATE_SIGNATURE`, named
    ``integrate_<method module>_<loop_tag>`` (see :func:`loop_tag`); the method's module
    is that of ``start``.
    """
    module = start.py_func.__module__
    scope = {"__name__": module, "drive": drive, "start": start, "advance": advance,
             "evaluate": evaluate}  # fmt: skip
    func = FunctionType(_entry.__code__, scope, "integrate")
    func.__qualname__ = f"integrate_{module.rpartition('.')[2]}_{loop_tag()}"
    func.__doc__ = _entry.__doc__
    return nb.njit(INTEGRATE_SIGNATURE, cache=True, nogil=True)(func)
