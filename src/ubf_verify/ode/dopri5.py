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
* a step-size floor of ten ulps of ``t``.

The method supplies its step and dense output to the loop :func:`.driver.drive`, which
every compiled integrator shares: the samples, the event location, the metric, and the
run budget (``max_steps`` accepted steps at most, the step-size collapse rule of
:mod:`ubf_verify.step_budget`, the same as the SciPy paths', and a wall-clock deadline,
a flag the caller sets); every run ends with a status code and the time reached.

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

from .driver import INTEGRATE_SIGNATURE, RETRY, compile_entry
from .signatures import STEP_TOO_SMALL, SUCCESS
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
#: The method's side of :func:`.driver.drive`, inlined there like the loop.
_inline = nb.njit(cache=True, nogil=True, inline="always")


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


@_inline
def _start(rhs, t0, t1, y0, p, rtol, atol, max_step, first_step, counters):
    """The method's state at ``t0``, whether ``f(t0, y0)`` is finite, and the first step.

    The state is ``(y, y_new, K, Q, ytmp, ftmp, err_v, fst, ist)``: the solution, the
    end of the last accepted step, the stages (``K[0] = f(t, y)``), the dense-output
    coefficients, scratch, ``fst = [facold]`` (the PI controller's last error) and
    ``ist = [rejected, have_q, pending]`` (the last
    attempt was rejected; ``Q`` is up to date; the last accepted step is not yet
    carried into ``y`` and ``K[0]``).
    """
    n = y0.size
    y = y0.copy()
    K = np.empty((7, n))
    Q = np.empty((n, 4))
    y_new = np.empty(n)
    ytmp = np.empty(n)
    ftmp = np.empty(n)
    err_v = np.empty(n)
    rhs(t0, y, p, K[0])
    counters[0] = 1
    finite = True
    for i in range(n):
        if not math.isfinite(K[0, i]):
            finite = False
    h = 0.0
    if finite:
        if first_step > 0.0:
            h = min(first_step, max_step, t1 - t0)
        else:
            h = _initial_step(rhs, t0, y, K[0], p, t1, max_step, rtol, atol, ytmp, ftmp)
            counters[0] += 1
    fst = np.array([1e-4])
    ist = np.zeros(3, dtype=np.int64)
    return (y, y_new, K, Q, ytmp, ftmp, err_v, fst, ist), finite, h


@_inline
def _advance(state, rhs, p, t, h, t1, rtol, atol, max_step, counters):
    """One attempt from ``t`` with step ``h`` (the protocol of :func:`.driver.drive`)."""
    y, y_new, K, Q, ytmp, ftmp, err_v, fst, ist = state
    if ist[2] != 0:  # carry the last accepted step into y and K[0] (first same as last)
        y[:] = y_new
        K[0, :] = K[6]
        ist[2] = 0
    if h < 10.0 * (np.nextafter(t, np.inf) - t):
        return STEP_TOO_SMALL, t, h, y, (t, h, y, K, Q, ist)
    t_new = t + h
    if t_new >= t1:
        t_new = t1
        h = t_new - t
    _step(rhs, t, y, h, p, K, y_new, ytmp, err_v)
    counters[0] += 6
    err = _rms(err_v, y, y_new, rtol, atol)
    if not math.isfinite(err):
        counters[2] += 1
        ist[0] = 1
        return RETRY, t_new, h * _FAC_MIN, y, (t, h, y, K, Q, ist)
    fac11 = err**_EXPO1
    if err > 1.0:
        counters[2] += 1
        ist[0] = 1
        h_next = h / min(1.0 / _FAC_MIN, fac11 / _SAFETY)
        return RETRY, t_new, h_next, y, (t, h, y, K, Q, ist)
    # Accepted: PI control of the next step (DOPRI5).
    fac = fac11 / fst[0] ** _BETA
    fac = max(1.0 / _FAC_MAX, min(1.0 / _FAC_MIN, fac / _SAFETY))
    h_next = h / fac
    if ist[0] != 0:
        h_next = min(h_next, h)
    fst[0] = max(err, 1e-4)
    ist[0] = 0
    ist[1] = 0
    ist[2] = 1
    # The interpolant: the data of _dense_at for the step from t to t_new.
    return SUCCESS, t_new, min(h_next, max_step), y_new, (t, h, y, K, Q, ist)


@_jit
def _dense_at(interpolant, t, out):
    """:func:`_dense` at ``t`` into ``out``, its coefficients computed on first use.

    ``interpolant = (t_old, h, y_old, K, Q, ist)``: the step, its stages and
    coefficients, and ``ist[1]`` whether ``Q`` is up to date (from :func:`_advance`).
    """
    t_old, h, y, K, Q, ist = interpolant
    if ist[1] == 0:
        _dense_coefficients(K, Q)
        ist[1] = 1
    _dense(t_old, h, y, Q, t, out)


#: The compiled integrator: :func:`.driver.drive` with this method's step and dense
#: output (arguments :data:`.driver.INTEGRATE_SIGNATURE`, outputs and return value as
#: there), cached on disk.
integrate = compile_entry(_start, _advance, _dense_at)
