"""Fast single runs: one fused right-hand side integrated by :func:`scipy.integrate.solve_ivp`.

The reference model is the python-control interconnection of
:mod:`ubf_verify.closed_loop`; this module integrates the same closed loop
(vessel Eq. (1), observer Eq. (24), control law Eq. (17)/(28) or (39)-(40),
disturbance ``d(t)``) as one hand-written right-hand side with the state
``[eta, nu, x2_hat]``, with the same solver settings and the same terminal
crossing event ``min_i (1 - |E_i|)`` (Remark 1).

numpy on 3-vectors is dominated by per-call overhead, so the right-hand side
runs on Python floats: :func:`scalar_control_terms` is the control law of
:func:`ubf_verify.control_law.control_terms` written out per axis for one
instant (same formulas, same ``outside="zero"`` convention), and the four time
signals are compiled into one function returning all 36 jet entries.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import sympy
from numpy.typing import ArrayLike, NDArray

from .case import Case, load_case
from .closed_loop import SimulationSettings, resolve_settings, step_guard
from .control_law import ControlTerms, Method, get_method
from .expressions import TIME
from .signals import VectorSignal
from .trajectory import Trajectory, build_trajectory
from .vessel import VesselParams

__all__ = [
    "SERIES_SWITCH",
    "FusedLoop",
    "JetEvaluator",
    "jet_evaluator",
    "scalar_control_terms",
    "simulate_fast",
]

#: ``|E|`` below which ``G(E^2) / E^2`` is summed as a power series (else its closed form).
SERIES_SWITCH: float = 0.125
#: Terms of the series ``G(w) / w = sum_{j>=2} w^(j-1) / (j (j - 1))``, highest power first.
_GW_COEFFS: tuple[float, ...] = tuple(1.0 / (j * (j - 1)) for j in range(12, 1, -1))


class JetEvaluator:
    """Jets of several vector signals at one instant, from one compiled function.

    Parameters
    ----------
    signals : sequence of VectorSignal
        Signals to evaluate together (reference, bounds, disturbance).

    Notes
    -----
    Calling the evaluator with a float ``t`` [s] returns a flat list of
    ``9 * len(signals)`` floats, signal by signal in the layout
    ``[order][axis]`` of :meth:`VectorSignal.jet` (``inf`` value and zero
    derivatives for an absent bound). Where the compiled function fails (a
    domain error of the :mod:`math` module) the signals' own ``jet`` is used.
    """

    def __init__(self, signals: Sequence[VectorSignal]) -> None:
        self.signals = tuple(signals)
        exprs = [
            c.derivatives[order] for s in self.signals for order in range(3) for c in s.components
        ]
        self._compiled: Callable[[float], list[float]] = sympy.lambdify(
            TIME, exprs, modules="math", cse=True
        )

    def __call__(self, t: float) -> list[float]:
        try:
            return [float(v) for v in self._compiled(t)]
        except (ValueError, OverflowError, ZeroDivisionError, TypeError):
            return [v for s in self.signals for v in s.jet(float(t)).ravel().tolist()]


@functools.lru_cache(maxsize=64)
def _cached_evaluator(signals: tuple[VectorSignal, ...]) -> JetEvaluator:
    return JetEvaluator(signals)


def jet_evaluator(case: Case) -> JetEvaluator:
    """Evaluator of reference, lower and upper bound and disturbance of ``case``, in that order.

    Evaluators are cached by signal, so cases with the same signals share one.
    """
    return _cached_evaluator((case.reference, case.lower, case.upper, case.disturbance))


def _gw_series(w: float) -> float:
    """``G(w) / w`` by its power series (``w < SERIES_SWITCH^2``)."""
    p = 0.0
    for c in _GW_COEFFS:
        p = p * w + c
    return p * w


def _axis_barrier(kind: int, z: float, k: float, kd: float, kdd: float, zd: float):
    """Barrier terms of one axis: ``(n, n_dot, Upsilon)``.

    ``kind`` 0 universal (Eq. (8), Remark 3, Eq. (25)), 1 traditional (Eq. (40)),
    2 quadratic. Outside the constraint set (``|z| >= k``) the universal and
    traditional terms are evaluated at ``z = 0``, as ``outside="zero"`` does.
    """
    if kind == 2:
        return 0.0, 0.0, z
    if k == math.inf:
        return 0.0, 0.0, (z if kind == 0 else 0.0)
    az = abs(z)
    if not az < k:
        return 0.0, 0.0, 0.0
    a = az / k
    w = a * a
    d = (k - az) / k  # 1 - |E|, exact subtraction near the boundary
    q = d * (2.0 - d)  # 1 - E^2
    if kind == 1:
        return 0.0, 0.0, z / (k * k * q)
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
    return n, n_dot, z / q


_KIND = {"universal": 0, "traditional": 1, "quadratic": 2}


def _rate(k: float, kd: float) -> float:
    return kd / k if k != math.inf else 0.0


@dataclass(frozen=True)
class _Law:
    """Constants of the control law for one vessel, gains and method."""

    kind: int
    use_hbar: bool
    H1: tuple[float, float, float]
    H2: tuple[float, float, float]
    beta: float
    M: tuple[tuple[float, float, float], ...]
    damping: tuple[float, ...]

    @classmethod
    def build(cls, method: Method, vessel: VesselParams, H1, H2, beta: float) -> _Law:
        v = vessel
        damping = (
            v.X_u, v.X_uu, v.X_uuu,
            v.Y_v, v.Y_vv, v.Y_rv, v.Y_r, v.Y_vr, v.Y_rr,
            v.N_v, v.N_vv, v.N_rv, v.N_r, v.N_vr, v.N_rr,
        )  # fmt: skip
        return cls(
            kind=_KIND[method.barrier.name],
            use_hbar=method.use_hbar,
            H1=tuple(float(h) for h in np.asarray(H1, float)),
            H2=tuple(float(h) for h in np.asarray(H2, float)),
            beta=float(beta),
            M=tuple(tuple(float(x) for x in row) for row in vessel.M),
            damping=tuple(float(x) for x in damping),
        )


def _n_terms(law: _Law, u: float, v: float, r: float) -> tuple[float, float, float]:
    """``C(nu) nu + D(nu) nu`` of Eq. (1) [N, N, N m]."""
    M = law.M
    Xu, Xuu, Xuuu, Yv, Yvv, Yrv, Yr, Yvr, Yrr, Nv, Nvv, Nrv, Nr, Nvr, Nrr = law.damping
    au, av, ar = abs(u), abs(v), abs(r)
    c13 = -M[1][1] * v - M[1][2] * r
    c23 = M[0][0] * u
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


def _law_terms(law: _Law, eta, nu, d_hat, jet: Sequence[float], nterms) -> tuple:
    """Every intermediate of the control law at one instant, as tuples of floats.

    ``jet`` holds the 27 jet entries of reference, lower and upper bound
    (``[signal][order][axis]`` flattened); ``nterms`` is ``C(nu) nu + D(nu) nu``.
    """
    x, y, psi = eta
    u, v, r = nu
    c, s = math.cos(psi), math.sin(psi)
    rd = (c * u - s * v, s * u + c * v, r)  # R(psi) nu
    H1, H2 = law.H1, law.H2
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
        z = eta[i] - jet[i]
        zd = rd[i] - jet[3 + i]
        kl, kld, kldd = jet[9 + i], jet[12 + i], jet[15 + i]
        ku, kud, kudd = jet[18 + i], jet[21 + i], jet[24 + i]
        if z > 0.0:
            k, kd, kdd = ku, kud, kudd
        else:
            k, kd, kdd = kl, kld, kldd
        E = z / k if k != math.inf else 0.0
        if law.use_hbar:
            ra, rb = _rate(kl, kld), _rate(ku, kud)
            ra_d = _rate(kl, kldd) - ra * ra
            rb_d = _rate(ku, kudd) - rb * rb
            hb = math.sqrt(ra * ra + rb * rb + law.beta)
            hb_d = (ra * ra_d + rb * rb_d) / hb if hb > 0.0 else 0.0
        else:
            hb = hb_d = 0.0
        n, n_dot, ups = _axis_barrier(law.kind, z, k, kd, kdd, zd)
        gain = H1[i] + hb
        w[i] = jet[3 + i] - gain * z - n
        wd[i] = jet[6 + i] - gain * zd - hb_d * z - n_dot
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
    evaluated per axis without array overhead: ``g(E) = -E G(E^2) / E^2`` by its
    power series below :data:`SERIES_SWITCH` and in closed form above, with
    ``1 - |E| = (k - |z|) / k`` near the boundary. Used by the right-hand side
    of :func:`simulate_fast`; the tests check it against ``control_terms``.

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
    nt = _n_terms(law, *nu_t)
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
    of the method, and the case's disturbance.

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
        nt = _n_terms(self.law, u, v, r)
        if self.observer:
            k1 = self.kappa1
            d_hat = (k1 * (u - xs[6]), k1 * (v - xs[7]), k1 * (r - xs[8]))
        else:
            d_hat = (0.0, 0.0, 0.0)
        tau = _law_terms(self.law, eta, nu, d_hat, jet, nt)[-1]
        c, s = math.cos(eta[2]), math.sin(eta[2])
        Mi = self.M_inv
        f0 = tau[0] + jet[27] - nt[0]
        f1 = tau[1] + jet[28] - nt[1]
        f2 = tau[2] + jet[29] - nt[2]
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

    def margin(self, t: float, x: NDArray[np.float64]) -> float:
        """Crossing event ``min_i (1 - |E_i|)`` [-]; zero at a crossing (Remark 1)."""
        jet = self.jets(t)
        worst = math.inf
        for i in range(3):
            z = float(x[i]) - jet[i]
            k = jet[18 + i] if z > 0.0 else jet[9 + i]
            worst = min(worst, 1.0 - abs(z) / k)
        return worst

    def crossing_axis(self, t: float, x: NDArray[np.float64]) -> int:
        """Axis with the largest ``|E_i|`` at ``(t, x)``."""
        jet = self.jets(t)
        ratios = []
        for i in range(3):
            z = float(x[i]) - jet[i]
            k = jet[18 + i] if z > 0.0 else jet[9 + i]
            ratios.append(abs(z) / k)
        return int(np.argmax(ratios))


def simulate_fast(
    case: str | Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    t_final: float | None = None,
    dt: float = 0.05,
    **solver_options,
) -> Trajectory:
    """Simulate one case and one controller with the fused right-hand side.

    Same arguments, settings and result as :func:`ubf_verify.closed_loop.simulate`
    (the reference model), integrated by :func:`scipy.integrate.solve_ivp` with
    the crossing ``min_i (1 - |E_i|) = 0`` as an event (terminal for the barrier
    methods), which gives the crossing time and axis directly.

    Parameters
    ----------
    case : str, path or Case
        Built-in case name, TOML case file or :class:`~ubf_verify.case.Case`.
    method : {"pbf", "tbf", "quadratic"}
        Controller.
    observer : bool, optional
        Disturbance observer of Eq. (24); ``None`` takes the method's default.
    t_final : float, optional
        Horizon [s]; default the case's.
    dt : float
        Output sample spacing [s].
    **solver_options
        ``solver_method``, ``rtol``, ``atol``, ``max_step`` (see
        :func:`~ubf_verify.closed_loop.resolve_settings`).

    Returns
    -------
    Trajectory
        As from the reference model; ``extra["n_rhs"]`` holds the number of
        right-hand-side evaluations (event evaluations not included).
    """
    # As in the reference model, the horizon is a case property (it moves a default tail).
    case = load_case(case, t_final=t_final)
    settings = resolve_settings(case, method, observer, dt=dt, **solver_options)
    return _run(case, settings)


def _run(case: Case, settings: SimulationSettings) -> Trajectory:
    loop = FusedLoop(case, settings.controller, settings.observer)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    x0 = np.concatenate([case.eta0, case.nu0] + ([np.zeros(3)] if settings.observer else []))
    s = settings.solver
    started = time.perf_counter()
    sol = scipy.integrate.solve_ivp(
        loop.rhs, (0.0, settings.t_final), x0, method=s.method, t_eval=T,
        rtol=s.rtol, atol=s.atol, max_step=s.max_step,
        events=step_guard(_Event(loop.margin, settings), settings),
    )  # fmt: skip
    wall = time.perf_counter() - started
    t_cross = axis_cross = None
    if sol.t_events[0].size:
        t_cross = float(sol.t_events[0][0])
        axis_cross = loop.crossing_axis(t_cross, sol.y_events[0][0])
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


class _Event:
    """Crossing event for :func:`scipy.integrate.solve_ivp` (``terminal``, ``direction``)."""

    def __init__(self, margin: Callable[[float, NDArray], float], settings: SimulationSettings):
        self._margin = margin
        self.terminal = bool(settings.stop_at_crossing)
        self.direction = -1.0

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        return self._margin(t, x)
