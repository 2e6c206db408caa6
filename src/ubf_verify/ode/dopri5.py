"""Compiled Dormand-Prince 5(4) integrator: PI step control, dense output, one event.

The machinery of :func:`scipy.integrate.solve_ivp` with ``method="RK45"``
(E. Hairer, S. P. Norsett, G. Wanner, *Solving Ordinary Differential Equations
I*, 2nd ed., Sec. II.4 and II.6, and the Fortran code DOPRI5), compiled with
numba so that a cheap right-hand side is not buried under per-step Python
overhead:

* error per step ``h sum_j E_j k_j``, measured in the RMS norm weighted by
  ``atol_i + rtol_i max(|y_i|, |y_new_i|)`` (as SciPy and DOPRI5);
* the PI step-size controller of DOPRI5 (``beta = 0.04``, safety 0.9, factor
  bounds 0.2 and 10), which damps the step-size oscillation of a plain
  controller;
* the first step of Hairer-Norsett-Wanner II.4 (as ``select_initial_step``);
* the continuous extension of order 4 through :data:`P`, which
  gives the samples on a fixed grid ``t_eval`` and the event location;
* one event function ``g(t, y, p)``, located on the dense output by the
  Illinois variant of regula falsi to a few ulps of ``t``, with a
  ``direction`` and a terminal flag;
* ``max_steps`` accepted steps at most, the step-size collapse rule of
  :mod:`ubf_verify.step_budget` (the same as the SciPy paths'), a wall-clock
  deadline (a flag the caller sets) and a step-size floor of ten ulps of ``t``:
  every run ends with a status code and the time reached.

Calling convention
------------------
A right-hand side is a numba function of :data:`.signatures.RHS_SIGNATURE`,
``rhs(t, y, p, out)``, writing ``dy/dt`` into ``out``; ``p`` is a float64
parameter vector, so one compiled right-hand side serves every case and every
ensemble member that differ only in numbers. Functions are passed as numba
first-class function values (:data:`.signatures.RhsType`): the integrator is compiled once
for that type and cached on disk, and any right-hand side compiled with the
signature runs in it through an indirect call (a few nanoseconds per call).
A closure over the right-hand side would inline it but cannot be cached across
processes, and a dispatcher argument makes numba recompile the integrator for
every function in every process.
"""

from __future__ import annotations

import math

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
    STEP_TOO_SMALL,
    SUCCESS,
    TERMINAL_EVENT,
    EventType,
    RhsType,
)
from .tableaux import ERROR_ORDER, A, B, C, E, P

__all__ = ["INTEGRATE_SIGNATURE", "integrate"]

_SAFETY = 0.9
_FAC_MIN = 0.2  # smallest step-size ratio
_FAC_MAX = 10.0  # largest step-size ratio
_BETA = 0.04  # PI controller: weight of the previous error (DOPRI5)
_EXPO1 = 1.0 / (ERROR_ORDER + 1) - 0.75 * _BETA
_A = A
_B = B
_C = C
_E = E
_P = P

_jit = nb.njit(cache=True, nogil=True)
#: The step-budget rule of :mod:`ubf_verify.step_budget`, compiled (one definition).
watch = _jit(watch_window)
stuck = _jit(collapsed)


@_jit
def _rms(v, y, y2, rtol, atol):
    """RMS of ``v_i / (atol_i + rtol_i max(|y_i|, |y2_i|))``."""
    s = 0.0
    for i in range(v.size):
        sc = atol[i] + rtol[i] * max(abs(y[i]), abs(y2[i]))
        q = v[i] / sc
        s += q * q
    return math.sqrt(s / max(v.size, 1))


@_jit
def _initial_step(rhs, t0, y0, f0, p, t1, max_step, rtol, atol, ytmp, ftmp):
    """First step size, Hairer-Norsett-Wanner II.4 (SciPy's ``select_initial_step``)."""
    n = y0.size
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y0[i]) * rtol[i]
        d0 += (y0[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t1 - t0)
    for i in range(n):
        ytmp[i] = y0[i] + h0 * f0[i]
    rhs(t0 + h0, ytmp, p, ftmp)
    d2 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y0[i]) * rtol[i]
        d2 += ((ftmp[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (ERROR_ORDER + 1))
    if not math.isfinite(h1):
        h1 = h0
    return min(100.0 * h0, h1, t1 - t0, max_step)


@_jit
def _step(rhs, t, y, h, p, K, y_new, ytmp, err):
    """One Dormand-Prince step from ``(t, y)`` with ``K[0] = f(t, y)``.

    Fills ``K[1:7]`` (``K[6] = f(t + h, y_new)``), ``y_new`` and the error
    estimate ``err``.
    """
    n = y.size
    for s in range(1, 6):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            ytmp[i] = y[i] + h * acc
        rhs(t + _C[s] * h, ytmp, p, K[s])
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += _B[j] * K[j, i]
        y_new[i] = y[i] + h * acc
    rhs(t + h, y_new, p, K[6])
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += _E[j] * K[j, i]
        err[i] = h * acc


@_jit
def _dense_coefficients(K, Q):
    """``Q = K^T P`` of the continuous extension."""
    n = Q.shape[0]
    for i in range(n):
        for m in range(4):
            acc = 0.0
            for j in range(7):
                acc += K[j, i] * _P[j, m]
            Q[i, m] = acc


@_jit
def _dense(t_old, h, y_old, Q, t, out):
    """Continuous extension at ``t`` in ``[t_old, t_old + h]`` into ``out``."""
    x = (t - t_old) / h
    for i in range(y_old.size):
        out[i] = y_old[i] + h * x * (Q[i, 0] + x * (Q[i, 1] + x * (Q[i, 2] + x * Q[i, 3])))


@_jit
def _locate(event, p, t_old, h, y_old, Q, ta, ga, tb, gb, ytmp):
    """Root of ``event`` on the dense output between ``ta`` and ``tb`` (``ga gb <= 0``).

    The root finder of :mod:`.roots` on :func:`_dense`.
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
        _dense(t_old, h, y_old, Q, tc, ytmp)
        gc = event(tc, ytmp, p)
        if gc == 0.0:
            return tc
        ta, ga, tb, gb, side = update(ta, ga, tb, gb, side, tc, gc)
    return ta + 0.5 * (tb - ta)


def _integrate(
    rhs, event, metric, t0, t1, y0, p, t_eval, rtol, atol, max_step, first_step, max_steps,
    use_event, direction, terminal, use_metric, store, Y, acc, t_events, y_events, counters,
    y_end, halt, diag,
):  # fmt: skip
    """Integrate ``dy/dt = rhs(t, y, p)`` from ``t0`` to ``t1`` (``t1 > t0``).

    Outputs go into the arrays passed: ``Y[k]`` the state at ``t_eval[k]``
    (when ``store``), ``metric(t_eval[k], y, p, acc)`` called at each sample
    (when ``use_metric``), the first ``len(t_events)`` events in ``t_events``
    and ``y_events``, ``counters = [nfev, n_accepted, n_rejected]`` and the
    final state in ``y_end``. The run stops with ``DEADLINE`` once ``halt[0]`` is
    nonzero (the caller's watchdog sets it; it is read before every step), with
    ``STEP_COLLAPSED`` by :func:`ubf_verify.step_budget.watch_window`; ``diag`` gets
    the last mean step [s] and the steps the rest would need (collapse), or the step
    tried (``STEP_TOO_SMALL``).

    Returns ``(status, t_reached, n_samples, n_events)``.
    """
    n = y0.size
    n_eval = t_eval.size
    cap = t_events.size
    y = y0.copy()
    K = np.empty((7, n))
    Q = np.empty((n, 4))
    y_new = np.empty(n)
    ytmp = np.empty(n)
    ftmp = np.empty(n)
    err_v = np.empty(n)
    rhs(t0, y, p, K[0])
    nfev = 1
    n_acc = 0
    n_rej = 0
    n_ev = 0
    k = 0
    t = t0
    status = SUCCESS
    finite = True
    for i in range(n):
        if not math.isfinite(K[0, i]):
            finite = False
    while k < n_eval and t_eval[k] <= t0:
        if store:
            Y[k, :] = y
        if use_metric:
            metric(t_eval[k], y, p, acc)
        k += 1
    if not finite:
        status = NOT_FINITE
    else:
        if first_step > 0.0:
            h = min(first_step, max_step, t1 - t0)
        else:
            h = _initial_step(rhs, t0, y, K[0], p, t1, max_step, rtol, atol, ytmp, ftmp)
            nfev += 1
        g_old = event(t0, y, p) if use_event else 1.0
        facold = 1e-4
        rejected = False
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
            if h < 10.0 * (np.nextafter(t, np.inf) - t):
                status = STEP_TOO_SMALL
                diag[0] = h
                break
            t_new = t + h
            if t_new >= t1:
                t_new = t1
                h = t_new - t
            _step(rhs, t, y, h, p, K, y_new, ytmp, err_v)
            nfev += 6
            err = _rms(err_v, y, y_new, rtol, atol)
            if not math.isfinite(err):
                h *= _FAC_MIN
                n_rej += 1
                rejected = True
                continue
            fac11 = err**_EXPO1
            if err > 1.0:
                h = h / min(1.0 / _FAC_MIN, fac11 / _SAFETY)
                n_rej += 1
                rejected = True
                continue
            # Accepted: PI control of the next step (DOPRI5).
            fac = fac11 / facold**_BETA
            fac = max(1.0 / _FAC_MAX, min(1.0 / _FAC_MIN, fac / _SAFETY))
            h_next = h / fac
            if rejected:
                h_next = min(h_next, h)
            facold = max(err, 1e-4)
            rejected = False
            n_acc += 1
            have_q = False
            t_stop = t_new
            stop = False
            if use_event:
                g_new = event(t_new, y_new, p)
                if crosses(g_old, g_new, direction):
                    _dense_coefficients(K, Q)
                    have_q = True
                    t_root = _locate(event, p, t, h, y, Q, t, g_old, t_new, g_new, ytmp)
                    _dense(t, h, y, Q, t_root, ftmp)
                    if n_ev < cap:
                        t_events[n_ev] = t_root
                        y_events[n_ev, :] = ftmp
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
                    if not have_q:
                        _dense_coefficients(K, Q)
                        have_q = True
                    _dense(t, h, y, Q, tk, ytmp)
                if store:
                    Y[k, :] = ytmp
                if use_metric:
                    metric(tk, ytmp, p, acc)
                k += 1
            if stop:
                y[:] = ftmp
                t = t_stop
                status = TERMINAL_EVENT
                break
            t = t_new
            y[:] = y_new
            K[0, :] = K[6]
            h = min(h_next, max_step)
            if n_acc % WINDOW == 0:
                mark_before = mark
                mark = mark_now
                mark_now = t
                n_marks += 1
                if n_marks >= 3:
                    strikes, stalls, h_mean, rest = watch(
                        n_acc, mark_now, mark, mark_before, t1, max_steps, strikes, stalls
                    )
                    if stuck(strikes, stalls):
                        diag[0] = h_mean
                        diag[1] = rest
                        status = STEP_COLLAPSED
                        break
    counters[0] = nfev
    counters[1] = n_acc
    counters[2] = n_rej
    y_end[:] = y
    return status, t, k, n_ev


#: Signature of every compiled integrator's entry point (arguments of :func:`_integrate`).
INTEGRATE_SIGNATURE = types.Tuple((types.int64, types.float64, types.int64, types.int64))(
    RhsType, EventType, RhsType,
    types.float64, types.float64, types.float64[::1], types.float64[::1], types.float64[::1],
    types.float64[::1], types.float64[::1], types.float64, types.float64, types.int64,
    types.boolean, types.float64, types.boolean, types.boolean, types.boolean,
    types.float64[:, ::1], types.float64[::1], types.float64[::1], types.float64[:, ::1],
    types.int64[::1], types.float64[::1], types.float64[::1], types.float64[::1],
)  # fmt: skip

#: The compiled integrator (see :func:`_integrate`), cached on disk.
integrate = nb.njit(INTEGRATE_SIGNATURE, cache=True, nogil=True)(_integrate)
