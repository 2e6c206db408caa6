"""Hypothesis strategies for property tests of barrier functions and of the closed loop.

Every strategy draws its examples *by construction* inside the set it describes, so no example
is filtered away:

* :func:`normalized_errors` -- ``E`` in the open interval ``(-1, 1)`` (Remark 1), with extra
  weight on ``E`` near ``0`` and near ``+-1``;
* :func:`constrained_points` -- ``(z, k)`` with ``k > 0`` (tiny to huge, optionally ``inf``)
  and ``|z| < k``, built as ``z = k E``;
* :func:`bound_functions` -- texts of bound magnitudes ``k_l(t)``, ``k_u(t)`` for a case file:
  constants, ``a + b sin(w t + phi)`` with ``a > |b|`` (positive for all ``t``) or ``"inf"``;
* :func:`initial_states` -- ``(eta0, nu0)`` strictly inside the constraint set of a case at
  ``t = 0`` (Theorem 2 needs ``|E_i(0)| < 1``);
* :func:`gains` -- controller gains that meet (or break) Theorem 2's preconditions
  ``H2 - I/2 > 0`` and ``kappa1 > 1`` (Eq. (33)).

The same families are available for seeded numpy sampling (:func:`sample_bound_functions`,
:func:`sample_initial_states`), used by :mod:`ubf_verify.checks` to build batches of runs.

Example
-------
>>> from hypothesis import given
>>> from ubf_verify.strategies import constrained_points
>>> @given(constrained_points())
... def test_inside(point):
...     z, k = point
...     assert abs(z) < k
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from hypothesis import strategies as st
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from .case import Case, Gains

__all__ = [
    "AXIS_SCALES",
    "bound_functions",
    "bound_text",
    "constrained_points",
    "gains",
    "initial_states",
    "normalized_errors",
    "sample_bound_functions",
    "sample_initial_states",
]

#: Typical bound magnitudes per axis ``(x [m], y [m], psi [rad])``: ranges of the constant
#: part ``a`` of the bound functions.
AXIS_SCALES: tuple[tuple[float, float], ...] = ((0.3, 4.0), (0.3, 4.0), (0.08, 0.6))
#: Ranges of the angular frequency ``w`` [rad/s] of time-varying bounds.
FREQUENCY_RANGE: tuple[float, float] = (0.01, 0.5)
#: Largest ratio ``|b| / a`` of a time-varying bound ``a + b sin(w t + phi)``.
MAX_AMPLITUDE_RATIO: float = 0.8


def _inside(z: float, k: float) -> float:
    """``z`` moved towards 0 by the least amount that makes ``|z| < k`` (float rounding)."""
    while abs(z) >= k:
        z = math.nextafter(z, 0.0)
    return z


def normalized_errors(*, boundary_digits: int = 15, min_magnitude: float = 1e-300):
    """Normalized errors ``E`` in the open interval ``(-1, 1)``.

    Parameters
    ----------
    boundary_digits : int
        Draws include ``+-(1 - 10^-j)`` for ``j`` up to this number.
    min_magnitude : float
        Draws include ``+-10^-j`` down to about this magnitude, and ``0``.

    Returns
    -------
    hypothesis strategy of float
        ``E`` [-] with ``|E| < 1``.
    """
    sign = st.sampled_from([1.0, -1.0])
    uniform = st.floats(-1.0, 1.0, exclude_min=True, exclude_max=True, allow_subnormal=False)
    near_one = st.builds(
        lambda s, j: s * (1.0 - 10.0 ** (-j)), sign, st.floats(0.5, float(boundary_digits))
    )
    top = int(-math.log10(min_magnitude))
    tiny = st.builds(lambda s, j: s * 10.0 ** (-j), sign, st.floats(1.0, float(top)))
    edge = st.sampled_from([0.0, math.nextafter(1.0, 0.0), -math.nextafter(1.0, 0.0)])
    return st.one_of(uniform, near_one, tiny, edge)


def constrained_points(
    k_min: float = 1e-6, k_max: float = 1e6, allow_inf: bool = False
):
    """Points ``(z, k)`` of the constraint set ``|z| < k`` (Remark 1), drawn as ``z = k E``.

    Parameters
    ----------
    k_min, k_max : float
        Range of the finite bounds ``k`` [unit of ``z``], drawn log-uniformly, endpoints
        included; ``0 < k_min <= k_max``.
    allow_inf : bool
        Also draw ``k = inf`` (no bound), with ``z`` then any float in ``[-1e6, 1e6]``.

    Returns
    -------
    hypothesis strategy of (float, float)
        ``(z, k)`` with ``|z| < k`` exactly in floating point.
    """
    if not 0.0 < k_min <= k_max < math.inf:
        raise ValueError(f"need 0 < k_min <= k_max < inf, got {k_min}, {k_max}")
    lo, hi = math.log10(k_min), math.log10(k_max)
    k_finite = st.one_of(
        st.builds(lambda x: min(max(10.0**x, k_min), k_max), st.floats(lo, hi)),
        st.sampled_from(sorted({k_min, k_max, min(max(1.0, k_min), k_max)})),
    )
    finite_points = st.builds(
        lambda k, E: (_inside(k * E, k), k), k_finite, normalized_errors()
    )
    if not allow_inf:
        return finite_points
    inf_points = st.builds(
        lambda z: (z, math.inf), st.floats(-1e6, 1e6, allow_subnormal=False)
    )
    return st.one_of(finite_points, inf_points)


def bound_text(a: float, b: float = 0.0, w: float = 0.0, phi: float = 0.0) -> str:
    """Text of the bound magnitude ``a + b sin(w t + phi)`` (``a > |b|``), or ``"inf"``.

    Parameters
    ----------
    a : float
        Mean value [m or rad], ``> |b|``; ``inf`` gives the text ``"inf"`` (no bound).
    b : float
        Amplitude [m or rad] (``0``: constant bound).
    w : float
        Angular frequency [rad/s].
    phi : float
        Phase [rad].
    """
    if math.isinf(a):
        return "inf"
    if not a > abs(b):
        raise ValueError(f"a bound a + b sin(.) needs a > |b|, got a={a}, b={b}")
    if b == 0.0 or w == 0.0:
        return repr(float(a))
    return f"{a!r} + {b!r}*sin({w!r}*t + {phi!r})"


def _round(x: float, digits: int = 4) -> float:
    return float(f"{x:.{digits}g}")


@st.composite
def _axis_bound(draw, axis: int, time_varying: bool | None, allow_inf: bool):
    if allow_inf and draw(st.integers(0, 5)) == 0:
        return math.inf, 0.0, 0.0, 0.0
    a_lo, a_hi = AXIS_SCALES[axis]
    a = _round(draw(st.floats(a_lo, a_hi)))
    tv = draw(st.booleans()) if time_varying is None else time_varying
    if not tv:
        return a, 0.0, 0.0, 0.0
    b = _round(a * draw(st.floats(-MAX_AMPLITUDE_RATIO, MAX_AMPLITUDE_RATIO)))
    if b == 0.0:
        b = _round(0.1 * a)
    w = _round(draw(st.floats(*FREQUENCY_RANGE)))
    phi = _round(draw(st.floats(0.0, 2.0 * math.pi)))
    return a, b, w, phi


@st.composite
def bound_functions(
    draw, symmetric: bool | None = None, time_varying: bool | None = None,
    allow_inf: bool = True,
):  # fmt: skip
    """Bound magnitudes ``(k_l, k_u)`` as case-file texts, three axes each.

    Parameters
    ----------
    symmetric : bool or None
        ``True``: ``k_l = k_u``; ``False``: drawn independently (asymmetric, almost surely);
        ``None``: either.
    time_varying : bool or None
        ``True``: every finite axis is ``a + b sin(w t + phi)`` with ``b != 0``;
        ``False``: constants; ``None``: either, per axis.
    allow_inf : bool
        Allow ``"inf"`` (no bound) on an axis; an infinite axis is infinite on both sides.

    Returns
    -------
    hypothesis strategy of (tuple of 3 str, tuple of 3 str)
        ``(lower_texts, upper_texts)`` for ``[constraints]``, each positive for all ``t``.
    """
    sym = draw(st.booleans()) if symmetric is None else symmetric
    lower, upper = [], []
    for axis in range(3):
        lo = draw(_axis_bound(axis, time_varying, allow_inf))
        if math.isinf(lo[0]):
            lower.append("inf")
            upper.append("inf")
            continue
        up = lo if sym else draw(_axis_bound(axis, time_varying, False))
        lower.append(bound_text(*lo))
        upper.append(bound_text(*up))
    return tuple(lower), tuple(upper)


def sample_bound_functions(
    rng: np.random.Generator,
    symmetric: bool | None = None,
    time_varying: bool | None = None,
    allow_inf: bool = True,
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Seeded numpy counterpart of :func:`bound_functions` (same family, same texts)."""

    def axis_bound(axis: int, finite_only: bool) -> tuple[float, float, float, float]:
        if allow_inf and not finite_only and rng.integers(0, 6) == 0:
            return math.inf, 0.0, 0.0, 0.0
        a = _round(rng.uniform(*AXIS_SCALES[axis]))
        tv = bool(rng.integers(0, 2)) if time_varying is None else time_varying
        if not tv:
            return a, 0.0, 0.0, 0.0
        b = _round(a * rng.uniform(-MAX_AMPLITUDE_RATIO, MAX_AMPLITUDE_RATIO)) or _round(0.1 * a)
        w = _round(rng.uniform(*FREQUENCY_RANGE))
        phi = _round(rng.uniform(0.0, 2.0 * math.pi))
        return a, b, w, phi

    sym = bool(rng.integers(0, 2)) if symmetric is None else symmetric
    lower, upper = [], []
    for axis in range(3):
        lo = axis_bound(axis, False)
        if math.isinf(lo[0]):
            lower.append("inf")
            upper.append("inf")
            continue
        up = lo if sym else axis_bound(axis, True)
        lower.append(bound_text(*lo))
        upper.append(bound_text(*up))
    return tuple(lower), tuple(upper)


def _state_from(
    case: Case, E0: NDArray, nu0: NDArray, free_scale: float = 1.0
) -> tuple[NDArray, NDArray]:
    """``eta0 = eta_d(0) + z1(0)`` with ``z1_i(0) = E0_i k_i(0)`` (``free_scale`` if no bound)."""
    eta_d0 = case.reference.value(0.0)
    lower, upper = case.lower.value(0.0), case.upper.value(0.0)
    z0 = np.empty(3)
    for i in range(3):
        k = upper[i] if E0[i] > 0 else lower[i]
        z0[i] = E0[i] * (free_scale if math.isinf(k) else k)
        if not math.isinf(k):
            z0[i] = _inside(float(z0[i]), float(k))
    return eta_d0 + z0, np.asarray(nu0, float)


def initial_states(case: Case, margin: float = 0.9, max_speed: float = 0.2):
    """Initial states ``(eta0, nu0)`` strictly inside the constraint set of ``case`` at t = 0.

    Parameters
    ----------
    case : Case
        Supplies ``eta_d(0)`` and the bounds ``k_l(0)``, ``k_u(0)``.
    margin : float
        ``|E_i(0)| <= margin < 1``; an axis without a bound gets ``|z1_i(0)| <= margin`` [m or
        rad].
    max_speed : float
        ``|nu_i(0)| <= max_speed`` [m/s, m/s, rad/s].

    Returns
    -------
    hypothesis strategy of (ndarray (3,), ndarray (3,))
    """
    if not 0.0 < margin < 1.0:
        raise ValueError(f"margin must lie in (0, 1), got {margin}")
    E = st.floats(-margin, margin)
    v = st.floats(-max_speed, max_speed)
    return st.builds(
        lambda e, n: _state_from(case, np.array(e), np.array(n)),
        st.tuples(E, E, E), st.tuples(v, v, v),
    )  # fmt: skip


def sample_initial_states(
    case: Case, n: int, rng: np.random.Generator, margin: float = 0.9, max_speed: float = 0.2
) -> tuple[NDArray, NDArray]:
    """Seeded numpy counterpart of :func:`initial_states`: ``n`` states, arrays ``(n, 3)``."""
    eta0 = np.empty((n, 3))
    nu0 = np.empty((n, 3))
    for j in range(n):
        E0 = rng.uniform(-margin, margin, 3)
        eta0[j], nu0[j] = _state_from(case, E0, rng.uniform(-max_speed, max_speed, 3))
    return eta0, nu0


@st.composite
def gains(draw, meet_preconditions: bool = True):
    """Controller gains, meeting or breaking the preconditions of Theorem 2.

    Theorem 2 needs ``beta1 > 0`` (Eq. (33)), i.e. ``H2 - I/2 > 0`` and ``kappa1 > 1``
    (``H1 > 0`` always holds for a valid case).

    Parameters
    ----------
    meet_preconditions : bool
        ``True``: ``H2_i > 1/2`` for all ``i`` and ``kappa1 > 1``. ``False``: at least one of
        ``min H2_i <= 1/2`` or ``kappa1 <= 1``.

    Returns
    -------
    hypothesis strategy of Gains
    """
    from .case import Gains

    H1 = tuple(draw(st.floats(0.5, 8.0)) for _ in range(3))
    if meet_preconditions:
        H2 = tuple(draw(st.floats(0.51, 6.0)) for _ in range(3))
        kappa1 = draw(st.floats(1.01, 80.0))
    else:
        broken = draw(st.sampled_from(["H2", "kappa1", "both"]))
        H2 = [draw(st.floats(0.51, 6.0)) for _ in range(3)]
        kappa1 = draw(st.floats(1.01, 80.0))
        if broken in ("H2", "both"):
            H2[draw(st.integers(0, 2))] = draw(st.floats(0.01, 0.5))
        if broken in ("kappa1", "both"):
            kappa1 = draw(st.floats(0.01, 1.0))
        H2 = tuple(H2)
    result: Gains = Gains(H1=H1, H2=H2, kappa1=kappa1)
    return result
