"""The compiled closed loop at many points at once: a run's samples, an ensemble's members.

Samples
-------
A run's stored signals (the applied ``tau``, ``d_hat``, ``alpha``, ``Upsilon``, ...) are
what the controller computed. The compiled backends integrate the loop of
:func:`~.fused.loop_terms`; evaluating that same function once at every output sample
gives the samples (:func:`loop_trajectory`), instead of evaluating the law a second time
in numpy (:func:`ubf_verify.control_law.control_terms`, the independent oracle the tests
compare against, and the fallback without numba or with the reference model's inputs).

:func:`loop_samples` generates, per compiled loop module (:func:`~.compiled.loop_module`),
a module with one function ``samples(T, X, p, out)`` that writes one row of
:data:`ROW_SIZE` floats per sample (:data:`ROW` names the columns); numba compiles it once
and caches it on disk next to the loop module.

Members
-------
:class:`StackedLoop` is N closed loops as one stacked system for SciPy's integrators
(:mod:`.ensemble`): its right-hand side and crossing margins evaluate the compiled
``rhs`` and ``margin`` of each member's loop module (``stacked_rhs``, ``stacked_margin``
of the same generated module), so an ensemble integrates the very loop a single run
does, not a batched copy of its formulas. Without numba the members are evaluated one by
one on Python floats (:func:`~.fused.closed_loop_rhs`, :func:`~.compiled.event_margin`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from types import ModuleType

import numpy as np
import scipy.sparse
from numpy.typing import NDArray

from ..case import Case
from ..control_law import Method
from ..ode import codegen
from .compiled import event_margin, loop_module, numba_available
from .fused import barrier_kernel, closed_loop_rhs
from .layout import (
    DISTURBANCE,
    JET_SIZE,
    LOWER,
    REFERENCE,
    UPPER,
    jet_evaluator,
    loop_parameters,
    state_size,
)
from .settings import SimulationSettings
from .trajectory import (
    LAW_SIGNALS,
    SampledRun,
    Trajectory,
    assemble_trajectory,
    build_trajectory,
)

__all__ = [
    "ROW",
    "ROW_SIZE",
    "StackedLoop",
    "loop_samples",
    "loop_trajectory",
    "sample_rows",
    "trajectory_from_loop",
]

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
        f"from {loop.__name__} import jets, loop_terms, margin, rhs",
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
    lines += [
        "",
        "",
        "@numba.njit(cache=True, nogil=True)",
        "def stacked_rhs(t, Y, P, out):",
        "    for i in range(Y.shape[0]):",
        "        rhs(t, Y[i], P[i], out[i])",
        "",
        "",
        "@numba.njit(cache=True, nogil=True)",
        "def stacked_margin(t, Y, P, out):",
        "    for i in range(Y.shape[0]):",
        "        out[i] = margin(t, Y[i], P[i])",
    ]
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=64)
def _samples_module(loop: ModuleType) -> ModuleType:
    # The loop module's name carries the hash of its text, so a changed loop gives a new file.
    return codegen.load_generated(_source(loop), "many")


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
    module = _samples_module(loop_module(case, method))
    known = len(module.samples.overloads)
    module.samples(t, x, p, out)
    if len(module.samples.overloads) != known:
        codegen.seal_numba_cache(module)  # numba's new cache files: this user's, from now on
    rows = {"jet": out[:, :JET_SIZE].reshape(t.size, 4, 3, 3)}
    for name in ROW:
        c = _column(name)
        rows[name] = out[:, c : c + 3]
    return rows


class _PythonMembers:
    """``stacked_rhs`` and ``stacked_margin`` on Python floats (numba unavailable)."""

    def __init__(self, case: Case, method: Method) -> None:
        self.axis_terms = barrier_kernel(method)
        self.jets = jet_evaluator(case)

    def stacked_rhs(self, t: float, Y: NDArray, P: NDArray, out: NDArray) -> None:
        jet = self.jets(t)
        for i in range(Y.shape[0]):
            row = [0.0] * Y.shape[1]
            closed_loop_rhs(self.axis_terms, jet, t, Y[i].tolist(), P[i].tolist(), row)
            out[i] = row

    def stacked_margin(self, t: float, Y: NDArray, P: NDArray, out: NDArray) -> None:
        jet = self.jets(t)
        for i in range(Y.shape[0]):
            out[i] = event_margin(jet, t, Y[i].tolist(), P[i].tolist())


class StackedLoop:
    """N closed loops as one stacked system: ``y = [x_0, ..., x_{N-1}]`` (:mod:`.layout`).

    Members sharing a case's signals share one compiled loop module; each member has its
    own parameter vector (:func:`~.layout.loop_parameters`: gains, vessel, plant,
    actuator, noise, disturbance scale), so members may differ in all of these.

    Parameters
    ----------
    cases : sequence of Case
        One case per member (members may share a case object).
    method, observer
        As for :class:`~.fused.FusedLoop` (``method`` a :class:`Method`, not a name).

    Attributes
    ----------
    n_rhs : int
        Right-hand-side evaluations so far (each covers every active member).
    """

    def __init__(self, cases: Sequence[Case], method: Method, observer: bool) -> None:
        self.cases = tuple(cases)
        self.method = method
        self.observer = bool(observer)
        self.nx = state_size(observer)
        compiled = numba_available()
        groups: dict[tuple, int] = {}
        self._members: list = []  # per group: the compiled module or its Python twin
        self._jets: list = []
        group = np.empty(len(self.cases), dtype=np.intp)
        for i, c in enumerate(self.cases):
            key = (c.reference, c.lower, c.upper, c.disturbance)
            if key not in groups:
                groups[key] = len(self._members)
                if compiled:
                    loop = loop_module(c, method)
                    self._members.append(_samples_module(loop))
                    self._jets.append(loop.jets)
                else:
                    members = _PythonMembers(c, method)
                    self._members.append(members)
                    self._jets.append(members.jets)
            group[i] = groups[key]
        self._group_all = group
        self._P_all = np.stack([loop_parameters(c, method.use_hbar, observer) for c in cases])
        self.n_rhs = 0
        self.select(np.arange(len(self.cases)))

    def select(self, active: NDArray[np.intp]) -> None:
        """Restrict the right-hand side to the members ``active``."""
        self.active = np.asarray(active, dtype=np.intp)
        group = self._group_all[self.active]
        self._P = np.ascontiguousarray(self._P_all[self.active])
        self._rows = [np.flatnonzero(group == g) for g in range(len(self._members))]
        self._single = len(self._members) == 1
        self.group = group

    def jets(self, t: float) -> NDArray:
        """Jets of the active members, shape (36,) if they share signals, else (N, 36)."""
        rows = [np.asarray(jets(float(t)), dtype=float) for jets in self._jets]
        if self._single:
            return rows[0]
        return np.array(rows)[self.group]

    def _apply(self, name: str, t: float, Y: NDArray, out: NDArray) -> None:
        if self._single:
            getattr(self._members[0], name)(t, Y, self._P, out)
            return
        for members, rows in zip(self._members, self._rows, strict=True):
            if rows.size:
                part = np.empty((rows.size,) + out.shape[1:])
                getattr(members, name)(
                    t, np.ascontiguousarray(Y[rows]), np.ascontiguousarray(self._P[rows]), part
                )
                out[rows] = part

    def rhs(self, t: float, y: NDArray) -> NDArray:
        """``dy/dt`` of the active members' stacked state (:func:`~.fused.closed_loop_rhs`)."""
        self.n_rhs += 1
        Y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1, self.nx)
        out = np.empty_like(Y)
        self._apply("stacked_rhs", float(t), Y, out)
        return out.ravel()

    def margins(self, t: float, y: NDArray) -> NDArray:
        """The crossing event ``min_i (1 - |E_i|)`` of every active member, shape (N,) [-]."""
        Y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1, self.nx)
        out = np.empty(Y.shape[0])
        self._apply("stacked_margin", float(t), Y, out)
        return out

    def sparsity(self, n_members: int) -> scipy.sparse.csc_matrix:
        """Block-diagonal Jacobian structure of ``n_members`` stacked members."""
        block = np.ones((self.nx, self.nx))
        return scipy.sparse.kron(scipy.sparse.identity(n_members), block, format="csc")


def loop_trajectory(
    case: Case, settings: SimulationSettings, t: NDArray, x: NDArray, **status
) -> Trajectory:
    """A run's :class:`Trajectory` from its states: one loop evaluation per sample.

    The compiled loop (:func:`trajectory_from_loop`) where numba is available, else the
    numpy law (:func:`~.trajectory.build_trajectory`), whichever integrated the states.
    """
    if not numba_available():
        return build_trajectory(SampledRun.of_states(case, settings, t, x), **status)
    p = loop_parameters(case, settings.controller.use_hbar, settings.observer)
    return trajectory_from_loop(case, settings, t, x, p, **status)


def trajectory_from_loop(
    case: Case, settings: SimulationSettings, t: NDArray, x: NDArray, p: NDArray, **status
) -> Trajectory:
    """A compiled run's :class:`Trajectory`: the states and one loop evaluation per sample.

    ``x`` the integrated states (N, n), ``p`` the loop parameters; ``status`` the
    keywords of :func:`~.trajectory.assemble_trajectory` (wall time, solver status,
    crossing).
    """
    method = settings.controller
    rows = sample_rows(case, method, t, x, p)
    jet = rows["jet"]
    s_ref, s_lo, s_up, s_d = (i // 9 for i in (REFERENCE, LOWER, UPPER, DISTURBANCE))
    tau_cmd = rows["tau_cmd"] if case.active_actuator is not None else None
    return assemble_trajectory(
        SampledRun.of_states(case, settings, t, x), jet[:, s_ref], jet[:, s_lo, 0, :],
        jet[:, s_up, 0, :], case.disturbance_scale * jet[:, s_d, 0, :], rows["d_hat"],
        {name: rows[name] for name in LAW_SIGNALS}, rows["tau"], tau_cmd,
        measured=case.active_noise is not None, **status,
    )  # fmt: skip
