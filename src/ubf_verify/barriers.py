"""Barrier functions of the position error, each generated from its one definition.

Each axis ``i`` has a position error ``z = z1_i`` [m or rad] and a bound ``k`` selected by the
sign of ``z`` (Eqs. (5)-(6)): ``k = k_u`` if ``z > 0`` and ``k = k_l`` if ``z <= 0``; ``k`` is a
positive float or ``np.inf`` (no bound). The normalized error is ``E = z / k`` (Eq. (7)),
``E = 0`` where ``k = inf``; the constraint set is ``|E| < 1`` (Remark 1).

A :class:`Barrier` is a :class:`~ubf_verify.methods.definition.BarrierDefinition` (one
expression ``V(E, k)``) with the accurate numpy kernels generated from it
(:class:`~ubf_verify.kernels.vector.VectorKernels`). The built-in barriers are definitions of
exactly the kind a user writes, shipped as method files (:mod:`ubf_verify.methods`):

``universal`` (Eq. (8))
    ``V = (k^2 / 2) log(1 / (1 - E^2))``; ``V -> z^2 / 2`` as ``k -> inf`` (Remark 2).
``traditional`` (He, Yin and Sun 2017; Remark 2 and Eq. (40))
    ``V = log(1 / (1 - E^2)) / 2``; it degenerates to ``0`` at ``k = inf`` (Remark 2).
``quadratic``
    ``V = z^2 / 2``, no constraint.
``tangent``
    ``V = (k^2 / pi) tan(pi E^2 / 2)``, a tangent-type barrier.

Every method is a pure numpy kernel: its arguments broadcast together and the result has the
broadcast shape (a numpy scalar for scalar arguments).
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kernels.vector import BarrierDomainError, BarrierTerms, VectorKernels
from .methods.definition import BarrierDefinition, define_barrier
from .methods.files import BUILTIN_METHODS, builtin_specification

__all__ = [
    "BARRIERS",
    "Barrier",
    "BarrierDomainError",
    "BarrierTerms",
    "builtin_barrier",
    "get_barrier",
    "normalized_error",
    "select_bound",
]

Outside = Literal["raise", "zero"]
FloatArray = NDArray[np.float64]

#: Names of the built-in barriers (each defined once, in a built-in method file).
BARRIERS: tuple[str, ...] = ("universal", "traditional", "quadratic", "tangent")


@functools.lru_cache(maxsize=1)
def _builtin_texts() -> dict[str, tuple[str, bool]]:
    """Barrier name -> (V text, derived n) as the built-in method files give them."""
    specs = (builtin_specification(name) for name in BUILTIN_METHODS)
    return {spec.barrier_name: (spec.V, spec.n == "derived") for spec in specs}


def _as_float(x: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr


def _out(x: FloatArray) -> FloatArray:
    return x[()]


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


class Barrier:
    """Barrier function of one axis' position error with its derivatives.

    Methods take ``z`` = position error ``z1_i`` [m or rad] and ``k`` = the bound selected by the
    sign of ``z`` (Eq. (6)), positive or ``np.inf``, plus, where needed, ``k_dot`` [unit/s],
    ``k_ddot`` [unit/s^2] and ``z_dot`` [unit/s]; all arguments broadcast together and results
    have the broadcast shape.

    Outside the open set ``|E| < 1`` (``k`` finite) the methods of a constrained barrier raise
    :class:`BarrierDomainError` (``outside="raise"``), or evaluate as if ``z`` were 0 there
    (``outside="zero"``: every returned quantity is then 0). NaN arguments raise
    :class:`ValueError` in both modes. A barrier that stays finite as ``|E| -> 1`` (such as
    the quadratic) has no domain restriction.

    Parameters
    ----------
    definition : BarrierDefinition
        The barrier's one definition.
    derive_n : bool
        Whether ``n`` is the derived compensation of Remark 3 (else ``n = 0``, as Eq. (39)).
    """

    def __init__(self, definition: BarrierDefinition, derive_n: bool = True) -> None:
        self.definition = definition
        self.name = definition.name
        self.derive_n = bool(derive_n)
        self.kernels = VectorKernels(definition)
        self.restricted = bool(definition.singular)

    def inside(self, z: ArrayLike, k: ArrayLike) -> NDArray[np.bool_]:
        """Whether ``(z, k)`` lies in the barrier's domain (``|z| < k`` for a constrained one)."""
        out = self.kernels.inside(_as_float(z, "z"), _as_float(k, "k"))
        return out[()] if out.ndim == 0 else out

    def _one(self, key: str, z, k, outside: Outside, **extra) -> FloatArray:
        if key in ("n", "n_dot") and not self.derive_n:
            self.kernels.terms(z, k, outside=outside, which=())
            shape = np.broadcast_shapes(np.shape(z), np.shape(k), *map(np.shape, extra.values()))
            return _out(np.zeros(shape))
        return _out(self.kernels.terms(z, k, outside=outside, which=(key,), **extra)[key])

    def V(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """Barrier value ``V`` [unit^2 for ``p = 2``]."""
        return self._one("V", z, k, outside)

    def dV_dz(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """``Upsilon = dV/dz`` (Eq. (25))."""
        return self._one("dV_dz", z, k, outside)

    def dV_dk(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """``dV/dk`` at fixed ``z``."""
        return self._one("dV_dk", z, k, outside)

    def n(
        self, z: ArrayLike, k: ArrayLike, k_dot: ArrayLike, *, outside: Outside = "raise"
    ) -> FloatArray:
        """Compensation term of Remark 3, ``n = k_dot (dV/dk) / (dV/dz)`` [unit/s]."""
        return self._one("n", z, k, outside, k_dot=k_dot)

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
        """Total time derivative of :meth:`n` along ``z(t)``, ``k(t)`` [unit/s^2]."""
        return self._one("n_dot", z, k, outside, k_dot=k_dot, k_ddot=k_ddot, z_dot=z_dot)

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
        """Every quantity at once (one preparation of the points)."""
        which = ("V", "dV_dz", "dV_dk") + (("n", "n_dot") if self.derive_n else ())
        out = self.kernels.terms(z, k, k_dot, k_ddot, z_dot, outside=outside, which=which)
        zero = np.zeros_like(out["V"])
        return BarrierTerms(*(_out(out.get(key, zero)) for key in BarrierTerms._fields))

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
        """``(Upsilon, n, n_dot)``, what the control law needs (Eqs. (17), (25), (28))."""
        which = ("dV_dz",) + (("n", "n_dot") if self.derive_n else ())
        out = self.kernels.terms(z, k, k_dot, k_ddot, z_dot, outside=outside, which=which)
        zero = np.zeros_like(out["dV_dz"])
        return out["dV_dz"], out.get("n", zero), out.get("n_dot", zero)

    def __repr__(self) -> str:
        return f"Barrier({self.name!r}, V={self.definition.text!r})"


@functools.cache
def builtin_barrier(name: str) -> Barrier:
    """The built-in barrier ``name`` (:data:`BARRIERS`) with the ``n`` of its built-in method
    (the traditional design has ``n = 0``, Eq. (39)), generated on first use."""
    texts = _builtin_texts()
    if name not in texts:
        raise KeyError(name)
    text, derive_n = texts[name]
    return Barrier(define_barrier(text, name=name, derive_n=derive_n), derive_n=derive_n)


def get_barrier(name: str | Barrier) -> Barrier:
    """Look up a built-in barrier by name (``universal``, ``traditional``, ``quadratic``,
    ``tangent``); a :class:`Barrier` is returned as is."""
    if isinstance(name, Barrier):
        return name
    try:
        return builtin_barrier(name)
    except KeyError:
        allowed = ", ".join(BARRIERS)
        raise ValueError(f"unknown barrier {name!r}; allowed: {allowed}") from None


def __getattr__(name: str) -> Barrier:
    # ``barriers.universal`` etc.: built lazily (deriving a barrier takes about a second)
    if name in BARRIERS:
        return builtin_barrier(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
