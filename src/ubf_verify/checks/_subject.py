"""The barrier a check is about, resolved once from what the user names.

A check takes ``barrier`` as

- a built-in barrier name (``universal``, ``traditional``, ``quadratic``, ``tangent``): the
  barrier with the law of its built-in method (``pbf``, ``tbf``, ``quadratic``, ``tangent``);
- a built-in method id (``pbf``, ``tbf-obs``, ``tangent-noobs``, ...) or a method file
  (``.toml``): the barrier of that controller, with its law and observer setting;
- a :class:`~ubf_verify.methods.registry.Method` or
  :class:`~ubf_verify.methods.registry.MethodChoice`.

Everything a check needs comes from the barrier's one definition
(:class:`~ubf_verify.methods.definition.BarrierDefinition`): ``V`` in any mpmath context for
the searches and interval proofs, the sympy expressions for the symbolic audits, and the
controller built on it for the trajectory claims. The paper's two barriers (with the paper's
laws) are recognised, so the checks can add what the paper prints for them ((15), (25), (40)).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import sympy

from ..errors import UserInputError, suggest
from ..methods.barrier import BARRIERS, Barrier, builtin_barrier
from ..methods.definition import BarrierDefinition
from ..methods.files import BUILTIN_METHODS, builtin_specification
from ..methods.registry import Method, MethodChoice, method_ids, resolve_method

__all__ = ["PAPER_BARRIERS", "Subject", "barrier_choices", "resolve_subject"]

#: The paper's barriers: name -> the law the paper builds on it (``n`` derived or zero).
PAPER_BARRIERS: dict[str, bool] = {"universal": True, "traditional": False}


@dataclass(frozen=True, eq=False)
class Subject:
    """A barrier under check, with the controller built on it.

    Attributes
    ----------
    name : str
        The barrier's name in reports (the ``barrier`` field of a result).
    method : Method
        The controller whose law uses the barrier (trajectory claims).
    observer : bool
        The observer setting of the chosen id (the controller's default unless ``-obs`` /
        ``-noobs`` was given).
    method_id : str
        The controller x observer id.
    paper : str or None
        ``"universal"`` or ``"traditional"`` when this is one of the paper's barriers with the
        paper's law (text identical to the built-in definition, the paper's ``n`` and the
        ``Hbar1`` term of (17)/(39)), else ``None``.
    """

    name: str
    method: Method
    observer: bool
    method_id: str
    paper: str | None

    @property
    def barrier(self) -> Barrier:
        """The barrier with its generated numpy kernels."""
        return self.method.barrier

    @property
    def definition(self) -> BarrierDefinition:
        """The barrier's one definition."""
        return self.method.barrier.definition

    @property
    def derive_n(self) -> bool:
        """Whether the law uses the derived ``n`` of Remark 3 (else ``n = 0``, as (39))."""
        return self.method.barrier.derive_n

    def model(self, E: Any, k: Any, ctx: Any) -> Any:
        """``V(E, k)`` in the mpmath context ``ctx`` (``mp`` or ``iv``)."""
        return self.definition.mp_V(E, k, ctx)

    def describe(self) -> dict[str, Any]:
        """What was checked, for the evidence of a result."""
        d = self.definition
        return {"V": d.text, "p": str(d.p), "n": "derived" if self.derive_n else "zero",
                "method": self.method_id, "source": self.method.specification.source}  # fmt: skip


def _paper_name(method: Method) -> str | None:
    d = method.barrier.definition
    derive = method.barrier.derive_n
    if not method.use_hbar:  # both laws of the paper carry Hbar1 z1, (17) and (39)
        return None
    for name, paper_n in PAPER_BARRIERS.items():
        ref = builtin_barrier(name).definition
        if derive == paper_n and sympy.srepr(d.V) == sympy.srepr(ref.V):
            return name
    return None


def barrier_choices() -> list[str]:
    """What ``--barrier`` accepts besides a file: barrier names, then method ids."""
    return list(BARRIERS) + [m for m in method_ids() if m not in BARRIERS]


def _method_of_barrier(name: str) -> str:
    for method in BUILTIN_METHODS:
        if builtin_specification(method).barrier_name == name:
            return method
    raise KeyError(name)  # pragma: no cover - every built-in barrier has a built-in method


def _subject(choice: MethodChoice, name: str | None = None) -> Subject:
    m = choice.method
    return Subject(name=name or m.barrier.definition.name, method=m, observer=choice.observer,
                   method_id=choice.id, paper=_paper_name(m))  # fmt: skip


def _from_text(text: str) -> Subject:
    if text in BARRIERS:
        return _subject(resolve_method(_method_of_barrier(text)), text)
    try:
        return _subject(resolve_method(text))
    except UserInputError as exc:
        if str(exc).startswith("unknown method"):
            raise UserInputError(
                f"unknown barrier {text!r}{suggest(text, barrier_choices())}; allowed: "
                f"{', '.join(barrier_choices())}, or a method file (.toml)"
            ) from None
        raise


def resolve_subject(barrier: str | os.PathLike[str] | Method | MethodChoice | Subject) -> Subject:
    """The barrier a check is about (see the module notes).

    Raises
    ------
    UserInputError
        An unknown name, or a method file that cannot be read or defines no law.
    """
    if isinstance(barrier, Subject):
        return barrier
    if isinstance(barrier, (Method, MethodChoice)):
        return _subject(resolve_method(barrier))
    if isinstance(barrier, (str, os.PathLike)):
        return _from_text(os.fspath(barrier))
    raise UserInputError(
        f"barrier must be a name, a method id, a method file or a Method, got "
        f"{type(barrier).__name__}"
    )
