"""Compiled ODE integration: an explicit Runge-Kutta method with error control, and ensembles.

:func:`solve` integrates one initial-value problem with the Dormand-Prince
5(4) pair of :mod:`.dopri5`; :func:`solve_ensemble` integrates many members,
each with its own step sizes, in parallel, streaming a per-member metric.
Right-hand sides, events and metrics are numba functions of a fixed signature
(:func:`compile_rhs`, :func:`compile_event`) taking a float64 parameter vector.

No stiff method: the closed loops are not stiff at the tolerances they run at.
On the paper case (300 s, rtol 1e-8, atol 1e-10, max_step 0.5 s, fused
right-hand side) the Jacobian's largest eigenvalue is -14.7 (pbf with
observer) or about 5 (tbf) along the whole run, while RK45's steps are
0.048-0.078 s (pbf) and 0.08-0.14 s (tbf): ``|h lambda| <= 1.2``, well inside
the stability region (about 3.3), so the steps are set by accuracy, not
stability. SciPy needs 31,268 (RK45) and 27,794 (DOP853) evaluations against
LSODA's 3,368 because of the tight tolerance (LSODA runs high-order Adams
there), and the implicit methods do not do better (Radau 8,311, BDF 2,877 with
Jacobians). A compiled explicit step costs well under a microsecond, so the
evaluation count is affordable.
"""

from .dopri5 import EVENT_SIGNATURE, RHS_SIGNATURE, STATUS_MESSAGES
from .ensemble import EnsembleResult, solve_ensemble
from .single import DEFAULT_MAX_STEPS, OdeResult, compile_event, compile_rhs, solve

__all__ = [
    "DEFAULT_MAX_STEPS",
    "EVENT_SIGNATURE",
    "EnsembleResult",
    "OdeResult",
    "RHS_SIGNATURE",
    "STATUS_MESSAGES",
    "compile_event",
    "compile_rhs",
    "solve",
    "solve_ensemble",
]
