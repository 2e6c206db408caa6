"""The case model: :class:`Case`, its :class:`Gains` and :class:`SolverOptions`.

A case is everything one closed-loop simulation needs: the reference ``eta_d(t)``, the
constraint bounds ``k_l(t)``, ``k_u(t)``, the disturbance ``d(t)``, the initial state,
the controller gains, the vessel and the solver settings. Every field is validated on
construction (:mod:`.validate` proves the time functions finite and the bounds positive
on the horizon); the TOML form lives in :mod:`.schema` (written) and :mod:`.toml_io`
(read).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..signals import AXES, VectorSignal
from ..vessel import VESSEL_PRESETS, VesselParams
from .fields import DISTURBANCE_AXES, CaseError, equal_fields, real, suggest, vector
from .schema import file_data, toml_text
from .uncertainty import Actuator, MeasurementNoise
from .validate import SIGNAL_FIELDS, check_horizon, check_initial, signal_key, theory_warnings

__all__ = [
    "COMPILED_SOLVER_METHODS",
    "SOLVER_METHODS",
    "DEFAULT_TAIL_START",
    "MIN_RTOL",
    "MIN_MAX_STEP",
    "Gains",
    "SolverOptions",
    "Case",
    "default_tail_start",
]

#: Integration methods of :func:`scipy.integrate.solve_ivp` a case may choose.
SOLVER_METHODS: tuple[str, ...] = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
#: Methods only the compiled integrator has (:mod:`ubf_verify.ode`): variable-order Adams.
COMPILED_SOLVER_METHODS: tuple[str, ...] = ("Adams",)

#: Start of the metrics window when a case gives none and ``t_final`` exceeds it [s].
DEFAULT_TAIL_START = 100.0

#: Smallest relative tolerance: every :func:`scipy.integrate.solve_ivp` method raises a
#: smaller ``rtol`` to ``100 * eps`` (``scipy.integrate._ivp.common.validate_tol``), so a
#: smaller value would be recorded but never used.
MIN_RTOL = 100 * float(np.finfo(float).eps)

#: Smallest accepted ``max_step`` [s]; the run's step budget also bounds ``t_final / max_step``.
MIN_MAX_STEP = 1e-6

_NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True, eq=False)
class Gains:
    """Controller gains of Eq. (17), (24) and (28).

    Attributes
    ----------
    H1 : ndarray, shape (3,)
        Diagonal of the virtual-control gain ``H1`` [1/s], entries > 0.
    H2 : ndarray, shape (3,)
        Diagonal of the velocity-error gain ``H2`` [N s/m, N s/m, N m s], entries > 0.
    kappa1 : float
        Disturbance-observer gain ``kappa1`` [kg/s], > 0.
    beta : float
        Constant under the square root of ``Hbar1`` [1/s^2], >= 0 (Tee et al. 2011;
        the paper uses 0).
    """

    H1: NDArray[np.float64]
    H2: NDArray[np.float64]
    kappa1: float
    beta: float = 0.0

    def __post_init__(self) -> None:
        src = "<gains>"
        for name in ("H1", "H2"):
            array = vector(getattr(self, name), src, f"gains.{name}")
            for i, v in enumerate(array):
                if v <= 0:
                    raise CaseError(src, f"gains.{name}[{i}]", f"must be positive, got {float(v)}")
            object.__setattr__(self, name, array)
        kappa1 = real(self.kappa1, src, "gains.kappa1")
        if kappa1 <= 0:
            raise CaseError(src, "gains.kappa1", f"must be positive, got {kappa1!r}")
        beta = real(self.beta, src, "gains.beta")
        if beta < 0:
            raise CaseError(src, "gains.beta", f"must be >= 0, got {beta!r}")
        object.__setattr__(self, "kappa1", kappa1)
        object.__setattr__(self, "beta", beta)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Gains):
            return NotImplemented
        return equal_fields(self, other)

    def __hash__(self) -> int:
        return hash((tuple(self.H1), tuple(self.H2), self.kappa1, self.beta))


@dataclass(frozen=True)
class SolverOptions:
    """Settings passed to :func:`scipy.integrate.solve_ivp`.

    Attributes
    ----------
    method : str
        One of :data:`SOLVER_METHODS`, or of :data:`COMPILED_SOLVER_METHODS` (compiled
        backends only).
    rtol : float
        Relative tolerance, in ``[MIN_RTOL, 1)`` (:data:`MIN_RTOL` = 2.22e-14).
    atol : float
        Absolute tolerance, > 0.
    max_step : float
        Largest step [s], finite and ``>= MIN_MAX_STEP`` (1e-6 s).
    """

    method: str = "LSODA"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = 0.5

    def __post_init__(self) -> None:
        src = "<solver>"

        def error(key: str, reason: str) -> CaseError:
            return CaseError(src, f"solver.{key}", reason)

        if not isinstance(self.method, str):
            raise error("method", f"expected a string, got {self.method!r}")
        known = SOLVER_METHODS + COMPILED_SOLVER_METHODS
        if self.method not in known:
            raise error(
                "method",
                f"unknown method {self.method!r}{suggest(self.method, known)}; "
                f"choose one of {', '.join(known)}",
            )
        rtol = real(self.rtol, src, "solver.rtol")
        if not MIN_RTOL <= rtol < 1:
            raise error(
                "rtol",
                f"must lie in [{MIN_RTOL:.3g}, 1), got {rtol!r} (SciPy's solvers raise a "
                f"smaller rtol to 100 x machine epsilon = {MIN_RTOL:.3g})",
            )
        atol = real(self.atol, src, "solver.atol")
        if atol <= 0:
            raise error("atol", f"must be positive, got {atol!r}")
        max_step = real(self.max_step, src, "solver.max_step")
        if max_step < MIN_MAX_STEP:
            raise error("max_step", f"must be at least {MIN_MAX_STEP:g} s, got {max_step!r}")
        object.__setattr__(self, "rtol", rtol)
        object.__setattr__(self, "atol", atol)
        object.__setattr__(self, "max_step", max_step)

    def as_dict(self) -> dict[str, Any]:
        """Keyword arguments for :func:`scipy.integrate.solve_ivp`."""
        return dataclasses.asdict(self)


def default_tail_start(t_final: float) -> float:
    """Default start of the metrics window [s]: 100 s, or ``t_final / 3`` if shorter."""
    return DEFAULT_TAIL_START if t_final > DEFAULT_TAIL_START else t_final / 3.0


def _floats(values: ArrayLike) -> list[float]:
    """Values as a list of Python floats (file data)."""
    return [float(v) for v in np.asarray(values, dtype=float)]


def _axes(signal: VectorSignal, axes: tuple[str, ...] = AXES) -> dict[str, str]:
    """A signal's expression texts by axis name (file data)."""
    return dict(zip(axes, signal.texts, strict=True))


def _vessel(vessel: VesselParams) -> dict[str, Any]:
    """A vessel as file data: its preset name where it is one, else its parameters."""
    preset = next((k for k, v in VESSEL_PRESETS.items() if v == vessel), None)
    if preset is not None:
        return {"preset": preset}
    return {k: float(v) for k, v in vessel.as_dict().items()}


@dataclass(frozen=True, eq=False)
class Case:
    """A validated simulation case.

    Attributes
    ----------
    name : str
        Short identifier (letters, digits, ``_ . -``).
    title : str
        One-line title.
    description : str
        One-line description (may be empty).
    t_final : float
        Final time [s], finite and > 0.
    tail_start : float
        Start of the metrics window [s], ``0 <= tail_start < t_final``.
    reference : VectorSignal
        Desired trajectory ``eta_d(t)`` [m, m, rad].
    lower, upper : VectorSignal
        Constraint magnitudes ``k_l(t)``, ``k_u(t)`` [m, m, rad]:
        ``-lower_i(t) < z1_i(t) < upper_i(t)``; infinite components mean no bound.
    disturbance : VectorSignal
        Disturbance shape ``d(t)`` [N, N, N m]; the vessel receives
        ``disturbance_scale * d(t)``.
    eta0 : ndarray, shape (3,)
        Initial pose [m, m, rad].
    nu0 : ndarray, shape (3,)
        Initial body velocities [m/s, m/s, rad/s].
    gains : Gains
        Controller gains.
    vessel : VesselParams
        The vessel.
    solver : SolverOptions
        Integrator settings.
    plant : VesselParams or None
        The simulated vessel when it differs from the controller's model ``vessel``
        (:mod:`.uncertainty`); ``None``: the plant is ``vessel``.
    actuator : Actuator or None
        Saturation of the control channels; ``None``: unlimited.
    noise : MeasurementNoise or None
        Measurement noise on ``eta`` and ``nu`` seen by controller and observer; ``None``:
        exact measurements.
    disturbance_scale : float
        Factor on ``d(t)`` (finite, ``>= 0``; default 1): a disturbance larger or smaller
        than designed, without new expressions (so compiled loops are shared).
    source : str
        Where the case comes from (file path or ``"built-in:NAME"``).
    warnings : tuple of str
        One line each, set by validation: where finiteness or positivity could not be
        proven (the run-time guards then apply) and where the assumptions of Theorem 2 fail
        (``beta1 <= 0``, a non-differentiable ``Hbar1``). The case still runs.

    Raises
    ------
    CaseError
        On construction (and :meth:`replace`) when any field is invalid, when a
        reference, disturbance or bound (or its first two derivatives) is not finite on
        ``[0, t_final]``, when a bound is not positive there, or when the initial state
        is not strictly inside the constraint set.
    """

    name: str
    title: str
    description: str
    t_final: float
    tail_start: float
    reference: VectorSignal
    lower: VectorSignal
    upper: VectorSignal
    disturbance: VectorSignal
    eta0: NDArray[np.float64]
    nu0: NDArray[np.float64]
    gains: Gains
    vessel: VesselParams
    solver: SolverOptions
    plant: VesselParams | None = None
    actuator: Actuator | None = None
    noise: MeasurementNoise | None = None
    disturbance_scale: float = 1.0
    source: str = "<case>"
    warnings: tuple[str, ...] = field(default=(), init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        if not isinstance(src, str):
            raise CaseError("<case>", "source", f"expected a string, got {src!r}")
        self._validate_fields(src)
        notes = check_horizon(self)
        check_initial(self)
        object.__setattr__(self, "warnings", tuple(notes) + tuple(theory_warnings(self)))

    def _validate_fields(self, src: str) -> None:
        if not isinstance(self.name, str) or not _NAME_PATTERN.match(self.name):
            raise CaseError(
                src,
                "name",
                f"expected a non-empty name of letters, digits, '_', '.' or '-', got {self.name!r}",
            )
        for key in ("title", "description"):
            if not isinstance(getattr(self, key), str):
                raise CaseError(src, key, f"expected a string, got {getattr(self, key)!r}")
        t_final = real(self.t_final, src, "t_final")
        if t_final <= 0:
            raise CaseError(src, "t_final", f"must be positive, got {t_final!r}")
        tail_start = real(self.tail_start, src, "tail_start")
        if not 0 <= tail_start < t_final:
            raise CaseError(
                src,
                "tail_start",
                f"must satisfy 0 <= tail_start < t_final = {t_final:g} s, got {tail_start!r}",
            )
        object.__setattr__(self, "t_final", t_final)
        object.__setattr__(self, "tail_start", tail_start)
        for name, section, allow_inf in SIGNAL_FIELDS:
            signal = getattr(self, name)
            if not isinstance(signal, VectorSignal):
                raise CaseError(src, section, f"expected a VectorSignal, got {signal!r}")
            if not allow_inf and signal.is_infinite.any():
                axis = int(np.argmax(signal.is_infinite))
                raise CaseError(src, signal_key(section, axis), "must be finite, got 'inf'")
        object.__setattr__(self, "eta0", vector(self.eta0, src, "initial.eta"))
        object.__setattr__(self, "nu0", vector(self.nu0, src, "initial.nu"))
        checks = (("gains", Gains), ("vessel", VesselParams), ("solver", SolverOptions))
        for key, kind in checks:
            if not isinstance(getattr(self, key), kind):
                raise CaseError(
                    src, key, f"expected {kind.__name__}, got {type(getattr(self, key)).__name__}"
                )
        scale = real(self.disturbance_scale, src, "disturbance.scale")
        if scale < 0.0:
            raise CaseError(src, "disturbance.scale", f"must be >= 0, got {scale!r}")
        object.__setattr__(self, "disturbance_scale", scale)
        optional = (("plant", VesselParams), ("actuator", Actuator), ("noise", MeasurementNoise))
        for key, kind in optional:
            value = getattr(self, key)
            if value is not None and not isinstance(value, kind):
                raise CaseError(
                    src, key, f"expected {kind.__name__} or None, got {type(value).__name__}"
                )

    def disturbance_value(self, t) -> NDArray[np.float64]:
        """The disturbance acting on the vessel, ``disturbance_scale * d(t)`` [N, N, N m].

        Shape ``t.shape + (3,)``.
        """
        return self.disturbance_scale * self.disturbance.jet(t)[..., 0, :]

    @property
    def plant_vessel(self) -> VesselParams:
        """The simulated vessel: ``plant``, or the controller's ``vessel`` when none is given."""
        return self.vessel if self.plant is None else self.plant

    @property
    def active_actuator(self) -> Actuator | None:
        """``actuator`` when it limits a channel, else ``None`` (nothing saturates)."""
        return self.actuator if self.actuator is not None and self.actuator.limited else None

    @property
    def active_noise(self) -> MeasurementNoise | None:
        """``noise`` when some channel has a nonzero RMS, else ``None`` (exact measurements)."""
        return self.noise if self.noise is not None and self.noise.std.any() else None

    @property
    def nominal(self) -> bool:
        """Whether the loop is the paper's: no plant mismatch, no saturation, no noise."""
        return (
            (self.plant is None or self.plant == self.vessel)
            and self.active_actuator is None
            and self.active_noise is None
            and self.disturbance_scale == 1.0
        )

    def replace(self, **changes: Any) -> Case:
        """A copy with some fields changed, validated again.

        Parameters
        ----------
        **changes
            Field values to change, as for :func:`dataclasses.replace`.

        Returns
        -------
        Case
            The new case.

        Raises
        ------
        CaseError
            If the changed case is invalid.
        """
        fields = [f.name for f in dataclasses.fields(self) if f.init]
        unknown = set(changes) - set(fields)
        if unknown:
            key = sorted(unknown)[0]
            raise CaseError(self.source, key, f"not a Case field{suggest(key, fields)}")
        return dataclasses.replace(self, **changes)

    def file_data(self) -> dict[str, Any]:
        """The case as the data of its file: what :func:`tomllib.loads` gives for
        :meth:`to_toml`'s text (laid out by :func:`ubf_verify.case.schema.file_data`).

        Values are plain Python: expression texts, floats, ``"inf"`` for an absent actuator
        limit; optional tables the case does not have are left out.
        """
        noise, actuator = self.noise, self.actuator
        tables: dict[str, dict[str, Any]] = {
            "": {
                "name": self.name,
                "title": self.title,
                "description": self.description,
                "t_final": float(self.t_final),
                "tail_start": float(self.tail_start),
            },
            "reference": _axes(self.reference),
            "constraints": {"lower": list(self.lower.texts), "upper": list(self.upper.texts)},
            "initial": {"eta": _floats(self.eta0), "nu": _floats(self.nu0)},
            "gains": {
                "H1": _floats(self.gains.H1),
                "H2": _floats(self.gains.H2),
                "kappa1": float(self.gains.kappa1),
                "beta": float(self.gains.beta),
            },
            "disturbance": {
                **_axes(self.disturbance, DISTURBANCE_AXES),
                **({} if self.disturbance_scale == 1.0
                   else {"scale": float(self.disturbance_scale)}),
            },
            "vessel": _vessel(self.vessel),
            "plant": {} if self.plant is None else _vessel(self.plant),
            "actuator": {} if actuator is None else {
                "tau_max": ["inf" if math.isinf(v) else float(v) for v in actuator.tau_max],
            },
            "noise": {} if noise is None else {
                "eta": _floats(noise.eta_std),
                "nu": _floats(noise.nu_std),
                "bandwidth": float(noise.bandwidth),
                "components": int(noise.components),
                "seed": int(noise.seed),
            },
            "solver": self.solver.as_dict(),
        }  # fmt: skip
        return file_data(tables)

    def to_toml(self) -> str:
        """The case as TOML text, with the original expression texts and unit comments.

        Loading the text gives an equal case (equality ignores ``source``).
        """
        return toml_text(self.file_data())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Case):
            return NotImplemented
        return equal_fields(self, other, skip=("source",))

    def __hash__(self) -> int:
        return hash((self.name, self.t_final, self.tail_start))
