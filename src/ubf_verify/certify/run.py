"""Theorem 2 certified for the implemented loop: :func:`certify` puts the parts together.

1. The loop in error coordinates and ``V2_dot`` (:func:`ubf_verify.loop_symbolic.error_loop`):
   the cross terms cancel symbolically and ``V2_dot = sum_i B_i + Q`` exactly.
2. The barrier part per axis (:mod:`.barrier_part`): the largest certified ``beta1_i``.
3. The box of Assumption 1 (:mod:`.horizon`): ``U_dot_i >= sup_t |d_dot_i(t)|`` (with the
   observer) or ``U_i >= sup_t |d_i(t)|`` (without), by interval arithmetic over a period.
4. The quadratic part (:mod:`.sprocedure`): ``beta1 <= min_i beta1_i``, ``beta2`` and ``P``
   minimising ``c = beta2 / beta1``, verified in exact arithmetic.
5. Bounds on ``{V2 <= c}`` (:mod:`.bounds`), and with actuator limits the certified region
   (:mod:`.saturation`) and the falsifier just outside it (:mod:`.falsify`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..case import Case, load_case
from ..errors import UserInputError
from ..interval import UnsupportedExpression
from ..loop_symbolic import error_loop
from ..methods.registry import resolve_method
from .barrier_part import BarrierSettings, axis_barrier_part
from .bounds import ellipsoid_box, z1_bound
from .horizon import horizon_for, sup_abs_bound
from .initial import initial_V2
from .result import CertifyResult, PartVerdict
from .sprocedure import P_MODES, QuadraticProgram, SdpSettings, optimise

__all__ = ["certify", "parse_tau_max", "initial_V2"]


Progress = Callable[[str], None]


def parse_tau_max(text: str | None) -> np.ndarray | None:
    """``"A,B,C"`` -> three positive limits [N, N, N m]; ``inf`` allowed; ``None`` passes."""
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise UserInputError(f"--tau-max: expected three comma-separated limits A,B,C "
                             f"[N, N, N m], got {text!r}")  # fmt: skip
    out = []
    for i, p in enumerate(parts):
        try:
            v = float(p)
        except ValueError:
            raise UserInputError(f"--tau-max: entry {i + 1} {p!r} is not a number; allowed: "
                                 "positive numbers or inf") from None  # fmt: skip
        if not v > 0 or math.isnan(v):
            raise UserInputError(f"--tau-max: entry {i + 1} must be > 0 [N, N, N m], got {p!r}")
        out.append(v)
    return np.array(out)


def _paper_constants(case: Case, horizon_t1: float) -> dict[str, Any]:
    from .paper_constants import theorem2_constants

    try:
        const = theorem2_constants(case, horizon_t1)
    except UnsupportedExpression as exc:
        return {"reason": str(exc)}
    b1, b2 = const["beta1"], const["beta2"]
    ok = b1 > 0 and all(const["preconditions"].values())
    return {"beta1": b1, "beta2": b2, "c": b2 / b1 if ok else None,
            "paper_radius": math.sqrt(2 * b2 / b1) if ok else None,
            "U_dot_norm": const["U_dot"]["upper"], "preconditions": const["preconditions"],
            "equations": "(33)-(34), with the same rigorous U_dot over the same horizon"}


def certify(
    case: str | Case = "paper",
    method: Any = "pbf",
    tau_max: Any = None,
    *,
    p_mode: str = "full",
    sdp: SdpSettings | None = None,
    barrier: BarrierSettings | None = None,
    simulate_tail: bool = True,
    falsify: bool = True,
    falsify_runs: int = 4,
    seed: int = 0,
    progress: Progress | None = None,
) -> CertifyResult:
    """Certify Theorem 2's (32) for the loop the simulator integrates, with optimised constants.

    Parameters
    ----------
    case : str, path or Case
        Built-in case name, case file or :class:`~ubf_verify.case.Case`.
    method : str, path, Method or MethodChoice
        Controller x observer id (``pbf``, ``tbf-obs``, ``tangent``, a method file).
    tau_max : sequence of 3 floats or str, optional
        Actuator limits [N, N, N m] for the certified region; default the case's
        ``[actuator]`` (none: no region).
    p_mode : {"full", "diagonal", "paper"}
        Form of ``P`` (``"paper"``: ``P = M``).
    sdp, barrier : settings, optional
        Solver and bisection settings (recorded in the result).
    simulate_tail : bool
        Simulate the case for the tail maximum of ``|z1|`` (the runs beside the bound).
    falsify, falsify_runs, seed
        The falsifier just outside the certified region (with limits).
    progress : callable, optional
        Receives short progress messages.

    Returns
    -------
    CertifyResult

    Raises
    ------
    UserInputError
        Bad case, method, ``tau_max`` or ``p_mode`` (before any work).
    """
    t_start = time.perf_counter()
    say = progress or (lambda _m: None)
    if p_mode not in P_MODES:
        raise UserInputError(f"p_mode must be one of {', '.join(P_MODES)}, got {p_mode!r}")
    if isinstance(tau_max, str):
        tau_max = parse_tau_max(tau_max)
    the_case = load_case(case)
    choice = resolve_method(method)
    if tau_max is not None:
        tau_max = np.asarray(tau_max, float)
        if tau_max.shape != (3,) or not np.all(tau_max > 0):
            raise UserInputError(f"tau_max must be three limits > 0 [N, N, N m], got "
                                 f"{tau_max.tolist()}")  # fmt: skip
    elif the_case.active_actuator is not None:
        tau_max = np.asarray(the_case.active_actuator.tau_max, float)
    sdp = sdp or SdpSettings()
    barrier = barrier or BarrierSettings()
    m = choice.method
    defn = m.barrier.definition
    g = the_case.gains
    observer = bool(choice.observer)
    timings: dict[str, float] = {}
    evidence: dict[str, Any] = {"law": {"method": choice.id, "V": defn.text,
                                        "n": m.n_mode, "hbar1": m.use_hbar,
                                        "observer": observer}}  # fmt: skip
    notes: list[str] = []
    if not the_case.nominal:
        notes.append("the case has model error, saturation or noise: (32) is certified for "
                     "the nominal loop (controller model = plant, no noise); saturation is "
                     "covered by the certified region only")

    # 1. symbolic split
    say("certify: V2_dot from the error-coordinate loop")
    t0 = time.perf_counter()
    split = {}
    forms: dict[str, bool] = {}
    for sides in (("u", "u", "u"), ("l", "l", "l")):
        el = error_loop(choice, sides)
        split["".join(sides)] = str(el.split_residual())
        # the barrier part the certificate bounds (module barrier_part), against the loop's
        forms[el.sides[0]] = _barrier_form_matches(el, defn, m.barrier.derive_n)
    split_ok = all(v == "0" for v in split.values()) and all(forms.values())
    evidence["symbolic_split"] = {
        "V2": "sum_i V_i + z2^T M z2/2" + (" + d_tilde^T P d_tilde/2" if observer else ""),
        "residual_V2dot_minus_barrier_minus_quadratic": split,
        "quadratic_part": str(el.quadratic_part), "barrier_part_axis_x": str(el.barrier_part[0]),
        "cross_terms_cancel": split_ok,
        "barrier_part_is_-(H1+Hbar1) k^p E f'(E) + [n = 0] k_dot k^(p-1) h(E)": forms,
    }  # fmt: skip
    timings["symbolic"] = time.perf_counter() - t0

    # 2. barrier part
    say("certify: barrier part per axis")
    t0 = time.perf_counter()
    k_exprs = [c.expr for c in the_case.lower.components + the_case.upper.components]
    k_exprs += [c.derivatives[1] for c in the_case.lower.components + the_case.upper.components
                if not c.is_infinite]  # fmt: skip
    hz_k = horizon_for(k_exprs, the_case.t_final)
    axes = []
    for i in range(3):
        axes.append(axis_barrier_part(
            defn, derive_n=m.barrier.derive_n, use_hbar=m.use_hbar, H1=float(g.H1[i]),
            beta=float(g.beta), lower=the_case.lower.components[i],
            upper=the_case.upper.components[i], horizon=hz_k, settings=barrier))  # fmt: skip
    beta1_bar = min(a.beta1_max for a in axes)
    evidence["barrier_part"] = {
        "horizon": hz_k.as_dict(), "settings": barrier.as_dict(),
        "axes": [{"status": a.status, "beta1_max": a.beta1_max, "reason": a.reason,
                  "rate": a.rate, **a.evidence} for a in axes]}  # fmt: skip
    timings["barrier_part"] = time.perf_counter() - t0

    # 3. the box of Assumption 1
    say("certify: Assumption 1 box by interval arithmetic")
    t0 = time.perf_counter()
    order = 1 if observer else 0
    d_exprs = [c.derivatives[order] for c in the_case.disturbance.components]
    hz_d = horizon_for([c.expr for c in the_case.disturbance.components], the_case.t_final)
    try:
        box = np.array([sup_abs_bound(e, hz_d) for e in d_exprs]) * the_case.disturbance_scale
        box = np.nextafter(box, np.inf)
    except UnsupportedExpression as exc:
        box = None
        notes.append(f"no interval bound of the disturbance: {exc}")
    evidence["assumption1_box"] = {
        "name": "U_dot (|d_dot_i| <= U_dot_i)" if observer else "U (|d_i| <= U_i)",
        "box": None if box is None else box.tolist(), "horizon": hz_d.as_dict(),
        "disturbance_scale": the_case.disturbance_scale}  # fmt: skip
    timings["box"] = time.perf_counter() - t0

    # 4. the quadratic part
    say("certify: S-procedure SDP over beta1")
    t0 = time.perf_counter()
    quad = None
    trace: list[dict[str, float]] = []
    if box is not None and beta1_bar > 0:
        program = QuadraticProgram(the_case.vessel.M, g.H2, g.kappa1, box, observer, p_mode)
        quad, trace = optimise(program, beta1_bar, settings=sdp)
    evidence["quadratic_part"] = {
        "p_mode": p_mode, "settings": sdp.as_dict(), "beta1_max_from_barrier": beta1_bar,
        "status": None if quad is None else quad.status,
        "reason": None if quad is None else quad.reason,
        "multipliers": None if quad is None else quad.lam.tolist(),
        "exact_min_pivot_of_minus_L": None if quad is None else quad.min_pivot,
        "trace": trace}  # fmt: skip
    timings["sdp"] = time.perf_counter() - t0

    # verdict of (32)
    failed_axes = [(i, a) for i, a in enumerate(axes) if a.status == "failed"]
    open_axes = [(i, a) for i, a in enumerate(axes) if a.status == "inconclusive"]
    covers = (f"(32) V2_dot <= -beta1 V2 + beta2 for the {choice.id} loop (law {m.n_mode} n, "
              f"hbar1 {str(m.use_hbar).lower()}, observer {str(observer).lower()}), every z1 with "
              f"|E_i| < 1, every z2" + (", d_tilde" if observer else "")
              + f", every {'d_dot' if observer else 'd'} in the box "
              f"{None if box is None else [float(f'{b:.6g}') for b in box]}; barrier part "
              f"{hz_k.describe()}; box {hz_d.describe()}")  # fmt: skip
    if failed_axes:
        i, a = failed_axes[0]
        v32 = PartVerdict("failed", covers, f"axis {i}: {a.reason}",
                          {"axis": i, **(a.witness or {}), "d_dot": [0.0, 0.0, 0.0],
                           "z2": [0.0, 0.0, 0.0]})  # fmt: skip
    elif not split_ok:
        v32 = PartVerdict("inconclusive", covers, "the cross terms did not cancel symbolically")
    elif open_axes or box is None or quad is None or quad.status != "certified":
        why = [f"axis {i}: {a.reason}" for i, a in open_axes]
        if box is None:
            why.append("no bound of the disturbance")
        elif quad is None or quad.status != "certified":
            why.append("quadratic part: " + ("no beta1 > 0 from the barrier part" if quad is None
                                             else f"{quad.status} ({quad.reason})"))
        v32 = PartVerdict("inconclusive", covers, "; ".join(why))
    else:
        v32 = PartVerdict("certified", covers)
    if v32.verdict != "certified":
        quad_b1 = quad.beta1 if quad is not None and quad.status == "certified" else 0.0
    else:
        quad_b1 = quad.beta1
    beta1 = quad_b1
    beta2 = quad.beta2 if v32.verdict == "certified" else math.inf
    c = beta2 / beta1 if beta1 > 0 else math.inf
    P = quad.P if quad is not None and v32.verdict == "certified" else np.zeros((3, 3))

    # 5. bounds on {V2 <= c}
    say("certify: ultimate bounds")
    t0 = time.perf_counter()
    zb: list[float] = [math.inf] * 3
    z1_detail = []
    if v32.verdict == "certified":
        for i in range(3):
            sides = {}
            for key, side, sig in (("u", 1, the_case.upper.components[i]),
                                   ("l", -1, the_case.lower.components[i])):  # fmt: skip
                sides[key] = z1_bound(defn, c, sig.expr, side, hz_k)
            zb[i] = max(s["bound"] for s in sides.values())
            z1_detail.append(sides)
        z2b = ellipsoid_box(c, the_case.vessel.M)
        dtb = ellipsoid_box(c, P) if observer else [math.nan] * 3
    else:
        z2b = dtb = [math.inf] * 3
    paper = _paper_constants(the_case, hz_d.t1)
    v_ult = PartVerdict(
        "certified" if v32.verdict == "certified" else v32.verdict if v32.verdict == "failed"
        else "inconclusive",
        f"limsup_t |z1_i(t)| <= ultimate_bound_z1[i] for every solution of the {choice.id} loop "
        f"from |E_i(0)| < 1 (from (32): V2(t) <= V2(0) exp(-beta1 t) + c, and V_i <= V2; where "
        f"tighter, the per-axis cascade: limsup |(R z2)_i| <= Z_i(c), then V_i_dot < 0 outside "
        f"|z1_i| <= Z_i / q_i)",
        "" if v32.verdict == "certified" else "(32) not certified: " + v32.reason)  # fmt: skip
    if v_ult.verdict == "certified" and not defn.singular:
        # a law defined beyond the constraint (the quadratic): runs may leave |E_i| < 1,
        # where neither (32) nor |z1_i| < k_i was shown
        v_ult = PartVerdict("inconclusive", v_ult.covers,
                            "the barrier is not singular at |E| = 1, so the constraint set is "
                            "not invariant and (32) is certified on it only")  # fmt: skip
        zb = [math.inf] * 3
    cascade = None
    if v_ult.verdict == "certified":
        from .box_region import cascade_bound

        cascade = cascade_bound(the_case, defn, m.barrier.derive_n, axes, c,
                                np.asarray(the_case.vessel.M, float), hz_k)  # fmt: skip
        zb = [min(a, b) for a, b in zip(zb, cascade["bound"], strict=True)]
    evidence["ultimate_bounds"] = {"z1_per_side": z1_detail,
                                   "method": "exact inverse of the barrier on every k(t); then "
                                             "the per-axis cascade where it is tighter",
                                   "cascade": cascade}  # fmt: skip
    timings["bounds"] = time.perf_counter() - t0

    # the runs
    tail = None
    if simulate_tail:
        say("certify: simulating the case for the tail maximum of |z1|")
        t0 = time.perf_counter()
        tail = _tail_max(the_case, choice)
        timings["simulation"] = time.perf_counter() - t0

    verdicts = {"thm2-certified": v32, "ultimate-bound": v_ult}
    saturation = None
    if tau_max is not None:
        from .saturation import saturation_region

        say("certify: region certified under actuator limits")
        t0 = time.perf_counter()
        saturation, v_sat = saturation_region(
            the_case, choice, tau_max, certified=v32.verdict == "certified", beta1=beta1, c=c,
            P=P, axes_detail=z1_detail, horizon_k=hz_k, horizon_d=hz_d, observer=observer,
            progress=say)  # fmt: skip
        if v_sat.verdict != "certified" and v32.verdict == "certified" and box is not None:
            from .box_region import box_region

            say("certify: region with a level per axis (a box of barrier levels)")
            boxr = box_region(the_case, choice, tau_max, axes=axes, horizon_k=hz_k, box=box,
                              P32=P, progress=say)  # fmt: skip
            saturation, v_sat = _with_box(saturation, v_sat, boxr, choice.id, tau_max)
        timings["saturation"] = time.perf_counter() - t0
        if falsify and v32.verdict == "certified":
            from .falsify import falsify_outside

            say("certify: falsifier just outside the certified region")
            t0 = time.perf_counter()
            saturation["falsified"] = falsify_outside(the_case, choice, saturation, P, c=c,
                                                      runs=falsify_runs, seed=seed)
            timings["falsifier"] = time.perf_counter() - t0
        verdicts["saturation-region"] = v_sat
    timings["total"] = time.perf_counter() - t_start
    evidence["timings_s"] = timings
    evidence["notes"] = notes
    return CertifyResult(
        case=the_case.name, method=choice.id, observer=observer, beta1=beta1,
        beta2=beta2, P=P.tolist(), c=c, ultimate_bound_z1=zb,
        ultimate_bound_z1_sqrt2c=(math.sqrt(2 * c) if math.isfinite(c) and defn.p == 2
                                  else None),
        ultimate_bound_z2=z2b, ultimate_bound_d_tilde=dtb, paper=paper,
        tail_max_abs_z1=tail, verdicts=verdicts, saturation=saturation, evidence=evidence,
    )  # fmt: skip


def _with_box(saturation: dict[str, Any], v_sat: PartVerdict, boxr: dict[str, Any],
              method_id: str, tau_max: np.ndarray) -> tuple[dict[str, Any], PartVerdict]:
    """The saturation result with the per-axis region of :mod:`.box_region` folded in."""
    saturation = {**saturation, "box_region": boxr,
                  "tau_max_min_for_region": boxr.get("tau_max_min_for_region")}
    if boxr["status"] != "certified":
        return saturation, PartVerdict(
            v_sat.verdict, v_sat.covers,
            f"{v_sat.reason}; with a level per axis: {boxr['reason']}")  # fmt: skip
    reg = boxr["region"]
    saturation.update(
        region_kind="box", c_star=boxr["c_star"], tau_max_min_for_region=None,
        initial_inside=boxr["initial"]["inside"],
        tau_max_min_for_initial=boxr["tau_max_min_for_initial"],
        tau_sup_on_region=reg["tau_sup"], where={"region": "per-axis box"},
    )  # fmt: skip
    covers = (f"|tau_i(t)| <= tau_max_i = {tau_max.tolist()} for every t >= 0 along every "
              f"solution of the {method_id} loop starting in the box S = {{V_i <= a_i = "
              f"{[float(f'{a:.6g}') for a in reg['a']]}, z2^T Q z2/2 <= 1, |d_tilde_i| <= "
              f"{reg.get('d_tilde_box')}}} (Q in the evidence), which is certified forward "
              f"invariant "
              f"(per-axis cascade: barrier faces by q_i |z1_i| > |(R z2)_i|, the z2 face by an "
              f"S-procedure over |Upsilon_i| <= "
              f"{[float(f'{u:.4g}') for u in reg['upsilon_sup']]} and the box of d_tilde, "
              f"itself invariant under the d_dot box), so the actuator never saturates and (32) "
              f"holds; {{V2 <= c_star}} lies inside S")  # fmt: skip
    return saturation, PartVerdict("certified", covers)


def _barrier_form_matches(el: Any, defn: Any, derive_n: bool) -> bool:
    """Whether the loop's barrier part of axis x is the form :mod:`.barrier_part` bounds.

    Two identities: the loop's ``B`` equals ``-gain k^p E f' + k_dot k^(p-1) (h - [n derived]
    f' g)`` (the same pieces, an algebraic identity), and, with ``n`` derived, ``f' g = h`` in
    ``E`` alone (the bracket cancels).
    """
    import sympy

    from ..expressions import is_zero
    from ..loop_symbolic import H1, HBAR, KL, KLD, KU, KUD, Z
    from ..methods.definition import E as E_sym

    ax = el.axes[0]
    mp = el.axis_symbols[0]
    k, kd = (mp[KU], mp[KUD]) if ax.side == "u" else (mp[KL], mp[KLD])
    z = mp[Z]
    gain = mp[H1] + (mp[HBAR] if ax.use_hbar else 0)
    at = {E_sym: z / k}
    fp, h = defn.fp.expr.xreplace(at), defn.h.expr.xreplace(at)
    g = defn.g.expr.xreplace(at) if derive_n and not defn.g.is_zero else 0
    form = -gain * k**defn.p * (z / k) * fp + kd * k ** (defn.p - 1) * (h - fp * g)
    structural = bool(is_zero(sympy.sympify(el.barrier_part[0]) - form))
    bracket = True
    if derive_n and not defn.g.is_zero:
        bracket = bool(sympy.simplify(defn.fp.expr * defn.g.expr - defn.h.expr) == 0)
    elif derive_n:
        bracket = bool(defn.h.is_zero)
    return structural and bracket


def _tail_max(case: Case, choice: Any) -> list[float] | None:
    from ..simulation import simulate

    try:
        traj = simulate(case, choice.method, choice.observer, backend="fused")
    except Exception:  # noqa: BLE001 - a failed run leaves the runs column empty, not the proof
        return None
    sel = traj.t >= case.tail_start
    return np.max(np.abs(traj.z1[sel]), axis=0).tolist()
