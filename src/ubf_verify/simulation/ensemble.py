"""Batch backend: an ensemble of N closed loops integrated together as one stacked system.

Every member is a closed loop of :mod:`ubf_verify.simulation.reference` (vessel Eq. (1),
observer Eq. (24), control law Eq. (17)/(28) or (39)-(40)); member ``i`` owns the
states ``y[9 i : 9 i + 9] = [eta, nu, x2_hat]`` (6 without the observer;
:mod:`~ubf_verify.simulation.layout`). The
right-hand side evaluates the law for all members at once on arrays of shape
``(N, 3)``, and each distinct set of time signals (reference, bounds,
disturbance) once per call, however many members share it.

The members do not interact, so the Jacobian of the stacked system is block
diagonal: LSODA (the default, as for single runs) is given the band that holds
it and BDF/Radau its block-diagonal sparsity, which makes a finite-difference
Jacobian cost 17 (LSODA) or 9 (BDF) right-hand-side calls whatever N, instead
of 9 N for a dense one.
Output samples are written straight from the solver's dense output into
preallocated arrays. The members share the solver's step size, which shrinks at
any member's non-smooth point, so large batches are stepped in consecutive
groups of :data:`BATCH_CHUNK` members.

A member that crosses its constraint (``|E_i| = 1``, Remark 1) is located by a
root find of ``min_i (1 - |E_i|)`` on the dense output
(:func:`~ubf_verify.simulation.events.locate_crossing`), its state is held at the
crossing for the remaining samples, and the integration restarts without it,
so the other members are neither stopped nor perturbed by its (undefined) law
beyond the constraint set. A group that needs more than ``max_steps`` solver
steps ends with :class:`~ubf_verify.simulation.settings.SolverStepLimit`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.integrate
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from ..case import Case, load_case
from ..control_law import Method
from ..errors import SettingsError
from .events import StepMonitor, crossing_axis, locate_crossing
from .kernels import (
    coriolis_damping,
    generated_array_terms,
    hbar1_batch,
    margins_batch,
    noise_batch,
    select_bound_batch,
)
from .layout import (
    DISTURBANCE,
    LOWER,
    REFERENCE,
    UPPER,
    initial_state,
    jet_evaluator,
    loop_parameters,
    state_size,
)
from .settings import SimulationSettings
from .trajectory import Trajectory, build_trajectory

__all__ = [
    "BATCH_CHUNK",
    "EnsembleLoop",
    "EnsembleResult",
    "batch_control_tau",
    "initial_states_inside",
    "member_cases",
    "run",
]

#: Members stepped together at most. The members share the solver's step size, and
#: the step shrinks at every member's non-smooth point (the sign switch of Eq. (5),
#: ``|u|`` in ``D(nu)``), so the steps of one group grow with its size; beyond a few
#: hundred members consecutive groups are faster.
BATCH_CHUNK = 256

_SOLVERS: dict[str, type[scipy.integrate.OdeSolver]] = {
    "BDF": scipy.integrate.BDF,
    "Radau": scipy.integrate.Radau,
    "LSODA": scipy.integrate.LSODA,
    "RK45": scipy.integrate.RK45,
    "RK23": scipy.integrate.RK23,
    "DOP853": scipy.integrate.DOP853,
}
_WITH_SPARSITY = ("BDF", "Radau")


def initial_states_inside(
    case: str | Case,
    n: int,
    seed: int,
    margin: float = 0.9,
    free_scale: ArrayLike = (1.0, 1.0, 0.1),
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Draw ``n`` initial states strictly inside the constraint set, reproducibly.

    ``E_i(0)`` is drawn uniformly in ``(-margin, margin)`` per axis, ``z1 = k E``
    with ``k`` the bound selected by the sign of ``E`` (Eqs. (5)-(7)), and
    ``eta0 = eta_d(0) + z1``; so ``|E_i(0)| < margin < 1`` by construction.
    On an axis without a bound ``z1 = free_scale E``.

    Parameters
    ----------
    case : str or Case
        The case (bounds and reference at ``t = 0``).
    n : int
        Number of states.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    margin : float
        Largest ``|E_i(0)|``, in (0, 1).
    free_scale : array_like, shape (3,)
        Spread of ``z1`` on unbounded axes [m, m, rad].

    Returns
    -------
    eta0, nu0 : ndarray, shape (n, 3)
        Poses [m, m, rad] and the case's initial velocities [m/s, m/s, rad/s].
    """
    case = load_case(case)
    if not 0.0 < margin < 1.0:
        raise SettingsError(f"margin must lie in (0, 1), got {margin}")
    rng = np.random.default_rng(seed)
    E = rng.uniform(-margin, margin, size=(int(n), 3))
    lower, upper = case.lower.value(0.0), case.upper.value(0.0)
    k = np.where(E > 0.0, upper, lower)
    k = np.where(np.isfinite(k), k, np.asarray(free_scale, float))
    eta0 = case.reference.value(0.0) + k * E
    nu0 = np.tile(case.nu0, (int(n), 1))
    return eta0, nu0


def _stacked(rows: list[NDArray], shared: bool) -> NDArray:
    return rows[0] if shared else np.stack(rows)


def _cd_columns(vessels: Sequence) -> tuple:
    """``cd_coefficients`` of the vessels: 18 floats if all equal, else 18 columns (N,)."""
    if all(v == vessels[0] for v in vessels):
        return tuple(float(c) for c in vessels[0].cd_coefficients)
    rows = np.array([v.cd_coefficients for v in vessels], float)
    return tuple(rows[:, j] for j in range(rows.shape[1]))


@dataclass(frozen=True)
class _Coefficients:
    """Vessel and gains of the members, as scalars/rows (shared) or per-member columns.

    ``M``, ``M_inv`` and ``cd`` are the controller's model (law and observer);
    ``plant_M_inv`` and ``plant_cd`` the simulated vessel (``None``: the model);
    ``tau_max`` the actuator limits (``None``: unlimited); ``noise`` the members'
    parameter vectors for :func:`~.kernels.noise_batch` (``None``: exact measurements).
    """

    M: NDArray  # (3, 3) or (N, 3, 3)
    M_inv: NDArray
    cd: tuple  # VesselParams.cd_coefficients: 18 floats, or 18 arrays of shape (N,)
    H1: NDArray  # (3,) or (N, 3)
    H2: NDArray
    kappa1: Any  # float or (N, 1)
    beta: Any
    plant_M_inv: NDArray | None = None
    plant_cd: tuple | None = None
    tau_max: NDArray | None = None  # (3,) or (N, 3)
    noise: NDArray | None = None  # (N, P_SIZE)
    d_scale: Any = 1.0  # float or (N, 1)

    @classmethod
    def build(cls, cases: Sequence[Case]) -> _Coefficients:
        vessels = [c.vessel for c in cases]
        gains = [c.gains for c in cases]
        first_v, first_g = vessels[0], gains[0]
        shared_v = all(v == first_v for v in vessels)
        M = _stacked([v.M for v in vessels], shared_v)
        M_inv = _stacked([v.M_inv for v in vessels], shared_v)
        cd = _cd_columns(vessels)
        if all(g == first_g for g in gains):
            H1, H2 = np.asarray(first_g.H1, float), np.asarray(first_g.H2, float)
            kappa1, beta = float(first_g.kappa1), float(first_g.beta)
        else:
            H1 = np.stack([g.H1 for g in gains])
            H2 = np.stack([g.H2 for g in gains])
            kappa1 = np.array([[g.kappa1] for g in gains], float)
            beta = np.array([[g.beta] for g in gains], float)
        plant_M_inv = plant_cd = tau_max = noise = None
        if any(c.plant_vessel != c.vessel for c in cases):
            plants = [c.plant_vessel for c in cases]
            shared_p = all(v == plants[0] for v in plants)
            plant_M_inv = _stacked([v.M_inv for v in plants], shared_p)
            plant_cd = _cd_columns(plants)
        if any(c.active_actuator is not None for c in cases):
            limits = [np.full(3, np.inf) if c.actuator is None else c.actuator.tau_max
                      for c in cases]  # fmt: skip
            tau_max = np.stack(limits)
        if any(c.active_noise is not None for c in cases):
            noise = np.stack([loop_parameters(c, False, False) for c in cases])
        scales = [c.disturbance_scale for c in cases]
        d_scale = scales[0] if all(s == scales[0] for s in scales) else np.array(scales)[:, None]
        return cls(
            M, M_inv, cd, H1, H2, kappa1, beta, plant_M_inv, plant_cd, tau_max, noise, d_scale
        )

    def take(self, idx: NDArray[np.intp]) -> _Coefficients:
        """The coefficients of the members ``idx`` only."""

        def sel(a, rows: int):
            return a[idx] if isinstance(a, np.ndarray) and a.ndim == rows else a

        return _Coefficients(
            sel(self.M, 3), sel(self.M_inv, 3), tuple(sel(c, 1) for c in self.cd),
            sel(self.H1, 2), sel(self.H2, 2), sel(self.kappa1, 2), sel(self.beta, 2),
            sel(self.plant_M_inv, 3),
            None if self.plant_cd is None else tuple(sel(c, 1) for c in self.plant_cd),
            sel(self.tau_max, 2), sel(self.noise, 2), sel(self.d_scale, 2),
        )  # fmt: skip


def _matvec(A: NDArray, x: NDArray) -> NDArray:
    """``A x`` row by row for ``A`` of shape (3, 3) or (N, 3, 3) and ``x`` (N, 3)."""
    if A.ndim == 2:
        return x @ A.T
    return np.matmul(A, x[..., None])[..., 0]


def _coriolis_damping(cd: tuple, nu: NDArray) -> NDArray:
    """``C(nu) nu + D(nu) nu`` of Eq. (1) for every member [N, N, N m], shape (N, 3).

    ``cd``: :attr:`_Coefficients.cd` (the model) or ``plant_cd``.
    """
    out = np.empty_like(nu)
    out[:, 0], out[:, 1], out[:, 2] = coriolis_damping(cd, nu[:, 0], nu[:, 1], nu[:, 2])
    return out


def batch_control_tau(
    method: Method,
    co: _Coefficients,
    eta: NDArray,
    nu: NDArray,
    d_hat: NDArray,
    jet: NDArray,
    nterms: NDArray | None = None,
) -> NDArray:
    """Control law of Eq. (28) (Eq. (40) for TBF) for every member, shape (N, 3) [N, N, N m].

    The mathematics of :func:`ubf_verify.control_law.control_terms` on arrays of
    shape (N, 3), with fewer array operations. ``jet`` holds the jets of
    reference, lower and upper bound, shape (27,) (shared) or (N, 27), in the
    layout of :mod:`~ubf_verify.simulation.layout`; ``nterms`` is
    ``C(nu) nu + D(nu) nu`` if already known.
    """
    ref0, ref1, ref2 = (jet[..., REFERENCE + 3 * j : REFERENCE + 3 * j + 3] for j in range(3))
    kl, kld, kldd = (jet[..., LOWER + 3 * j : LOWER + 3 * j + 3] for j in range(3))
    ku, kud, kudd = (jet[..., UPPER + 3 * j : UPPER + 3 * j + 3] for j in range(3))
    psi = eta[:, 2]
    c, s = np.cos(psi), np.sin(psi)
    u, v, r = nu[:, 0], nu[:, 1], nu[:, 2]
    z1 = eta - ref0
    z1d = np.empty_like(nu)
    z1d[:, 0] = c * u - s * v
    z1d[:, 1] = s * u + c * v
    z1d[:, 2] = r
    z1d -= ref1
    k = select_bound_batch(z1, kl, ku)
    kd = select_bound_batch(z1, kld, kud)
    kdd = select_bound_batch(z1, kldd, kudd)
    if method.use_hbar:
        Hb, Hb_d = hbar1_batch(kl, kld, kldd, ku, kud, kudd, co.beta)
    else:
        Hb = Hb_d = 0.0
    Ups, n, n_dot = generated_array_terms(method.barrier)(z1, k, kd, kdd, z1d)
    gain = co.H1 + Hb
    w = ref1 - gain * z1 - n
    wd = ref2 - gain * z1d - Hb_d * z1 - n_dot
    w0, w1 = w[:, 0], w[:, 1]
    wd0, wd1 = wd[:, 0], wd[:, 1]
    U0, U1 = Ups[:, 0], Ups[:, 1]
    # R^T w, d(R^T)/dt w + R^T w_dot and R^T Upsilon, Eq. (17), (28)
    alpha = np.empty_like(w)
    alpha[:, 0] = c * w0 + s * w1
    alpha[:, 1] = c * w1 - s * w0
    alpha[:, 2] = w[:, 2]
    alpha_dot = np.empty_like(w)
    alpha_dot[:, 0] = r * alpha[:, 1] + c * wd0 + s * wd1
    alpha_dot[:, 1] = c * wd1 - s * wd0 - r * alpha[:, 0]
    alpha_dot[:, 2] = wd[:, 2]
    tau = _matvec(co.M, alpha_dot)
    tau += _coriolis_damping(co.cd, nu) if nterms is None else nterms
    tau -= d_hat
    tau -= co.H2 * (nu - alpha)
    tau[:, 0] -= c * U0 + s * U1
    tau[:, 1] -= c * U1 - s * U0
    tau[:, 2] -= Ups[:, 2]
    return tau


class EnsembleLoop:
    """Right-hand side and crossing margin of N stacked closed loops.

    Parameters
    ----------
    cases : sequence of Case
        One case per member (members may share a case object).
    method : Method
        Controller design.
    observer : bool
        Whether the observer of Eq. (24) is in the loop.

    Attributes
    ----------
    n_rhs : int
        Right-hand-side evaluations so far (each covers every active member).
    """

    def __init__(self, cases: Sequence[Case], method: Method, observer: bool) -> None:
        self.method = method
        self.observer = bool(observer)
        self.cases = tuple(cases)
        self.nx = state_size(observer)
        evaluators = [jet_evaluator(c) for c in cases]
        unique: dict[int, int] = {}
        self.evaluators = []
        group = np.empty(len(cases), dtype=np.intp)
        for i, ev in enumerate(evaluators):
            if id(ev) not in unique:
                unique[id(ev)] = len(self.evaluators)
                self.evaluators.append(ev)
            group[i] = unique[id(ev)]
        self._coefficients = _Coefficients.build(cases)
        self._group_all = group
        self.n_rhs = 0
        self.select(np.arange(len(cases)))

    def select(self, active: NDArray[np.intp]) -> None:
        """Restrict the right-hand side to the members ``active``."""
        self.active = np.asarray(active, dtype=np.intp)
        self.co = self._coefficients.take(self.active)
        self.group = self._group_all[self.active]

    def jets(self, t: float) -> NDArray:
        """Jets of the active members, shape (36,) if they share signals, else (N, 36).

        Layout of :mod:`~ubf_verify.simulation.layout`.
        """
        rows = [ev(t) for ev in self.evaluators]
        if len(rows) == 1:
            return np.array(rows[0])
        return np.array(rows)[self.group]

    def rhs(self, t: float, y: NDArray) -> NDArray:
        """``dy/dt`` of the stacked state of the active members.

        The law and the observer run on the measured state with the controller's model;
        the vessel integrates the plant with the applied (saturated) ``tau``, as
        :func:`~.fused.closed_loop_rhs`.
        """
        self.n_rhs += 1
        Y = y.reshape(-1, self.nx)
        eta, nu = Y[:, 0:3], Y[:, 3:6]
        jet = self.jets(float(t))
        co = self.co
        eta_m, nu_m = eta, nu
        if co.noise is not None:
            n = noise_batch(co.noise, float(t))
            eta_m, nu_m = eta + n[:, :3], nu + n[:, 3:]
        if self.observer:
            d_hat = co.kappa1 * (nu_m - Y[:, 6:9])
        else:
            d_hat = np.zeros_like(nu)
        nt = _coriolis_damping(co.cd, nu_m)
        tau = batch_control_tau(self.method, co, eta_m, nu_m, d_hat, jet, nt)
        if co.tau_max is not None:
            tau = np.clip(tau, -co.tau_max, co.tau_max)
        if co.plant_cd is not None:
            nt_plant = _coriolis_damping(co.plant_cd, nu)
        elif co.noise is not None:
            nt_plant = _coriolis_damping(co.cd, nu)
        else:
            nt_plant = nt
        plant_M_inv = co.M_inv if co.plant_M_inv is None else co.plant_M_inv
        out = np.empty_like(Y)
        psi = eta[:, 2]
        c, s = np.cos(psi), np.sin(psi)
        u, v = nu[:, 0], nu[:, 1]
        out[:, 0] = c * u - s * v
        out[:, 1] = s * u + c * v
        out[:, 2] = nu[:, 2]
        d = co.d_scale * jet[..., DISTURBANCE : DISTURBANCE + 3]
        out[:, 3:6] = _matvec(plant_M_inv, tau + d - nt_plant)
        if self.observer:
            out[:, 6:9] = _matvec(co.M_inv, tau + d_hat - nt)
        return out.ravel()

    def margins(self, t: float, y: NDArray) -> NDArray:
        """``min_i (1 - |E_i|)`` of every active member, shape (N,) [-]."""
        Y = y.reshape(-1, self.nx)
        jet = self.jets(float(t))
        lower, upper = jet[..., LOWER : LOWER + 3], jet[..., UPPER : UPPER + 3]
        z = Y[:, 0:3] - jet[..., REFERENCE : REFERENCE + 3]
        m = np.min(margins_batch(z, lower, upper), axis=1)
        if self.co.noise is not None:  # and of the measured pose, where the law ends
            z_m = z + noise_batch(self.co.noise, float(t))[:, :3]
            m = np.minimum(m, np.min(margins_batch(z_m, lower, upper), axis=1))
        return m

    def sparsity(self, n_members: int) -> scipy.sparse.csc_matrix:
        """Block-diagonal Jacobian structure of ``n_members`` stacked members."""
        block = np.ones((self.nx, self.nx))
        return scipy.sparse.kron(scipy.sparse.identity(n_members), block, format="csc")


@dataclass
class EnsembleResult:
    """States of N closed-loop runs on a common output grid.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times [s].
    eta, nu : ndarray, shape (N, T, 3)
        Poses [m, m, rad] and body velocities [m/s, m/s, rad/s]; after a member's
        crossing, its state at the crossing.
    x2_hat : ndarray, shape (N, T, 3) or None
        Observer states [m/s, m/s, rad/s] (``None`` without the observer).
    n_samples : ndarray of int, shape (N,)
        Samples of each member up to its end (``T``, or the last sample before
        a terminal crossing).
    t_violation : list of float or None
        First crossing time of each member [s].
    axis_violation : list of int or None
        Axis of that crossing.
    cases : tuple of Case
        Case of each member.
    settings : SimulationSettings
        Controller, observer, solver (the method actually used), horizon, sample spacing,
        step limit and backend (``"batch"``).
    wall_time_s : float
        Wall-clock time of the integration [s].
    stats : dict
        ``n_rhs``, ``nfev``, ``njev``, ``nlu``, ``n_steps``, ``n_restarts``, ``n_groups``,
        ``jac_sparsity``.
    member_messages : tuple of (str or None), optional
        Per member, the run-limit line of a member stopped by its run limits (steps,
        collapsed step size, step floor) and ``None`` for one that ended normally (the
        compiled path, whose members each have their own steps); a member's trajectory
        then reports its own ``solver_success`` and ``solver_message``.
    """

    t: NDArray
    eta: NDArray
    nu: NDArray
    x2_hat: NDArray | None
    n_samples: NDArray
    t_violation: list[float | None]
    axis_violation: list[int | None]
    cases: tuple[Case, ...]
    settings: SimulationSettings
    wall_time_s: float
    solver_success: bool = True
    solver_message: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    member_messages: tuple[str | None, ...] | None = None

    def __len__(self) -> int:
        return int(self.eta.shape[0])

    def trajectory(self, i: int) -> Trajectory:
        """Member ``i`` as a :class:`~ubf_verify.simulation.trajectory.Trajectory`.

        Its samples end where the member ended; ``wall_time_s`` is the batch's
        wall time divided by the number of members.
        """
        n = int(self.n_samples[i])
        x2 = None if self.x2_hat is None else self.x2_hat[i, :n]
        success, message = self.solver_success, self.solver_message
        if self.member_messages is not None:
            stopped = self.member_messages[i]
            success, message = stopped is None, stopped or "the end of the interval was reached"
        traj = build_trajectory(
            self.cases[i], self.settings, self.t[:n], self.eta[i, :n], self.nu[i, :n], x2,
            wall_time_s=self.wall_time_s / len(self), solver_success=success,
            solver_message=message, t_violation=self.t_violation[i],
            axis_violation=self.axis_violation[i],
        )  # fmt: skip
        return traj

    def metrics(self) -> list[dict[str, Any]]:
        """:meth:`Trajectory.metrics` of every member, in order."""
        return [self.trajectory(i).metrics() for i in range(len(self))]


def member_cases(
    cases: Case | Sequence[Case], eta0: ArrayLike | None, nu0: ArrayLike | None
) -> tuple[list[Case], NDArray, NDArray]:
    """The case and initial state of every member, validated.

    One case and N initial states give N members of that case; N cases and no
    initial states give the cases' own. Raises :class:`SettingsError` on an
    empty ensemble, a count mismatch or a non-finite initial state.
    """
    if isinstance(cases, (Case, str)):
        cases = [load_case(cases)]
    else:
        cases = [load_case(c) for c in cases]
    if not cases:
        raise SettingsError("a batch needs at least one case")
    n = len(cases)
    for arr in (eta0, nu0):
        if arr is not None:
            rows = np.atleast_2d(np.asarray(arr, float)).shape[0]
            if n == 1:
                n = rows
            elif rows != n:
                raise SettingsError(f"{rows} initial states for {n} cases")
    if len(cases) == 1:
        cases = cases * n
    E0 = np.stack([c.eta0 for c in cases])
    N0 = np.stack([c.nu0 for c in cases])
    if eta0 is not None:
        E0 = np.broadcast_to(np.atleast_2d(np.asarray(eta0, float)), (n, 3)).copy()
    if nu0 is not None:
        N0 = np.broadcast_to(np.atleast_2d(np.asarray(nu0, float)), (n, 3)).copy()
    if not (np.isfinite(E0).all() and np.isfinite(N0).all()):
        raise SettingsError("initial states must be finite")
    return cases, E0, N0


def run(
    members: Sequence[Case],
    settings: SimulationSettings,
    eta0: NDArray,
    nu0: NDArray,
    chunk: int = BATCH_CHUNK,
) -> EnsembleResult:
    """Integrate the members with resolved settings (:func:`~.driver.simulate_ensemble`).

    Parameters
    ----------
    members : sequence of Case
        Case of every member (horizon already set).
    settings : SimulationSettings
        Resolved for the batch backend.
    eta0, nu0 : ndarray, shape (N, 3)
        Initial poses [m, m, rad] and velocities [m/s, m/s, rad/s].
    chunk : int
        Largest number of members stepped together.
    """
    if settings.solver.method not in _SOLVERS:
        raise SettingsError(
            f"unknown solver {settings.solver.method!r}; allowed: {', '.join(_SOLVERS)}"
        )
    loop = EnsembleLoop(members, settings.controller, settings.observer)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = initial_state(eta0, nu0, settings.observer)
    started = time.perf_counter()
    result = _integrate(loop, settings, T, X0, max(1, int(chunk)))
    wall = time.perf_counter() - started
    return EnsembleResult(t=T, cases=tuple(members), settings=settings, wall_time_s=wall, **result)


def _integrate(
    loop: EnsembleLoop, settings: SimulationSettings, T: NDArray, X0: NDArray, chunk: int
) -> dict[str, Any]:
    """Integrate the members in consecutive groups of at most ``chunk``, into shared arrays."""
    n, nx = X0.shape
    out = _Outputs(
        states=np.empty((n, T.size, nx)),
        n_samples=np.full(n, T.size, dtype=np.intp),
        t_viol=[None] * n,
        axis_viol=[None] * n,
        stats={"n_rhs": 0, "nfev": 0, "njev": 0, "nlu": 0, "n_steps": 0, "n_restarts": 0,
               "n_groups": 0, "jac_sparsity": settings.solver.method in _WITH_SPARSITY},
    )  # fmt: skip
    out.states[:, 0, :] = X0
    success, message = True, "The solver successfully reached the end of the integration."
    for first in range(0, n, chunk):
        members = np.arange(first, min(first + chunk, n))
        ok = _integrate_group(loop, settings, T, X0, members, out)
        out.stats["n_groups"] += 1
        if not ok:
            success, message = False, "batch: solver step failed"
    out.stats["n_rhs"] = loop.n_rhs
    return {
        "eta": out.states[:, :, 0:3],
        "nu": out.states[:, :, 3:6],
        "x2_hat": out.states[:, :, 6:9] if nx == 9 else None,
        "n_samples": out.n_samples,
        "t_violation": out.t_viol,
        "axis_violation": out.axis_viol,
        "solver_success": success,
        "solver_message": message,
        "stats": out.stats,
    }


@dataclass
class _Outputs:
    states: NDArray
    n_samples: NDArray
    t_viol: list
    axis_viol: list
    stats: dict


def _integrate_group(
    loop: EnsembleLoop,
    settings: SimulationSettings,
    T: NDArray,
    X0: NDArray,
    members: NDArray,
    out: _Outputs,
) -> bool:
    """Step one group, write its samples, locate and remove its crossing members."""
    nx = X0.shape[1]
    s = settings.solver
    cls = _SOLVERS[s.method]
    states, stats = out.states, out.stats
    active = members
    t, y = 0.0, X0[members].ravel().copy()
    j_next = 1  # next sample to write
    success = True
    recorded = np.zeros(X0.shape[0], dtype=bool)  # crossing recorded (non-terminal methods)
    monitor = StepMonitor(settings)  # of this group, across restarts: one run for the limits
    while active.size and t < settings.t_final:
        loop.select(active)
        kwargs: dict[str, Any] = {"rtol": s.rtol, "atol": s.atol, "max_step": s.max_step}
        if s.method in _WITH_SPARSITY:
            kwargs["jac_sparsity"] = loop.sparsity(active.size)
        elif s.method == "LSODA":
            kwargs["lband"] = kwargs["uband"] = nx - 1
        solver = cls(loop.rhs, t, y, settings.t_final, **kwargs)
        m_old = loop.margins(t, y)
        restart = False
        while solver.status == "running" and not restart:
            solver.step()
            if solver.status != "failed":
                monitor.step(float(solver.t))
            stats["n_steps"] += 1
            if solver.status == "failed":
                success = False
                break
            t_old, t_new = solver.t_old, solver.t
            dense = solver.dense_output()
            j_end = int(np.searchsorted(T, t_new, side="right"))
            if j_end > j_next:
                block = dense(T[j_next:j_end]).reshape(active.size, nx, -1)
                states[active, j_next:j_end, :] = block.transpose(0, 2, 1)
            m_new = loop.margins(t_new, solver.y)
            hits = np.flatnonzero((m_old > 0.0) & (m_new <= 0.0) & ~recorded[active])
            for h in hits:
                member = int(active[h])
                t_c = locate_crossing(_member_margin(loop, dense, h, nx), t_old, t_new)
                x_c = dense(t_c).reshape(active.size, nx)[h]
                out.t_viol[member] = t_c
                jet = loop.jets(t_c)
                out.axis_viol[member] = crossing_axis(
                    x_c, jet if jet.ndim == 1 else jet[h], loop.cases[member].noise, t_c
                )
                recorded[member] = True
                if settings.stop_at_crossing:
                    keep = int(np.searchsorted(T, t_c, side="right"))
                    out.n_samples[member] = keep
                    states[member, keep:, :] = x_c
            j_next = max(j_next, j_end)
            m_old = m_new
            t, y = t_new, solver.y
            if settings.stop_at_crossing and hits.size:
                keep_rows = np.setdiff1d(np.arange(active.size), hits)
                y = solver.y.reshape(active.size, nx)[keep_rows].ravel().copy()
                active = active[keep_rows]
                stats["n_restarts"] += int(active.size > 0 and t < settings.t_final)
                restart = True
        stats["nfev"] += int(solver.nfev)
        stats["njev"] += int(getattr(solver, "njev", 0))
        stats["nlu"] += int(getattr(solver, "nlu", 0))
        if not success:
            break
    if not success:
        out.n_samples[active] = np.minimum(out.n_samples[active], j_next)
        states[active, j_next:, :] = states[active, j_next - 1 : j_next, :]
    return success


def _member_margin(loop: EnsembleLoop, dense, h: int, nx: int):
    """``t -> min_i (1 - |E_i|)`` of active member ``h`` on the dense output of a step."""
    n_act = loop.active.size

    def margin(tau: float) -> float:
        x = dense(tau).reshape(n_act, nx)
        return float(loop.margins(tau, x.ravel())[h])

    return margin
