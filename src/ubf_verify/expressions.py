"""Safe parser for time functions written as text in case files.

A case file gives the reference trajectory, the disturbance and the constraint
bounds as expressions of the time ``t`` [s], for example ``"1.2 + 60*sin(0.02*t)"``.
The text is parsed with :func:`ast.parse` and the syntax tree is walked against a
whitelist, then rebuilt as a :mod:`sympy` expression in :data:`TIME`. Nothing is ever
evaluated as Python, so a case file cannot run code.

Grammar
-------
- numbers: ``2``, ``0.5``, ``1e-3``;
- the names ``t`` (time [s]) and ``pi``;
- binary ``+ - * / **``, unary ``-`` and ``+``, parentheses;
- one-argument functions: ``abs``, ``atan``, ``cos``, ``cosh``, ``exp``, ``log``,
  ``sin``, ``sinh``, ``sqrt``, ``tan``, ``tanh``;
- where explicitly allowed, the whole text ``inf`` (no bound), parsed as ``sympy.oo``.

Decimal literals become exact rationals (``0.02`` is ``1/50``), so symbolic derivatives
are exact and every literal still evaluates to the double Python would read.
"""

from __future__ import annotations

import ast
import math
import sys
from collections.abc import Callable, Mapping

import sympy

from .errors import UserInputError
from .symbols import T

__all__ = [
    "is_zero",
    "TIME",
    "ExpressionError",
    "parse_expression",
    "ALLOWED_FUNCTIONS",
    "MAX_LENGTH",
    "MAX_DEPTH",
    "MAX_EXPONENT",
]

#: The time symbol ``t`` [s] every parsed expression depends on (:data:`ubf_verify.symbols.T`).
TIME = T

#: Functions an expression may call, each with exactly one argument.
ALLOWED_FUNCTIONS: dict[str, Callable[[sympy.Expr], sympy.Expr]] = {
    "abs": sympy.Abs,
    "atan": sympy.atan,
    "cos": sympy.cos,
    "cosh": sympy.cosh,
    "exp": sympy.exp,
    "log": sympy.log,
    "sin": sympy.sin,
    "sinh": sympy.sinh,
    "sqrt": sympy.sqrt,
    "tan": sympy.tan,
    "tanh": sympy.tanh,
}

#: Longest accepted expression text [characters].
MAX_LENGTH = 1000
#: Deepest accepted nesting of operators and calls (chains of ``+ -`` or ``* /`` count once).
MAX_DEPTH = 50
#: Largest accepted magnitude of a numeric exponent (keeps exact arithmetic bounded).
MAX_EXPONENT = 100
_MAX_NUMBER_BITS = 20_000

_ALLOWED_HELP = (
    "allowed are numbers (e.g. 2, 0.5, 1e-3), the time t [s], the constant pi, "
    "the operators + - * / ** with parentheses, and the one-argument functions "
    + ", ".join(ALLOWED_FUNCTIONS)
)

_OPERATOR_HINTS: dict[type, str] = {
    ast.BitXor: "'^' is not a power operator: use '**' (e.g. t**2)",
    ast.FloorDiv: "floor division '//' is not supported: use '/'",
    ast.Mod: "the modulo operator '%' is not supported",
    ast.MatMult: "the operator '@' is not supported",
    ast.BitAnd: "the operator '&' is not supported",
    ast.BitOr: "the operator '|' is not supported",
    ast.LShift: "the operator '<<' is not supported",
    ast.RShift: "the operator '>>' is not supported",
}

_ADDITIVE = (ast.Add, ast.Sub)
_MULTIPLICATIVE = (ast.Mult, ast.Div)


class ExpressionError(UserInputError):
    """An expression text is not a valid time function.

    Attributes
    ----------
    where : str
        Where the text comes from, e.g. ``"cases/my.toml: reference.x"``.
    text : str
        The offending text.
    reason : str
        What is wrong with it.
    column : int or None
        1-based column of the offending part, when known.
    detail : str
        The message without the ``where`` prefix.
    """

    def __init__(self, where: str, text: str, reason: str, column: int | None = None) -> None:
        self.where = where
        self.text = text
        self.reason = reason
        self.column = column
        shown = text if len(text) <= 80 else text[:77] + "..."
        at = f" (column {column})" if column is not None else ""
        self.detail = f"invalid expression {shown!r}: {reason}{at}; {_ALLOWED_HELP}"
        super().__init__(f"{where}: {self.detail}")


class _Reject(Exception):
    """Internal: a rejection found while walking the tree."""

    def __init__(self, reason: str, node: ast.AST | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.node = node


def parse_expression(
    text: str,
    *,
    where: str = "<expression>",
    allow_inf: bool = False,
    variables: Mapping[str, sympy.Symbol] | None = None,
) -> sympy.Expr:
    """Parse a time function written as text.

    Parameters
    ----------
    text : str
        The expression, a function of the time ``t`` [s] (see the module docstring).
    where : str, optional
        Origin of the text, used in error messages (e.g. ``"my.toml: reference.x"``).
    allow_inf : bool, optional
        Accept the whole text ``inf`` (any case, surrounding whitespace allowed) as
        "no bound"; it parses to ``sympy.oo``.
    variables : mapping of str to sympy.Symbol, optional
        The names the text may use as variables, with their symbols; default ``{"t": TIME}``
        (a time function). A barrier ``V(E, k)`` is parsed with ``E`` and ``k``.

    Returns
    -------
    sympy.Expr
        The expression in :data:`TIME` (or ``sympy.oo``).

    Raises
    ------
    ExpressionError
        If the text is not in the grammar, uses names other than ``t`` and ``pi``,
        calls unknown functions, is empty, longer than :data:`MAX_LENGTH`, nested
        deeper than :data:`MAX_DEPTH`, or contains a constant part that is not a
        finite real number (e.g. ``1/0``, ``sqrt(-1)``).

    Notes
    -----
    Domain questions that depend on ``t`` (``log(t)`` at ``t = 0``) are not checked
    here; the case validator evaluates the expressions on the simulated horizon.
    """
    if not isinstance(text, str):
        raise ExpressionError(where, repr(text), f"expected a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(where, text, f"text longer than {MAX_LENGTH} characters")
    stripped = text.strip()
    if not stripped:
        raise ExpressionError(where, text, "empty expression")
    if stripped.lower() == "inf":
        if allow_inf:
            return sympy.oo
        raise ExpressionError(
            where, text, "'inf' (no bound) is only accepted for constraint bounds"
        )
    lead = len(text) - len(text.lstrip())
    try:
        tree = ast.parse(stripped, mode="eval")
    except SyntaxError as exc:
        column = exc.offset + lead if exc.offset and exc.lineno in (None, 1) else None
        raise ExpressionError(where, text, f"syntax error: {exc.msg}", column) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(where, text, f"cannot parse: {exc}") from None
    try:
        expr = _Builder(variables).build(tree.body, 1)
    except _Reject as exc:
        column = None
        node = exc.node
        if node is not None and getattr(node, "lineno", None) == 1:
            column = node.col_offset + 1 + lead
        raise ExpressionError(where, text, exc.reason, column) from None
    allowed = set((variables or {"t": TIME}).values())
    extra = expr.free_symbols - allowed
    if extra:
        names = ", ".join(sorted(str(s) for s in extra))
        raise ExpressionError(where, text, f"unknown symbols {names}; only {_names_of(variables)}")
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ExpressionError(
            where, text, "contains a constant that is not finite (division by 0?)"
        )
    if expr.has(sympy.I):
        raise ExpressionError(where, text, "contains a constant that is not real")
    return expr


def _too_large(expr: sympy.Expr) -> bool:
    """Whether ``expr`` holds a rational constant with a huge numerator or denominator."""
    for atom in expr.atoms(sympy.Rational):
        if atom.p.bit_length() > _MAX_NUMBER_BITS or atom.q.bit_length() > _MAX_NUMBER_BITS:
            return True
    return False


def _names_of(variables: Mapping[str, sympy.Symbol] | None) -> str:
    names = sorted(variables) if variables else ["t"]
    return " and ".join(names) + (" are variables" if len(names) > 1 else " is a variable")


class _Builder:
    """Walk a whitelisted Python expression tree and build the sympy expression."""

    def __init__(self, variables: Mapping[str, sympy.Symbol] | None = None) -> None:
        self.names: dict[str, sympy.Expr] = {"pi": sympy.pi}
        self.names.update(variables if variables is not None else {"t": TIME})

    def build(self, node: ast.AST, depth: int) -> sympy.Expr:
        if depth > MAX_DEPTH:
            raise _Reject(f"nested deeper than {MAX_DEPTH} levels", node)
        if isinstance(node, ast.Constant):
            return self._constant(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self.build(node.operand, depth + 1)
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand, depth + 1)
            raise _Reject(f"unary operator {type(node.op).__name__} is not supported", node)
        if isinstance(node, ast.BinOp):
            return self._binop(node, depth)
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        raise _Reject(_describe(node), node)

    def _constant(self, node: ast.Constant) -> sympy.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Reject(f"literal {value!r} is not a real number", node)
        if isinstance(value, int):
            if abs(value) > sys.float_info.max:
                digits = len(str(abs(value))) if value.bit_length() < 13_000 else "thousands of"
                raise _Reject(
                    f"integer literal of {digits} digits is beyond the range of a double "
                    "(about 1.8e308)",
                    node,
                )
            return sympy.Integer(value)
        if not math.isfinite(value):
            raise _Reject("number literal beyond the range of a double (about 1.8e308)", node)
        # the exact decimal of the literal: evaluates to the same double, derivatives stay exact
        return sympy.Rational(repr(value))

    def _name(self, node: ast.Name) -> sympy.Expr:
        if node.id in self.names:
            return self.names[node.id]
        if node.id == "e":
            reason = "unknown name 'e': write exp(1) for Euler's number"
        elif node.id.lower() == "inf":
            reason = "'inf' (no bound) must be the whole text and only for constraint bounds"
        elif node.id in ALLOWED_FUNCTIONS:
            reason = f"function {node.id!r} must be called with one argument"
        else:
            known = " and ".join(sorted(self.names))
            reason = f"unknown name {node.id!r}; the only names are {known}"
        raise _Reject(reason, node)

    def _binop(self, node: ast.BinOp, depth: int) -> sympy.Expr:
        family = _family(node.op)
        if family is None:
            raise _Reject(self._operator_reason(node.op), node)
        # Walk left-associative chains (a + b - c + ...) iteratively: they count as one level.
        spine: list[ast.BinOp] = [node]
        current = node.left
        if family is not ast.Pow:
            while isinstance(current, ast.BinOp) and _family(current.op) is family:
                spine.append(current)
                current = current.left
        result = self.build(current, depth + 1)
        for link in reversed(spine):
            right = self.build(link.right, depth + 1)
            result = self._combine(link, result, right)
        return result

    @staticmethod
    def _operator_reason(op: ast.operator) -> str:
        return _OPERATOR_HINTS.get(type(op), f"operator {type(op).__name__} is not supported")

    def _combine(self, node: ast.BinOp, left: sympy.Expr, right: sympy.Expr) -> sympy.Expr:
        op = node.op
        if isinstance(op, ast.Add):
            return left + right
        if isinstance(op, ast.Sub):
            return left - right
        if isinstance(op, ast.Mult):
            return left * right
        if isinstance(op, ast.Div):
            return left / right
        return self._power(node, left, right)

    @staticmethod
    def _power(node: ast.BinOp, base: sympy.Expr, exponent: sympy.Expr) -> sympy.Expr:
        if exponent.is_Number and abs(exponent) > MAX_EXPONENT:
            raise _Reject(
                f"numeric exponent {exponent} too large (at most {MAX_EXPONENT} in magnitude)", node
            )
        if (
            base.is_Number
            and exponent.is_Number
            and not (base.is_Rational and exponent.is_Rational)
        ):
            try:
                value = float(base) ** float(exponent)
            except (OverflowError, ZeroDivisionError):
                raise _Reject("power of constants is not a finite number", node) from None
            if isinstance(value, complex) or not math.isfinite(value):
                raise _Reject("power of constants is not a finite real number", node)
            return sympy.Float(value)
        if base.is_Number and base.is_negative and exponent.is_Number and not exponent.is_integer:
            raise _Reject(
                f"a negative number to a fractional power ({base})**({exponent}) is not a real "
                "number",
                node,
            )
        result = sympy.Pow(base, exponent)
        if _too_large(result):
            raise _Reject("power gives a constant too large to handle exactly", node)
        return result

    def _call(self, node: ast.Call, depth: int) -> sympy.Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise _Reject("only plain function names can be called (no attributes)", func)
        name = func.id
        if name not in ALLOWED_FUNCTIONS:
            hint = " (use '**' for powers)" if name == "pow" else ""
            raise _Reject(f"unknown function {name!r}{hint}", func)
        if node.keywords:
            raise _Reject(f"{name}() takes no keyword arguments", node)
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise _Reject(f"{name}() takes no starred arguments", node)
        if len(node.args) != 1:
            raise _Reject(f"{name}() takes exactly 1 argument, got {len(node.args)}", node)
        argument = self.build(node.args[0], depth + 1)
        return ALLOWED_FUNCTIONS[name](argument)


def _family(op: ast.operator) -> type | None:
    """Precedence family of a supported binary operator, ``None`` if unsupported."""
    if isinstance(op, _ADDITIVE):
        return ast.Add
    if isinstance(op, _MULTIPLICATIVE):
        return ast.Mult
    if isinstance(op, ast.Pow):
        return ast.Pow
    return None


def _describe(node: ast.AST) -> str:
    """Human description of an unsupported syntax node."""
    descriptions: dict[type, str] = {
        ast.Attribute: "attribute access ('.') is not allowed",
        ast.Subscript: "subscripts ('[...]') are not allowed",
        ast.Lambda: "lambda functions are not allowed",
        ast.ListComp: "comprehensions are not allowed",
        ast.SetComp: "comprehensions are not allowed",
        ast.DictComp: "comprehensions are not allowed",
        ast.GeneratorExp: "generator expressions are not allowed",
        ast.Compare: "comparisons are not allowed",
        ast.BoolOp: "'and'/'or' are not allowed",
        ast.IfExp: "conditional expressions are not allowed",
        ast.Tuple: "tuples (a comma outside a call) are not allowed",
        ast.List: "lists are not allowed",
        ast.Dict: "dictionaries are not allowed",
        ast.Set: "sets are not allowed",
        ast.JoinedStr: "strings are not allowed",
        ast.NamedExpr: "assignments (':=') are not allowed",
        ast.Await: "'await' is not allowed",
        ast.Yield: "'yield' is not allowed",
        ast.YieldFrom: "'yield' is not allowed",
        ast.Starred: "starred expressions are not allowed",
    }
    return descriptions.get(type(node), f"syntax {type(node).__name__} is not allowed")


def is_zero(expr: sympy.Expr) -> bool:
    """Whether ``expr`` simplifies to 0 (rational normalisation first, then ``simplify``)."""
    e = sympy.expand_log(sympy.expand(expr), force=True)
    if sympy.cancel(sympy.together(e)) == 0:
        return True
    return sympy.simplify(e) == 0
