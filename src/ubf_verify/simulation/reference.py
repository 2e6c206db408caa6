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

The loop has twelve inputs (:data:`~.names.LOOP_INPUTS`: a reference offset, the
measurement noise of pose and velocities, an extra disturbance); :func:`run` feeds
them from an optional ``inputs(t)``, zeros by default, so every result of the paper's
loop is unchanged. A case's own measurement noise (``[noise]``) enters through the same
``eta_noise``, ``nu_noise`` inputs; its plant (``[plant]``) is the vessel block, while the
law and the observer keep the case's ``vessel``; its actuator limits (``[actuator]``) are
a saturation block after the controller. A barrier run ends at the first crossing, against
the tracked reference ``eta_d + eta_offset``, of the true pose (the constraint) or of
the pose the law sees (``eta + eta_noise``: where its barrier is undefined).

A constraint crossing (``|E_i| >= 1``, Remark 1) is a terminal event of the
integration for the barrier methods, whose laws are undefined beyond it; the
quadratic law is defined everywhere, so for it the crossing is recorded and the
run goes on. Either way the crossing is reported, never a crash or a NaN.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import control as ct
import numpy as np
import scipy.integrate
from numpy.typing import NDArray

from ..case import Case, MeasurementNoise, load_case
from ..control_law import Method, get_method
from ..errors import UserInputError
from .compiled import controller_law
from .events import MarginEvent, crossing_axis, margin, step_guard
from .layout import initial_state, jet_evaluator
from .names import ETA, LOOP_INPUTS, MONITOR_OUTPUTS, NU, loop_outputs, loop_states, vector_names
from .settings import SimulationSettings
from .systems import (
    MEASURED,
    actuator_system,
    controller_system,
    disturbance_system,
    monitor_system,
    observer_system,
    vessel_system,
)
from .trajectory import SampledRun, Trajectory, build_trajectory
from .vectorized import loop_trajectory

__all__ = ["build_closed_loop", "prepare", "run", "LOOP_INPUTS"]

#: Names of the controller's and the observer's ``params`` that ``build_closed_loop``
#: accepts in ``params``.
_PARAMS = ("H1", "H2", "beta", "kappa1")


def build_closed_loop(
    case: str | Path | Case,
    method: str | Path | Method = "pbf",
    observer: bool | None = None,
    compiled_law: bool = True,
    *,
    params: dict | None = None,
    monitor: bool = True,
) -> ct.InterconnectedSystem:
    """Interconnect vessel, disturbance, controller and observer (Eqs. (1), (24), (28)).

    Parameters
    ----------
    case : str, path or Case
        A built-in case name, a TOML case file or a :class:`~ubf_verify.case.Case`
        (as for :func:`~ubf_verify.simulation.simulate`): reference, bounds,
        disturbance, gains and vessel.
    method : str, path or Method
        Controller: a built-in id (``"pbf"``, ``"tbf"``, ...) or a method file.
    observer : bool, optional
        Include the observer; ``None`` takes the method's default.
    compiled_law : bool
        The controller block evaluates the law compiled by numba
        (:func:`~.controller_law`) instead of the numpy kernels of
        :func:`~ubf_verify.control_law.control_terms` (where numba is available).
    params : dict, optional
        Gains replacing the case's: ``H1``, ``H2`` (array_like of 3 numbers),
        ``beta``, ``kappa1``. They become the blocks' ``params`` (so
        ``input_output_response(..., params=...)`` changes them as well).
    monitor : bool
        Include the output-only block of ``z1``, ``E``, the bounds and ``V1``
        (:func:`~.systems.monitor_system`); it does not enter the dynamics.

    Returns
    -------
    control.InterconnectedSystem
        States ``x, y, psi, u, v, r`` (and ``x2_hat_u, x2_hat_v, x2_hat_r`` with the
        observer); inputs :data:`LOOP_INPUTS` (``eta_offset_*``, ``eta_noise_*``,
        ``nu_noise_*``, ``d_extra_*``; zero gives the paper's loop); outputs
        :func:`~.names.loop_outputs` (``x, ..., r``, ``tau_*``, ``d_*``, ``d_hat_*``,
        ``z1_*``, ``E_*``, ``k_l_*``, ``k_u_*``, ``V1``). Units in :mod:`.names`.

    Raises
    ------
    UserInputError
        An unknown case or controller, or an unknown name in ``params``.
    """
    case = load_case(case)
    m = get_method(method)
    observer = m.default_observer if observer is None else bool(observer)
    g = case.gains
    gains = {"H1": g.H1, "H2": g.H2, "beta": g.beta, "kappa1": g.kappa1}
    for key, value in (params or {}).items():
        if key not in _PARAMS:
            raise UserInputError(
                f"build_closed_loop: unknown parameter {key!r}; allowed: {', '.join(_PARAMS)}"
            )
        gains[key] = value
    law = controller_law(case, m, observer) if compiled_law else None
    saturated = case.active_actuator is not None
    syslist = [
        vessel_system(case.plant_vessel),
        disturbance_system(case.disturbance, case.disturbance_scale),
        controller_system(
            m, case.vessel, case.reference, case.lower, case.upper,
            gains["H1"], gains["H2"], gains["beta"], observer=observer, law=law,
            saturated=saturated,
        ),
    ]  # fmt: skip
    if saturated:
        syslist.append(actuator_system(case.actuator))
    if observer:
        syslist.append(observer_system(case.vessel, gains["kappa1"]))
    if monitor:
        syslist.append(monitor_system(m, case.reference, case.lower, case.upper))
    connections, inplist, outlist = _wiring(observer, monitor, saturated)
    outputs = loop_outputs(observer)
    loop = ct.interconnect(
        syslist, connections=connections, inplist=inplist, outlist=outlist,
        inputs=list(LOOP_INPUTS), outputs=outputs[: len(outlist)],
        states=loop_states(observer), name=f"closed_loop_{m.name}",
    )  # fmt: skip
    loop.__class__ = ClosedLoop  # the same object; only its printing differs
    return loop


class ClosedLoop(ct.InterconnectedSystem):
    """The closed loop of :func:`build_closed_loop`: python-control's interconnected system
    with a ``str()`` that works.

    python-control 0.10.2's ``InterconnectedSystem.__str__`` raises ``IndexError`` when an
    output of the interconnection is a subsystem's *input* (here ``d_*``, the disturbance
    the vessel receives, ``d(t) + d_extra``): it indexes the subsystems' outputs with the
    position of an input. Reproduced without this project by
    ``print(ct.interconnect([a], inplist=["a.u"], outlist=["a.y", "a.u"], inputs=["w"],
    outputs=["y", "u_seen"]))`` for any one-input ``nlsys`` ``a``. Where the library's text
    fails, this one names the system, its signals and its subsystems instead of listing the
    connection matrix.
    """

    def __str__(self) -> str:
        try:
            return super().__str__()
        except IndexError:
            lines = ct.NonlinearIOSystem.__str__(self).splitlines()
            keep = [ln for ln in lines if not ln.startswith(("Update:", "Output:"))]
            while keep and not keep[-1].strip():
                keep.pop()
            names = ", ".join(sys.name for sys in self.syslist)
            keep.append(f"Subsystems ({len(self.syslist)}): {names}")
            return "\n".join(keep)


def _wiring(observer: bool, monitor: bool, saturated: bool) -> tuple[list, list, list]:
    """``connections``, ``inplist`` and ``outlist`` of the closed loop.

    The measured inputs ``*_m`` of controller and observer are the vessel's state plus
    the noise inputs, and the vessel's ``d_*`` the disturbance plus ``d_extra_*``:
    python-control adds every signal connected to one input. The monitor reads the
    vessel's true pose. With ``saturated`` the controller's ``tau_cmd_*`` pass through
    the actuator block, whose ``tau_*`` drive the vessel and the observer.
    """
    pose, body = list(range(3)), list(range(3, 6))
    readers = {i: ["controller"] for i in pose + body}
    for i in body:
        if observer:
            readers[i].append("observer")
    state = ETA + NU
    connections = [
        [f"{blk}.{MEASURED[i]}", f"vessel.{state[i]}"] for i in pose + body for blk in readers[i]
    ]
    if monitor:
        connections += [[f"monitor.{name}", f"vessel.{name}"] for name in ETA]
    tau, d, d_hat = vector_names("tau"), vector_names("d"), vector_names("d_hat")
    source = "actuator" if saturated else "controller"
    if saturated:
        tau_cmd = vector_names("tau_cmd")
        connections += [[f"actuator.{name}", f"controller.{name}"] for name in tau_cmd]
    connections += [[f"vessel.{name}", f"{source}.{name}"] for name in tau]
    connections += [[f"vessel.{name}", f"disturbance.{name}"] for name in d]
    if observer:
        connections += [[f"observer.{name}", f"{source}.{name}"] for name in tau]
        connections += [[f"controller.{name}", f"observer.{name}"] for name in d_hat]
    inplist = [
        [f"controller.{name}"] + ([f"monitor.{name}"] if monitor else [])
        for name in vector_names("eta_offset")
    ]
    inplist += [[f"{blk}.{MEASURED[i]}" for blk in readers[i]] for i in pose]  # eta_noise
    inplist += [[f"{blk}.{MEASURED[i]}" for blk in readers[i]] for i in body]  # nu_noise
    inplist += [[f"vessel.{name}"] for name in d]  # d_extra
    outlist = [f"vessel.{name}" for name in state] + [f"{source}.{name}" for name in tau]
    outlist += [f"vessel.{name}" for name in d]  # the vessel's input: scale d(t) + d_extra
    if observer:
        outlist += [f"observer.{name}" for name in d_hat]
    if monitor:
        outlist += [f"monitor.{name}" for name in MONITOR_OUTPUTS]
    return connections, inplist, outlist


def prepare(case: Case, settings: SimulationSettings) -> None:
    """Load what :func:`run` of these settings compiles, here, once.

    That is the controller block's compiled law (:func:`~.controller_law`: numba's start-up
    and the law's module, from the disk cache when warm). A later :func:`run` in this
    process, or in a process forked from it, finds it loaded, so forked runs do not each
    pay for it.
    """
    controller_law(case, get_method(settings.controller), settings.observer)


def run(
    case: Case,
    settings: SimulationSettings,
    inputs: Callable[[float], NDArray] | None = None,
) -> Trajectory:
    """Integrate one case with resolved settings (see :func:`ubf_verify.simulation.simulate`).

    Parameters
    ----------
    case, settings
        What to simulate.
    inputs : callable, optional
        ``inputs(t) -> ndarray`` of the 12 closed-loop inputs :data:`LOOP_INPUTS` at
        ``t`` [s] (reference offset, pose and velocity noise, extra disturbance; units
        in :mod:`.names`); default zeros, the paper's loop. It is evaluated at every
        right-hand side and at the output samples, so it must be a deterministic
        function of ``t``.
    """
    # The monitor's outputs feed nothing and the trajectory recomputes them at the
    # samples, so the integrated interconnection leaves that block out.
    clsys = build_closed_loop(case, settings.controller, settings.observer, monitor=False)
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = initial_state(case.eta0, case.nu0, settings.observer)
    jets = jet_evaluator(case)
    s = settings.solver
    user_inputs = inputs
    if case.active_noise is not None:
        inputs = _with_case_noise(case.active_noise, user_inputs)
    if inputs is None:
        zeros = np.zeros(len(LOOP_INPUTS))
        rhs = lambda t, x: clsys.dynamics(t, x, zeros)  # noqa: E731
        event = MarginEvent(jets, settings.stop_at_crossing)
    else:
        rhs = lambda t, x: clsys.dynamics(t, x, _loop_inputs(inputs, t))  # noqa: E731
        event = _MeasuredMarginEvent(jets, settings.stop_at_crossing, inputs)
    started = time.perf_counter()
    # The trajectory is rebuilt from the states, so the interconnection's dynamics are
    # integrated directly (python-control's own right-hand side, with its settling of
    # the static blocks) instead of input_output_response, which evaluates every output
    # again at every sample. The crossing is the solver's terminal event.
    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, settings.t_final), X0,
        method=s.method, t_eval=T, rtol=s.rtol, atol=s.atol, max_step=s.max_step,
        events=step_guard(event, settings),
    )  # fmt: skip
    wall = time.perf_counter() - started

    t = sol.t
    x = sol.y.T
    t_cross = axis_cross = None
    sampled = None
    if user_inputs is not None:  # the case's own noise is the case's, not an input
        sampled = np.array([_loop_inputs(user_inputs, float(ti)) for ti in t]).reshape(-1, 12)
    if sol.t_events[0].size:
        t_cross = float(sol.t_events[0][0])
        pose = sol.y_events[0][0][:3]
        if inputs is not None:
            u = _loop_inputs(inputs, t_cross)
            true, seen = pose - u[0:3], pose + u[3:6] - u[0:3]
            jet = jets(t_cross)
            pose = seen if margin(seen, jet) < margin(true, jet) else true
        axis_cross = crossing_axis(pose, jets(t_cross))
    status = {"wall_time_s": wall, "solver_success": bool(sol.success),
              "solver_message": sol.message, "t_violation": t_cross,
              "axis_violation": axis_cross}  # fmt: skip
    if sampled is None:  # the loop itself at the samples
        return loop_trajectory(case, settings, t, x, **status)
    # the loop's inputs enter the law only here: the numpy law on what it saw
    return build_trajectory(SampledRun.of_states(case, settings, t, x), inputs=sampled, **status)


def _loop_inputs(inputs: Callable[[float], NDArray], t: float) -> NDArray[np.float64]:
    """``inputs(t)`` as 12 finite floats, or a one-line error naming the problem."""
    u = np.asarray(inputs(float(t)), dtype=float)
    if u.shape != (len(LOOP_INPUTS),) or not np.all(np.isfinite(u)):
        raise UserInputError(
            f"closed-loop inputs at t = {t:g} s: expected {len(LOOP_INPUTS)} finite numbers "
            f"({', '.join(LOOP_INPUTS)}), got shape {u.shape}"
            + ("" if u.shape != (len(LOOP_INPUTS),) else " with a non-finite value")
        )
    return u


def _with_case_noise(
    noise: MeasurementNoise, inputs: Callable[[float], NDArray] | None
) -> Callable[[float], NDArray]:
    """``inputs(t)`` (zeros if ``None``) plus the case's noise in ``eta_noise``, ``nu_noise``."""

    def total(t: float) -> NDArray[np.float64]:
        u = np.zeros(len(LOOP_INPUTS)) if inputs is None else _loop_inputs(inputs, t).copy()
        u[3:9] += noise.sample(float(t))
        return u

    return total


class _MeasuredMarginEvent(MarginEvent):
    """The smaller of two margins against the tracked reference ``eta_d + eta_offset``: of
    the true pose (the constraint) and of the pose the law sees, ``eta + eta_noise``."""

    def __init__(self, jets, terminal: bool, inputs: Callable[[float], NDArray]) -> None:
        super().__init__(jets, terminal)
        self._inputs = inputs

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        u = _loop_inputs(self._inputs, t)
        jet = self._jets(float(t))
        true = x[0:3] - u[0:3]
        return min(margin(true, jet), margin(true + u[3:6], jet))
