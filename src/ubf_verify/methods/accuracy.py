"""The accuracy oracle of a barrier's kernels: generated floats against 50-digit mpmath.

The oracle is independent of the kernels' construction: it differentiates the barrier's own
expression ``V(z, k)`` with sympy and evaluates the derivatives with mpmath at the exact value
of the float inputs, at a precision that defeats the cancellation of the closed forms near
``E = 0``. The error of a result ``x`` with exact value ``r`` is ``|x - r| / ulp(r)``,
``ulp(r) = max(spacing(|r|), 2**-1074)``; for ``n_dot``, a sum of two products, the ulp is that
of the sum of the magnitudes of its two terms.

>>> from ubf_verify.methods.accuracy import kernel_errors
>>> errors = kernel_errors("tangent")          # a built-in name, a method file or a Barrier
>>> errors["V"].ulps <= 16
True
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import mpmath
import numpy as np
import sympy

from .barrier import Barrier, get_barrier
from .definition import K, Z

__all__ = ["KernelError", "adversarial_points", "kernel_errors", "ulp_error"]

_TINY = 2.0**-1074
QUANTITIES = ("V", "dV_dz", "dV_dk", "n", "n_dot")


@dataclass(frozen=True)
class KernelError:
    """Largest error of one quantity over the points, and where it occurred."""

    quantity: str
    ulps: float
    E: float
    k: float
    points: int


def ulp_error(x: float, r: Any, scale: Any | None = None) -> float:
    """``|x - r|`` in ulps of ``r`` (or of ``scale``), floored at the smallest subnormal."""
    unit = max(float(np.spacing(abs(float(scale if scale is not None else r)))), _TINY)
    return float(abs(mpmath.mpf(float(x)) - r) / unit)


def adversarial_points(seed: int = 20240915, n_random: int = 120) -> tuple[np.ndarray, ...]:
    """``(z, k)`` pairs: ``|E|`` from 0 and subnormal to ``1 - 1e-16``, ``k`` from ``1e-280`` to
    ``1e150``, and the kernels' switch points from both sides."""
    rng = np.random.default_rng(seed)
    E = [0.0, 5e-324, 1e-310, 1e-200, 1e-30, 1e-8, 1e-3, 0.1, 0.25, 0.5]
    for s in (0.3, 0.4, 0.5, 0.6, 0.7):
        E += [float(np.nextafter(s, 0.0)), s, float(np.nextafter(s, 1.0))]
    E += [1.0 - 10.0**-j for j in range(1, 16)] + [float(np.nextafter(1.0, 0.0))]
    E += list(rng.uniform(0.0, 1.0, n_random)) + list(1.0 - 10.0 ** rng.uniform(-15, -1, 30))
    E_arr = np.array(E)
    E_arr = np.concatenate([E_arr, -E_arr[1::2]])
    zs, ks = [], []
    for k in (1e-280, 3e-7, 1.0, 7.7, 1e150):
        z = E_arr * k
        ok = np.abs(z) < k
        zs.append(z[ok])
        ks.append(np.full(int(ok.sum()), k))
    return np.concatenate(zs), np.concatenate(ks)


def _precision(z: float, k: float) -> int:
    e = abs(z / k) if k else 0.0
    if e == 0.0 or not np.isfinite(e):
        return 200
    return 200 + 8 * max(0, -int(np.floor(np.log2(e))))


def kernel_errors(
    barrier: str | os.PathLike[str] | Barrier,
    points: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    k_dot: float = 0.3,
    k_ddot: float = -0.2,
    z_dot: float = 0.7,
) -> dict[str, KernelError]:
    """Largest error in ulps of each kernel (``V``, ``dV_dz``, ``dV_dk``, ``n``, ``n_dot``).

    Parameters
    ----------
    barrier : str, path or Barrier
        A built-in barrier name (``universal``, ...), a method file, or a Barrier.
    points : (z, k) arrays, optional
        Where to evaluate; default :func:`adversarial_points`.
    k_dot, k_ddot, z_dot : float
        Bound rates and error rate used for ``n`` and ``n_dot``.

    Returns
    -------
    dict of str to KernelError
    """
    if isinstance(barrier, Barrier):
        b = barrier
    elif isinstance(barrier, str) and not barrier.endswith(".toml"):
        b = get_barrier(barrier)
    else:
        from .registry import load_method

        b = load_method(barrier).barrier
    z, k = points if points is not None else adversarial_points()
    defn = b.definition
    dz = sympy.diff(defn.V_z, Z)
    dk = sympy.diff(defn.V_z, K)
    n_expr = dk / dz
    args = (Z, K)
    f_V, f_z, f_k, f_n = (
        sympy.lambdify(args, e, "mpmath") for e in (defn.V_z, dz, dk, n_expr)
    )
    t = sympy.Symbol("t")
    k_dot, k_ddot, z_dot = (sympy.Rational(float(v)) for v in (k_dot, k_ddot, z_dot))
    # n along z(t) = z + z_dot t, k(t) = k + k_dot t + k_ddot t^2 / 2: n_dot = dn/dt at t = 0
    kt = K + k_dot * t + k_ddot * t**2 / 2
    n_t = n_expr.subs({Z: Z + z_dot * t, K: kt})
    f_nd = sympy.lambdify(args, sympy.diff(n_t * (k_dot + k_ddot * t), t).subs(t, 0), "mpmath")
    # scale of n_dot: |k_ddot n/k_dot| + |k_dot d(n/k_dot)/dt|
    f_nd1 = sympy.lambdify(args, k_ddot * n_expr, "mpmath")
    f_nd2 = sympy.lambdify(args, k_dot * sympy.diff(n_expr.subs({Z: Z + z_dot * t, K: kt}), t)
                           .subs(t, 0), "mpmath")  # fmt: skip
    terms = b.terms(z, k, float(k_dot), float(k_ddot), float(z_dot))
    worst: dict[str, KernelError] = {}
    for i in range(z.size):
        zi, ki = float(z[i]), float(k[i])
        with mpmath.workprec(_precision(zi, ki)):
            zm, km = mpmath.mpf(zi), mpmath.mpf(ki)
            refs: dict[str, Any] = {}
            for key, fn in (("V", f_V), ("dV_dz", f_z), ("dV_dk", f_k)):
                refs[key] = fn(zm, km)
            if b.derive_n:
                if zi != 0.0:  # n, n_dot at z = 0 are limits: tested exactly elsewhere
                    refs["n"] = mpmath.mpf(k_dot.p) / k_dot.q * f_n(zm, km)
                    refs["n_dot"] = f_nd(zm, km)
                    scale = abs(f_nd1(zm, km)) + abs(f_nd2(zm, km))
            for key in refs:
                got = float(np.ravel(getattr(terms, key))[i])
                err = ulp_error(got, refs[key], scale if key == "n_dot" else None)
                if not np.isfinite(err):
                    err = float("inf")
                if key not in worst or err > worst[key].ulps:
                    worst[key] = KernelError(key, err, zi / ki, ki, int(z.size))
    return worst
