"""The one entry point of a simulation: resolve the settings, pick a backend, run it.

======================  ==============================================  =====================
backend                 what integrates the closed loop                 module
======================  ==============================================  =====================
``"reference"``         python-control ``interconnect`` of nlsys        :mod:`.reference`
``"fused"``             the fused right-hand side, compiled (numba,     :mod:`.compiled`
                        variable-order Adams or Dormand-Prince 5(4));   (:mod:`.fused`)
                        on Python floats with SciPy for another
                        ``solver_method``
``"batch"``             N loops, each compiled with its own steps, in   :mod:`.compiled`
                        parallel; stacked into one SciPy system for     (:mod:`.ensemble`)
                        another ``solver_method``
======================  ==============================================  =====================

All three take the same settings (:func:`~.settings.resolve_settings`), watch the
same crossing event (:mod:`.events`), use the same kernels (:mod:`.kernels`) and
return the same :class:`~.trajectory.Trajectory`; the backend is recorded in
``settings.backend`` and in the metrics (``solver.backend``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike

from ..case import COMPILED_SOLVER_METHODS, Case, load_case
from ..control_law import Method
from ..errors import SettingsError
from .compiled import COMPILED_METHODS, numba_available
from .compiled import ensemble_metrics as compiled_ensemble_metrics
from .compiled import run as run_compiled
from .compiled import run_ensemble as run_compiled_ensemble
from .ensemble import BATCH_CHUNK, EnsembleResult, member_cases
from .ensemble import run as run_ensemble
from .fused import run as run_fused
from .reference import run as run_reference
from .settings import SolverStepLimit, check_backend, resolve_settings
from .trajectory import Trajectory

__all__ = ["ensemble_metrics", "simulate", "simulate_ensemble", "uses_compiled"]


def simulate(
    case: str | Path | Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    backend: str = "reference",
    t_final: float | None = None,
    dt: float = 0.05,
    **solver_options,
) -> Trajectory:
    """Simulate the closed loop of one case and one controller.

    Parameters
    ----------
    case : str, path or Case
        A built-in case name (see ``ubf-verify cases``), a TOML case file or a
        :class:`~ubf_verify.case.Case`.
    method : {"pbf", "tbf", "quadratic"} or Method
        Controller: universal barrier (Eqs. (17), (28)), traditional barrier
        (Eqs. (39)-(40)) or plain backstepping (``V = z^2/2``).
    observer : bool, optional
        Use the disturbance observer (Eq. (24)). ``None``: the method's default
        (on for pbf and quadratic, off for tbf, as in the paper).
    backend : {"reference", "fused", "batch"}
        What integrates the loop: the python-control interconnection (the
        reference model), the fused right-hand side (several times faster, same
        results to solver tolerance) or a one-member ensemble.
    t_final : float, optional
        Horizon [s]; default the case's. It also moves a default tail window.
    dt : float
        Output sample spacing [s], default 0.05.
    **solver_options
        ``solver_method``, ``rtol``, ``atol``, ``max_step`` override the case's
        ``[solver]`` table (defaults LSODA, 1e-8, 1e-10, 0.5 s); ``max_steps``
        (default 20000) ends a run that needs more steps with
        :class:`~ubf_verify.simulation.settings.SolverStepLimit`.

    Returns
    -------
    Trajectory
        Every signal sampled on the output grid; ``.metrics()`` gives the summary.

    Raises
    ------
    UserInputError
        An unknown case, controller, backend or solver option, or a bad value,
        before anything runs.
    """
    check_backend(backend)
    # The horizon is a case property: overriding it here also moves a default tail window.
    case = load_case(case, t_final=t_final)
    if backend == "batch":
        result = simulate_ensemble(case, method, observer, dt=dt, **solver_options)
        stopped = None if result.member_messages is None else result.member_messages[0]
        if stopped is not None:  # a single run: its run limit is the command's error
            raise SolverStepLimit(stopped)
        return result.trajectory(0)
    settings = resolve_settings(case, method, observer, backend=backend, dt=dt, **solver_options)
    if backend == "fused":
        if uses_compiled(solver_options):
            return run_compiled(case, settings)
        return run_fused(case, settings)
    return run_reference(case, settings)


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


def simulate_ensemble(
    cases: str | Path | Case | Sequence[str | Path | Case],
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    eta0: ArrayLike | None = None,
    nu0: ArrayLike | None = None,
    t_final: float | None = None,
    dt: float = 0.05,
    chunk: int = BATCH_CHUNK,
    workers: int | None = None,
    **solver_options,
) -> EnsembleResult:
    """Integrate N closed loops together (same controller, per-member case and initial state).

    Parameters
    ----------
    cases : Case, str or sequence of Case
        One case for every member, or one case for all (then ``eta0``/``nu0``
        set the number of members). Members may differ in reference, bounds,
        disturbance, gains and vessel.
    method : {"pbf", "tbf", "quadratic"} or Method
        Controller.
    observer : bool, optional
        Disturbance observer of Eq. (24); ``None`` takes the method's default.
    eta0, nu0 : array_like, shape (N, 3), optional
        Initial poses [m, m, rad] and velocities [m/s, m/s, rad/s]; default the cases'.
    t_final : float, optional
        Horizon [s]; default the first case's.
    dt : float
        Output sample spacing [s].
    chunk : int
        SciPy path only: largest number of members stepped together (default
        :data:`BATCH_CHUNK`); larger batches run as consecutive groups.
    workers : int, optional
        Compiled path only: threads integrating members in parallel (default all cores).
    **solver_options
        ``rtol``, ``atol``, ``max_step`` (default the first case's) and ``max_steps``
        (the steps one member, or one SciPy group, may take). By default each member is
        compiled and integrated with its own step sizes (:mod:`.compiled`); a
        ``solver_method`` other than ``RK45`` or ``Adams`` stacks the members into one
        SciPy system (:mod:`.ensemble`, default method
        :data:`~ubf_verify.simulation.settings.ENSEMBLE_DEFAULT_SOLVER`).

    Returns
    -------
    EnsembleResult
    """
    members, E0, N0, settings = _ensemble_inputs(
        cases, method, observer, eta0, nu0, t_final, dt, solver_options
    )
    if uses_compiled(solver_options):
        return run_compiled_ensemble(members, settings, E0, N0, workers)
    return run_ensemble(members, settings, E0, N0, chunk)


def ensemble_metrics(
    cases: str | Path | Case | Sequence[str | Path | Case],
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    eta0: ArrayLike | None = None,
    nu0: ArrayLike | None = None,
    t_final: float | None = None,
    dt: float = 0.05,
    workers: int | None = None,
    **solver_options,
) -> list[dict[str, Any]]:
    """Metrics of N closed loops, streamed from the samples without keeping trajectories.

    Arguments as for :func:`simulate_ensemble` (compiled path only: ``solver_method``
    may only name a compiled integrator, ``RK45`` or ``Adams``). Returns one
    :meth:`Trajectory.metrics` dict per member, in order; memory grows with N, not with
    the horizon.

    Raises
    ------
    UserInputError
        Bad arguments, or numba unavailable or a SciPy ``solver_method``.
    """
    members, E0, N0, settings = _ensemble_inputs(
        cases, method, observer, eta0, nu0, t_final, dt, solver_options
    )
    if not uses_compiled(solver_options):
        raise SettingsError(
            "streamed ensemble metrics need the compiled integrator: solver_method may only "
            f"be one of {', '.join(COMPILED_METHODS)}, and numba must be importable"
        )
    return compiled_ensemble_metrics(members, settings, E0, N0, workers)


def _ensemble_inputs(cases, method, observer, eta0, nu0, t_final, dt, solver_options):
    """Members (horizon applied), initial states and settings of an ensemble."""
    members, E0, N0 = member_cases(cases, eta0, nu0)
    t_final = members[0].t_final if t_final is None else float(t_final)
    horizon: dict[int, Case] = {}
    for c in members:
        if id(c) not in horizon:
            horizon[id(c)] = load_case(c, t_final=t_final) if c.t_final != t_final else c
    members = [horizon[id(c)] for c in members]
    settings = resolve_settings(
        members[0], method, observer, backend="batch", dt=dt, **solver_options
    )
    return members, E0, N0, settings
