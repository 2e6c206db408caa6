"""python-control models of the vessel, disturbance, observer, controller and monitor.

Each factory returns a :class:`control.NonlinearIOSystem` with an explicit
``name``, named signals (:mod:`.names`: ``x, y, psi`` for the pose, ``u, v, r`` for
the body velocities, ``tau_u``, ``z1_x``, ...) and ``params``. The systems are thin
wrappers around the kernels of :mod:`ubf_verify.vessel` and
:mod:`ubf_verify.control_law`; signals with equal names are joined by
:func:`control.interconnect` in :mod:`ubf_verify.simulation.reference`.

============  ==================  ===================================  =====================
system        states              inputs                               outputs
============  ==================  ===================================  =====================
vessel        x, y, psi, u, v, r  tau_*, d_*                           x, y, psi, u, v, r
disturbance   --                  d_extra_*                            d_*
observer      x2_hat_*            u, v, r, nu_noise_*, tau_*           d_hat_*
controller    --                  x, y, psi, u, v, r, eta_offset_*,    tau_*
                                  eta_noise_*, nu_noise_*, (d_hat_*)
monitor       --                  x, y, psi, eta_offset_*,             z1_*, E_*, k_l_*,
                                  eta_noise_*                          k_u_*, V1
============  ==================  ===================================  =====================

The controller, the observer and the monitor see the measured state
``eta + eta_noise``, ``nu + nu_noise``; the vessel integrates the true one. The
controller tracks ``eta_d + eta_offset`` (the offset's time derivatives are taken as
zero); the disturbance block outputs ``d(t) + d_extra``, the disturbance acting on
the vessel.
"""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np

from ..barriers import select_bound
from ..control_law import Method, barrier_sum, control_terms, normalised_error
from ..signals import VectorSignal
from ..vessel import VesselParams, vessel_rhs
from .names import ETA, MONITOR_OUTPUTS, NU, no_bound_as_zero, vector_names

__all__ = [
    "vessel_system",
    "disturbance_system",
    "observer_system",
    "controller_system",
    "monitor_system",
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
    disturbance: VectorSignal, name: str = "disturbance"
) -> ct.NonlinearIOSystem:
    """The ocean disturbance ``d(t)`` of Assumption 1 plus the input ``d_extra`` [N, N, N m].

    A static block: input ``d_extra_u, d_extra_v, d_extra_r``, output ``d_u, d_v, d_r``,
    the disturbance acting on the vessel.
    """

    # interconnect evaluates the block several times per instant while it settles.
    last: dict = {"t": None}

    def outfcn(t, x, u, params):
        t = float(t)
        if last["t"] != t:
            last["t"], last["d"] = t, disturbance.jet(t)[0]
        return last["d"] + u

    return ct.nlsys(
        None, outfcn, name=name,
        inputs=vector_names("d_extra"), outputs=vector_names("d"), params={},
    )  # fmt: skip


def observer_system(
    vessel: VesselParams, kappa1: float, name: str = "observer"
) -> ct.NonlinearIOSystem:
    """The simplified disturbance observer of Eq. (24), on the measured velocities.

    ``d_hat = kappa1 (nu_m - x2_hat)``, ``x2_hat_dot = M^-1 (tau + d_hat - C nu_m - D nu_m)``
    with ``nu_m = nu + nu_noise``. The output does not depend on ``tau``, so the loop
    through the controller has no algebraic part.

    Parameters
    ----------
    vessel : VesselParams
        Model the observer uses.
    kappa1 : float
        Observer gain (> 0; Theorem 2 needs > 1) [-].
    """

    def output(x, u, params):
        return float(params["kappa1"]) * (u[:3] + u[3:6] - x)

    def updfcn(t, x, u, params):
        nu_m, tau = u[:3] + u[3:6], u[6:9]
        d_hat = output(x, u, params)
        return vessel.M_inv @ (tau + d_hat - vessel.coriolis_damping(nu_m))

    def outfcn(t, x, u, params):
        return output(x, u, params)

    return ct.nlsys(
        updfcn, outfcn, name=name,
        states=vector_names("x2_hat"),
        inputs=NU + vector_names("nu_noise") + vector_names("tau"),
        outputs=vector_names("d_hat"),
        params={"kappa1": float(kappa1)},
    )  # fmt: skip


def _gain(value) -> np.ndarray:
    """A diagonal gain of the controller's ``params`` (any array_like of 3 numbers)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (3,):
        return value
    return np.asarray(value, dtype=float).reshape(3)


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
) -> ct.NonlinearIOSystem:
    """The static state-feedback law of Eq. (28) (or Eq. (40)) as an I/O system.

    Inputs ``x, y, psi, u, v, r``, ``eta_offset_*``, ``eta_noise_*``, ``nu_noise_*``
    and, with an observer, ``d_hat_*``; output ``tau_u, tau_v, tau_r``. The law sees
    the measured state ``eta + eta_noise``, ``nu + nu_noise`` and tracks
    ``eta_d + eta_offset`` (the offset's derivatives are zero). Gains ``H1``, ``H2``
    (array_like of 3) and ``beta`` are the system's ``params``. The law is finite for
    every input, including the zeros that :func:`control.interconnect` feeds on its
    first provisional pass (see :func:`ubf_verify.control_law.control_terms`).
    ``law(t, u, params) -> tau`` on ``u = [eta, nu, (d_hat)]``, when given, replaces
    :func:`~ubf_verify.control_law.control_terms` (the compiled law of
    :func:`ubf_verify.simulation.compiled.controller_law`, the same formulas) while the
    offset is zero.
    """

    zeros3 = np.zeros(3)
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
        internal = u[:6].any() or (observer and u[15:18].any())
        if not internal and provisional["t"] != t:
            provisional["t"] = t
            return last.get("tau", zeros3)
        provisional["t"] = None
        H1, H2, beta = _gain(params["H1"]), _gain(params["H2"]), float(params["beta"])
        key = (t, u.tobytes(), H1.tobytes(), H2.tobytes(), beta)
        if last.get("key") == key:
            return last["tau"]
        offset = u[6:9]
        noisy = u[9:15].any()
        eta_m = u[:3] + u[9:12] if noisy else u[:3]
        nu_m = u[3:6] + u[12:15] if noisy else u[3:6]
        d_hat = u[15:18] if observer else zeros3
        if law is not None and not offset.any():
            measured = np.concatenate([eta_m, nu_m, d_hat] if observer else [eta_m, nu_m])
            tau = law(t, measured, {"H1": H1, "H2": H2, "beta": beta})
        else:
            ref = np.array(reference.jet(t), dtype=float)
            ref[0] += offset
            tau = control_terms(
                method, vessel, eta_m, nu_m, d_hat, ref, lower.jet(t), upper.jet(t),
                H1, H2, beta,
            ).tau  # fmt: skip
        last["key"], last["tau"] = key, tau
        return tau

    inputs = ETA + NU + vector_names("eta_offset") + vector_names("eta_noise")
    inputs += vector_names("nu_noise")
    if observer:
        inputs += vector_names("d_hat")
    return ct.nlsys(
        None, outfcn, name=name, inputs=inputs, outputs=vector_names("tau"),
        params={
            "H1": np.asarray(H1, float), "H2": np.asarray(H2, float), "beta": float(beta),
        },
    )  # fmt: skip


def monitor_system(
    method: Method,
    reference: VectorSignal,
    lower: VectorSignal,
    upper: VectorSignal,
    name: str = "monitor",
) -> ct.NonlinearIOSystem:
    """The constraint quantities of the law as outputs of a static block.

    Inputs ``x, y, psi``, ``eta_offset_*``, ``eta_noise_*``; outputs (as the law sees
    them: measured pose against ``eta_d + eta_offset``):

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
        z1 = u[:3] + u[6:9] - (reference.jet(t)[0] + u[3:6])
        k_l, k_u = lower.jet(t)[0], upper.jet(t)[0]
        k = select_bound(z1, k_l, k_u)[0]
        V1 = float(barrier_sum(barrier, z1, k, outside="zero"))
        y = np.concatenate([z1, normalised_error(z1, k), no_bound_as_zero(k_l),
                            no_bound_as_zero(k_u), [V1]])  # fmt: skip
        last["key"], last["y"] = key, y
        return y

    return ct.nlsys(
        None, outfcn, name=name,
        inputs=ETA + vector_names("eta_offset") + vector_names("eta_noise"),
        outputs=list(MONITOR_OUTPUTS), params={},
    )  # fmt: skip
