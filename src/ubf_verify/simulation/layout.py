"""Where each quantity sits in the state vector and in the flat jet of a case's signals.

State
-----
One closed loop has the state ``x = [eta (3), nu (3), x2_hat (3)]``: the pose
``eta = [x, y, psi]`` [m, m, rad], the body velocities ``nu = [u, v, r]``
[m/s, m/s, rad/s] of Eq. (1) and, with the observer of Eq. (24), its state
``x2_hat`` [m/s, m/s, rad/s]. An ensemble stacks the members' states, member
``i`` at ``[i * n, (i + 1) * n)`` with ``n = state_size(observer)``.

Parameters
----------
The compiled backend passes the constants of one loop as one float64 vector ``p``, so
one compiled right-hand side serves every gain, vessel and observer setting: ``H1``
at :data:`P_H1` (3), ``H2`` at :data:`P_H2` (3), ``beta``, ``kappa1``, the law's
``Hbar1`` switch and the observer switch (1.0 or 0.0), ``M`` and ``M^-1`` row by row
(9 each) and the 18 coefficients of :func:`~ubf_verify.vessel.coriolis_damping` of the
controller's model; then what a case may add to the nominal loop
(:mod:`ubf_verify.case.uncertainty`): a plant switch (1.0 when the plant differs from
the model), the plant's ``M^-1`` (9) and coefficients (18), the actuator limits
``tau_max`` (3, ``inf`` for none), the number ``K`` of noise sinusoids per channel (0: no
noise) and the noise table: amplitudes, frequencies and phases, each
``6 x`` :data:`~ubf_verify.case.uncertainty.MAX_NOISE_COMPONENTS` row by row (channel
``c`` of ``x, y, psi, u, v, r``, sinusoid ``j`` at ``c * MAX_NOISE_COMPONENTS + j``),
and last the disturbance scale (the vessel receives ``scale * d(t)``).
:data:`P_SIZE` floats in all; :func:`loop_parameters` builds it.

Jet
---
The four time signals of a case, ``eta_d``, ``k_l``, ``k_u`` and ``d``, each with
its value and first two time derivatives, are flattened ``[signal][order][axis]``
into 36 floats: entry ``jet_index(s, order, axis) = 9 s + 3 order + axis`` with
``s`` in :data:`SIGNALS` order. An absent bound is ``inf`` with zero derivatives.
:class:`JetEvaluator` computes the whole jet at one instant from one compiled
function.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np
import sympy
from numpy.typing import NDArray

from ..case import Case
from ..case.uncertainty import MAX_NOISE_COMPONENTS
from ..expressions import TIME
from ..signals import AXES, VectorSignal  # AXES: the names of eta = [x, y, psi]

__all__ = [
    "AXES",
    "ETA",
    "NU",
    "X2_HAT",
    "SIGNALS",
    "REFERENCE",
    "LOWER",
    "UPPER",
    "DISTURBANCE",
    "JET_SIZE",
    "LAW_JET_SIZE",
    "JetEvaluator",
    "initial_state",
    "jet_evaluator",
    "jet_index",
    "loop_parameters",
    "state_size",
    "P_BETA",
    "P_CD",
    "P_H1",
    "P_H2",
    "P_HBAR",
    "P_KAPPA1",
    "P_M",
    "P_MINV",
    "P_OBSERVER",
    "P_MISMATCH",
    "P_PLANT_MINV",
    "P_PLANT_CD",
    "P_TAU_MAX",
    "P_NOISE_K",
    "P_NOISE_AMP",
    "P_NOISE_OMEGA",
    "P_NOISE_PHASE",
    "P_D_SCALE",
    "P_SIZE",
]

#: Slices of one loop's state: pose, body velocities, observer state.
ETA = slice(0, 3)
NU = slice(3, 6)
X2_HAT = slice(6, 9)

#: The signals of the jet, in order.
SIGNALS = ("reference", "lower", "upper", "disturbance")
#: Offset of each signal's block of 9 entries in the flat jet.
REFERENCE, LOWER, UPPER, DISTURBANCE = 0, 9, 18, 27
#: Entries of the whole jet, and of the part the control law reads (reference and bounds).
JET_SIZE = 36
LAW_JET_SIZE = 27


#: Offsets in the parameter vector of one loop (see the module notes).
P_H1, P_H2, P_BETA, P_KAPPA1, P_HBAR, P_OBSERVER, P_M, P_MINV, P_CD = 0, 3, 6, 7, 8, 9, 10, 19, 28
#: Offsets of the plant, actuator and noise entries (see the module notes).
P_MISMATCH, P_PLANT_MINV, P_PLANT_CD, P_TAU_MAX, P_NOISE_K = 46, 47, 56, 74, 77
P_NOISE_AMP = 78
P_NOISE_OMEGA = P_NOISE_AMP + 6 * MAX_NOISE_COMPONENTS
P_NOISE_PHASE = P_NOISE_OMEGA + 6 * MAX_NOISE_COMPONENTS
#: Offset of the disturbance scale (the vessel receives ``p[P_D_SCALE] * d(t)``).
P_D_SCALE = P_NOISE_PHASE + 6 * MAX_NOISE_COMPONENTS
#: Length of the parameter vector.
P_SIZE = P_D_SCALE + 1


def loop_parameters(case: Case, use_hbar: bool, observer: bool) -> NDArray[np.float64]:
    """The parameter vector of one closed loop (layout in the module notes).

    Parameters
    ----------
    case : Case
        Gains (``H1``, ``H2``, ``beta``, ``kappa1``), the controller's vessel (``M``,
        ``C + D``), the plant, the actuator limits and the measurement noise.
    use_hbar : bool
        Whether the law carries ``Hbar1`` of Eq. (17).
    observer : bool
        Whether the observer of Eq. (24) is in the loop.
    """
    g = case.gains
    v = case.vessel
    p = np.empty(P_SIZE)
    p[P_H1 : P_H1 + 3] = np.asarray(g.H1, float)
    p[P_H2 : P_H2 + 3] = np.asarray(g.H2, float)
    p[P_BETA] = float(g.beta)
    p[P_KAPPA1] = float(g.kappa1)
    p[P_HBAR] = 1.0 if use_hbar else 0.0
    p[P_OBSERVER] = 1.0 if observer else 0.0
    p[P_M : P_M + 9] = np.asarray(v.M, float).ravel()
    p[P_MINV : P_MINV + 9] = np.asarray(v.M_inv, float).ravel()
    p[P_CD : P_CD + 18] = np.asarray(v.cd_coefficients, float)
    plant = case.plant_vessel
    p[P_MISMATCH] = 0.0 if plant == v else 1.0
    p[P_PLANT_MINV : P_PLANT_MINV + 9] = np.asarray(plant.M_inv, float).ravel()
    p[P_PLANT_CD : P_PLANT_CD + 18] = np.asarray(plant.cd_coefficients, float)
    p[P_TAU_MAX : P_TAU_MAX + 3] = math.inf if case.actuator is None else case.actuator.tau_max
    p[P_NOISE_K] = 0.0
    p[P_NOISE_AMP:] = 0.0
    noise = case.active_noise
    if noise is not None:
        K = noise.components
        p[P_NOISE_K] = float(K)
        for offset, values in zip((P_NOISE_AMP, P_NOISE_OMEGA, P_NOISE_PHASE), noise.table,
                                  strict=True):  # fmt: skip
            block = p[offset : offset + 6 * MAX_NOISE_COMPONENTS].reshape(6, MAX_NOISE_COMPONENTS)
            block[:, :K] = values
    p[P_D_SCALE] = case.disturbance_scale
    return p


def state_size(observer: bool) -> int:
    """Length of one loop's state: 9 with the observer, 6 without."""
    return 9 if observer else 6


def initial_state(eta0: NDArray, nu0: NDArray, observer: bool) -> NDArray[np.float64]:
    """``[eta0, nu0, 0]`` (or ``[eta0, nu0]``), along the last axis; ``x2_hat(0) = 0``."""
    eta0 = np.asarray(eta0, float)
    parts = [eta0, np.asarray(nu0, float)] + ([np.zeros_like(eta0)] if observer else [])
    return np.concatenate(parts, axis=-1)


def jet_index(signal: str, order: int, axis: int) -> int:
    """Position of ``d^order signal_axis / dt^order`` in the flat jet."""
    return 9 * SIGNALS.index(signal) + 3 * order + axis


class JetEvaluator:
    """Jets of several vector signals at one instant, from one compiled function.

    Parameters
    ----------
    signals : sequence of VectorSignal
        Signals to evaluate together (reference, bounds, disturbance).

    Notes
    -----
    Calling the evaluator with a float ``t`` [s] returns a flat list of
    ``9 * len(signals)`` floats, signal by signal in the layout
    ``[order][axis]`` of :meth:`VectorSignal.jet` (``inf`` value and zero
    derivatives for an absent bound). Where the compiled function fails (a
    domain error of the :mod:`math` module) the signals' own ``jet`` is used.
    """

    def __init__(self, signals: Sequence[VectorSignal]) -> None:
        self.signals = tuple(signals)
        exprs = [
            c.derivatives[order] for s in self.signals for order in range(3) for c in s.components
        ]
        self._compiled: Callable[[float], list[float]] = sympy.lambdify(
            TIME, exprs, modules="math", cse=True
        )

    def __call__(self, t: float) -> list[float]:
        try:
            return [float(v) for v in self._compiled(t)]
        except (ValueError, OverflowError, ZeroDivisionError, TypeError):
            return [v for s in self.signals for v in s.jet(float(t)).ravel().tolist()]


@functools.lru_cache(maxsize=64)
def _cached_evaluator(signals: tuple[VectorSignal, ...]) -> JetEvaluator:
    return JetEvaluator(signals)


def jet_evaluator(case: Case) -> JetEvaluator:
    """Evaluator of the :data:`SIGNALS` of ``case``, in that order (:data:`JET_SIZE` floats).

    Evaluators are cached by signal, so cases with the same signals share one.
    """
    return _cached_evaluator((case.reference, case.lower, case.upper, case.disturbance))
