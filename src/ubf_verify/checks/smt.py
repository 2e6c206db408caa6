"""A second, independent proof method: the SMT solver z3 on the sign conditions of the claims.

The primary proofs of ``eq22`` and ``barrier`` are sympy manipulations and interval
bisections (:mod:`._symbolic`, :mod:`ubf_verify.sign_certificate`). This module asks z3
the same questions in nonlinear real arithmetic, so that a mistake in either method shows up
as a disagreement:

``eq22``, per sign region
    Is there a point of the set (22) is claimed on (``0 < sign z < k``, ``k, k_other > 0``, any
    rates, ``beta >= 0``, ``H1 > 0``, any ``w``; ``Hbar1 >= 0`` with ``Hbar1^2 k_l^2 k_u^2 =
    k_l_dot^2 k_u^2 + k_u_dot^2 k_l^2 + beta k_l^2 k_u^2`` where the law has it) with
    ``D = V_dot - rhs > 0``? ``D`` is the difference of :mod:`.eq22` along the method's loop
    (:mod:`ubf_verify.loop_symbolic`), written as one fraction ``N / Q``; z3 gets
    ``Q != 0 and N Q > 0`` (the denominators cleared).
``barrier``, per side of ``E``
    Is there ``0 < sign E < 1`` with ``f(E) <= 0`` (``V = k^p f(E)``)? Again ``N Q <= 0``,
    ``Q != 0``.

``unsat`` proves the claim on that set; ``sat`` gives a model, which is evaluated exactly
(rational coordinates, 50 digits) in the original expression: only a model that evaluates to
the wrong sign is a counterexample (``refuted``).

Transcendental functions are not part of z3's real arithmetic. Each ``log(a)``, ``exp(a)``,
``tan(a)``, ``sin(a)``, ``cos(a)`` is replaced by a fresh variable ``T`` with sound bounds
(``1 - 1/a <= log(a) <= a - 1`` for ``a > 0``; ``exp(a) >= 1 + a``; ``tan(a) >= a`` on
``[0, pi/2)`` and ``<= a`` on ``(-pi/2, 0]``; ``|sin(a)| <= |a|``, ``|sin|, |cos| <= 1``;
``pi`` enclosed by rationals). Every true point satisfies the relaxation, so ``unsat`` is still
a proof; a ``sat`` model of the relaxation need not be a point of the original claim, so it
counts only if the exact evaluation confirms it (else ``unknown``: the relaxation is too weak,
which the result says). An expression with other functions (``atan``, ``sqrt`` of a
non-polynomial, ...) is ``not decidable`` here, and the result says which function.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import sympy

__all__ = ["TIMEOUT_MS", "SmtResult", "barrier_condition", "contradicts", "eq22_condition"]

#: Time limit of one z3 query [ms].
TIMEOUT_MS: int = 10000
#: Rational enclosure of pi used in the relaxations.
PI_BOUNDS: tuple[sympy.Rational, sympy.Rational] = (sympy.Rational(314159265, 10**8),
                                                     sympy.Rational(314159266, 10**8))  # fmt: skip
#: Digits of the exact evaluation of a model.
CHECK_DIGITS: int = 50


@dataclass
class SmtResult:
    """Outcome of one z3 query.

    Attributes
    ----------
    status : str
        ``"proven"`` (z3: ``unsat``), ``"refuted"`` (a model confirmed by exact evaluation),
        ``"unknown"`` (timeout, or a model of the relaxation that the original does not
        confirm) or ``"not decidable"`` (a function z3 cannot take).
    statement : str
        What z3 was asked, in words.
    relaxed : list of str
        The transcendental atoms replaced by bounded variables.
    model : dict or None
        The model (as text) when z3 found one.
    value_at_model : str or None
        The original expression at the model (exact evaluation).
    reason : str
        Why the status is what it is.
    timeout_ms : int
        The time limit used.
    """

    status: str
    statement: str
    relaxed: list[str] = field(default_factory=list)
    model: dict[str, str] | None = None
    value_at_model: str | None = None
    reason: str = ""
    timeout_ms: int = TIMEOUT_MS

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the evidence of a result."""
        return {"method": "z3 (nonlinear real arithmetic), denominators cleared",
                "status": self.status, "statement": self.statement, "relaxed": self.relaxed,
                "model": self.model, "value_at_model": self.value_at_model,
                "reason": self.reason, "timeout_ms": self.timeout_ms}  # fmt: skip


class _NotDecidable(Exception):
    """A subexpression z3 cannot take."""


class _Translator:
    """sympy -> z3, with transcendental atoms relaxed to bounded variables."""

    def __init__(self) -> None:
        import z3

        self.z3 = z3
        self.vars: dict[sympy.Symbol, Any] = {}
        self.side: list[Any] = []
        self.relaxed: list[str] = []
        self._atoms: dict[sympy.Expr, Any] = {}
        self._pi: Any = None

    def var(self, s: sympy.Symbol) -> Any:
        if s not in self.vars:
            self.vars[s] = self.z3.Real(str(s))
        return self.vars[s]

    def pi(self) -> Any:
        if self._pi is None:
            self._pi = self.z3.Real("pi")
            lo, hi = PI_BOUNDS
            self.side += [self._pi > self.const(lo), self._pi < self.const(hi)]
        return self._pi

    def const(self, c: sympy.Rational) -> Any:
        return self.z3.RealVal(f"{c.p}/{c.q}") if c.q != 1 else self.z3.RealVal(str(c.p))

    def atom(self, e: sympy.Expr) -> Any:
        z3 = self.z3
        if e in self._atoms:
            return self._atoms[e]
        a = self(e.args[0])
        T = z3.Real(f"_t{len(self._atoms)}")
        self._atoms[e] = T
        self.relaxed.append(str(e))
        name = type(e).__name__
        if name == "log":
            self.side += [a > 0, a * T >= a - 1, T <= a - 1]
        elif name == "exp":
            self.side += [T > 0, T >= 1 + a]
        elif name == "tan":
            half = self.pi() / 2
            self.side += [z3.Implies(z3.And(a >= 0, a < half), T >= a),
                          z3.Implies(z3.And(a <= 0, a > -half), T <= a)]  # fmt: skip
        elif name == "sin":
            self.side += [T <= 1, T >= -1, z3.Implies(a >= 0, z3.And(T <= a, T >= -a)),
                          z3.Implies(a <= 0, z3.And(T >= a, T <= -a))]  # fmt: skip
        elif name == "cos":
            self.side += [T <= 1, T >= -1, T >= 1 - a * a / 2]
        else:
            raise _NotDecidable(name)
        return T

    def __call__(self, e: sympy.Expr) -> Any:
        if e.is_Symbol:
            return self.var(e)
        if e is sympy.pi:
            return self.pi()
        if e.is_Rational:
            return self.const(sympy.Rational(e))
        if e.is_Add:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out + self(a)
            return out
        if e.is_Mul:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out * self(a)
            return out
        if e.is_Pow:
            base, ex = e.args
            if ex.is_Integer:
                b = self(base)
                n = int(ex)
                out = b
                for _ in range(abs(n) - 1):
                    out = out * b
                if n < 0:
                    self.side.append(b != 0)
                    return 1 / out
                return out if n else self.z3.RealVal(1)
            if ex == sympy.Rational(1, 2):
                s = self.z3.Real(f"_sqrt{len(self._atoms)}")
                self._atoms[e] = s
                b = self(base)
                self.side += [s >= 0, s * s == b]
                return s
            raise _NotDecidable(f"power {ex}")
        if isinstance(e, sympy.Function):
            return self.atom(e)
        raise _NotDecidable(type(e).__name__)


def _rational(value: Any) -> sympy.Rational:
    """A z3 model value as a rational (algebraic numbers to 40 digits)."""
    import z3

    if z3.is_rational_value(value):
        return sympy.Rational(value.numerator_as_long(), value.denominator_as_long())
    return sympy.Rational(value.approx(40).as_decimal(40).rstrip("?"))


def _solve(goal: sympy.Expr, cond: str, constraints: list[Any], tr: _Translator,
           timeout_ms: int) -> tuple[str, Any]:  # fmt: skip
    """z3 on ``constraints`` and ``goal cond 0`` with the denominators of ``goal`` cleared."""
    import z3

    num, den = sympy.fraction(sympy.together(goal))
    N, Q = tr(sympy.expand(num)), tr(sympy.expand(den))
    target = N * Q > 0 if cond == ">" else N * Q <= 0
    s = z3.Solver()
    s.set("timeout", int(timeout_ms))
    s.add(*constraints, *tr.side, Q != 0, target)
    res = s.check()
    return str(res), (s.model() if res == z3.sat else None)


def _confirm(expr: sympy.Expr, point: dict[sympy.Symbol, sympy.Rational], cond: str,
             extra: dict[sympy.Symbol, sympy.Expr] | None = None) -> tuple[bool, str]:  # fmt: skip
    """Whether ``expr cond 0`` holds exactly at ``point`` (``extra``: symbols given by formulas)."""
    e = expr.xreplace(extra or {}).xreplace(point) if extra else expr.xreplace(point)
    try:
        value = sympy.N(e, CHECK_DIGITS)
    except (TypeError, ValueError, ZeroDivisionError):
        return False, "not evaluable"
    if not value.is_real or not value.is_finite:
        return False, str(value)
    ok = bool(value > 0) if cond == ">" else bool(value <= 0)
    return ok, str(sympy.N(value, 12))


def _not_decidable(statement: str, exc: _NotDecidable, timeout_ms: int,
                   relaxed: list[str] | None = None) -> SmtResult:  # fmt: skip
    """The result of a query with a function z3 cannot take (``exc`` names it)."""
    return SmtResult("not decidable", statement, relaxed if relaxed is not None else [],
                     reason=f"{exc} is outside z3's arithmetic", timeout_ms=timeout_ms)  # fmt: skip


def _answer(statement: str, tr: _Translator, timeout_ms: int, res: str, found: Any,
            confirm: Callable[[Any], tuple[bool, str, dict[str, str]]]) -> SmtResult:  # fmt: skip
    """The result of z3's answer ``res`` (model ``found`` or ``None``): ``proven`` on
    ``unsat``, ``refuted`` when ``confirm(found)`` (whether the claim fails exactly at the
    model, the value there and the model as text) confirms the model, ``unknown`` otherwise."""
    if res == "unsat":
        return SmtResult("proven", statement, tr.relaxed, reason="unsat",
                         timeout_ms=timeout_ms)  # fmt: skip
    if found is None:
        return SmtResult("unknown", statement, tr.relaxed, reason=res, timeout_ms=timeout_ms)
    ok, value, shown = confirm(found)
    if ok:
        return SmtResult("refuted", statement, tr.relaxed, shown, value, "sat, confirmed",
                         timeout_ms)  # fmt: skip
    return SmtResult("unknown", statement, tr.relaxed, shown, value,
                     "sat for the relaxation only: the exact value has the claimed sign",
                     timeout_ms)  # fmt: skip


def eq22_condition(barrier: Any, side: str, *, h1_factor: float = 1.0,
                   timeout_ms: int = TIMEOUT_MS, model: Any = None,
                   difference: sympy.Expr | None = None) -> SmtResult:  # fmt: skip
    """z3 on ``D = V_dot - rhs > 0`` of (22) on one sign region (module notes).

    Parameters
    ----------
    barrier : str or Method
        A barrier as the checks accept it; the law is the method's own.
    side : {"u", "l"}
        The sign region.
    h1_factor : float
        Multiplies ``H1`` in the right side, as :func:`.eq22.check` does.
    timeout_ms : int
        Time limit of the query.
    model, difference : optional
        The :class:`._symbolic.AxisModel` of the region and ``D`` as :func:`.eq22.check`
        computed them (``D`` is then not simplified again).

    Returns
    -------
    SmtResult
    """
    from ..loop_symbolic import BETA, H1, HBAR, KL, KLD, KU, KUD, Z
    from ._symbolic import axis_model, simplest

    m = axis_model(barrier, side) if model is None else model
    D = difference if difference is not None else simplest(
        m.dV_dt_loop - m.rhs_22.subs(H1, sympy.nsimplify(h1_factor) * H1))
    sign = 1 if side == "u" else -1
    statement = (f"exists z, k_l, k_u > 0, rates, beta >= 0, H1 > 0, w with "
                 f"0 < {'z' if sign > 0 else '-z'} < {m.k} and V_dot - rhs > 0, "
                 f"V_dot - rhs = {D}")  # fmt: skip
    tr = _Translator()
    try:
        tr(D)
    except _NotDecidable as exc:
        return _not_decidable(statement, exc, timeout_ms)
    z, k = tr.var(Z), tr.var(m.k)
    cons = [tr.var(KL) > 0, tr.var(KU) > 0, sign * z > 0, sign * z < k, tr.var(H1) > 0,
            tr.var(BETA) >= 0]  # fmt: skip
    hbar_defined = []
    if D.has(HBAR):
        h, kl, ku = tr.var(HBAR), tr.var(KL), tr.var(KU)
        kld, kud, beta = tr.var(KLD), tr.var(KUD), tr.var(BETA)
        cons.append(h >= 0)
        hbar_defined = [h * h * kl * kl * ku * ku
                        == kld * kld * ku * ku + kud * kud * kl * kl + beta * kl * kl * ku * ku]
    try:
        # first with Hbar1 >= 0 only (a relaxation: unsat is already a proof), then exact
        res, found = _solve(D, ">", cons, tr, timeout_ms)
        if res != "unsat" and hbar_defined:
            res, found = _solve(D, ">", cons + hbar_defined, tr, timeout_ms)
    except _NotDecidable as exc:
        return _not_decidable(statement, exc, timeout_ms, tr.relaxed)

    def confirm(found: Any) -> tuple[bool, str, dict[str, str]]:
        point = {s: _rational(found.eval(v, model_completion=True)) for s, v in tr.vars.items()
                 if s != HBAR}  # fmt: skip
        extra = {HBAR: m.loop.Hbar1} if D.has(HBAR) else None
        ok, value = _confirm(D, point, ">", extra)
        return ok, value, {str(s): str(v) for s, v in point.items()}

    return _answer(statement, tr, timeout_ms, res, found, confirm)


def barrier_condition(barrier: Any, sign: int, *, timeout_ms: int = TIMEOUT_MS) -> SmtResult:
    """z3 on ``f(E) <= 0`` for ``0 < sign E < 1`` (the barrier's positivity, module notes).

    Parameters
    ----------
    barrier : str or Method
        A barrier as the checks accept it.
    sign : {1, -1}
        The side of ``E``.
    timeout_ms : int
        Time limit of the query.

    Returns
    -------
    SmtResult
    """
    from ..methods.definition import E
    from ._subject import resolve_subject

    f = resolve_subject(barrier).definition.f.expr
    statement = f"exists E with 0 < {'E' if sign > 0 else '-E'} < 1 and f(E) <= 0, f = {f}"
    tr = _Translator()
    try:
        tr(f)
        e = tr.var(E)
        res, model = _solve(f, "<=", [sign * e > 0, sign * e < 1], tr, timeout_ms)
    except _NotDecidable as exc:
        return _not_decidable(statement, exc, timeout_ms, tr.relaxed)

    def confirm(found: Any) -> tuple[bool, str, dict[str, str]]:
        point = {E: _rational(found.eval(tr.var(E), model_completion=True))}
        ok, value = _confirm(f, point, "<=")
        return ok, value, {"E": str(point[E])}

    return _answer(statement, tr, timeout_ms, res, model, confirm)


def contradicts(verdict: str, smt: SmtResult) -> bool:
    """Whether the z3 result contradicts a verdict: a proof against a confirmed
    counterexample, or a refutation against a z3 proof."""
    if verdict in ("proven", "certified", "passed"):
        return smt.status == "refuted"
    if verdict == "failed":
        return smt.status == "proven"
    return False
