"""The closed loop on scalars: the one production definition every backend integrates.

The loop (vessel Eq. (1), observer Eq. (24), control law Eq. (17)/(28) or (39)-(40),
disturbance ``d(t)``) is one function of the state ``[eta, nu, x2_hat]``
(:mod:`~ubf_verify.simulation.layout`): :func:`closed_loop_rhs`, built from
:func:`loop_terms` and :func:`law_terms`. numba compiles these very functions
(:mod:`.compiled`) for the fused and batch backends and the python-control controller
block; :class:`FusedLoop` runs them on Python floats, for SciPy's integrators
(:mod:`.backends`).

numpy on 3-vectors is dominated by per-call overhead, so the right-hand side
runs on Python floats with the scalar kernels of
:mod:`~ubf_verify.simulation.loop_parts`; :func:`scalar_control_terms` gives the law
of :func:`law_terms` at one instant as the :class:`~ubf_verify.control_law.ControlTerms`
of the numpy law :func:`ubf_verify.control_law.control_terms` (tested equal), and the
four time signals come from one compiled :class:`~ubf_verify.simulation.layout.JetEvaluator`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..case import Case
from ..control_law import ControlTerms, Method, get_method
from .layout import (
    DISTURBANCE,
    LOWER,
    P_BETA,
    P_CD,
    P_D_SCALE,
    P_H1,
    P_H2,
    P_HBAR,
    P_KAPPA1,
    P_M,
    P_MINV,
    P_MISMATCH,
    P_NOISE_K,
    P_OBSERVER,
    P_PLANT_CD,
    P_PLANT_MINV,
    P_TAU_MAX,
    REFERENCE,
    UPPER,
    jet_evaluator,
    loop_parameters,
)
from .loop_parts import (
    axis_bound,
    coriolis_damping,
    generated_axis_terms,
    hbar1_scalar,
    noise_scalar,
    observer_output,
    saturate_scalar,
)

__all__ = [
    "FusedLoop",
    "axis_law",
    "barrier_kernel",
    "closed_loop_rhs",
    "controller_tau",
    "law_terms",
    "loop_terms",
    "measured_state",
    "scalar_control_terms",
]

_REF, _LO, _UP, _D = REFERENCE, LOWER, UPPER, DISTURBANCE


def barrier_kernel(method: Method) -> Callable[..., tuple[float, float, float]]:
    """The scalar barrier kernel ``(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)`` of ``method``.

    Generated from the barrier's definition (:func:`~.loop_parts.generated_axis_terms`).
    """
    return generated_axis_terms(method.barrier)


def axis_law(
    axis_terms, use_hbar, beta, H1, z, zd, ref_d, ref_dd, kl, kld, kldd, ku, kud, kudd
):  # fmt: skip
    """One axis of the virtual control, Eq. (17): ``(k, k_dot, E, Hbar1, n, Upsilon, w, w_dot)``.

    ``w = eta_d_dot - (H1 + Hbar1) z - n`` is the axis's entry of ``R(psi) alpha`` and
    ``w_dot`` its time derivative; ``axis_terms`` is the barrier kernel
    (:func:`barrier_kernel`).
    """
    k = axis_bound(z, kl, ku)
    kd = axis_bound(z, kld, kud)
    kdd = axis_bound(z, kldd, kudd)
    E = z / k if k != math.inf else 0.0
    if use_hbar:
        hb, hb_d = hbar1_scalar(kl, kld, kldd, ku, kud, kudd, beta)
    else:
        hb = 0.0
        hb_d = 0.0
    ups, n, n_dot = axis_terms(z, k, kd, kdd, zd)
    gain = H1 + hb
    w = ref_d - gain * z - n
    wd = ref_dd - gain * zd - hb_d * z - n_dot
    return k, kd, E, hb, n, ups, w, wd


def law_terms(axis_terms, use_hbar, beta, H1, H2, M, eta, nu, d_hat, jet, nterms) -> tuple:
    """Every intermediate of the control law at one instant, as tuples of floats.

    Eqs. (4)-(7), (17), (25), (28) / (39)-(40). ``H1``, ``H2`` hold three gains each,
    ``M`` the inertia matrix row by row (9 floats), ``jet`` the flat jet (at least
    reference and bounds), ``nterms`` ``C(nu) nu + D(nu) nu``. Written on scalars and
    tuples only, so the same code runs on Python floats here and compiled by numba in
    :mod:`.compiled`.

    Returns
    -------
    tuple
        ``(z1, z1_dot, k, k_dot, E, inside, Hbar1, n, alpha, alpha_dot, z2, Upsilon, tau)``.
    """
    psi = eta[2]
    u, v, r = nu[0], nu[1], nu[2]
    c, s = math.cos(psi), math.sin(psi)
    z0, z1, z2 = eta[0] - jet[_REF], eta[1] - jet[_REF + 1], psi - jet[_REF + 2]
    zd0 = c * u - s * v - jet[_REF + 3]  # R(psi) nu - eta_d_dot
    zd1 = s * u + c * v - jet[_REF + 4]
    zd2 = r - jet[_REF + 5]
    a0 = axis_law(
        axis_terms, use_hbar, beta, H1[0], z0, zd0, jet[_REF + 3], jet[_REF + 6],
        jet[_LO], jet[_LO + 3], jet[_LO + 6], jet[_UP], jet[_UP + 3], jet[_UP + 6],
    )  # fmt: skip
    a1 = axis_law(
        axis_terms, use_hbar, beta, H1[1], z1, zd1, jet[_REF + 4], jet[_REF + 7],
        jet[_LO + 1], jet[_LO + 4], jet[_LO + 7], jet[_UP + 1], jet[_UP + 4], jet[_UP + 7],
    )  # fmt: skip
    a2 = axis_law(
        axis_terms, use_hbar, beta, H1[2], z2, zd2, jet[_REF + 5], jet[_REF + 8],
        jet[_LO + 2], jet[_LO + 5], jet[_LO + 8], jet[_UP + 2], jet[_UP + 5], jet[_UP + 8],
    )  # fmt: skip
    w0, w1, w2 = a0[6], a1[6], a2[6]
    wd0, wd1, wd2 = a0[7], a1[7], a2[7]
    alpha = (c * w0 + s * w1, -s * w0 + c * w1, w2)
    alpha_dot = (
        r * (-s * w0 + c * w1) + c * wd0 + s * wd1,
        r * (-c * w0 - s * w1) - s * wd0 + c * wd1,
        wd2,
    )
    e2 = (u - alpha[0], v - alpha[1], r - alpha[2])
    U0, U1, U2 = a0[5], a1[5], a2[5]
    RtU = (c * U0 + s * U1, -s * U0 + c * U1, U2)
    tau = (
        M[0] * alpha_dot[0] + M[1] * alpha_dot[1] + M[2] * alpha_dot[2]
        + nterms[0] - d_hat[0] - H2[0] * e2[0] - RtU[0],
        M[3] * alpha_dot[0] + M[4] * alpha_dot[1] + M[5] * alpha_dot[2]
        + nterms[1] - d_hat[1] - H2[1] * e2[1] - RtU[1],
        M[6] * alpha_dot[0] + M[7] * alpha_dot[1] + M[8] * alpha_dot[2]
        + nterms[2] - d_hat[2] - H2[2] * e2[2] - RtU[2],
    )  # fmt: skip
    inside = abs(a0[2]) < 1.0 and abs(a1[2]) < 1.0 and abs(a2[2]) < 1.0
    return (
        (z0, z1, z2), (zd0, zd1, zd2), (a0[0], a1[0], a2[0]), (a0[1], a1[1], a2[1]),
        (a0[2], a1[2], a2[2]), inside, (a0[3], a1[3], a2[3]), (a0[4], a1[4], a2[4]),
        alpha, alpha_dot, e2, (U0, U1, U2), tau,
    )  # fmt: skip


def controller_tau(axis_terms, jet, u, p, out) -> None:
    """``tau`` of the law (28) / (40) into ``out`` for the controller inputs ``u``.

    ``u = [eta, nu, d_hat]`` (``d_hat`` only with the observer flag of ``p``): the
    inputs of the python-control controller block (:mod:`.systems`).
    """
    nt = coriolis_damping(p[P_CD : P_CD + 18], u[3], u[4], u[5])
    if p[P_OBSERVER] != 0.0:
        d_hat = (u[6], u[7], u[8])
    else:
        d_hat = (0.0, 0.0, 0.0)
    tau = law_terms(
        axis_terms, p[P_HBAR] != 0.0, p[P_BETA], p[P_H1 : P_H1 + 3], p[P_H2 : P_H2 + 3],
        p[P_M : P_M + 9], (u[0], u[1], u[2]), (u[3], u[4], u[5]), d_hat, jet, nt,
    )[12]  # fmt: skip
    out[0] = tau[0]
    out[1] = tau[1]
    out[2] = tau[2]


def measured_state(t, x, p) -> tuple:
    """``(eta_m, nu_m)``: the pose and velocities the controller and observer see.

    ``x[0:6]`` plus the measurement noise of ``p`` at ``t`` (:func:`~.loop_parts.noise_scalar`);
    exactly ``x[0:6]`` without noise.
    """
    if p[P_NOISE_K] > 0.0:
        eta_m = (x[0] + noise_scalar(p, t, 0), x[1] + noise_scalar(p, t, 1),
                 x[2] + noise_scalar(p, t, 2))  # fmt: skip
        nu_m = (x[3] + noise_scalar(p, t, 3), x[4] + noise_scalar(p, t, 4),
                x[5] + noise_scalar(p, t, 5))  # fmt: skip
    else:
        eta_m = (x[0], x[1], x[2])
        nu_m = (x[3], x[4], x[5])
    return eta_m, nu_m


def loop_terms(axis_terms, jet, t, x, p) -> tuple:
    """The controller's side of one closed loop at ``(t, x)``.

    The law (28) / (40) on the measured state (:func:`measured_state`) with the
    controller's model and the observer's ``d_hat`` (Eq. (24), on the measured
    ``nu``), then the actuator's saturation.

    Returns
    -------
    tuple
        ``(terms, tau, d_hat, nterms)``: :func:`law_terms` of the measured state, the
        applied ``tau`` (saturated), ``d_hat``, and the controller model's
        ``C(nu_m) nu_m + D(nu_m) nu_m``.
    """
    eta_m, nu_m = measured_state(t, x, p)
    nt = coriolis_damping(p[P_CD : P_CD + 18], nu_m[0], nu_m[1], nu_m[2])
    if p[P_OBSERVER] != 0.0:  # Eq. (24), per axis
        k1 = p[P_KAPPA1]
        d_hat = (observer_output(k1, nu_m[0], x[6]), observer_output(k1, nu_m[1], x[7]),
                 observer_output(k1, nu_m[2], x[8]))  # fmt: skip
    else:
        d_hat = (0.0, 0.0, 0.0)
    terms = law_terms(
        axis_terms, p[P_HBAR] != 0.0, p[P_BETA], p[P_H1 : P_H1 + 3], p[P_H2 : P_H2 + 3],
        p[P_M : P_M + 9], eta_m, nu_m, d_hat, jet, nt,
    )  # fmt: skip
    cmd = terms[12]
    tau = (
        saturate_scalar(cmd[0], p[P_TAU_MAX]),
        saturate_scalar(cmd[1], p[P_TAU_MAX + 1]),
        saturate_scalar(cmd[2], p[P_TAU_MAX + 2]),
    )
    return terms, tau, d_hat, nt


def closed_loop_rhs(axis_terms, jet, t, x, p, out) -> None:
    """``dx/dt`` of one closed loop into ``out``: Eq. (1), the observer (24) and the law.

    ``x = [eta, nu, x2_hat]`` (:mod:`~ubf_verify.simulation.layout`; 6 entries without
    the observer), ``p`` the loop's parameter vector (:func:`~.layout.loop_parameters`),
    ``jet`` the flat jet at time ``t`` [s]. The vessel integrates the plant (the
    controller's model unless the case has a ``plant``) with the applied ``tau``; the
    observer integrates the controller's model with the same ``tau``
    (:func:`loop_terms`). On scalars and sequences only: Python floats in
    :class:`FusedLoop`, numba in :mod:`.compiled`.
    """
    u, v, r = x[3], x[4], x[5]
    terms, tau, d_hat, nt = loop_terms(axis_terms, jet, t, x, p)
    if p[P_MISMATCH] != 0.0:
        nt_plant = coriolis_damping(p[P_PLANT_CD : P_PLANT_CD + 18], u, v, r)
    elif p[P_NOISE_K] > 0.0:
        nt_plant = coriolis_damping(p[P_CD : P_CD + 18], u, v, r)
    else:
        nt_plant = nt  # the model, at the true velocity
    c, s = math.cos(x[2]), math.sin(x[2])
    Mi = p[P_PLANT_MINV : P_PLANT_MINV + 9]
    ds = p[P_D_SCALE]
    f0 = tau[0] + ds * jet[_D] - nt_plant[0]
    f1 = tau[1] + ds * jet[_D + 1] - nt_plant[1]
    f2 = tau[2] + ds * jet[_D + 2] - nt_plant[2]
    out[0] = c * u - s * v
    out[1] = s * u + c * v
    out[2] = r
    out[3] = Mi[0] * f0 + Mi[1] * f1 + Mi[2] * f2
    out[4] = Mi[3] * f0 + Mi[4] * f1 + Mi[5] * f2
    out[5] = Mi[6] * f0 + Mi[7] * f1 + Mi[8] * f2
    if p[P_OBSERVER] != 0.0:
        Mo = p[P_MINV : P_MINV + 9]
        h0 = tau[0] + d_hat[0] - nt[0]
        h1 = tau[1] + d_hat[1] - nt[1]
        h2 = tau[2] + d_hat[2] - nt[2]
        out[6] = Mo[0] * h0 + Mo[1] * h1 + Mo[2] * h2
        out[7] = Mo[3] * h0 + Mo[4] * h1 + Mo[5] * h2
        out[8] = Mo[6] * h0 + Mo[7] * h1 + Mo[8] * h2


def scalar_control_terms(
    method: str | Method,
    p: ArrayLike,
    jet: ArrayLike,
    eta: ArrayLike,
    nu: ArrayLike,
    d_hat: ArrayLike,
) -> ControlTerms:
    """The production law :func:`law_terms` at one instant, as a :class:`ControlTerms`.

    Evaluated on Python floats with the loop's own inputs, as :func:`loop_terms` feeds it:
    the gains, the ``Hbar1`` switch and the controller's model from the parameter vector,
    reference and bounds from the flat jet. The tests check it against the independent
    numpy law :func:`ubf_verify.control_law.control_terms`.

    Parameters
    ----------
    method : str or Method
        Controller design (its barrier kernel, :func:`barrier_kernel`).
    p : array_like, shape (P_SIZE,)
        The loop's parameter vector (:func:`~.layout.loop_parameters`): ``H1`` [1/s],
        ``H2`` [N s/m, N s/m, N m s], ``beta`` [1/s^2], the ``Hbar1`` switch, ``M`` and the
        coefficients of ``C(nu) nu + D(nu) nu`` of the controller's model.
    jet : array_like, shape (LAW_JET_SIZE,) or (JET_SIZE,)
        The flat jet (:mod:`.layout`): ``eta_d``, ``k_l`` and ``k_u`` with their first two
        time derivatives [m, m, rad; per s, per s^2].
    eta, nu : array_like, shape (3,)
        Pose [m, m, rad] and body velocities [m/s, m/s, rad/s] the law sees.
    d_hat : array_like, shape (3,)
        Disturbance estimate [N, N, N m]; zeros without an observer.

    Returns
    -------
    ControlTerms
        Arrays of shape (3,) (``inside`` a bool).
    """
    method = get_method(method)
    p = np.asarray(p, float).tolist()
    nu_t = tuple(np.asarray(nu, float).tolist())
    nt = coriolis_damping(p[P_CD : P_CD + 18], *nu_t)
    out = law_terms(
        barrier_kernel(method), p[P_HBAR] != 0.0, p[P_BETA], p[P_H1 : P_H1 + 3],
        p[P_H2 : P_H2 + 3], p[P_M : P_M + 9], tuple(np.asarray(eta, float).tolist()), nu_t,
        tuple(np.asarray(d_hat, float).tolist()), np.asarray(jet, float).tolist(), nt,
    )  # fmt: skip
    arrays = [np.array(v, dtype=float) if i != 5 else bool(v) for i, v in enumerate(out)]
    z1, z1d, k, kd, E, inside, Hb, n, alpha, alpha_dot, z2, Up, tau = arrays
    return ControlTerms(
        z1=z1, z1_dot=z1d, k=k, k_dot=kd, E=E, inside=np.bool_(inside), Hbar1=Hb, n=n,
        alpha=alpha, alpha_dot=alpha_dot, z2=z2, Upsilon=Up, tau=tau,
    )  # fmt: skip


class FusedLoop:
    """The closed loop of one case as one right-hand side on Python floats.

    State ``x = [eta (3), nu (3), x2_hat (3)]`` (``x2_hat`` only with the
    observer): Eq. (1) for the vessel, Eq. (24) for the observer, the control law
    of the controller, and the case's disturbance.

    Parameters
    ----------
    case : Case
        Reference, bounds, disturbance, gains and vessel.
    method : str or Method
        Controller design.
    observer : bool
        Whether the observer of Eq. (24) is in the loop.

    Attributes
    ----------
    n_rhs : int
        Number of right-hand-side evaluations so far.
    """

    def __init__(self, case: Case, method: str | Method, observer: bool) -> None:
        method = get_method(method)
        self.case = case
        self.observer = bool(observer)
        self.p = tuple(loop_parameters(case, method.use_hbar, self.observer).tolist())
        self.axis_terms = barrier_kernel(method)
        self.jets = jet_evaluator(case)
        self.n_rhs = 0

    def rhs(self, t: float, x: NDArray[np.float64]) -> list[float]:
        """``dx/dt`` at time ``t`` [s]."""
        self.n_rhs += 1
        out = [0.0] * x.size
        closed_loop_rhs(self.axis_terms, self.jets(t), t, x.tolist(), self.p, out)
        return out
