"""python-control models of the vessel, disturbance, observer and controllers.

Each factory returns a :class:`control.NonlinearIOSystem` with an explicit
``name``, named vector signals (``eta[0]``, ``eta[1]``, ``eta[2]`` and so on)
and ``params``. The systems are thin wrappers around the kernels of
:mod:`ubf_verify.vessel` and :mod:`ubf_verify.control_law`; signals with equal
names are joined by :func:`control.interconnect` in
:mod:`ubf_verify.simulation.reference`.

============  ==========================  ===================  ==================
system        states                      inputs               outputs
============  ==========================  ===================  ==================
vessel        eta[3], nu[3]               tau[3], d[3]         eta[3], nu[3]
disturbance   --                          --                   d[3]
observer      x2_hat[3]                   nu[3], tau[3]        d_hat[3]
controller    --                          eta[3], nu[3]        tau[3]
                                          (d_hat[3])
============  ==========================  ===================  ==================
"""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np

from ..control_law import Method, control_terms
from ..signals import VectorSignal
from ..vessel import VesselParams, vessel_rhs

__all__ = [
    "signal_names",
    "vessel_system",
    "disturbance_system",
    "observer_system",
    "controller_system",
]


def signal_names(base: str, n: int = 3) -> list[str]:
    """``["base[0]", ..., "base[n-1]"]``: python-control's vector signal names."""
    return [f"{base}[{i}]" for i in range(n)]


def vessel_system(vessel: VesselParams, name: str = "vessel") -> ct.NonlinearIOSystem:
    """The vessel of Eq. (1) as an I/O system.

    States ``eta`` [m, m, rad] and ``nu`` [m/s, m/s, rad/s]; inputs ``tau`` and
    ``d`` [N, N, N m]; outputs ``eta`` and ``nu``.
    """

    def updfcn(t, x, u, params):
        eta_dot, nu_dot = vessel_rhs(vessel, x[:3], x[3:], u[:3], u[3:])
        return np.concatenate([eta_dot, nu_dot])

    def outfcn(t, x, u, params):
        return x

    return ct.nlsys(
        updfcn, outfcn, name=name,
        states=signal_names("eta") + signal_names("nu"),
        inputs=signal_names("tau") + signal_names("d"),
        outputs=signal_names("eta") + signal_names("nu"),
        params={},
    )  # fmt: skip


def disturbance_system(
    disturbance: VectorSignal, name: str = "disturbance"
) -> ct.NonlinearIOSystem:
    """The ocean disturbance ``d(t)`` [N, N, N m] as a static source (Assumption 1)."""

    def outfcn(t, x, u, params):
        return disturbance.jet(float(t))[0]

    return ct.nlsys(
        None, outfcn, name=name, inputs=[], outputs=signal_names("d"), params={}
    )


def observer_system(
    vessel: VesselParams, kappa1: float, name: str = "observer"
) -> ct.NonlinearIOSystem:
    """The simplified disturbance observer of Eq. (24).

    ``d_hat = kappa1 (nu - x2_hat)``, ``x2_hat_dot = M^-1 (tau + d_hat - C nu - D nu)``.
    The output does not depend on ``tau``, so the loop through the controller
    has no algebraic part.

    Parameters
    ----------
    vessel : VesselParams
        Model the observer uses.
    kappa1 : float
        Observer gain (> 0; Theorem 2 needs > 1) [-].
    """

    def output(x, u, params):
        return params["kappa1"] * (u[:3] - x)

    def updfcn(t, x, u, params):
        nu, tau = u[:3], u[3:]
        d_hat = output(x, u, params)
        return vessel.M_inv @ (tau + d_hat - vessel.coriolis_damping(nu))

    def outfcn(t, x, u, params):
        return output(x, u, params)

    return ct.nlsys(
        updfcn, outfcn, name=name,
        states=signal_names("x2_hat"),
        inputs=signal_names("nu") + signal_names("tau"),
        outputs=signal_names("d_hat"),
        params={"kappa1": float(kappa1)},
    )  # fmt: skip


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

    Inputs ``eta``, ``nu`` and, with an observer, ``d_hat``; output ``tau``.
    Gains ``H1``, ``H2`` and ``beta`` are the system's ``params``. The law is
    finite for every input, including the zeros that
    :func:`control.interconnect` feeds on its first provisional pass (see
    :func:`ubf_verify.control_law.control_terms`). ``law(t, u, params) -> tau``, when
    given, replaces :func:`~ubf_verify.control_law.control_terms` (the compiled law of
    :func:`ubf_verify.simulation.compiled.controller_law`, the same formulas).
    """

    zeros3 = np.zeros(3)
    # interconnect settles static blocks by repeated passes, the last of which feeds
    # the inputs of the one before; the law is a pure function, so the last
    # evaluation is reused when nothing it depends on changed.
    last: dict = {}
    # The first of those passes feeds every block zeros (python-control's provisional
    # pass); its outputs are overwritten by the later passes, so the law is not
    # evaluated there. A second all-zero input at the same instant is a real state
    # (the vessel at rest at the origin) and is evaluated.
    provisional: dict = {"t": None}

    def outfcn(t, x, u, params):
        t = float(t)
        if not u.any() and provisional["t"] != t:
            provisional["t"] = t
            return last.get("tau", zeros3)
        provisional["t"] = None
        key = (t, u.tobytes(), params["H1"].tobytes(), params["H2"].tobytes(), params["beta"])
        if last.get("key") == key:
            return last["tau"]
        if law is not None:
            tau = law(t, u, params)
        else:
            d_hat = u[6:9] if observer else zeros3
            tau = control_terms(
                method, vessel, u[:3], u[3:6], d_hat,
                reference.jet(t), lower.jet(t), upper.jet(t),
                params["H1"], params["H2"], params["beta"],
            ).tau  # fmt: skip
        last["key"], last["tau"] = key, tau
        return tau

    inputs = signal_names("eta") + signal_names("nu")
    if observer:
        inputs += signal_names("d_hat")
    return ct.nlsys(
        None, outfcn, name=name, inputs=inputs, outputs=signal_names("tau"),
        params={
            "H1": np.asarray(H1, float), "H2": np.asarray(H2, float), "beta": float(beta),
        },
    )  # fmt: skip
