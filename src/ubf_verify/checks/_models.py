"""High-precision models of the barriers (Eq. (8), Remark 2), for mpmath and mpmath.iv.

A model is a function ``V(E, k, ctx)`` of the normalized error ``E = z / k`` and the bound
``k``, written with the operations of a context ``ctx`` (:data:`mpmath.mp` for points,
:data:`mpmath.iv` for rigorous enclosures). A barrier named as the checks accept it (a
built-in name, a method id or file) gives the model of its definition,
:meth:`~ubf_verify.methods.definition.BarrierDefinition.mp_V`; the pointwise checks also
accept any such function directly, so a user can try a deliberately wrong one. The two
functions written out here are the paper's formulas, kept as an independent reference for
the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ._subject import resolve_subject

__all__ = ["BarrierModel", "MODELS", "get_model", "universal_model", "traditional_model"]

#: ``V(E, k, ctx)``: barrier value at normalized error ``E`` and bound ``k``.
BarrierModel = Callable[[Any, Any, Any], Any]


def universal_model(E: Any, k: Any, ctx: Any) -> Any:
    """Universal barrier, Eq. (8): ``V = (k^2 / 2) log(1 / (1 - E^2))`` [unit^2]."""
    return k * k / 2 * ctx.log(1 / (1 - E * E))


def traditional_model(E: Any, k: Any, ctx: Any) -> Any:
    """Traditional barrier, Remark 2: ``V_T = (1/2) log(1 / (1 - E^2))`` [-]."""
    return ctx.log(1 / (1 - E * E)) / 2


#: Models of the built-in barriers by name.
MODELS: dict[str, BarrierModel] = {"universal": universal_model, "traditional": traditional_model}


def get_model(barrier: Any) -> tuple[str, BarrierModel]:
    """``(name, model)`` for a barrier as the checks accept it, or a model function."""
    if callable(barrier):
        return getattr(barrier, "__name__", "custom"), barrier
    sub = resolve_subject(barrier)
    return sub.name, sub.model
