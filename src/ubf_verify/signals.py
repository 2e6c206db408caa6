"""Time functions with their first two derivatives.

The controller of the paper needs the reference ``eta_d(t)`` and the bounds
``k_l(t)``, ``k_u(t)`` up to their second time derivatives (``alpha_dot`` in Eq. (28)).
A :class:`ScalarSignal` holds one such function as a sympy expression in
:data:`~ubf_verify.expressions.TIME`; its derivatives are taken symbolically once and
compiled with :func:`sympy.lambdify`. A :class:`VectorSignal` groups the three axes
``x, y, psi`` and evaluates all nine numbers (value, first and second derivative of each
axis) with a single compiled call, fast enough for an ODE right-hand side.

An infinite bound (``"inf"``, no constraint) is a signal whose value is ``inf`` and whose
derivatives are exactly ``0.0``.

Derivatives are taken almost everywhere: the Dirac impulses that non-smooth functions
such as ``abs`` produce are dropped.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from functools import cached_property
from typing import Any

import numpy as np
import sympy
from numpy.typing import ArrayLike, NDArray

from .expressions import TIME, ExpressionError, parse_expression

__all__ = ["ScalarSignal", "VectorSignal", "AXES", "MAX_NODES"]

#: Largest accepted expression trees [nodes] of a time function and of its first and
#: second derivatives (the law needs both, Eq. (28)); checked before each differentiation.
MAX_NODES: tuple[int, int, int] = (500, 1_000, 10_000)

#: Axis names of a :class:`VectorSignal`, in order.
AXES: tuple[str, str, str] = ("x", "y", "psi")

_SCALAR_ERRORS = (ValueError, OverflowError, ZeroDivisionError, TypeError)


def _derivatives(
    expr: sympy.Expr, where: str = "<expression>", text: str | None = None
) -> tuple[sympy.Expr, sympy.Expr, sympy.Expr]:
    """Value, first and second derivative in :data:`TIME`, Dirac impulses removed.

    Each tree is measured before the next derivative is taken (:data:`MAX_NODES`), so an
    expression whose derivatives explode (a product of many sines) is refused quickly.
    """
    if expr == sympy.oo:
        return sympy.oo, sympy.Integer(0), sympy.Integer(0)
    _check_size(expr, 0, where, text)
    d1 = _drop_impulses(sympy.diff(expr, TIME))
    _check_size(d1, 1, where, text)
    d2 = _drop_impulses(sympy.diff(d1, TIME))
    _check_size(d2, 2, where, text)
    return expr, d1, d2


def _check_size(expr: sympy.Expr, order: int, where: str, text: str | None) -> None:
    limit = MAX_NODES[order]
    size = 0
    for _ in sympy.preorder_traversal(expr):
        size += 1
        if size > limit:
            what = ("the expression", "its first derivative", "its second derivative")[order]
            raise ExpressionError(
                where,
                text if text is not None else str(expr)[:80],
                f"too complex: {what} has more than {limit} nodes (limits: expression "
                f"{MAX_NODES[0]}, first derivative {MAX_NODES[1]}, second derivative "
                f"{MAX_NODES[2]})",
            )


def _drop_impulses(expr: sympy.Expr) -> sympy.Expr:
    if expr.has(sympy.DiracDelta):
        expr = expr.replace(sympy.DiracDelta, lambda *args: sympy.Integer(0))
    return expr


def _broadcast_fill(out: NDArray[np.float64], index: tuple[Any, ...], value: Any) -> None:
    """Write a lambdified result (scalar for constants, array otherwise) into ``out``."""
    out[index] = np.asarray(value, dtype=float)


def _jet(
    scalar: Callable[[float], Any],
    array: Callable[[Any], Any],
    t: ArrayLike,
    shape: tuple[int, ...],
) -> NDArray[np.float64]:
    """The compiled table of a signal at time ``t`` [s], shape ``np.shape(t) + shape``.

    A scalar ``t`` goes through ``scalar`` (compiled for :mod:`math`), falling back to
    ``array`` (compiled for numpy) where that raises; the nested lists ``array`` returns
    (scalars for constant entries, arrays otherwise) are broadcast into the result.
    """
    if type(t) is float or np.ndim(t) == 0:
        try:
            return np.array(scalar(float(t)), dtype=float)
        except _SCALAR_ERRORS:
            pass
    ta = np.asarray(t, dtype=float)
    out = np.empty(ta.shape + shape)
    with np.errstate(all="ignore"):
        table = array(ta)
    for index in np.ndindex(*shape):
        value = table
        for i in index:
            value = value[i]
        _broadcast_fill(out, (..., *index), value)
    return out


class _EqualByKey:
    """Equality and hash by :meth:`_key`, against objects of the same class only.

    Comparing with any other type returns ``NotImplemented``; equal objects have equal keys
    and so equal hashes.
    """

    def _key(self) -> Hashable:
        """What equality and the hash are taken over."""
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, type(self)):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())


class ScalarSignal(_EqualByKey):
    """A scalar time function with its first two derivatives.

    Parameters
    ----------
    expr : sympy.Expr
        Expression in :data:`~ubf_verify.expressions.TIME` (``t`` [s]), or ``sympy.oo``
        for an infinite bound.
    text : str, optional
        The source text of the expression; defaults to ``str(expr)`` (``"inf"`` for
        ``sympy.oo``).

    Attributes
    ----------
    expr : sympy.Expr
        The expression.
    text : str
        Its source text.
    is_infinite : bool
        Whether this is the infinite (absent) bound.
    is_constant : bool
        Whether the function does not depend on ``t``.
    derivatives : tuple of sympy.Expr
        Value, first and second derivative expressions.
    """

    def __init__(
        self, expr: sympy.Expr, text: str | None = None, *, where: str = "<expression>"
    ) -> None:
        if isinstance(expr, bool) or not isinstance(expr, (sympy.Basic, int, float)):
            raise TypeError(
                f"ScalarSignal needs a sympy expression or a number, got {type(expr).__name__}; "
                "parse text with ScalarSignal.from_text"
            )
        if not isinstance(expr, sympy.Basic):
            expr = sympy.Integer(expr) if isinstance(expr, int) else sympy.Float(expr)
        if expr == -sympy.oo or (expr.has(sympy.oo) and expr != sympy.oo):
            raise ValueError(f"signal {expr} is neither finite nor the infinite bound 'inf'")
        extra = expr.free_symbols - {TIME}
        if extra:
            names = ", ".join(sorted(str(s) for s in extra))
            raise ValueError(f"signal {expr} depends on {names}; only t is allowed")
        self.expr: sympy.Expr = expr
        self.is_infinite: bool = bool(expr == sympy.oo)
        self.text: str = text if text is not None else ("inf" if self.is_infinite else str(expr))
        self.is_constant: bool = not expr.has(TIME)
        self.derivatives = _derivatives(expr, where, text)

    @cached_property
    def _scalar(self) -> Callable[[float], list[float]]:
        return sympy.lambdify(TIME, list(self.derivatives), modules="math")

    @cached_property
    def _array(self) -> Callable[[Any], list[Any]]:
        return sympy.lambdify(TIME, list(self.derivatives), modules="numpy")

    @classmethod
    def from_text(
        cls, text: str, *, where: str = "<expression>", allow_inf: bool = False
    ) -> ScalarSignal:
        """Parse ``text`` with :func:`~ubf_verify.expressions.parse_expression`.

        Raises
        ------
        ExpressionError
            If the text is not a valid expression or is too complex (:data:`MAX_NODES`).
        """
        return cls(parse_expression(text, where=where, allow_inf=allow_inf), text=text, where=where)

    def jet(self, t: ArrayLike) -> NDArray[np.float64]:
        """Value and first two time derivatives.

        Parameters
        ----------
        t : float or array_like
            Time [s], any shape.

        Returns
        -------
        ndarray, shape ``np.shape(t) + (3,)``
            ``[f(t), f'(t), f''(t)]`` in units of the signal per ``[1, s^-1, s^-2]``.
            Where the function is undefined (``log`` of a negative number, ...) the
            entries are ``nan`` or ``inf``.
        """
        return _jet(self._scalar, self._array, t, (3,))

    def value(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """Value ``f(t)`` only (see :meth:`jet`)."""
        return self.jet(t)[..., 0]

    def __repr__(self) -> str:
        return f"ScalarSignal({self.text!r})"

    def _key(self) -> sympy.Expr:
        return self.expr


class VectorSignal(_EqualByKey):
    """Three scalar signals, one per axis ``x, y, psi``.

    Parameters
    ----------
    components : sequence of ScalarSignal
        Exactly three signals, in axis order ``x, y, psi``.

    Notes
    -----
    :meth:`jet` with a scalar ``t`` evaluates all nine numbers with one function compiled
    for the :mod:`math` module; with an array ``t`` a numpy-compiled version is used.
    Both give the same numbers. The compiled functions are built on first use.
    """

    def __init__(self, components: Sequence[ScalarSignal]) -> None:
        components = tuple(components)
        if len(components) != 3 or not all(isinstance(c, ScalarSignal) for c in components):
            raise ValueError("a VectorSignal needs exactly three ScalarSignal components")
        self.components: tuple[ScalarSignal, ScalarSignal, ScalarSignal] = components
        infinite = np.array([c.is_infinite for c in components], dtype=bool)
        infinite.setflags(write=False)
        self._infinite = infinite
        # nested [order][axis]: all nine expressions in one compiled function
        self._table = [[c.derivatives[order] for c in components] for order in range(3)]

    @cached_property
    def _scalar(self) -> Callable[[float], list[list[float]]]:
        return sympy.lambdify(TIME, self._table, modules="math", cse=True)

    @cached_property
    def _array(self) -> Callable[[Any], list[list[Any]]]:
        return sympy.lambdify(TIME, self._table, modules="numpy", cse=True)

    @classmethod
    def from_texts(cls, texts: Sequence[str], *, where: str, allow_inf: bool) -> VectorSignal:
        """Parse three expression texts (axes ``x, y, psi``).

        Parameters
        ----------
        texts : sequence of str
            Exactly three expression texts.
        where : str
            Origin used in error messages; the axis index is appended (``where[0]``).
        allow_inf : bool
            Accept ``"inf"`` (no bound) as a component.

        Raises
        ------
        ExpressionError
            If a text is not a valid expression.
        ValueError
            If there are not exactly three texts.
        """
        texts = list(texts)
        if len(texts) != 3:
            raise ValueError(f"{where}: expected 3 expressions (x, y, psi), got {len(texts)}")
        return cls(
            [
                ScalarSignal.from_text(text, where=f"{where}[{i}]", allow_inf=allow_inf)
                for i, text in enumerate(texts)
            ]
        )

    @property
    def texts(self) -> tuple[str, str, str]:
        """Source texts of the three components."""
        return tuple(c.text for c in self.components)  # type: ignore[return-value]

    @property
    def is_infinite(self) -> NDArray[np.bool_]:
        """Which components are infinite bounds, shape (3,), read-only."""
        return self._infinite

    @property
    def is_constant(self) -> bool:
        """Whether no component depends on ``t``."""
        return all(c.is_constant for c in self.components)

    def jet(self, t: ArrayLike) -> NDArray[np.float64]:
        """Values and first two time derivatives of the three components.

        Parameters as :meth:`ScalarSignal.jet`.

        Returns
        -------
        ndarray, shape ``np.shape(t) + (3, 3)``
            Indexed ``[..., order, axis]``: order 0 is the value, 1 the first and 2 the
            second derivative; axis 0, 1, 2 is ``x, y, psi``. Infinite components have
            value ``inf`` and derivatives ``0.0``.
        """
        return _jet(self._scalar, self._array, t, (3, 3))

    def value(self, t: ArrayLike) -> NDArray[np.float64]:
        """Values only, shape ``np.shape(t) + (3,)`` (see :meth:`jet`)."""
        return self.jet(t)[..., 0, :]

    def __repr__(self) -> str:
        return f"VectorSignal({list(self.texts)!r})"

    def _key(self) -> tuple[ScalarSignal, ScalarSignal, ScalarSignal]:
        return self.components
