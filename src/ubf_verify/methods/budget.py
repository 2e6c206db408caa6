"""A bounded budget for the symbolic derivation of a barrier: node limits and wall clock.

Deriving a barrier (:mod:`ubf_verify.methods.definition`) runs sympy's differentiation,
simplification and series on the user's expression; for some expressions (the product of
many sines, a call nested 40 deep) these explode, and sympy has no cooperative cancellation.
Two bounds hold the derivation to a known cost:

- **Node limits**: every expression is measured (:func:`check_size`, a traversal that stops at
  the limit) before the next derivative, series term or simplification is taken from it.
- **Wall clock**: :class:`Budget` gives each derivation :data:`DERIVATION_TIME_LIMIT` seconds,
  and never more than what is left of the command's ``--time-limit``
  (:func:`command_deadline`). The budget is checked between the steps (:func:`check`) and, on
  the main thread, enforced inside a step by ``SIGALRM``: the handler raises an exception
  derived from :class:`BaseException` (so sympy's own ``except Exception`` clauses cannot
  swallow it), re-armed every half second until the derivation has unwound. Off the main
  thread only the checks between steps apply (signals are delivered to the main thread).

Either bound ends the derivation with :class:`DerivationLimit`, one line naming the barrier,
the step that passed the limit and the limit.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import sympy

from ..errors import UserInputError

__all__ = [
    "DERIVATION_TIME_LIMIT",
    "MAX_INPUT_NODES",
    "MAX_DERIVED_NODES",
    "Budget",
    "DerivationLimit",
    "check",
    "check_size",
    "command_deadline",
    "step",
]

#: Wall-clock budget of one barrier's derivation [s] (within the command's ``--time-limit``): 25 s,
#: so that a refused derivation ends the whole command, start-up included, within 30 s.
DERIVATION_TIME_LIMIT = 25.0
#: Largest accepted tree of ``V`` and of ``f = V / k^p`` [nodes].
MAX_INPUT_NODES = 500
#: Largest accepted tree of any derived expression (``f'``, ``h``, ``g``, ``g'``, the closed
#: forms in ``d``) [nodes], checked before it is differentiated or simplified.
MAX_DERIVED_NODES = 5_000

#: Largest expression an optional ``simplify`` is applied to [nodes]; a larger one is used
#: as it is (the built-in barriers' largest is about 150).
SIMPLIFY_NODES = 300
#: Most function calls in an expression an optional ``simplify`` or rewrite is applied to
#: (the built-in barriers' forms have at most 13; their parity differences 26).
SIMPLIFY_CALLS = 30
#: Largest closed form in ``d`` rewritten against cancellation [nodes] (built-ins: about 280).
TIDY_NODES = 1_000

_COMMAND: contextvars.ContextVar[float | None] = contextvars.ContextVar(
    "ubf_verify_symbolic_deadline", default=None
)
_CURRENT: contextvars.ContextVar[Budget | None] = contextvars.ContextVar(
    "ubf_verify_derivation_budget", default=None
)


class DerivationLimit(UserInputError):
    """A barrier whose derivation passed its node or time limit; the message names the
    barrier, the step and the limit."""


class _Alarm(BaseException):
    """Raised by the ``SIGALRM`` handler inside a running sympy step."""


@contextlib.contextmanager
def command_deadline(seconds: float | None) -> Iterator[None]:
    """Symbolic work inside the block ends once ``seconds`` of wall clock passed (the
    command's ``--time-limit``); ``None`` sets no command limit (each derivation still has
    :data:`DERIVATION_TIME_LIMIT`)."""
    if seconds is None or not math.isfinite(seconds) or seconds <= 0:
        yield
        return
    token = _COMMAND.set(time.monotonic() + float(seconds))
    try:
        yield
    finally:
        _COMMAND.reset(token)


class Budget:
    """The limits of one barrier's derivation; use as a context manager around it.

    Parameters
    ----------
    barrier : str
        How the barrier is named in messages (``"barrier 'exp' (my.toml: barrier.V)"``).
    seconds : float, optional
        Wall-clock budget [s]; default :data:`DERIVATION_TIME_LIMIT`, in any case no more
        than is left of the command's deadline.
    """

    def __init__(self, barrier: str, seconds: float | None = None) -> None:
        self.barrier = barrier
        self.seconds = DERIVATION_TIME_LIMIT if seconds is None else float(seconds)
        self.step = "parsing V"
        self.deadline = math.inf
        self.limited_by_command = False
        self._previous: Any = None
        self._token: contextvars.Token | None = None
        self._armed = False

    # -- context --------------------------------------------------------------------------

    def __enter__(self) -> Budget:
        now = time.monotonic()
        self.deadline = now + self.seconds
        command = _COMMAND.get()
        if command is not None and command < self.deadline:
            self.deadline, self.limited_by_command = command, True
        self._token = _CURRENT.set(self)
        self._arm(now)
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> bool:
        self._disarm()
        if self._token is not None:
            _CURRENT.reset(self._token)
        if kind is _Alarm or kind is RecursionError or kind is MemoryError:
            raise self.error(kind) from None
        return False

    def _arm(self, now: float) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        if not hasattr(signal, "setitimer"):  # pragma: no cover - not on POSIX
            return
        if signal.getitimer(signal.ITIMER_REAL)[0] > 0:
            return  # someone else's timer runs: keep to the checks between steps
        delay = max(self.deadline - now, 1e-3)
        if not math.isfinite(delay):
            return
        self._previous = signal.signal(signal.SIGALRM, self._on_alarm)
        signal.setitimer(signal.ITIMER_REAL, delay, 0.5)
        self._armed = True

    def _disarm(self) -> None:
        if self._armed:
            signal.setitimer(signal.ITIMER_REAL, 0, 0)
            signal.signal(signal.SIGALRM, self._previous or signal.SIG_DFL)
            self._armed = False

    def _on_alarm(self, signum: int, frame: Any) -> None:
        raise _Alarm()

    # -- limits ---------------------------------------------------------------------------

    def error(self, kind: Any = _Alarm) -> DerivationLimit:
        """The one-line refusal for the current step."""
        if kind is RecursionError or kind is MemoryError:
            return DerivationLimit(
                f"{self.barrier}: symbolic derivation ran out of "
                f"{'stack' if kind is RecursionError else 'memory'} at step '{self.step}'; "
                f"simplify V"
            )
        which = (
            "what was left of --time-limit"
            if self.limited_by_command
            else f"its budget of {self.seconds:g} s"
        )
        # raising --time-limit helps only when it, not the derivation's own budget, ended it
        advice = (
            "simplify V, or raise it with --time-limit" if self.limited_by_command else "simplify V"
        )
        return DerivationLimit(
            f"{self.barrier}: symbolic derivation did not finish within {which} (at step "
            f"'{self.step}'); {advice}"
        )

    def check(self) -> None:
        """Refuse if the wall clock has passed the deadline."""
        if time.monotonic() > self.deadline:
            self._disarm()
            raise self.error()

    def enter(self, name: str) -> None:
        """Begin the step ``name`` (checked against the clock first)."""
        self.check()
        self.step = name


def step(name: str) -> None:
    """Begin the step ``name`` of the running derivation (no-op outside one)."""
    budget = _CURRENT.get()
    if budget is not None:
        budget.enter(name)


def if_small(fn: Callable[[], Any], expr: sympy.Basic, fallback: Any = None,
             limit: int = SIMPLIFY_NODES, max_calls: int = SIMPLIFY_CALLS) -> Any:  # fmt: skip
    """``fn()`` (an optional simplification of ``expr``) when ``expr`` has at most ``limit``
    nodes and ``max_calls`` function calls, else ``fallback`` (default ``expr`` itself,
    unsimplified): sympy's ``simplify`` of a product of 20 sines or of a call nested 40 deep
    runs for minutes on a tree of fifty nodes.

    The choice depends on size alone, never on time, so a derivation gives the same
    expressions on a busy machine as on an idle one.
    """
    if count_nodes(expr, limit) <= limit and _count_calls(expr, max_calls) <= max_calls:
        return fn()
    return expr if fallback is None else fallback


def _count_calls(expr: sympy.Basic, limit: int) -> int:
    """Function calls (``sin``, ``log``, ...) in ``expr``, counted up to ``limit + 1``."""
    calls = 0
    for node in sympy.preorder_traversal(expr):
        if isinstance(node, sympy.Function):
            calls += 1
            if calls > limit:
                break
    return calls


def check() -> None:
    """Check the running derivation's clock (no-op outside one); cheap enough for loops."""
    budget = _CURRENT.get()
    if budget is not None:
        budget.check()


def count_nodes(expr: sympy.Basic, limit: int) -> int:
    """Nodes of ``expr`` counted up to ``limit + 1`` (the traversal stops there)."""
    size = 0
    for _ in sympy.preorder_traversal(expr):
        size += 1
        if size > limit:
            break
    return size


def check_size(expr: sympy.Basic, what: str, limit: int = MAX_DERIVED_NODES) -> sympy.Basic:
    """Refuse ``expr`` larger than ``limit`` nodes before the next step works on it.

    Raises
    ------
    DerivationLimit
        Naming the barrier, the expression (``what``) and the limit.
    """
    if count_nodes(expr, limit) > limit:
        budget = _CURRENT.get()
        barrier = budget.barrier if budget is not None else "barrier"
        raise DerivationLimit(
            f"{barrier}: {what} has more than {limit} nodes (limits: V {MAX_INPUT_NODES}, "
            f"each derived term {MAX_DERIVED_NODES}); simplify V"
        )
    return expr
