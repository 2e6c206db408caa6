"""What a case may add to the nominal loop: a different plant, actuator limits, sensor noise.

The nominal loop of the paper has the controller's vessel model, unlimited actuators and
exact measurements. A case may change each (all three are optional, and a case without
them runs exactly the nominal loop):

``plant``
    A :class:`~ubf_verify.vessel.VesselParams` for the simulated vessel. The control law
    (Eq. (28)) and the observer (Eq. (24)) keep the case's ``vessel``: the controller's
    model. :func:`relative_vessel` builds a plant from relative coefficient errors.
``actuator``
    :class:`Actuator`: saturation of each channel, ``tau_i = clip(tau_cmd_i, -tau_max_i,
    tau_max_i)``. The vessel and the observer receive the applied (saturated) ``tau``.
``noise``
    :class:`MeasurementNoise`: the controller and the observer see ``eta + n_eta(t)`` and
    ``nu + n_nu(t)``; the vessel integrates the true state, and the constraint (Remark 1)
    is judged on the true pose. Each of the six channels is a random-phase multisine
    (Rice's representation of band-limited Gaussian noise)::

        n_c(t) = sigma_c sqrt(2 / K) sum_{j=1..K} cos(omega_cj t + phi_cj)

    with ``omega_cj`` uniform in ``(0, bandwidth]`` and ``phi_cj`` uniform in
    ``[0, 2 pi)``, drawn once from ``numpy.random.default_rng(seed)``. Its mean square
    over time is ``sigma_c^2``; it is smooth, so the adaptive integrators stay well
    posed, and it is a deterministic function of ``t`` and the seed, so a run is
    reproduced exactly from its case file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import UserInputError
from ..tables import Reader
from ..vessel import VesselParams
from .fields import CaseError, equal_fields, real, shown, suggest

__all__ = [
    "MAX_NOISE_COMPONENTS",
    "MAX_NOISE_BANDWIDTH",
    "NOISE_CHANNELS",
    "Actuator",
    "actuator_limits",
    "noise_bandwidth",
    "noise_rms",
    "MeasurementNoise",
    "relative_vessel",
]

#: Largest number of sinusoids per noise channel (the compiled loop reserves room for it).
MAX_NOISE_COMPONENTS = 32
#: Largest noise bandwidth [rad/s]: above it the integrator would resolve the noise with
#: steps far below the loop's own time scales.
MAX_NOISE_BANDWIDTH = 100.0
#: The measured channels, in order: pose ``x, y, psi`` then body velocities ``u, v, r``.
NOISE_CHANNELS = ("x", "y", "psi", "u", "v", "r")


def actuator_limits(r: Reader, values: Any, key: str) -> NDArray[np.float64]:
    """Three positive limits [N, N, N m], ``"inf"`` (or ``inf``) for none.

    The converter of ``tau_max`` in case and campaign files (:class:`ubf_verify.tables.Reader`
    names the file).
    """
    if not isinstance(values, (list, tuple, np.ndarray)) or len(values) != 3:
        raise r.error(key, f"expected a list of 3 entries (u, v, r), got {shown(values)}")
    out = np.empty(3)
    for i, v in enumerate(values):
        where = f"{key}[{i}]"
        if isinstance(v, str):
            if v.strip() != "inf":
                raise r.error(where, f'expected a positive number or "inf", got {v!r}')
            out[i] = math.inf
            continue
        if isinstance(v, float) and v == math.inf:
            out[i] = math.inf
            continue
        x = r.real(v, where)
        if x <= 0.0:
            raise r.error(where, f"must be positive (a limit in N or N m), got {x!r}")
        out[i] = x
    return out


@dataclass(frozen=True, eq=False)
class Actuator:
    """Saturation of the three control channels.

    Attributes
    ----------
    tau_max : ndarray, shape (3,)
        Largest ``|tau_i|`` [N, N, N m] of surge, sway and yaw; ``inf`` for no limit.
    """

    tau_max: NDArray[np.float64]
    source: str = dataclasses.field(default="<case>", compare=False, repr=False)

    def __post_init__(self) -> None:
        limits = actuator_limits(Reader(self.source, CaseError), self.tau_max, "actuator.tau_max")
        object.__setattr__(self, "tau_max", limits)
        self.tau_max.setflags(write=False)

    @property
    def limited(self) -> bool:
        """Whether any channel has a finite limit."""
        return bool(np.isfinite(self.tau_max).any())

    def saturate(self, tau: ArrayLike) -> NDArray[np.float64]:
        """The applied ``tau``: each channel of ``tau`` (last axis) clipped to its limit."""
        return np.clip(np.asarray(tau, float), -self.tau_max, self.tau_max)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Actuator) and np.array_equal(self.tau_max, other.tau_max)

    def __hash__(self) -> int:
        return hash(self.tau_max.tobytes())


#: Units of the noise RMS values, by key (``noise.eta``, ``noise.nu``).
NOISE_UNITS = {"eta": "[m, m, rad]", "nu": "[m/s, m/s, rad/s]"}


def noise_rms(r: Reader, values: Any, key: str) -> NDArray[np.float64]:
    """Three RMS values >= 0 of ``eta`` or ``nu`` (by the last part of ``key``), in the units
    of :data:`NOISE_UNITS`: the converter of case and campaign files."""
    units = NOISE_UNITS[key.rsplit(".", 1)[-1]]
    if not isinstance(values, (list, tuple, np.ndarray)) or len(values) != 3:
        raise r.error(key, f"expected a list of 3 standard deviations {units}, "
                      f"got {shown(values)}")  # fmt: skip
    out = np.array([r.real(v, f"{key}[{i}]") for i, v in enumerate(values)])
    for i, x in enumerate(out):
        if x < 0.0:
            raise r.error(f"{key}[{i}]", f"must be >= 0 (a standard deviation), got {x!r}")
    return out


def noise_bandwidth(r: Reader, value: Any, key: str) -> float:
    """A noise bandwidth in ``(0, MAX_NOISE_BANDWIDTH]`` [rad/s]."""
    bw = r.real(value, key)
    if not 0.0 < bw <= MAX_NOISE_BANDWIDTH:
        raise r.error(key, f"must be in (0, {MAX_NOISE_BANDWIDTH:g}] rad/s, got {bw!r}")
    return bw


@dataclass(frozen=True, eq=False)
class MeasurementNoise:
    """Band-limited measurement noise on ``eta`` and ``nu`` (module notes give the formula).

    Attributes
    ----------
    eta_std : ndarray, shape (3,)
        RMS of the pose noise [m, m, rad].
    nu_std : ndarray, shape (3,)
        RMS of the velocity noise [m/s, m/s, rad/s].
    bandwidth : float
        Highest frequency [rad/s], ``0 < bandwidth <=`` :data:`MAX_NOISE_BANDWIDTH`.
    components : int
        Sinusoids per channel, ``1 ..`` :data:`MAX_NOISE_COMPONENTS`.
    seed : int
        Seed of the frequencies and phases (``>= 0``).
    """

    eta_std: NDArray[np.float64]
    nu_std: NDArray[np.float64]
    bandwidth: float = 1.0
    components: int = 16
    seed: int = 0
    source: str = dataclasses.field(default="<case>", compare=False, repr=False)

    def __post_init__(self) -> None:
        r = Reader(self.source, CaseError)
        object.__setattr__(self, "eta_std", noise_rms(r, self.eta_std, "noise.eta"))
        object.__setattr__(self, "nu_std", noise_rms(r, self.nu_std, "noise.nu"))
        object.__setattr__(self, "bandwidth", noise_bandwidth(r, self.bandwidth, "noise.bandwidth"))
        for key, lo, hi in (("components", 1, MAX_NOISE_COMPONENTS), ("seed", 0, 2**63 - 1)):
            object.__setattr__(self, key, r.integer(getattr(self, key), f"noise.{key}", lo, hi))

    @property
    def std(self) -> NDArray[np.float64]:
        """RMS of the six channels ``x, y, psi, u, v, r``, shape (6,)."""
        return np.concatenate([self.eta_std, self.nu_std])

    @cached_property
    def table(self) -> tuple[NDArray, NDArray, NDArray]:
        """``(amplitude, omega, phase)`` of every sinusoid, each of shape (6, components).

        Amplitudes [channel units], frequencies [rad/s], phases [rad].
        """
        rng = np.random.default_rng(self.seed)
        K = self.components
        omega = self.bandwidth * (1.0 - rng.random((6, K)))  # (0, bandwidth]
        phase = 2.0 * np.pi * rng.random((6, K))
        amplitude = np.repeat((self.std * math.sqrt(2.0 / K))[:, None], K, axis=1)
        return amplitude, omega, phase

    def sample(self, t: ArrayLike) -> NDArray[np.float64]:
        """``[n_eta, n_nu]`` at the times ``t`` [s], shape ``t.shape + (6,)``."""
        a, w, phi = self.table
        t = np.asarray(t, float)[..., None, None]
        return np.sum(a * np.cos(w * t + phi), axis=-1)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MeasurementNoise):
            return NotImplemented
        return equal_fields(self, other)

    def __hash__(self) -> int:
        return hash((self.eta_std.tobytes(), self.nu_std.tobytes(), self.bandwidth, self.seed))


def relative_vessel(
    vessel: VesselParams, errors: Mapping[str, Any], source: str = "<case>", key: str = "plant"
) -> VesselParams:
    """``vessel`` with coefficients scaled: ``c -> c (1 + e_c)`` for each ``e_c`` in ``errors``.

    Parameters
    ----------
    vessel : VesselParams
        The controller's model.
    errors : mapping of str to float
        Relative error per coefficient name (``-1 < e < inf``); others are unchanged.
    source, key : str
        Where the errors come from, for messages.

    Raises
    ------
    CaseError
        An unknown coefficient, an error of -1 or below, or a plant that is not a
        valid vessel (e.g. ``M`` not positive definite).
    """
    fields = VesselParams.field_names()
    values = vessel.as_dict()
    for name, e in errors.items():
        where = f"{key}.{name}"
        if name not in fields:
            raise CaseError(
                source, where, f"unknown vessel coefficient {name!r}{suggest(name, fields)}; "
                f"coefficients: {', '.join(fields)}",
            )  # fmt: skip
        x = real(e, source, where)
        if x <= -1.0:
            raise CaseError(source, where, f"a relative error must be > -1, got {x!r}")
        values[name] = values[name] * (1.0 + x)
    try:
        return VesselParams(**values)
    except UserInputError as exc:
        raise CaseError(source, key, str(exc)) from None
