"""Trajectory samples of a compiled closed loop: one loop evaluation per sample, in machine code.

A run's stored signals (the applied ``tau``, ``d_hat``, ``alpha``, ``Upsilon``, ...) are
what the controller computed. The compiled backends integrate the loop of
:func:`~.fused.loop_terms`; evaluating that same function once at every output sample
gives the samples, instead of evaluating the law a second time in numpy
(:func:`ubf_verify.control_law.control_terms`, kept as the independent oracle the tests
compare against).

:func:`loop_samples` generates, per compiled loop module (:func:`~.compiled.loop_module`),
a module with one function ``samples(T, X, p, out)`` that writes one row of
:data:`ROW_SIZE` floats per sample (:data:`ROW` names the columns); numba compiles it once
and caches it on disk next to the loop module.
"""

from __future__ import annotations

import functools
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from ..case import Case
from ..control_law import Method
from ..ode import codegen
from .compiled import loop_module
from .layout import JET_SIZE

__all__ = ["ROW", "ROW_SIZE", "loop_samples", "sample_rows"]

#: Columns of a sample row after the flat jet (:mod:`.layout`, :data:`JET_SIZE` floats):
#: name -> (index into :func:`~.fused.loop_terms`'s result, index into its ``terms``
#: or ``None``). Each is a 3-vector; ``z1``, ``k``, ``E`` and ``z2`` are of the
#: measured state the law saw.
ROW: dict[str, tuple[int, int | None]] = {
    "z1": (0, 0),
    "k": (0, 2),
    "E": (0, 4),
    "Hbar1": (0, 6),
    "n": (0, 7),
    "alpha": (0, 8),
    "z2": (0, 10),
    "Upsilon": (0, 11),
    "tau_cmd": (0, 12),
    "tau": (1, None),
    "d_hat": (2, None),
}
#: Floats in one sample row.
ROW_SIZE = JET_SIZE + 3 * len(ROW)


def _column(name: str) -> int:
    """First column of the 3-vector ``name`` of :data:`ROW` in a sample row."""
    return JET_SIZE + 3 * list(ROW).index(name)


def _source(loop: ModuleType) -> str:
    lines = [
        '"""Samples of one compiled closed loop. Generated; do not edit."""',
        "",
        "import numba",
        "",
        f"from {loop.__name__} import jets, loop_terms",
        "",
        "",
        "@numba.njit(cache=True, nogil=True)",
        "def samples(T, X, p, out):",
        "    for i in range(T.size):",
        "        t = T[i]",
        "        jet = jets(t)",
        "        result = loop_terms(jet, t, X[i], p)",
        f"        for j in range({JET_SIZE}):",
        "            out[i, j] = jet[j]",
    ]
    for name, (part, entry) in ROW.items():
        value = f"result[{part}]" + ("" if entry is None else f"[{entry}]")
        c = _column(name)
        lines += [f"        out[i, {c + a}] = {value}[{a}]" for a in range(3)]
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=64)
def _samples_module(loop: ModuleType) -> ModuleType:
    # The loop module's name carries the hash of its text, so a changed loop gives a new file.
    return codegen.load_generated(_source(loop), "samples")


def loop_samples(case: Case, method: Method):
    """``samples(T, X, p, out)`` of the compiled loop of ``case``'s signals and ``method``.

    ``T`` the sample times [s] (N,), ``X`` the states (N, n) (:mod:`.layout`), ``p`` the
    loop parameters (:func:`~.layout.loop_parameters`), ``out`` an (N, :data:`ROW_SIZE`)
    array to fill.
    """
    return _samples_module(loop_module(case, method)).samples


def sample_rows(
    case: Case, method: Method, t: NDArray, x: NDArray, p: NDArray
) -> dict[str, NDArray]:
    """Every controller intermediate at the samples, from one compiled loop evaluation each.

    Returns
    -------
    dict
        ``"jet"`` of shape (N, 4, 3, 3) (signal, order, axis, as :mod:`.layout`) and each
        name of :data:`ROW` of shape (N, 3).
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty((t.size, ROW_SIZE))
    loop_samples(case, method)(t, x, p, out)
    rows = {"jet": out[:, :JET_SIZE].reshape(t.size, 4, 3, 3)}
    for name in ROW:
        c = _column(name)
        rows[name] = out[:, c : c + 3]
    return rows
