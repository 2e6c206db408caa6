"""Butcher tableau of the Dormand-Prince 5(4) pair with its continuous extension.

Coefficients from J. R. Dormand and P. J. Prince, "A family of embedded
Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980), and the dense output
of L. F. Shampine, "Some practical Runge-Kutta formulas", Math. Comp. 46
(1986), in the form used by :class:`scipy.integrate.RK45` (the tests check
them against it). Written out as exact fractions so that the compiled
integrator does not depend on a private SciPy module.
"""

from __future__ import annotations

import numpy as np

__all__ = ["A", "B", "C", "E", "ERROR_ORDER", "N_STAGES", "ORDER", "P"]

#: Order of the propagated solution.
ORDER: int = 5
#: Order of the embedded error estimator (step controller exponent ``1 / (ERROR_ORDER + 1)``).
ERROR_ORDER: int = 4
#: Stages per step; the seventh (first-same-as-last) stage is the derivative at the step's end.
N_STAGES: int = 6

C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
#: Difference between the 5th- and 4th-order weights, over all seven stages.
E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
#: Dense output: ``y(t_old + x h) = y_old + h sum_j (K^T P)[:, j] x^(j+1)``, ``x`` in [0, 1].
P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [
            0.0,
            131558114200 / 32700410799,
            -68118460800 / 10900136933,
            87487479700 / 32700410799,
        ],
        [
            0.0,
            -1754552775 / 470086768,
            14199869525 / 1410260304,
            -10690763975 / 1880347072,
        ],
        [
            0.0,
            127303824393 / 49829197408,
            -318862633887 / 49829197408,
            701980252875 / 199316789632,
        ],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)
