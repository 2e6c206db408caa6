"""Compiled ODE integration: explicit methods with error control, and ensembles.

:func:`solve` integrates one initial-value problem and :func:`solve_ensemble`
many members, each with its own step sizes, in parallel, streaming a
per-member metric. Two integrators (:data:`METHODS`) supply their steps and dense
output to one loop (:func:`.driver.drive`), so they share one calling
convention, status codes, run budget (``max_steps``, the step-size collapse rule
of :mod:`ubf_verify.step_budget` that the SciPy paths apply too, and a wall-clock
``deadline``: a flag that :func:`~.single.watchdog`'s timer sets, read before every
step), dense output for ``t_eval`` and event location (:mod:`.roots`):

* ``"Adams"`` (:mod:`.adams`): variable-step, variable-order (1-12)
  Adams-Bashforth-Moulton PECE in Shampine and Gordon's divided-difference form
  (DE/STEP/INTRP, MATLAB's ``ode113``), two evaluations per step;
* ``"RK45"`` (:mod:`.dopri5`): Dormand-Prince 5(4) with PI step control, the
  method of SciPy's RK45, six evaluations per step.

Right-hand sides, events and metrics are numba functions of a fixed signature
(:func:`compile_rhs`, :func:`compile_event`) taking a float64 parameter vector.

No stiff method: the closed loops are not stiff at the tolerances they run at.
On the paper case (300 s, rtol 1e-8, atol 1e-10, max_step 0.5 s, fused
right-hand side) the Jacobian's largest eigenvalue is -14.7 (pbf with
observer) or about 5 (tbf) along the whole run, while RK45's steps are
0.048-0.078 s (pbf) and 0.08-0.14 s (tbf): ``|h lambda| <= 1.2``, well inside
the stability region (about 3.3), so the steps are set by accuracy, not
stability. At that tight tolerance a fifth-order method needs many short
steps: SciPy needs 31,268 (RK45) and 27,794 (DOP853) evaluations against
LSODA's 3,368 (LSODA runs high-order Adams there), and the implicit methods do
not do better (Radau 8,311, BDF 2,877 with Jacobians). The compiled
integrators need 32,918 (RK45, 5,484 steps) and 7,236 (Adams, 3,517 steps and
201 failed attempts) evaluations for pbf with observer, and 17,834 and 3,658
for tbf; Adams is therefore the compiled backends' default.

The signatures and status codes (:mod:`.signatures`) load with the package; the
integrators, compiled on first use or loaded from numba's disk cache, load when one of
their names is first asked for, so code that only compiles functions of these
signatures does not pay for them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes
from .signatures import EVENT_SIGNATURE, RHS_SIGNATURE, STATUS_MESSAGES

if TYPE_CHECKING:  # pragma: no cover - for type checkers only
    from .ensemble import EnsembleResult, solve_ensemble
    from .single import (
        DEFAULT_MAX_STEPS,
        METHODS,
        OdeResult,
        compile_event,
        compile_rhs,
        solve,
    )

#: Where each integrator-side name lives (loaded on first access).
_LAZY = {
    "EnsembleResult": ".ensemble",
    "solve_ensemble": ".ensemble",
    "DEFAULT_MAX_STEPS": ".single",
    "METHODS": ".single",
    "OdeResult": ".single",
    "compile_event": ".single",
    "compile_rhs": ".single",
    "solve": ".single",
}

__all__ = [
    "DEFAULT_MAX_STEPS",
    "EVENT_SIGNATURE",
    "EnsembleResult",
    "METHODS",
    "OdeResult",
    "RHS_SIGNATURE",
    "STATUS_MESSAGES",
    "compile_event",
    "compile_rhs",
    "solve",
    "solve_ensemble",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
