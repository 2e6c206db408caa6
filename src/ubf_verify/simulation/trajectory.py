"""A simulated run: every signal of the closed loop on the output grid.

:func:`build_trajectory` recomputes the controller's intermediates from the
integrated states with the same kernels the controller ran
(:func:`ubf_verify.control_law.control_terms`, batched over time), so the
stored ``tau``, ``z2`` and ``Upsilon`` are exactly what was applied.
Arrays have time along the first axis. Signal names and units (CSV columns,
:meth:`Trajectory.to_response`, :meth:`Trajectory.to_dataframe`) follow
:mod:`.names`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..barriers import normalized_error, select_bound
from ..case import Case
from ..control_law import barrier_sum, control_terms
from ..files import atomic_write
from .layout import AXES, ETA, NU, X2_HAT
from .loop_parts import observer_output
from .metrics import trajectory_metrics
from .names import (
    LOOP_INPUTS,
    UNITS,
    loop_outputs,
    loop_states,
    no_bound_as_zero,
    vector_names,
)
from .settings import SimulationSettings

if TYPE_CHECKING:
    import control
    import pandas

__all__ = [
    "AXES",
    "CSV_COLUMNS",
    "LAW_SIGNALS",
    "SampledRun",
    "Trajectory",
    "assemble_trajectory",
    "build_trajectory",
]

#: Vector signals written to CSV, in order: (attribute, stem of the names in :mod:`.names`).
CSV_COLUMNS = (
    ("eta", "eta"),
    ("nu", "nu"),
    ("eta_d", "eta_d"),
    ("z1", "z1"),
    ("z2", "z2"),
    ("E", "E"),
    ("k_lower", "k_l"),
    ("k_upper", "k_u"),
    ("tau", "tau"),
    ("d", "d"),
    ("d_hat", "d_hat"),
)

_PANDAS_MISSING = (
    "Trajectory.to_dataframe needs pandas, an optional dependency: pip install 'ubf-verify[pandas]'"
)


@dataclass
class Trajectory:
    """Signals of one closed-loop run, time along the first axis.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s].
    eta, eta_d : ndarray, shape (N, 3)
        Pose ``[x, y, psi]`` [m, m, rad] and the desired pose the law tracked
        (``eta_d + eta_offset``).
    nu : ndarray, shape (N, 3)
        Body velocities ``[u, v, r]`` [m/s, m/s, rad/s].
    z1, z2 : ndarray, shape (N, 3)
        Position error [m, m, rad] and velocity error [m/s, m/s, rad/s], Eq. (4), of the
        true state (the law itself saw ``eta + eta_noise``, ``nu + nu_noise``).
    E : ndarray, shape (N, 3)
        Normalised error ``z1_i / k_i``, Eq. (7) [-].
    k_lower, k_upper : ndarray, shape (N, 3)
        Bound magnitudes ``k_l``, ``k_u`` (``inf`` for no bound) [m, m, rad].
    tau, d, d_hat : ndarray, shape (N, 3)
        Applied control input (after the actuator's saturation, if the case has one),
        disturbance acting on the vessel (``d(t) + d_extra``) and its estimate
        [N, N, N m] (``d_hat`` zero without the observer).
    alpha, Upsilon, n, Hbar1 : ndarray, shape (N, 3)
        Virtual control, barrier gradient, Remark 3 term and bound-rate gain, as the
        controller computed them (from the measured state when the case has noise).
    V1, V2 : ndarray, shape (N,)
        ``sum_i V_i`` of the method's barrier and the Theorem 2 function
        ``V1 + z2^T M z2 / 2 + d_tilde^T M d_tilde / 2`` (``d_tilde = d - d_hat``).
    case, settings
        What produced the run.
    wall_time_s : float
        Wall-clock time of the integration [s].
    t_violation, axis_violation
        First constraint crossing (time [s], axis index), or ``None``.
    inputs : ndarray, shape (N, 12) or None
        The closed-loop inputs :data:`~.names.LOOP_INPUTS` at the samples, ``None``
        when they were zero (every backend but ``reference`` with ``inputs``).
    tau_cmd : ndarray, shape (N, 3) or None
        The law's command before saturation [N, N, N m] (``None``: the case has no
        actuator limits, so it equals ``tau``).

    Notes
    -----
    ``z1``, ``E``, ``V1`` and the crossing are of the true pose against the tracked
    reference ``eta_d`` (the case's plus the loop's ``eta_offset``: an offset moves the
    reference and its constraint set with it); with measurement noise (the case's,
    :mod:`ubf_verify.case.uncertainty`, or the loop's noise inputs) the controller saw
    ``eta + n_eta`` and ``nu + n_nu``, and ``z2 = nu - alpha`` is the true velocity's
    error to the ``alpha`` it computed.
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
    inputs: NDArray | None = None
    tau_cmd: NDArray | None = None

    @property
    def violated(self) -> bool:
        """Whether ``|E_i| >= 1`` was reached on some axis."""
        return self.t_violation is not None

    def __repr__(self) -> str:
        """One line: case, controller, observer, backend, samples, horizon and outcome."""
        t = self.t
        span = f"t = {t[0]:g}..{t[-1]:g} s" if len(t) else "no samples"
        if self.violated:
            outcome = (f"bound crossed on {AXES[self.axis_violation]} at "
                       f"t = {self.t_violation:.4g} s")  # fmt: skip
        else:
            outcome = "constraints kept"
        solver = "" if self.solver_success else f", solver failed: {self.solver_message}"
        return (f"<Trajectory {self.case.name} / {self.method_id} "
                f"({'with' if self.observer else 'without'} observer), backend "
                f"{self.settings.backend}: {len(t)} samples, {span}; {outcome}; "
                f"wall {self.wall_time_s:.3g} s{solver}>")  # fmt: skip

    @property
    def observer(self) -> bool:
        """Whether the disturbance observer (24) was in the loop (``settings.observer``)."""
        return self.settings.observer

    @property
    def method(self) -> str:
        """Id of the controller (``settings.controller.name``)."""
        return self.settings.controller.name

    @property
    def method_id(self) -> str:
        """The method id of the run, as ``--method`` takes it (``pbf-noobs``): the controller
        with this run's observer setting (the ``method`` of :meth:`metrics`)."""
        from ..methods.registry import choice_id

        return choice_id(self.settings.controller, self.settings.observer)

    def metrics(self) -> dict[str, Any]:
        """Summary numbers of the run (:func:`ubf_verify.simulation.metrics.trajectory_metrics`)."""
        return trajectory_metrics(self)

    def signals(self) -> dict[str, NDArray]:
        """Every signal by its name (:mod:`.names`), each of shape (N,), in CSV order.

        The pose and velocities, ``eta_d_*``, ``z1_*``, ``z2_*``, ``E_*``, ``k_l_*``,
        ``k_u_*``, ``tau_*``, ``d_*``, ``d_hat_*``, ``V1``, ``V2``, then ``x2_hat_*``
        with the observer and the inputs ``eta_offset_*``, ..., ``d_extra_*`` (zeros
        unless the run had inputs). ``k_l_*``, ``k_u_*`` are ``inf`` for no bound.
        """
        out: dict[str, NDArray] = {}
        for attr, stem in CSV_COLUMNS:
            arr = getattr(self, attr)
            for i, name in enumerate(vector_names(stem)):
                out[name] = arr[:, i]
        out["V1"], out["V2"] = self.V1, self.V2
        if self.x2_hat is not None:
            for i, name in enumerate(vector_names("x2_hat")):
                out[name] = self.x2_hat[:, i]
        inputs = self.inputs if self.inputs is not None else np.zeros((self.t.size, 12))
        for i, name in enumerate(LOOP_INPUTS):
            out[name] = inputs[:, i]
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write every signal, one column per component, units in the header.

        Columns ``t [s]`` and those of :meth:`signals` (``x [m]``, ..., ``V2 [-]``); the
        observer state and the inputs only where the run had them. The file is written
        atomically: it appears whole or not at all.
        """
        signals = self.signals()
        names = [n for n in signals if n not in LOOP_INPUTS and not n.startswith("x2_hat")]
        if self.inputs is not None:
            names += list(LOOP_INPUTS)
        header = ["t [s]"] + [f"{n} [{UNITS[n]}]" for n in names]
        data = np.column_stack([self.t] + [signals[n] for n in names])

        def write(fh):
            w = csv.writer(fh)
            w.writerow(header)
            for row in data:
                # repr keeps full precision and writes inf, -inf and nan as themselves;
                # inf appears only in the bound columns, where it means "no bound".
                w.writerow([repr(float(v)) for v in row])

        return atomic_write(path, write)

    def to_response(self) -> control.TimeResponseData:
        """The run as python-control's :class:`control.TimeResponseData`.

        Signals named as the closed loop of
        :func:`~ubf_verify.simulation.reference.build_closed_loop`: states
        ``x, y, psi, u, v, r`` (and ``x2_hat_*``), inputs :data:`~.names.LOOP_INPUTS`,
        outputs :func:`~.names.loop_outputs` (``x, ..., r``, ``tau_*``, ``d_*``,
        ``d_hat_*``, ``z1_*``, ``E_*``, ``k_l_*``, ``k_u_*``, ``V1``); units in
        :mod:`.names`. Built from the sampled arrays, so it is the same for every
        backend. ``k_l_*``/``k_u_*`` are 0 on an axis without that bound, as in the
        closed loop's outputs (python-control signals must be finite;
        :func:`~.names.no_bound_as_zero`).
        """
        import control as ct

        signals = self.signals()
        for name in vector_names("k_l") + vector_names("k_u"):
            signals[name] = no_bound_as_zero(signals[name])
        observer = self.x2_hat is not None
        outputs = loop_outputs(observer)
        states = loop_states(observer)
        g = self.case.gains
        return ct.TimeResponseData(
            self.t,
            np.array([signals[n] for n in outputs]),
            np.array([signals[n] for n in states]),
            np.array([signals[n] for n in LOOP_INPUTS]),
            output_labels=outputs, state_labels=states, input_labels=list(LOOP_INPUTS),
            title=f"{self.case.name}, {self.method}", sysname=f"closed_loop_{self.method}",
            params={"H1": np.asarray(g.H1, float), "H2": np.asarray(g.H2, float),
                    "beta": float(g.beta), "kappa1": float(g.kappa1)},
            success=self.solver_success, message=self.solver_message,
        )  # fmt: skip

    def to_dataframe(self) -> pandas.DataFrame:
        """Every signal of :meth:`signals` as a :class:`pandas.DataFrame`.

        One column per signal, index ``t`` [s]; ``df.attrs["units"]`` maps every column
        (and ``"t"``) to its unit. Needs the optional dependency pandas
        (``pip install 'ubf-verify[pandas]'``).

        Raises
        ------
        ImportError
            pandas is not installed.
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError(_PANDAS_MISSING) from exc
        signals = self.signals()
        df = pd.DataFrame(signals, index=pd.Index(self.t, name="t"))
        df.attrs["units"] = {"t": UNITS["t"], **{n: UNITS[n] for n in signals}}
        return df


class SampledRun(NamedTuple):
    """What was simulated and its integrated states at the output samples.

    What :func:`build_trajectory` and :func:`assemble_trajectory` build a
    :class:`Trajectory` on; :meth:`of_states` splits the loop's state vector.

    Attributes
    ----------
    case : Case
        What was simulated.
    settings : SimulationSettings
        Controller, observer setting and solver of the run.
    t : ndarray, shape (N,)
        Sample times [s].
    eta, nu : ndarray, shape (N, 3)
        Poses [m, m, rad] and body velocities [m/s, m/s, rad/s].
    x2_hat : ndarray, shape (N, 3) or None
        Observer state [m/s, m/s, rad/s] (``None`` without the observer).
    """

    case: Case
    settings: SimulationSettings
    t: NDArray
    eta: NDArray
    nu: NDArray
    x2_hat: NDArray | None

    @classmethod
    def of_states(
        cls, case: Case, settings: SimulationSettings, t: NDArray, x: NDArray
    ) -> SampledRun:
        """The run whose loop states ``x = [eta, nu, x2_hat]`` (N, n) (:mod:`.layout`) were
        sampled at the times ``t`` [s]; ``x2_hat`` only with the observer of ``settings``."""
        x2_hat = x[:, X2_HAT] if settings.observer else None
        return cls(case, settings, np.asarray(t, float), x[:, ETA], x[:, NU], x2_hat)


def build_trajectory(
    sampled: SampledRun,
    *,
    wall_time_s: float = 0.0,
    solver_success: bool = True,
    solver_message: str | None = None,
    t_violation: float | None = None,
    axis_violation: int | None = None,
    inputs: NDArray | None = None,
) -> Trajectory:
    """Assemble a :class:`Trajectory` from integrated states, the law evaluated in numpy.

    The backends that do not run the compiled loop use this; the compiled ones take the
    law's intermediates from the loop itself (:func:`assemble_trajectory` with
    :func:`~.vectorized.sample_rows`).

    Parameters
    ----------
    sampled : SampledRun
        What was simulated, the sample times [s] and the states there.
    wall_time_s, solver_success, solver_message
        The run's wall time [s] and the solver's outcome, as :class:`Trajectory` keeps them.
    t_violation, axis_violation
        As for :func:`assemble_trajectory`.
    inputs : ndarray, shape (N, 12) or None
        The closed-loop inputs :data:`~.names.LOOP_INPUTS` at the samples; ``None`` for
        zeros. The law is recomputed on what it saw: ``eta + eta_noise``,
        ``nu + nu_noise``, ``eta_d + eta_offset``; ``d`` includes ``d_extra``.
    """
    case, settings, t, eta, nu, x2_hat = sampled
    ref = case.reference.jet(t)
    lower = case.lower.jet(t)
    upper = case.upper.jet(t)
    d = case.disturbance_value(t)
    eta_m, nu_m = eta, nu
    if case.active_noise is not None:
        n = case.active_noise.sample(t)
        eta_m, nu_m = eta + n[:, :3], nu + n[:, 3:]
    ref_c = ref  # the reference the controller tracks
    if inputs is not None:
        inputs = np.asarray(inputs, float)
        ref_c = ref.copy()
        ref_c[:, 0, :] += inputs[:, 0:3]
        eta_m = eta_m + inputs[:, 3:6]
        nu_m = nu_m + inputs[:, 6:9]
        d = d + inputs[:, 9:12]
    if x2_hat is not None:
        d_hat = observer_output(case.gains.kappa1, nu_m, x2_hat)
    else:
        d_hat = np.zeros_like(nu)
    g = case.gains
    terms = control_terms(
        settings.controller, case.vessel, eta_m, nu_m, d_hat, ref_c, lower, upper,
        g.H1, g.H2, g.beta,
    )  # fmt: skip
    tau_cmd = None
    tau = terms.tau
    if case.active_actuator is not None:
        tau_cmd, tau = tau, case.active_actuator.saturate(tau)
    law = {name: getattr(terms, name) for name in LAW_SIGNALS}
    return assemble_trajectory(
        sampled, ref_c, lower[:, 0, :], upper[:, 0, :], d, d_hat, law, tau, tau_cmd,
        measured=eta_m is not eta, wall_time_s=wall_time_s,
        solver_success=solver_success, solver_message=solver_message,
        t_violation=t_violation, axis_violation=axis_violation, inputs=inputs,
    )  # fmt: skip


#: The law's intermediates :func:`assemble_trajectory` takes, each of shape (N, 3).
LAW_SIGNALS = ("z1", "k", "E", "z2", "alpha", "Upsilon", "n", "Hbar1")


def assemble_trajectory(
    sampled: SampledRun,
    ref: NDArray,
    k_lower: NDArray,
    k_upper: NDArray,
    d: NDArray,
    d_hat: NDArray,
    law: dict[str, NDArray],
    tau: NDArray,
    tau_cmd: NDArray | None,
    *,
    measured: bool,
    t_violation: float | None = None,
    axis_violation: int | None = None,
    **run: Any,
) -> Trajectory:
    """A :class:`Trajectory` from the states and what the controller computed at the samples.

    Parameters
    ----------
    sampled : SampledRun
        What was simulated, the sample times [s] and the states there.
    ref : ndarray, shape (N, 3, 3)
        Jet of the reference the law tracked (``[sample, order, axis]``).
    k_lower, k_upper : ndarray, shape (N, 3)
        Bound magnitudes [m, m, rad] (``inf``: no bound).
    d, d_hat : ndarray, shape (N, 3)
        Disturbance on the vessel and the observer's estimate [N, N, N m].
    law : dict
        :data:`LAW_SIGNALS`, as the law computed them on the state it saw.
    tau, tau_cmd : ndarray, shape (N, 3)
        Applied input and the command before saturation (``None``: no actuator limit).
    measured : bool
        Whether the law saw another state than the true one (noise, inputs): then
        ``z1``, ``E`` and ``z2`` are recomputed of the true state.
    t_violation, axis_violation
        The integrator's crossing, if it saw one (else it is sought in the samples).
    **run
        The other :class:`Trajectory` fields of the run: ``wall_time_s``,
        ``solver_success``, ``solver_message``, ``inputs``.
    """
    case, settings, t, eta, nu, x2_hat = sampled
    z1, k, E, z2 = law["z1"], law["k"], law["E"], law["z2"]
    if measured:  # the constraint: true pose against the tracked eta_d
        z1 = eta - ref[:, 0, :]
        k = select_bound(z1, k_lower, k_upper)[0]
        E = normalized_error(z1, k)
        z2 = nu - law["alpha"]
    inside = np.all(np.abs(E) < 1.0, axis=-1)
    if t_violation is None and not np.all(inside):
        # Crossing seen in the samples (runs that continue past it): interpolate
        # the margin 1 - max|E| between the last sample inside and the first outside.
        j = int(np.argmin(inside))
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
    V1 = barrier_sum(settings.controller.barrier, z1, k)
    M = case.vessel.M
    d_tilde = d - d_hat
    V2 = (
        V1
        + 0.5 * np.einsum("ni,ij,nj->n", z2, M, z2)
        + 0.5 * np.einsum("ni,ij,nj->n", d_tilde, M, d_tilde)
    )
    return Trajectory(
        t=t, eta=eta, nu=nu, eta_d=ref[:, 0, :], z1=z1, z2=z2, E=E,
        k_lower=k_lower, k_upper=k_upper, tau=tau, d=d, d_hat=d_hat,
        alpha=law["alpha"], Upsilon=law["Upsilon"], n=law["n"], Hbar1=law["Hbar1"],
        V1=V1, V2=V2, case=case, settings=settings, x2_hat=x2_hat, t_violation=t_violation,
        axis_violation=axis_violation, tau_cmd=tau_cmd, **run,
    )  # fmt: skip
