"""The closed loop in error coordinates, symbolically, from a method's own definition.

One axis ``i`` of the loop (4), (17), (28) (Eqs. (39)-(40) for the traditional design) in the
error coordinates ``z = z1_i`` and ``w = (R(psi) z2)_i``. The virtual control (17) as
:func:`ubf_verify.control_law.control_terms` implements it,

    alpha = R^T(psi) (eta_d_dot - (H1 + [hbar1] Hbar1) z1 - [n derived] n),

gives with ``z1_dot = R nu - eta_d_dot`` and ``z2 = nu - alpha`` (Eq. (4))

    z_dot = w - (H1 + [hbar1] Hbar1) z - [n derived] n                     (4), (17)

where the brackets are the method's ``[law]`` choices: ``hbar1 = false`` drops the
bound-rate gain, ``n = "zero"`` the compensation (as (39) does). Everything else comes from
the method's one barrier definition (:class:`~ubf_verify.methods.definition.BarrierDefinition`,
``V = k^p f(E)``, spec section 8), from the same univariate pieces the simulator's kernels are
generated from (:mod:`ubf_verify.kernels.array`):

    V = k^p f(E),  Upsilon = dV/dz = k^(p-1) f'(E)  (25),  dV/dk = k^(p-1) h(E),
    n = k_dot g(E)  (Remark 3; g = h / f'),   E = z / k  (7).

Sign regions (Eqs. (5)-(6)): on ``z > 0`` the selected bound is ``k = k_u``, on ``z < 0`` it is
``k = k_l``; ``Hbar1`` involves the rates of both bounds of the axis:

    Hbar1 = sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta)                (17)

Expressions carry ``Hbar1`` as the nonnegative symbol :data:`HBAR` (so a proof can use
``HBAR >= 0`` and ``HBAR^2`` = the radicand); :meth:`AxisLoop.with_hbar1` substitutes the square
root. The model covers finite bounds (``0 < k < inf``) on the open constraint set
``0 < |z| < k``; an axis without a bound (``k = inf``, so ``k_dot = 0``, ``n = 0``) is not part
of it.

Symbols
-------
``z`` (:data:`Z`) position error ``z1_i`` [m or rad]; ``w`` (:data:`W`) ``(R z2)_i`` [m/s or
rad/s] (not the ``w`` of :func:`~ubf_verify.control_law.control_terms`); ``H1`` (:data:`H1`)
gain ``H1_i`` > 0 [1/s]; ``beta`` (:data:`BETA`) regularisation under the root [1/s^2];
``k_l``, ``k_u`` (:data:`KL`, :data:`KU`) bound magnitudes > 0 [m or rad]; ``k_l_dot``,
``k_u_dot`` (:data:`KLD`, :data:`KUD`) their rates; ``Hbar1`` (:data:`HBAR`) >= 0 [1/s].
Defined in :mod:`ubf_verify.symbols` (with :data:`~ubf_verify.symbols.E` and the other
symbols of a barrier's definition) and presented here.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Any

import sympy

from .methods.registry import Method, MethodChoice, resolve_method
from .symbols import BETA, H1, HBAR, KL, KLD, KU, KUD, W, Z  # the loop's symbols, presented here
from .symbols import E as _E

__all__ = [
    "BETA",
    "H1",
    "HBAR",
    "KL",
    "KLD",
    "KU",
    "KUD",
    "REGIONS",
    "W",
    "Z",
    "AxisLoop",
    "ClosedLoop",
    "ErrorLoop",
    "axis_loop",
    "closed_loop",
    "error_loop",
    "hbar1_expr",
]

#: Sign regions of ``z``: key -> (sign of ``z``, description). Eqs. (5)-(6).
REGIONS: dict[str, tuple[int, str]] = {"u": (1, "z1 > 0 (k = k_u)"),
                                       "l": (-1, "z1 < 0 (k = k_l)")}  # fmt: skip


def hbar1_expr() -> sympy.Expr:
    """``Hbar1 = sqrt((k_l_dot/k_l)^2 + (k_u_dot/k_u)^2 + beta)`` of Eq. (17) [1/s]."""
    return sympy.sqrt((KLD / KL) ** 2 + (KUD / KU) ** 2 + BETA)


@dataclass(frozen=True, eq=False)
class AxisLoop:
    """One axis of the closed loop on one sign region, as sympy expressions.

    Expressions are in the symbols of the module notes (``z``, ``w``, ``H1``, ``Hbar1``, the
    region's ``k`` and ``k_dot``); ``Hbar1`` appears as :data:`HBAR`.

    Attributes
    ----------
    method_id : str
        The controller x observer id the loop was built from.
    side : {"u", "l"}
        The sign region (:data:`REGIONS`).
    sign : int
        ``+1`` on ``z > 0``, ``-1`` on ``z < 0``.
    k, k_dot : sympy.Symbol
        The selected bound (:data:`KU` or :data:`KL`) and its rate.
    use_hbar : bool
        The method's ``[law] hbar1``.
    derive_n : bool
        The method's ``[law] n`` is ``"derived"`` (else ``n = 0``).
    observer : bool
        The observer setting of the id (the ``z1`` dynamics do not depend on it; the rest of
        the loop, ``z2`` and ``d_tilde``, does).
    V : sympy.Expr
        ``V(z, k) = k^p f(z/k)`` [-].
    Upsilon : sympy.Expr
        ``dV/dz = k^(p-1) f'(z/k)``, Eq. (25) (Eq. (40) for the traditional barrier).
    dV_dk : sympy.Expr
        ``dV/dk`` at fixed ``z``, ``k^(p-1) h(z/k)``.
    n : sympy.Expr
        The compensation the law uses: ``k_dot g(z/k)`` (Remark 3) or 0.
    Hbar1 : sympy.Expr
        The bound-rate gain the law uses: :func:`hbar1_expr` or 0.
    gain : sympy.Expr
        ``H1 + HBAR`` (or ``H1`` without ``hbar1``): the coefficient of ``-z`` in ``z_dot``.
    z1_dot : sympy.Expr
        ``w - gain z - n``, Eqs. (4), (17).
    V_dot : sympy.Expr
        ``Upsilon z1_dot + (dV/dk) k_dot``: the true total time derivative of ``V`` along
        the loop (spec section 8).
    """

    method_id: str
    side: str
    sign: int
    k: sympy.Symbol
    k_dot: sympy.Symbol
    use_hbar: bool
    derive_n: bool
    observer: bool
    V: sympy.Expr
    Upsilon: sympy.Expr
    dV_dk: sympy.Expr
    n: sympy.Expr
    Hbar1: sympy.Expr
    gain: sympy.Expr
    z1_dot: sympy.Expr
    V_dot: sympy.Expr

    def with_hbar1(self, expr: sympy.Expr) -> sympy.Expr:
        """``expr`` with :data:`HBAR` replaced by the law's ``Hbar1`` (the root, or 0)."""
        return expr.xreplace({HBAR: self.Hbar1})

    def describe(self) -> dict[str, str]:
        """The law of this axis as text, for the evidence of a result."""
        return {"region": REGIONS[self.side][1], "z1_dot": str(self.z1_dot),
                "Hbar1": str(self.Hbar1), "n": str(self.n), "Upsilon": str(self.Upsilon),
                "hbar1": str(self.use_hbar).lower(),
                "n_mode": "derived" if self.derive_n else "zero"}  # fmt: skip


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The closed loop of one method in error coordinates, per sign region.

    Attributes
    ----------
    method_id : str
        The controller x observer id.
    method : Method
        The controller it was derived from.
    observer : bool
        Whether the disturbance observer (24) is in the loop.
    axes : dict of str to AxisLoop
        ``"u"`` and ``"l"`` (:data:`REGIONS`).
    """

    method_id: str
    method: Method
    observer: bool
    axes: dict[str, AxisLoop]

    def law(self) -> dict[str, Any]:
        """The law as text (both regions), for the evidence of a result."""
        return {"method": self.method_id, "hbar1": self.method.use_hbar,
                "n": "derived" if self.method.barrier.derive_n else "zero",
                "observer": self.observer,
                "V": self.method.barrier.definition.text,
                "regions": {s: a.describe() for s, a in self.axes.items()}}  # fmt: skip


def _choice(method: Any) -> MethodChoice:
    """A controller x observer choice from what the caller gives (see :func:`closed_loop`)."""
    if isinstance(method, (Method, MethodChoice, str, os.PathLike)):
        return resolve_method(method)
    if hasattr(method, "method") and hasattr(method, "observer"):  # e.g. a checks Subject
        inner = method.method
        return MethodChoice(getattr(method, "method_id", inner.name), inner, bool(method.observer))
    raise TypeError(f"expected a method id, method file, Method or MethodChoice, got "
                    f"{type(method).__name__}")  # fmt: skip


def _in_z(u: sympy.Expr, k: sympy.Symbol) -> sympy.Expr:
    """``u(E)`` at ``E = z / k``, each ``log`` argument as one fraction with a numerator that
    carries no minus sign (``log(-1/(E^2 - 1))`` becomes ``log(k^2/(k^2 - z^2))``).

    Both rewritings are identities; they keep sympy from splitting a logarithm into logarithms
    of negative numbers when it expands it.
    """

    def tidy(arg: sympy.Expr) -> sympy.Expr:
        num, den = sympy.fraction(sympy.together(arg))
        if num.could_extract_minus_sign():
            num, den = sympy.expand(-num), sympy.expand(-den)
        return sympy.log(num / den)

    x = u.xreplace({_E: Z / k})
    return x.replace(lambda e: isinstance(e, sympy.log), lambda e: tidy(e.args[0]))


@functools.lru_cache(maxsize=64)
def _axis(method: Method, method_id: str, observer: bool, side: str) -> AxisLoop:
    if side not in REGIONS:
        raise ValueError(f"side must be one of {sorted(REGIONS)}, got {side!r}")
    defn = method.barrier.definition
    derive_n = bool(method.barrier.derive_n)
    k, kd = (KU, KUD) if side == "u" else (KL, KLD)
    p = defn.p
    V = k**p * _in_z(defn.f.expr, k)
    Upsilon = k ** (p - 1) * _in_z(defn.fp.expr, k)
    dV_dk = k ** (p - 1) * _in_z(defn.h.expr, k)
    n = kd * _in_z(defn.g.expr, k) if derive_n and not defn.g.is_zero else sympy.Integer(0)
    Hbar1 = hbar1_expr() if method.use_hbar else sympy.Integer(0)
    gain = H1 + HBAR if method.use_hbar else H1
    z1_dot = W - gain * Z - n
    V_dot = Upsilon * z1_dot + dV_dk * kd
    return AxisLoop(
        method_id=method_id, side=side, sign=REGIONS[side][0], k=k, k_dot=kd,
        use_hbar=bool(method.use_hbar), derive_n=derive_n, observer=observer, V=V,
        Upsilon=Upsilon, dV_dk=dV_dk, n=n, Hbar1=Hbar1, gain=gain, z1_dot=z1_dot, V_dot=V_dot,
    )  # fmt: skip


def axis_loop(method: Any, side: str) -> AxisLoop:
    """One axis of the closed loop of ``method`` on the sign region ``side``.

    Parameters
    ----------
    method : str, os.PathLike, Method or MethodChoice
        A method id (``pbf``, ``tbf-obs``, ...), a method file, or the controller itself
        (anything :func:`~ubf_verify.methods.registry.resolve_method` accepts, or an object
        with ``method`` and ``observer`` attributes).
    side : {"u", "l"}
        ``"u"``: ``z > 0`` with ``k = k_u``; ``"l"``: ``z < 0`` with ``k = k_l``.

    Returns
    -------
    AxisLoop
    """
    choice = _choice(method)
    return _axis(choice.method, choice.id, bool(choice.observer), side)


def closed_loop(method: Any) -> ClosedLoop:
    """The closed loop of ``method`` in error coordinates, on both sign regions.

    Parameters
    ----------
    method : str, os.PathLike, Method or MethodChoice
        As for :func:`axis_loop`.

    Returns
    -------
    ClosedLoop
    """
    choice = _choice(method)
    axes = {s: _axis(choice.method, choice.id, bool(choice.observer), s) for s in REGIONS}
    return ClosedLoop(method_id=choice.id, method=choice.method, observer=bool(choice.observer),
                      axes=axes)  # fmt: skip


# ----------------------------------------------------------------------------------------------
# The whole loop in error coordinates (t, z1, z2, d_tilde), three axes, and V2_dot
# ----------------------------------------------------------------------------------------------

#: Axis suffixes of the three-axis symbols.
_AX = ("x", "y", "psi")


def _sym_vec(name: str, **assumptions: Any) -> sympy.Matrix:
    return sympy.Matrix([sympy.Symbol(f"{name}_{a}", **assumptions) for a in _AX])


def _sym_sym(name: str) -> sympy.Matrix:
    """A symmetric 3x3 matrix of symbols ``name_ij`` (``i <= j``)."""
    entries = {}
    for i in range(3):
        for j in range(i, 3):
            entries[i, j] = entries[j, i] = sympy.Symbol(f"{name}_{i + 1}{j + 1}", real=True)
    return sympy.Matrix(3, 3, lambda i, j: entries[i, j])


@dataclass(frozen=True, eq=False)
class ErrorLoop:
    """The closed loop of one method in error coordinates, all three axes, with ``V2``.

    States ``z1`` (3), ``z2 = nu - alpha`` (3) and, with the observer, ``d_tilde = d - d_hat``
    (3); inputs ``d_dot`` (with the observer) or ``d`` (without: then ``d_tilde = d`` is an
    input bounded by Assumption 1, not a state) and the time functions ``k``, ``k_dot``,
    ``Hbar1`` of each axis (on the sign region chosen per axis). Derived from the law as the
    simulator implements it, with ``C(nu) nu``, ``D(nu) nu`` and ``M alpha_dot`` kept as
    opaque symbols, so their cancellation in ``M z2_dot`` is symbolic, not assumed:

        tau          = M alpha_dot + C nu + D nu - d_hat - H2 z2 - R^T(psi) Upsilon      (28)
        M nu_dot     = tau + d - C nu - D nu                                           (1)
        M z2_dot     = M nu_dot - M alpha_dot = d_tilde - H2 z2 - R^T Upsilon
        d_hat        = kappa1 (nu - x2_hat),  x2_hat_dot = M^-1 (tau + d_hat - C nu - D nu)  (24)
        d_tilde_dot  = d_dot - d_hat_dot = d_dot - kappa1 M^-1 d_tilde                  (30)

    and ``z1_dot_i`` is :attr:`AxisLoop.z1_dot` with ``w = (R(psi) z2)_i``.

    Attributes
    ----------
    method_id : str
    observer : bool
    sides : tuple of str
        Sign region of each axis (``"u"`` or ``"l"``).
    z1, z2, d_tilde, d_dot : sympy.Matrix, shape (3, 1)
        State and input symbols (``d_tilde`` stands for ``d`` without the observer).
    psi : sympy.Symbol
        Heading ``psi`` [rad] (``R(psi)``).
    M_inv : sympy.Matrix
        Symmetric symbols of ``M^-1``; ``M`` symbols are :attr:`M`.
    M, P : sympy.Matrix
        Symmetric symbols of the inertia and of the observer weight ``P``.
    H2 : sympy.Matrix
        Diagonal gain symbols.
    kappa1 : sympy.Symbol
    axis_symbols : tuple of dict
        Per axis, the map from the one-axis symbols of :class:`AxisLoop` (``z``, ``H1``,
        ``k_*``, ``Hbar1``, ...) to this axis's symbols.
    axes : tuple of AxisLoop
    Upsilon : sympy.Matrix
        Barrier gradient per axis, Eq. (25).
    z1_dot, z2_dot, d_tilde_dot : sympy.Matrix
        The vector field (``d_tilde_dot`` zeros without the observer).
    M_z2_dot : sympy.Matrix
        ``M z2_dot`` as derived from (28) and (1) (before ``M^-1`` is applied).
    V2 : sympy.Expr
        ``sum_i V_i + z2^T M z2 / 2 + d_tilde^T P d_tilde / 2`` (without the observer the
        last term is absent).
    V2_dot : sympy.Expr
        Its derivative along the loop, as derived (the cross terms present).
    barrier_part : tuple of sympy.Expr
        ``B_i = V_dot_i`` at ``w = 0``: the barrier part per axis.
    quadratic_part : sympy.Expr
        ``Q = - z2^T H2 z2 + z2^T d_tilde + d_tilde^T P d_dot - kappa1 d_tilde^T P M^-1
        d_tilde`` (without the observer ``- z2^T H2 z2 + z2^T d``).
    """

    method_id: str
    observer: bool
    sides: tuple[str, str, str]
    z1: sympy.Matrix
    z2: sympy.Matrix
    d_tilde: sympy.Matrix
    d_dot: sympy.Matrix
    psi: sympy.Symbol
    M: sympy.Matrix
    M_inv: sympy.Matrix
    P: sympy.Matrix
    H2: sympy.Matrix
    kappa1: sympy.Symbol
    axis_symbols: tuple[dict[sympy.Symbol, sympy.Symbol], ...]
    axes: tuple[AxisLoop, AxisLoop, AxisLoop]
    Upsilon: sympy.Matrix
    z1_dot: sympy.Matrix
    z2_dot: sympy.Matrix
    M_z2_dot: sympy.Matrix
    d_tilde_dot: sympy.Matrix
    V2: sympy.Expr
    V2_dot: sympy.Expr
    barrier_part: tuple[sympy.Expr, sympy.Expr, sympy.Expr]
    quadratic_part: sympy.Expr

    def split_residual(self) -> sympy.Expr:
        """``V2_dot - sum_i B_i - Q``: 0 when the cross terms ``Upsilon^T R z2`` of ``V1_dot``
        and ``- z2^T R^T Upsilon`` of ``z2^T M z2_dot`` cancel (expanded; simplified only if
        the expansion alone does not close)."""
        rest = sympy.expand(self.V2_dot - sum(self.barrier_part) - self.quadratic_part)
        return rest if rest == 0 else sympy.simplify(rest)


def _rotation(psi: sympy.Symbol) -> sympy.Matrix:
    """``R(psi)`` of Eq. (2)."""
    c, s = sympy.cos(psi), sympy.sin(psi)
    return sympy.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@functools.lru_cache(maxsize=64)
def _error_loop(method: Method, method_id: str, observer: bool,
                sides: tuple[str, str, str]) -> ErrorLoop:  # fmt: skip
    z1 = _sym_vec("z1", real=True)
    z2 = _sym_vec("z2", real=True)
    dt = _sym_vec("d_tilde" if observer else "d", real=True)
    dd = _sym_vec("d_dot", real=True)
    psi = sympy.Symbol("psi", real=True)
    M, M_inv, P = _sym_sym("M"), _sym_sym("Minv"), _sym_sym("P")
    H2 = sympy.diag(*[sympy.Symbol(f"H2_{a}", positive=True) for a in _AX])
    kappa1 = sympy.Symbol("kappa1", positive=True)
    R = _rotation(psi)
    w = R * z2
    axes = []
    maps = []
    for i, (a, side) in enumerate(zip(_AX, sides, strict=True)):
        ax = _axis(method, method_id, observer, side)
        m = {Z: z1[i], W: w[i], H1: sympy.Symbol(f"H1_{a}", positive=True),
             KL: sympy.Symbol(f"k_l_{a}", positive=True),
             KU: sympy.Symbol(f"k_u_{a}", positive=True),
             KLD: sympy.Symbol(f"k_l_dot_{a}", real=True),
             KUD: sympy.Symbol(f"k_u_dot_{a}", real=True),
             HBAR: sympy.Symbol(f"Hbar1_{a}", nonnegative=True),
             BETA: BETA}  # fmt: skip
        axes.append(ax)
        maps.append(m)
    Ups = sympy.Matrix([ax.Upsilon.xreplace(m) for ax, m in zip(axes, maps, strict=True)])
    z1_dot = sympy.Matrix([ax.z1_dot.xreplace(m) for ax, m in zip(axes, maps, strict=True)])
    # the law (28) and the plant (1) with opaque model terms
    Ma, Cn, Dn = _sym_vec("M_alpha_dot"), _sym_vec("C_nu"), _sym_vec("D_nu")
    d_hat = _sym_vec("d_hat", real=True)
    d = _sym_vec("d", real=True)
    tau = Ma + Cn + Dn - (d_hat if observer else sympy.zeros(3, 1)) - H2 * z2 - R.T * Ups
    M_nu_dot = tau + d - Cn - Dn
    M_z2_dot = sympy.expand(M_nu_dot - Ma)
    if observer:
        M_z2_dot = M_z2_dot.xreplace({d_hat[i]: d[i] - dt[i] for i in range(3)})
        # d_hat = kappa1 (nu - x2_hat): d_hat_dot = kappa1 (nu_dot - x2_hat_dot), with
        # M x2_hat_dot = tau + d_hat - C nu - D nu (24)
        M_x2hat_dot = tau + d_hat - Cn - Dn
        d_hat_dot = kappa1 * M_inv * sympy.expand(M_nu_dot - M_x2hat_dot)
        d_hat_dot = d_hat_dot.xreplace({d_hat[i]: d[i] - dt[i] for i in range(3)})
        dt_dot = sympy.expand(dd - d_hat_dot)
    else:
        M_z2_dot = M_z2_dot.xreplace({d[i]: dt[i] for i in range(3)})
        dt_dot = sympy.zeros(3, 1)
    z2_dot = M_inv * M_z2_dot
    V1 = sum(ax.V.xreplace(m) for ax, m in zip(axes, maps, strict=True))
    V2 = V1 + (z2.T * M * z2)[0] / 2 + ((dt.T * P * dt)[0] / 2 if observer else 0)
    # time derivative along the loop: per axis Upsilon z1_dot + (dV/dk) k_dot (AxisLoop.V_dot),
    # z2^T M z2_dot (M symmetric, constant), d_tilde^T P d_tilde_dot (P symmetric, constant)
    V1_dot = sum(ax.V_dot.xreplace(m) for ax, m in zip(axes, maps, strict=True))
    V2_dot = V1_dot + (z2.T * M_z2_dot)[0] + ((dt.T * P * dt_dot)[0] if observer else 0)
    zero_w = [{**m, W: 0} for m in maps]
    barrier = tuple(ax.V_dot.xreplace(m) for ax, m in zip(axes, zero_w, strict=True))
    Q = -(z2.T * H2 * z2)[0] + (z2.T * dt)[0]
    if observer:
        Q += (dt.T * P * dd)[0] - kappa1 * (dt.T * P * M_inv * dt)[0]
    return ErrorLoop(
        method_id=method_id, observer=observer, sides=sides, z1=z1, z2=z2, d_tilde=dt,
        d_dot=dd, psi=psi, M=M, M_inv=M_inv, P=P, H2=H2, kappa1=kappa1,
        axis_symbols=tuple(maps), axes=tuple(axes), Upsilon=Ups, z1_dot=z1_dot,
        z2_dot=z2_dot, M_z2_dot=M_z2_dot, d_tilde_dot=dt_dot, V2=V2, V2_dot=V2_dot,
        barrier_part=barrier, quadratic_part=Q,
    )  # fmt: skip


def error_loop(method: Any, sides: tuple[str, str, str] = ("u", "u", "u")) -> ErrorLoop:
    """The closed loop of ``method`` in error coordinates with ``V2`` and ``V2_dot``.

    Parameters
    ----------
    method : str, os.PathLike, Method or MethodChoice
        As for :func:`axis_loop`; its observer setting decides whether ``d_tilde`` is a state.
    sides : tuple of str
        Sign region of each axis (``"u"``: ``z1_i > 0``, ``"l"``: ``z1_i < 0``).

    Returns
    -------
    ErrorLoop
    """
    choice = _choice(method)
    sides = tuple(sides)  # type: ignore[assignment]
    if len(sides) != 3 or any(s not in REGIONS for s in sides):
        raise ValueError(f"sides must be three of {sorted(REGIONS)}, got {sides!r}")
    return _error_loop(choice.method, choice.id, bool(choice.observer), sides)
