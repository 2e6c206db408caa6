"""The simulation backends behind one interface, and :data:`BACKENDS`, their registry.

Every backend implements :class:`Backend`: it resolves the settings of a run (its own
defaults of the integration method), integrates one case (:meth:`Backend.run`) and, where
it can, N members together (:meth:`Backend.run_ensemble`). :func:`~.driver.simulate`
looks the name up here once and calls it.

======================  ==============================================  =====================
backend                 what integrates the closed loop                 module
======================  ==============================================  =====================
``"reference"``         python-control ``interconnect`` of nlsys        :mod:`.reference`
``"fused"``             the loop of :mod:`.fused`, compiled (numba,     :mod:`.compiled`,
                        Adams or Dormand-Prince 5(4)); on Python        :mod:`.vectorized`
                        floats with SciPy for another ``solver_method``
``"batch"``             N loops, each compiled with its own steps, in   :mod:`.compiled`
                        parallel; stacked into one SciPy system for     (:mod:`.ensemble`)
                        another ``solver_method``
======================  ==============================================  =====================

Adding a backend: one module with a class of this protocol, and one line in
:data:`BACKENDS` (with its one-line description in
:data:`~.settings.BACKEND_DESCRIPTIONS`, which the command line reads without importing
any backend).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.integrate
from numpy.typing import NDArray

from ..case import COMPILED_SOLVER_METHODS, Case
from ..control_law import Method
from ..errors import SettingsError
from ..ode import solve
from .compiled import (
    COMPILED_METHODS,
    compiled_settings,
    deadline_time,
    loop_module,
    numba_available,
    run_limit_error,
)
from .compiled import run_ensemble as compiled_run_ensemble
from .ensemble import BATCH_CHUNK, EnsembleResult
from .ensemble import run as run_stacked
from .events import MarginEvent, crossing_axis, step_guard
from .fused import FusedLoop
from .layout import initial_state, loop_parameters
from .reference import run as run_reference
from .settings import SimulationSettings, SolverStepLimit, resolve_settings
from .trajectory import Trajectory
from .vectorized import StackedLoop, loop_trajectory

__all__ = ["BACKENDS", "Backend", "uses_compiled"]


@runtime_checkable
class Backend(Protocol):
    """What integrates a closed loop: resolve the settings, run one case, run N."""

    #: Registry name, recorded in ``settings.backend``.
    name: str

    def resolve(
        self, case: Case, method: str | Method, observer: bool | None, *, dt: float,
        **solver_options,
    ) -> SimulationSettings:  # fmt: skip
        """The settings of a run on this backend (:func:`~.settings.resolve_settings`)."""
        ...

    def run(self, case: Case, method: Method, settings: SimulationSettings) -> Trajectory:
        """Integrate one case with resolved settings (``settings.controller is method``)."""
        ...

    def run_ensemble(
        self, members: Sequence[Case], method: Method, settings: SimulationSettings,
        eta0: NDArray, nu0: NDArray, *, chunk: int, workers: int | None,
    ) -> EnsembleResult:  # fmt: skip
        """Integrate N members; a :class:`~ubf_verify.errors.SettingsError` where unsupported."""
        ...


def uses_compiled(solver_options: dict) -> bool:
    """Whether the fused and batch backends run compiled code for these solver options.

    They do unless a SciPy method other than the compiled ones
    (:data:`~.compiled.COMPILED_METHODS`: ``RK45``, Dormand-Prince 5(4), and ``Adams``)
    is asked for with ``solver_method``, or numba cannot be imported; then the
    right-hand side runs on Python floats (fused) or numpy arrays (batch) under
    :func:`scipy.integrate.solve_ivp`.
    """
    asked = solver_options.get("solver_method")
    if asked in COMPILED_SOLVER_METHODS and not numba_available():
        raise SettingsError(
            f"solver_method {asked!r} needs the compiled integrator, and numba "
            "cannot be imported; choose a solve_ivp method such as LSODA"
        )
    return (asked is None or asked in COMPILED_METHODS) and numba_available()


def _compiled(settings: SimulationSettings) -> bool:
    """Whether resolved settings name a compiled integrator (see :func:`uses_compiled`)."""
    return settings.solver.method in COMPILED_METHODS and numba_available()


def _no_ensemble(name: str) -> SettingsError:
    return SettingsError(f"backend {name!r} runs single cases only; ensembles run on 'batch'")


class _Resolve:
    """Settings of a run: :func:`resolve_settings`, with the compiled integrator's method."""

    name: str

    def resolve(self, case, method, observer, *, dt, **solver_options) -> SimulationSettings:
        settings = resolve_settings(
            case, method, observer, backend=self.name, dt=dt, **solver_options
        )
        if self.name != "reference" and uses_compiled(solver_options):
            settings = compiled_settings(settings)
        return settings


class ReferenceBackend(_Resolve):
    """The python-control interconnection of named blocks (:mod:`.reference`)."""

    name = "reference"

    def run(self, case: Case, method: Method, settings: SimulationSettings) -> Trajectory:
        return run_reference(case, settings)

    def run_ensemble(self, members, method, settings, eta0, nu0, *, chunk, workers):
        raise _no_ensemble(self.name)


class FusedBackend(_Resolve):
    """One loop as one right-hand side: compiled (:mod:`.compiled`), else on Python floats
    under SciPy's ``solve_ivp``; the samples are one loop evaluation each
    (:func:`loop_trajectory`), not a second evaluation of the law."""

    name = "fused"

    def run(self, case: Case, method: Method, settings: SimulationSettings) -> Trajectory:
        if not _compiled(settings):
            return self._run_scipy(case, method, settings)
        module = loop_module(case, method)
        p = loop_parameters(case, method.use_hbar, settings.observer)
        s = settings.solver
        started = time.perf_counter()
        res = solve(
            module.rhs, (0.0, settings.t_final), initial_state(case.eta0, case.nu0,
            settings.observer), p, t_eval=_grid(settings), rtol=s.rtol, atol=s.atol,
            max_step=s.max_step, max_steps=settings.max_steps, event=module.margin,
            direction=-1.0, terminal=settings.stop_at_crossing, max_events=1, method=s.method,
            deadline=deadline_time(),
        )  # fmt: skip
        wall = time.perf_counter() - started
        limit = run_limit_error(settings, res.status, res.t_reached, res.n_accepted, res.h_last,
                                res.steps_needed, res.y_end)  # fmt: skip
        if limit is not None:
            raise limit
        t_cross = axis_cross = None
        if res.n_events:
            t_cross = float(res.t_events[0])
            axis_cross = crossing_axis(
                res.y_events[0][:3], module.jets(t_cross), case.active_noise, t_cross
            )
        failed = "" if res.success else f" at t = {res.t_reached:.6g} s"
        traj = loop_trajectory(
            case, settings, res.t, res.y, wall_time_s=wall, solver_success=res.success,
            solver_message=res.message + failed, t_violation=t_cross, axis_violation=axis_cross,
        )  # fmt: skip
        traj.extra.update(
            nfev=res.nfev, n_rhs=res.nfev, n_steps=res.n_accepted, n_rejected=res.n_rejected
        )
        return traj

    def _run_scipy(self, case: Case, method: Method, settings: SimulationSettings) -> Trajectory:
        """The loop on Python floats (:class:`~.fused.FusedLoop`) under ``solve_ivp``."""
        loop = FusedLoop(case, method, settings.observer)
        x0 = initial_state(case.eta0, case.nu0, settings.observer)
        s = settings.solver
        event = MarginEvent(loop.jets, settings.stop_at_crossing, case.active_noise)
        started = time.perf_counter()
        sol = scipy.integrate.solve_ivp(
            loop.rhs, (0.0, settings.t_final), x0, method=s.method, t_eval=_grid(settings),
            rtol=s.rtol, atol=s.atol, max_step=s.max_step, events=step_guard(event, settings),
        )  # fmt: skip
        wall = time.perf_counter() - started
        t_cross = axis_cross = None
        if sol.t_events[0].size:
            t_cross = float(sol.t_events[0][0])
            axis_cross = crossing_axis(sol.y_events[0][0], loop.jets(t_cross), case.noise, t_cross)
        traj = loop_trajectory(
            case, settings, sol.t, sol.y.T, wall_time_s=wall, solver_success=bool(sol.success),
            solver_message=sol.message, t_violation=t_cross, axis_violation=axis_cross,
        )  # fmt: skip
        traj.extra["n_rhs"] = loop.n_rhs
        traj.extra["nfev"] = int(sol.nfev)
        return traj

    def run_ensemble(self, members, method, settings, eta0, nu0, *, chunk, workers):
        raise _no_ensemble(self.name)


class BatchBackend(_Resolve):
    """N loops: each compiled with its own steps (:mod:`.compiled`), else stacked together
    (:mod:`.ensemble`)."""

    name = "batch"

    def run(self, case: Case, method: Method, settings: SimulationSettings) -> Trajectory:
        one = self.run_ensemble(
            [case], method, settings, case.eta0[None, :], case.nu0[None, :],
            chunk=BATCH_CHUNK, workers=None,
        )  # fmt: skip
        stopped = None if one.member_messages is None else one.member_messages[0]
        if stopped is not None:  # a single run: its run limit is the command's error
            raise SolverStepLimit(stopped)
        t, x, status = one.member(0)
        return loop_trajectory(case, one.settings, t, x, **status)

    def run_ensemble(self, members, method, settings, eta0, nu0, *, chunk, workers):
        if _compiled(settings):
            return compiled_run_ensemble(members, settings, eta0, nu0, workers)
        loop = StackedLoop(members, method, settings.observer)
        return run_stacked(loop, settings, eta0, nu0, chunk)


def _grid(settings: SimulationSettings) -> NDArray[np.float64]:
    """The output sample times [s]: ``0, dt, ..., t_final``."""
    return np.linspace(0.0, settings.t_final, int(round(settings.t_final / settings.dt)) + 1)


#: Every backend by name: the one place a backend is registered.
BACKENDS: dict[str, Backend] = {
    "reference": ReferenceBackend(),
    "fused": FusedBackend(),
    "batch": BatchBackend(),
}
