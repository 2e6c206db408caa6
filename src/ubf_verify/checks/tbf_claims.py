"""Claims ``tbf-symmetric`` and ``tbf-unconstrained``: what the paper says of the traditional
barrier (TBF) outside its asymmetric, constrained setting (Section 4.2).

``tbf-symmetric``: "if the constraint is changed to a symmetric constraint ... the traditional
barrier function becomes invalid". The traditional barrier does not depend on whether
``k_l = k_u`` (the definition is per side, Eq. (6)), so the check asks the runs: the TBF law on
the built-in cases ``symmetric-tv`` and ``symmetric-ti``, without the observer (the paper's
comparison) and with it, from each case's initial state and initial states drawn inside the
constraint set, over each case's whole horizon. A run that crosses its constraint or does not
finish supports the claim (``passed``, with the run); if every run stays inside and finishes,
the claim is refuted (``failed``), the counterexample being the runs' smallest margin and
tail errors.

``tbf-unconstrained``: "traditional asymmetric barrier functions cannot be utilized to design
controllers" without constraints. As ``k -> inf`` at fixed ``z`` the traditional barrier gives
``V_T = (1/2) log(k^2/(k^2 - z^2)) -> 0`` and ``Upsilon_T = z/(k^2 - z^2) -> 0`` (exact
limits, sympy): ``V_T`` is no longer positive definite, so no Lyapunov argument is left and the
TBF law degenerates to ``tau = M alpha_dot + C nu + D nu - H2 z2`` with
``alpha = R^T (eta_d_dot - H1 z1)``, a backstepping law without the barrier term. The verdict
is on that statement (``proven`` when both limits are exactly 0 for every ``z``, ``failed``
when the barrier keeps a positive definite limit, as the universal barrier does); the runs of
the degenerate law (``tbf-obs`` and ``tbf`` on the case ``unconstrained``) are reported beside
it: what the law does once its design argument is gone.

Both claims are about the traditional barrier whatever ``--barrier`` says (the row's barrier
is ``traditional``); ``design`` swaps in another built-in barrier's method for the tests that
feed the checks a design the claim does not describe.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy

from ..case import Case, load_case
from ..methods.definition import K, Z
from ..simulation.layout import AXES
from ._common import CheckResult, Progress, backend_for, simulate_each
from ._runs import drawn_cases, horizon_for, run_count, run_settings, split_runs, tail_start_for
from ._subject import resolve_subject

__all__ = [
    "SYMMETRIC_CASES",
    "UNCONSTRAINED_CASE",
    "check_symmetric",
    "check_unconstrained",
    "degenerate_limits",
]

#: The built-in cases with symmetric bounds (time-varying, time-invariant).
SYMMETRIC_CASES: tuple[str, ...] = ("symmetric-tv", "symmetric-ti")
#: The built-in case without constraints.
UNCONSTRAINED_CASE: str = "unconstrained"

_CACHE: dict[tuple, CheckResult] = {}


def _cached(key: tuple, build: Any) -> CheckResult:
    """One result per distinct setting in a process (both barriers' tables show it)."""
    if key not in _CACHE:
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[key] = build()
    r = _CACHE[key]
    return CheckResult(claim=r.claim, reference=r.reference, barrier=r.barrier,
                       verdict=r.verdict, evidence=dict(r.evidence),
                       counterexample=r.counterexample)  # fmt: skip


@dataclass(frozen=True)
class _Runs:
    """The run settings of both claims: their keywords ``seed``, ``t_final`` [s], ``runs``
    (settled by :func:`run_count`) and ``progress``."""

    seed: int
    t_final: float | None
    runs: int
    progress: Progress | None

    def key(self) -> tuple[int, float | None, int]:
        """The settings a result depends on (all but ``progress``), for :func:`_cached`."""
        return (self.seed, self.t_final, self.runs)


def _runs_over(
    cases: Sequence[Case], method: str, settings: _Runs
) -> tuple[list[dict[str, Any]], float]:
    """Runs of ``method`` with and without the observer on each case; one entry per run."""
    per = split_runs(settings.runs, 2 * len(cases))
    out: list[dict[str, Any]] = []
    horizon = 0.0
    for base in cases:
        h = horizon_for(base, settings.t_final)
        horizon = max(horizon, h)
        members = [base, *drawn_cases(base, per - 1, settings.seed, vary_bounds=False)]
        for observer in (False, True):
            trajs = simulate_each(members, method, observer, t_final=h, progress=settings.progress)
            for c, traj in zip(members, trajs, strict=True):
                absE = np.abs(traj.E)
                finite = np.isfinite(absE)
                tail = traj.t >= tail_start_for(base, h)
                out.append({
                    "case": c.name, "observer": observer, "crossed": bool(traj.violated),
                    "t_violation": traj.t_violation, "solver_success": bool(traj.solver_success),
                    "min_margin_1_minus_abs_E": float(1 - np.max(np.where(finite, absE, 0.0)))
                    if np.any(finite) else None,
                    "tail_max_abs_z1": np.max(np.abs(traj.z1)[tail], axis=0).tolist()
                    if np.any(tail) else None,
                    "eta0": c.eta0.tolist(), "nu0": c.nu0.tolist(),
                })  # fmt: skip
    return out, horizon


def _design_method(design: str) -> str:
    return resolve_subject(design).method.name


def check_symmetric(
    *,
    design: str = "traditional",
    symmetric_cases: Sequence[str | Case] = SYMMETRIC_CASES,
    seed: int = 0,
    t_final: float | None = None,
    runs: int | None = None,
    progress: Progress | None = None,
    **_: object,
) -> CheckResult:
    """``tbf-symmetric`` (see the module notes).

    Parameters
    ----------
    design : str
        The barrier whose built-in law runs (``traditional``: the claim; another name tests
        that the check can change its verdict).
    symmetric_cases : sequence of str or Case
        The symmetric cases (the ``case`` of the other claims is not used).
    seed : int
        Seed of the drawn initial states.
    t_final : float, optional
        Horizon [s]; default each case's whole horizon.
    runs : int, optional
        Runs in all, over the cases and both observer settings.
    progress : callable, optional
        Receives short progress messages.
    """
    loaded = [load_case(c) for c in symmetric_cases]
    settings = _Runs(seed, t_final, run_count(runs), progress)
    key = ("symmetric", design, tuple(c.to_toml() for c in loaded), *settings.key())
    return _cached(key, lambda: _symmetric(design, loaded, settings))


def _symmetric(design: str, loaded: list[Case], settings: _Runs) -> CheckResult:
    method = _design_method(design)
    per_run, horizon = _runs_over(loaded, method, settings)
    bad = [r for r in per_run if r["crossed"] or not r["solver_success"]]
    margins = [r["min_margin_1_minus_abs_E"] for r in per_run if r["min_margin_1_minus_abs_E"]
               is not None]  # fmt: skip
    tails = [r["tail_max_abs_z1"] for r in per_run if r["tail_max_abs_z1"] is not None]
    tail = np.max(np.array(tails), axis=0).tolist() if tails else None
    evidence: dict[str, Any] = {
        **run_settings(horizon, len(per_run)), "seed": settings.seed, "method": method,
        "design": design, "cases": [c.name for c in loaded],
        "symmetric": [bool(c.lower.texts == c.upper.texts) for c in loaded],
        "backend": backend_for(method), "crossed_or_unfinished": len(bad),
        "smallest_margin_1_minus_abs_E": min(margins) if margins else None,
        "largest_tail_abs_z1": tail, "axes": list(AXES), "per_run": per_run,
    }  # fmt: skip
    counterexample = None
    if bad:
        verdict = "passed"
        evidence["finding"] = (
            f"{len(bad)} of {len(per_run)} runs of {method} on symmetric "
            f"bounds crossed the constraint or did not finish"
        )
        evidence["where"] = bad[0]
    else:
        verdict = "failed"
        evidence["finding"] = (
            f"the {design} barrier's law stays valid on symmetric bounds: all {len(per_run)} runs "
            f"of {method} ({', '.join(c.name for c in loaded)}, with and without the observer, "
            f"{horizon:g} s) stay inside the constraint and finish; smallest margin 1 - |E| "
            f"{min(margins):.3g}, largest tail |z1| "
            f"{', '.join(f'{v:.3g}' for v in tail or [])}"
        )
        counterexample = {"runs": len(per_run), "cases": [c.name for c in loaded],
                          "smallest_margin_1_minus_abs_E": min(margins),
                          "largest_tail_abs_z1": tail}  # fmt: skip
    return CheckResult(
        claim="With symmetric constraints (k_l = k_u) the traditional barrier function becomes "
              "invalid (Section 4.2).",
        reference="Section 4.2 symmetric constraints", barrier=design, verdict=verdict,
        evidence=evidence, counterexample=counterexample,
    )  # fmt: skip


def degenerate_limits(design: str = "traditional") -> dict[str, Any]:
    """Exact limits of ``V(z, k)`` and ``Upsilon = dV/dz`` as ``k -> inf`` at fixed ``z``."""
    d = resolve_subject(design).definition
    V_lim = sympy.simplify(sympy.limit(d.V_z, K, sympy.oo))
    U_lim = sympy.simplify(sympy.limit(sympy.diff(d.V_z, Z), K, sympy.oo))
    return {
        "V": str(d.V_z),
        "V_limit": str(V_lim),
        "Upsilon_limit": str(U_lim),
        "both_zero": bool(V_lim == 0 and U_lim == 0),
        "V_limit_positive_definite": bool(
            V_lim != 0
            and sympy.ask(sympy.Q.positive(V_lim.subs(Z, sympy.Symbol("w", positive=True))))
        ),
    }


def check_unconstrained(
    *,
    design: str = "traditional",
    unconstrained_case: str | Case = UNCONSTRAINED_CASE,
    seed: int = 0,
    t_final: float | None = None,
    runs: int | None = None,
    progress: Progress | None = None,
    **_: object,
) -> CheckResult:
    """``tbf-unconstrained`` (see the module notes).

    Parameters
    ----------
    design : str
        The barrier examined (``traditional``: the claim).
    unconstrained_case : str or Case
        The case without constraints (:data:`UNCONSTRAINED_CASE`; the ``case`` of the other
        claims is not used).
    seed, t_final, runs, progress
        As for :func:`check_symmetric`.
    """
    base = load_case(unconstrained_case)
    settings = _Runs(seed, t_final, run_count(runs), progress)
    key = ("unconstrained", design, base.to_toml(), *settings.key())
    return _cached(key, lambda: _unconstrained(design, base, settings))


def _unconstrained(design: str, base: Case, settings: _Runs) -> CheckResult:
    limits = degenerate_limits(design)
    method = _design_method(design)
    per_run, horizon = _runs_over([base], method, settings)
    unfinished = [r for r in per_run if not r["solver_success"]]
    tail = {obs: np.max(np.array([r["tail_max_abs_z1"] for r in per_run
                                  if r["observer"] is obs and r["tail_max_abs_z1"]]), axis=0)
            .tolist() for obs in (True, False)}  # fmt: skip
    evidence: dict[str, Any] = {
        **run_settings(horizon, len(per_run)), "seed": settings.seed, "design": design,
        "method": method, "case": base.name, "limits_k_to_inf": limits,
        "backend": backend_for(method), "unfinished_runs": len(unfinished),
        "largest_tail_abs_z1_with_observer": tail[True],
        "largest_tail_abs_z1_without_observer": tail[False], "axes": list(AXES),
        "degenerate_law": "tau = M alpha_dot + C nu + D nu - H2 z2 (- d_hat with the observer), "
                          "alpha = R^T (eta_d_dot - H1 z1)",
        "method_of_limits": "sympy.limit at fixed z",
    }  # fmt: skip
    runs_text = (
        f"the law that remains still tracks: largest tail |z1| "
        f"{', '.join(f'{v:.3g}' for v in tail[True])} with the observer, "
        f"{', '.join(f'{v:.3g}' for v in tail[False])} without ({len(per_run)} runs "
        f"of {method} on {base.name}, {horizon:g} s"
        + (f", {len(unfinished)} unfinished" if unfinished else "")
        + ")"
    )
    counterexample = None
    if limits["both_zero"]:
        verdict = "proven"
        evidence["finding"] = (
            f"as k -> inf, V -> {limits['V_limit']} and Upsilon -> {limits['Upsilon_limit']} for "
            f"every z: no Lyapunov function and no barrier term are left, the design argument "
            f"is gone; {runs_text}"
        )
    else:
        verdict = "failed"
        evidence["finding"] = (
            f"as k -> inf, V -> {limits['V_limit']} and Upsilon -> {limits['Upsilon_limit']}: "
            f"the barrier keeps a Lyapunov function without constraints; {runs_text}"
        )
        counterexample = {"V_limit": limits["V_limit"], "Upsilon_limit": limits["Upsilon_limit"]}
    return CheckResult(
        claim="Without constraints (k -> inf) the traditional barrier cannot be used to design "
              "a controller: V_T -> 0 and Upsilon_T -> 0, no Lyapunov argument is left.",
        reference="Section 4.2 no constraint", barrier=design, verdict=verdict,
        evidence=evidence, counterexample=counterexample,
    )  # fmt: skip
