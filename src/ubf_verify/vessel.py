"""Three-degree-of-freedom surface vessel model, Eq. (1)-(3).

Model
-----
States   ``eta = [x, y, psi]`` [m, m, rad], ``nu = [u, v, r]`` [m/s, m/s, rad/s]
Inputs   ``tau = [tau_u, tau_v, tau_r]`` [N, N, N m], ``d`` (same units)
Outputs  ``eta``, ``nu``
Dynamics ``eta_dot = R(psi) nu``,  ``M nu_dot + C(nu) nu + D(nu) nu = tau + d``

A vessel is its set of hydrodynamic coefficients (:class:`VesselParams`); ``M``,
``C(nu)`` and ``D(nu)`` are derived from them (Skjetne, Fossen and Kokotovic 2004,
CyberShip II), never pasted. All kernels broadcast over a leading batch axis:
``nu`` of shape ``(..., 3)`` gives matrices of shape ``(..., 3, 3)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import UserInputError
from .kinematics import rotation

__all__ = ["VesselParams", "cybership2", "VESSEL_PRESETS", "coriolis_damping", "vessel_rhs"]


def _velocities(nu: ArrayLike) -> tuple[NDArray, NDArray, NDArray, NDArray[np.float64]]:
    """``u, v, r`` of body velocities ``nu`` (..., 3) [m/s, m/s, rad/s] and a zero matrix of
    shape (..., 3, 3) for the matrix built from them."""
    nu = np.asarray(nu, dtype=float)
    return nu[..., 0], nu[..., 1], nu[..., 2], np.zeros(nu.shape[:-1] + (3, 3))


@dataclass(frozen=True)
class VesselParams:
    """Hydrodynamic coefficients of a 3-DOF surface vessel (SI units).

    Names follow SNAME notation: ``X_uu`` is ``X_|u|u``, ``Y_rv`` is ``Y_|r|v``
    and so on. Added-mass derivatives are negative, damping derivatives mostly
    negative.

    Attributes
    ----------
    m : float
        Mass [kg].
    Iz : float
        Moment of inertia about the vertical axis [kg m^2].
    xg : float
        Longitudinal position of the centre of gravity [m].
    X_udot, Y_vdot, Y_rdot, N_vdot, N_rdot : float
        Added-mass derivatives [kg, kg m, kg m^2].
    X_u, X_uu, X_uuu : float
        Surge damping: linear [kg/s], quadratic [kg/m], cubic [kg s/m^2].
    Y_v, Y_vv, Y_rv, Y_r, Y_vr, Y_rr : float
        Sway damping derivatives.
    N_v, N_vv, N_rv, N_r, N_vr, N_rr : float
        Yaw damping derivatives.
    """

    m: float
    Iz: float
    xg: float
    X_udot: float
    Y_vdot: float
    Y_rdot: float
    N_vdot: float
    N_rdot: float
    X_u: float
    X_uu: float
    X_uuu: float
    Y_v: float
    Y_vv: float
    Y_rv: float
    Y_r: float
    Y_vr: float
    Y_rr: float
    N_v: float
    N_vv: float
    N_rv: float
    N_r: float
    N_vr: float
    N_rr: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not np.isfinite(value):
                raise UserInputError(
                    f"vessel coefficient {f.name} must be a finite number, got {value!r}"
                )
        if self.m <= 0 or self.Iz <= 0:
            raise UserInputError(
                f"vessel mass and inertia must be positive, got m={self.m}, Iz={self.Iz}"
            )
        eig = np.linalg.eigvalsh(0.5 * (self.M + self.M.T))
        if eig.min() <= 0:
            raise UserInputError(
                f"vessel inertia matrix M is not positive definite (eigenvalues {eig}); "
                "check the added-mass derivatives"
            )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the coefficients, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_dict(self) -> dict[str, float]:
        """Coefficients as a plain dictionary (for reports and case files)."""
        return dataclasses.asdict(self)

    @cached_property
    def M(self) -> NDArray[np.float64]:
        """Rigid-body plus added-mass inertia matrix [kg, kg m, kg m^2], Eq. (1)."""
        m, xg = self.m, self.xg
        return np.array(
            [
                [m - self.X_udot, 0.0, 0.0],
                [0.0, m - self.Y_vdot, m * xg - self.Y_rdot],
                [0.0, m * xg - self.N_vdot, self.Iz - self.N_rdot],
            ]
        )

    @cached_property
    def M_inv(self) -> NDArray[np.float64]:
        """Inverse of :attr:`M`."""
        return np.linalg.inv(self.M)

    def C(self, nu: ArrayLike) -> NDArray[np.float64]:
        """Coriolis and centripetal matrix ``C(nu)``, skew-symmetric, Eq. (1).

        Parameters
        ----------
        nu : array_like, shape (..., 3)
            Body velocities ``[u, v, r]`` [m/s, m/s, rad/s].

        Returns
        -------
        ndarray, shape (..., 3, 3)
            ``c13 = -m22 v - m23 r``, ``c23 = m11 u``, ``c31 = -c13``, ``c32 = -c23``.
        """
        u, v, r, C = _velocities(nu)
        M = self.M
        c13 = -M[1, 1] * v - M[1, 2] * r
        c23 = M[0, 0] * u
        C[..., 0, 2] = c13
        C[..., 1, 2] = c23
        C[..., 2, 0] = -c13
        C[..., 2, 1] = -c23
        return C

    def D(self, nu: ArrayLike) -> NDArray[np.float64]:
        """Nonlinear damping matrix ``D(nu)``, Eq. (1).

        Parameters as :meth:`C`.

        Returns
        -------
        ndarray, shape (..., 3, 3)
            Damping [kg/s, kg m/s, kg m^2/s]; ``d12 = d13 = d21 = d31 = 0``.
        """
        u, v, r, D = _velocities(nu)
        au, av, ar = np.abs(u), np.abs(v), np.abs(r)
        D[..., 0, 0] = -self.X_u - self.X_uu * au - self.X_uuu * u * u
        D[..., 1, 1] = -self.Y_v - self.Y_vv * av - self.Y_rv * ar
        D[..., 1, 2] = -self.Y_r - self.Y_vr * av - self.Y_rr * ar
        D[..., 2, 1] = -self.N_v - self.N_vv * av - self.N_rv * ar
        D[..., 2, 2] = -self.N_r - self.N_vr * av - self.N_rr * ar
        return D

    @cached_property
    def cd_coefficients(self) -> tuple[float, ...]:
        """The 18 numbers :func:`coriolis_damping` needs: ``m11, m22, m23`` and the damping.

        Order: ``M[0,0], M[1,1], M[1,2], X_u, X_uu, X_uuu, Y_v, Y_vv, Y_rv, Y_r, Y_vr,
        Y_rr, N_v, N_vv, N_rv, N_r, N_vr, N_rr``.
        """
        M = self.M
        return (
            float(M[0, 0]), float(M[1, 1]), float(M[1, 2]),
            self.X_u, self.X_uu, self.X_uuu,
            self.Y_v, self.Y_vv, self.Y_rv, self.Y_r, self.Y_vr, self.Y_rr,
            self.N_v, self.N_vv, self.N_rv, self.N_r, self.N_vr, self.N_rr,
        )  # fmt: skip

    def coriolis_damping(self, nu: ArrayLike) -> NDArray[np.float64]:
        """``C(nu) nu + D(nu) nu`` [N, N, N m], shape ``(..., 3)`` (:func:`coriolis_damping`)."""
        nu = np.asarray(nu, dtype=float)
        if nu.ndim == 1:  # one instant (the python-control blocks): floats beat 0-d arrays
            return np.array(coriolis_damping(self.cd_coefficients, *nu.tolist()))
        return np.stack(
            coriolis_damping(self.cd_coefficients, nu[..., 0], nu[..., 1], nu[..., 2]), axis=-1
        )


def coriolis_damping(coefficients: Sequence, u, v, r) -> tuple:
    """``C(nu) nu + D(nu) nu`` of Eq. (1), component by component [N, N, N m].

    The one definition of this vector: :meth:`VesselParams.coriolis_damping` (numpy, any
    batch shape), the fused single-run right-hand side (Python floats) and the
    batched ensemble (arrays of shape (N,), with per-member coefficients as
    arrays of shape (N,)) all call it. It is written with ``+``, ``*`` and
    ``abs`` only, so the same code runs on floats and on broadcasting arrays;
    it equals ``(C(nu) + D(nu)) nu`` of :meth:`VesselParams.C` and
    :meth:`VesselParams.D` (tested to rounding).

    Parameters
    ----------
    coefficients : sequence of 18 floats or arrays
        :attr:`VesselParams.cd_coefficients`.
    u, v, r : float or ndarray
        Body velocities [m/s, m/s, rad/s].

    Returns
    -------
    tuple of three floats or ndarrays
        Surge, sway force [N] and yaw moment [N m].
    """
    m11, m22, m23, Xu, Xuu, Xuuu, Yv, Yvv, Yrv, Yr, Yvr, Yrr, Nv, Nvv, Nrv, Nr, Nvr, Nrr = (
        coefficients
    )
    au, av, ar = abs(u), abs(v), abs(r)
    c13 = -m22 * v - m23 * r
    c23 = m11 * u
    d11 = -Xu - Xuu * au - Xuuu * u * u
    d22 = -Yv - Yvv * av - Yrv * ar
    d23 = -Yr - Yvr * av - Yrr * ar
    d32 = -Nv - Nvv * av - Nrv * ar
    d33 = -Nr - Nvr * av - Nrr * ar
    return (
        c13 * r + d11 * u,
        c23 * r + d22 * v + d23 * r,
        -c13 * u - c23 * v + d32 * v + d33 * r,
    )


#: CyberShip II, a 1:70 scale supply ship (Skjetne, Fossen, Kokotovic 2004).
cybership2 = VesselParams(
    m=23.8, Iz=1.76, xg=0.046,
    X_udot=-2.0, Y_vdot=-10.0, Y_rdot=0.0, N_vdot=0.0, N_rdot=-1.0,
    X_u=-0.72253, X_uu=-1.32742, X_uuu=-5.86643,
    Y_v=-0.88965, Y_vv=-36.47287, Y_rv=-0.805, Y_r=-7.25, Y_vr=-0.845, Y_rr=-3.45,
    N_v=0.0313, N_vv=3.95645, N_rv=0.13, N_r=-1.9, N_vr=0.08, N_rr=-0.75,
)  # fmt: skip

#: Named vessel presets a case file may refer to with ``[vessel] preset = "..."``.
VESSEL_PRESETS: dict[str, VesselParams] = {"cybership2": cybership2}


def vessel_rhs(
    vessel: VesselParams, eta: ArrayLike, nu: ArrayLike, tau: ArrayLike, d: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Right-hand side of Eq. (1), broadcasting over a leading batch axis.

    Parameters
    ----------
    vessel : VesselParams
        The vessel.
    eta : array_like, shape (..., 3)
        Pose [m, m, rad].
    nu : array_like, shape (..., 3)
        Body velocities [m/s, m/s, rad/s].
    tau, d : array_like, shape (..., 3)
        Control and disturbance forces and moment [N, N, N m].

    Returns
    -------
    eta_dot, nu_dot : ndarray, shape (..., 3)
        ``R(psi) nu`` [m/s, m/s, rad/s] and ``M^-1 (tau + d - C nu - D nu)``
        [m/s^2, m/s^2, rad/s^2].
    """
    eta = np.asarray(eta, float)
    nu = np.asarray(nu, float)
    eta_dot = np.einsum("...ij,...j->...i", rotation(eta[..., 2]), nu)
    rhs = np.asarray(tau, float) + np.asarray(d, float) - vessel.coriolis_damping(nu)
    nu_dot = rhs @ vessel.M_inv.T
    return eta_dot, nu_dot
