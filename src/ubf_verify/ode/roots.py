"""Event location on a step's continuous extension: the rules of the root finder.

The root finder is Illinois regula falsi with a bisection fallback, run on the
event function along the integrator's own interpolant by :func:`.driver.locate`
(interpolate at :func:`trial`, evaluate the event, :func:`update` the bracket until
:func:`closed`); the rules themselves are defined here once."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["MAX_ITERATIONS", "closed", "crosses", "trial", "update"]

#: Iterations of the root finder at most (the bracket is a few ulps wide long before).
MAX_ITERATIONS: int = 200

_EPS = np.finfo(np.float64).eps

_jit = nb.njit(cache=True, nogil=True)


@_jit
def crosses(g_old, g_new, direction):
    """Whether ``g`` crosses zero between two values in ``direction`` (SciPy's rule)."""
    up = g_old <= 0.0 and g_new >= 0.0
    down = g_old >= 0.0 and g_new <= 0.0
    if direction > 0.0:
        return up
    if direction < 0.0:
        return down
    return up or down


@_jit
def closed(ta, tb):
    """Whether the bracket ``[ta, tb]`` is a few ulps wide (the root is then its midpoint)."""
    return tb - ta <= 4.0 * _EPS * max(abs(ta), abs(tb)) + 1e-300


@_jit
def trial(ta, ga, tb, gb):
    """Next trial point: the secant root of the bracket, or its midpoint if outside."""
    tc = (ta * gb - tb * ga) / (gb - ga)
    if not (ta < tc < tb):
        tc = ta + 0.5 * (tb - ta)
    return tc


@_jit
def update(ta, ga, tb, gb, side, tc, gc):
    """Bracket ``(ta, ga, tb, gb, side)`` after the event value ``gc`` at ``tc`` (``gc != 0``).

    Illinois rule: the end kept twice in a row has its value halved. A non-finite
    ``gc`` (the event undefined there) shrinks the bracket towards ``ta``, where it
    was defined.
    """
    if not math.isfinite(gc):
        return ta, ga, tc, -ga, 0
    if (gc > 0.0) == (gb > 0.0):
        if side == -1:
            ga *= 0.5
        return ta, ga, tc, gc, -1
    if side == 1:
        gb *= 0.5
    return tc, gc, tb, gb, 1
