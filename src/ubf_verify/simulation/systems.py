"""python-control models of the vessel, disturbance, observer, controller and monitor.

Each factory returns a :class:`control.NonlinearIOSystem` with an explicit
``name``, named signals (:mod:`.names`: ``x, y, psi`` for the pose, ``u, v, r`` for
the body velocities, ``tau_u``, ``z1_x``, ...) and ``params``. The systems are thin
wrappers around the kernels of :mod:`ubf_verify.vessel` and
:mod:`ubf_verify.control_law`; :func:`~ubf_verify.simulation.reference.build_closed_loop`
joins them with :func:`control.interconnect`.

============  ==================  ===================================  =====================
system        states              inputs                               outputs
============  ==================  ===================================  =====================
vessel        x, y, psi, u, v, r  tau_*, d_*                           x, y, psi, u, v, r
disturbance   --                  --                                   d_*
observer      x2_hat_*            u_m, v_m, r_m, tau_*                 d_hat_*
controller    --                  x_m, y_m, psi_m, u_m, v_m, r_m,      tau_* (tau_cmd_*)
                                  (d_hat_*), eta_offset_*
actuator      --                  tau_cmd_*                            tau_*
monitor       --                  x, y, psi, eta_offset_*              z1_*, E_*, k_l_*,
                                                                       k_u_*, V1
============  ==================  ===================================  =====================

The inputs ``x_m, ..., r_m`` (:data:`MEASURED`) of the controller and the observer are
the measured state: the interconnection feeds them the vessel's state plus the
measurement noise, and the vessel's ``d_*`` the disturbance ``scale d(t)`` plus
``d_extra`` (python-control sums the signals connected to one input), so the noise and
the extra disturbance cost no evaluation. The vessel integrates the true state, and the
monitor reports the true pose against ``eta_d + eta_offset`` (the constraint of Remark 1).
The controller tracks ``eta_d + eta_offset`` (the offset's time derivatives are taken
as zero). The actuator block (saturation, a case's ``[actuator]``) is there only for a
case with limits; the controller's output is then ``tau_cmd_*``, and the observer reads
the applied ``tau_*``.
"""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np

from ..barriers import normalized_error, select_bound
from ..case.uncertainty import Actuator
from ..control_law import Method, barrier_sum, control_terms
from ..signals import VectorSignal
from ..vessel import VesselParams, vessel_rhs
from .loop_parts import observer_output
from .names import ETA, MONITOR_OUTPUTS, NU, no_bound_as_zero, vector_names

#: Inputs of the controller, observer and monitor that carry the measured state.
MEASURED = [f"{n}_m" for n in ETA + NU]

__all__ = [
    "actuator_system",
    "vessel_system",
    "disturbance_system",
    "observer_system",
    "controller_system",
    "monitor_system",
    "MEASURED",
]

def vessel_system(vessel: VesselParams, name: str = "vessel") -> ct.NonlinearIOSystem:
    """The vessel of Eq. (1) as an I/O system.

    States and outputs ``x, y, psi`` [m, m, rad] and ``u, v, r`` [m/s, m/s, rad/s];
    inputs ``tau_u, tau_v, tau_r`` and ``d_u, d_v, d_r`` [N, N, N m].
    """

    def updfcn(t, x, u, params):
        eta_dot, nu_dot = vessel_rhs(vessel, x[:3], x[3:], u[:3], u[3:])
        return np.concatenate([eta_dot, nu_dot])

    def outfcn(t, x, u, params):
        return x

    return ct.nlsys(
        updfcn, outfcn, name=name,
        states=ETA + NU,
        inputs=vector_names("tau") + vector_names("d"),
        outputs=ETA + NU,
        params={},
    )  # fmt: skip


def disturbance_system(
    disturbance: VectorSignal, scale: float = 1.0, name: str = "disturbance"
) -> ct.NonlinearIOSystem:
    """The ocean disturbance ``scale d(t)`` [N, N, N m] as a static source (Assumption 1)."""
    # interconnect evaluates the block several times per instant while it settles.
    last: dict = {"t": None}

    def outfcn(t, x, u, params):
        t = float(t)
        if last["t"] != t:
            last["t"], last["d"] = t, scale * disturbance.jet(t)[0]
        return last["d"]

    return ct.nlsys(
        None, outfcn, name=name, inputs=[], outputs=vector_names("d"), params={}
    )


def observer_system(
    vessel: VesselParams, kappa1: float, name: str = "observer"
) -> ct.NonlinearIOSystem:
    """The simplified disturbance observer of Eq. (24), on the measured velocities.

    ``d_hat = kappa1 (nu_m - x2_hat)``, ``x2_hat_dot = M^-1 (tau + d_hat - C nu_m - D nu_m)``
    with the inputs ``nu_m = [u_m, v_m, r_m]``. The output does not depend on ``tau``, so
    the loop through the controller has no algebraic part.

    Parameters
    ----------
    vessel : VesselParams
        Model the observer uses.
    kappa1 : float
        Observer gain (> 0; Theorem 2 needs > 1) [-].
    """

    def output(x, u, params):
        return observer_output(params["kappa1"], u[:3], x)

    def updfcn(t, x, u, params):
        nu, tau = u[:3], u[3:]
        d_hat = output(x, u, params)
        return vessel.M_inv @ (tau + d_hat - vessel.coriolis_damping(nu))

    def outfcn(t, x, u, params):
        return output(x, u, params)

    return ct.nlsys(
        updfcn, outfcn, name=name,
        states=vector_names("x2_hat"),
        inputs=MEASURED[3:] + vector_names("tau"),
        outputs=vector_names("d_hat"),
        params={"kappa1": float(kappa1)},
    )  # fmt: skip


def _gains(params: dict) -> dict:
    """The controller's ``params`` with ``H1``, ``H2`` as float arrays of 3 (from any
    array_like) and ``beta`` a float; the same dict when they already are."""
    H1, H2 = params["H1"], params["H2"]
    if (
        type(H1) is np.ndarray and H1.dtype == np.float64 and H1.shape == (3,)
        and type(H2) is np.ndarray and H2.dtype == np.float64 and H2.shape == (3,)
        and type(params["beta"]) is float
    ):  # fmt: skip
        return params
    return {
        "H1": np.asarray(H1, dtype=float).reshape(3),
        "H2": np.asarray(H2, dtype=float).reshape(3),
        "beta": float(params["beta"]),
    }


def controller_system(
    method: Method,
    vessel: VesselParams,
    reference: VectorSignal,
    lower: VectorSignal,
    upper: VectorSignal,
    H1,
    H2,
    beta: float = 0.0,
    observer: bool = True,
    name: str = "controller",
    law: Callable[[float, np.ndarray, dict], np.ndarray] | None = None,
    saturated: bool = False,
) -> ct.NonlinearIOSystem:
    """The static state-feedback law of Eq. (28) (or Eq. (40)) as an I/O system.

    Inputs the measured state ``x_m, y_m, psi_m, u_m, v_m, r_m``, with an observer
    ``d_hat_*``, and ``eta_offset_*``; output ``tau_u, tau_v, tau_r``. The law tracks
    ``eta_d + eta_offset`` (the offset's derivatives are zero). Gains ``H1``, ``H2``
    (array_like of 3) and ``beta`` are the system's ``params``. The law is finite for
    every input, including the zeros that :func:`control.interconnect` feeds on its
    first provisional pass (see :func:`ubf_verify.control_law.control_terms`).
    ``law(t, u, params) -> tau`` on ``u = [eta, nu, (d_hat)]``, when given, replaces
    :func:`~ubf_verify.control_law.control_terms` (the compiled law of
    :func:`ubf_verify.simulation.compiled.controller_law`, the same formulas) while the
    offset is zero. With ``saturated`` the output is ``tau_cmd_*``, for
    :func:`actuator_system`.
    """

    zeros3 = np.zeros(3)
    n = 9 if observer else 6  # inputs of the law, before the offset
    # interconnect settles static blocks by repeated passes, the last of which feeds
    # the inputs of the one before; the law is a pure function, so the last
    # evaluation is reused when nothing it depends on changed.
    last: dict = {}
    # The first of those passes feeds every block zeros in the signals of the other
    # blocks (python-control's provisional pass); its outputs are overwritten by the
    # later passes, so the law is not evaluated there. A second such input at the same
    # instant is a real state (the vessel at rest at the origin) and is evaluated.
    provisional: dict = {"t": None}

    def outfcn(t, x, u, params):
        t = float(t)
        if not u[:n].any() and provisional["t"] != t:
            provisional["t"] = t
            return last.get("tau", zeros3)
        provisional["t"] = None
        params = _gains(params)
        key = (t, u.tobytes(), params["H1"].tobytes(), params["H2"].tobytes(), params["beta"])
        if last.get("key") == key:
            return last["tau"]
        offset = u[n:]
        if law is not None and not offset.any():
            tau = law(t, u[:n], params)
        else:
            ref = np.array(reference.jet(t), dtype=float)
            ref[0] += offset
            tau = control_terms(
                method, vessel, u[:3], u[3:6], u[6:9] if observer else zeros3,
                ref, lower.jet(t), upper.jet(t), params["H1"], params["H2"], params["beta"],
            ).tau  # fmt: skip
        last["key"], last["tau"] = key, tau
        return tau

    inputs = MEASURED + (vector_names("d_hat") if observer else []) + vector_names("eta_offset")
    return ct.nlsys(
        None, outfcn, name=name, inputs=inputs,
        outputs=vector_names("tau_cmd" if saturated else "tau"),
        params={
            "H1": np.asarray(H1, float), "H2": np.asarray(H2, float), "beta": float(beta),
        },
    )  # fmt: skip


def actuator_system(actuator: Actuator, name: str = "actuator") -> ct.NonlinearIOSystem:
    """Saturation of each channel, ``tau = clip(tau_cmd, -tau_max, tau_max)`` [N, N, N m].

    Inputs ``tau_cmd_u, tau_cmd_v, tau_cmd_r``; outputs ``tau_u, tau_v, tau_r``
    (:class:`~ubf_verify.case.uncertainty.Actuator`).
    """

    def outfcn(t, x, u, params):
        return actuator.saturate(u)

    return ct.nlsys(
        None, outfcn, name=name, inputs=vector_names("tau_cmd"), outputs=vector_names("tau"),
        params={},
    )  # fmt: skip


def monitor_system(
    method: Method,
    reference: VectorSignal,
    lower: VectorSignal,
    upper: VectorSignal,
    name: str = "monitor",
) -> ct.NonlinearIOSystem:
    """The constraint quantities of the law as outputs of a static block.

    Inputs the vessel's true pose ``x, y, psi`` and ``eta_offset_*``; outputs of the true
    pose against the tracked reference ``eta_d + eta_offset`` (the constraint; the law
    itself sees the measured pose ``eta + eta_noise``):

    - ``z1_x, z1_y, z1_psi``: position error of Eq. (4) [m, m, rad];
    - ``E_x, E_y, E_psi``: normalised error ``z1_i / k_i`` of Eq. (7) [-] (0 on an axis
      without the active bound);
    - ``k_l_*``, ``k_u_*``: the bound magnitudes [m, m, rad], **0 for no bound** (a
      bound is otherwise positive);
    - ``V1``: ``sum_i V(z1_i, k_i)`` of the method's barrier [-]; an axis outside the
      constraint set of a barrier defined only there counts as at ``z1_i = 0`` (the
      law's convention, :func:`~ubf_verify.control_law.control_terms`), while its
      ``|E_i| >= 1`` shows the crossing.

    Every output is finite: python-control's interconnection multiplies all outputs
    by its connection matrix, where one ``inf`` (``inf * 0``) would turn every signal
    of the loop into NaN. Nothing in the loop reads these outputs, so the block does not
    change its dynamics.
    """
    barrier = method.barrier
    last: dict = {}

    def outfcn(t, x, u, params):
        t = float(t)
        key = (t, u.tobytes())
        if last.get("key") == key:
            return last["y"]
        z1 = u[:3] - (reference.jet(t)[0] + u[3:6])
        k_l, k_u = lower.jet(t)[0], upper.jet(t)[0]
        k = select_bound(z1, k_l, k_u)[0]
        V1 = float(barrier_sum(barrier, z1, k, outside="zero"))
        y = np.concatenate([z1, normalized_error(z1, k), no_bound_as_zero(k_l),
                            no_bound_as_zero(k_u), [V1]])  # fmt: skip
        last["key"], last["y"] = key, y
        return y

    return ct.nlsys(
        None, outfcn, name=name,
        inputs=ETA + vector_names("eta_offset"), outputs=list(MONITOR_OUTPUTS), params={},
    )  # fmt: skip
