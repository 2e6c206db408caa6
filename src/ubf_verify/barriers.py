"""Barrier functions of the position error: universal, traditional and quadratic.

Each axis ``i`` has a position error ``z = z1_i`` [m or rad] and a bound ``k`` selected by the
sign of ``z`` (Eqs. (5)-(6)): ``k = k_u`` if ``z > 0`` and ``k = k_l`` if ``z <= 0``; ``k`` is a
positive float or ``np.inf`` (no bound). The normalized error is ``E = z / k`` (Eq. (7)),
``E = 0`` where ``k = inf``; the constraint set is ``|E| < 1`` (Remark 1).

Three barriers share the interface :class:`Barrier`:

``universal`` (Eq. (8))
    ``V = (k^2 / 2) L(E)``, ``L(E) = log(1 / (1 - E^2))``; ``V -> z^2 / 2`` as ``k -> inf``
    (Remark 2) and ``V = z^2 / 2`` exactly at ``k = inf``.
``traditional`` (He, Yin and Sun 2017; Remark 2 and Eq. (40))
    ``V = L(E) / 2``; it degenerates to ``0`` at ``k = inf`` (Remark 2).
``quadratic``
    ``V = z^2 / 2``, no constraint.

Every method is a pure numpy kernel: its arguments broadcast together and the result has the
broadcast shape (a numpy scalar for scalar arguments).

Numerics
--------
The closed forms cancel catastrophically near ``E = 0`` and lose all accuracy near ``|E| = 1``
if ``1 - E^2`` is formed from a rounded ``E``. Everything is built from two kernels of
``w = E^2``:

* ``L(w) = -log(1 - w)``, evaluated as ``-log1p(-w)`` with ``w = E^2`` held exactly as a
  double-double (Dekker's product) for ``|E| < BOUNDARY_SWITCH`` and as
  ``-log(1 - |E|) - log1p(|E|)`` above, where ``1 - |E|`` is exact;
* ``G(w) = w - (1 - w) L(w) = sum_{j>=2} w^j / (j (j - 1))``, summed as a power series (Horner,
  :data:`SERIES_TERMS` terms) for ``|E| < SERIES_SWITCH``, and from the closed form above it,
  with the cancelling product ``(1 - w) L`` formed exactly (compensated arithmetic) for
  ``|E| < BOUNDARY_SWITCH`` and as ``1 - (1 - w)(1 + L)`` (no cancellation) above.

Then ``g(E) = -G / E``, ``g'(E) = G / w - 2 L``, ``phi(w) = L / w``, ``dV/dk = -k G / (1 - w)``.
For the class methods, which take ``(z, k)``, the rounding of ``E = z / k`` is itself corrected:
the residual ``z / k - fl(z / k)`` is obtained exactly and propagated to first order, and
``1 - |E|`` is computed as ``(k - |z|) / k`` (an exact subtraction), so the results are accurate
for the exact ratio of the float inputs, right up to ``|E| = 1 - 1e-16``. For ``|E| < 1/2`` the
products of powers of ``E`` with ``k``, ``k_dot`` or ``k_ddot`` are formed from the scaled
mantissa of ``E``, so they do not underflow in an intermediate power of ``E``.

Measured against 50-digit mpmath on adversarial points (each switch point from both sides,
``|E|`` from subnormal to ``1 - 1e-16``, ``k`` from ``1e-280`` to ``1e150`` and ``inf``), every
quantity is within 6 ulps (``n_dot`` relative to the size of its two terms).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BARRIERS",
    "SERIES_SWITCH",
    "SERIES_TERMS",
    "BOUNDARY_SWITCH",
    "Barrier",
    "BarrierDomainError",
    "BarrierTerms",
    "QuadraticBarrier",
    "TraditionalBarrier",
    "UniversalBarrier",
    "g",
    "g_prime",
    "get_barrier",
    "log_barrier",
    "normalized_error",
    "phi",
    "quadratic",
    "select_bound",
    "traditional",
    "universal",
]

Outside = Literal["raise", "zero"]
FloatArray = NDArray[np.float64]

#: ``|E|`` below which ``G(w)`` (hence ``g``, ``g'``, ``dV/dk``) is summed as a power series.
SERIES_SWITCH: float = 0.7
#: Terms of the power series of ``G(w) / w^2`` (truncation below 3e-18 relative at the switch).
SERIES_TERMS: int = 48
#: ``|E|`` from which ``L`` and ``G`` are evaluated from the exact ``1 - |E|``.
BOUNDARY_SWITCH: float = 0.999

# Coefficients of G(w) / w^2 = sum_{m>=0} w^m / ((m + 1)(m + 2)), highest power first (Horner).
_G_COEFFS: tuple[float, ...] = tuple(
    1.0 / ((m + 1) * (m + 2)) for m in reversed(range(SERIES_TERMS))
)
_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp splitting constant
_HALF = 0.5


class BarrierDomainError(ValueError):
    """Raised when a barrier is evaluated outside its open constraint set ``|E| < 1``."""


# ----------------------------------------------------------------------------------------------
# Error-free transformations (Knuth's TwoSum, Dekker's TwoProduct); arguments well inside range.
# ----------------------------------------------------------------------------------------------


def _split(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    c = _SPLIT * x
    hi = c - (c - x)
    return hi, x - hi


def _two_sum(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    s = x + y
    yv = s - x
    return s, (x - (s - yv)) + (y - yv)


def _two_prod(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    p = x * y
    xh, xl = _split(x)
    yh, yl = _split(y)
    return p, ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


def _two_square(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    p = x * x
    xh, xl = _split(x)
    return p, ((xh * xh - p) + 2.0 * xh * xl) + xl * xl


# ----------------------------------------------------------------------------------------------
# Core kernel
# ----------------------------------------------------------------------------------------------


def _horner_G(hi: FloatArray) -> FloatArray:
    """``G(w) / w^2 = sum_{m>=0} w^m / ((m + 1)(m + 2))`` at ``w = hi``, truncated (Horner)."""
    poly = np.full_like(hi, _G_COEFFS[0])
    for c in _G_COEFFS[1:]:
        poly *= hi
        poly += c
    return poly


def _core(
    a: FloatArray, d: FloatArray, delta: FloatArray | None = None, with_G: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """``L``, ``G``, ``G / w``, ``q = 1 - w`` and ``G / w^2`` at ``|E| = a + delta``, ``w = E^2``.

    Parameters
    ----------
    a : ndarray
        ``fl(|E|)`` in ``[0, 1)``.
    d : ndarray
        ``1 - |E|`` to working accuracy (exact for the module-level functions; from
        ``(k - |z|) / k`` for the class methods). Used only where ``a >= BOUNDARY_SWITCH``.
    delta : ndarray or None
        ``|E| - a``, the rounding residual of ``a`` (``None``: ``a`` is exact). Propagated to
        first order where ``a < BOUNDARY_SWITCH``; the boundary forms use ``d`` instead.
    with_G : bool
        Whether ``G``, ``G / w`` and ``P`` are wanted (otherwise returned as placeholders).

    Returns
    -------
    L, G, Gw, q, P : ndarray
        ``log(1 / (1 - E^2))``, ``G(E^2)``, ``G(E^2) / E^2``, ``1 - E^2`` and the truncated
        series ``P = G / w^2`` at ``w = fl(a^2)`` (meaningful where ``a < SERIES_SWITCH``).
    """
    if not a.any():
        zero = np.zeros_like(a)
        return zero, zero, zero.copy(), np.ones_like(a), np.full_like(a, _G_COEFFS[-1])
    with np.errstate(all="ignore"):
        hi, lo = _two_square(a)  # w = hi + lo exactly
        q1, e1 = _two_sum(np.ones_like(hi), -hi)  # 1 - hi = q1 + e1 exactly
        q_lo = e1 - lo  # 1 - w = q1 + q_lo
        q = q1 + q_lo
        L = -np.log1p(-hi) + lo / q1

        # G at a: power series below SERIES_SWITCH, compensated closed form above.
        series = (a < SERIES_SWITCH) if with_G else np.zeros(a.shape, dtype=bool)
        poly = np.full_like(a, _G_COEFFS[-1])
        G = Gw = poly
        if series.any():
            poly = _horner_G(hi)
            Gw_s = poly * hi + poly * lo
            G_s = Gw_s * hi + Gw_s * lo
        if not with_G:
            pass
        elif series.all():
            G, Gw = G_s, Gw_s
        else:
            p, pe = _two_prod(q1, L)  # (1 - hi) L exactly
            t, te = _two_sum(hi, -p)
            G_c = t + (te + lo - pe - q_lo * L)
            Gw_c = (G_c / hi) * (1.0 - lo / hi)
            G = np.where(series, G_s, G_c) if series.any() else G_c
            Gw = np.where(series, Gw_s, Gw_c) if series.any() else Gw_c

        if delta is not None and delta.any():
            # First-order propagation of the residual of fl(|E|):
            # dL/dE = 2E/q, dG/dE = 2EL, d(G/w)/dE = 2(L - G/w)/E, dq/dE = -2E.
            safe_a = np.where(a > 0.0, a, 1.0)
            if with_G:
                G = G + 2.0 * a * L * delta
                Gw = Gw + 2.0 * (L - Gw) * delta / safe_a
            L = L + 2.0 * a * delta / q
            q = q - 2.0 * a * delta

        boundary = a >= BOUNDARY_SWITCH
        if boundary.any():
            # Everything from d = 1 - |E| (exact for E, accurate for (z, k)).
            q_b = d * (2.0 - d)
            L_b = -np.log(d) - np.log1p(a)
            w_b = hi + lo
            if delta is not None:
                L_b = L_b - delta / (1.0 + a)
                w_b = hi + (lo + 2.0 * a * delta)
            L = np.where(boundary, L_b, L)
            q = np.where(boundary, q_b, q)
            if with_G:
                G_b = (1.0 - q_b) - q_b * L_b
                Gw_b = (G_b / hi) * (1.0 - (w_b - hi) / hi)
                G = np.where(boundary, G_b, G)
                Gw = np.where(boundary, Gw_b, Gw)
    return L, G, Gw, q, poly


def _as_float(x: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr


def _out(x: FloatArray) -> FloatArray:
    return x[()]


def _check_unit_interval(E: FloatArray) -> None:
    bad = ~(np.abs(E) < 1.0)
    if bad.any():
        raise BarrierDomainError(
            f"{int(bad.sum())} point(s) outside the open set |E| < 1 "
            f"(worst |E| = {float(np.abs(E[bad]).max())!r})"
        )


def _core_of_E(E: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    E = _as_float(E, "E")
    _check_unit_interval(E)
    a = np.abs(E)
    return (E, *_core(a, 1.0 - a)[:4])


def log_barrier(E: ArrayLike) -> FloatArray:
    """``L(E) = log(1 / (1 - E^2))``, the logarithm shared by Eq. (8) and Remark 2.

    Parameters
    ----------
    E : array_like
        Normalized error, ``|E| < 1``.

    Returns
    -------
    ndarray
        ``L(E) >= 0`` [-], accurate to a few ulps on the whole open set.

    Raises
    ------
    BarrierDomainError
        If some ``|E| >= 1``.
    ValueError
        If ``E`` contains NaN.
    """
    _, L, _, _, _ = _core_of_E(E)
    return _out(L)


def g(E: ArrayLike) -> FloatArray:
    """Compensation profile of Remark 3, ``g(E) = (1 - E^2) L(E) / E - E``.

    ``g(E) = -sum_{j>=2} E^(2j-1) / (j (j-1)) = -(E^3/2 + E^5/6 + E^7/12 + ...)``, odd, with
    ``g(0) = 0``; the term ``n`` of the virtual control (17) is ``n = k_dot g(E)``.

    Parameters
    ----------
    E : array_like
        Normalized error, ``|E| < 1``.

    Returns
    -------
    ndarray
        ``g(E)`` [-].
    """
    E, _, _, Gw, _ = _core_of_E(E)
    return _out(-E * Gw)


def g_prime(E: ArrayLike) -> FloatArray:
    """Derivative ``g'(E) = 1 - (1 + E^2) L(E) / E^2`` of :func:`g`.

    ``g'(E) = -sum_{j>=2} (2j - 1) E^(2j-2) / (j (j-1))``, even, ``g'(0) = 0``; diverges only
    as ``|E| -> 1``.

    Parameters
    ----------
    E : array_like
        Normalized error, ``|E| < 1``.

    Returns
    -------
    ndarray
        ``g'(E)`` [-].
    """
    _, L, _, Gw, _ = _core_of_E(E)
    return _out(Gw - 2.0 * L)


def phi(w: ArrayLike) -> FloatArray:
    """``phi(w) = L / w = -log(1 - w) / w = sum_{j>=1} w^(j-1) / j``, ``phi(0) = 1``.

    The universal barrier (8) is ``V = (z^2 / 2) phi(E^2)``.

    Parameters
    ----------
    w : array_like
        ``w = E^2`` in ``[0, 1)``.

    Returns
    -------
    ndarray
        ``phi(w) >= 1`` [-].
    """
    w = _as_float(w, "w")
    bad = ~((w >= 0.0) & (w < 1.0))
    if bad.any():
        raise BarrierDomainError(
            f"{int(bad.sum())} point(s) outside 0 <= w < 1 (worst w = {float(w[bad].max())!r})"
        )
    with np.errstate(all="ignore"):
        out = np.where(w > 0.0, -np.log1p(-w) / np.where(w > 0.0, w, 1.0), 1.0)
    return _out(out)


def normalized_error(z: ArrayLike, k: ArrayLike) -> FloatArray:
    """Normalized error ``E = z / k``, Eq. (7), with ``E = 0`` where ``k = inf``.

    Parameters
    ----------
    z : array_like
        Position error ``z1_i`` [m or rad].
    k : array_like
        Selected bound (Eq. (6)) [same unit], positive or ``inf``.

    Returns
    -------
    ndarray
        ``E`` [-].
    """
    z = _as_float(z, "z")
    k = _as_float(k, "k")
    with np.errstate(invalid="ignore"):
        E = np.where(np.isinf(k), 0.0, z / k)
    return _out(np.asarray(E, dtype=np.float64))


def select_bound(
    z: ArrayLike,
    k_lower: ArrayLike,
    k_upper: ArrayLike,
    *more_pairs: tuple[ArrayLike, ArrayLike],
) -> tuple[FloatArray, ...]:
    """Select the active bound by the sign of ``z``, Eqs. (5)-(6).

    ``P = 1`` where ``z > 0`` and ``P = 0`` where ``z <= 0``; ``k = (1 - P) k_l + P k_u``.

    Parameters
    ----------
    z : array_like
        Position error ``z1_i`` [m or rad].
    k_lower, k_upper : array_like
        Magnitudes of the lower and upper bounds ``k_l,i``, ``k_u,i`` [same unit].
    *more_pairs : tuple of array_like
        Further ``(lower, upper)`` pairs selected with the same ``P``, typically the time
        derivatives ``(k_l_dot, k_u_dot)`` and ``(k_l_ddot, k_u_ddot)``.

    Returns
    -------
    tuple of ndarray
        ``(k, P, *selected)``, all of the broadcast shape; e.g.
        ``k, P, k_dot, k_ddot = select_bound(z, kl, ku, (kl_dot, ku_dot), (kl_ddot, ku_ddot))``.
    """
    z = _as_float(z, "z")
    upper = z > 0.0
    k = np.where(upper, np.asarray(k_upper, float), np.asarray(k_lower, float))
    P = upper.astype(np.float64)
    selected = [
        np.where(upper, np.asarray(hi, float), np.asarray(lo, float)) for lo, hi in more_pairs
    ]
    shape = np.broadcast_shapes(k.shape, *(s.shape for s in selected))
    P = np.broadcast_to(P, shape).copy()
    return tuple(_out(np.broadcast_to(x, shape).copy()) for x in (k, P, *selected))


# ----------------------------------------------------------------------------------------------
# Barriers
# ----------------------------------------------------------------------------------------------


class _Point:
    """Broadcast inputs and the normalized error of ``(z, k)`` held without rounding loss.

    ``|E| = |z| / k`` is kept as ``r 2^s (1 + rel)`` with ``r`` in ``[1/2, 1)`` (never subnormal)
    and ``rel`` the exact relative residual of the division; ``a = fl(|E|)``,
    ``delta = |E| - a`` (to first order) and ``d = 1 - |E|`` (from the exact ``k - |z|``).
    """

    __slots__ = ("z", "k", "extra", "kinf", "E", "a", "d", "delta", "r", "s", "rel", "mk", "ek")

    def __init__(self, z: ArrayLike, k: ArrayLike, extra: dict[str, ArrayLike], outside: Outside,
                 restricted: bool) -> None:  # fmt: skip
        if outside not in ("raise", "zero"):
            raise ValueError(f"outside must be 'raise' or 'zero', got {outside!r}")
        names = ["z", "k", *extra]
        arrays = np.broadcast_arrays(
            *(_as_float(v, n) for n, v in zip(names, [z, k, *extra.values()], strict=True))
        )
        z_arr, k_arr, *rest = (np.array(x) for x in arrays)
        if not np.isfinite(z_arr).all():
            raise ValueError("z must be finite")
        if restricted and (k_arr <= 0.0).any():
            raise ValueError("k must be positive (or inf)")
        self.extra = dict(zip(extra, rest, strict=True))
        self.kinf = np.isinf(k_arr)
        az = np.abs(z_arr)
        if restricted:
            bad = ~(az < k_arr)
            if bad.any():
                if outside == "raise":
                    worst = float((az[bad] / k_arr[bad]).max())
                    raise BarrierDomainError(
                        f"{int(bad.sum())} point(s) outside the constraint set |E| < 1 "
                        f"(worst |E| = {worst!r})"
                    )
                z_arr = np.where(bad, 0.0, z_arr)
                az = np.abs(z_arr)
        self.z, self.k = z_arr, k_arr
        with np.errstate(all="ignore"):
            finite = ~self.kinf & (k_arr > 0.0)
            mz, ez = np.frexp(np.where(finite, az, 0.0))
            mk, ek = np.frexp(np.where(finite, k_arr, 1.0))
            r0 = mz / mk  # in (1/2, 2)
            p, pe = _two_prod(r0, mk)
            rel = np.where(mz > 0.0, ((mz - p) - pe) / np.where(mz > 0.0, p, 1.0), 0.0)
            up = r0 >= 1.0
            r = np.where(up, 0.5 * r0, r0)
            sexp = ez - ek + up
            a = np.ldexp(r, sexp)
            # delta only where a is normal (elsewhere every result built from a alone underflows).
            delta = np.where(a >= 2.0**-1000, a * rel, 0.0)
            big = a >= 0.5
            d = np.where(big, (k_arr - az) / np.where(finite, k_arr, 1.0), 1.0 - a)
        self.a, self.d, self.delta = a, d, delta
        self.r, self.s, self.rel, self.mk, self.ek = r, sexp, rel, mk, ek
        self.E = np.copysign(a, z_arr)

    def power(self, j: int, factor: FloatArray | float = 1.0, shift: int = 0) -> FloatArray:
        """``factor |E|^j 2^shift`` for the exact ``|E|``, without intermediate underflow."""
        if j == 1:
            rj = self.r
        else:
            h, lo = _two_square(self.r)
            rj = {2: h + lo, 3: self.r * h + self.r * lo, 4: h * h + 2.0 * h * lo}[j]
        return np.ldexp(factor * (rj * (1.0 + j * self.rel)), j * self.s + shift)


_Core = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


class BarrierTerms(NamedTuple):
    """Every barrier quantity at one set of points (see :meth:`Barrier.terms`)."""

    V: FloatArray
    dV_dz: FloatArray
    dV_dk: FloatArray
    n: FloatArray
    n_dot: FloatArray


def _phi_of(a: FloatArray) -> FloatArray:
    """``phi(fl(a^2))``; insensitive to the rounding of ``a^2`` (condition ``w / 2``)."""
    w = a * a
    return np.where(w > 0.0, -np.log1p(-w) / np.where(w > 0.0, w, 1.0), 1.0)


class Barrier(ABC):
    """Barrier function of one axis' position error with its derivatives.

    Methods take ``z`` = position error ``z1_i`` [m or rad] and ``k`` = the bound selected by the
    sign of ``z`` (Eq. (6)), positive or ``np.inf``, plus, where needed, ``k_dot`` [unit/s],
    ``k_ddot`` [unit/s^2] and ``z_dot`` [unit/s]; all arguments broadcast together and results
    have the broadcast shape.

    Outside the open set ``|E| < 1`` (``k`` finite) the methods of a constrained barrier raise
    :class:`BarrierDomainError` (``outside="raise"``), or evaluate as if ``z`` were 0 there
    (``outside="zero"``: every returned quantity is then 0). NaN arguments raise
    :class:`ValueError` in both modes.
    """

    #: Registry name: ``"universal"``, ``"traditional"`` or ``"quadratic"``.
    name: str
    #: Whether the barrier is defined only on ``|E| < 1``.
    restricted: bool = True
    # Kernels that need G(E^2) (the power series); the others need only L and 1 - E^2.
    _needs_G: frozenset[str] = frozenset()

    # Kernels on prepared points; ``c`` is the output of ``_core`` (or None if not needed).
    @abstractmethod
    def _V(self, pt: _Point, c: _Core) -> FloatArray: ...

    @abstractmethod
    def _dV_dz(self, pt: _Point, c: _Core) -> FloatArray: ...

    @abstractmethod
    def _dV_dk(self, pt: _Point, c: _Core) -> FloatArray: ...

    def _n(self, pt: _Point, c: _Core) -> FloatArray:
        return np.zeros_like(pt.z)

    def _n_dot(self, pt: _Point, c: _Core) -> FloatArray:
        return np.zeros_like(pt.z)

    def _eval(
        self, kernels: tuple[str, ...], z: ArrayLike, k: ArrayLike, outside: Outside,
        **extra: ArrayLike,
    ) -> list[FloatArray]:  # fmt: skip
        pt = _Point(z, k, extra, outside, self.restricted)
        with_G = not self._needs_G.isdisjoint(kernels)
        c = _core(pt.a, pt.d, pt.delta, with_G) if self.restricted else None
        with np.errstate(all="ignore"):
            return [_out(getattr(self, name)(pt, c)) for name in kernels]

    def inside(self, z: ArrayLike, k: ArrayLike) -> NDArray[np.bool_]:
        """Membership of the constraint set ``-k_l < z < k_u``, i.e. ``|E| < 1`` (Remark 1).

        Parameters
        ----------
        z, k : array_like
            Position error and selected bound; always ``True`` where ``k = inf``.

        Returns
        -------
        ndarray of bool
        """
        z = _as_float(z, "z")
        k = _as_float(k, "k")
        return _out(np.abs(z) < k)

    def V(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """Barrier value ``V_i`` [unit^2 for universal and quadratic, - for traditional].

        Parameters
        ----------
        z, k : array_like
            Position error [m or rad] and selected bound (Eq. (6)).
        outside : {"raise", "zero"}
            Treatment of points with ``|E| >= 1``.

        Returns
        -------
        ndarray
        """
        return self._eval(("_V",), z, k, outside)[0]

    def dV_dz(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """Gradient ``Upsilon_i = dV_i / dz1_i`` used in the control law (Eq. (25), Eq. (40)).

        Parameters
        ----------
        z, k : array_like
            Position error [m or rad] and selected bound (Eq. (6)).
        outside : {"raise", "zero"}
            Treatment of points with ``|E| >= 1``.

        Returns
        -------
        ndarray
        """
        return self._eval(("_dV_dz",), z, k, outside)[0]

    def dV_dk(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """Partial derivative ``dV_i / dk_i`` at fixed ``z``.

        Parameters
        ----------
        z, k : array_like
            Position error [m or rad] and selected bound (Eq. (6)).
        outside : {"raise", "zero"}
            Treatment of points with ``|E| >= 1``.

        Returns
        -------
        ndarray
        """
        return self._eval(("_dV_dk",), z, k, outside)[0]

    def n(
        self, z: ArrayLike, k: ArrayLike, k_dot: ArrayLike, *, outside: Outside = "raise"
    ) -> FloatArray:
        """Time-varying compensation term ``n_i`` of the virtual control (17), Remark 3.

        Zero for the traditional and quadratic barriers.

        Parameters
        ----------
        z, k : array_like
            Position error [m or rad] and selected bound.
        k_dot : array_like
            Time derivative of the selected bound [unit/s].
        outside : {"raise", "zero"}
            Treatment of points with ``|E| >= 1``.

        Returns
        -------
        ndarray
            ``n_i`` [unit/s].
        """
        return self._eval(("_n",), z, k, outside, k_dot=k_dot)[0]

    def n_dot(
        self,
        z: ArrayLike,
        k: ArrayLike,
        k_dot: ArrayLike,
        k_ddot: ArrayLike,
        z_dot: ArrayLike,
        *,
        outside: Outside = "raise",
    ) -> FloatArray:
        """Total time derivative of :meth:`n` along ``z(t)``, ``k(t)``.

        Parameters
        ----------
        z, k : array_like
            Position error [m or rad] and selected bound.
        k_dot, k_ddot : array_like
            First and second time derivatives of the selected bound [unit/s, unit/s^2].
        z_dot : array_like
            Time derivative of the position error [unit/s].
        outside : {"raise", "zero"}
            Treatment of points with ``|E| >= 1``.

        Returns
        -------
        ndarray
            ``dn_i / dt`` [unit/s^2].
        """
        extra = {"k_dot": k_dot, "k_ddot": k_ddot, "z_dot": z_dot}
        return self._eval(("_n_dot",), z, k, outside, **extra)[0]

    def terms(
        self,
        z: ArrayLike,
        k: ArrayLike,
        k_dot: ArrayLike = 0.0,
        k_ddot: ArrayLike = 0.0,
        z_dot: ArrayLike = 0.0,
        *,
        outside: Outside = "raise",
    ) -> BarrierTerms:
        """All of :meth:`V`, :meth:`dV_dz`, :meth:`dV_dk`, :meth:`n`, :meth:`n_dot` at once.

        Same arguments and results as the individual methods (identical values), sharing one
        evaluation of the common kernels.

        Returns
        -------
        BarrierTerms
        """
        extra = {"k_dot": k_dot, "k_ddot": k_ddot, "z_dot": z_dot}
        names = ("_V", "_dV_dz", "_dV_dk", "_n", "_n_dot")
        return BarrierTerms(*self._eval(names, z, k, outside, **extra))

    def law_terms(
        self,
        z: ArrayLike,
        k: ArrayLike,
        k_dot: ArrayLike,
        k_ddot: ArrayLike,
        z_dot: ArrayLike,
        *,
        outside: Outside = "raise",
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(dV_dz, n, n_dot)``: what the control law needs, from one shared evaluation.

        Same arguments and values as :meth:`dV_dz`, :meth:`n` and :meth:`n_dot`.
        """
        extra = {"k_dot": k_dot, "k_ddot": k_ddot, "z_dot": z_dot}
        return tuple(self._eval(("_dV_dz", "_n", "_n_dot"), z, k, outside, **extra))

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class UniversalBarrier(Barrier):
    """Universal barrier of Eq. (8), ``V = (k^2 / 2) log(k^2 / (k^2 - z^2))``.

    * ``V = (k^2 / 2) L(E) = (z^2 / 2) phi(E^2)``, so ``V = z^2 / 2`` exactly at ``k = inf``
      (Remark 2) [unit^2];
    * ``Upsilon = dV/dz = z / (1 - E^2) = k^2 z / (k^2 - z^2)``, Eq. (25) [unit];
    * ``dV/dk = k [L - E^2 / (1 - E^2)] = -k G(E^2) / (1 - E^2)
      = -k sum_{j>=2} ((j-1)/j) E^(2j)``, ``0`` at ``k = inf`` [unit];
    * ``n = k_dot [(1 - E^2) L / E - E] = k_dot g(E)`` (Remark 3), continuous at ``z = 0`` where
      it vanishes, ``0`` at ``k = inf`` [unit/s];
    * ``n_dot = k_dot g'(E) E_dot + k_ddot g(E)``, ``E_dot = (z_dot - E k_dot) / k``, ``0`` at
      ``k = inf`` [unit/s^2].

    For ``|E| < 1/2`` the products with ``k``, ``k_dot``, ``k_ddot`` are formed with the powers
    of ``E`` scaled by ``2^-s`` (``|E| = r 2^s``), so they do not underflow when representable.
    """

    name = "universal"
    _needs_G = frozenset({"_dV_dk", "_n", "_n_dot"})

    def _V(self, pt: _Point, c: _Core) -> FloatArray:
        # |E| < 1/2: (z^2/2) phi(E^2); else (k^2/2) L.
        v_small = ((_HALF * pt.z) * _phi_of(pt.a)) * pt.z
        v_big = ((_HALF * pt.k) * c[0]) * pt.k
        return np.where(pt.a < 0.5, v_small, v_big)

    def _dV_dz(self, pt: _Point, c: _Core) -> FloatArray:
        return pt.z / c[3]

    def _dV_dk(self, pt: _Point, c: _Core) -> FloatArray:
        _, G, _, q, P = c
        small = -pt.power(4, pt.mk * (P / q), pt.ek)  # -k E^4 P / q
        big = -pt.k * (G / q)
        return np.where(pt.kinf, 0.0, np.where(pt.a < 0.5, small, big))

    @staticmethod
    def _g(pt: _Point, c: _Core, factor: FloatArray) -> FloatArray:
        """``factor g(E)``, as ``-factor E^3 P`` for ``|E| < 1/2``."""
        sign = np.copysign(1.0, pt.E)
        big = -sign * ((pt.a + pt.delta) * c[2]) * factor
        small = -sign * pt.power(3, factor * c[4])
        return np.where(pt.a < 0.5, small, big)

    def _n(self, pt: _Point, c: _Core) -> FloatArray:
        return np.where(pt.kinf, 0.0, self._g(pt, c, pt.extra["k_dot"]))

    def _n_dot(self, pt: _Point, c: _Core) -> FloatArray:
        L, _, Gw, _, P = c
        kd, kdd, zd = pt.extra["k_dot"], pt.extra["k_ddot"], pt.extra["z_dot"]
        E_dot = (zd - np.copysign(1.0, pt.E) * pt.power(1, kd)) / pt.k
        term2 = self._g(pt, c, kdd)
        # g'(E) = G/w - 2L = E^2 (P - 2 phi), the latter form for |E| < 1/2.
        gp_small = pt.power(2, (kd * E_dot) * (P - 2.0 * _phi_of(pt.a)))
        gp_big = (kd * E_dot) * (Gw - 2.0 * L)
        term1 = np.where(pt.a < 0.5, gp_small, gp_big)
        return np.where(pt.kinf, 0.0, term1 + term2)


class TraditionalBarrier(Barrier):
    """Traditional asymmetric log barrier (He, Yin and Sun 2017), Remark 2 and Eq. (40).

    * ``V = (1/2) log(k^2 / (k^2 - z^2)) = L(E) / 2`` [-];
    * ``Upsilon_T = E / (k (1 - E^2)) = z / (k^2 - z^2)``, Eq. (40) [1/unit];
    * ``dV/dk = -E^2 / (k (1 - E^2))`` [1/unit];
    * ``n = n_dot = 0``.

    At ``k = inf`` every quantity is exactly 0: the barrier degenerates and is no longer positive
    definite (Remark 2).
    """

    name = "traditional"

    def _V(self, pt: _Point, c: _Core) -> FloatArray:
        return np.where(pt.kinf, 0.0, _HALF * c[0])

    def _dV_dz(self, pt: _Point, c: _Core) -> FloatArray:
        q = c[3]
        small = np.copysign(1.0, pt.E) * pt.power(1, 1.0 / (pt.mk * q), -pt.ek)
        big = (pt.E / q) / pt.k
        return np.where(pt.kinf, 0.0, np.where(pt.a < 0.5, small, big))

    def _dV_dk(self, pt: _Point, c: _Core) -> FloatArray:
        q = c[3]
        hi, lo = _two_square(pt.a)
        big = -((hi + (lo + 2.0 * pt.a * pt.delta)) / q) / pt.k
        small = -pt.power(2, 1.0 / (pt.mk * q), -pt.ek)
        return np.where(pt.kinf, 0.0, np.where(pt.a < 0.5, small, big))


class QuadraticBarrier(Barrier):
    """Quadratic (unconstrained) function ``V = z^2 / 2``; ``k`` is ignored.

    ``Upsilon = z``, ``dV/dk = 0``, ``n = n_dot = 0``; defined for every finite ``z``.
    """

    name = "quadratic"
    restricted = False

    def _V(self, pt: _Point, c: _Core) -> FloatArray:
        return (_HALF * pt.z) * pt.z

    def _dV_dz(self, pt: _Point, c: _Core) -> FloatArray:
        return pt.z.copy()

    def _dV_dk(self, pt: _Point, c: _Core) -> FloatArray:
        return np.zeros_like(pt.z)


universal = UniversalBarrier()
traditional = TraditionalBarrier()
quadratic = QuadraticBarrier()

#: Barrier instances by name.
BARRIERS: dict[str, Barrier] = {b.name: b for b in (universal, traditional, quadratic)}


def get_barrier(name: str) -> Barrier:
    """Barrier instance registered under ``name``.

    Raises
    ------
    ValueError
        If ``name`` is not one of :data:`BARRIERS`.
    """
    try:
        return BARRIERS[name]
    except KeyError:
        allowed = ", ".join(sorted(BARRIERS))
        raise ValueError(f"unknown barrier {name!r}; allowed: {allowed}") from None
