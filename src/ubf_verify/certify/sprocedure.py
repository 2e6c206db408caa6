"""The quadratic part of Theorem 2's (32): an S-procedure LMI over the ``d_dot`` box.

After the cross term ``Upsilon^T R z2`` cancels (:mod:`.lyapunov`), the part of ``V2_dot`` that
does not depend on ``z1`` is, with the observer (Eqs. (28), (30); spec section 9),

    Q = - z2^T H2 z2 + z2^T d_tilde + d_tilde^T P d_dot - kappa1 d_tilde^T P M^-1 d_tilde

and, without it (``d_tilde = d`` is an input with ``|d_i| <= U_i``), ``Q = - z2^T H2 z2 +
z2^T d``. (32) for this part is

    Q + beta1 (z2^T M z2 / 2 + d_tilde^T P d_tilde / 2) - beta2 <= 0
        for every z2, d_tilde and every |d_dot_i| <= U_dot_i.

With multipliers ``lambda_i >= 0`` on ``U_dot_i^2 - d_dot_i^2 >= 0`` (S-procedure; lossless
enough here, and a sufficient condition in any case) it holds when ``beta2 = sum_i lambda_i
U_dot_i^2`` and the symmetric matrix ``L(beta1, P, lambda)`` of the quadratic form in
``(z2, d_tilde, d_dot)`` is negative semidefinite: an LMI in ``(P, lambda)`` for fixed
``beta1``. A semidefinite program (cvxpy, Clarabel) minimises ``beta2``; a one-dimensional
search over ``beta1`` minimises ``c = beta2 / beta1``.

The solver's answer is not the certificate. :func:`verify_exact` rebuilds ``-L`` in exact
rational arithmetic from the rounded ``P`` and ``lambda`` (``M``, ``H2``, ``kappa1`` and the
box as the exact binary fractions the case holds) and proves it positive definite by an exact
``LDL^T`` factorisation (every pivot ``> 0``). Only a verified point is reported.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "P_MODES",
    "QuadraticCertificate",
    "QuadraticProgram",
    "SdpSettings",
    "lmi_matrix",
    "optimise",
    "search_beta",
    "solve_fixed_beta1",
    "verify_exact",
]

#: Forms of the weight ``P`` of ``d_tilde^T P d_tilde / 2``: the paper's ``P = M``, a
#: diagonal ``P > 0`` or a full symmetric ``P > 0``.
P_MODES: tuple[str, ...] = ("paper", "diagonal", "full")


@dataclass(frozen=True)
class SdpSettings:
    """Settings of the semidefinite programs, recorded with every result.

    Attributes
    ----------
    solver : str
        cvxpy solver name (``"CLARABEL"``; ``"SCS"`` also works).
    margin : float
        The LMI is solved as ``L <= -margin I`` so the rounded point stays strictly
        feasible for the exact check [-].
    p_min : float
        ``P >= p_min I`` (keeps ``V2`` positive definite in ``d_tilde``) [-].
    lambda_pad : float
        Relative enlargement of the multipliers before the exact check [-].
    beta1_points : int
        Evaluations of the golden-section search over ``beta1``.
    beta1_floor : float
        Smallest ``beta1`` searched, as a fraction of the largest admissible one [-].
    """

    solver: str = "CLARABEL"
    margin: float = 1e-7
    p_min: float = 1e-6
    lambda_pad: float = 1e-7
    beta1_points: int = 28
    beta1_floor: float = 1e-4

    def as_dict(self) -> dict[str, Any]:
        return {"solver": self.solver, "margin": self.margin, "p_min": self.p_min,
                "lambda_pad": self.lambda_pad, "beta1_points": self.beta1_points,
                "beta1_floor": self.beta1_floor}  # fmt: skip


@dataclass
class QuadraticCertificate:
    """A verified point of the LMI family (or why none was found).

    Attributes
    ----------
    status : {"certified", "infeasible", "inconclusive"}
        ``certified``: ``-L`` proven positive definite in exact arithmetic.
    beta1, beta2 : float
        [1/s] and [-] (``beta2`` rounded up from its exact value).
    P : ndarray, shape (3, 3)
        The weight of ``d_tilde`` (zeros without the observer).
    lam : ndarray, shape (3,)
        S-procedure multipliers.
    min_pivot : float
        Smallest pivot of the exact ``LDL^T`` of ``-L`` (its positivity is the proof).
    reason : str
        Why not certified.
    """

    status: str
    beta1: float
    beta2: float = math.inf
    P: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))
    lam: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    min_pivot: float = 0.0
    reason: str = ""

    @property
    def c(self) -> float:
        """Ultimate level ``beta2 / beta1``."""
        return self.beta2 / self.beta1 if self.beta1 > 0 else math.inf


@dataclass(frozen=True, eq=False)
class QuadraticProgram:
    """The data of the LMI family of one design: all of ``L`` but ``beta1``, ``P``, ``lambda``.

    Attributes
    ----------
    M : ndarray, shape (3, 3)
        Inertia matrix [kg, kg m, kg m^2].
    H2 : ndarray, shape (3,)
        Diagonal of ``H2``.
    kappa1 : float
        Observer gain (ignored without the observer).
    box : ndarray, shape (3,)
        ``U_dot`` (with the observer) or ``U`` (without): ``|d_dot_i| <= box_i``.
    observer : bool
        Whether ``d_tilde`` of the observer is a variable of the quadratic form.
    p_mode : str
        Form of the weight ``P`` (see :data:`P_MODES`).
    """

    M: NDArray[np.float64]
    H2: NDArray[np.float64]
    kappa1: float
    box: NDArray[np.float64]
    observer: bool
    p_mode: str = "full"

    def __post_init__(self) -> None:
        object.__setattr__(self, "M", np.asarray(self.M, float))


def lmi_matrix(
    M: Any, H2: Any, kappa1: Any, beta1: Any, P: Any, lam: Any, observer: bool, lib: Any = np
) -> Any:
    """The matrix ``L`` of ``Q + beta1 (z2'Mz2 + d_tilde'P d_tilde)/2 - sum lambda_i d_dot_i^2``.

    Variables ``(z2, d_tilde, d_dot)`` (9) with the observer, ``(z2, d)`` (6) without.
    ``lib`` is :mod:`numpy` for numbers or :mod:`cvxpy` for an expression (``P``, ``lam``
    variables). ``M^-1`` enters as ``M_inv`` computed by the caller through ``M`` given as
    the pair ``(M, M_inv)``.
    """
    M_, M_inv = M
    H2m = np.diag(np.asarray(H2, float))
    I3 = np.eye(3)
    Lam = lib.diag(lam)
    if not observer:
        top = -H2m + beta1 * M_ / 2
        if lib is np:
            return np.block([[top, I3 / 2], [I3 / 2, -Lam]])
        return lib.bmat([[top, I3 / 2], [I3 / 2, -Lam]])
    Z = np.zeros((3, 3))
    PMi = P @ M_inv
    dd = -kappa1 * (PMi + PMi.T) / 2 + beta1 * P / 2
    if lib is np:
        return np.block([[-H2m + beta1 * M_ / 2, I3 / 2, Z], [I3 / 2, dd, P / 2],
                         [Z, P / 2, -Lam]])  # fmt: skip
    return lib.bmat([[-H2m + beta1 * M_ / 2, I3 / 2, Z], [I3 / 2, dd, P / 2],
                     [Z, P / 2, -Lam]])  # fmt: skip


def _solve_sdp(prob: Any, solver: str) -> str | None:
    """Solve the cvxpy problem ``prob`` in place; the solver error's text, or ``None``.

    cvxpy warns "Solution may be inaccurate" for an ``*_inaccurate`` status; callers handle
    that status and check any point they use in exact arithmetic, so the warning is not
    passed on to the user's output.
    """
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver)
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        return f"solver error: {exc}"
    return None


def solve_fixed_beta1(
    program: QuadraticProgram,
    beta1: float,
    *,
    settings: SdpSettings = SdpSettings(),
) -> QuadraticCertificate:
    """Minimise ``beta2 = sum lambda_i box_i^2`` subject to ``L <= -margin I`` for one ``beta1``.

    Parameters
    ----------
    program : QuadraticProgram
        ``M``, ``H2``, ``kappa1``, the box, the observer setting and the form of ``P``.
    beta1 : float
        Decay rate [1/s].
    settings : SdpSettings
        Solver and tolerances.

    Returns
    -------
    QuadraticCertificate
        Verified by :func:`verify_exact`.
    """
    import cvxpy as cp

    M, observer, p_mode = program.M, program.observer, program.p_mode
    M_inv = np.linalg.inv(M)
    lam = cp.Variable(3, nonneg=True)
    cons = []
    if not observer:
        P_val: Any = np.zeros((3, 3))
    elif p_mode == "paper":
        P_val = M
    elif p_mode == "diagonal":
        pd = cp.Variable(3)
        P_val = cp.diag(pd)
        cons.append(pd >= settings.p_min)
    else:
        P_val = cp.Variable((3, 3), symmetric=True)
        cons.append(P_val >> settings.p_min * np.eye(3))
    L = lmi_matrix((M, M_inv), program.H2, program.kappa1, beta1, P_val, lam, observer, lib=cp)
    n = 9 if observer else 6
    Ls = (L + L.T) / 2
    cons.append(Ls << -settings.margin * np.eye(n))
    box_sq = np.asarray(program.box, float) ** 2
    prob = cp.Problem(cp.Minimize(cp.sum(cp.multiply(lam, box_sq))), cons)
    error = _solve_sdp(prob, settings.solver)
    if error is not None:
        return QuadraticCertificate("inconclusive", beta1, reason=error)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return QuadraticCertificate("infeasible", beta1, reason=f"SDP {prob.status}")
    if lam.value is None:
        return QuadraticCertificate("inconclusive", beta1, reason=f"SDP status {prob.status}")
    if observer:
        P_num = np.asarray(P_val.value if hasattr(P_val, "value") and not isinstance(
            P_val, np.ndarray) else P_val, float)
        P_num = (P_num + P_num.T) / 2
    else:
        P_num = np.zeros((3, 3))
    lam_num = np.maximum(np.asarray(lam.value, float), 0.0)
    lam_num = lam_num * (1 + settings.lambda_pad) + settings.margin
    return verify_exact(program, beta1, P_num, lam_num)


def _F(x: float) -> Fraction:
    return Fraction(float(x))


def _inverse(A: list[list[Fraction]]) -> list[list[Fraction]]:
    n = len(A)
    aug = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(A)]
    for col in range(n):
        piv = next(r for r in range(col, n) if aug[r][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        p = aug[col][col]
        aug[col] = [x / p for x in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0:
                f = aug[r][col]
                aug[r] = [x - f * y for x, y in zip(aug[r], aug[col], strict=True)]
    return [row[n:] for row in aug]


def _ldl_min_pivot(A: list[list[Fraction]]) -> Fraction | None:
    """Smallest pivot of the exact ``LDL^T`` of the symmetric ``A``; ``None`` if one is ``<= 0``."""
    n = len(A)
    A = [row[:] for row in A]
    smallest = None
    for k in range(n):
        p = A[k][k]
        if p <= 0:
            return None
        smallest = p if smallest is None else min(smallest, p)
        for i in range(k + 1, n):
            f = A[i][k] / p
            if f:
                for j in range(k + 1, n):
                    A[i][j] -= f * A[k][j]
    return smallest


def verify_exact(
    program: QuadraticProgram,
    beta1: float,
    P: NDArray[np.float64],
    lam: NDArray[np.float64],
) -> QuadraticCertificate:
    """Prove ``-L(beta1, P, lambda) > 0`` in exact rational arithmetic.

    Every input is taken as the exact binary fraction of its double, ``M^-1`` is the exact
    inverse, ``P`` is symmetrised exactly. ``beta2 = sum lambda_i box_i^2`` is exact and
    reported rounded up. Also proves ``P > 0`` (with the observer) the same way.

    Parameters
    ----------
    program : QuadraticProgram
        The data of ``L`` (``P`` is not taken from its ``p_mode``).
    beta1 : float
        Decay rate [1/s].
    P : ndarray, shape (3, 3)
        Weight of ``d_tilde`` (ignored without the observer).
    lam : ndarray, shape (3,)
        S-procedure multipliers.
    """
    H2, kappa1, box, observer = program.H2, program.kappa1, program.box, program.observer
    Mq = [[_F(x) for x in row] for row in program.M]
    Miq = _inverse(Mq)
    H2q = [_F(x) for x in H2]
    b1 = _F(beta1)
    lamq = [_F(x) for x in lam]
    half = Fraction(1, 2)
    n = 9 if observer else 6
    L = [[Fraction(0)] * n for _ in range(n)]
    for i in range(3):
        for j in range(3):
            L[i][j] = b1 * Mq[i][j] / 2 - (H2q[i] if i == j else 0)
        L[i][3 + i] = L[3 + i][i] = half
    if observer:
        Pq = [[(_F(P[i][j]) + _F(P[j][i])) / 2 for j in range(3)] for i in range(3)]
        PMi = [[sum(Pq[i][k] * Miq[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        for i in range(3):
            for j in range(3):
                L[3 + i][3 + j] = -_F(kappa1) * (PMi[i][j] + PMi[j][i]) / 2 + b1 * Pq[i][j] / 2
                L[3 + i][6 + j] = L[6 + j][3 + i] = Pq[i][j] / 2
            L[6 + i][6 + i] = -lamq[i]
        if _ldl_min_pivot(Pq) is None:
            return QuadraticCertificate("inconclusive", beta1, reason="P not positive definite")
        P_out = np.array([[float(x) for x in row] for row in Pq])
    else:
        for i in range(3):
            L[3 + i][3 + i] = -lamq[i]
        P_out = np.zeros((3, 3))
    neg = [[-x for x in row] for row in L]
    pivot = _ldl_min_pivot(neg)
    beta2_q = sum((lq * _F(u) ** 2 for lq, u in zip(lamq, box, strict=True)), Fraction(0))
    beta2 = math.nextafter(float(beta2_q), math.inf)
    if pivot is None:
        return QuadraticCertificate("inconclusive", beta1, beta2, P_out, np.asarray(lam, float),
                                    reason="rounded SDP point not negative definite in exact "
                                           "arithmetic")  # fmt: skip
    return QuadraticCertificate("certified", beta1, beta2, P_out, np.asarray(lam, float),
                                min_pivot=float(pivot))  # fmt: skip


def optimise(
    program: QuadraticProgram,
    beta1_max: float,
    *,
    settings: SdpSettings = SdpSettings(),
) -> tuple[QuadraticCertificate, list[dict[str, float]]]:
    """Smallest certified ``c = beta2 / beta1`` over ``0 < beta1 <= beta1_max``.

    ``log c`` is searched by golden section in ``log beta1`` on
    ``[beta1_floor beta1_max, beta1_max]`` (the largest feasible ``beta1`` is found first by
    bisection, since ``L`` grows with ``beta1``).

    Parameters
    ----------
    program : QuadraticProgram
        The data of the LMI family.
    beta1_max : float
        Largest decay rate admitted [1/s].
    settings : SdpSettings
        Solver, tolerances and the search's points and floor.

    Returns
    -------
    best : QuadraticCertificate
        The best verified point (``infeasible`` if none exists on the range).
    trace : list of dict
        Every ``(beta1, c, status)`` evaluated, for the evidence.
    """
    trace: list[dict[str, float]] = []
    best: QuadraticCertificate | None = None
    results: list[QuadraticCertificate] = []

    def run(b1: float) -> tuple[str, float]:
        nonlocal best
        q = solve_fixed_beta1(program, b1, settings=settings)
        c = q.c if q.status == "certified" else math.inf
        trace.append({"beta1": b1, "c": c, "status": q.status})
        results.append(q)
        if q.status == "certified" and (best is None or q.c < best.c):
            best = q
        return q.status, c

    search_beta(run, beta1_max, settings.beta1_points, floor=settings.beta1_floor)
    if best is None:
        last = [q for q in results if q.status != "certified"]
        return (last[-1] if last else QuadraticCertificate("infeasible", beta1_max)), trace
    return best, trace


def search_beta(run: Any, beta_max: float, points: int, *, floor: float = 1e-4,
                grid: int | None = None) -> None:
    """Golden-section search of ``log beta`` on ``[floor beta_max, beta_max]`` for the least
    value of ``run(beta) -> (status, value)``.

    When ``beta_max`` is not ``certified``, the largest certified ``beta`` is found first by
    bisection in ``log beta`` (the programs grow harder with ``beta``); when ``floor
    beta_max`` is not certified either, ``grid`` points in ``log beta`` are tried and the
    search refines around the best. The caller keeps what ``run`` returns.
    """
    lo, hi = beta_max * floor, beta_max
    if run(hi)[0] != "certified":
        if run(lo)[0] != "certified":
            # feasible, if at all, strictly inside: scan a grid in log beta, then refine
            # between the neighbours of the best grid point
            betas = np.geomspace(lo, hi, (grid or max(points // 2, 3)) + 2)[1:-1]
            vals = [run(float(b)) for b in betas]
            ok = [j for j, v in enumerate(vals) if v[0] == "certified"]
            if not ok:
                return
            j = min(ok, key=lambda j: vals[j][1])
            lo = float(betas[j - 1]) if j > 0 else lo
            hi = float(betas[j + 1]) if j + 1 < len(betas) else hi
            points = max(points - len(betas), 6)
            _golden(run, lo, hi, points)
            return
        a, b = math.log(lo), math.log(hi)
        for _ in range(8):
            m = (a + b) / 2
            if run(math.exp(m))[0] == "certified":
                a = m
            else:
                b = m
        hi = math.exp(a)
    _golden(run, lo, hi, points)


def _golden(run: Any, lo: float, hi: float, points: int) -> None:
    """Golden-section search of the least ``run(beta)[1]`` on ``[lo, hi]`` in ``log beta``."""
    a, b = math.log(lo), math.log(hi)
    g = (math.sqrt(5) - 1) / 2
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = run(math.exp(x1))[1], run(math.exp(x2))[1]
    for _ in range(max(0, points - 4)):
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = run(math.exp(x1))[1]
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = run(math.exp(x2))[1]
