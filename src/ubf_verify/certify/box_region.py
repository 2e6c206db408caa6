"""A region certified under actuator limits, per axis: a box of barrier levels and one
quadratic level, proven forward invariant by a cascade (small-gain) argument.

One level ``{V2 <= L}`` lets every barrier term reach ``L``; where one axis's constraint is
much narrower than the others (the paper's heading, ``k_psi`` 0.15-0.35 rad against 0.2-4.5 m),
its ``|E|`` then reaches 1 at any ``L`` the other axes need, and ``Upsilon`` and ``tau`` are
unbounded there. This module certifies a set with a level per axis instead,

    S = { V_i(z1_i, k_i(t)) <= a_i  (i = x, y, psi),
          W = z2^T Q z2 / 2 + d_tilde^T P d_tilde / 2 <= 1 }

with ``Q`` and ``P`` free weights, and proves that no solution leaves it (Nagumo: on each face
the derivative of the active function is negative):

- **barrier faces** ``V_i = a_i``: along the loop (spec section 9, :mod:`.barrier_part`)
  ``V_i_dot = B_i + Upsilon_i (R z2)_i`` with ``B_i <= -q_i |Upsilon_i| |z1_i|``, where
  ``q_i = H1_i`` for ``n`` derived (the bracket is 0, ``Hbar1 >= 0``) and, for ``n = 0``,
  ``q_i = inf_t min(a + b, a + b - p b / r)`` (``E f' >= r f``, ``b = k_dot / k``: the
  certified ``q(t)`` of :mod:`.barrier_part` divided by ``r``, or ``a + b``). On ``S``,
  ``|(R z2)_i| <= zeta_i`` (the heading free, so for x and y the norm of ``(z2_u, z2_v)``),
  which ``Q >= 2 Pi^T Pi / zeta^2`` makes true on ``W <= 1``. The face ``V_i = a_i`` lies at
  ``|z1_i| > rho_i`` where ``V(rho_i, k) < a_i`` for every ``k`` of the axis's range
  (interval arithmetic), so ``V_i_dot <= -|Upsilon_i| (q_i |z1_i| - zeta_i) < 0`` there when
  ``zeta_i <= q_i rho_i``.
- **quadratic face** ``W = 1``: with ``u = R^T Upsilon`` (``u_1^2 + u_2^2 <= Ups_x^2 + Ups_y^2``,
  ``|u_3| <= Ups_psi``, the largest ``|Upsilon_i|`` on ``V_i <= a_i``, by interval arithmetic
  over the period of the signals),

      W_dot = z2^T Q M^-1 (-H2 z2 + d_tilde - u) + d_tilde^T P (d_dot - kappa1 M^-1 d_tilde)

  (without the observer ``d_tilde = d`` is an input in the box of Assumption 1 and
  ``W = z2^T Q z2 / 2``). An S-procedure LMI over the boxes of ``u`` and ``d_dot`` gives
  ``W_dot <= -beta W + gamma``; ``gamma < beta`` makes ``W_dot < 0`` on ``W = 1``.

The semidefinite program (cvxpy, Clarabel) finds ``Q``, ``P`` and the multipliers for each
``beta`` of a one-dimensional search; the rounded point is then checked in exact rational
arithmetic (an ``LDL^T`` with every pivot > 0 of ``-L``, of ``Q - 2 Pi^T Pi / zeta^2``, of
``Q - 2 e3 e3^T / zeta_psi^2`` and of ``P``, and ``gamma < beta`` exactly). The levels come
from one parameter ``s`` in (0, 1): ``a_i`` is the barrier level at ``|z1_i| = s w_i`` and
the smallest ``k_i``, with one scale ``w`` for x and y (the smaller of their smallest bounds:
``R(psi)`` mixes the two) and the heading's smallest bound for psi (:func:`axis_scales`).
The law's ``tau`` is then enclosed on ``S`` (:func:`.saturation.tau_enclosure` with the box's
levels); the certified region is the largest ``s`` found whose box is invariant and within
``tau_max``.
Every initial state in ``S`` keeps ``|tau_i| <= tau_max_i`` for all ``t >= 0``, so the
saturated loop is the unsaturated one, and with it (32) and the constraint hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from mpmath import iv, mpf

from ..interval import workprec
from .bounds import _V_interval, invert_barrier, k_range, rotated_z2_bound, z1_bound
from .horizon import Horizon
from .initial import initial_parts
from .saturation import (
    SaturationSettings,
    _time_table,
    axis_E_boxes,
    horizon_of_law,
    k_power,
    law_functions,
    tau_enclosure,
)
from .sprocedure import _F, _inverse, _ldl_min_pivot, _solve_sdp, search_beta

__all__ = [
    "BoxSettings",
    "box_region",
    "cascade_bound",
    "dtilde_box",
    "face_radius",
    "level_at_radius",
    "rate_floor",
]

_PI = np.array([[1.0, 0, 0], [0, 1.0, 0]])


@dataclass(frozen=True)
class BoxSettings:
    """Settings of the per-axis region, recorded with the result.

    Attributes
    ----------
    s_grid : tuple of float
        The levels ``s`` (radius ``s w_i`` of :func:`axis_scales`) tried in turn [-].
    refine_steps : int
        Bisection steps on ``s`` past the last certified grid point.
    beta_points, beta_grid : int
        Evaluations of the search over ``beta`` per level, and the grid it starts from.
    margin : float
        Strict margins of every LMI (``L <= -margin I``, ``Q - ... >= margin I``) [-].
    gamma_margin : float
        ``gamma <= (1 - gamma_margin) beta`` in the program [-].
    k_boxes : int
        Boxes of the range of ``k`` in :func:`level_at_radius` and the bound of ``Upsilon``.
    E_pieces : int
        Pieces of ``[0, E_max]`` in the bound of ``Upsilon``.
    solver : str
        cvxpy solver.
    """

    s_grid: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
    refine_steps: int = 4
    beta_points: int = 22
    beta_grid: int = 16
    margin: float = 1e-7
    gamma_margin: float = 1e-4
    k_boxes: int = 48
    E_pieces: int = 8
    solver: str = "CLARABEL"

    def as_dict(self) -> dict[str, Any]:
        return {"s_grid": list(self.s_grid), "refine_steps": self.refine_steps,
                "beta_points": self.beta_points, "beta_grid": self.beta_grid,
                "margin": self.margin,
                "gamma_margin": self.gamma_margin, "k_boxes": self.k_boxes,
                "E_pieces": self.E_pieces,
                "solver": self.solver}  # fmt: skip


# --------------------------------------------------------------------------- barrier faces


def level_at_radius(defn: Any, rho: float, k_sig: Any, side: int, horizon: Horizon,
                    boxes: int = 24) -> float:  # fmt: skip
    """Upper bound of ``sup_t V(side rho, k(t))`` (``inf`` if ``rho`` reaches the constraint)."""
    if k_sig.is_infinite:
        c0 = defn.V_inf_coeff
        return math.nextafter(c0 * rho * rho * (1 + 1e-12), math.inf) if c0 else math.inf
    k_lo, k_hi = k_range(k_sig.expr, horizon)
    if rho * (1 + 1e-9) >= k_lo:
        return math.inf
    top = mpf(0)
    width = (k_hi - k_lo) / boxes
    with workprec(96):
        for j in range(boxes):
            ka = k_lo + j * width
            kb = k_hi if j == boxes - 1 else ka + width
            try:
                v = _V_interval(defn, side * rho, ka, kb)
            except (ValueError, ZeroDivisionError, OverflowError, TypeError):
                return math.inf
            top = max(top, mpf(v.b))
    out = float(top)
    return math.nextafter(out, math.inf) if math.isfinite(out) else math.inf


def face_radius(defn: Any, a: float, k_sig: Any, side: int, horizon: Horizon,
                boxes: int = 24) -> float:  # fmt: skip
    """A certified ``rho`` with ``V(side rho, k) < a`` for every ``k`` of the range.

    On the face ``V_i = a`` then ``|z1_i| > rho`` (``V`` increasing in ``|z|``). 0.0 when none
    is found.
    """
    if k_sig.is_infinite:
        c0 = defn.V_inf_coeff
        cand = math.sqrt(a / c0) * (1 - 1e-9) if c0 else 0.0
    else:
        k_lo, k_hi = k_range(k_sig.expr, horizon)
        grid = np.linspace(k_lo, k_hi, 33)
        cand = min(float(k) * invert_barrier(defn, a, float(k), side) for k in grid)
        cand *= 1 - 1e-6
    for _ in range(24):
        if cand <= 0:
            return 0.0
        if level_at_radius(defn, cand, k_sig, side, horizon, boxes) < a:
            return cand
        cand *= 0.97
    return 0.0


def rate_floor(axis: Any, H1: float, derive_n: bool) -> float:
    """``q_i``: ``B_i <= -q_i |Upsilon_i| |z1_i|`` on the axis for every ``t`` (0 if none).

    From the axis's certificate of :mod:`.barrier_part`: ``H1`` for ``n`` derived; for
    ``n = 0`` the smaller of ``inf (a + b)`` and ``inf q / r`` over both sides.
    """
    if axis.status != "certified":
        return 0.0
    if axis.evidence.get("unbounded_axis") or derive_n:
        return float(H1)
    out = math.inf
    for side in axis.rate.values():
        if side.get("unbounded_side"):
            continue
        tp = side.get("time_part") or {}
        r = side.get("r")
        if not r or "inf_a_plus_b_lower" not in tp:
            return 0.0
        out = min(out, tp["inf_a_plus_b_lower"], tp["inf_q_lower"] / r)
    return max(0.0, math.nextafter(out, -math.inf)) if math.isfinite(out) else 0.0


def cascade_bound(case: Any, defn: Any, derive_n: bool, axes: list[Any], c: float,
                  M: np.ndarray, horizon: Horizon) -> dict[str, Any]:  # fmt: skip
    """A per-axis ultimate bound on ``|z1_i|`` from the certified level ``c`` of (32).

    ``V2(t) <= V2(0) e^{-beta1 t} + c`` and ``z2^T M z2 / 2 <= V2`` give, for every
    ``eps > 0`` and all large ``t``, ``|(R z2)_i| <= Z_i(c + eps)`` (:func:`rotated_z2_bound`).
    Then ``V_i_dot <= -|Upsilon_i| (q_i |z1_i| - Z_i)`` (:func:`rate_floor`) is negative
    wherever ``|z1_i| > rho_i = Z_i / q_i``, uniformly so on ``|z1_i| >= rho' > rho_i``, so
    ``V_i`` ends below ``A_i = sup_t V(rho', k_i(t))`` (on ``V_i = A_i``, ``|z1_i| >= rho'``)
    and ``limsup |z1_i| <= sup_t {|z| : V(z, k_i(t)) <= A_i}`` (:func:`.bounds.z1_bound`).
    ``rho'`` is ``rho_i`` widened by ``1e-6``, covering the ``eps``. Where ``rho'`` reaches the
    constraint the bound is the constraint (``inf`` here).
    """
    Z = rotated_z2_bound(c, M)
    out: dict[str, Any] = {"Z": Z, "rate_floor": [], "rho": [], "A": [], "bound": []}
    for i in range(3):
        q = rate_floor(axes[i], float(case.gains.H1[i]), derive_n)
        out["rate_floor"].append(q)
        if q <= 0:
            out["rho"].append(math.inf)
            out["A"].append(math.inf)
            out["bound"].append(math.inf)
            continue
        rho = Z[i] / q * (1 + 1e-6)
        out["rho"].append(rho)
        best = 0.0
        levels = []
        for side, sig in ((1, case.upper.components[i]), (-1, case.lower.components[i])):
            A = level_at_radius(defn, rho, sig, side, horizon)
            levels.append(A)
            if not math.isfinite(A):
                best = math.inf
                break
            best = max(best, z1_bound(defn, A, sig.expr, side, horizon)["bound"])
        out["A"].append(levels)
        out["bound"].append(best)
    out["argument"] = ("limsup |(R z2)_i| <= Z_i from (32) and z2'Mz2/2 <= V2; "
                       "V_i_dot <= -|Upsilon_i| (q_i |z1_i| - Z_i); A_i = sup_t V(Z_i/q_i, k_i(t))")
    return out


def axis_scales(case: Any, horizon: Horizon) -> list[float]:
    """``w_i``: the family's radii are ``rho_i = s w_i`` [m, m, rad].

    x and y share one scale (``R(psi)`` mixes them), the smallest bound of the two; the
    heading its own smallest bound; 1 on an axis (or pair) without bounds.
    """
    k_min = []
    for i in range(3):
        ks = [k_range(sig.expr, horizon)[0] for sig in (case.upper.components[i],
                                                    case.lower.components[i])
              if not sig.is_infinite]  # fmt: skip
        k_min.append(min(ks) if ks else math.inf)
    xy = min(k_min[0], k_min[1])
    xy = 1.0 if not math.isfinite(xy) else xy
    psi = 1.0 if not math.isfinite(k_min[2]) else k_min[2]
    return [xy, xy, psi]


def levels_for(defn: Any, s: float, case: Any, horizon: Horizon) -> list[float]:
    """``a_i(s)``: the barrier level at ``|z1_i| = s w_i`` and the smallest ``k_i`` (both sides).

    So the face ``V_i = a_i`` lies at ``|z1_i| >= s w_i`` wherever ``V`` decreases in ``k``
    (the certified face radius of :func:`face_radius` is what the proof uses).
    """
    w = axis_scales(case, horizon)
    out = []
    for i in range(3):
        rho = s * w[i]
        vals = []
        for side, sig in ((1, case.upper.components[i]), (-1, case.lower.components[i])):
            if sig.is_infinite:
                vals.append(defn.V_inf_coeff * rho * rho if defn.V_inf_coeff else math.inf)
                continue
            k_lo, _ = k_range(sig.expr, horizon)
            vals.append(float(defn.mp_V(mpf(side * rho / k_lo), mpf(k_lo))) if rho < k_lo
                        else math.inf)  # fmt: skip
        out.append(min(vals))
    return out


# --------------------------------------------------------------------------- quadratic faces


def _z2_blocks(Mi: Any, H2: Any, beta: Any, Q: Any, lam_w: Any, lam_u: Any,
               ops: tuple[Any, Any, Any, Any, Any]) -> list[list[Any]]:  # fmt: skip
    """Blocks of ``L`` with ``x^T L x = W_z_dot + beta W_z - lambda-terms`` (``x = (z2, w, u)``).

    ``W_z = z2^T Q z2 / 2`` and ``M z2_dot = -H2 z2 + w - u``, with ``w = d_tilde`` in its
    certified box (observer) or ``w = d`` in the box of Assumption 1 (no observer), each
    component with its multiplier. ``ops`` is ``(half, diag, zeros, matmul, transpose)``:
    one definition for cvxpy and for exact fractions.
    """
    half, diag, zeros, mat, T = ops
    QMi = mat(Q, Mi)
    A = mat(QMi, H2)
    zz = (A + T(A)) * (-half) + Q * (beta * half)
    Lu = diag([lam_u[0], lam_u[0], lam_u[1]])
    return [[zz, QMi * half, QMi * (-half)],
            [T(QMi) * half, -diag(lam_w), zeros],
            [T(QMi) * (-half), zeros, -Lu]]  # fmt: skip


def _z2_gamma(lam_w: Any, lam_u: Any, w_box: Any, ups: Any) -> Any:
    return (sum(lam_w[i] * w_box[i] ** 2 for i in range(3))
            + lam_u[0] * (ups[0] ** 2 + ups[1] ** 2) + lam_u[1] * ups[2] ** 2)  # fmt: skip


def dtilde_box(M: Any, kappa1: float, box: Any, widen: float = 1e-3,
               initial: Any = None) -> dict[str, Any]:  # fmt: skip
    """A certified invariant box ``|d_tilde_i| <= delta_i`` of (30) under ``|d_dot_i| <= U_dot_i``.

    On the face ``d_tilde_i = +-delta_i`` (the others in the box) ``+-d_tilde_i_dot <=
    U_dot_i - kappa1 ((M^-1)_ii delta_i - sum_j!=i |(M^-1)_ij| delta_j)``, negative when the
    bracket exceeds ``U_dot_i / kappa1``: ``delta`` solves that with equality, widened by
    ``widen`` (and scaled up to hold ``initial``, which keeps every face negative), and is
    checked in exact arithmetic.
    """
    M = np.asarray(M, float)
    Mi = np.linalg.inv(M)
    A = -np.abs(Mi)
    np.fill_diagonal(A, np.diag(Mi))
    U = np.asarray(box, float)
    with np.errstate(all="ignore"):
        delta = np.linalg.solve(A, U / kappa1) * (1 + widen)
    if not np.all(np.isfinite(delta)) or np.any(delta <= 0):
        return {"status": "inconclusive", "reason": "M^-1 is not diagonally dominant enough "
                "for a box of d_tilde"}  # fmt: skip
    if initial is not None:
        delta = delta * max(1.0, float(np.max(np.abs(np.asarray(initial, float)) / delta)))
    delta = np.nextafter(delta, np.inf)
    Miq = _inverse(_q(M).rows)
    k1 = _F(kappa1)
    dq = [_F(x) for x in delta]
    faces = []
    for i in range(3):
        br = Miq[i][i] * dq[i] - sum(abs(Miq[i][j]) * dq[j] for j in range(3) if j != i)
        faces.append(k1 * br > _F(U[i]))
    checks = {"every_face_inward": all(faces)}
    if initial is not None:
        checks["initial_inside"] = all(abs(_F(x)) <= d for x, d in zip(initial, dq, strict=True))
    ok = all(checks.values())
    return {"status": "certified" if ok else "inconclusive", "delta": delta.tolist(),
            "checks": checks, "reason": "" if ok else "exact check failed"}


class _FMat:
    """A small exact matrix (lists of :class:`~fractions.Fraction`) for the block builders."""

    def __init__(self, rows: list[list[Fraction]]) -> None:
        self.rows = rows

    def __add__(self, other: _FMat) -> _FMat:
        return _FMat([[a + b for a, b in zip(r, s, strict=True)]
                      for r, s in zip(self.rows, other.rows, strict=True)])  # fmt: skip

    def __mul__(self, k: Fraction) -> _FMat:
        return _FMat([[a * k for a in r] for r in self.rows])

    def __neg__(self) -> _FMat:
        return self * Fraction(-1)


def _fmat(A: _FMat, B: _FMat) -> _FMat:
    return _FMat([[sum((A.rows[i][k] * B.rows[k][j] for k in range(len(B.rows))), Fraction(0))
                   for j in range(len(B.rows[0]))] for i in range(len(A.rows))])  # fmt: skip


def _fT(A: _FMat) -> _FMat:
    return _FMat([list(r) for r in zip(*A.rows, strict=True)])


def _fdiag(v: list[Any]) -> _FMat:
    return _FMat([[v[i] if i == j else Fraction(0) for j in range(len(v))]
                  for i in range(len(v))])  # fmt: skip


def _q(A: Any) -> _FMat:
    A = np.asarray(A, float)
    return _FMat([[(_F(A[i, j]) + _F(A[j, i])) / 2 for j in range(A.shape[1])]
                  for i in range(A.shape[0])])  # fmt: skip


_EXACT_OPS = (Fraction(1, 2), _fdiag, _FMat([[Fraction(0)] * 3 for _ in range(3)]), _fmat, _fT)


def _cvx_ops() -> tuple[Any, Any, Any, Any, Any]:
    import cvxpy as cp

    def diag(v: Any) -> Any:
        return cp.diag(v if isinstance(v, cp.Expression) else cp.hstack(v))

    return (0.5, diag, np.zeros((3, 3)), lambda A, B: A @ B, lambda A: A.T)


def _negdef(blocks: list[list[_FMat]], margin: Fraction) -> bool:
    """``-L - margin I > 0`` by exact ``LDL^T``."""
    rows: list[list[Fraction]] = []
    for brow in blocks:
        for r in range(len(brow[0].rows)):
            rows.append([-x for b in brow for x in b.rows[r]])
    n = len(rows)
    return _ldl_min_pivot([[rows[i][j] - (margin if i == j else 0) for j in range(n)]
                           for i in range(n)]) is not None  # fmt: skip


def _above(A: _FMat, R: np.ndarray) -> bool:
    """``A - R > 0`` exactly (``R`` a float matrix taken as exact binary fractions)."""
    Rq = _q(R)
    D = [[a - r for a, r in zip(ra, rr, strict=True)]
         for ra, rr in zip(A.rows, Rq.rows, strict=True)]  # fmt: skip
    return _ldl_min_pivot(D) is not None


def _quad(x: Any, A: _FMat) -> Fraction:
    v = [_F(t) for t in x]
    return sum((v[i] * A.rows[i][j] * v[j] for i in range(3) for j in range(3)), Fraction(0)) / 2


def _face_matrices(zeta: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """``2 Pi^T Pi / zeta_xy^2`` and ``2 e3 e3^T / zeta_psi^2``, rounded up."""
    up = 1 + 1e-12
    Fxy = np.diag([2.0 / zeta[0] ** 2 * up, 2.0 / zeta[0] ** 2 * up, 0.0])
    Fpsi = np.diag([0.0, 0.0, 2.0 / zeta[1] ** 2 * up])
    return Fxy, Fpsi


def _z2_set(M: Any, H2: Any, w_box: Any, ups: Any, zeta: tuple[float, float], beta: float,
            settings: BoxSettings, z20: Any = None) -> dict[str, Any]:  # fmt: skip
    """``Q`` with ``W_z_dot < 0`` on ``W_z = 1`` and ``|(R z2)_i| <= zeta_i`` on ``W_z <= 1``."""
    import cvxpy as cp

    M = np.asarray(M, float)
    Mi = np.linalg.inv(M)
    H2m = np.diag(np.asarray(H2, float))
    Q = cp.Variable((3, 3), symmetric=True)
    lam_w = cp.Variable(3, nonneg=True)
    lam_u = cp.Variable(2, nonneg=True)
    L = cp.bmat(_z2_blocks(Mi, H2m, beta, Q, lam_w, lam_u, _cvx_ops()))
    Fxy, Fpsi = _face_matrices(zeta)
    m = settings.margin
    gamma = _z2_gamma(lam_w, lam_u, np.asarray(w_box, float), np.asarray(ups, float))
    cons = [(L + L.T) / 2 << -2 * m * np.eye(9), Q - Fxy >> m * np.eye(3),
            Q - Fpsi >> m * np.eye(3), gamma <= (1 - settings.gamma_margin) * beta]  # fmt: skip
    if z20 is not None:
        cons.append(cp.quad_form(np.asarray(z20, float), Q) / 2 <= 1 - settings.gamma_margin)
    prob = cp.Problem(cp.Minimize(gamma), cons)
    status = _solve_sdp(prob, settings.solver) or prob.status
    if Q.value is None or status not in ("optimal", "optimal_inaccurate"):
        return {"status": "infeasible", "beta": beta, "reason": f"z2 SDP {status}"}
    Qn = (Q.value + Q.value.T) / 2
    lw = np.maximum(lam_w.value, 0)
    lu = np.maximum(lam_u.value, 0)
    Qq = _q(Qn)
    lwq, luq = [_F(x) for x in lw], [_F(x) for x in lu]
    g_exact = _z2_gamma(lwq, luq, [_F(x) for x in w_box], [_F(x) for x in ups])
    blocks = _z2_blocks(_FMat(_inverse(_q(M).rows)), _fdiag([_F(x) for x in H2]), _F(beta), Qq,
                        lwq, luq, _EXACT_OPS)  # fmt: skip
    checks = {"minus_L_positive": _negdef(blocks, _F(m)), "Q_covers_xy_face": _above(Qq, Fxy),
              "Q_covers_psi_face": _above(Qq, Fpsi), "gamma_below_beta": g_exact < _F(beta)}
    if z20 is not None:
        checks["initial_inside"] = _quad(z20, Qq) <= 1
    ok = all(checks.values())
    gamma_up = math.nextafter(float(g_exact), math.inf)
    return {"status": "certified" if ok else "inconclusive", "beta": beta, "Q": Qn,
            "gamma": gamma_up, "ratio": gamma_up / beta, "lambda_w": lw, "lambda_u": lu,
            "checks": checks, "reason": "" if ok else "exact check failed: "
            + ", ".join(k for k, v in checks.items() if not v)}  # fmt: skip


def _best(trace: list[dict[str, Any]], key: str) -> dict[str, Any]:
    ok = [r for r in trace if r["status"] == "certified"]
    summary = [{"beta": r["beta"], "status": r["status"], key: r.get(key)} for r in trace]
    if not ok:
        last = trace[-1] if trace else {"reason": "no program solved"}
        return {"status": "infeasible", "reason": last.get("reason", ""), "trace": summary}
    best = min(ok, key=lambda r: r[key])
    return {**best, "trace": summary}


def z2_set(M: Any, H2: Any, w_box: Any, ups: Any, zeta: tuple[float, float],
           settings: BoxSettings, z20: Any = None) -> dict[str, Any]:  # fmt: skip
    """The certified ``Q`` of smallest ``gamma / beta`` over a search of ``beta``."""
    trace: list[dict[str, Any]] = []

    def run(beta: float) -> tuple[str, float]:
        r = _z2_set(M, H2, w_box, ups, zeta, beta, settings, z20)
        trace.append(r)
        return r["status"], r.get("ratio", math.inf) if r["status"] == "certified" else math.inf

    beta_max = 4.0 * float(np.max(H2)) / float(np.min(np.linalg.eigvalsh(np.asarray(M, float))))
    search_beta(run, beta_max, settings.beta_points, floor=1e-3, grid=settings.beta_grid)
    return _best(trace, "ratio")


# --------------------------------------------------------------------------- the region


def _upsilon_sup(case: Any, choice: Any, a: list[float], horizon: Horizon, settings: BoxSettings,
                 precision: int = 53) -> list[float]:  # fmt: skip
    """Largest ``|Upsilon_i|`` on ``{V_i <= a_i}`` over the range of ``k_i`` (both sides).

    ``Upsilon = k^(p-1) f'(E)`` is enclosed on boxes of ``k`` (``k_boxes`` over the certified
    range of ``k_i(t)``) times pieces of ``[0, E_max(k)]``; ``inf`` where ``|E|`` reaches 1.
    """
    defn = choice.method.barrier.definition
    F = law_functions(defn)
    out = []
    with workprec(precision):
        for i in range(3):
            top = mpf(0)
            for side, sig in ((1, case.upper.components[i]), (-1, case.lower.components[i])):
                if sig.is_infinite:
                    c0, v0 = defn.Upsilon_inf_coeff, defn.V_inf_coeff
                    if not c0 or not v0:
                        return [math.inf] * 3
                    top = max(top, mpf(abs(c0)) * mpf(math.sqrt(a[i] / v0)) * (1 + 1e-12))
                    continue
                k_lo, k_hi = k_range(sig.expr, horizon)
                width = (k_hi - k_lo) / settings.k_boxes
                for j in range(settings.k_boxes):
                    ka = k_lo + j * width
                    kb = k_hi if j == settings.k_boxes - 1 else ka + width
                    k = iv.mpf([ka, kb])
                    boxes = axis_E_boxes(defn, a[i], k, side, settings.E_pieces)
                    if boxes is None:
                        return [math.inf] * 3
                    for Eb in boxes:
                        U = k_power(k, defn.p - 1) * F["fp"](Eb)
                        top = max(top, abs(mpf(U.a)), abs(mpf(U.b)))
            out.append(math.nextafter(float(top), math.inf))
    return out


def invariant_box(case: Any, choice: Any, s: float, *, axes: list[Any], horizon_k: Horizon,
                  w_box: Any, settings: BoxSettings,
                  z20: Any = None) -> dict[str, Any]:  # fmt: skip
    """Whether the box ``S(s)`` is certified forward invariant (module notes), and its data."""
    m = choice.method
    defn = m.barrier.definition
    g = case.gains
    a = levels_for(defn, s, case, horizon_k)
    out: dict[str, Any] = {"s": s, "a": a}
    if not all(math.isfinite(x) and x > 0 for x in a):
        return out | {"status": "inconclusive", "reason": "no finite barrier level"}
    q = [rate_floor(axes[i], float(g.H1[i]), m.barrier.derive_n) for i in range(3)]
    rho = []
    for i in range(3):
        rr = []
        for side, sig in ((1, case.upper.components[i]), (-1, case.lower.components[i])):
            rr.append(face_radius(defn, a[i], sig, side, horizon_k, settings.k_boxes))
        rho.append(min(rr))
    out.update(rate_floor=q, face_radius=rho)
    zeta_i = [q[i] * rho[i] * (1 - 1e-9) for i in range(3)]
    if min(zeta_i) <= 0:
        i = int(np.argmin(zeta_i))
        return out | {"status": "inconclusive",
                      "reason": f"axis {i}: no positive rate floor or face radius "
                                f"(q = {q[i]:.4g}, rho = {rho[i]:.4g})"}  # fmt: skip
    zeta = (min(zeta_i[0], zeta_i[1]), zeta_i[2])
    ups = _upsilon_sup(case, choice, a, horizon_k, settings)
    out.update(zeta=list(zeta), upsilon_sup=ups)
    if not all(math.isfinite(u) for u in ups):
        return out | {"status": "inconclusive", "reason": "Upsilon not bounded on the box"}
    quad = z2_set(case.vessel.M, g.H2, w_box, ups, zeta, settings, z20)
    out["z2_set"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                     for k, v in quad.items()}  # fmt: skip
    if quad["status"] != "certified":
        return out | {"status": "inconclusive",
                      "reason": "no certified W_z = z2^T Q z2/2 with W_z_dot < 0 on W_z = 1 "
                                "and |(R z2)_i| <= zeta_i = "
                                f"{[float(f'{z:.4g}') for z in zeta]} on W_z <= 1: "
                                f"{quad.get('reason', '')}"}  # fmt: skip
    return out | {"status": "certified", "Q": quad["Q"], "beta": quad["beta"],
                  "gamma": quad["gamma"]}  # fmt: skip


def W_z_of(Q: Any, z2: Any) -> float:
    """``W_z = z2^T Q z2 / 2`` of a certified box."""
    z2 = np.asarray(z2, float)
    return 0.5 * float(z2 @ np.asarray(Q, float) @ z2)


def box_region(case: Any, choice: Any, tau_max: np.ndarray, *, axes: list[Any],
               horizon_k: Horizon, box: Any, P32: np.ndarray, sat_settings: Any = None,
               settings: BoxSettings | None = None,
               progress: Any = None) -> dict[str, Any]:  # fmt: skip
    """The largest certified box of the family within ``tau_max`` (module notes).

    Returns
    -------
    dict
        ``status`` (``certified`` or ``inconclusive``), ``reason``, ``region`` (``s``,
        ``a``, ``Q``, ``P``, ``beta``, ``gamma``, ``tau_sup``), ``c_star`` (the largest
        ``L`` with ``{V2 <= L}`` inside the box, ``V2`` with the (32) certificate's ``P``),
        ``initial`` (the case's start against the box), ``tried`` (every level tried).
    """
    settings = settings or BoxSettings()
    sat_settings = sat_settings or SaturationSettings()
    say = progress or (lambda _m: None)
    observer = bool(choice.observer)
    hz = horizon_of_law(case)
    table = _time_table(case, choice.method.use_hbar, hz, sat_settings.time_boxes)
    tried: list[dict[str, Any]] = []
    boxes: dict[float, dict[str, Any]] = {}
    out: dict[str, Any] = {"settings": settings.as_dict(), "horizon": hz.as_dict()}
    init = initial_parts(case, choice)
    w_boxes: dict[bool, dict[str, Any]] = {}

    def w_box_for(with_initial: bool) -> dict[str, Any]:
        """The box of ``w`` in the z2 equation: ``d_tilde``'s certified box, or ``d``'s."""
        if with_initial not in w_boxes:
            if not observer:
                w_boxes[with_initial] = {"status": "certified", "delta": list(box),
                                         "what": "d in the box of Assumption 1"}  # fmt: skip
            else:
                w_boxes[with_initial] = dtilde_box(
                    case.vessel.M, case.gains.kappa1, box,
                    initial=init["d_tilde"] if with_initial else None)  # fmt: skip
        return w_boxes[with_initial]

    def attempt(s: float, with_initial: bool = False) -> dict[str, Any]:
        wb = w_box_for(with_initial)
        if wb["status"] != "certified":
            r = {"s": s, "status": "inconclusive",
                 "reason": f"no certified invariant box of d_tilde: {wb.get('reason')}"}
        else:
            r = invariant_box(case, choice, s, axes=axes, horizon_k=horizon_k,
                              w_box=wb["delta"], settings=settings,
                              z20=init["z2"] if with_initial else None)  # fmt: skip
            r["d_tilde_box"] = wb["delta"] if observer else None
        if r["status"] == "certified":
            sup, where = tau_enclosure(case, choice, 1.0, None, table, sat_settings,
                                       barrier_levels=r["a"], Q=r["Q"],
                                       d_tilde_box=r["d_tilde_box"])  # fmt: skip
            r["tau_sup"] = sup
            r["within_tau_max"] = bool(np.all(np.asarray(sup) <= tau_max))
            if "reason" in where:
                r["tau_reason"] = where["reason"]
        say(f"box region: s = {s:.4g} {r['status']}"
            + (f", max |tau|/tau_max {max(np.asarray(r['tau_sup']) / tau_max):.3g}"
               if "tau_sup" in r else ""))  # fmt: skip
        tried.append({k: r.get(k) for k in ("s", "a", "status", "reason", "zeta", "upsilon_sup",
                                            "tau_sup", "within_tau_max")})  # fmt: skip
        if r["status"] == "certified":
            boxes[s] = r
        return r

    best = None
    fail_above = None
    for s in settings.s_grid:
        r = attempt(s)
        if r["status"] == "certified" and r["within_tau_max"]:
            best = r
        elif best is not None:
            fail_above = s
            break
    if best is not None and fail_above is not None:
        lo, hi = best["s"], fail_above
        for _ in range(settings.refine_steps):
            mid = (lo + hi) / 2
            r = attempt(mid)
            if r["status"] == "certified" and r["within_tau_max"]:
                best, lo = r, mid
            else:
                hi = mid
    out["tried"] = tried
    out["w_box"] = w_box_for(False)
    if best is None:
        cert = [t for t in tried if t["status"] == "certified"]
        if cert:
            t = min(cert, key=lambda t: max(np.asarray(t["tau_sup"]) / tau_max))
            i = int(np.argmax(np.asarray(t["tau_sup"]) / tau_max))
            ratio = max(np.asarray(t["tau_sup"]) / tau_max)
            out["tau_max_min_for_region"] = [math.nextafter(float(ratio * x), math.inf)
                                             for x in tau_max]  # fmt: skip
            out["smallest_invariant_box"] = t
            why = (f"every certified invariant box exceeds tau_max: the one needing least, "
                   f"s = {t['s']:.3g}, needs |tau_{i}| up to {t['tau_sup'][i]:.4g} > "
                   f"tau_max_{i} = {tau_max[i]:.4g} (a region is certified from "
                   f"{ratio:.4g} x tau_max)")  # fmt: skip
            full = boxes[t["s"]]
            sampled = tau_sampled_max(case, choice, full, full.get("d_tilde_box"))
            out["tau_sampled_max_on_that_box"] = sampled
            if np.any(np.asarray(sampled) > tau_max):
                j = int(np.argmax(np.asarray(sampled) / tau_max))
                out["limits_exceeded_by_a_state_of_that_box"] = {
                    "axis": j, "tau": sampled[j], "tau_max": float(tau_max[j])}
                why += (f"; a drawn state of that box already needs |tau_{j}| = "
                        f"{sampled[j]:.4g} > {tau_max[j]:.4g}, so no tighter enclosure would "
                        "certify it")  # fmt: skip
        else:
            why = "no box of the family is certified invariant: " + (tried[0].get("reason") or "")
        return out | {"status": "inconclusive", "reason": why, "region": None, "c_star": None,
                      "initial": {"V_i": init["V_i"], "inside": False}}  # fmt: skip
    best["tau_sampled_max"] = tau_sampled_max(case, choice, best, best.get("d_tilde_box"))
    region = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in best.items()
              if k in ("s", "a", "Q", "d_tilde_box", "beta", "gamma", "tau_sup",
                       "tau_sampled_max", "zeta", "upsilon_sup", "rate_floor",
                       "face_radius")}  # fmt: skip
    # the largest V2 level inside the box: V_i <= L <= a_i, W_z <= lam_max(M^-1 Q) L and
    # |d_tilde_i| <= sqrt(2 L (P^-1)_ii) <= delta_i (V2 with the (32) certificate's P)
    Q = np.asarray(best["Q"], float)
    M = np.asarray(case.vessel.M, float)
    lam = float(np.max(np.linalg.eigvals(np.linalg.solve(M, Q)).real))
    c_star = min(min(best["a"]), 1.0 / lam)
    if observer:
        Pi = np.diag(np.linalg.inv(np.asarray(P32, float)))
        c_star = min(c_star, min(d * d / (2 * p) for d, p in zip(best["d_tilde_box"], Pi,
                                                                 strict=True)))  # fmt: skip
    c_star *= 1 - 1e-9
    W0 = W_z_of(Q, init["z2"])
    inside = bool(all(v <= a for v, a in zip(init["V_i"], best["a"], strict=True)) and W0 <= 1
                  and (not observer or all(abs(x) <= d for x, d in zip(
                      init["d_tilde"], best["d_tilde_box"], strict=True))))  # fmt: skip
    initial = {"V_i": init["V_i"], "W_z": W0, "d_tilde": init["d_tilde"].tolist(),
               "inside": inside}
    # the case's own start: the smallest box of the family that holds it, if one is certified
    needed = None
    s_need = _s_holding(case, choice, init["V_i"], horizon_k)
    if s_need is None:
        initial["why_not"] = "no level s < 1 of the family holds the initial z1"
    else:
        r = attempt(s_need, with_initial=True)
        if r["status"] == "certified":
            ratio = max(np.asarray(r["tau_sup"]) / tau_max)
            needed = [math.nextafter(float(ratio * t), math.inf) for t in tau_max]
            initial["box_holding_it"] = {k: r.get(k) for k in ("s", "a", "tau_sup")}
        else:
            initial["why_not"] = (f"the box of level s = {s_need:.4g} (the smallest holding "
                                  f"z1(0)), widened to hold z2(0) and d_tilde(0), is not "
                                  f"certified invariant: "
                                  f"{r.get('reason', '')}")  # fmt: skip
    out.update(status="certified", reason="", region=region, c_star=c_star, initial=initial,
               tau_max_min_for_initial=needed)  # fmt: skip
    return out


def tau_sampled_max(case: Any, choice: Any, box: dict[str, Any], delta: Any, n: int = 800,
                    seed: int = 0) -> list[float]:  # fmt: skip
    """Largest ``|tau_i|`` of the law (28) at ``n`` drawn states of the box: a lower bound.

    Not a certificate: it shows how close the interval enclosure of ``tau`` is to the true
    ``sup``. States are drawn near the faces (``z1_i = +-rho_i u^0.3``, ``z2`` on
    ``W_z = 1``, ``d_tilde`` at the corners of its box) at drawn times of the horizon; the
    law is the numpy oracle :func:`~ubf_verify.control_law.control_terms`.
    """
    from ..control_law import control_terms

    m = choice.method
    g = case.gains
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(np.linalg.inv(np.asarray(box["Q"], float)))
    rho = np.asarray(box["face_radius"], float)
    delta = np.zeros(3) if delta is None else np.asarray(delta, float)
    t_end = case.t_final
    best = np.zeros(3)
    for _ in range(n):
        t = float(rng.uniform(0.0, t_end))
        ref, lo, up = case.reference.jet(t), case.lower.jet(t), case.upper.jet(t)
        z1 = rng.choice([-1.0, 1.0], 3) * rho * rng.uniform(0, 1, 3) ** 0.3
        u = rng.normal(size=3)
        z2 = math.sqrt(2.0) * L @ (u / np.linalg.norm(u))
        dt = rng.choice([-1.0, 1.0], 3) * delta
        eta = ref[0] + z1
        ct = control_terms(m, case.vessel, eta, np.zeros(3), np.zeros(3), ref, lo, up, g.H1,
                           g.H2, g.beta)  # fmt: skip
        d = case.disturbance_scale * case.disturbance.value(t)
        c2 = control_terms(m, case.vessel, eta, np.asarray(ct.alpha) + z2,
                           d - dt if choice.observer else np.zeros(3), ref, lo, up, g.H1, g.H2,
                           g.beta)  # fmt: skip
        tau = np.abs(np.asarray(c2.tau, float))
        if np.all(np.isfinite(tau)):
            best = np.maximum(best, tau)
    return best.tolist()


def _s_holding(case: Any, choice: Any, V0: list[float], horizon_k: Horizon) -> float | None:
    """Smallest ``s`` of the family whose levels hold the initial ``V_i(0)`` (bisection)."""
    defn = choice.method.barrier.definition
    if not all(math.isfinite(v) for v in V0):
        return None
    hi = 1 - 1e-6
    if not all(v <= a for v, a in zip(V0, levels_for(defn, hi, case, horizon_k), strict=True)):
        return None
    lo = 0.0
    for _ in range(30):
        mid = (lo + hi) / 2
        ok = all(v <= a for v, a in zip(V0, levels_for(defn, mid, case, horizon_k), strict=True))
        lo, hi = (lo, mid) if ok else (mid, hi)
    return hi

