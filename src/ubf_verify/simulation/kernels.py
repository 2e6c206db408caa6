"""The numerical kernels every backend shares, one definition each.

=========================  ===========================  ==============================
quantity                   scalar form (Python floats)  batched form (numpy arrays)
=========================  ===========================  ==============================
``C(nu) nu + D(nu) nu``    :func:`coriolis_damping` (one function for both)
bound selection, Eq. (6)   :func:`select_bound_scalar`  :func:`select_bound_batch`
margin ``1 - |E_i|``       :func:`axis_margin`          :func:`margins_batch`
``Hbar1``, Eq. (17)        :func:`hbar1_scalar`         :func:`hbar1_batch`
barrier terms              :func:`generated_axis_terms` :func:`generated_array_terms`
measurement noise          :func:`noise_scalar`         :func:`noise_batch`
saturation                 :func:`saturate_scalar`      ``numpy.clip``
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

The barrier terms (``Upsilon`` of Eq. (25), Remark 3's ``n`` and ``n_dot``) are not written
here at all: both forms are generated from the barrier's one definition
(:mod:`ubf_verify.kernels.scalar`, :mod:`ubf_verify.kernels.array`) and tested equal to its
accurate numpy kernels (:mod:`ubf_verify.kernels.vector`), for the built-in barriers and a
user's alike.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..barriers import Barrier
from ..case.uncertainty import MAX_NOISE_COMPONENTS
from ..kernels.array import law_terms_array_function
from ..kernels.scalar import axis_terms_function
from ..vessel import coriolis_damping
from .layout import P_NOISE_AMP, P_NOISE_K, P_NOISE_OMEGA, P_NOISE_PHASE

__all__ = [
    "axis_margin",
    "coriolis_damping",
    "generated_array_terms",
    "generated_axis_terms",
    "hbar1_batch",
    "hbar1_scalar",
    "margins_batch",
    "noise_batch",
    "noise_scalar",
    "saturate_scalar",
    "select_bound_batch",
    "select_bound_scalar",
]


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
# Measurement noise and actuator saturation (ubf_verify.case.uncertainty)


def noise_scalar(p, t: float, channel: int) -> float:
    """Noise ``n_c(t)`` of one measured channel (``x, y, psi, u, v, r`` = 0..5).

    ``sum_j a_cj cos(omega_cj t + phi_cj)`` over the ``K`` sinusoids stored in the loop's
    parameter vector ``p`` (:mod:`.layout`); 0 when ``K = 0``. The numpy form is
    :meth:`ubf_verify.case.uncertainty.MeasurementNoise.sample` (tested equal).
    """
    K = int(p[P_NOISE_K])
    base = channel * MAX_NOISE_COMPONENTS
    s = 0.0
    for j in range(K):
        i = base + j
        s += p[P_NOISE_AMP + i] * math.cos(p[P_NOISE_OMEGA + i] * t + p[P_NOISE_PHASE + i])
    return s


def noise_batch(P: NDArray, t: float) -> NDArray:
    """:func:`noise_scalar` of every channel and member: ``P`` of shape (N, P_SIZE) -> (N, 6)."""
    span = 6 * MAX_NOISE_COMPONENTS
    shape = (P.shape[0], 6, MAX_NOISE_COMPONENTS)
    a = P[:, P_NOISE_AMP : P_NOISE_AMP + span].reshape(shape)
    w = P[:, P_NOISE_OMEGA : P_NOISE_OMEGA + span].reshape(shape)
    phi = P[:, P_NOISE_PHASE : P_NOISE_PHASE + span].reshape(shape)
    return np.sum(a * np.cos(w * t + phi), axis=-1)


def saturate_scalar(tau: float, tau_max: float) -> float:
    """``tau`` clipped to ``[-tau_max, tau_max]`` [N or N m]; ``tau_max = inf``: unchanged."""
    return min(max(tau, -tau_max), tau_max)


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


@functools.lru_cache(maxsize=64)
def generated_axis_terms(barrier: Barrier) -> Callable[..., tuple[float, float, float]]:
    """Scalar ``(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` generated from ``barrier``.

    Outside the constraint set every term is evaluated as at ``z = 0`` (the ``outside="zero"``
    convention of :meth:`ubf_verify.barriers.Barrier.law_terms`); see
    :mod:`ubf_verify.kernels.scalar`.
    """
    terms = axis_terms_function(barrier.definition, barrier.derive_n)

    def axis_terms(z: float, k: float, kd: float, kdd: float, zd: float):
        n, n_dot, ups = terms(z, k, kd, kdd, zd)
        return ups, n, n_dot

    return axis_terms


@functools.lru_cache(maxsize=64)
def generated_array_terms(barrier: Barrier) -> Callable[..., tuple[NDArray, NDArray, NDArray]]:
    """Array ``(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` generated from ``barrier``.

    The same terms as :func:`generated_axis_terms` on broadcast arrays (the ensemble's
    ``(N, 3)``); see :mod:`ubf_verify.kernels.array`.
    """
    return law_terms_array_function(barrier.definition, barrier.derive_n)
