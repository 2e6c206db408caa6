"""The scalar parts of the closed loop (its leaf kernels), one definition each.

=========================  ==============================================================
quantity                   kernel (Python floats; numba compiles the same function)
=========================  ==============================================================
``C(nu) nu + D(nu) nu``    :func:`coriolis_damping` (of the vessel model; floats and arrays)
bound selection, Eq. (6)   :func:`axis_bound` (for ``k`` and its rates alike)
margin ``1 - |E_i|``       :func:`axis_margin`
``Hbar1``, Eq. (17)        :func:`hbar1_scalar`
barrier terms              :func:`generated_axis_terms`
measurement noise          :func:`noise_scalar`
observer output, Eq. (24)  :func:`observer_output` (floats and arrays)
saturation                 :func:`saturate_scalar`
=========================  ==============================================================

Every backend evaluates the loop of :mod:`.fused` built from these: the fused single run
on Python floats or compiled, the ensembles member by member
(:class:`~ubf_verify.simulation.vectorized.StackedLoop`), the python-control controller
block through the compiled law. The numpy definitions the tests compare them with are
:func:`ubf_verify.control_law.hbar1`, :func:`ubf_verify.barriers.select_bound` and
:func:`ubf_verify.control_law.control_terms` (``tests/test_loop_parts.py``).

The barrier terms (``Upsilon`` of Eq. (25), Remark 3's ``n`` and ``n_dot``) are not written
here at all: they are generated from the barrier's one definition
(:mod:`ubf_verify.kernels.scalar`) and tested equal to its accurate numpy kernels
(:mod:`ubf_verify.kernels.vector`), for the built-in barriers and a user's alike.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

from ..case.uncertainty import MAX_NOISE_COMPONENTS
from ..kernels.scalar import axis_terms_function
from ..methods.barrier import Barrier
from ..vessel import coriolis_damping
from .layout import P_NOISE_AMP, P_NOISE_K, P_NOISE_OMEGA, P_NOISE_PHASE

__all__ = [
    "LEAF_KERNELS",
    "axis_bound",
    "axis_margin",
    "coriolis_damping",
    "generated_axis_terms",
    "hbar1_scalar",
    "noise_scalar",
    "observer_output",
    "saturate_scalar",
]


# ---------------------------------------------------------------------------------------
# Margin (Eqs. (5)-(7), Remark 1)


def axis_bound(z: float, lower: float, upper: float) -> float:
    """The bound ``z = z1_i`` approaches, Eq. (6): ``upper`` for ``z > 0``, else ``lower``.

    Applied to ``(k_l, k_u)`` it selects ``k`` [m or rad], to their rates ``k_dot``, ``k_ddot``
    [per s, per s^2]; at ``z = 0`` the lower side is taken (as :func:`ubf_verify.barriers.
    select_bound`).
    """
    return upper if z > 0.0 else lower


def axis_margin(z: float, k_lower: float, k_upper: float) -> float:
    """Normalised margin ``1 - |E_i| = 1 - |z| / k`` of one axis [-]; 1 for an absent bound.

    ``k`` is the bound ``z`` approaches (:func:`axis_bound`).
    """
    return 1.0 - abs(z) / axis_bound(z, k_lower, k_upper)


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


def observer_output(kappa1, nu, x2_hat):
    """The observer's estimate ``d_hat = kappa1 (nu - x2_hat)`` of Eq. (24) [N, N, N m].

    ``nu`` the velocities the observer sees (measured) [m/s, m/s, rad/s], ``x2_hat`` its
    state; floats or broadcasting arrays. :func:`~.fused.loop_terms` calls it per axis
    (numba compiles it there as a registered kernel).
    """
    return kappa1 * (nu - x2_hat)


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
    ``Hbar1 = 0`` (time-invariant bounds, ``beta = 0``). Equal to the numpy oracle
    :func:`ubf_verify.control_law.hbar1` (tested).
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


# ---------------------------------------------------------------------------------------
# Barrier terms: Upsilon (Eq. (25), (40)), n and n_dot (Remark 3), outside="zero"


@functools.lru_cache(maxsize=64)
def generated_axis_terms(barrier: Barrier) -> Callable[..., tuple[float, float, float]]:
    """Scalar ``(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` generated from ``barrier``.

    Outside the constraint set every term is evaluated as at ``z = 0`` (the ``outside="zero"``
    convention of :meth:`ubf_verify.barriers.Barrier.terms`); see
    :mod:`ubf_verify.kernels.scalar`.
    """
    terms = axis_terms_function(barrier.definition, barrier.derive_n)

    def axis_terms(z: float, k: float, kd: float, kdd: float, zd: float):
        n, n_dot, ups = terms(z, k, kd, kdd, zd)
        return ups, n, n_dot

    return axis_terms


#: The loop's scalar leaf kernels (they take no function argument): each is compiled by numba
#: where the loop calls it (:mod:`.compiled` registers them), and is plain Python elsewhere.
LEAF_KERNELS = (
    axis_bound,
    axis_margin,
    coriolis_damping,
    hbar1_scalar,
    noise_scalar,
    observer_output,
    saturate_scalar,
)
