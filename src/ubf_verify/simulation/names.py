"""Names and units of the closed loop's signals, one scheme everywhere.

The python-control blocks (:mod:`.systems`), the closed loop (:mod:`.reference`),
``trajectory.csv``, :meth:`~.trajectory.Trajectory.to_response`,
:meth:`~.trajectory.Trajectory.to_dataframe` and the figures use these names.
A vector quantity in the earth frame carries the pose axes ``x, y, psi``; one in the
body frame the body axes ``u, v, r`` (surge, sway, yaw)::

    pose eta = [x, y, psi]        [m, m, rad]
    body velocities nu = [u, v, r] [m/s, m/s, rad/s]
    tau = [tau_u, tau_v, tau_r]   [N, N, N m]      (likewise tau_cmd_*, d_*, d_hat_*,
                                                    d_extra_*)
    z1 = [z1_x, z1_y, z1_psi]     [m, m, rad]      (likewise eta_d_*, eta_offset_*,
                                                    eta_noise_*, k_l_*, k_u_*; E_* [-])
    z2 = [z2_u, z2_v, z2_r]       [m/s, m/s, rad/s] (likewise nu_noise_*, x2_hat_*)
    V1, V2                        [-]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..signals import AXES

__all__ = [
    "POSE_AXES",
    "BODY_AXES",
    "POSE_UNITS",
    "VELOCITY_UNITS",
    "FORCE_UNITS",
    "ETA",
    "NU",
    "vector_names",
    "VECTORS",
    "UNITS",
    "units_of",
    "LOOP_INPUTS",
    "MONITOR_OUTPUTS",
    "loop_outputs",
    "loop_states",
    "no_bound_as_zero",
]

#: Axes of an earth-frame vector (the pose ``eta``): :data:`ubf_verify.signals.AXES`.
POSE_AXES = AXES
#: Axes of a body-frame vector (surge, sway, yaw; the velocities ``nu``).
BODY_AXES = ("u", "v", "r")
POSE_UNITS = ("m", "m", "rad")
VELOCITY_UNITS = ("m/s", "m/s", "rad/s")
FORCE_UNITS = ("N", "N", "N m")
_NONE = ("-", "-", "-")

#: Vector quantities by their stem: (axes, units per axis). The pose and the body
#: velocities are named by their axes alone (``x``, ``u``), every other one
#: ``stem_axis``.
VECTORS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "eta": (POSE_AXES, POSE_UNITS),
    "nu": (BODY_AXES, VELOCITY_UNITS),
    "eta_d": (POSE_AXES, POSE_UNITS),
    "z1": (POSE_AXES, POSE_UNITS),
    "z2": (BODY_AXES, VELOCITY_UNITS),
    "E": (POSE_AXES, _NONE),
    "k_l": (POSE_AXES, POSE_UNITS),
    "k_u": (POSE_AXES, POSE_UNITS),
    "tau": (BODY_AXES, FORCE_UNITS),
    "tau_cmd": (BODY_AXES, FORCE_UNITS),
    "d": (BODY_AXES, FORCE_UNITS),
    "d_hat": (BODY_AXES, FORCE_UNITS),
    "x2_hat": (BODY_AXES, VELOCITY_UNITS),
    "eta_offset": (POSE_AXES, POSE_UNITS),
    "eta_noise": (POSE_AXES, POSE_UNITS),
    "nu_noise": (BODY_AXES, VELOCITY_UNITS),
    "d_extra": (BODY_AXES, FORCE_UNITS),
}

#: Units of the scalar signals.
_SCALARS = {"t": "s", "V1": "-", "V2": "-"}


def vector_names(stem: str) -> list[str]:
    """Signal names of the vector ``stem`` (a key of :data:`VECTORS`): ``z1 -> z1_x, ...``."""
    axes = VECTORS[stem][0]
    if stem in ("eta", "nu"):
        return list(axes)
    return [f"{stem}_{a}" for a in axes]


#: ``["x", "y", "psi"]`` and ``["u", "v", "r"]``.
ETA = vector_names("eta")
NU = vector_names("nu")

#: Unit of every signal name.
UNITS: dict[str, str] = dict(_SCALARS)
for _stem, (_axes, _units) in VECTORS.items():
    UNITS.update(zip(vector_names(_stem), _units, strict=True))


def units_of(names: list[str]) -> dict[str, str]:
    """``{name: unit}`` of the given signal names."""
    return {n: UNITS[n] for n in names}


#: Inputs of the closed loop (:func:`~.reference.build_closed_loop`), in order: an
#: additive reference offset, the measurement noise of the pose and the velocities,
#: an extra disturbance on the vessel. All zero leaves the loop as in the paper.
LOOP_INPUTS = (
    vector_names("eta_offset")
    + vector_names("eta_noise")
    + vector_names("nu_noise")
    + vector_names("d_extra")
)


def loop_states(observer: bool) -> list[str]:
    """States of the closed loop: ``x, y, psi, u, v, r`` (and ``x2_hat_*``)."""
    return ETA + NU + (vector_names("x2_hat") if observer else [])


def loop_outputs(observer: bool) -> list[str]:
    """Outputs of the closed loop, in order.

    ``x, y, psi, u, v, r``, ``tau_*``, ``d_*`` (and ``d_hat_*``), then the monitor's
    ``z1_*``, ``E_*``, ``k_l_*``, ``k_u_*``, ``V1``.
    """
    names = ETA + NU + vector_names("tau") + vector_names("d")
    if observer:
        names += vector_names("d_hat")
    return names + MONITOR_OUTPUTS


#: Outputs of the monitor block (:func:`~.systems.monitor_system`), in order.
MONITOR_OUTPUTS = (
    vector_names("z1") + vector_names("E") + vector_names("k_l") + vector_names("k_u") + ["V1"]
)


def no_bound_as_zero(k: ArrayLike) -> NDArray[np.float64]:
    """Bound magnitudes [m or rad] with an absent bound (``inf``) as 0.

    The form of ``k_l_*``, ``k_u_*`` in python-control signals (the closed loop's outputs
    and :meth:`~.trajectory.Trajectory.to_response`), which must be finite; a bound is
    otherwise positive, so 0 is unambiguous.
    """
    k = np.asarray(k, float)
    return np.where(np.isfinite(k), k, 0.0)
