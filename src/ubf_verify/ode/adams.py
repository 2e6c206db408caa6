"""Compiled variable-step, variable-order Adams-Bashforth-Moulton integrator (orders 1 to 12).

The method of L. F. Shampine and M. K. Gordon, *Computer Solution of Ordinary
Differential Equations: The Initial Value Problem* (Freeman, 1975), as in their
codes DE/STEP/INTRP (and MATLAB's ``ode113``), compiled with numba:

* Adams PECE in the modified divided-difference form: the predictor is the
  Adams-Bashforth formula of order ``k``, the corrector the Adams-Moulton
  formula of order ``k + 1`` (local extrapolation), so one step costs two
  right-hand-side evaluations;
* the order (1 to 12) and the step size chosen from error estimates at orders
  ``k - 2 ... k + 1``: the start doubles the step and raises the order until an
  estimate says otherwise, a step fails on an estimated error above the
  tolerance, and the third failure in a row restarts at order 1;
* the error of a step measured in the RMS norm weighted by
  ``atol_i + rtol_i |y_i|`` at the start of the step (DE's weights with
  ``eps = 1``);
* the step's interpolating polynomial (INTRP) as the continuous extension,
  which gives the samples on ``t_eval`` and the event location by the
  root finder of :mod:`.roots`.

The steps never pass ``t1`` or exceed ``max_step``. The method supplies its step and
interpolant to the loop :func:`.driver.drive`, which every compiled integrator shares
(events, samples, metrics, run limits, status codes): :func:`integrate` has the calling
convention and signature (:data:`.driver.INTEGRATE_SIGNATURE`) of
:func:`.dopri5.integrate`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .driver import compile_entry
from .signatures import STEP_TOO_SMALL, SUCCESS, TOLERANCE_TOO_SMALL

__all__ = ["MAX_ORDER", "integrate"]

#: Highest order of the predictor (the corrector is one order higher).
MAX_ORDER: int = 12

# All arrays below are indexed from 1, as in Shampine and Gordon's text; entry 0 is unused.
# Bounds of the local error of the order-k formula per unit of the scaled difference
# (gamma*_k in the text), and powers of two 2^i.
_GSTR = np.array(
    [0.0, 0.5, 0.0833, 0.0417, 0.0264, 0.0188, 0.0143, 0.0114, 0.00936, 0.00789, 0.00679,
     0.00592, 0.00524, 0.00468]
)  # fmt: skip
_TWO = 2.0 ** np.arange(14)
_TWOU = 2.0 * np.finfo(np.float64).eps
_FOURU = 2.0 * _TWOU
_P5EPS = 0.5  # half the tolerance: the error norm is relative to the weights, so eps = 1
_N_DIFF = MAX_ORDER + 5  # rows of phi: differences 1..k+2 plus two rounding-control rows
_PHI_ROUND_Y = 15  # rounding error of the corrected solution (phi(*, 15) in the text)
_PHI_ROUND_P = 16  # rounding error of the predicted solution (phi(*, 16))
# Rows of the coefficient array c (length MAX_ORDER + 2 each): the vectors psi, alpha,
# beta, sig, v, w, g of STEP and the scratch g, w, rho of INTRP.
_PSI, _ALPHA, _BETA, _SIG, _V, _W, _G, _GI, _WI, _RHOI = range(10)
_N_ROWS = 10

_jit = nb.njit(cache=True, nogil=True)
#: The method's side of :func:`.driver.drive`, inlined there like the loop.
_inline = nb.njit(cache=True, nogil=True, inline="always")


@_jit
def _floor(t):
    """Smallest step size at ``t``: ten ulps."""
    return 10.0 * (np.nextafter(t, np.inf) - t)


@_jit
def _weights(y, rtol, atol, wt):
    """``wt_i = sqrt(n) (atol_i + rtol_i |y_i|)``: ``sqrt(sum (v_i / wt_i)^2)`` is the RMS norm."""
    root_n = math.sqrt(y.size)
    for i in range(y.size):
        wt[i] = root_n * (atol[i] + rtol[i] * abs(y[i]))


@_jit
def _norm(v, wt):
    s = 0.0
    for i in range(v.size):
        q = v[i] / wt[i]
        s += q * q
    return math.sqrt(s)


@_jit
def _interpolate(data, t_out, out):
    """Solution at ``t_out`` from the last step's polynomial (INTRP), written into ``out``.

    ``data = (x, y, kold, phi, c)``: the step's end and solution, its order, the
    divided differences after the step, and the step's coefficient rows (:func:`_step`),
    whose rows ``_GI``, ``_WI`` and ``_RHOI`` are this function's scratch.
    """
    x, y, kold, phi, c = data
    hi = t_out - x
    ki = kold + 1
    kip1 = ki + 1
    for i in range(1, ki + 1):
        c[_WI, i] = 1.0 / i
    term = 0.0
    c[_GI, 1] = 1.0
    c[_RHOI, 1] = 1.0
    for j in range(2, ki + 1):
        psijm1 = c[_PSI, j - 1]
        gamma = (hi + term) / psijm1
        eta = hi / psijm1
        for i in range(1, kip1 - j + 1):
            c[_WI, i] = gamma * c[_WI, i] - eta * c[_WI, i + 1]
        c[_GI, j] = c[_WI, 1]
        c[_RHOI, j] = gamma * c[_RHOI, j - 1]
        term = psijm1
    for m in range(y.size):
        out[m] = 0.0
    for j in range(1, ki + 1):
        i = kip1 - j
        gi = c[_GI, i]
        for m in range(y.size):
            out[m] += gi * phi[i, m]
    for m in range(y.size):
        out[m] = y[m] + hi * out[m]


@_jit
def _step(rhs, p, x, y, h, h_end, t1, wt, phi, pred, yp, c, ist, hst, counters):
    """One step of Shampine and Gordon's STEP from ``(x, y)``, retried until it succeeds.

    ``yp`` holds ``f(x, y)`` and ``phi`` the modified divided differences on entry; on
    success ``y``, ``yp``, ``phi``, ``psi`` describe the new point. ``c`` holds the
    coefficient vectors ``psi, alpha, beta, sig, v, w, g`` of the text as its rows
    ``_PSI ... _G`` (one array: the step's state is a few arrays to pass). ``ist = [k, kold, ns,
    phase1, nornd]`` and ``hst[0] = hold`` carry the step's integer and real state; the
    evaluations and failed attempts are counted in ``counters[0]`` and ``counters[2]``. A
    step of size ``h_end`` lands exactly on ``t1``.

    Returns ``(status, x_new, h_next)``; ``status`` is :data:`SUCCESS`, or
    :data:`STEP_TOO_SMALL` / :data:`TOLERANCE_TOO_SMALL` with ``(x, y)`` unchanged.
    """
    n = y.size
    k, kold, ns = ist[0], ist[1], ist[2]
    phase1, nornd = ist[3] != 0, ist[4] != 0
    hold = hst[0]
    # Block 0: is the tolerance above the rounding level of y?
    rnd = _TWOU * _norm(y, wt)
    if _P5EPS < rnd:
        return TOLERANCE_TOO_SMALL, x, h
    c[_G, 1] = 1.0
    c[_G, 2] = 0.5
    c[_SIG, 1] = 1.0
    ifail = 0
    while True:
        if h < _floor(x) and h != h_end:
            ist[0], ist[1], ist[2], ist[3] = k, kold, ns, int(phase1)
            return STEP_TOO_SMALL, x, h
        # Block 1: coefficients of the formulas for this step (those that change).
        kp1 = k + 1
        kp2 = k + 2
        km1 = k - 1
        km2 = k - 2
        if h != hold:
            ns = 0
        if ns <= kold:
            ns += 1
        nsp1 = ns + 1
        if k >= ns:
            c[_BETA, ns] = 1.0
            c[_ALPHA, ns] = 1.0 / ns
            temp1 = h * ns
            c[_SIG, nsp1] = 1.0
            for i in range(nsp1, k + 1):
                im1 = i - 1
                temp2 = c[_PSI, im1]
                c[_PSI, im1] = temp1
                c[_BETA, i] = c[_BETA, im1] * c[_PSI, im1] / temp2
                temp1 = temp2 + h
                c[_ALPHA, i] = h / temp1
                c[_SIG, i + 1] = i * c[_ALPHA, i] * c[_SIG, i]
            c[_PSI, k] = temp1
            if ns <= 1:
                for iq in range(1, k + 1):
                    c[_V, iq] = 1.0 / (iq * (iq + 1))
                    c[_W, iq] = c[_V, iq]
            else:
                if k > kold:
                    c[_V, k] = 1.0 / (k * kp1)
                    for j in range(1, ns - 1):
                        i = k - j
                        c[_V, i] -= c[_ALPHA, j + 1] * c[_V, i + 1]
                temp5 = c[_ALPHA, ns]
                for iq in range(1, kp1 - ns + 1):
                    c[_V, iq] -= temp5 * c[_V, iq + 1]
                    c[_W, iq] = c[_V, iq]
                c[_G, nsp1] = c[_W, 1]
            for i in range(ns + 2, kp1 + 1):
                temp6 = c[_ALPHA, i - 1]
                for iq in range(1, kp2 - i + 1):
                    c[_W, iq] -= temp6 * c[_W, iq + 1]
                c[_G, i] = c[_W, 1]
        # Block 2: predict, evaluate, estimate the errors at orders k, k - 1, k - 2.
        for i in range(nsp1, k + 1):
            b = c[_BETA, i]
            for m in range(n):
                phi[i, m] *= b
        for m in range(n):
            phi[kp2, m] = phi[kp1, m]
            phi[kp1, m] = 0.0
            pred[m] = 0.0
        for j in range(1, k + 1):
            i = kp1 - j
            gi = c[_G, i]
            for m in range(n):
                pred[m] += gi * phi[i, m]
                phi[i, m] += phi[i + 1, m]
        if nornd:
            for m in range(n):
                pred[m] = y[m] + h * pred[m]
        else:
            for m in range(n):
                tau = h * pred[m] - phi[_PHI_ROUND_Y, m]
                pred[m] = y[m] + tau
                phi[_PHI_ROUND_P, m] = (pred[m] - y[m]) - tau
        x_new = t1 if h == h_end else x + h
        rhs(x_new, pred, p, yp)
        counters[0] += 1
        erkm2 = 0.0
        erkm1 = 0.0
        erk = 0.0
        for m in range(n):
            temp3 = 1.0 / wt[m]
            temp4 = yp[m] - phi[1, m]
            if km2 > 0:
                erkm2 += ((phi[km1, m] + temp4) * temp3) ** 2
            if km2 >= 0:
                erkm1 += ((phi[k, m] + temp4) * temp3) ** 2
            erk += (temp4 * temp3) ** 2
        if km2 > 0:
            erkm2 = h * c[_SIG, km1] * _GSTR[km2] * math.sqrt(erkm2)
        if km2 >= 0:
            erkm1 = h * c[_SIG, k] * _GSTR[km1] * math.sqrt(erkm1)
        temp5 = h * math.sqrt(erk)
        err = temp5 * (c[_G, k] - c[_G, kp1])
        erk = temp5 * c[_SIG, kp1] * _GSTR[k]
        knew = k
        if km2 > 0:
            if max(erkm1, erkm2) <= erk:
                knew = km1
        elif km2 == 0:
            if erkm1 <= 0.5 * erk:
                knew = km1
        if err <= 1.0:  # (a NaN error fails)
            break
        # Block 3: the step failed; restore phi and psi, then shrink the step.
        phase1 = False
        for i in range(1, k + 1):
            rb = 1.0 / c[_BETA, i]
            for m in range(n):
                phi[i, m] = rb * (phi[i, m] - phi[i + 1, m])
        for i in range(2, k + 1):
            c[_PSI, i - 1] = c[_PSI, i] - h
        ifail += 1
        counters[2] += 1
        temp2 = 0.5
        if ifail > 3 and _P5EPS < 0.25 * erk:
            temp2 = math.sqrt(_P5EPS / erk)
        if ifail >= 3:
            knew = 1
        h = temp2 * h
        k = knew
    # Block 4: the step succeeded; correct, evaluate, update the differences, then choose
    # the order and step size of the next step.
    kold = k
    hold = h
    temp1 = h * c[_G, kp1]
    if nornd:
        for m in range(n):
            y[m] = pred[m] + temp1 * (yp[m] - phi[1, m])
    else:
        for m in range(n):
            rho = temp1 * (yp[m] - phi[1, m]) - phi[_PHI_ROUND_P, m]
            y[m] = pred[m] + rho
            phi[_PHI_ROUND_Y, m] = (y[m] - pred[m]) - rho
    rhs(x_new, y, p, yp)
    counters[0] += 1
    for m in range(n):
        phi[kp1, m] = yp[m] - phi[1, m]
        phi[kp2, m] = phi[kp1, m] - phi[kp2, m]
    for i in range(1, k + 1):
        for m in range(n):
            phi[i, m] += phi[kp1, m]
    if knew == km1 or k == MAX_ORDER:
        phase1 = False
    raise_order = False
    lower_order = False
    erkp1 = 0.0
    if phase1:
        raise_order = True
    elif knew == km1:
        lower_order = True
    elif kp1 <= ns:
        s = 0.0
        for m in range(n):
            q = phi[kp2, m] / wt[m]
            s += q * q
        erkp1 = h * _GSTR[kp1] * math.sqrt(s)
        if k == 1:
            raise_order = erkp1 < 0.5 * erk
        elif erkm1 <= min(erk, erkp1):
            lower_order = True
        elif not (erkp1 >= erk or k == MAX_ORDER):
            raise_order = True
    if raise_order:
        k = kp1
        erk = erkp1
    elif lower_order:
        k = km1
        erk = erkm1
    h_next = h + h
    if not phase1 and not (_P5EPS >= erk * _TWO[k + 1]):
        h_next = h
        if not (_P5EPS >= erk):
            r = (_P5EPS / erk) ** (1.0 / (k + 1))
            h_next = max(h * max(0.5, min(0.9, r)), _FOURU * abs(x_new))
    ist[0], ist[1], ist[2], ist[3] = k, kold, ns, int(phase1)
    hst[0] = hold
    return SUCCESS, x_new, h_next


@_inline
def _start(rhs, t0, t1, y0, p, rtol, atol, max_step, first_step, counters):
    """The method's state at ``t0``, whether ``f(t0, y0)`` is finite, and the first step.

    The state is ``(y, yp, pred, wt, phi, c, ist, hst)``: the solution and its
    derivative, the arrays of :func:`_step` (``c`` its coefficient rows and the scratch of
    :func:`_interpolate`), ``ist = [k, kold, ns, phase1, nornd]`` and ``hst = [hold, x]``
    (``x`` the time of the solution).
    """
    n = y0.size
    y = y0.copy()
    yp = np.empty(n)
    pred = np.empty(n)
    wt = np.empty(n)
    phi = np.zeros((_N_DIFF, n))
    c = np.zeros((_N_ROWS, MAX_ORDER + 2))
    ist = np.zeros(5, dtype=np.int64)  # k, kold, ns, phase1, nornd
    hst = np.zeros(2)  # hold, x
    hst[1] = t0
    rhs(t0, y, p, yp)
    counters[0] = 1
    finite = True
    for i in range(n):
        if not math.isfinite(yp[i]):
            finite = False
    h = 0.0
    if finite:
        # Block 0 of STEP at the start: order 1, a step from the size of f.
        _weights(y, rtol, atol, wt)
        for m in range(n):
            phi[1, m] = yp[m]
            phi[2, m] = 0.0
        h = min(t1 - t0, max_step)
        if first_step > 0.0:
            h = min(first_step, h)
        else:
            fnorm = _norm(yp, wt)
            if 1.0 < 16.0 * fnorm * h * h:
                h = 0.25 * math.sqrt(1.0 / fnorm)
            h = max(h, _FOURU * abs(t0))
        ist[0] = 1  # k
        ist[1] = 0  # kold
        ist[3] = 1  # phase1
        ist[4] = 1  # nornd: rounding control off unless the tolerance is near rounding
        if _P5EPS <= 100.0 * _TWOU * _norm(y, wt):
            ist[4] = 0
    state = (y, yp, pred, wt, phi, c, ist, hst)
    return state, finite, h


@_inline
def _advance(state, rhs, p, t, h, t1, rtol, atol, max_step, counters):
    """One step from ``t`` (the protocol of :func:`.driver.drive`; STEP retries itself)."""
    y, yp, pred, wt, phi, c, ist, hst = state
    h = min(h, max_step)
    h_end = t1 - t
    if h >= h_end:
        h = h_end
    _weights(y, rtol, atol, wt)
    code, t_new, h_next = _step(
        rhs, p, t, y, h, h_end, t1, wt, phi, pred, yp, c, ist, hst, counters
    )
    if code == SUCCESS:
        hst[1] = t_new
    # The interpolant: the data of _interpolate after the step.
    return code, t_new, h_next, y, (hst[1], y, ist[1], phi, c)


#: The compiled integrator: :func:`.driver.drive` with this method's step and interpolant
#: (arguments :data:`.driver.INTEGRATE_SIGNATURE`, outputs and return value as there;
#: ``n_rejected`` counts the failed step attempts), cached on disk.
integrate = compile_entry(_start, _advance, _interpolate)
