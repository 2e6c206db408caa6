"""Backstepping control laws with barrier functions, Eqs. (17), (28), (39)-(40).

Pure numpy kernels: every argument may carry leading batch axes (time samples
or an ensemble of runs) and all of them broadcast together. The python-control
systems in :mod:`ubf_verify.simulation.systems` and the trajectory post-processing call
:func:`control_terms`, so the mathematics lives here once.

Conventions
-----------
``ref`` is the jet of the desired trajectory ``eta_d`` with shape ``(..., 3, 3)``
indexed ``[..., order, axis]`` (order 0, 1, 2 = value, first and second time
derivative), and ``lower``/``upper`` are the jets of the bound magnitudes
``k_l``/``k_u`` in the same layout (``inf`` value and zero derivatives mean no
bound).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .barriers import normalized_error, select_bound
from .kernels.array import law_terms_array_function
from .kinematics import rotation, rotation_dot
from .methods.barrier import Barrier
from .methods.registry import Method, get_method
from .vessel import VesselParams

__all__ = [
    "Method",
    "get_method",
    "ControlTerms",
    "barrier_sum",
    "control_terms",
    "hbar1",
]


def barrier_sum(
    barrier: Barrier, z1: ArrayLike, k: ArrayLike, outside: str = "raise"
) -> NDArray[np.float64]:
    """``V1 = sum_i V(z1_i, k_i)`` over the last axis (Section 3) [-].

    Outside the constraint set of a barrier defined only inside it this raises
    :class:`~ubf_verify.barriers.BarrierDomainError` (``outside="raise"``) or, with
    ``outside="zero"``, takes such an axis as at ``z1_i = 0`` (its ``V_i`` is 0), the
    convention of :func:`control_terms`.
    """
    return np.sum(barrier.V(z1, k, outside=outside), axis=-1)


def _rate(k: NDArray, k_dot: NDArray) -> NDArray:
    """``k_dot / k`` with the exact value 0 for an infinite bound."""
    finite = np.isfinite(k)
    return np.where(finite, k_dot / np.where(finite, k, 1.0), 0.0)


def hbar1(
    lower: ArrayLike, upper: ArrayLike, beta: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bound-rate gain ``Hbar1_i`` of Eq. (17) and its time derivative.

    ``Hbar1_i = sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta)``. With ``beta = 0``
    (the paper) the square root is not differentiable where both rates vanish;
    there the derivative is taken as 0, which is exact for time-invariant bounds.

    Parameters
    ----------
    lower, upper : array_like, shape (..., 3, 3)
        Jets of ``k_l`` and ``k_u`` ``[order, axis]`` [m, m/s, m/s^2 or rad...].
    beta : float
        Non-negative regularisation under the root [1/s^2] (Tee, Ren, Ge 2011).

    Returns
    -------
    Hbar1, Hbar1_dot : ndarray, shape (..., 3)
        [1/s] and [1/s^2].
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    a = _rate(lower[..., 0, :], lower[..., 1, :])
    b = _rate(upper[..., 0, :], upper[..., 1, :])
    a_dot = _rate(lower[..., 0, :], lower[..., 2, :]) - a * a
    b_dot = _rate(upper[..., 0, :], upper[..., 2, :]) - b * b
    H = np.sqrt(a * a + b * b + beta)
    positive = H > 0.0
    H_dot = np.where(positive, (a * a_dot + b * b_dot) / np.where(positive, H, 1.0), 0.0)
    return H, H_dot


class ControlTerms(NamedTuple):
    """Every intermediate of the control law at one or many instants.

    All arrays have shape ``(..., 3)`` unless noted.
    """

    z1: NDArray  #: position error ``eta - eta_d`` [m, m, rad], Eq. (4)
    z1_dot: NDArray  #: its time derivative [m/s, m/s, rad/s]
    k: NDArray  #: bound selected by the sign of ``z1``, Eq. (6)
    k_dot: NDArray  #: its time derivative
    E: NDArray  #: normalised error ``z1 / k``, Eq. (7) [-]
    inside: NDArray  #: ``|E_i| < 1`` on every axis, shape ``(...)``
    Hbar1: NDArray  #: bound-rate gain [1/s]
    n: NDArray  #: compensation term of Remark 3 [m/s, m/s, rad/s]
    alpha: NDArray  #: virtual control, Eq. (17) [m/s, m/s, rad/s]
    alpha_dot: NDArray  #: its exact time derivative [m/s^2, m/s^2, rad/s^2]
    z2: NDArray  #: velocity error ``nu - alpha``, Eq. (4)
    Upsilon: NDArray  #: barrier gradient ``dV/dz1``, Eq. (25)
    tau: NDArray  #: control forces and moment [N, N, N m], Eq. (28)


def control_terms(
    method: Method,
    vessel: VesselParams,
    eta: ArrayLike,
    nu: ArrayLike,
    d_hat: ArrayLike,
    ref: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    H1: ArrayLike,
    H2: ArrayLike,
    beta: float = 0.0,
) -> ControlTerms:
    """Evaluate the virtual control, its derivative and the control law.

    The virtual control (Eq. (17); Eq. (39) without ``n`` for the traditional
    barrier) is

        alpha = R^T(psi) (eta_d_dot - H1 z1 - Hbar1 z1 - n)

    and the control law (Eq. (28); Eq. (40) with ``Upsilon_T`` and no observer)

        tau = M alpha_dot + C(nu) nu + D(nu) nu - d_hat - H2 z2 - R^T(psi) Upsilon.

    ``alpha`` depends on the state only through ``eta`` and ``eta_dot = R(psi) nu``
    is known exactly, so ``alpha_dot`` is the exact derivative along the closed
    loop, whatever the disturbance:

        alpha_dot = Rdot^T w + R^T (eta_d_ddot - (H1 + Hbar1) z1_dot - Hbar1_dot z1 - n_dot)

    with ``w = eta_d_dot - (H1 + Hbar1) z1 - n`` and ``z1_dot = R nu - eta_d_dot``.

    Outside the constraint set the paper defines no control; there the barrier
    terms are evaluated as at ``z1 = 0`` (finite, flagged by ``inside = False``),
    so that provisional evaluations by an interconnection stay finite. A
    simulation stops at the crossing (:mod:`ubf_verify.simulation.events`), so such
    values never enter a trajectory.

    Parameters
    ----------
    method : Method
        Controller design.
    vessel : VesselParams
        Model used by the controller (``M``, ``C``, ``D``).
    eta, nu : array_like, shape (..., 3)
        Pose [m, m, rad] and body velocities [m/s, m/s, rad/s].
    d_hat : array_like, shape (..., 3)
        Disturbance estimate [N, N, N m]; zeros without an observer.
    ref, lower, upper : array_like, shape (..., 3, 3)
        Jets of ``eta_d``, ``k_l`` and ``k_u`` (see the module notes).
    H1, H2 : array_like, shape (3,)
        Diagonal gains [1/s] and [N s/m, N s/m, N m s].
    beta : float
        Regularisation under the root of ``Hbar1``.

    Returns
    -------
    ControlTerms
    """
    eta = np.asarray(eta, float)
    nu = np.asarray(nu, float)
    ref = np.asarray(ref, float)
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    H1 = np.asarray(H1, float)
    H2 = np.asarray(H2, float)
    barrier = method.barrier

    psi, r = eta[..., 2], nu[..., 2]
    R = rotation(psi)
    R_dot = rotation_dot(psi, r)

    z1 = eta - ref[..., 0, :]
    z1_dot = np.einsum("...ij,...j->...i", R, nu) - ref[..., 1, :]
    k, P, k_dot, k_ddot = select_bound(
        z1, lower[..., 0, :], upper[..., 0, :],
        (lower[..., 1, :], upper[..., 1, :]),
        (lower[..., 2, :], upper[..., 2, :]),
    )  # fmt: skip
    del P
    E = normalized_error(z1, k)
    # Membership of the case's constraint set, whatever barrier the method uses.
    inside = np.all(np.abs(E) < 1.0, axis=-1)

    if method.use_hbar:
        Hb, Hb_dot = hbar1(lower, upper, beta)
    else:
        Hb = np.zeros_like(z1)
        Hb_dot = np.zeros_like(z1)

    # the array kernel generated from the barrier's definition (outside="zero" convention)
    Upsilon, n, n_dot = law_terms_array_function(barrier.definition, barrier.derive_n)(
        z1, k, k_dot, k_ddot, z1_dot
    )
    gain = H1 + Hb
    w = ref[..., 1, :] - gain * z1 - n
    w_dot = ref[..., 2, :] - gain * z1_dot - Hb_dot * z1 - n_dot
    alpha = np.einsum("...ji,...j->...i", R, w)
    alpha_dot = np.einsum("...ji,...j->...i", R_dot, w) + np.einsum("...ji,...j->...i", R, w_dot)
    z2 = nu - alpha

    tau = (
        alpha_dot @ vessel.M.T
        + vessel.coriolis_damping(nu)
        - np.asarray(d_hat, float)
        - H2 * z2
        - np.einsum("...ji,...j->...i", R, Upsilon)
    )
    return ControlTerms(
        z1=z1, z1_dot=z1_dot, k=k, k_dot=k_dot, E=E, inside=inside, Hbar1=Hb, n=n,
        alpha=alpha, alpha_dot=alpha_dot, z2=z2, Upsilon=Upsilon, tau=tau,
    )  # fmt: skip
