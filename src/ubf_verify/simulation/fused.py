"""Fused backend: one closed loop as one right-hand side on Python floats.

The reference backend (:mod:`~ubf_verify.simulation.reference`) integrates the
python-control interconnection; this one integrates the same closed loop
(vessel Eq. (1), observer Eq. (24), control law Eq. (17)/(28) or (39)-(40),
disturbance ``d(t)``) as one function of the state ``[eta, nu, x2_hat]``
(:mod:`~ubf_verify.simulation.layout`) with :func:`scipy.integrate.solve_ivp`,
the same solver settings and the same crossing event
(:class:`~ubf_verify.simulation.events.MarginEvent`), which gives the crossing
time and axis directly.

numpy on 3-vectors is dominated by per-call overhead, so the right-hand side
runs on Python floats with the scalar kernels of
:mod:`~ubf_verify.simulation.kernels`; :func:`scalar_control_terms` is the
control law of :func:`ubf_verify.control_law.control_terms` at one instant
(tested equal), and the four time signals come from one compiled
:class:`~ubf_verify.simulation.layout.JetEvaluator`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate
from numpy.typing import ArrayLike, NDArray

from ..case import Case
from ..control_law import ControlTerms, Method, get_method
from ..vessel import VesselParams
from .events import MarginEvent, crossing_axis, step_guard
from .kernels import (
    coriolis_damping,
    generated_axis_terms,
    hbar1_scalar,
)
from .layout import DISTURBANCE, LOWER, REFERENCE, UPPER, initial_state, jet_evaluator
from .settings import SimulationSettings
from .trajectory import Trajectory, build_trajectory

__all__ = ["FusedLoop", "run", "scalar_control_terms"]

_REF, _LO, _UP, _D = REFERENCE, LOWER, UPPER, DISTURBANCE


@dataclass(frozen=True)
class _Law:
    """Constants of the control law for one vessel, gains and controller, as floats.

    ``barrier_terms`` is the scalar kernel generated from the controller's barrier
    (:func:`~ubf_verify.simulation.kernels.generated_axis_terms`).
    """

    barrier_terms: Callable[..., tuple[float, float, float]]
    use_hbar: bool
    H1: tuple[float, float, float]
    H2: tuple[float, float, float]
    beta: float
    M: tuple[tuple[float, float, float], ...]
    cd: tuple[float, ...]

    @classmethod
    def build(cls, method: Method, vessel: VesselParams, H1, H2, beta: float) -> _Law:
        return cls(
            barrier_terms=generated_axis_terms(method.barrier),
            use_hbar=method.use_hbar,
            H1=tuple(float(h) for h in np.asarray(H1, float)),
            H2=tuple(float(h) for h in np.asarray(H2, float)),
            beta=float(beta),
            M=tuple(tuple(float(x) for x in row) for row in vessel.M),
            cd=tuple(float(x) for x in vessel.cd_coefficients),
        )


def _law_terms(law: _Law, eta, nu, d_hat, jet: Sequence[float], nterms) -> tuple:
    """Every intermediate of the control law at one instant, as tuples of floats.

    ``jet`` holds at least the reference and bound entries of the flat jet;
    ``nterms`` is ``C(nu) nu + D(nu) nu``.
    """
    x, y, psi = eta
    u, v, r = nu
    c, s = math.cos(psi), math.sin(psi)
    rd = (c * u - s * v, s * u + c * v, r)  # R(psi) nu
    H1, H2 = law.H1, law.H2
    barrier_terms, use_hbar, beta = law.barrier_terms, law.use_hbar, law.beta
    z1 = [0.0] * 3
    z1d = [0.0] * 3
    kk = [0.0] * 3
    kkd = [0.0] * 3
    EE = [0.0] * 3
    Hb = [0.0] * 3
    nn = [0.0] * 3
    Up = [0.0] * 3
    w = [0.0] * 3
    wd = [0.0] * 3
    for i in range(3):
        z = eta[i] - jet[_REF + i]
        zd = rd[i] - jet[_REF + 3 + i]
        kl, kld, kldd = jet[_LO + i], jet[_LO + 3 + i], jet[_LO + 6 + i]
        ku, kud, kudd = jet[_UP + i], jet[_UP + 3 + i], jet[_UP + 6 + i]
        if z > 0.0:  # Eq. (6), as kernels.select_bound_scalar
            k, kd, kdd = ku, kud, kudd
        else:
            k, kd, kdd = kl, kld, kldd
        E = z / k if k != math.inf else 0.0
        if use_hbar:
            hb, hb_d = hbar1_scalar(kl, kld, kldd, ku, kud, kudd, beta)
        else:
            hb = hb_d = 0.0
        ups, n, n_dot = barrier_terms(z, k, kd, kdd, zd)
        gain = H1[i] + hb
        w[i] = jet[_REF + 3 + i] - gain * z - n
        wd[i] = jet[_REF + 6 + i] - gain * zd - hb_d * z - n_dot
        z1[i], z1d[i], kk[i], kkd[i], EE[i], Hb[i], nn[i], Up[i] = z, zd, k, kd, E, hb, n, ups
    alpha = (c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2])
    alpha_dot = (
        r * (-s * w[0] + c * w[1]) + c * wd[0] + s * wd[1],
        r * (-c * w[0] - s * w[1]) - s * wd[0] + c * wd[1],
        wd[2],
    )
    z2 = (u - alpha[0], v - alpha[1], r - alpha[2])
    RtU = (c * Up[0] + s * Up[1], -s * Up[0] + c * Up[1], Up[2])
    M = law.M
    tau = tuple(
        M[i][0] * alpha_dot[0] + M[i][1] * alpha_dot[1] + M[i][2] * alpha_dot[2]
        + nterms[i] - d_hat[i] - H2[i] * z2[i] - RtU[i]
        for i in range(3)
    )  # fmt: skip
    inside = abs(EE[0]) < 1.0 and abs(EE[1]) < 1.0 and abs(EE[2]) < 1.0
    return (z1, z1d, kk, kkd, EE, inside, Hb, nn, alpha, alpha_dot, z2, Up, tau)


def scalar_control_terms(
    method: str | Method,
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
    """:func:`ubf_verify.control_law.control_terms` at one instant, on Python floats.

    The same mathematics (Eqs. (4)-(7), (17), (25), (28), (39)-(40), Remark 3)
    evaluated per axis without array overhead, with the scalar kernels of
    :mod:`~ubf_verify.simulation.kernels`. Used by the right-hand side of
    :class:`FusedLoop`; the tests check it against ``control_terms``.

    Parameters
    ----------
    method, vessel, eta, nu, d_hat, ref, lower, upper, H1, H2, beta
        As for :func:`~ubf_verify.control_law.control_terms`, unbatched:
        ``eta``, ``nu``, ``d_hat`` of shape (3,), jets of shape (3, 3).

    Returns
    -------
    ControlTerms
        Arrays of shape (3,) (``inside`` a bool).
    """
    law = _Law.build(get_method(method), vessel, H1, H2, beta)
    jet = np.concatenate([np.asarray(a, float).ravel() for a in (ref, lower, upper)]).tolist()
    eta_t = tuple(np.asarray(eta, float).tolist())
    nu_t = tuple(np.asarray(nu, float).tolist())
    nt = coriolis_damping(law.cd, *nu_t)
    out = _law_terms(law, eta_t, nu_t, tuple(np.asarray(d_hat, float).tolist()), jet, nt)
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
        g = case.gains
        self.case = case
        self.observer = bool(observer)
        self.law = _Law.build(get_method(method), case.vessel, g.H1, g.H2, g.beta)
        self.kappa1 = float(g.kappa1)
        self.M_inv = tuple(tuple(float(x) for x in row) for row in case.vessel.M_inv)
        self.jets = jet_evaluator(case)
        self.n_rhs = 0

    def rhs(self, t: float, x: NDArray[np.float64]) -> list[float]:
        """``dx/dt`` at time ``t`` [s]."""
        self.n_rhs += 1
        jet = self.jets(t)
        xs = x.tolist()
        eta, nu = xs[0:3], xs[3:6]
        u, v, r = nu
        nt = coriolis_damping(self.law.cd, u, v, r)
        if self.observer:
            k1 = self.kappa1
            d_hat = (k1 * (u - xs[6]), k1 * (v - xs[7]), k1 * (r - xs[8]))
        else:
            d_hat = (0.0, 0.0, 0.0)
        tau = _law_terms(self.law, eta, nu, d_hat, jet, nt)[-1]
        c, s = math.cos(eta[2]), math.sin(eta[2])
        Mi = self.M_inv
        f0 = tau[0] + jet[_D] - nt[0]
        f1 = tau[1] + jet[_D + 1] - nt[1]
        f2 = tau[2] + jet[_D + 2] - nt[2]
        out = [
            c * u - s * v, s * u + c * v, r,
            Mi[0][0] * f0 + Mi[0][1] * f1 + Mi[0][2] * f2,
            Mi[1][0] * f0 + Mi[1][1] * f1 + Mi[1][2] * f2,
            Mi[2][0] * f0 + Mi[2][1] * f1 + Mi[2][2] * f2,
        ]  # fmt: skip
        if self.observer:
            h0 = tau[0] + d_hat[0] - nt[0]
            h1 = tau[1] + d_hat[1] - nt[1]
            h2 = tau[2] + d_hat[2] - nt[2]
            out += [
                Mi[0][0] * h0 + Mi[0][1] * h1 + Mi[0][2] * h2,
                Mi[1][0] * h0 + Mi[1][1] * h1 + Mi[1][2] * h2,
                Mi[2][0] * h0 + Mi[2][1] * h1 + Mi[2][2] * h2,
            ]
        return out


def run(case: Case, settings: SimulationSettings) -> Trajectory:
    """Integrate one case with resolved settings (see :func:`ubf_verify.simulation.simulate`).

    Returns
    -------
    Trajectory
        ``extra["n_rhs"]`` holds the number of right-hand-side evaluations (event
        evaluations not included) and ``extra["nfev"]`` the solver's count.
    """
    loop = FusedLoop(case, settings.controller, settings.observer)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    x0 = initial_state(case.eta0, case.nu0, settings.observer)
    s = settings.solver
    event = MarginEvent(loop.jets, settings.stop_at_crossing)
    started = time.perf_counter()
    sol = scipy.integrate.solve_ivp(
        loop.rhs, (0.0, settings.t_final), x0, method=s.method, t_eval=T,
        rtol=s.rtol, atol=s.atol, max_step=s.max_step, events=step_guard(event, settings),
    )  # fmt: skip
    wall = time.perf_counter() - started
    t_cross = axis_cross = None
    if sol.t_events[0].size:
        t_cross = float(sol.t_events[0][0])
        axis_cross = crossing_axis(sol.y_events[0][0], loop.jets(t_cross))
    x = sol.y.T
    traj = build_trajectory(
        case, settings, sol.t, x[:, :3], x[:, 3:6],
        x[:, 6:9] if settings.observer else None,
        wall_time_s=wall, solver_success=bool(sol.success), solver_message=sol.message,
        t_violation=t_cross, axis_violation=axis_cross,
    )  # fmt: skip
    traj.extra["n_rhs"] = loop.n_rhs
    traj.extra["nfev"] = int(sol.nfev)
    return traj
