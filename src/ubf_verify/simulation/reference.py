"""Reference backend: the closed loop as one python-control interconnection.

:func:`build_closed_loop` joins vessel, disturbance, controller and (optionally)
observer of :mod:`~ubf_verify.simulation.systems` by signal name with
:func:`control.interconnect`; :func:`run` integrates it with
:func:`control.input_output_response` and returns a
:class:`~ubf_verify.simulation.trajectory.Trajectory` holding every signal.

A constraint crossing (``|E_i| >= 1``, Remark 1) is a terminal event of the
integration for the barrier methods, whose laws are undefined beyond it; the
quadratic law is defined everywhere, so for it the crossing is recorded and the
run goes on. Either way the crossing is reported, never a crash or a NaN.
"""

from __future__ import annotations

import time

import control as ct
import numpy as np
import scipy.integrate

from ..case import Case
from ..control_law import Method, get_method
from .events import MarginEvent, crossing_axis, step_guard
from .layout import initial_state, jet_evaluator
from .settings import SimulationSettings
from .systems import controller_system, disturbance_system, observer_system, vessel_system
from .trajectory import Trajectory, build_trajectory

__all__ = ["build_closed_loop", "run"]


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


def _locate_crossing(
    clsys, event: MarginEvent, t0: float, x0: np.ndarray, t1: float, settings
) -> tuple[float | None, np.ndarray | None]:
    """Time and state of the first crossing after the last output sample ``t0``.

    python-control returns the samples before a terminal event but not the event
    itself; the crossing is located again from the last sample with the same
    right-hand side, method, tolerances and event.
    """
    s = settings.solver
    sol = scipy.integrate.solve_ivp(
        lambda t, x: clsys.dynamics(t, x, []), (t0, t1), x0, method=s.method,
        rtol=s.rtol, atol=s.atol, max_step=s.max_step, events=event,
    )  # fmt: skip
    if sol.t_events[0].size == 0:
        return None, None
    return float(sol.t_events[0][0]), sol.y_events[0][0]


def run(case: Case, settings: SimulationSettings) -> Trajectory:
    """Integrate one case with resolved settings (see :func:`ubf_verify.simulation.simulate`)."""
    clsys = build_closed_loop(case, settings.controller, settings.observer)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = initial_state(case.eta0, case.nu0, settings.observer)
    jets = jet_evaluator(case)
    event = MarginEvent(jets, settings.stop_at_crossing)
    s = settings.solver
    started = time.perf_counter()
    resp = ct.input_output_response(
        clsys, T, 0.0, X0,
        solve_ivp_method=s.method,
        solve_ivp_kwargs={
            "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
            "events": step_guard(event, settings),
        },
        ignore_errors=True,
    )  # fmt: skip
    wall = time.perf_counter() - started

    t = np.asarray(resp.time)
    x = np.asarray(resp.states).T
    t_cross = axis_cross = None
    if settings.stop_at_crossing and t[-1] < settings.t_final and resp.success:
        t1 = min(float(t[-1]) + 2 * settings.dt, settings.t_final)
        t_cross, x_cross = _locate_crossing(clsys, event, float(t[-1]), x[-1], t1, settings)
        if t_cross is not None:
            axis_cross = crossing_axis(x_cross, jets(t_cross))
    return build_trajectory(
        case, settings, t, x[:, :3], x[:, 3:6],
        x[:, 6:9] if settings.observer else None,
        wall_time_s=wall, solver_success=bool(resp.success),
        solver_message=resp.message, t_violation=t_cross, axis_violation=axis_cross,
    )  # fmt: skip
