"""Settings of a simulation run and the resolution of their defaults, in one place.

A run is decided by its case and by a :class:`SimulationSettings`: the
controller (a :class:`~ubf_verify.control_law.Method`), the observer setting,
the ODE solver options (:class:`~ubf_verify.case.SolverOptions`, whose
``method`` is the scipy integration method), the horizon, the output spacing,
the step limit and the backend that integrates the loop. :func:`resolve_settings`
fills every default from the case and the controller and validates every
override before anything runs; every backend calls it, so they agree on what
a default is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..case import COMPILED_SOLVER_METHODS, Case, CaseError, SolverOptions
from ..control_law import Method, get_method
from ..errors import SettingsError, UserInputError

__all__ = [
    "BACKEND_DESCRIPTIONS",
    "DEFAULT_MAX_STEPS",
    "MAX_SAMPLES",
    "DEFAULT_TIME_LIMIT",
    "ENSEMBLE_DEFAULT_SOLVER",
    "SOLVER_OPTION_KEYS",
    "SimulationSettings",
    "SolverStepLimit",
    "WallClockLimit",
    "check_backend",
    "resolve_settings",
]

#: Solver steps after which a run is abandoned: a normal 300 s run of the paper
#: case takes about 1500, so this is far beyond stiffness and short of a hang.
DEFAULT_MAX_STEPS = 20_000

#: Default wall-clock limit of one command [s] (``--time-limit``; see ``events.time_limit``).
DEFAULT_TIME_LIMIT = 600.0

#: Most output samples of one run (``t_final / dt + 1``); a trajectory keeps about 40
#: numbers per sample, so this bounds a run's memory to a few hundred MB.
MAX_SAMPLES = 200_001

#: The backends that integrate a closed loop, with what each one is: the names the command
#: line and :func:`check_backend` accept before any backend is imported (their
#: implementations are :data:`ubf_verify.simulation.backends.BACKENDS`, same keys).
BACKEND_DESCRIPTIONS: dict[str, str] = {
    "reference": "python-control interconnection of the nlsys blocks (the reference model)",
    "fused": "one fused right-hand side for single runs, compiled (numba, Adams or RK45)",
    "batch": "N loops for ensembles, each compiled and integrated with its own steps",
}

#: Integration method of the batch backend unless the caller chooses one. LSODA is given
#: the band that holds the block-diagonal Jacobian of the stacked members, BDF and Radau
#: its sparsity, so a finite-difference Jacobian costs a fixed number of right-hand-side
#: calls whatever the number of members.
ENSEMBLE_DEFAULT_SOLVER = "LSODA"

#: Solver options a caller may override, with their meaning.
SOLVER_OPTION_KEYS: dict[str, str] = {
    "solver_method": (
        "scipy.integrate.solve_ivp method (LSODA, BDF, Radau, RK45, RK23, DOP853), or Adams "
        "(compiled fused and batch backends only)"
    ),
    "rtol": "relative tolerance",
    "atol": "absolute tolerance",
    "max_step": "largest step [s]",
    "max_steps": "solver steps after which the run is abandoned with an error",
}


class SolverStepLimit(SettingsError):
    """A run limit was hit: more than ``max_steps`` solver steps, or a collapsed step size."""


class WallClockLimit(SolverStepLimit):
    """A run passed the wall-clock limit of :func:`~ubf_verify.simulation.events.time_limit`."""


@dataclass(frozen=True)
class SimulationSettings:
    """Everything that decides a run besides the case; recorded with its results.

    Attributes
    ----------
    controller : Method
        The controller design (``controller.name`` is its id: ``pbf``, ``tbf``, ...).
    observer : bool
        Whether the disturbance observer of Eq. (24) is in the loop.
    solver : SolverOptions
        ODE solver options; ``solver.method`` is the scipy integration method.
    t_final : float
        Horizon [s].
    dt : float
        Spacing of the output samples [s] (the solver chooses its own steps).
    max_steps : int
        Solver steps after which the run is abandoned (:class:`SolverStepLimit`).
    backend : str
        What integrated the loop, one of :data:`BACKEND_DESCRIPTIONS`.
    """

    controller: Method
    observer: bool
    solver: SolverOptions
    t_final: float
    dt: float
    max_steps: int = DEFAULT_MAX_STEPS
    backend: str = "reference"

    @property
    def stop_at_crossing(self) -> bool:
        """Whether a constraint crossing ends the run (barrier laws) or is only recorded.

        Barrier laws are undefined beyond the constraint set (Remark 1); plain
        backstepping is defined everywhere, so its crossings are recorded and the
        run goes on.
        """
        return bool(self.controller.stop_at_crossing)

    def as_dict(self) -> dict:
        """Plain-data form for ``metrics.json`` and reports (``method`` is the controller)."""
        return {
            "method": self.controller.name,
            "observer": self.observer,
            "solver": self.solver.as_dict(),
            "t_final": self.t_final,
            "dt": self.dt,
            "stop_at_crossing": self.stop_at_crossing,
            "max_steps": self.max_steps,
            "backend": self.backend,
        }


def check_backend(backend: str) -> str:
    """``backend`` if it is a key of :data:`BACKEND_DESCRIPTIONS`, else a UserInputError."""
    if backend not in BACKEND_DESCRIPTIONS:
        raise UserInputError(
            f"unknown backend {backend!r}; allowed: {', '.join(BACKEND_DESCRIPTIONS)}"
        )
    return backend


def resolve_settings(
    case: Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    backend: str = "reference",
    t_final: float | None = None,
    dt: float = 0.05,
    **solver_options,
) -> SimulationSettings:
    """Fill the defaults of a run from the case, the controller and the backend.

    Parameters
    ----------
    case : Case
        Supplies the default horizon and ``[solver]`` table.
    method : str or Method
        Controller; ``observer=None`` takes its default observer setting.
    observer : bool, optional
        Disturbance observer of Eq. (24).
    backend : str
        One of :data:`BACKEND_DESCRIPTIONS`; the batch backend's default integration method
        is :data:`ENSEMBLE_DEFAULT_SOLVER` unless ``solver_method`` is given.
    t_final : float, optional
        Horizon [s]; default the case's.
    dt : float
        Output sample spacing [s], in (0, t_final].
    **solver_options
        Keys of :data:`SOLVER_OPTION_KEYS`; they override the case's ``[solver]`` table.

    Raises
    ------
    UserInputError
        An unknown controller, backend or solver option, or a value out of range.
    """
    controller = get_method(method)
    check_backend(backend)
    unknown = set(solver_options) - set(SOLVER_OPTION_KEYS)
    if unknown:
        allowed = ", ".join(f"{k} ({v})" for k, v in SOLVER_OPTION_KEYS.items())
        raise SettingsError(f"unknown solver option(s) {sorted(unknown)}; allowed: {allowed}")
    solver_options = dict(solver_options)
    if backend == "batch":
        solver_options.setdefault("solver_method", ENSEMBLE_DEFAULT_SOLVER)
    max_steps = int(solver_options.pop("max_steps", DEFAULT_MAX_STEPS))
    if max_steps < 1:
        raise SettingsError(f"max_steps must be a positive integer, got {max_steps}")
    solver = case.solver
    if solver_options:
        changes = dict(solver_options)
        if "solver_method" in changes:
            changes["method"] = changes.pop("solver_method")
        try:
            solver = SolverOptions(**{**solver.as_dict(), **changes})
        except CaseError as exc:  # name the option, not a case file
            option = exc.key.removeprefix("solver.")
            raise SettingsError(f"solver option {option}: {exc.reason}") from None
    if solver.method in COMPILED_SOLVER_METHODS and backend == "reference":
        raise SettingsError(
            f"solver method {solver.method!r} is an integrator of the compiled backends (fused, "
            "batch); the reference backend takes a solve_ivp method (LSODA, BDF, Radau, RK45, "
            "RK23, DOP853)"
        )
    t_final = case.t_final if t_final is None else float(t_final)
    if not (np.isfinite(t_final) and t_final > 0):
        raise SettingsError(f"t_final must be a positive number of seconds, got {t_final}")
    if not (np.isfinite(dt) and 0 < dt <= t_final):
        raise SettingsError(f"dt must be in (0, t_final] seconds, got {dt}")
    samples = t_final / dt + 1
    if samples > MAX_SAMPLES:
        raise SettingsError(
            f"t_final / dt = {t_final:g} s / {dt:g} s gives {samples:.3g} output samples, more "
            f"than the limit of {MAX_SAMPLES} (MAX_SAMPLES); use a larger dt or a shorter t_final"
        )
    if t_final / solver.max_step > max_steps:
        raise SolverStepLimit(
            f"t_final / max_step = {t_final:g} s / {solver.max_step:g} s needs at least "
            f"{t_final / solver.max_step:.3g} solver steps, more than max_steps = {max_steps}; "
            "use a larger max_step, a shorter t_final or pass a larger max_steps"
        )
    return SimulationSettings(
        controller=controller,
        observer=controller.default_observer if observer is None else bool(observer),
        solver=solver,
        t_final=t_final,
        dt=float(dt),
        max_steps=max_steps,
        backend=backend,
    )
