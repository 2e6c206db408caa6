"""The sympy symbols of the project, each defined once with its unit.

A barrier's definition (:mod:`ubf_verify.methods.definition`) is written in :data:`E`,
:data:`K` and :data:`Z`, its closed forms near the boundary in :data:`D`; the closed loop in
error coordinates (:mod:`ubf_verify.loop_symbolic`) adds the velocity error :data:`W`, the
gains, the bounds of both sign regions with their rates, and ``Hbar1``. Those modules
present the symbols they use under the same names, so an expression built in one is an
expression in the symbols of the other (sympy symbols with the same name and assumptions are
equal).
"""

from __future__ import annotations

import sympy

__all__ = ["BETA", "D", "E", "H1", "HBAR", "K", "KL", "KLD", "KU", "KUD", "T", "W", "Z", "ZD"]

#: Time ``t`` [s]: every parsed signal expression depends on it.
T = sympy.Symbol("t", real=True)
#: Time derivative ``z_dot`` of one axis' position error [m/s or rad/s].
ZD = sympy.Symbol("z_dot", real=True)

#: Normalised error ``E = z / k`` [-] (Eq. (7)).
E = sympy.Symbol("E", real=True)
#: Selected bound ``k`` (Eq. (6)) [m or rad].
K = sympy.Symbol("k", positive=True)
#: Position error of one axis ``z = z1_i`` [m or rad].
Z = sympy.Symbol("z", real=True)
#: Distance to the boundary ``d = 1 - |E|`` [-].
D = sympy.Symbol("d", positive=True)

#: ``w = (R(psi) z2)_i``, the velocity error seen in the earth frame [m/s or rad/s].
W = sympy.Symbol("w", real=True)
#: Gain ``H1_i`` of (17) [1/s].
H1 = sympy.Symbol("H1", positive=True)
#: Regularisation ``beta`` under the root of ``Hbar1`` [1/s^2] (0 in the paper).
BETA = sympy.Symbol("beta", nonnegative=True)
#: Bound magnitudes ``k_l``, ``k_u`` of the axis [m or rad].
KL, KU = sympy.symbols("k_l k_u", positive=True)
#: Their rates ``k_l_dot``, ``k_u_dot`` [m/s or rad/s].
KLD, KUD = sympy.symbols("k_l_dot k_u_dot", real=True)
#: ``Hbar1_i`` as a symbol (>= 0) [1/s]; its value is
#: :func:`~ubf_verify.loop_symbolic.hbar1_expr`.
HBAR = sympy.Symbol("Hbar1", nonnegative=True)
