"""A region certified under actuator limits: the largest sublevel set ``{V2 <= c*}`` on which
the implemented law (28) never exceeds ``tau_max``.

On ``{V2 <= L}`` (``L >= c = beta2/beta1``, which makes the set forward invariant by (32)) each
term of ``V2`` is at most ``L``, so for every ``t``:

- ``|E_i| <= E_L(k)`` with ``k^p f(E_L) = L`` at the smallest ``k`` of the time box (``f``
  increasing in ``|E|``, certified in :mod:`.barrier_part`), ``z1_i = k E``;
- ``|z2_i| <= sqrt(2 L (M^-1)_ii)``, ``|d_tilde_i| <= sqrt(2 L (P^-1)_ii)``;
- the heading ``psi`` is free (``R(psi)`` any rotation), so no periodicity of ``psi_d`` is
  needed.

The law (17), (28) is then enclosed by interval arithmetic (:mod:`mpmath.iv`) on each box of a
partition of the period of the signals, per axis and sign side, on pieces of ``E``:

    w       = eta_d_dot - (H1 + Hbar1) z1 - n,      alpha = R^T w
    z1_dot  = R z2 - (H1 + Hbar1) z1 - n,           E_dot = (z1_dot - k_dot E) / k
    w_dot   = eta_d_ddot - (H1 + Hbar1) z1_dot - Hbar1_dot z1 - n_dot
    n = k_dot g(E),  n_dot = k_ddot g(E) + k_dot g'(E) E_dot                       (Remark 3)
    alpha_dot = r S(1)^T R^T w + R^T w_dot,  nu = z2 + alpha,  r = nu_3
    tau     = M alpha_dot + C(nu) nu + D(nu) nu - d_hat - H2 z2 - R^T Upsilon     (28)

with ``d_hat = d - d_tilde`` (observer) or 0, ``C(nu) nu + D(nu) nu`` the vessel's one
definition (:func:`~ubf_verify.vessel.coriolis_damping`). ``g = h / f'`` and ``g'`` vanish
to some order at ``E = 0`` where their closed forms are ``0/0``; there Cauchy's mean value
theorem (applied as often as the valuation of the denominator) encloses the quotient by the
quotient of derivatives on the box. ``c*`` is the largest ``L`` (bisection in ``log L``)
whose enclosure is within ``tau_max`` on every axis; every initial state with
``V2(0) <= c*`` keeps ``|tau_i| <= tau_max_i`` forever, so the saturated loop is the
unsaturated one and (32), (35) and the constraint hold under saturation.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import sympy
from mpmath import iv, mpf

from ..expressions import TIME
from ..interval import interval_function, workprec
from ..methods.definition import E, ctx_function
from ..vessel import coriolis_damping
from .bounds import ellipsoid_box, invert_barrier, rotated_z2_bound
from .horizon import Horizon, horizon_for
from .initial import initial_V2
from .result import PartVerdict

__all__ = [
    "SaturationSettings",
    "axis_E_boxes",
    "horizon_of_law",
    "k_power",
    "law_functions",
    "saturation_region",
    "tau_enclosure",
]


class SaturationSettings:
    """Partition sizes and the bisection of ``c*`` (recorded with the result)."""

    def __init__(self, time_boxes: int = 48, E_pieces: int = 3, bisection_steps: int = 14,
                 precision: int = 53) -> None:  # fmt: skip
        self.time_boxes = time_boxes
        self.E_pieces = E_pieces
        self.bisection_steps = bisection_steps
        self.precision = precision

    def as_dict(self) -> dict[str, Any]:
        return {"time_boxes": self.time_boxes, "E_pieces": self.E_pieces,
                "bisection_steps": self.bisection_steps, "precision_bits": self.precision}


def _hull(a: Any, b: Any) -> Any:
    return iv.mpf([min(mpf(a.a), mpf(b.a)), max(mpf(a.b), mpf(b.b))])


@functools.lru_cache(maxsize=16)
def law_functions(defn: Any) -> dict[str, Any]:
    """Interval evaluators of ``f'``, ``g``, ``g'`` and of the Cauchy quotients near 0."""
    fp, h = defn.fp.expr, defn.h.expr
    out: dict[str, Any] = {"fp": ctx_function((E,), fp, iv),
                           "f": ctx_function((E,), defn.f.expr, iv)}
    if defn.g.is_zero:
        out["g"] = out["gp"] = None
        return out
    out["g"] = ctx_function((E,), defn.g.expr, iv)
    out["gp"] = ctx_function((E,), defn.gp.expr, iv)
    v = max(defn.fp.valuation, 0)
    num2 = sympy.diff(h, E) * fp - h * sympy.diff(fp, E)
    den2 = fp**2
    out["g0"] = [ctx_function((E,), sympy.diff(h, E, v), iv),
                 ctx_function((E,), sympy.diff(fp, E, v), iv)]
    out["g0_den"] = [ctx_function((E,), sympy.diff(fp, E, j), iv) for j in range(1, v + 1)]
    out["gp0"] = [ctx_function((E,), sympy.diff(num2, E, 2 * v), iv),
                  ctx_function((E,), sympy.diff(den2, E, 2 * v), iv)]
    out["gp0_den"] = [ctx_function((E,), sympy.diff(den2, E, j), iv) for j in range(1, 2 * v + 1)]
    return out


def _nonzero(x: Any) -> bool:
    return mpf(x.a) > 0 or mpf(x.b) < 0


def _quotient_near_0(pair: list[Any], dens: list[Any], box: Any) -> Any:
    """``N/D`` on ``box`` (one side of 0, 0 an end) by Cauchy's mean value theorem.

    ``N`` and ``D`` vanish at 0 with their first ``v - 1`` derivatives (the valuation of
    ``D``; ``N/D`` has a finite limit). If ``D^(v)`` has no zero on the closed box, each
    lower derivative is strictly monotone from 0 there, so none vanishes inside it, and
    ``v`` applications of the theorem give ``N(E)/D(E) = N^(v)(xi)/D^(v)(xi)``, ``xi`` in the
    box.
    """
    if not _nonzero(dens[-1](box)):
        raise ArithmeticError("the top derivative of the denominator vanishes on the box")
    return pair[0](box) / pair[1](box)


def _g_enclosure(F: dict[str, Any], key: str, lo: Any, hi: Any) -> Any:
    """``g`` or ``g'`` on ``[lo, hi]`` (``lo >= 0`` or ``hi <= 0``)."""
    small = mpf("0.05")
    if min(abs(lo), abs(hi)) >= small or F.get(key + "0") is None:
        return F[key](iv.mpf([lo, hi]))
    edge = small if hi > 0 else -small
    near = iv.mpf([0, min(hi, edge)]) if hi > 0 else iv.mpf([max(lo, edge), 0])
    out = _quotient_near_0(F[key + "0"], F[key + "0_den"], near)
    if (hi > 0 and hi > small) or (hi <= 0 and lo < -small):
        far = iv.mpf([small, hi]) if hi > 0 else iv.mpf([lo, -small])
        out = _hull(out, F[key](far))
    return out


def k_power(k: Any, p: Any) -> Any:
    """``k^p`` for the barrier's rational power ``p`` (an interval ``k > 0``)."""
    if sympy.Integer(p) == p:
        return k ** int(p)
    return iv.exp(iv.log(k) * iv.mpf(int(sympy.Rational(p).p)) / int(sympy.Rational(p).q))


def _E_max(defn: Any, level: float, k_lo: float, side: int) -> float:
    """Certified ``|E| <= E_max`` on ``{k^p f(E) <= level}`` for every ``k >= k_lo``."""
    cand = min(1.0, invert_barrier(defn, level, k_lo, side) * (1 + 1e-9) + 1e-15)
    if cand >= 1.0:
        return 1.0
    F = law_functions(defn)
    v = F["f"](iv.mpf(side * cand))
    target = mpf(level) / k_power(iv.mpf(k_lo), defn.p).a
    return cand if mpf(v.a) >= target else 1.0


def axis_E_boxes(defn: Any, level: float, k: Any, side: int, pieces: int) -> list[Any] | None:
    """Boxes of ``E`` (sign ``side``) covering ``{k^p f(E) <= level}`` for the ``k`` box.

    ``None`` when ``|E|`` is not bounded away from 1 there.
    """
    Emax = _E_max(defn, level, float(mpf(k.a)), side)
    if Emax >= 1.0:
        return None
    out = []
    for jj in range(pieces):
        e0, e1 = mpf(Emax) * jj / pieces, mpf(Emax) * (jj + 1) / pieces
        lo, hi = (e0, e1) if side > 0 else (-e1, -e0)
        out.append(iv.mpf([lo, hi]))
    return out


def horizon_of_law(case: Any) -> Horizon:
    """The time set over which the law's signals repeat (reference rates, bounds, disturbance)."""
    exprs = []
    for vs in (case.reference, case.lower, case.upper):
        for comp in vs.components:
            if not comp.is_infinite:
                exprs += [comp.derivatives[1], comp.derivatives[2]] if vs is case.reference else [
                    comp.expr]
    exprs += [comp.expr for comp in case.disturbance.components]
    return horizon_for(exprs, case.t_final)


def _time_table(case: Any, use_hbar: bool, horizon: Horizon, boxes: int) -> list[dict[str, Any]]:
    """Interval enclosures of the time functions of the law on each box of the horizon."""
    exprs: dict[str, sympy.Expr] = {}
    for i in range(3):
        r = case.reference.components[i]
        exprs[f"ed1_{i}"], exprs[f"ed2_{i}"] = r.derivatives[1], r.derivatives[2]
        for name, sig in (("kl", case.lower.components[i]), ("ku", case.upper.components[i])):
            if sig.is_infinite:
                continue
            for o in range(3):
                exprs[f"{name}{o}_{i}"] = sig.derivatives[o]
        exprs[f"d_{i}"] = case.disturbance_scale * case.disturbance.components[i].expr
        if use_hbar:
            rates = [0 if s.is_infinite else s.derivatives[1] / s.expr
                     for s in (case.lower.components[i], case.upper.components[i])]
            Hb = sympy.sqrt(rates[0] ** 2 + rates[1] ** 2 + sympy.nsimplify(case.gains.beta))
            exprs[f"Hb_{i}"] = Hb
            exprs[f"Hbd_{i}"] = sympy.diff(Hb, TIME)
    fns = {k: interval_function(v) for k, v in exprs.items()}
    table = []
    width = (horizon.t1 - horizon.t0) / boxes
    for j in range(boxes):
        a = horizon.t0 + j * width
        b = horizon.t1 if j == boxes - 1 else a + width
        tb = iv.mpf([a, b])
        row = {"t": (a, b)}
        for k, f in fns.items():
            row[k] = f(tb)
        table.append(row)
    return table


def _rotated(a: Any, b: Any) -> tuple[Any, Any]:
    """Enclosures of both components of ``R(psi)^T (a, b)`` for every heading ``psi``.

    Each is ``cos psi a + sin psi b`` or ``-sin psi a + cos psi b``, at most the norm of
    ``(a, b)`` by Cauchy-Schwarz: ``[-N, N]`` with ``N^2 = max a^2 + max b^2``.
    """
    ia = iv.mpf(max(abs(mpf(a.a)), abs(mpf(a.b))))
    ib = iv.mpf(max(abs(mpf(b.a)), abs(mpf(b.b))))
    N = mpf(iv.sqrt(ia * ia + ib * ib).b)
    return iv.mpf([-N, N]), iv.mpf([-N, N])


def tau_enclosure(
    case: Any, choice: Any, level: float, P: np.ndarray, table: list[dict[str, Any]],
    settings: SaturationSettings, *, barrier_levels: Any = None, Q: Any = None,
    d_tilde_box: Any = None,
) -> tuple[list[float], dict[str, Any]]:  # fmt: skip
    """Upper bounds of ``sup |tau_i|`` over ``{V2 <= level}`` and every time box.

    With ``barrier_levels`` (per axis) and ``Q`` the set is instead the box
    ``{V_i <= barrier_levels[i], z2^T Q z2 / 2 + d_tilde^T P d_tilde / 2 <= level}`` of
    :mod:`.box_region` (``Q = M`` and every barrier level ``level`` is ``{V2 <= level}``'s
    enclosure); ``d_tilde_box`` replaces the ellipsoid of ``P`` by ``|d_tilde_i| <= box_i``.

    Returns
    -------
    sup : list of float
        Per axis [N, N, N m] (``inf`` where the enclosure is not finite).
    where : dict
        The time box of the largest ``|tau_i|`` relative to the others.
    """
    m = choice.method
    defn = m.barrier.definition
    F = law_functions(defn)
    g = case.gains
    M = case.vessel.M
    Qz = M if Q is None else np.asarray(Q, float)
    a = [level] * 3 if barrier_levels is None else [float(x) for x in barrier_levels]
    z2b = ellipsoid_box(level, Qz)
    # R(psi) z2 with psi free: |(R z2)_1|, |(R z2)_2| <= |(z2_1, z2_2)|
    xy = rotated_z2_bound(level, Qz)[0]
    observer = bool(choice.observer)
    if not observer:
        dtb = [0.0] * 3
    elif d_tilde_box is not None:
        dtb = [float(x) for x in d_tilde_box]
    else:
        dtb = ellipsoid_box(level, P)
    cd = case.vessel.cd_coefficients
    sup = [mpf(0)] * 3
    worst_t = [None, None, None]
    with workprec(settings.precision):
        Z2 = [iv.mpf([-b, b]) for b in z2b]
        Rz2 = [iv.mpf([-xy, xy])] * 2 + [Z2[2]]
        for row in table:
            W, Wd, U = [], [], []
            for i in range(3):
                H = iv.mpf(g.H1[i]) + (row[f"Hb_{i}"] if m.use_hbar else 0)
                Hd = row[f"Hbd_{i}"] if m.use_hbar else iv.mpf(0)
                w_h = wd_h = u_h = None
                for key, side in (("ku", 1), ("kl", -1)):
                    if f"{key}0_{i}" not in row:  # no bound: quadratic limit
                        c0 = defn.Upsilon_inf_coeff or 0.0
                        zmax = math.sqrt(a[i] / (defn.V_inf_coeff or math.inf)) if (
                            defn.V_inf_coeff) else math.inf
                        z = iv.mpf([-zmax, zmax])
                        zd = Rz2[i] - H * z
                        pieces = [(z, zd, iv.mpf(c0) * z, iv.mpf(0), iv.mpf(0))]
                    else:
                        k, kd, kdd = row[f"{key}0_{i}"], row[f"{key}1_{i}"], row[f"{key}2_{i}"]
                        E_boxes = axis_E_boxes(defn, a[i], k, side, settings.E_pieces)
                        if E_boxes is None:
                            return [math.inf] * 3, {
                                "reason": f"on {{V2 <= {level:.4g}}} |E_{i}| is not bounded "
                                          f"away from 1 (k^p f(E) <= {a[i]:.4g} allows "
                                          f"|E| -> 1 at k = {float(mpf(k.a)):.4g}), where "
                                          f"Upsilon and tau are unbounded",
                                "t": [float(x) for x in row["t"]], "axis": i}
                        pieces = []
                        for Eb in E_boxes:
                            lo, hi = mpf(Eb.a), mpf(Eb.b)
                            z = Eb * k
                            Ups = k_power(k, defn.p - 1) * F["fp"](Eb)
                            if F["g"] is not None and m.barrier.derive_n:
                                gE = _g_enclosure(F, "g", lo, hi)
                                n = kd * gE
                            else:
                                gE = None
                                n = iv.mpf(0)
                            zd = Rz2[i] - H * z - n
                            if gE is not None:
                                Ed = (zd - kd * Eb) / k
                                nd = kdd * gE + kd * _g_enclosure(F, "gp", lo, hi) * Ed
                            else:
                                nd = iv.mpf(0)
                            pieces.append((z, zd, Ups, n, nd))
                    for z, zd, Ups, n, nd in pieces:
                        w = row[f"ed1_{i}"] - H * z - n
                        wd = row[f"ed2_{i}"] - H * zd - Hd * z - nd
                        w_h = w if w_h is None else _hull(w_h, w)
                        wd_h = wd if wd_h is None else _hull(wd_h, wd)
                        u_h = Ups if u_h is None else _hull(u_h, Ups)
                W.append(w_h)
                Wd.append(wd_h)
                U.append(u_h)
            # alpha = R^T w with the heading free: |(R^T w)_1|, |(R^T w)_2| <= |(w_1, w_2)|
            RTw = [*_rotated(W[0], W[1]), W[2]]
            RTwd = [*_rotated(Wd[0], Wd[1]), Wd[2]]
            RTU = [*_rotated(U[0], U[1]), U[2]]
            r = Z2[2] + W[2]
            # alpha_dot = Rdot^T w + R^T w_dot, Rdot^T w = r [(-sin, cos) . w ...]
            ad = [r * RTw[1] + RTwd[0], -r * RTw[0] + RTwd[1], RTwd[2]]
            nu = [Z2[i] + RTw[i] for i in range(3)]
            cdv = coriolis_damping(cd, nu[0], nu[1], nu[2])
            for i in range(3):
                Mad = sum((iv.mpf(M[i, j]) * ad[j] for j in range(3)), iv.mpf(0))
                tau = Mad + cdv[i] - iv.mpf(g.H2[i]) * Z2[i] - RTU[i]
                if observer:
                    tau = tau - (row[f"d_{i}"] - iv.mpf([-dtb[i], dtb[i]]))
                top = max(abs(mpf(tau.a)), abs(mpf(tau.b)))
                if not (top < mpf("inf")):
                    return [math.inf] * 3, {"reason": "enclosure not finite", "t": row["t"]}
                if top > sup[i]:
                    sup[i], worst_t[i] = top, row["t"]
    return [math.nextafter(float(s), math.inf) for s in sup], {"t_box_of_max": worst_t}


def saturation_region(
    case: Any, choice: Any, tau_max: np.ndarray, *, certified: bool, beta1: float, c: float,
    P: np.ndarray, axes_detail: Any, horizon_k: Horizon, horizon_d: Horizon, observer: bool,
    progress: Any = None, settings: SaturationSettings | None = None,
) -> tuple[dict[str, Any], PartVerdict]:  # fmt: skip
    """The largest certified ``c*`` for ``tau_max`` and the case's initial state against it."""

    settings = settings or SaturationSettings()
    tau_max = np.asarray(tau_max, float)
    covers = (f"|tau_i(t)| <= tau_max_i = {tau_max.tolist()} for every t >= 0 along every "
              f"solution of the {choice.id} loop with V2(0) <= c_star (then the actuator never "
              "saturates and (32) holds)")  # fmt: skip
    out: dict[str, Any] = {"tau_max": tau_max.tolist(), "settings": settings.as_dict()}
    if not certified:
        return out | {"c_star": None}, PartVerdict("inconclusive", covers,
                                                   "(32) is not certified")
    hz = horizon_of_law(case)
    out["horizon"] = hz.as_dict()
    table = _time_table(case, choice.method.use_hbar, hz, settings.time_boxes)
    init = initial_V2(case, choice.method, observer, P)
    out["V2_initial"] = init["V2"]
    out["initial_state"] = init
    lo = c * (1 + 1e-6)
    s_lo, where = tau_enclosure(case, choice, lo, P, table, settings)
    out["tau_sup_at_ultimate_level"] = s_lo
    if not np.all(np.asarray(s_lo) <= tau_max):
        i = int(np.argmax(np.asarray(s_lo) / tau_max))
        out.update(c_star=None, initial_inside=False)
        out["tau_max_min_for_initial"] = _min_along_ray(case, choice, max(init["V2"], lo), P,
                                                        table, settings, tau_max)
        reason = (f"no region: on the ultimate set {{V2 <= c = {c:.4g}}} the law's enclosure "
                  f"gives |tau_{i}| <= {s_lo[i]:.4g}, not within tau_max_{i} = {tau_max[i]:.4g}"
                  + (f" ({where['reason']})" if "reason" in where else
                     " (tau_max below what the law needs near the reference)"))  # fmt: skip
        out["where"] = where
        return out, PartVerdict("inconclusive", covers, reason)
    # bisection on log L between c and the largest level whose enclosure is finite
    a = math.log(lo)
    b = a + math.log(1e6)
    for _ in range(settings.bisection_steps):
        mid = (a + b) / 2
        s, _w = tau_enclosure(case, choice, math.exp(mid), P, table, settings)
        if progress is not None:
            progress(f"saturation: level {math.exp(mid):.4g}, max |tau| {max(s):.4g}")
        if np.all(np.asarray(s) <= tau_max):
            a = mid
        else:
            b = mid
    c_star = math.exp(a)
    s_star, where = tau_enclosure(case, choice, c_star, P, table, settings)
    out.update(c_star=c_star, tau_sup_on_region=s_star, where=where, region_kind="V2",
               initial_inside=bool(init["V2"] <= c_star))  # fmt: skip
    out["tau_max_min_for_initial"] = _min_along_ray(case, choice, max(init["V2"], lo), P, table,
                                                    settings, tau_max)  # fmt: skip
    return out, PartVerdict("certified", covers + f"; c_star = {c_star:.6g} > c = {c:.6g}")


def _min_along_ray(
    case: Any, choice: Any, level: float, P: np.ndarray, table: Any,
    settings: SaturationSettings, tau_max: np.ndarray,
) -> list[float] | None:  # fmt: skip
    """Smallest ``s tau_max`` (``s > 0``) whose certified region contains ``{V2 <= level}``."""
    sup, _ = tau_enclosure(case, choice, level, P, table, settings)
    if not all(math.isfinite(x) for x in sup):
        return None
    s = max(x / t for x, t in zip(sup, tau_max, strict=True))
    return [math.nextafter(float(s * t), math.inf) for t in tau_max]
