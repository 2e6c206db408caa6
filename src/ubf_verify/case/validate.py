"""Validation of a case on its horizon: certified finiteness and positivity, the initial
state, and the assumptions of Theorem 2.

:func:`check_horizon` proves with interval arithmetic (:func:`ubf_verify.interval.certify`)
that on ``[0, t_final]`` every reference, disturbance and bound component and its first
two derivatives (the law needs ``eta_d``, ``k_l``, ``k_u`` up to the second derivative,
Eq. (28)) is finite and at most :data:`MAX_MAGNITUDE` in magnitude, and that every bound
is at least :data:`BOUND_FLOOR`. A time where this fails is a :class:`CaseError` naming the
expression, the time and the interval examined; a part the proof cannot settle is checked
on a dense grid and, when nothing fails there, reported as a warning (the run-time guards
of the simulators then apply).

:func:`theory_warnings` names the gains and bounds for which Theorem 2 gives no guarantee.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Protocol

import numpy as np

from ..interval import Certificate, certify
from ..signals import AXES, ScalarSignal, VectorSignal
from .fields import DISTURBANCE_AXES, CaseError


class Case(Protocol):
    """What the validators read of a case (:class:`ubf_verify.case.model.Case` has it); typed
    structurally so that validation sits below the model that calls it."""

    source: str
    t_final: float
    eta0: Any
    gains: Any
    reference: VectorSignal
    lower: VectorSignal
    upper: VectorSignal
    disturbance: VectorSignal

__all__ = [
    "BOUND_FLOOR",
    "MAX_MAGNITUDE",
    "SIGNAL_FIELDS",
    "check_horizon",
    "check_initial",
    "signal_key",
    "theory_warnings",
]

#: Smallest accepted value of a bound on the horizon [m or rad]: a smaller bound cannot be
#: resolved against positions of tens of metres in double precision.
BOUND_FLOOR = 1e-9

#: Largest accepted magnitude of a reference, disturbance or bound and of its first two
#: derivatives on the horizon (in the signal's units per s^k).
MAX_MAGNITUDE = 1e9

#: (Case attribute, key prefix, whether "inf" is allowed).
SIGNAL_FIELDS = (
    ("reference", "reference", False),
    ("disturbance", "disturbance", False),
    ("lower", "constraints.lower", True),
    ("upper", "constraints.upper", True),
)

_UNITS = ("m", "m", "rad")
_ORDERS = ("", "'s first derivative", "'s second derivative")
_GRID_POINTS = 20_001
_TEXT_CHARS = 60


def signal_key(section: str, axis: int) -> str:
    """Dotted key of one component: ``reference.x``, ``disturbance.u`` or
    ``constraints.lower[0]``."""
    if section.startswith("constraints."):
        return f"{section}[{axis}]"
    if section == "disturbance":
        return f"{section}.{DISTURBANCE_AXES[axis]}"
    return f"{section}.{AXES[axis]}"


def _text(component: ScalarSignal) -> str:
    text = component.text
    return repr(text if len(text) <= _TEXT_CHARS else text[: _TEXT_CHARS - 3] + "...")


def _refusal(case: Case, key: str, what: str, order: int, component: ScalarSignal,
             cert: Certificate) -> CaseError:  # fmt: skip
    subject = f"{what} {_text(component)}{_ORDERS[order]}"
    a, b = cert.interval
    value = "no real value" if cert.value is None else f"value {cert.value:.3g}"
    if b - a > 1e-6 * (1.0 + abs(cert.t)):
        box = f"examined [{a:.7g}, {b:.7g}] s"
    else:
        box = f"examined a box of width {b - a:.2g} s"
    where = f"at t = {cert.t:.7g} s ({value}; {box})"
    horizon = f"[0, t_final] = [0, {case.t_final:g}] s"
    if cert.reason == "below floor":
        why = (f"falls below {BOUND_FLOOR:g} {where}; bounds must stay >= {BOUND_FLOOR:g} "
               f"on {horizon}")  # fmt: skip
    elif cert.reason in ("not real", "not finite"):
        why = f"is not finite {where}; it must be finite on {horizon}"
    else:
        why = (f"exceeds {MAX_MAGNITUDE:g} in magnitude {where}; values and first two "
               f"derivatives must stay within {MAX_MAGNITUDE:g} on {horizon}")  # fmt: skip
    return CaseError(case.source, key, f"{subject} {why}")


def _grid_failure(component: ScalarSignal, order: int, span: tuple[float, float],
                  floor: float | None) -> tuple[float, float] | None:  # fmt: skip
    """First grid time in ``span`` where the jet fails, with its value."""
    grid = np.linspace(span[0], span[1], _GRID_POINTS)
    values = component.jet(grid)[..., order]
    bad = ~np.isfinite(values) | (np.abs(values) > MAX_MAGNITUDE)
    if floor is not None:
        bad |= values < floor
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    return float(grid[i]), float(values[i])


@functools.lru_cache(maxsize=4096)
def _certified(expr, t_final: float, floor: float | None) -> Certificate:
    """:func:`certify` on ``[0, t_final]``, remembered: cases that share signals (the members
    of a campaign, a case and its copies) prove each expression once per process."""
    return certify(expr, 0.0, t_final, limit=MAX_MAGNITUDE, floor=floor)


def check_horizon(case: Case) -> list[str]:
    """Prove every signal finite (with two derivatives) and every bound positive.

    Returns
    -------
    list of str
        Warnings for the parts the interval proof left open (nothing failed on a grid
        there).

    Raises
    ------
    CaseError
        At the first expression, derivative order and time where a condition fails.
    """
    notes: list[str] = []
    for field, section, _ in SIGNAL_FIELDS:
        is_bound = section.startswith("constraints.")
        what = "bound" if is_bound else section
        signal: VectorSignal = getattr(case, field)
        for axis, component in enumerate(signal.components):
            if component.is_infinite:
                continue
            key = signal_key(section, axis)
            for order, expr in enumerate(component.derivatives):
                floor = BOUND_FLOOR if is_bound and order == 0 else None
                cert = _certified(expr, case.t_final, floor)
                if cert.status == "refuted":
                    raise _refusal(case, key, what, order, component, cert)
                if cert.status == "inconclusive":
                    hit = _grid_failure(component, order, cert.interval, floor)
                    if hit is not None:
                        t, value = hit
                        cert = Certificate("refuted", t, value, cert.interval,
                                           _grid_reason(value, floor), cert.boxes)  # fmt: skip
                        raise _refusal(case, key, what, order, component, cert)
                    a, b = cert.interval
                    notes.append(
                        f"{case.source}: {key}: could not prove {what} {_text(component)}"
                        f"{_ORDERS[order]} finite{' and positive' if floor else ''} on "
                        f"[{a:.6g}, {b:.6g}] s (a grid check found nothing); the run-time "
                        "guards apply"
                    )
    return notes


def _grid_reason(value: float, floor: float | None) -> str:
    if math.isnan(value):
        return "not real"
    if math.isinf(value):
        return "not finite"
    if floor is not None and value < floor:
        return "below floor"
    return "too large"


def check_initial(case: Case) -> None:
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


def theory_warnings(case: Case) -> list[str]:
    """Where the assumptions of Theorem 2 fail for this case (one line each).

    - ``beta1 > 0`` (Eq. (33)) needs ``H2 - I/2`` positive definite and ``kappa1 > 1``;
      otherwise the bound (35) does not apply.
    - With ``beta = 0``, ``Hbar1_i = sqrt((k_l'/k_l)^2 + (k_u'/k_u)^2)`` (Eq. (17)) is not
      differentiable where both rates vanish while the bounds vary, and ``alpha_dot``
      (Eq. (28)) jumps there.
    """
    g = case.gains
    notes: list[str] = []
    h2_min = float(np.min(g.H2))
    if h2_min <= 0.5:
        notes.append(
            f"{case.source}: gains.H2: H2 - I/2 is not positive definite (min H2 = {h2_min:g} "
            "<= 0.5), so beta1 <= 0 in Eq. (33) and the bound (35) of Theorem 2 does not apply"
        )
    if g.kappa1 <= 1:
        notes.append(
            f"{case.source}: gains.kappa1: kappa1 = {g.kappa1:g} <= 1, so beta1 <= 0 in "
            "Eq. (33) and the bound (35) of Theorem 2 does not apply"
        )
    if g.beta == 0:
        kinks = [(AXES[axis], t) for axis in range(3) if (t := _hbar_kink(case, axis)) is not None]
        if kinks:
            where = ", ".join(f"{axis} at t = {t:.6g} s" for axis, t in kinks)
            notes.append(
                f"{case.source}: constraints: both bound rates vanish at once ({where}) with "
                "gains.beta = 0, so Hbar1 (Eq. (17)) is not differentiable there; set beta > 0 "
                "for a smooth law"
            )
    return notes


def _hbar_kink(case: Case, axis: int) -> float | None:
    """A time where both bound rates of ``axis`` vanish but not identically, else ``None``."""
    return _rates_vanish(case.lower.components[axis], case.upper.components[axis], case.t_final)


@functools.lru_cache(maxsize=1024)
def _rates_vanish(lower: ScalarSignal, upper: ScalarSignal, t_final: float) -> float | None:
    """:func:`_hbar_kink` of one pair of bounds on ``[0, t_final]`` (remembered)."""
    varying = [c for c in (lower, upper) if not (c.is_infinite or c.is_constant)]
    if not varying:
        return None
    grid = np.linspace(0.0, t_final, _GRID_POINTS)

    def rate(c: ScalarSignal, t: np.ndarray | float) -> np.ndarray:
        jet = c.jet(t)
        return jet[..., 1] / jet[..., 0]

    with np.errstate(all="ignore"):
        rates = [rate(c, grid) for c in varying]
    scales = [float(np.max(np.abs(r))) for r in rates]
    if not all(np.isfinite(s) and s > 0 for s in scales):
        return None
    from scipy.optimize import brentq  # 0.5 s to import; most cases never need it

    first, r = varying[0], rates[0]
    for i in np.flatnonzero(np.sign(r[:-1]) * np.sign(r[1:]) <= 0):
        a, b = float(grid[i]), float(grid[i + 1])
        t0 = a if r[i] == 0 else (b if r[i + 1] == 0 else
                                  brentq(lambda s: float(rate(first, s)), a, b))  # fmt: skip
        if all(abs(float(rate(c, t0))) <= 1e-6 * s
               for c, s in zip(varying[1:], scales[1:], strict=True)):  # fmt: skip
            return t0
    return None
