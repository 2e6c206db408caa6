"""Symbolic model of one axis of the closed loop, for the audits of (15), (22) and (25).

``V1 = sum_i V_i(z1_i, k_i)`` is a sum of one-axis terms, and so are (15) and (22); the cross
term ``Upsilon^T R z2`` is ``sum_i Upsilon_i w_i`` with ``w = R(psi) z2``. One axis with a
symbol ``w`` for ``(R z2)_i`` therefore decides each claim exactly. On the sign region
``z > 0`` the selected bound is ``k = k_u``; on ``z < 0`` it is ``k = k_l`` (Eqs. (5)-(6)).

The loop is the one the method defines (:mod:`ubf_verify.loop_symbolic`, derived from its
barrier, its ``n`` and its ``[law] hbar1``, and tested against the law the simulator
integrates):

    z_dot = w - (H1 + [hbar1] Hbar1) z - [n derived] n,
    Hbar1 = sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta).

``V``, ``Upsilon = k^(p-1) f'(E)`` and ``n = k_dot g(E)`` are the law's (spec section 8). For
the paper's two barriers with the paper's laws the model adds what the paper prints ((15),
(25), (40), the right side of (22)); for any other barrier the right side of (22) is
``-H1 z Upsilon + Upsilon w``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy

from ..expressions import is_zero
from ..loop_symbolic import BETA, H1, HBAR, KL, KLD, KU, KUD, AxisLoop, W, Z, axis_loop
from ..loop_symbolic import REGIONS as _SIDES
from ..symbols import ZD, T

__all__ = ["AxisModel", "axis_model", "is_zero", "nonpositive_certificate", "REGIONS"]

#: Sign regions of ``z1_i``: name -> (sign, selected bound).
REGIONS: dict[str, tuple[int, str]] = {text: (sign, side) for side, (sign, text) in
                                       _SIDES.items()}  # fmt: skip

t = T


@dataclass
class AxisModel:
    """Expressions of one axis on one sign region (symbols: :mod:`ubf_verify.loop_symbolic`).

    Attributes
    ----------
    V : sympy.Expr
        Barrier value in ``z``, ``k`` (the law's definition).
    dV_dt : sympy.Expr
        True total time derivative with ``z_dot`` a free symbol.
    dV_dt_loop : sympy.Expr
        True total time derivative along the method's closed loop (``z_dot`` substituted),
        with the symbol ``HBAR`` standing for ``Hbar1`` where the law has it.
    Upsilon : sympy.Expr
        The law's gradient term ``k^(p-1) f'(E)`` (what the kernels are generated from).
    Upsilon_printed : sympy.Expr or None
        The paper's (25) or (40) for the paper's barriers, else ``None``.
    dV_dz : sympy.Expr
        ``partial V / partial z``.
    printed_15 : sympy.Expr or None
        The paper's expression (15) (universal barrier only).
    chain_E_k : sympy.Expr
        ``(dV/dE)|_k E_dot + (dV/dk)|_E k_dot`` with ``V`` written in ``(E, k)``.
    rhs_22 : sympy.Expr
        Right side of (22) (or of its traditional analogue).
    k, k_dot : sympy.Symbol
        The selected bound and its rate.
    Hbar1 : sympy.Expr
        ``sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta)``, or 0 when the law has no Hbar1.
    n : sympy.Expr
        The law's Remark 3 term (0 for ``n = "zero"``).
    loop : AxisLoop
        The method's closed loop on this region.
    """

    V: Any
    dV_dt: Any
    dV_dt_loop: Any
    Upsilon: Any
    Upsilon_printed: Any
    dV_dz: Any
    printed_15: Any
    chain_E_k: Any
    rhs_22: Any
    k: Any
    k_dot: Any
    Hbar1: Any
    n: Any
    loop: AxisLoop


def axis_model(barrier: Any, side: str) -> AxisModel:
    """Build the expressions of :class:`AxisModel` for ``barrier`` on region ``side``.

    Parameters
    ----------
    barrier : str or Method
        A barrier as the checks accept it (a built-in name, a method id or file).
    side : {"u", "l"}
        ``"u"``: ``z > 0`` with ``k = k_u``; ``"l"``: ``z < 0`` with ``k = k_l``.
    """
    from ..methods import definition as dfn
    from ._subject import resolve_subject

    sub = resolve_subject(barrier)
    paper = sub.paper
    defn = sub.definition
    loop = axis_loop(sub, side)
    k, kd = loop.k, loop.k_dot
    zf = sympy.Function("z", real=True)(t)
    kf = sympy.Function(str(k), positive=True)(t)
    subs_fun = {sympy.Derivative(zf, t): ZD, sympy.Derivative(kf, t): kd}
    dV_dt = sympy.diff(loop.V.xreplace({Z: zf, k: kf}), t).subs(subs_fun).subs({zf: Z, kf: k})
    V = loop.V
    E = Z / k
    printed = None
    Upsilon_printed = None
    if paper == "universal":
        Upsilon_printed = k**2 * Z / (k**2 - Z**2)  # (25)
        printed = (
            k**2 * E / (1 - E**2) * (ZD - kd * Z / k) / k
            + k * sympy.log(k**2 / (k**2 - Z**2)) * kd
            - k * Z**2 / (k**2 - Z**2) * kd
        )  # (15)
        rhs = -H1 * k**2 * E**2 / (1 - E**2) + loop.Upsilon * W  # (22)
    else:
        if paper == "traditional":
            Upsilon_printed = E / (k * (1 - E**2))  # (40)
        rhs = -H1 * Z * loop.Upsilon + loop.Upsilon * W
    dV_dt_loop = dV_dt.subs(ZD, loop.z1_dot)
    E_dot = (ZD - kd * Z / k) / k
    chain = (sympy.diff(defn.V, dfn.E) * E_dot + sympy.diff(defn.V, dfn.K) * kd).xreplace(
        {dfn.E: E, dfn.K: k})  # fmt: skip
    return AxisModel(
        V=V, dV_dt=dV_dt, dV_dt_loop=dV_dt_loop, Upsilon=loop.Upsilon,
        Upsilon_printed=Upsilon_printed, dV_dz=sympy.diff(V, Z), printed_15=printed,
        chain_E_k=chain, rhs_22=rhs, k=k, k_dot=kd, Hbar1=loop.Hbar1, n=loop.n, loop=loop,
    )  # fmt: skip


def simplest(expr: Any) -> Any:
    """A simplified form of ``expr`` for reports."""
    return sympy.factor(sympy.simplify(sympy.expand_log(expr, force=True)))


def nonpositive_certificate(expr: Any, m: AxisModel) -> dict[str, Any]:
    """Try to prove ``expr <= 0`` on the constraint set (``|z| < k``, ``z != 0``).

    ``expr`` is divided by ``Q = z^2/(k^2 - z^2) > 0``; the quotient must be free of ``z`` and
    ``w`` and of the form ``a Hbar1 + c`` with ``a <= 0``. Then ``a Hbar1 + c <= 0`` follows
    from ``c <= 0`` when ``a = 0``, and otherwise from ``Hbar1 >= 0`` and
    ``Hbar1^2 - (c/a)^2 >= 0`` (the radicand of ``Hbar1`` minus ``(c/a)^2``, checked for
    nonnegativity by sympy), which gives ``Hbar1 >= |c/a|``. ``expr`` carries ``Hbar1`` as
    the symbol ``HBAR``.

    Returns
    -------
    dict
        ``proven`` (bool), ``quotient`` (text) and the steps.
    """
    Q = Z**2 / (m.k**2 - Z**2)
    quotient = sympy.simplify(sympy.cancel(sympy.together(expr / Q)))
    out: dict[str, Any] = {"Q": str(Q), "quotient_expr_over_Q": str(quotient), "proven": False}
    if quotient.has(Z) or quotient.has(W):
        out["reason"] = "quotient depends on z or w"
        return out
    q = sympy.expand(quotient)
    if sympy.Poly(q, HBAR).degree() > 1:
        out["reason"] = "quotient is not affine in Hbar1"
        return out
    a = q.coeff(HBAR, 1)
    c = sympy.simplify(q.coeff(HBAR, 0))
    out["a"], out["c"] = str(a), str(c)
    if not a.is_nonpositive:
        out["reason"] = "coefficient of Hbar1 not provably <= 0"
        return out
    if a == 0:
        out["proven"] = bool(c.is_nonpositive)
        return out
    radicand = m.Hbar1**2
    gap = sympy.simplify(sympy.expand(radicand - (c / a) ** 2))
    out["Hbar1^2 - (c/a)^2"] = str(gap)
    out["proven"] = bool(gap.is_nonnegative)
    if not out["proven"]:
        out["reason"] = "Hbar1^2 - (c/a)^2 not provably >= 0"
    return out


def numeric_point(
    expr: Any,
    m: AxisModel,
    side: str,
    rng: np.random.Generator,
    tries: int = 2000,
    want: str = "positive",
) -> dict[str, float] | None:
    """A random point of the region where ``expr`` is ``> 0`` (``want="positive"``) or ``!= 0``.

    Samples ``|E| < 1`` on the region's side, bounds, rates, gains and ``w``; returns the
    first point found, with the value, or ``None``.
    """
    expr = expr.subs(HBAR, m.Hbar1)
    syms = sorted(expr.free_symbols, key=str)
    f = sympy.lambdify(syms, expr, modules="mpmath")
    for _ in range(tries):
        vals = {
            KL: rng.uniform(0.1, 3.0), KU: rng.uniform(0.1, 3.0),
            KLD: rng.uniform(-2.0, 2.0), KUD: rng.uniform(-2.0, 2.0),
            H1: rng.uniform(0.1, 5.0), BETA: 0.0, W: rng.uniform(-3.0, 3.0),
            ZD: rng.uniform(-3.0, 3.0),
        }  # fmt: skip
        kval = vals[KU] if side == "u" else vals[KL]
        E = rng.uniform(0.01, 0.99) * (1 if side == "u" else -1)
        vals[Z] = E * kval
        try:
            value = float(f(*[vals[s] for s in syms]))
        except (ValueError, ZeroDivisionError, TypeError):
            continue
        if (want == "positive" and value > 1e-9) or (want == "nonzero" and abs(value) > 1e-9):
            return {str(s): float(vals[s]) for s in syms} | {"E": E, "value": value}
    return None
