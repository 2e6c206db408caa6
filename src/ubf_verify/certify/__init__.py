"""Theorem 2 certified for the loop the simulator integrates.

``ubf_verify.certify(case, method, tau_max=None)`` (this package is callable: it is
:func:`.run.certify`) proves (32), ``V2_dot <= -beta1 V2 + beta2``, for every ``z1`` with
``|E_i| < 1``, every ``z2``, ``d_tilde`` and every ``d_dot`` in the box of Assumption 1, on
every ``t`` of the signals' period, with ``beta1``, ``beta2`` and the weight ``P`` optimised
for the smallest ultimate level ``c = beta2 / beta1``; inverts the barrier for the certified
ultimate bound on each ``|z1_i|``; and, for actuator limits ``tau_max``, certifies the
largest sublevel set ``{V2 <= c*}`` on which the law never saturates.

Modules (one topic each): :mod:`.horizon` (the time set and bounds of time functions),
:mod:`.barrier_part` (per axis, interval arithmetic), :mod:`.sprocedure` (the LMI, cvxpy and
an exact rational check), :mod:`.bounds` (inverting the barrier), :mod:`.saturation` (the
region under limits), :mod:`.falsify` (runs just outside it), :mod:`.result` (the typed
result), :mod:`.run` (the whole certificate). The loop and ``V2_dot`` themselves come from
:func:`ubf_verify.loop_symbolic.error_loop`.
"""

from __future__ import annotations

import sys
import types
from typing import Any

__all__ = ["CertifyResult", "certify"]


def __getattr__(name: str) -> Any:
    if name == "certify":
        from .run import certify

        return certify
    if name == "CertifyResult":
        from .result import CertifyResult

        return CertifyResult
    import importlib

    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _CallablePackage(types.ModuleType):
    """``ubf_verify.certify(...)`` calls :func:`.run.certify` (the package and the function
    share the name the issue and the README use)."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from .run import certify

        return certify(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
