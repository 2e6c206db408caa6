"""Batch backend's SciPy path: N closed loops integrated together as one stacked system.

The stacked system is given (:class:`Stacked`; the backend's is
:class:`~ubf_verify.simulation.vectorized.StackedLoop`, which evaluates each member's own
compiled loop): member ``i`` owns the states ``y[9 i : 9 i + 9] = [eta, nu, x2_hat]`` (6
without the observer; :mod:`~ubf_verify.simulation.layout`). This module integrates it
with one of SciPy's ``OdeSolver`` classes.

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
from typing import Any, Protocol

import numpy as np
import scipy.integrate
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from ..case import Case, load_case
from ..errors import SettingsError
from .events import StepMonitor, crossing_axis, locate_crossing
from .layout import initial_state
from .settings import SimulationSettings
from .trajectory import SampledRun, Trajectory, build_trajectory

__all__ = [
    "BATCH_CHUNK",
    "EnsembleResult",
    "Stacked",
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


class Stacked(Protocol):
    """N closed loops as one system, as :func:`run` integrates them.

    ``cases`` one per member, ``nx`` states per member, ``active`` the members
    :meth:`select` kept, ``n_rhs`` right-hand-side evaluations so far.
    """

    cases: tuple[Case, ...]
    nx: int
    active: NDArray[np.intp]
    n_rhs: int

    def select(self, active: NDArray[np.intp]) -> None: ...

    def rhs(self, t: float, y: NDArray) -> NDArray: ...

    def margins(self, t: float, y: NDArray) -> NDArray: ...

    def jets(self, t: float) -> NDArray: ...

    def sparsity(self, n_members: int) -> scipy.sparse.csc_matrix: ...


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
        t, x, status = self.member(i)
        return build_trajectory(SampledRun.of_states(self.cases[i], self.settings, t, x), **status)

    def member(self, i: int) -> tuple[NDArray, NDArray, dict[str, Any]]:
        """Member ``i``'s sample times, states ``[eta, nu, x2_hat]`` (N, n) and run status.

        The status holds the keywords of :func:`~.trajectory.build_trajectory`
        (``wall_time_s`` is the batch's divided by the number of members).
        """
        n = int(self.n_samples[i])
        parts = [self.eta[i, :n], self.nu[i, :n]]
        if self.x2_hat is not None:
            parts.append(self.x2_hat[i, :n])
        success, message = self.solver_success, self.solver_message
        if self.member_messages is not None:
            stopped = self.member_messages[i]
            success, message = stopped is None, stopped or "the end of the interval was reached"
        status = {
            "wall_time_s": self.wall_time_s / len(self), "solver_success": success,
            "solver_message": message, "t_violation": self.t_violation[i],
            "axis_violation": self.axis_violation[i],
        }  # fmt: skip
        return self.t[:n], np.hstack(parts), status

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
    loop: Stacked,
    settings: SimulationSettings,
    eta0: NDArray,
    nu0: NDArray,
    chunk: int = BATCH_CHUNK,
) -> EnsembleResult:
    """Integrate the members of ``loop`` with resolved settings (see :func:`~.driver.simulate`).

    Parameters
    ----------
    loop : Stacked
        The members' closed loops, one case each (horizon already set).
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
    members = loop.cases
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = initial_state(eta0, nu0, settings.observer)
    started = time.perf_counter()
    result = _integrate(loop, settings, T, X0, max(1, int(chunk)))
    wall = time.perf_counter() - started
    return EnsembleResult(t=T, cases=tuple(members), settings=settings, wall_time_s=wall, **result)


def _integrate(
    loop: Stacked, settings: SimulationSettings, T: NDArray, X0: NDArray, chunk: int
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
    loop: Stacked,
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


def _member_margin(loop: Stacked, dense, h: int, nx: int):
    """``t -> min_i (1 - |E_i|)`` of active member ``h`` on the dense output of a step."""
    n_act = loop.active.size

    def margin(tau: float) -> float:
        x = dense(tau).reshape(n_act, nx)
        return float(loop.margins(tau, x.ravel())[h])

    return margin
