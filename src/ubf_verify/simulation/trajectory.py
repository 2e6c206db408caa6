"""A simulated run: every signal of the closed loop on the output grid.

:func:`build_trajectory` recomputes the controller's intermediates from the
integrated states with the same kernels the controller ran
(:func:`ubf_verify.control_law.control_terms`, batched over time), so the
stored ``tau``, ``z2`` and ``Upsilon`` are exactly what was applied.
Arrays have time along the first axis.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..case import Case
from ..control_law import control_terms
from ..files import atomic_write
from .layout import AXES
from .settings import SimulationSettings

__all__ = ["Trajectory", "build_trajectory", "AXES", "CSV_COLUMNS"]
_POS_UNITS = ("m", "m", "rad")
_VEL_UNITS = ("m/s", "m/s", "rad/s")
_FORCE_UNITS = ("N", "N", "N m")

#: Vector signals written to CSV: (attribute, column stem, units per axis).
CSV_COLUMNS = (
    ("eta", "eta", _POS_UNITS),
    ("nu", "nu", _VEL_UNITS),
    ("eta_d", "eta_d", _POS_UNITS),
    ("z1", "z1", _POS_UNITS),
    ("z2", "z2", _VEL_UNITS),
    ("E", "E", ("-", "-", "-")),
    ("k_lower", "k_lower", _POS_UNITS),
    ("k_upper", "k_upper", _POS_UNITS),
    ("tau", "tau", _FORCE_UNITS),
    ("d", "d", _FORCE_UNITS),
    ("d_hat", "d_hat", _FORCE_UNITS),
)


@dataclass
class Trajectory:
    """Signals of one closed-loop run, time along the first axis.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s].
    eta, eta_d : ndarray, shape (N, 3)
        Pose and desired pose ``[x, y, psi]`` [m, m, rad].
    nu : ndarray, shape (N, 3)
        Body velocities ``[u, v, r]`` [m/s, m/s, rad/s].
    z1, z2 : ndarray, shape (N, 3)
        Position error [m, m, rad] and velocity error [m/s, m/s, rad/s], Eq. (4).
    E : ndarray, shape (N, 3)
        Normalised error ``z1_i / k_i``, Eq. (7) [-].
    k_lower, k_upper : ndarray, shape (N, 3)
        Bound magnitudes ``k_l``, ``k_u`` (``inf`` for no bound) [m, m, rad].
    tau, d, d_hat : ndarray, shape (N, 3)
        Control input, disturbance and its estimate [N, N, N m] (``d_hat`` zero
        without the observer).
    alpha, Upsilon, n, Hbar1 : ndarray, shape (N, 3)
        Virtual control, barrier gradient, Remark 3 term and bound-rate gain.
    V1, V2 : ndarray, shape (N,)
        ``sum_i V_i`` of the method's barrier and the Theorem 2 function
        ``V1 + z2^T M z2 / 2 + d_tilde^T M d_tilde / 2`` (``d_tilde = d - d_hat``).
    case, settings
        What produced the run.
    wall_time_s : float
        Wall-clock time of the integration [s].
    t_violation, axis_violation
        First constraint crossing (time [s], axis index), or ``None``.
    """

    t: NDArray
    eta: NDArray
    nu: NDArray
    eta_d: NDArray
    z1: NDArray
    z2: NDArray
    E: NDArray
    k_lower: NDArray
    k_upper: NDArray
    tau: NDArray
    d: NDArray
    d_hat: NDArray
    alpha: NDArray
    Upsilon: NDArray
    n: NDArray
    Hbar1: NDArray
    V1: NDArray
    V2: NDArray
    case: Case
    settings: SimulationSettings
    x2_hat: NDArray | None = None
    wall_time_s: float = 0.0
    solver_success: bool = True
    solver_message: str | None = None
    t_violation: float | None = None
    axis_violation: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def violated(self) -> bool:
        """Whether ``|E_i| >= 1`` was reached on some axis."""
        return self.t_violation is not None

    @property
    def observer(self) -> bool:
        return self.settings.observer

    @property
    def method(self) -> str:
        """Id of the controller (``settings.controller.name``)."""
        return self.settings.controller.name

    def metrics(self) -> dict[str, Any]:
        """Summary numbers of the run (:func:`ubf_verify.simulation.metrics.trajectory_metrics`)."""
        # metrics are computed from a trajectory, so that module sits above this one.
        from .metrics import trajectory_metrics

        return trajectory_metrics(self)

    def to_csv(self, path: str | Path) -> Path:
        """Write every signal, one column per component, units in the header.

        The file is written atomically: it appears whole or not at all.
        """
        header = ["t [s]"]
        cols = [self.t]
        for attr, stem, units in CSV_COLUMNS:
            arr = getattr(self, attr)
            for i, axis in enumerate(AXES):
                header.append(f"{stem}_{axis} [{units[i]}]")
                cols.append(arr[:, i])
        header += ["V1 [-]", "V2 [-]"]
        cols += [self.V1, self.V2]
        data = np.column_stack(cols)

        def write(fh):
            w = csv.writer(fh)
            w.writerow(header)
            for row in data:
                # repr keeps full precision and writes inf, -inf and nan as themselves;
                # inf appears only in the bound columns, where it means "no bound".
                w.writerow([repr(float(v)) for v in row])

        return atomic_write(path, write)


def build_trajectory(
    case: Case,
    settings: SimulationSettings,
    t: NDArray,
    eta: NDArray,
    nu: NDArray,
    x2_hat: NDArray | None,
    *,
    wall_time_s: float = 0.0,
    solver_success: bool = True,
    solver_message: str | None = None,
    t_violation: float | None = None,
    axis_violation: int | None = None,
) -> Trajectory:
    """Assemble a :class:`Trajectory` from integrated states.

    Parameters
    ----------
    case, settings
        What was simulated.
    t : ndarray, shape (N,)
        Sample times [s].
    eta, nu : ndarray, shape (N, 3)
        Vessel states.
    x2_hat : ndarray, shape (N, 3) or None
        Observer state (``None`` without the observer).
    """
    method = settings.controller
    t = np.asarray(t, float)
    ref = case.reference.jet(t)
    lower = case.lower.jet(t)
    upper = case.upper.jet(t)
    d = case.disturbance.jet(t)[:, 0, :]
    if x2_hat is not None:
        d_hat = case.gains.kappa1 * (nu - x2_hat)
    else:
        d_hat = np.zeros_like(nu)
    g = case.gains
    terms = control_terms(
        method, case.vessel, eta, nu, d_hat, ref, lower, upper, g.H1, g.H2, g.beta
    )
    E = terms.E
    if t_violation is None and not np.all(terms.inside):
        # Crossing seen in the samples (runs that continue past it): interpolate
        # the margin 1 - max|E| between the last sample inside and the first outside.
        j = int(np.argmin(terms.inside))
        axis_violation = int(np.argmax(np.abs(E[j])))
        if j == 0:
            t_violation = float(t[0])
        else:
            m0 = 1.0 - np.abs(E[j - 1, axis_violation])
            m1 = 1.0 - np.abs(E[j, axis_violation])
            frac = m0 / (m0 - m1) if m0 != m1 else 1.0
            t_violation = float(t[j - 1] + frac * (t[j] - t[j - 1]))

    # Barrier runs end at a crossing, so every sample is inside the set; the
    # quadratic function, the only one that runs on, is defined everywhere.
    V1 = np.sum(method.barrier.V(terms.z1, terms.k), axis=-1)
    M = case.vessel.M
    d_tilde = d - d_hat
    V2 = (
        V1
        + 0.5 * np.einsum("ni,ij,nj->n", terms.z2, M, terms.z2)
        + 0.5 * np.einsum("ni,ij,nj->n", d_tilde, M, d_tilde)
    )
    return Trajectory(
        t=t, eta=eta, nu=nu, eta_d=ref[:, 0, :], z1=terms.z1, z2=terms.z2, E=E,
        k_lower=lower[:, 0, :], k_upper=upper[:, 0, :], tau=terms.tau, d=d, d_hat=d_hat,
        alpha=terms.alpha, Upsilon=terms.Upsilon, n=terms.n, Hbar1=terms.Hbar1,
        V1=V1, V2=V2, case=case, settings=settings, x2_hat=x2_hat,
        wall_time_s=wall_time_s, solver_success=solver_success,
        solver_message=solver_message, t_violation=t_violation,
        axis_violation=axis_violation,
    )  # fmt: skip
