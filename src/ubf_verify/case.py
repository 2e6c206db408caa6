"""Simulation cases: loading, validation and serialisation of case files.

A case is everything one closed-loop simulation needs: the reference ``eta_d(t)``, the
constraint bounds ``k_l(t)``, ``k_u(t)``, the disturbance ``d(t)``, the initial state,
the controller gains, the vessel and the solver settings. Case files are TOML; the
built-in cases (paper Section 6 and the Remark 6 matrix of Section 7) ship with the
package. Every case is validated before any simulation, and every error names the
file, the dotted key and the reason.

File format (all keys documented in the built-in ``paper`` case)::

    name = "paper"
    title = "..."
    description = "..."            # optional
    t_final = 300.0                # [s]
    tail_start = 100.0             # [s], optional
    [reference]                    # eta_d(t) [m, m, rad]
    x = "1.2 + 60*sin(0.02*t)"
    ...
    [constraints]                  # -lower_i(t) < z1_i < upper_i(t); "inf" = no bound
    lower = ["0.85 + 0.6*sin(0.05*t)", 3, "inf"]
    upper = [...]
    [initial]
    eta = [2.0, 3.0, 0.0]          # [m, m, rad]
    nu = [0.0, 0.0, 0.0]           # [m/s, m/s, rad/s], optional
    [gains]
    H1 = [4.0, 4.0, 4.0]
    H2 = [2.0, 2.0, 2.0]
    kappa1 = 40.0
    beta = 0.0                     # optional
    [disturbance]                  # d(t) [N, N, N m]
    ...
    [vessel]
    preset = "cybership2"          # or every coefficient of VesselParams
    [solver]                       # optional
    method = "LSODA"
    rtol = 1e-8
    atol = 1e-10
    max_step = 0.5                 # [s]
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.resources
import math
import os
import re
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from .errors import UserInputError
from .expressions import ExpressionError
from .signals import AXES, ScalarSignal, VectorSignal
from .vessel import VESSEL_PRESETS, VesselParams

__all__ = [
    "BUILTIN_CASES",
    "SOLVER_METHODS",
    "DEFAULT_TAIL_START",
    "CaseError",
    "Gains",
    "SolverOptions",
    "Case",
    "load_case",
    "case_from_toml",
    "list_cases",
    "case_text",
    "default_tail_start",
]

#: Names of the built-in cases, in presentation order.
BUILTIN_CASES: tuple[str, ...] = (
    "paper",
    "symmetric-tv",
    "asymmetric-ti",
    "symmetric-ti",
    "unconstrained",
)

#: Integration methods of :func:`scipy.integrate.solve_ivp` a case may choose.
SOLVER_METHODS: tuple[str, ...] = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: Start of the metrics window when a case gives none and ``t_final`` exceeds it [s].
DEFAULT_TAIL_START = 100.0

_UNITS = ("m", "m", "rad")
_NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_GRID_MIN_POINTS = 20_001
_GRID_MAX_STEP = 0.01  # [s]
_GRID_MAX_POINTS = 200_001
_OVERRIDABLE = ("t_final", "tail_start")


class CaseError(UserInputError):
    """A case is invalid.

    Attributes
    ----------
    source : str
        The case file, ``"built-in:NAME"`` or another origin label.
    key : str
        Dotted key of the offending entry (e.g. ``"constraints.lower[1]"``); empty when
        the problem concerns the whole file.
    reason : str
        What is wrong.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(": ".join(part for part in (source, key, reason) if part))


@contextmanager
def _source(source: str) -> Iterator[None]:
    """Re-raise :class:`CaseError` from nested constructors with ``source``."""
    try:
        yield
    except CaseError as exc:
        if exc.source == source:
            raise
        raise CaseError(source, exc.key, exc.reason) from None


def _real(value: Any, source: str, key: str) -> float:
    """A finite real number (ints accepted, bools and strings rejected)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise CaseError(source, key, f"expected a number, got {_kind(value)} {value!r}")
    if isinstance(value, complex | np.complexfloating):
        raise CaseError(source, key, f"expected a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise CaseError(source, key, f"must be finite, got {value!r}")
    return number


def _vector(value: Any, source: str, key: str) -> NDArray[np.float64]:
    """Three finite real numbers as a read-only array."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise CaseError(source, key, f"expected a list of 3 numbers, got {_kind(value)} {value!r}")
    if len(value) != 3:
        raise CaseError(source, key, f"expected exactly 3 entries (x, y, psi), got {len(value)}")
    array = np.array([_real(v, source, f"{key}[{i}]") for i, v in enumerate(value)])
    array.setflags(write=False)
    return array


def _kind(value: Any) -> str:
    """TOML-flavoured name of a value's type, for messages."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, (int, float)):
        return "number"
    return type(value).__name__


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
            array = _vector(getattr(self, name), src, f"gains.{name}")
            for i, v in enumerate(array):
                if v <= 0:
                    raise CaseError(src, f"gains.{name}[{i}]", f"must be positive, got {float(v)}")
            object.__setattr__(self, name, array)
        kappa1 = _real(self.kappa1, src, "gains.kappa1")
        if kappa1 <= 0:
            raise CaseError(src, "gains.kappa1", f"must be positive, got {kappa1!r}")
        beta = _real(self.beta, src, "gains.beta")
        if beta < 0:
            raise CaseError(src, "gains.beta", f"must be >= 0, got {beta!r}")
        object.__setattr__(self, "kappa1", kappa1)
        object.__setattr__(self, "beta", beta)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Gains):
            return NotImplemented
        return (
            np.array_equal(self.H1, other.H1)
            and np.array_equal(self.H2, other.H2)
            and self.kappa1 == other.kappa1
            and self.beta == other.beta
        )

    def __hash__(self) -> int:
        return hash((tuple(self.H1), tuple(self.H2), self.kappa1, self.beta))


@dataclass(frozen=True)
class SolverOptions:
    """Settings passed to :func:`scipy.integrate.solve_ivp`.

    Attributes
    ----------
    method : str
        One of :data:`SOLVER_METHODS`.
    rtol : float
        Relative tolerance, in (0, 1).
    atol : float
        Absolute tolerance, > 0.
    max_step : float
        Largest step [s], finite and > 0.
    """

    method: str = "LSODA"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = 0.5

    def __post_init__(self) -> None:
        src = "<solver>"
        if not isinstance(self.method, str):
            raise CaseError(src, "solver.method", f"expected a string, got {self.method!r}")
        if self.method not in SOLVER_METHODS:
            raise CaseError(
                src,
                "solver.method",
                f"unknown method {self.method!r}{_suggest(self.method, SOLVER_METHODS)}; "
                f"choose one of {', '.join(SOLVER_METHODS)}",
            )
        rtol = _real(self.rtol, src, "solver.rtol")
        if not 0 < rtol < 1:
            raise CaseError(src, "solver.rtol", f"must lie in (0, 1), got {rtol!r}")
        atol = _real(self.atol, src, "solver.atol")
        if atol <= 0:
            raise CaseError(src, "solver.atol", f"must be positive, got {atol!r}")
        max_step = _real(self.max_step, src, "solver.max_step")
        if max_step <= 0:
            raise CaseError(src, "solver.max_step", f"must be positive, got {max_step!r}")
        object.__setattr__(self, "rtol", rtol)
        object.__setattr__(self, "atol", atol)
        object.__setattr__(self, "max_step", max_step)

    def as_dict(self) -> dict[str, Any]:
        """Keyword arguments for :func:`scipy.integrate.solve_ivp`."""
        return {
            "method": self.method,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_step": self.max_step,
        }


def default_tail_start(t_final: float) -> float:
    """Default start of the metrics window [s]: 100 s, or ``t_final / 3`` if shorter."""
    return DEFAULT_TAIL_START if t_final > DEFAULT_TAIL_START else t_final / 3.0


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
        Disturbance ``d(t)`` [N, N, N m].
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
    source : str
        Where the case comes from (file path or ``"built-in:NAME"``).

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
    source: str = "<case>"

    def __post_init__(self) -> None:
        src = self.source
        if not isinstance(src, str):
            raise CaseError("<case>", "source", f"expected a string, got {src!r}")
        self._validate_fields(src)
        _check_horizon(self)
        _check_initial(self)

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
        t_final = _real(self.t_final, src, "t_final")
        if t_final <= 0:
            raise CaseError(src, "t_final", f"must be positive, got {t_final!r}")
        tail_start = _real(self.tail_start, src, "tail_start")
        if not 0 <= tail_start < t_final:
            raise CaseError(
                src,
                "tail_start",
                f"must satisfy 0 <= tail_start < t_final = {t_final:g} s, got {tail_start!r}",
            )
        object.__setattr__(self, "t_final", t_final)
        object.__setattr__(self, "tail_start", tail_start)
        for field, section, allow_inf in _SIGNAL_FIELDS:
            signal = getattr(self, field)
            if not isinstance(signal, VectorSignal):
                raise CaseError(src, section, f"expected a VectorSignal, got {signal!r}")
            if not allow_inf and signal.is_infinite.any():
                axis = int(np.argmax(signal.is_infinite))
                raise CaseError(src, _signal_key(section, axis), "must be finite, got 'inf'")
        object.__setattr__(self, "eta0", _vector(self.eta0, src, "initial.eta"))
        object.__setattr__(self, "nu0", _vector(self.nu0, src, "initial.nu"))
        checks = (("gains", Gains), ("vessel", VesselParams), ("solver", SolverOptions))
        for key, kind in checks:
            if not isinstance(getattr(self, key), kind):
                raise CaseError(
                    src, key, f"expected {kind.__name__}, got {type(getattr(self, key)).__name__}"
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
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            key = sorted(unknown)[0]
            fields = [f.name for f in dataclasses.fields(self)]
            raise CaseError(self.source, key, f"not a Case field{_suggest(key, fields)}")
        return dataclasses.replace(self, **changes)

    def to_toml(self) -> str:
        """The case as TOML text, with the original expression texts.

        Loading the text gives an equal case (equality ignores ``source``).
        """
        lines = [
            f"name = {_toml_string(self.name)}",
            f"title = {_toml_string(self.title)}",
            f"description = {_toml_string(self.description)}",
            f"t_final = {_toml_float(self.t_final)}  # [s]",
            f"tail_start = {_toml_float(self.tail_start)}  # [s]",
            "",
            "[reference]  # eta_d(t) [m, m, rad]",
            *_toml_axes(self.reference),
            "",
            '[constraints]  # -lower_i(t) < z1_i < upper_i(t) [m, m, rad]; "inf" = no bound',
            f"lower = {_toml_string_list(self.lower.texts)}",
            f"upper = {_toml_string_list(self.upper.texts)}",
            "",
            "[initial]",
            f"eta = {_toml_float_list(self.eta0)}  # [m, m, rad]",
            f"nu = {_toml_float_list(self.nu0)}  # [m/s, m/s, rad/s]",
            "",
            "[gains]",
            f"H1 = {_toml_float_list(self.gains.H1)}",
            f"H2 = {_toml_float_list(self.gains.H2)}",
            f"kappa1 = {_toml_float(self.gains.kappa1)}",
            f"beta = {_toml_float(self.gains.beta)}",
            "",
            "[disturbance]  # d(t) [N, N, N m]",
            *_toml_axes(self.disturbance),
            "",
            "[vessel]",
        ]
        preset = next((k for k, v in VESSEL_PRESETS.items() if v == self.vessel), None)
        if preset is not None:
            lines.append(f"preset = {_toml_string(preset)}")
        else:
            lines += [f"{k} = {_toml_float(v)}" for k, v in self.vessel.as_dict().items()]
        lines += [
            "",
            "[solver]",
            f"method = {_toml_string(self.solver.method)}",
            f"rtol = {_toml_float(self.solver.rtol)}",
            f"atol = {_toml_float(self.solver.atol)}",
            f"max_step = {_toml_float(self.solver.max_step)}  # [s]",
        ]
        return "\n".join(lines) + "\n"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Case):
            return NotImplemented
        for field in dataclasses.fields(self):
            if field.name == "source":
                continue
            a, b = getattr(self, field.name), getattr(other, field.name)
            if isinstance(a, np.ndarray):
                if not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    def __hash__(self) -> int:
        return hash((self.name, self.t_final, self.tail_start))


_SIGNAL_FIELDS = (
    ("reference", "reference", False),
    ("disturbance", "disturbance", False),
    ("lower", "constraints.lower", True),
    ("upper", "constraints.upper", True),
)


def _signal_key(section: str, axis: int) -> str:
    """Dotted key of one component: ``reference.x`` or ``constraints.lower[0]``."""
    if section.startswith("constraints."):
        return f"{section}[{axis}]"
    return f"{section}.{AXES[axis]}"


def _horizon_grid(t_final: float) -> NDArray[np.float64]:
    """Dense check grid on ``[0, t_final]`` (step <= 0.01 s, 20001 to 200001 points)."""
    n = max(_GRID_MIN_POINTS, math.ceil(t_final / _GRID_MAX_STEP) + 1)
    return np.linspace(0.0, t_final, min(n, _GRID_MAX_POINTS))


def _check_horizon(case: Case) -> None:
    """Finiteness of every signal and positivity of every bound on ``[0, t_final]``."""
    grid = _horizon_grid(case.t_final)
    orders = ("value", "first derivative", "second derivative")
    for field, section, _ in _SIGNAL_FIELDS:
        is_bound = section.startswith("constraints.")
        what = "bound" if is_bound else section
        signal: VectorSignal = getattr(case, field)
        try:
            jets = signal.jet(grid)
        except Exception as exc:  # any evaluation failure is a case error
            raise CaseError(
                case.source, section, f"{what} {list(signal.texts)} cannot be evaluated: {exc}"
            ) from None
        for axis, component in enumerate(signal.components):
            if component.is_infinite:
                continue
            key = _signal_key(section, axis)
            jet = jets[:, :, axis]
            for order, label in enumerate(orders):
                bad = ~np.isfinite(jet[:, order])
                if bad.any():
                    i = int(np.argmax(bad))
                    subject = "" if order == 0 else f"'s {label}"
                    raise CaseError(
                        case.source,
                        key,
                        f"{what} {component.text!r}{subject} is not finite at t = {grid[i]:.6g} s "
                        f"(value {float(jet[i, order])}); it must be finite with finite first and "
                        f"second derivatives on [0, t_final] = [0, {case.t_final:g}] s",
                    )
            if is_bound:
                _check_positive(case, key, signal, axis, grid, jet[:, 0])


def _check_positive(
    case: Case,
    key: str,
    signal: VectorSignal,
    axis: int,
    grid: NDArray[np.float64],
    values: NDArray[np.float64],
) -> None:
    """Raise unless ``values`` (bound ``axis`` on ``grid``) and its refined minimum are > 0."""
    text = signal.components[axis].text
    i = int(np.argmin(values))
    t_min, v_min = float(grid[i]), float(values[i])
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if hi > lo:

        def value(s: float) -> float:
            return float(signal.jet(float(s))[0, axis])

        res = minimize_scalar(
            value, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * (1 + hi)}
        )
        if np.isfinite(res.fun) and res.fun < v_min:
            t_min, v_min = float(res.x), float(res.fun)
    if v_min > 0:
        return
    horizon = f"bounds must be positive on [0, t_final] = [0, {case.t_final:g}] s"
    first = np.flatnonzero(values <= 0)
    if first.size and first[0] != i:
        j = int(first[0])
        raise CaseError(
            case.source,
            key,
            f"bound {text!r} is not positive at t = {grid[j]:.6g} s "
            f"(value {values[j]:.6g}; minimum {v_min:.6g} at t = {t_min:.6g} s); {horizon}",
        )
    raise CaseError(
        case.source,
        key,
        f"bound {text!r} is not positive at t = {t_min:.6g} s (value {v_min:.6g}); {horizon}",
    )


def _check_initial(case: Case) -> None:
    """Theorem 2 needs ``-k_l,i(0) < z1_i(0) < k_u,i(0)``, i.e. ``|E_i(0)| < 1``."""
    z1 = case.eta0 - case.reference.value(0.0)
    lower = case.lower.value(0.0)
    upper = case.upper.value(0.0)
    for i, axis in enumerate(AXES):
        if not -lower[i] < z1[i] < upper[i]:
            unit = _UNITS[i]
            raise CaseError(
                case.source,
                f"initial.eta[{i}]",
                f"initial error z1_{axis}(0) = eta0_{axis} - eta_d,{axis}(0) = {z1[i]:.6g} {unit} "
                f"is not inside (-lower_{axis}(0), upper_{axis}(0)) = "
                f"(-{lower[i]:.6g}, {upper[i]:.6g}) {unit}; Theorem 2 requires |E_i(0)| < 1",
            )


# ---------------------------------------------------------------------------------------
# TOML reading

_TOP_REQUIRED = (
    "name", "t_final", "reference", "constraints", "initial", "gains", "disturbance", "vessel",
)  # fmt: skip
_TOP_OPTIONAL = ("title", "description", "tail_start", "solver")


def _suggest(key: str, valid: Any) -> str:
    match = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def _check_keys(
    table: Mapping[str, Any],
    prefix: str,
    source: str,
    required: tuple[str, ...],
    optional: tuple[str, ...] = (),
) -> None:
    valid = required + optional
    for key in table:
        if key not in valid:
            raise CaseError(
                source,
                prefix + key,
                f"unknown key {key!r}{_suggest(key, valid)}; valid keys here: {', '.join(valid)}",
            )
    for key in required:
        if key not in table:
            raise CaseError(source, prefix + key, "missing required key")


def _table(data: Mapping[str, Any], key: str, source: str) -> Mapping[str, Any]:
    value = data[key]
    if not isinstance(value, Mapping):
        raise CaseError(source, key, f"expected a table [{key}], got {_kind(value)} {value!r}")
    return value


def _string(value: Any, source: str, key: str) -> str:
    if not isinstance(value, str):
        raise CaseError(source, key, f"expected a string, got {_kind(value)} {value!r}")
    return value


def _expression_text(value: Any, source: str, key: str, allow_inf: bool) -> str:
    """The text of an expression entry: a string, or a number written as text."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        expected = "a number or an expression string" + (' or "inf"' if allow_inf else "")
        raise CaseError(source, key, f"expected {expected}, got {_kind(value)} {value!r}")
    if isinstance(value, float) and math.isinf(value) and value > 0 and allow_inf:
        return "inf"
    if isinstance(value, float) and not math.isfinite(value):
        raise CaseError(source, key, f"must be finite, got {value!r}")
    return repr(value)


def _signal(text: str, source: str, key: str, allow_inf: bool) -> ScalarSignal:
    try:
        return ScalarSignal.from_text(text, where=f"{source}: {key}", allow_inf=allow_inf)
    except ExpressionError as exc:
        raise CaseError(source, key, exc.detail) from None


def _axes_signal(data: Mapping[str, Any], section: str, source: str) -> VectorSignal:
    table = _table(data, section, source)
    _check_keys(table, f"{section}.", source, AXES)
    return VectorSignal(
        [
            _signal(
                _expression_text(table[axis], source, f"{section}.{axis}", False),
                source,
                f"{section}.{axis}",
                False,
            )
            for axis in AXES
        ]
    )


def _bound_signal(table: Mapping[str, Any], name: str, source: str) -> VectorSignal:
    key = f"constraints.{name}"
    value = table[name]
    if not isinstance(value, list):
        raise CaseError(source, key, f"expected a list of 3 entries, got {_kind(value)} {value!r}")
    if len(value) != 3:
        raise CaseError(source, key, f"expected exactly 3 entries (x, y, psi), got {len(value)}")
    return VectorSignal(
        [
            _signal(_expression_text(v, source, f"{key}[{i}]", True), source, f"{key}[{i}]", True)
            for i, v in enumerate(value)
        ]
    )


def _vessel(data: Mapping[str, Any], source: str) -> VesselParams:
    table = _table(data, "vessel", source)
    fields = VesselParams.field_names()
    presets = ", ".join(VESSEL_PRESETS)
    if "preset" in table:
        others = [k for k in table if k != "preset"]
        if others:
            raise CaseError(
                source,
                f"vessel.{others[0]}",
                "give either preset or every coefficient, not both",
            )
        name = _string(table["preset"], source, "vessel.preset")
        if name not in VESSEL_PRESETS:
            raise CaseError(
                source,
                "vessel.preset",
                f"unknown preset {name!r}{_suggest(name, VESSEL_PRESETS)}; presets: {presets}",
            )
        return VESSEL_PRESETS[name]
    for key in table:
        if key not in fields:
            raise CaseError(
                source,
                f"vessel.{key}",
                f"unknown key {key!r}{_suggest(key, (*fields, 'preset'))}; give preset "
                f"({presets}) or every coefficient: {', '.join(fields)}",
            )
    missing = [k for k in fields if k not in table]
    if missing:
        raise CaseError(
            source,
            f"vessel.{missing[0]}",
            f"missing vessel coefficient(s) {', '.join(missing)}; give preset ({presets}) "
            "or every coefficient",
        )
    values = {k: _real(table[k], source, f"vessel.{k}") for k in fields}
    try:
        return VesselParams(**values)
    except ValueError as exc:
        raise CaseError(source, "vessel", str(exc)) from None


def _case_from_dict(data: Mapping[str, Any], source: str) -> Case:
    _check_keys(data, "", source, _TOP_REQUIRED, _TOP_OPTIONAL)
    name = _string(data["name"], source, "name")
    title = _string(data.get("title", name), source, "title")
    description = _string(data.get("description", ""), source, "description")
    t_final = _real(data["t_final"], source, "t_final")
    if t_final <= 0:
        raise CaseError(source, "t_final", f"must be positive, got {t_final!r}")
    if "tail_start" in data:
        tail_start = _real(data["tail_start"], source, "tail_start")
    else:
        tail_start = default_tail_start(t_final)

    reference = _axes_signal(data, "reference", source)
    constraints = _table(data, "constraints", source)
    _check_keys(constraints, "constraints.", source, ("lower", "upper"))
    lower = _bound_signal(constraints, "lower", source)
    upper = _bound_signal(constraints, "upper", source)

    initial = _table(data, "initial", source)
    _check_keys(initial, "initial.", source, ("eta",), ("nu",))
    eta0 = _vector(initial["eta"], source, "initial.eta")
    nu0 = _vector(initial.get("nu", [0.0, 0.0, 0.0]), source, "initial.nu")

    gains_table = _table(data, "gains", source)
    _check_keys(gains_table, "gains.", source, ("H1", "H2", "kappa1"), ("beta",))
    with _source(source):
        gains = Gains(
            H1=_vector(gains_table["H1"], source, "gains.H1"),
            H2=_vector(gains_table["H2"], source, "gains.H2"),
            kappa1=_real(gains_table["kappa1"], source, "gains.kappa1"),
            beta=_real(gains_table.get("beta", 0.0), source, "gains.beta"),
        )

    disturbance = _axes_signal(data, "disturbance", source)
    vessel = _vessel(data, source)

    solver_table = _table(data, "solver", source) if "solver" in data else {}
    _check_keys(solver_table, "solver.", source, (), ("method", "rtol", "atol", "max_step"))
    defaults = SolverOptions()
    with _source(source):
        solver = SolverOptions(
            method=_string(solver_table.get("method", defaults.method), source, "solver.method"),
            rtol=_real(solver_table.get("rtol", defaults.rtol), source, "solver.rtol"),
            atol=_real(solver_table.get("atol", defaults.atol), source, "solver.atol"),
            max_step=_real(
                solver_table.get("max_step", defaults.max_step), source, "solver.max_step"
            ),
        )

    return Case(
        name=name,
        title=title,
        description=description,
        t_final=t_final,
        tail_start=tail_start,
        reference=reference,
        lower=lower,
        upper=upper,
        disturbance=disturbance,
        eta0=eta0,
        nu0=nu0,
        gains=gains,
        vessel=vessel,
        solver=solver,
        source=source,
    )


def _check_overrides(overrides: Mapping[str, Any], source: str) -> dict[str, float]:
    """Validated override values, ``None`` entries dropped."""
    checked: dict[str, float] = {}
    for key, value in overrides.items():
        if key not in _OVERRIDABLE:
            raise CaseError(
                source,
                key,
                f"cannot be overridden{_suggest(key, _OVERRIDABLE)}; "
                f"overridable: {', '.join(_OVERRIDABLE)}",
            )
        if value is not None:
            checked[key] = _real(value, source, key)
    return checked


def case_from_toml(text: str, *, source: str = "<string>", **overrides: Any) -> Case:
    """Build and validate a case from TOML text.

    Parameters
    ----------
    text : str
        The case file contents.
    source : str, optional
        Origin label used in error messages.
    **overrides
        ``t_final`` [s] and/or ``tail_start`` [s] replacing the file's values (``None``
        leaves a value as it is). A ``tail_start`` that is absent or equal to the default
        (:func:`default_tail_start`) follows an overridden ``t_final``.

    Returns
    -------
    Case
        The validated case.

    Raises
    ------
    CaseError
        If the text is not valid TOML or not a valid case.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(source, "", f"invalid TOML: {exc}") from None
    changes = _check_overrides(overrides, source)
    if "t_final" in changes and "tail_start" not in changes and "tail_start" in data:
        # a tail start equal to the default keeps following t_final
        t_final = data.get("t_final")
        if _is_default_tail(data["tail_start"], t_final):
            del data["tail_start"]
    data.update(changes)
    return _case_from_dict(data, source)


def _is_default_tail(tail_start: Any, t_final: Any) -> bool:
    numbers = (int, float)
    if isinstance(tail_start, bool) or isinstance(t_final, bool):
        return False
    if not isinstance(tail_start, numbers) or not isinstance(t_final, numbers):
        return False
    return bool(math.isfinite(t_final) and tail_start == default_tail_start(t_final))


def _builtin_resource(name: str) -> Any:
    return importlib.resources.files("ubf_verify.cases").joinpath(f"{name}.toml")


def case_text(name: str) -> str:
    """Raw TOML text of a built-in case.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN_CASES`.

    Raises
    ------
    CaseError
        If there is no built-in case of that name.
    """
    if name not in BUILTIN_CASES:
        raise CaseError(
            f"built-in:{name}",
            "",
            f"no built-in case named {name!r}{_suggest(name, BUILTIN_CASES)}; "
            f"built-in cases: {', '.join(BUILTIN_CASES)}",
        )
    return _builtin_resource(name).read_text(encoding="utf-8")


def list_cases() -> list[tuple[str, str]]:
    """Built-in cases as ``(name, description)`` pairs (the title if no description)."""
    result = []
    for name in BUILTIN_CASES:
        data = tomllib.loads(case_text(name))
        result.append((name, str(data.get("description") or data.get("title", ""))))
    return result


def load_case(case: str | os.PathLike[str] | Case, **overrides: Any) -> Case:
    """Load and validate a case.

    Parameters
    ----------
    case : str, path-like or Case
        A :class:`Case` (returned as is, or with the overrides applied), the name of a
        built-in case (see :func:`list_cases`), or the path of a TOML case file.
    **overrides
        ``t_final`` [s] and/or ``tail_start`` [s]; ``None`` values are ignored. A
        ``tail_start`` equal to the default follows an overridden ``t_final`` (see
        :func:`case_from_toml`).

    Returns
    -------
    Case
        The validated case.

    Raises
    ------
    CaseError
        If the file does not exist, cannot be read, is not valid TOML, or describes an
        invalid case.
    """
    if isinstance(case, Case):
        changes: dict[str, Any] = _check_overrides(overrides, case.source)
        if not changes:
            return case
        if "t_final" in changes and "tail_start" not in changes:
            if _is_default_tail(case.tail_start, case.t_final):
                changes["tail_start"] = default_tail_start(changes["t_final"])
        return case.replace(**changes)
    if isinstance(case, str) and case in BUILTIN_CASES:
        return case_from_toml(case_text(case), source=f"built-in:{case}", **overrides)
    if not isinstance(case, (str, os.PathLike)):
        raise CaseError("<case>", "", f"expected a case name, path or Case, got {case!r}")
    path = Path(case)
    source = os.fspath(case)
    if not path.is_file():
        what = "is a directory, not a case file" if path.is_dir() else "no such case file"
        raise CaseError(
            source,
            "",
            f"{what}{_suggest(source, BUILTIN_CASES)}; built-in cases: {', '.join(BUILTIN_CASES)}",
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(source, "", f"cannot read the case file: {exc}") from None
    return case_from_toml(text, source=source, **overrides)


# ---------------------------------------------------------------------------------------
# TOML writing


def _toml_string(text: str) -> str:
    """A TOML basic string."""
    out = ['"']
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_float(value: float) -> str:
    return repr(float(value))


def _toml_float_list(values: ArrayLike) -> str:
    return "[" + ", ".join(_toml_float(v) for v in np.asarray(values, dtype=float)) + "]"


def _toml_string_list(texts: tuple[str, ...]) -> str:
    return "[" + ", ".join(_toml_string(t) for t in texts) + "]"


def _toml_axes(signal: VectorSignal) -> list[str]:
    return [f"{axis} = {_toml_string(text)}" for axis, text in zip(AXES, signal.texts, strict=True)]
