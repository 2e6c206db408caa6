"""A barrier: one definition ``V(E, k)`` with the accurate numpy kernels generated from it.

A :class:`Barrier` is a :class:`~ubf_verify.methods.definition.BarrierDefinition` (one
expression ``V(E, k)``) with its kernels (:class:`~ubf_verify.kernels.vector.VectorKernels`).
The built-in barriers (:data:`BARRIERS`) are definitions of exactly the kind a user writes,
shipped as method files (:mod:`ubf_verify.methods.files`); :func:`builtin_barrier` generates
one on first use. :mod:`ubf_verify.barriers` presents these together with the bound selection
of Eqs. (5)-(7).
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..kernels.vector import BarrierDomainError, BarrierTerms, VectorKernels
from .definition import BarrierDefinition, define_barrier
from .files import BUILTIN_METHODS, builtin_specification

__all__ = [
    "BARRIERS",
    "Barrier",
    "BarrierDomainError",
    "BarrierTerms",
    "builtin_barrier",
    "get_barrier",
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


def as_float(x: ArrayLike, name: str) -> FloatArray:
    """``x`` as a float64 array; :class:`ValueError` naming ``name`` if it holds NaN."""
    arr = np.asarray(x, dtype=np.float64)
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr


def scalar_out(x: FloatArray) -> FloatArray:
    """``x``, a 0-d array as a numpy scalar (the broadcast shape of scalar arguments)."""
    return x[()]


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
        out = self.kernels.inside(as_float(z, "z"), as_float(k, "k"))
        return out[()] if out.ndim == 0 else out

    def _evaluate(
        self, which: tuple[str, ...], outside: Outside, *points: ArrayLike
    ) -> dict[str, FloatArray]:
        """The quantities ``which`` at ``points = (z, k[, k_dot, k_ddot, z_dot])`` from
        :meth:`VectorKernels.terms`, with ``n = n_dot = 0`` where ``n`` is not derived."""
        derived = tuple(key for key in which if self.derive_n or key not in ("n", "n_dot"))
        # every point is checked (a NaN rate raises even where n = 0, as the class says)
        out = self.kernels.terms(points, outside=outside, which=derived)
        if len(derived) < len(which):
            shape = np.broadcast_shapes(*map(np.shape, points))
            out.update((key, np.zeros(shape)) for key in which if key not in out)
        return {key: out[key] for key in which}

    def _one(self, key: str, outside: Outside, *points: ArrayLike) -> FloatArray:
        return scalar_out(self._evaluate((key,), outside, *points)[key])

    def V(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """Barrier value ``V`` [unit^2 for ``p = 2``]."""
        return self._one("V", outside, z, k)

    def dV_dz(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """``Upsilon = dV/dz`` (Eq. (25))."""
        return self._one("dV_dz", outside, z, k)

    def dV_dk(self, z: ArrayLike, k: ArrayLike, *, outside: Outside = "raise") -> FloatArray:
        """``dV/dk`` at fixed ``z``."""
        return self._one("dV_dk", outside, z, k)

    def n(
        self, z: ArrayLike, k: ArrayLike, k_dot: ArrayLike, *, outside: Outside = "raise"
    ) -> FloatArray:
        """Compensation term of Remark 3, ``n = k_dot (dV/dk) / (dV/dz)`` [unit/s]."""
        return self._one("n", outside, z, k, k_dot)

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
        return self._one("n_dot", outside, z, k, k_dot, k_ddot, z_dot)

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
        out = self._evaluate(BarrierTerms._fields, outside, z, k, k_dot, k_ddot, z_dot)
        return BarrierTerms(*map(scalar_out, out.values()))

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
