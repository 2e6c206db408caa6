"""The one entry point of a simulation: resolve the settings once, call the backend.

The backends and their registry are :mod:`.backends`: each takes the same settings
(:func:`~.settings.resolve_settings`), watches the same crossing event (:mod:`.events`)
and returns the same :class:`~.trajectory.Trajectory`; the backend is recorded in
``settings.backend`` and in the metrics (``solver.backend``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike

from ..case import Case, load_case
from ..control_law import Method
from ..errors import SettingsError
from .backends import BACKENDS, uses_compiled
from .compiled import COMPILED_METHODS
from .compiled import ensemble_metrics as compiled_ensemble_metrics
from .ensemble import BATCH_CHUNK, EnsembleResult, member_cases
from .settings import SimulationSettings, check_backend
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
        What integrates the loop (:data:`~.backends.BACKENDS`): the python-control
        interconnection (the reference model), the fused right-hand side (several
        times faster, same results to solver tolerance) or a one-member ensemble.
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
    runner = BACKENDS[check_backend(backend)]
    # The horizon is a case property: overriding it here also moves a default tail window.
    case = load_case(case, t_final=t_final)
    settings = runner.resolve(case, method, observer, dt=dt, **solver_options)
    return runner.run(case, settings.controller, settings)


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
    return BACKENDS["batch"].run_ensemble(
        members, settings.controller, settings, E0, N0, chunk=chunk, workers=workers
    )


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


def _ensemble_inputs(
    cases, method, observer, eta0, nu0, t_final, dt, solver_options
) -> tuple[list[Case], Any, Any, SimulationSettings]:
    """Members (horizon applied), initial states and settings of an ensemble."""
    members, E0, N0 = member_cases(cases, eta0, nu0)
    t_final = members[0].t_final if t_final is None else float(t_final)
    horizon: dict[int, Case] = {}
    for c in members:
        if id(c) not in horizon:
            horizon[id(c)] = load_case(c, t_final=t_final) if c.t_final != t_final else c
    members = [horizon[id(c)] for c in members]
    settings = BACKENDS["batch"].resolve(members[0], method, observer, dt=dt, **solver_options)
    return members, E0, N0, settings
