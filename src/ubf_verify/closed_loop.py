"""The closed loop as one python-control interconnection, and its simulation.

:func:`build_closed_loop` joins vessel, disturbance, controller and (optionally)
observer by signal name with :func:`control.interconnect`;
:func:`simulate` integrates it with :func:`control.input_output_response` and
returns a :class:`~ubf_verify.trajectory.Trajectory` holding every signal.

A constraint crossing (``|E_i| >= 1``, Remark 1) is a terminal event of the
integration for the barrier methods, whose laws are undefined beyond it; the
quadratic law is defined everywhere, so for it the crossing is recorded and the
run goes on. Either way the crossing is reported, never a crash or a NaN.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.integrate

from .case import Case, SolverOptions, load_case
from .control_law import Method, get_method
from .errors import SettingsError
from .systems import controller_system, disturbance_system, observer_system, vessel_system
from .trajectory import Trajectory, build_trajectory

__all__ = [
    "SimulationSettings",
    "SolverStepLimit",
    "build_closed_loop",
    "simulate",
    "resolve_settings",
    "step_guard",
    "DEFAULT_MAX_STEPS",
]

#: Solver steps after which a run is abandoned: a normal 300 s run of the paper
#: case takes about 1500, so this is far beyond stiffness and short of a hang.
DEFAULT_MAX_STEPS = 20_000

#: Solver options a caller may override, with their meaning.
SOLVER_KEYS = {
    "solver_method": "scipy.integrate.solve_ivp method (LSODA, BDF, Radau, RK45, RK23, DOP853)",
    "rtol": "relative tolerance",
    "atol": "absolute tolerance",
    "max_step": "largest step [s]",
    "max_steps": "solver steps after which the run is abandoned with an error",
}


@dataclass(frozen=True)
class SimulationSettings:
    """Everything that decides a run besides the case; recorded with its results.

    Attributes
    ----------
    method : str
        Controller (``pbf``, ``tbf``, ``quadratic``).
    observer : bool
        Whether the disturbance observer of Eq. (24) is in the loop.
    solver : SolverOptions
        ODE method and tolerances.
    t_final : float
        Horizon [s].
    dt : float
        Spacing of the output samples [s] (the solver chooses its own steps).
    stop_at_crossing : bool
        Whether a constraint crossing ends the run (barrier methods) or is only
        recorded (quadratic backstepping, defined everywhere).
    controller : Method
        The controller design itself (``method`` is its name).
    max_steps : int
        Solver steps after which the run is abandoned (:class:`SolverStepLimit`).
    """

    method: str
    observer: bool
    solver: SolverOptions
    t_final: float
    dt: float
    stop_at_crossing: bool
    controller: Method = field(compare=False, repr=False, default=None)
    max_steps: int = DEFAULT_MAX_STEPS

    def __post_init__(self) -> None:
        if self.controller is None:
            object.__setattr__(self, "controller", get_method(self.method))

    def as_dict(self) -> dict:
        """Plain-data form for ``metrics.json`` and reports."""
        return {
            "method": self.method,
            "observer": self.observer,
            "solver": self.solver.as_dict(),
            "t_final": self.t_final,
            "dt": self.dt,
            "stop_at_crossing": self.stop_at_crossing,
            "max_steps": self.max_steps,
        }


def resolve_settings(
    case: Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
    t_final: float | None = None,
    dt: float = 0.05,
    **solver_options,
) -> SimulationSettings:
    """Fill the defaults of a run from the case and the method, validating overrides."""
    m = get_method(method)
    unknown = set(solver_options) - set(SOLVER_KEYS)
    if unknown:
        allowed = ", ".join(f"{k} ({v})" for k, v in SOLVER_KEYS.items())
        raise SettingsError(f"unknown solver option(s) {sorted(unknown)}; allowed: {allowed}")
    solver = case.solver
    solver_options = dict(solver_options)
    max_steps = int(solver_options.pop("max_steps", DEFAULT_MAX_STEPS))
    if max_steps < 1:
        raise SettingsError(f"max_steps must be a positive integer, got {max_steps}")
    if solver_options:
        changes = dict(solver_options)
        if "solver_method" in changes:
            changes["method"] = changes.pop("solver_method")
        solver = SolverOptions(**{**solver.as_dict(), **changes})
    t_final = case.t_final if t_final is None else float(t_final)
    if not (np.isfinite(t_final) and t_final > 0):
        raise SettingsError(f"t_final must be a positive number of seconds, got {t_final}")
    if not (np.isfinite(dt) and 0 < dt <= t_final):
        raise SettingsError(f"dt must be in (0, t_final] seconds, got {dt}")
    return SimulationSettings(
        method=m.name,
        observer=m.default_observer if observer is None else bool(observer),
        solver=solver,
        t_final=t_final,
        dt=float(dt),
        stop_at_crossing=m.stop_at_crossing,
        controller=m,
        max_steps=max_steps,
    )


def build_closed_loop(
    case: Case, method: str | Method = "pbf", observer: bool | None = None
) -> ct.InterconnectedSystem:
    """Interconnect vessel, disturbance, controller and observer (Eqs. (1), (24), (28)).

    Parameters
    ----------
    case : Case
        Reference, bounds, disturbance, gains and vessel.
    method : str or Method
        Controller design.
    observer : bool, optional
        Include the observer; ``None`` takes the method's default.

    Returns
    -------
    control.InterconnectedSystem
        States ``vessel_eta[i]``, ``vessel_nu[i]`` and, with the observer,
        ``observer_x2_hat[i]``; outputs ``eta``, ``nu``, ``tau``, ``d`` and ``d_hat``.
    """
    m = get_method(method)
    observer = m.default_observer if observer is None else bool(observer)
    g = case.gains
    syslist = [
        vessel_system(case.vessel),
        disturbance_system(case.disturbance),
        controller_system(
            m, case.vessel, case.reference, case.lower, case.upper,
            g.H1, g.H2, g.beta, observer=observer,
        ),
    ]  # fmt: skip
    outputs = [f"{s}[{i}]" for s in ("eta", "nu", "tau", "d") for i in range(3)]
    if observer:
        syslist.append(observer_system(case.vessel, g.kappa1))
        outputs += [f"d_hat[{i}]" for i in range(3)]
    return ct.interconnect(
        syslist, inputs=[], outputs=outputs, name=f"closed_loop_{m.name}", check_unused=False
    )


class SolverStepLimit(SettingsError):
    """A run needed more solver steps than its ``max_steps``."""


def step_guard(event, settings: SimulationSettings):
    """Wrap a solve_ivp event (called once per accepted step) to enforce ``max_steps``.

    A bound that touches zero between the validation grid's points, or an
    expression singular on the horizon, makes the solver creep; the run then
    ends with :class:`SolverStepLimit` naming the time reached, not a hang.
    """
    calls = 0

    def guarded(t, x):
        nonlocal calls
        calls += 1
        if calls > settings.max_steps:
            raise SolverStepLimit(
                f"the solver took more than {settings.max_steps} steps and reached only "
                f"t = {t:.6g} s of {settings.t_final:g} s; the case probably has a bound "
                "that reaches zero or an expression that is singular on the horizon "
                "(pass max_steps to allow more for a merely stiff case)"
            )
        return event(t, x)

    guarded.terminal = getattr(event, "terminal", False)
    guarded.direction = getattr(event, "direction", 0)
    return guarded


def _margin_event(case: Case):
    """Event function ``min_i (1 - |E_i|)`` on the vessel pose; zero at a crossing."""

    def event(t, x):
        z1 = x[:3] - case.reference.jet(float(t))[0]
        k = np.where(z1 > 0, case.upper.jet(float(t))[0], case.lower.jet(float(t))[0])
        return float(np.min(1.0 - np.abs(z1) / k))

    return event


def _locate_crossing(case: Case, clsys, t0: float, x0: np.ndarray, t1: float, solver) -> tuple:
    """Time and axis of the first crossing after the last output sample ``t0``.

    python-control returns the samples before a terminal event but not the event
    itself; the crossing is located again from the last sample with the same
    right-hand side, method and tolerances.
    """
    event = _margin_event(case)
    event.terminal = True
    event.direction = -1
    sol = scipy.integrate.solve_ivp(
        lambda t, x: clsys.dynamics(t, x, []), (t0, t1), x0, method=solver.method,
        rtol=solver.rtol, atol=solver.atol, max_step=solver.max_step, events=event,
    )  # fmt: skip
    if sol.t_events[0].size == 0:
        return None, None
    t_c = float(sol.t_events[0][0])
    x_c = sol.y_events[0][0]
    z1 = x_c[:3] - case.reference.jet(t_c)[0]
    k = np.where(z1 > 0, case.upper.jet(t_c)[0], case.lower.jet(t_c)[0])
    return t_c, int(np.argmax(np.abs(z1) / k))


def simulate(
    case: str | Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    *,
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
    method : {"pbf", "tbf", "quadratic"}
        Controller: universal barrier (Eqs. (17), (28)), traditional barrier
        (Eqs. (39)-(40)) or plain backstepping (``V = z^2/2``).
    observer : bool, optional
        Use the disturbance observer (Eq. (24)). ``None``: the method's default
        (on for pbf and quadratic, off for tbf, as in the paper).
    t_final : float, optional
        Horizon [s]; default the case's.
    dt : float
        Output sample spacing [s], default 0.05.
    **solver_options
        ``solver_method``, ``rtol``, ``atol``, ``max_step`` override the case's
        ``[solver]`` table (defaults LSODA, 1e-8, 1e-10, 0.5 s).

    Returns
    -------
    Trajectory
        Every signal sampled on the output grid; ``.metrics()`` gives the summary.
    """
    # The horizon is a case property: overriding it here also moves a default tail window.
    case = load_case(case, t_final=t_final)
    settings = resolve_settings(case, method, observer, dt=dt, **solver_options)
    clsys = build_closed_loop(case, settings.controller, settings.observer)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = np.concatenate([case.eta0, case.nu0] + ([np.zeros(3)] if settings.observer else []))

    event = _margin_event(case)
    event.terminal = settings.stop_at_crossing
    event.direction = -1
    event = step_guard(event, settings)
    s = settings.solver
    started = time.perf_counter()
    resp = ct.input_output_response(
        clsys, T, 0.0, X0,
        solve_ivp_method=s.method,
        solve_ivp_kwargs={
            "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step, "events": event,
        },
        ignore_errors=True,
    )  # fmt: skip
    wall = time.perf_counter() - started

    t = np.asarray(resp.time)
    x = np.asarray(resp.states).T
    t_cross = axis_cross = None
    if settings.stop_at_crossing and t[-1] < settings.t_final and resp.success:
        t_cross, axis_cross = _locate_crossing(
            case, clsys, float(t[-1]), x[-1], min(float(t[-1]) + 2 * settings.dt,
                                                  settings.t_final), s,
        )  # fmt: skip
    return build_trajectory(
        case, settings, t, x[:, :3], x[:, 3:6],
        x[:, 6:9] if settings.observer else None,
        wall_time_s=wall, solver_success=bool(resp.success),
        solver_message=resp.message, t_violation=t_cross, axis_violation=axis_cross,
    )  # fmt: skip
