"""Planar rigid-body kinematics of a surface vessel, Eq. (1)-(2).

The rotation ``R(psi)`` maps body-fixed velocities ``nu = [u, v, r]`` to the
earth-fixed rates ``eta_dot = R(psi) nu`` with ``eta = [x, y, psi]``.
Every function broadcasts over leading batch axes: ``psi`` of shape ``(...)``
gives matrices of shape ``(..., 3, 3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["rotation", "rotation_dot", "wrap_angle"]


def rotation(psi: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``R(psi)`` about the vertical axis, Eq. (2).

    Parameters
    ----------
    psi : array_like
        Heading [rad], any shape ``(...)``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``[[cos, -sin, 0], [sin, cos, 0], [0, 0, 1]]``; its inverse is its transpose.
    """
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros(psi.shape + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def rotation_dot(psi: ArrayLike, r: ArrayLike) -> NDArray[np.float64]:
    """Time derivative ``dR/dt = r R(psi) S`` with ``S`` the unit skew matrix.

    Parameters
    ----------
    psi : array_like
        Heading [rad].
    r : array_like
        Yaw rate ``psi_dot`` [rad/s], broadcast against ``psi``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``r [[-sin, -cos, 0], [cos, -sin, 0], [0, 0, 0]]`` [1/s].
    """
    psi, r = np.broadcast_arrays(np.asarray(psi, float), np.asarray(r, float))
    c, s = np.cos(psi), np.sin(psi)
    Rd = np.zeros(psi.shape + (3, 3))
    Rd[..., 0, 0] = -s * r
    Rd[..., 0, 1] = -c * r
    Rd[..., 1, 0] = c * r
    Rd[..., 1, 1] = -s * r
    return Rd


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap an angle to ``[-pi, pi)`` [rad] (for display; errors are never wrapped)."""
    return (np.asarray(angle, float) + np.pi) % (2.0 * np.pi) - np.pi
