"""Accurate numpy kernels of a barrier, generated from its definition.

For a barrier ``V = k^p f(E)`` (:class:`~ubf_verify.methods.definition.BarrierDefinition`)
every quantity is a power of ``k`` (and of ``k_dot``, ``k_ddot``) times one of the functions
``u in {f, f', h, g, g'}`` of ``E``:

    V = k^p f,   Upsilon = dV/dz = k^(p-1) f',   dV/dk = k^(p-1) h,
    n = k_dot g,   n_dot = k_ddot g + k_dot g' (z_dot - E k_dot) / k.

Each ``u`` is evaluated

- for ``|E| < switch`` from its power series ``E^m P(E^step)`` (coefficients derived
  symbolically; the number of terms chosen so the truncation is below ``2^-56`` relative at
  the switch). The monomial ``k^a E^m = |z|^m k^(a - m)`` is formed from the mantissas and
  exponents of ``z`` and ``k`` (``frexp``/``ldexp``), so nothing underflows or overflows in
  an intermediate power and the rounding of ``z / k`` does not enter it;
- for ``|E| >= switch`` from its closed form in ``d = 1 - |E| = (k - |z|) / k`` (an exact
  subtraction for ``|E| >= 1/2``), rewritten symbolically so that ``1 - E^2 = d (2 - d)``
  and its relatives do not cancel; sympy generates the numpy code of these forms.

At ``k = inf`` (no bound) the exact limits are used: ``V = c z^p``, ``Upsilon = p c z^(p-1)``
(``c`` the series coefficient of ``E^p`` of ``f``; both 0 when ``f`` vanishes faster),
``dV/dk = n = n_dot = 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np
import sympy
from numpy.typing import ArrayLike, NDArray

from ..symbols import D

if TYPE_CHECKING:
    from ..methods.definition import BarrierDefinition, Univariate

__all__ = ["ACCURATE_SWITCH", "BarrierDomainError", "BarrierTerms", "VectorKernels"]

FloatArray = NDArray[np.float64]
Outside = Literal["raise", "zero"]

#: ``|E|`` below which the accurate kernels sum the power series (closed forms in ``d`` above).
ACCURATE_SWITCH: float = 0.7


class BarrierDomainError(ValueError):
    """Raised when a barrier is evaluated outside its open constraint set ``|E| < 1``."""


class BarrierTerms(NamedTuple):
    """Every barrier quantity at one set of points."""

    V: FloatArray
    dV_dz: FloatArray
    dV_dk: FloatArray
    n: FloatArray
    n_dot: FloatArray


def _mono(*pairs: tuple[FloatArray, int]) -> FloatArray:
    """``prod x_i^e_i`` without intermediate underflow or overflow (signs kept in mantissas)."""
    mant = None
    expo = None
    for x, e in pairs:
        if e == 0:
            continue
        m, ex = np.frexp(x)
        part = m**e if e > 0 else 1.0 / m ** (-e)
        mant = part if mant is None else mant * part
        expo = ex * e if expo is None else expo + ex * e
        # keep the mantissa product in range
        mm, me = np.frexp(mant)
        mant, expo = mm, expo + me
    if mant is None:
        return np.ones(np.broadcast(*[x for x, _ in pairs]).shape) if pairs else np.float64(1.0)
    return np.ldexp(mant, expo)


class _Compiled:
    """The series coefficients and generated closed forms of one function ``u(E)``."""

    def __init__(self, u: Univariate, switch: float) -> None:
        self.name = u.name
        self.zero = u.is_zero
        self.m = u.valuation
        self.step = u.step
        # the largest switch (at most the requested one) at which the series converges in
        # the available terms; below it the closed form takes over
        n_terms = 0
        self.switch = switch
        if not self.zero:
            for s in (switch, 0.6, 0.5, 0.4, 0.3):
                if s > switch:
                    continue
                try:
                    n_terms = u.terms_for(s)
                except ValueError:
                    continue
                self.switch = s
                break
            else:
                raise ValueError(f"the series of {u.name} does not converge at |E| = 0.3")
        self.coeffs = u.coeffs[:n_terms]
        self.plus: Callable[[FloatArray], FloatArray] = sympy.lambdify(D, u.plus, "numpy")
        self.minus: Callable[[FloatArray], FloatArray] = sympy.lambdify(D, u.minus, "numpy")

    def poly(self, E: FloatArray) -> FloatArray:
        """``P(E^step)`` by Horner's rule."""
        x = E if self.step == 1 else E * E
        if self.step == 4:
            x = x * x
        out = np.full_like(E, self.coeffs[-1] if self.coeffs else 0.0)
        for c in self.coeffs[-2::-1]:
            out = out * x + c
        return out

    def boundary(self, d: FloatArray, negative: NDArray[np.bool_]) -> FloatArray:
        """The closed form at ``E = +-(1 - d)``."""
        with np.errstate(all="ignore"):
            plus = np.broadcast_to(np.asarray(self.plus(d), float), d.shape)
            if not negative.any():
                return plus
            minus = np.broadcast_to(np.asarray(self.minus(d), float), d.shape)
        return np.where(negative, minus, plus)


class VectorKernels:
    """Accurate numpy evaluation of a barrier's terms, generated from its definition.

    Parameters
    ----------
    definition : BarrierDefinition
        The barrier.
    switch : float
        ``|E|`` below which the power series is summed.
    """

    def __init__(self, definition: BarrierDefinition, switch: float = ACCURATE_SWITCH) -> None:
        self.definition = definition
        self.switch = float(switch)
        self.p = definition.p_int
        self.p_value = float(definition.p)
        self.restricted = bool(definition.singular)
        self._u = {
            key: _Compiled(getattr(definition, key), switch) for key in ("f", "fp", "h", "g", "gp")
        }

    # -- preparation ------------------------------------------------------------------------------

    def _prepare(
        self, z: ArrayLike, k: ArrayLike, extra: tuple[ArrayLike, ...], outside: Outside
    ) -> tuple[FloatArray, ...]:
        if outside not in ("raise", "zero"):
            raise ValueError(f"outside must be 'raise' or 'zero', got {outside!r}")
        arrays = [np.asarray(v, dtype=float) for v in (z, k, *extra)]
        for name, arr in zip(("z", "k", "k_dot", "k_ddot", "z_dot"), arrays, strict=False):
            if np.isnan(arr).any():
                raise ValueError(f"{name} contains NaN")
        arrays = [np.array(a) for a in np.broadcast_arrays(*arrays)]
        z_arr, k_arr = arrays[0], arrays[1]
        if not np.isfinite(z_arr).all():
            raise ValueError("z must be finite")
        if (k_arr <= 0.0).any():
            raise ValueError("k must be positive (or inf)")
        if self.restricted:
            bad = ~(np.abs(z_arr) < k_arr)
            if bad.any():
                if outside == "raise":
                    worst = float((np.abs(z_arr[bad]) / k_arr[bad]).max())
                    raise BarrierDomainError(
                        f"{int(bad.sum())} point(s) outside the constraint set |E| < 1 "
                        f"(worst |E| = {worst!r})"
                    )
                z_arr = np.where(bad, 0.0, z_arr)
        return (z_arr, k_arr, *arrays[2:])

    def inside(self, z: ArrayLike, k: ArrayLike) -> NDArray[np.bool_]:
        """``|z| < k`` (always true for a barrier defined everywhere)."""
        z = np.asarray(z, float)
        k = np.asarray(k, float)
        if not self.restricted:
            return np.broadcast_to(True, np.broadcast_shapes(z.shape, k.shape)).copy()
        return np.abs(z) < k

    # -- evaluation -------------------------------------------------------------------------------

    def _u_times(
        self,
        key: str,
        z: FloatArray,
        k: FloatArray,
        kpow: int,
        factors: tuple[tuple[FloatArray, int], ...] = (),
    ) -> FloatArray:
        """``k^kpow u(E) prod(factors)`` on finite ``k`` (``0`` where ``k`` is infinite)."""
        u = self._u[key]
        shape = z.shape
        out = np.zeros(shape)
        if u.zero:
            return out
        finite = np.isfinite(k)
        if not finite.any():
            return out
        kf = np.where(finite, k, 1.0)
        az = np.abs(z)
        with np.errstate(all="ignore"):
            a = az / kf
            small = finite & (a < u.switch)
            large = finite & ~small
            if small.any():
                E = np.where(small, z / kf, 0.0)
                mono = _mono((np.where(small, az, 1.0), u.m), (kf, kpow - u.m), *factors)
                sign = np.where(z < 0.0, -1.0, 1.0) ** u.m if u.m % 2 else 1.0
                out = np.where(small, sign * mono * u.poly(E), out)
            if large.any():
                d = np.where(large, (kf - az) / kf, 0.5)
                form = u.boundary(d, z < 0.0)
                scale = _mono((kf, kpow), *factors)
                out = np.where(large, scale * form, out)
        return out

    def _inf_limit(self, z: FloatArray, k: FloatArray, which: str) -> FloatArray:
        infinite = np.isinf(k)
        if not infinite.any():
            return np.zeros(z.shape)
        defn = self.definition
        coeff = defn.V_inf_coeff if which == "V" else defn.Upsilon_inf_coeff
        if coeff is None:
            raise BarrierDomainError(defn.inf_reason)
        power = (self.p or 0) - (0 if which == "V" else 1)
        if coeff == 0.0:
            return np.zeros(z.shape)
        with np.errstate(all="ignore"):
            value = coeff * _mono((np.where(infinite, z, 1.0), power))
        return np.where(infinite, value, 0.0)

    def terms(
        self,
        points: tuple[ArrayLike, ...],
        *,
        outside: Outside = "raise",
        which: tuple[str, ...] = ("V", "dV_dz", "dV_dk", "n", "n_dot"),
    ) -> dict[str, FloatArray]:
        """The requested quantities at the broadcast points (see the module notes).

        Parameters
        ----------
        points : tuple of array_like
            ``(z, k[, k_dot[, k_ddot[, z_dot]]])``: error [m or rad], bound [same], the
            bound's first and second rates [per s, per s^2] and the error's rate [per s];
            the rates left out are 0. Every entry is checked for NaN.
        outside : {"raise", "zero"}
            What a point with ``|z| >= k`` of a restricted barrier does.
        which : tuple of str
            The quantities to evaluate, among ``V``, ``dV_dz``, ``dV_dk``, ``n``, ``n_dot``.

        Returns
        -------
        dict of str to ndarray
            The requested quantities, broadcast over the points.
        """
        if not 2 <= len(points) <= 5:
            raise ValueError(f"points must be (z, k[, k_dot, k_ddot, z_dot]), got {len(points)}")
        z, k, kd, kdd, zd = (*points, 0.0, 0.0, 0.0)[:5]
        z, k, kd, kdd, zd = self._prepare(z, k, (kd, kdd, zd), outside)
        out: dict[str, FloatArray] = {}
        p = self.p if self.p is not None else 0
        if self.p is None and any(w in which for w in ("V", "dV_dz", "dV_dk")):
            raise ValueError("non-integer powers of k are not supported by the kernels")
        if "V" in which:
            out["V"] = self._u_times("f", z, k, p) + self._inf_limit(z, k, "V")
        if "dV_dz" in which:
            out["dV_dz"] = self._u_times("fp", z, k, p - 1) + self._inf_limit(z, k, "dV_dz")
        if "dV_dk" in which:
            out["dV_dk"] = self._u_times("h", z, k, p - 1)
        if "n" in which:
            out["n"] = self._u_times("g", z, k, 0, ((kd, 1),))
        if "n_dot" in which:
            finite = np.isfinite(k)
            kf = np.where(finite, k, 1.0)
            with np.errstate(all="ignore"):
                E = np.where(finite, z / kf, 0.0)
                rate = np.where(finite, zd - E * kd, 0.0)
            first = self._u_times("g", z, k, 0, ((kdd, 1),))
            second = self._u_times("gp", z, k, -1, ((kd, 1), (rate, 1)))
            out["n_dot"] = first + second
        return out
