"""Compiled closed loop: one case's right-hand side, crossing event and metrics in machine code.

The fused backend's closed loop (:func:`~.fused.closed_loop_rhs`: vessel Eq. (1),
observer Eq. (24), the law of :func:`~.fused.law_terms`, ``C(nu) nu + D(nu) nu`` of
:func:`~ubf_verify.vessel.coriolis_damping`) is written on scalars and sequences only,
so numba compiles the very same functions (registered with
:func:`numba.extending.register_jitable`) into a module generated per case signals
and barrier:

- ``jets(t)``: the 36 entries of the flat jet (:mod:`.layout`), printed by sympy
  from the case's expressions after common-subexpression elimination;
- ``axis_terms(z, k, kd, kdd, zd)``: the barrier's scalar kernel;
- ``rhs(t, x, p, out)``, ``margin(t, x, p)`` and ``metric(t, x, p, acc)`` of the
  signatures of :mod:`ubf_verify.ode`, taking the loop's parameter vector
  (:func:`~.layout.loop_parameters`), so gains, vessel and observer setting are
  numbers, not code.

The module lives in the kernel cache (:func:`ubf_verify.ode.codegen.load_generated`)
under a hash of its text and of the source of every function it compiles, so numba's
disk cache is reused by later processes and never stale; numba's cache files are sealed
after compiling (:func:`~ubf_verify.kernels.generated.seal_numba_cache`) and checked
before the next process's numba reads them. The fused backend
(:meth:`.backends.FusedBackend.run`) integrates one case with
:func:`ubf_verify.ode.solve` (:data:`COMPILED_METHOD` unless the settings name another
compiled integrator, :data:`COMPILED_METHODS`; the method used is recorded);
:func:`run_ensemble` integrates N members, each with its own step sizes, in
parallel, and :func:`ensemble_metrics` streams their metrics instead of keeping
their trajectories.
"""

from __future__ import annotations

import ast
import functools
import inspect
import math
import re
import textwrap
import time
from collections.abc import Sequence
from dataclasses import replace
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..case import Case, SolverOptions
from ..control_law import Method
from ..expressions import TIME
from ..kernels.scalar import axis_terms_source
from .events import (
    collapse_error,
    crossing_axis,
    deadline,
    step_floor_error,
    step_limit_error,
    wall_clock_error,
)
from .fused import (
    axis_law,
    closed_loop_rhs,
    controller_tau,
    law_terms,
    loop_terms,
    measured_state,
)
from .layout import (
    DISTURBANCE,
    LOWER,
    P_BETA,
    P_D_SCALE,
    P_H1,
    P_H2,
    P_NOISE_K,
    P_OBSERVER,
    P_TAU_MAX,
    REFERENCE,
    UPPER,
    initial_state,
    jet_evaluator,
    loop_parameters,
)
from .loop_parts import LEAF_KERNELS, axis_margin
from .metrics import (
    _A_TAIL_START,
    FOLDS,
    accumulator_metrics,
    fold_axis,
    fold_totals,
    new_accumulators,
    register_folds,
)
from .settings import SimulationSettings, SolverStepLimit, WallClockLimit

__all__ = [
    "COMPILED_METHOD",
    "COMPILED_METHODS",
    "controller_law",
    "ensemble_metrics",
    "loop_margin",
    "loop_module",
    "loop_module_source",
    "numba_available",
    "run_ensemble",
    "stream_metrics",
]

#: The compiled integrators (:data:`ubf_verify.ode.METHODS`): ``"RK45"`` Dormand-Prince
#: 5(4), the method of SciPy's RK45, and ``"Adams"`` variable-order Adams-Bashforth-Moulton.
COMPILED_METHODS: tuple[str, ...] = ("RK45", "Adams")
#: The compiled integrator used unless the settings name one of :data:`COMPILED_METHODS`:
#: Adams, which needs about a fifth of Dormand-Prince's right-hand-side evaluations at the
#: cases' rtol 1e-8 (7,236 against 32,918 on the paper case, pbf with observer).
COMPILED_METHOD = "Adams"

_REF, _LO, _UP, _D = REFERENCE, LOWER, UPPER, DISTURBANCE


def numba_available() -> bool:
    """Whether numba can be imported (else the Python-float path is used)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


def loop_margin(x, jet) -> float:
    """Crossing event ``min_i (1 - |E_i|)`` of the pose in ``x`` (Remark 1), on scalars."""
    return min(
        axis_margin(x[0] - jet[_REF], jet[_LO], jet[_UP]),
        axis_margin(x[1] - jet[_REF + 1], jet[_LO + 1], jet[_UP + 1]),
        axis_margin(x[2] - jet[_REF + 2], jet[_LO + 2], jet[_UP + 2]),
    )


def event_margin(jet, t, x, p) -> float:
    """The crossing event: :func:`loop_margin` of the true pose and, with the case's
    measurement noise, of the measured one (where a barrier law is undefined), the smaller."""
    m = loop_margin(x, jet)
    if p[P_NOISE_K] > 0.0:
        eta_m, _nu_m = measured_state(t, x, p)
        m = min(m, loop_margin(eta_m, jet))
    return m


def stream_metrics(axis_terms, jet, t, x, p, acc) -> None:
    """Fold the sample ``(t, x)`` into the metric accumulator ``acc``.

    The folds of :func:`~.metrics.trajectory_metrics` (:func:`~.metrics.fold_axis`,
    :func:`~.metrics.fold_totals`), on the loop's own evaluation of the sample: ``|E|``
    and margins of the true pose, tail statistics of ``z1``, the applied ``|tau|``, the
    trapezoidal ``int |tau|^2 dt``, the tail error of ``d_hat`` and the samples where the
    actuator saturates (``|tau_cmd_i| > tau_max_i``).
    """
    terms, tau, d_hat, _nt = loop_terms(axis_terms, jet, t, x, p)
    cmd = terms[12]
    observer = p[P_OBSERVER] != 0.0
    tail = t >= acc[_A_TAIL_START]
    z0, z1, z2 = x[0] - jet[_REF], x[1] - jet[_REF + 1], x[2] - jet[_REF + 2]
    e0 = 1.0 - axis_margin(z0, jet[_LO], jet[_UP])
    e1 = 1.0 - axis_margin(z1, jet[_LO + 1], jet[_UP + 1])
    e2 = 1.0 - axis_margin(z2, jet[_LO + 2], jet[_UP + 2])
    # Axis by axis with scalar arguments: numba indexes no tuple at run time.
    ds = p[P_D_SCALE]
    fold_axis(acc, 0, t, z0, jet[_LO], jet[_UP], e0, tau[0], tail, observer, ds * jet[_D],
              d_hat[0])  # fmt: skip
    fold_axis(acc, 1, t, z1, jet[_LO + 1], jet[_UP + 1], e1, tau[1], tail, observer,
              ds * jet[_D + 1], d_hat[1])  # fmt: skip
    fold_axis(acc, 2, t, z2, jet[_LO + 2], jet[_UP + 2], e2, tau[2], tail, observer,
              ds * jet[_D + 2], d_hat[2])  # fmt: skip
    fold_totals(acc, t, tau[0], tau[1], tau[2], abs(cmd[0]) > p[P_TAU_MAX],
                abs(cmd[1]) > p[P_TAU_MAX + 1], abs(cmd[2]) > p[P_TAU_MAX + 2], tail)  # fmt: skip


#: Leaf kernels (no function arguments) that numba compiles where they are called (the
#: metric folds, :data:`~.metrics.FOLDS`, are registered by :func:`~.metrics.register_folds`).
_LEAVES = (*LEAF_KERNELS, measured_state)
#: Functions whose source is copied into every generated module and compiled there: they
#: take the barrier kernel as an argument, which numba caches only between plain jitted
#: functions of one module.
_INCLUDED = (
    axis_law,
    law_terms,
    loop_terms,
    closed_loop_rhs,
    controller_tau,
    loop_margin,
    event_margin,
    stream_metrics,
)


@functools.cache
def _register() -> None:
    from numba.extending import register_jitable

    register_folds()
    for f in _LEAVES:
        register_jitable(f)


class _DropBarrierArgument(ast.NodeTransformer):
    """Turn the ``axis_terms`` argument into the generated module's global of that name."""

    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.FunctionDef:
        node.args.args = [a for a in node.args.args if a.arg != "axis_terms"]
        node.returns = None
        for a in node.args.args:
            a.annotation = None
        self.generic_visit(node)
        return node

    def visit_Call(self, node: ast.Call) -> ast.Call:
        node.args = [a for a in node.args if not (isinstance(a, ast.Name) and a.id == "axis_terms")]
        self.generic_visit(node)
        return node


def _bind_barrier(source: str) -> str:
    """``source`` of a function with its barrier kernel bound to the module global.

    numba caches a function that calls a global jitted function, but not reliably one
    that receives it as an argument, so the generated module's copies refer to the
    module's own ``axis_terms``.
    """
    tree = _DropBarrierArgument().visit(ast.parse(textwrap.dedent(source)))
    return ast.unparse(ast.fix_missing_locations(tree)) + "\n"


@functools.cache
def _included_source() -> tuple[str, str]:
    """Imports and text of :data:`_INCLUDED`, each decorated for numba (built once)."""
    included = {f.__name__ for f in _INCLUDED}
    imports: dict[str, str] = {}
    blocks = []
    for f in _INCLUDED:
        for name in f.__code__.co_names:
            if name in included or name not in f.__globals__:
                continue
            obj = f.__globals__[name]
            if isinstance(obj, ModuleType):
                imports.setdefault(name, f"import {obj.__name__}")
            elif callable(obj):
                imports.setdefault(name, f"from {obj.__module__} import {obj.__name__}")
            else:
                imports.setdefault(name, f"from {f.__module__} import {name}")
        blocks.append("@numba.njit(cache=True)\n" + _bind_barrier(inspect.getsource(f)))
    return "\n".join(sorted(imports.values())), "\n\n".join(blocks)


def _axis_terms_source(method: Method) -> str:
    """``axis_terms(z, k, kd, kdd, zd) -> (Upsilon, n, n_dot)``, as :func:`~.fused.barrier_kernel`.

    Generated from the barrier's definition (:func:`ubf_verify.kernels.scalar.axis_terms_source`).
    """
    derived = axis_terms_source(method.barrier.definition, method.barrier.derive_n)
    derived = derived.replace("def axis_terms(", "def derived_terms(", 1)
    return (
        "@numba.njit(cache=True)\n" + derived + "\n\n"
        "@numba.njit(cache=True)\n"
        "def axis_terms(z, k, kd, kdd, zd):\n"
        "    n, n_dot, ups = derived_terms(z, k, kd, kdd, zd)\n"
        "    return ups, n, n_dot\n"
    )


_TEMPLATE = '''\
"""Closed loop of one set of case signals and one barrier, for numba. Generated; do not edit."""

import math

import numba

{imports}

{jets}

{axis_terms}


{included}

@numba.njit(cache=True, nogil=True)
def rhs(t, x, p, out):
    closed_loop_rhs(jets(t), t, x, p, out)


@numba.njit(cache=True, nogil=True)
def margin(t, x, p):
    return event_margin(jets(t), t, x, p)


@numba.njit(cache=True, nogil=True)
def controller(t, u, p, out):
    controller_tau(jets(t), u, p, out)


@numba.njit(cache=True, nogil=True)
def metric(t, x, p, acc):
    stream_metrics(jets(t), t, x, p, acc)
'''


def _signals(case: Case) -> tuple:
    return (case.reference, case.lower, case.upper, case.disturbance)


@functools.lru_cache(maxsize=64)
def _jets_source(signals: tuple) -> str:
    """``jets(t)`` of a set of case signals, printed once for all barriers run on them."""
    from ..ode import codegen

    exprs = [c.derivatives[o] for s in signals for o in range(3) for c in s.components]
    return codegen.expressions_function_source("jets", TIME, exprs, "@numba.njit(cache=True)")


@functools.cache
def _leaves_source() -> tuple[str, ...]:
    """Sources of the metric folds and :data:`_LEAVES`, part of each generated module's
    cache key."""
    return tuple(inspect.getsource(f) for f in (*FOLDS, *_LEAVES))


def _loop_source(signals: tuple, method: Method) -> tuple[str, str, tuple[str, ...]]:
    """``(source, stem, depends)`` of the generated loop module (see :func:`_module`)."""
    imports, included = _included_source()
    source = _TEMPLATE.format(
        imports=imports,
        jets=_jets_source(signals).rstrip(),
        axis_terms=_axis_terms_source(method).rstrip(),
        included=included.rstrip(),
    )
    stem = "loop_" + re.sub(r"\W", "_", method.barrier.name)[:40]
    return source, stem, _leaves_source()


def loop_module_source(case: Case, method: Method) -> tuple[str, str]:
    """The text of the compiled loop module of ``case``'s signals and ``method``'s barrier,
    and the file it is imported from (:func:`loop_module` builds it from this same text).

    Nothing is compiled or written; what ``ubf-verify methods show NAME --generated`` prints.
    """
    from ..ode import codegen

    source, stem, depends = _loop_source(_signals(case), method)
    path = codegen.kernels_dir() / f"{codegen.module_name(source, stem, depends)}.py"
    return source, str(path)


@functools.lru_cache(maxsize=64)
def _module(signals: tuple, method: Method) -> ModuleType:
    from ..ode import codegen

    _register()
    return codegen.load_generated(*_loop_source(signals, method))


def loop_module(case: Case, method: Method, metric: bool = False) -> ModuleType:
    """The compiled module of ``case``'s signals and ``method``'s barrier (built on first use).

    Modules are cached by signals and barrier, in the process and on disk. ``rhs`` and
    ``margin`` are compiled for the signatures of :mod:`ubf_verify.ode`, and ``metric``
    too when asked for (each compilation, or load from the disk cache, happens once).
    """
    from ..ode import EVENT_SIGNATURE, RHS_SIGNATURE

    module = _module(_signals(case), method)
    wanted = [(module.rhs, RHS_SIGNATURE), (module.margin, EVENT_SIGNATURE)]
    if metric:
        wanted.append((module.metric, RHS_SIGNATURE))
    compiled = False
    for fn, sig in wanted:
        if sig.args not in fn.overloads:
            fn.compile(sig)
            compiled = True
    if compiled:
        from ..ode import codegen

        codegen.seal_numba_cache(module)  # numba's new cache files: this user's, from now on
    return module


def controller_law(case: Case, method: Method, observer: bool):
    """``law(t, u, params) -> tau`` of the python-control controller block, compiled.

    ``u = [eta, nu, (d_hat)]`` and ``params`` the block's ``H1``, ``H2``, ``beta``; the
    module's ``controller`` evaluates :func:`~.fused.controller_tau`. ``None`` where
    numba is unavailable (the block then uses the numpy kernels).
    """
    if not numba_available():
        return None
    from ..ode import RHS_SIGNATURE

    module = loop_module(case, method)
    fn = module.controller
    if RHS_SIGNATURE.args not in fn.overloads:
        fn.compile(RHS_SIGNATURE)
    base = loop_parameters(case, method.use_hbar, observer)
    state: dict[str, Any] = {"key": None, "p": base}

    def law(t: float, u: NDArray[np.float64], params: dict) -> NDArray[np.float64]:
        key = (params["H1"].tobytes(), params["H2"].tobytes(), float(params["beta"]))
        if key != state["key"]:
            p = base.copy()
            p[P_H1 : P_H1 + 3] = params["H1"]
            p[P_H2 : P_H2 + 3] = params["H2"]
            p[P_BETA] = params["beta"]
            state["key"], state["p"] = key, p
        out = np.empty(3)
        fn(t, np.ascontiguousarray(u, dtype=np.float64), state["p"], out)
        return out

    return law


def _jets_agree(module: ModuleType, case: Case, t_final: float) -> bool:
    """Whether the compiled jets equal the Python evaluator's on a grid (domain errors aside)."""
    evaluator = jet_evaluator(case)
    for t in np.linspace(0.0, t_final, 61):
        a = np.asarray(module.jets(float(t)))
        b = np.asarray(evaluator(float(t)))
        if not np.allclose(a, b, rtol=1e-12, atol=1e-300, equal_nan=False):
            return False
    return True


def compiled_settings(settings: SimulationSettings) -> SimulationSettings:
    """``settings`` with the integration method the compiled integrator actually uses.

    That is the settings' method where it names a compiled integrator
    (:data:`COMPILED_METHODS`), else :data:`COMPILED_METHOD`.
    """
    s = settings.solver
    method = s.method if s.method in COMPILED_METHODS else COMPILED_METHOD
    return replace(
        settings,
        solver=SolverOptions(method=method, rtol=s.rtol, atol=s.atol, max_step=s.max_step),
    )


def deadline_time() -> float | None:
    """``time.monotonic()`` deadline of the enclosing ``time_limit`` (``None``: none)."""
    limit = deadline()
    return None if limit is None else limit[0]


def run_limit_error(
    settings: SimulationSettings, status: int, t: float, steps: int, h: float, needed: float,
    x_end: NDArray | None = None,
) -> SolverStepLimit | None:  # fmt: skip
    """The run-limit error of a compiled run that ended with ``status``, or ``None``.

    The same messages as the SciPy paths' :class:`~.events.StepMonitor` (steps, collapse,
    wall clock), and one for the step-size floor the compiled integrators also have.
    """
    from ..ode.signatures import DEADLINE, STEP_COLLAPSED, STEP_LIMIT, STEP_TOO_SMALL

    speed = None
    if x_end is not None and np.size(x_end) >= 6 and np.all(np.isfinite(x_end[3:6])):
        speed = float(np.max(np.abs(x_end[3:6])))
    h = None if not math.isfinite(h) else float(h)
    if status == STEP_LIMIT:
        return step_limit_error(settings, t, None, speed)
    if status == STEP_COLLAPSED:
        return collapse_error(settings, t, h, steps, needed, speed)
    if status == STEP_TOO_SMALL:
        return step_floor_error(settings, t, h if h is not None else 0.0, steps, speed)
    if status == DEADLINE:
        limit = deadline()
        return wall_clock_error(limit[1] if limit else math.nan, t, settings.t_final, steps)
    return None


def _groups(members: Sequence[Case]) -> dict[tuple, list[int]]:
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(members):
        groups.setdefault(_signals(c), []).append(i)
    return groups


def _solve_members(members, settings, eta0, nu0, *, store: bool, metric: bool, workers: int | None):
    """Integrate every member (grouped by signals); yields ``(indices, case, result)``."""
    from ..ode import solve_ensemble

    method = settings.controller
    n_out = int(round(settings.t_final / settings.dt))
    T = np.linspace(0.0, settings.t_final, n_out + 1)
    X0 = initial_state(eta0, nu0, settings.observer)
    s = settings.solver
    for _signals_key, idx in _groups(members).items():
        case0 = members[idx[0]]
        module = loop_module(case0, method, metric=metric)
        P = np.stack([loop_parameters(members[i], method.use_hbar, settings.observer) for i in idx])
        acc0 = None
        if metric:
            acc0 = new_accumulators([members[i].tail_start for i in idx])
        res = solve_ensemble(
            module.rhs, (0.0, settings.t_final), X0[idx], P, t_eval=T, rtol=s.rtol,
            atol=s.atol, max_step=s.max_step, max_steps=settings.max_steps,
            event=module.margin, direction=-1.0, terminal=settings.stop_at_crossing,
            max_events=1, metric=module.metric if metric else None, acc0=acc0, store=store,
            workers=workers, method=s.method, deadline=deadline_time(),
        )  # fmt: skip
        yield np.asarray(idx), module, T, res


def run_ensemble(
    members: Sequence[Case],
    settings: SimulationSettings,
    eta0: NDArray,
    nu0: NDArray,
    workers: int | None = None,
):
    """Integrate N members, each with its own step sizes, and keep their samples.

    Returns an :class:`~.ensemble.EnsembleResult` like the batch backend's (after a
    terminal crossing a member's state is held at the crossing). A member stopped by a
    run limit (steps, collapsed step size, step floor) is counted and named, not fatal:
    ``member_messages`` holds its run-limit line, its trajectory says
    ``solver_success: false``, and the result's ``solver_message`` names the first such
    member and counts them. The wall-clock limit of :func:`~.events.time_limit` ends the
    whole ensemble with :class:`~.settings.WallClockLimit`.
    """
    from .ensemble import EnsembleResult

    settings = compiled_settings(settings)
    n = len(members)
    nx = 9 if settings.observer else 6
    started = time.perf_counter()
    states = None
    n_samples = np.zeros(n, dtype=np.intp)
    t_viol: list[float | None] = [None] * n
    axis_viol: list[int | None] = [None] * n
    stats = {"nfev": 0, "n_steps": 0, "n_rejected": 0, "n_groups": 0}
    success = True
    stuck: list[tuple[int, SolverStepLimit]] = []
    messages: list[str | None] = [None] * n
    for idx, module, T, res in _solve_members(
        members, settings, eta0, nu0, store=True, metric=False, workers=workers
    ):
        if states is None:
            states = np.empty((n, T.size, nx))
        states[idx] = res.y
        stats["n_groups"] += 1
        for j, i in enumerate(idx):
            k = int(res.n_samples[j])
            n_samples[i] = k
            states[i, k:, :] = res.y_end[j]
            limit = _member_limit(settings, res, j)
            if isinstance(limit, WallClockLimit):  # the command's budget, not the member's
                raise _named([(i, limit)], members)
            if limit is not None:
                stuck.append((i, limit))
                messages[i] = str(limit)
            if res.status[j] < 0:
                success = False
            if res.n_events[j]:
                tc = float(res.t_events[j, 0])
                t_viol[i] = tc
                axis_viol[i] = crossing_axis(
                    res.y_events[j, 0, :3], module.jets(tc), members[i].active_noise, tc
                )
        stats["nfev"] += int(res.nfev.sum())
        stats["n_steps"] += int(res.n_accepted.sum())
        stats["n_rejected"] += int(res.n_rejected.sum())
    wall = time.perf_counter() - started
    assert states is not None
    return EnsembleResult(
        t=T, eta=states[:, :, 0:3], nu=states[:, :, 3:6],
        x2_hat=states[:, :, 6:9] if nx == 9 else None, n_samples=n_samples,
        t_violation=t_viol, axis_violation=axis_viol, cases=tuple(members), settings=settings,
        wall_time_s=wall, solver_success=success,
        solver_message="compiled: every member reached its end" if success else
        str(_named(stuck, members)) if stuck else "compiled: a member's solver failed",
        stats=stats, member_messages=tuple(messages),
    )  # fmt: skip


def ensemble_metrics(
    members: Sequence[Case],
    settings: SimulationSettings,
    eta0: NDArray,
    nu0: NDArray,
    workers: int | None = None,
) -> list[dict[str, Any]]:
    """Metrics of N members streamed from the samples, without keeping any trajectory.

    The same keys and values (to rounding) as :meth:`Trajectory.metrics` of each member;
    memory grows with N times a row of :data:`~.metrics.A_SIZE` floats, not with the horizon. A
    member stopped by its run limits (steps, collapsed step size, step-size floor) is
    counted, not fatal: its metrics say ``solver_success: false`` and its
    ``solver_message`` is the run-limit message; the wall-clock limit of
    :func:`~.events.time_limit` ends the whole ensemble with
    :class:`~.settings.WallClockLimit`, naming the member.
    """
    from ..ode import STATUS_MESSAGES

    settings = compiled_settings(settings)
    out: list[dict[str, Any] | None] = [None] * len(members)
    started = time.perf_counter()
    results = list(
        _solve_members(members, settings, eta0, nu0, store=False, metric=True, workers=workers)
    )
    wall = (time.perf_counter() - started) / max(len(members), 1)
    for idx, module, T, res in results:
        for j, i in enumerate(idx):
            limit = _member_limit(settings, res, j)
            if isinstance(limit, WallClockLimit):  # the command's budget, not the member's
                raise _named([(i, limit)], members)
            t_c = axis = None
            if res.n_events[j]:
                t_c = float(res.t_events[j, 0])
                axis = crossing_axis(
                    res.y_events[j, 0, :3], module.jets(t_c), members[i].active_noise, t_c
                )
            k = int(res.n_samples[j])
            message = STATUS_MESSAGES[int(res.status[j])] if limit is None else str(limit)
            out[i] = accumulator_metrics(
                members[i], settings, res.acc[j], T[max(k, 1) - 1],
                k, t_c, axis, wall, bool(res.status[j] >= 0), message,
            )  # fmt: skip
    return out  # type: ignore[return-value]


def _member_limit(settings: SimulationSettings, res, j: int) -> SolverStepLimit | None:
    """:func:`run_limit_error` of member ``j`` of an ensemble result."""
    return run_limit_error(
        settings, int(res.status[j]), float(res.t_reached[j]), int(res.n_accepted[j]),
        float(res.h_last[j]), float(res.steps_needed[j]), res.y_end[j],
    )  # fmt: skip


def _named(stuck: list[tuple[int, SolverStepLimit]], members: Sequence[Case]) -> SolverStepLimit:
    """One line for the members stopped at a run limit: the first named, all counted."""
    i, first = stuck[0]
    more = f"; {len(stuck)} of {len(members)} members stopped at a run limit" if len(
        stuck) > 1 else ""  # fmt: skip
    return type(first)(f"member {i} ({members[i].name}) of {len(members)}: {first}{more}")
