"""Reference backend: the closed loop as one python-control interconnection.

:func:`build_closed_loop` joins vessel, disturbance, controller and (optionally)
observer of :mod:`~ubf_verify.simulation.systems` by signal name with
:func:`control.interconnect`; :func:`run` integrates the interconnection's own
``dynamics`` (python-control settles the static blocks at every call) with
:func:`scipy.integrate.solve_ivp` and returns a
:class:`~ubf_verify.simulation.trajectory.Trajectory` rebuilt from the states, so no
output is evaluated at the samples. The controller block evaluates the law compiled
by numba (:func:`~.controller_law`; the numpy kernels where numba is absent)
and skips python-control's provisional all-zero pass (:mod:`.systems`).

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
from .compiled import controller_law
from .events import MarginEvent, crossing_axis, step_guard
from .layout import initial_state, jet_evaluator
from .settings import SimulationSettings
from .systems import controller_system, disturbance_system, observer_system, vessel_system
from .trajectory import Trajectory, build_trajectory

__all__ = ["build_closed_loop", "run"]

_NO_INPUT = np.zeros(0)


def build_closed_loop(
    case: Case,
    method: str | Method = "pbf",
    observer: bool | None = None,
    compiled_law: bool = True,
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
    compiled_law : bool
        The controller block evaluates the law compiled by numba
        (:func:`~.controller_law`) instead of the numpy kernels of
        :func:`~ubf_verify.control_law.control_terms` (where numba is available).

    Returns
    -------
    control.InterconnectedSystem
        States ``vessel_eta[i]``, ``vessel_nu[i]`` and, with the observer,
        ``observer_x2_hat[i]``; outputs ``eta``, ``nu``, ``tau``, ``d`` and ``d_hat``.
    """
    m = get_method(method)
    observer = m.default_observer if observer is None else bool(observer)
    g = case.gains
    law = controller_law(case, m, observer) if compiled_law else None
    syslist = [
        vessel_system(case.vessel),
        disturbance_system(case.disturbance),
        controller_system(
            m, case.vessel, case.reference, case.lower, case.upper,
            g.H1, g.H2, g.beta, observer=observer, law=law,
        ),
    ]  # fmt: skip
    outputs = [f"{s}[{i}]" for s in ("eta", "nu", "tau", "d") for i in range(3)]
    if observer:
        syslist.append(observer_system(case.vessel, g.kappa1))
        outputs += [f"d_hat[{i}]" for i in range(3)]
    return ct.interconnect(
        syslist, inputs=[], outputs=outputs, name=f"closed_loop_{m.name}", check_unused=False
    )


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
    # The trajectory is rebuilt from the states, so the interconnection's dynamics are
    # integrated directly (python-control's own right-hand side, with its settling of
    # the static blocks) instead of input_output_response, which evaluates every output
    # again at every sample. The crossing is the solver's terminal event.
    sol = scipy.integrate.solve_ivp(
        lambda t, x: clsys.dynamics(t, x, _NO_INPUT), (0.0, settings.t_final), X0,
        method=s.method, t_eval=T, rtol=s.rtol, atol=s.atol, max_step=s.max_step,
        events=step_guard(event, settings),
    )  # fmt: skip
    wall = time.perf_counter() - started

    t = sol.t
    x = sol.y.T
    t_cross = axis_cross = None
    if sol.t_events[0].size:
        t_cross = float(sol.t_events[0][0])
        axis_cross = crossing_axis(sol.y_events[0][0], jets(t_cross))
    return build_trajectory(
        case, settings, t, x[:, :3], x[:, 3:6],
        x[:, 6:9] if settings.observer else None,
        wall_time_s=wall, solver_success=bool(sol.success),
        solver_message=sol.message, t_violation=t_cross, axis_violation=axis_cross,
    )  # fmt: skip
