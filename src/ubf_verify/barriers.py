"""Barrier functions of the position error, each generated from its one definition.

Each axis ``i`` has a position error ``z = z1_i`` [m or rad] and a bound ``k`` selected by the
sign of ``z`` (Eqs. (5)-(6)): ``k = k_u`` if ``z > 0`` and ``k = k_l`` if ``z <= 0``; ``k`` is a
positive float or ``np.inf`` (no bound). The normalized error is ``E = z / k`` (Eq. (7)),
``E = 0`` where ``k = inf``; the constraint set is ``|E| < 1`` (Remark 1).

A :class:`Barrier` (defined in :mod:`ubf_verify.methods.barrier`, presented here) is a
:class:`~ubf_verify.methods.definition.BarrierDefinition` (one expression ``V(E, k)``) with the
accurate numpy kernels generated from it (:class:`~ubf_verify.kernels.vector.VectorKernels`).
The built-in barriers are definitions of exactly the kind a user writes, shipped as method
files (:mod:`ubf_verify.methods`):

``universal`` (Eq. (8))
    ``V = (k^2 / 2) log(1 / (1 - E^2))``; ``V -> z^2 / 2`` as ``k -> inf`` (Remark 2).
``traditional`` (He, Yin and Sun 2017; Remark 2 and Eq. (40))
    ``V = log(1 / (1 - E^2)) / 2``; it degenerates to ``0`` at ``k = inf`` (Remark 2).
``quadratic``
    ``V = z^2 / 2``, no constraint.
``tangent``
    ``V = (k^2 / pi) tan(pi E^2 / 2)``, a tangent-type barrier.

Every method is a pure numpy kernel: its arguments broadcast together and the result has the
broadcast shape (a numpy scalar for scalar arguments).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .methods import barrier as _barrier
from .methods.barrier import *  # noqa: F403 (the registry, presented as methods.barrier has it)
from .methods.barrier import BARRIERS, Barrier, as_float, builtin_barrier, scalar_out

__all__ = [*_barrier.__all__, "normalized_error", "select_bound"]

FloatArray = NDArray[np.float64]


def normalized_error(z: ArrayLike, k: ArrayLike) -> FloatArray:
    """Normalized error ``E = z / k``, Eq. (7), with ``E = 0`` where ``k = inf``.

    Parameters
    ----------
    z : array_like
        Position error ``z1_i`` [m or rad].
    k : array_like
        Selected bound (Eq. (6)) [same unit], positive or ``inf``.

    Returns
    -------
    ndarray
        ``E`` [-].
    """
    z = as_float(z, "z")
    k = as_float(k, "k")
    with np.errstate(invalid="ignore"):
        E = np.where(np.isinf(k), 0.0, z / k)
    return scalar_out(np.asarray(E, dtype=np.float64))


def select_bound(
    z: ArrayLike,
    k_lower: ArrayLike,
    k_upper: ArrayLike,
    *more_pairs: tuple[ArrayLike, ArrayLike],
) -> tuple[FloatArray, ...]:
    """Select the active bound by the sign of ``z``, Eqs. (5)-(6).

    ``P = 1`` where ``z > 0`` and ``P = 0`` where ``z <= 0``; ``k = (1 - P) k_l + P k_u``.

    Parameters
    ----------
    z : array_like
        Position error ``z1_i`` [m or rad].
    k_lower, k_upper : array_like
        Magnitudes of the lower and upper bounds ``k_l,i``, ``k_u,i`` [same unit].
    *more_pairs : tuple of array_like
        Further ``(lower, upper)`` pairs selected with the same ``P``, typically the time
        derivatives ``(k_l_dot, k_u_dot)`` and ``(k_l_ddot, k_u_ddot)``.

    Returns
    -------
    tuple of ndarray
        ``(k, P, *selected)``, all of the broadcast shape; e.g.
        ``k, P, k_dot, k_ddot = select_bound(z, kl, ku, (kl_dot, ku_dot), (kl_ddot, ku_ddot))``.
    """
    z = as_float(z, "z")
    upper = z > 0.0
    k = np.where(upper, np.asarray(k_upper, float), np.asarray(k_lower, float))
    P = upper.astype(np.float64)
    selected = [
        np.where(upper, np.asarray(hi, float), np.asarray(lo, float)) for lo, hi in more_pairs
    ]
    shape = np.broadcast_shapes(k.shape, *(s.shape for s in selected))
    P = np.broadcast_to(P, shape).copy()
    return tuple(scalar_out(np.broadcast_to(x, shape).copy()) for x in (k, P, *selected))


def __getattr__(name: str) -> Barrier:
    # ``barriers.universal`` etc.: built lazily (deriving a barrier takes about a second)
    if name in BARRIERS:
        return builtin_barrier(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
