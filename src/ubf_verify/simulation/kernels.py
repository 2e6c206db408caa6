"""The numerical kernels every backend shares, one definition each.

=========================  ===========================  ==============================
quantity                   scalar form (Python floats)  batched form (numpy arrays)
=========================  ===========================  ==============================
``C(nu) nu + D(nu) nu``    :func:`coriolis_damping` (one function for both)
bound selection, Eq. (6)   :func:`select_bound_scalar`  :func:`select_bound_batch`
margin ``1 - |E_i|``       :func:`axis_margin`          :func:`margins_batch`
``Hbar1``, Eq. (17)        :func:`hbar1_scalar`         :func:`hbar1_batch`
barrier terms              :func:`axis_barrier_terms`   :func:`barrier_terms_batch`
=========================  ===========================  ==============================

The fused single-run backend evaluates its right-hand side on Python floats,
where numpy's per-call overhead on 3-vectors would dominate; the ensemble
backend evaluates arrays of shape (N, 3). Where both forms exist they are the
same formula written twice for speed, and ``tests/test_simulation_kernels.py``
tests each pair equal to each other and to the numpy definitions the
trajectory post-processing uses (:func:`ubf_verify.control_law.hbar1`,
:func:`ubf_verify.barriers.select_bound`,
:func:`ubf_verify.control_law.control_terms`). ``C(nu) nu + D(nu) nu`` is
defined with the vessel model (:func:`ubf_verify.vessel.coriolis_damping`),
below the control law that needs it too, and written so that one function
serves floats and arrays.

The barrier-term kernels (``Upsilon``, Remark 3's ``n`` and ``n_dot`` of the
universal, traditional and quadratic barriers) are kept apart from the rest:
:func:`axis_barrier_terms` and :func:`barrier_terms_batch` have one signature,
so they can be replaced by kernels generated from a barrier definition. They
serve a barrier only when its definition is, text for text, that of the built-in
barrier of the same name (:func:`handwritten_barrier`); any other barrier (the
tangent one, a user's file) runs on the kernels generated from its definition
(:func:`ubf_verify.kernels.scalar.axis_terms_function` on floats, the barrier's
own numpy kernels on arrays), never on a hand-written kernel it was not written for.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..barriers import Barrier
from ..kernels.scalar import axis_terms_function
from ..methods.files import BUILTIN_METHODS, builtin_specification
from ..vessel import coriolis_damping

__all__ = [
    "SERIES_SWITCH",
    "axis_barrier_terms",
    "axis_margin",
    "barrier_terms_batch",
    "coriolis_damping",
    "generated_axis_terms",
    "handwritten_barrier",
    "hbar1_batch",
    "hbar1_scalar",
    "margins_batch",
    "select_bound_batch",
    "select_bound_scalar",
]

#: ``|E|`` below which ``G(E^2) / E^2`` is summed as a power series (else its closed form).
SERIES_SWITCH: float = 0.125
#: Terms of the series ``G(w) / w = sum_{j>=2} w^(j-1) / (j (j - 1))``, highest power first.
_GW_COEFFS: tuple[float, ...] = tuple(1.0 / (j * (j - 1)) for j in range(12, 1, -1))


# ---------------------------------------------------------------------------------------
# Bound selection and margin (Eqs. (5)-(7), Remark 1)


def select_bound_scalar(z: float, k_lower: float, k_upper: float) -> float:
    """Bound that ``z1_i`` approaches, Eq. (6): ``k_u`` for ``z > 0``, else ``k_l`` [m or rad]."""
    return k_upper if z > 0.0 else k_lower


def select_bound_batch(z: NDArray, k_lower: NDArray, k_upper: NDArray) -> NDArray:
    """:func:`select_bound_scalar` elementwise, for broadcasting arrays."""
    return np.where(z > 0.0, k_upper, k_lower)


def axis_margin(z: float, k_lower: float, k_upper: float) -> float:
    """Normalised margin ``1 - |E_i| = 1 - |z| / k`` of one axis [-]; 1 for an absent bound."""
    return 1.0 - abs(z) / (k_upper if z > 0.0 else k_lower)


def margins_batch(z: NDArray, k_lower: NDArray, k_upper: NDArray) -> NDArray:
    """:func:`axis_margin` elementwise, shape of ``z`` (reduce with ``min`` over the axes)."""
    return 1.0 - np.abs(z) / np.where(z > 0.0, k_upper, k_lower)


# ---------------------------------------------------------------------------------------
# Bound-rate gain Hbar1 of Eq. (17)


def hbar1_scalar(
    kl: float, kld: float, kldd: float, ku: float, kud: float, kudd: float, beta: float
) -> tuple[float, float]:
    """``Hbar1_i`` of Eq. (17) [1/s] and its time derivative [1/s^2] for one axis.

    ``Hbar1 = sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta)``; a rate ``k_dot / k``
    of an absent bound (``k = inf``) is exactly 0, and the derivative is 0 where
    ``Hbar1 = 0`` (time-invariant bounds, ``beta = 0``). Equal to
    :func:`hbar1_batch` and :func:`ubf_verify.control_law.hbar1` (tested).
    """
    if kl != math.inf:
        ra, ra_d = kld / kl, kldd / kl
    else:
        ra = ra_d = 0.0
    if ku != math.inf:
        rb, rb_d = kud / ku, kudd / ku
    else:
        rb = rb_d = 0.0
    ra_d -= ra * ra
    rb_d -= rb * rb
    hb = math.sqrt(ra * ra + rb * rb + beta)
    return hb, ((ra * ra_d + rb * rb_d) / hb if hb > 0.0 else 0.0)


def hbar1_batch(kl, kld, kldd, ku, kud, kudd, beta) -> tuple[NDArray, NDArray]:
    """:func:`hbar1_scalar` on broadcasting arrays (``k_dot / inf = 0`` by IEEE division)."""
    ra, rb = kld / kl, kud / ku
    ra_d = kldd / kl - ra * ra
    rb_d = kudd / ku - rb * rb
    H = np.sqrt(ra * ra + rb * rb + beta)
    pos = H > 0.0
    H_dot = np.where(pos, (ra * ra_d + rb * rb_d) / np.where(pos, H, 1.0), 0.0)
    return H, H_dot


# ---------------------------------------------------------------------------------------
# Barrier terms: Upsilon (Eq. (25), (40)), n and n_dot (Remark 3), outside="zero"


def _gw_series(w: float) -> float:
    """``G(w) / w`` by its power series (``w < SERIES_SWITCH^2``)."""
    p = 0.0
    for c in _GW_COEFFS:
        p = p * w + c
    return p * w


def axis_barrier_terms(
    barrier: str, z: float, k: float, kd: float, kdd: float, zd: float
) -> tuple[float, float, float]:
    """Barrier terms of one axis: ``(Upsilon, n, n_dot)``.

    ``barrier`` is ``"universal"`` (Eq. (8), Remark 3, Eq. (25)),
    ``"traditional"`` (Eq. (40)) or ``"quadratic"``. Outside the constraint set
    (``|z| >= k``) the universal and traditional terms are evaluated at ``z = 0``,
    as ``outside="zero"`` of :meth:`ubf_verify.barriers.Barrier.law_terms` does.
    ``g(E) = -E G(E^2) / E^2`` by its power series below :data:`SERIES_SWITCH` and
    in closed form above, with ``1 - |E| = (k - |z|) / k`` near the boundary.

    Parameters
    ----------
    barrier : str
        Barrier family.
    z, k, kd, kdd, zd : float
        ``z1_i`` [m or rad], its bound (Eq. (6)) with two time derivatives, and
        ``z1_i_dot``.
    """
    if barrier == "quadratic":
        return z, 0.0, 0.0
    if k == math.inf:
        return (z if barrier == "universal" else 0.0), 0.0, 0.0
    az = abs(z)
    if not az < k:
        return 0.0, 0.0, 0.0
    a = az / k
    w = a * a
    d = (k - az) / k  # 1 - |E|, exact subtraction near the boundary
    q = d * (2.0 - d)  # 1 - E^2
    if barrier == "traditional":
        return z / (k * k * q), 0.0, 0.0
    E = z / k
    if a < SERIES_SWITCH:
        Gw = _gw_series(w)
        L = -math.log1p(-w)
    else:
        L = -math.log1p(-w) if a < 0.5 else -math.log(d) - math.log1p(a)
        Gw = (w - q * L) / w
    g = -E * Gw
    E_dot = (zd - E * kd) / k
    n = kd * g
    n_dot = kd * (Gw - 2.0 * L) * E_dot + kdd * g
    return z / q, n, n_dot


@functools.lru_cache(maxsize=64)
def handwritten_barrier(barrier: Barrier) -> str | None:
    """``"universal"``, ``"traditional"`` or ``"quadratic"`` if that hand-written kernel is
    this barrier's, else ``None``.

    A hand-written kernel is this barrier's when the barrier's name, its ``V`` text and its
    choice of ``n`` (derived or zero) are those of the built-in method file defining it.
    Cached per barrier object (the right-hand sides ask on every call).
    """
    for method in BUILTIN_METHODS:
        spec = builtin_specification(method)
        if (
            spec.barrier_name in _HANDWRITTEN
            and spec.barrier_name == barrier.name
            and spec.V == barrier.definition.text
            and (spec.n == "derived") == barrier.derive_n
        ):
            return spec.barrier_name
    return None


_HANDWRITTEN = ("universal", "traditional", "quadratic")


def generated_axis_terms(barrier: Barrier) -> Callable[..., tuple[float, float, float]]:
    """Scalar ``(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` generated from ``barrier``.

    The signature and the ``outside="zero"`` convention of :func:`axis_barrier_terms`.
    """
    terms = axis_terms_function(barrier.definition, barrier.derive_n)

    def axis_terms(z: float, k: float, kd: float, kdd: float, zd: float):
        n, n_dot, ups = terms(z, k, kd, kdd, zd)
        return ups, n, n_dot

    return axis_terms


def barrier_terms_batch(
    barrier: str, z: NDArray, k: NDArray, kd: NDArray, kdd: NDArray, zd: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """:func:`axis_barrier_terms` on arrays: ``(Upsilon, n, n_dot)``, each shaped like ``z``."""
    if barrier == "quadratic":
        zero = np.zeros_like(z)
        return z, zero, zero
    finite = np.isfinite(k)
    az = np.abs(z)
    ok = finite & (az < k)
    ks = np.where(ok, k, 1.0)
    zs = np.where(ok, z, 0.0)
    a = np.abs(zs) / ks
    d = (ks - np.abs(zs)) / ks  # 1 - |E|, exact near the boundary
    q = d * (2.0 - d)  # 1 - E^2
    if barrier == "traditional":
        zero = np.zeros_like(z)
        return zs / (ks * ks * q), zero, zero
    E = zs / ks
    w = a * a
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.where(a < 0.5, -np.log1p(-w), -np.log(d) - np.log1p(a))
        Gw = (w - q * L) / np.where(w > 0.0, w, 1.0)
    series = a < SERIES_SWITCH
    if series.any():
        p = np.zeros_like(w)
        for c in _GW_COEFFS:
            p *= w
            p += c
        Gw = np.where(series, p * w, Gw)
    g = -E * Gw
    E_dot = (zd - E * kd) / ks
    n = kd * g
    n_dot = kd * (Gw - 2.0 * L) * E_dot + kdd * g
    Ups = np.where(finite, zs / q, z)
    return Ups, n, n_dot
