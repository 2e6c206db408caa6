"""The one method registry: controllers by name or file, and their observer combinations.

Every controller x observer combination has an id: the controller's name takes its default
observer setting, ``-obs`` / ``-noobs`` the other (``pbf``, ``pbf-noobs``, ``tbf``,
``tbf-obs``, ``quadratic``, ``quadratic-noobs``, ``tangent``, ``tangent-noobs``; a method
file's ``name`` the same way). The CLI choices, the comparison matrix, labels and figure
styles all come from here.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserInputError, suggest
from .barrier import Barrier
from .definition import BarrierDefinitionError, define_barrier
from .files import (
    BUILTIN_METHODS,
    MethodFileError,
    MethodSpecification,
    builtin_specification,
    method_file_text,
    read_method_file,
    specification_to_toml,
)

__all__ = [
    "DEFAULT_MATRIX",
    "Method",
    "MethodChoice",
    "get_method",
    "list_methods",
    "load_method",
    "method_file_text",
    "method_ids",
    "resolve_method",
]


@dataclass(frozen=True, eq=False)
class Method:
    """A controller design: a barrier and the choices of the law (17)/(28).

    Attributes
    ----------
    name : str
        Id of the controller (with its default observer setting).
    barrier : Barrier
        Barrier that supplies ``Upsilon``, ``n`` and ``V`` (generated from its definition).
    use_hbar : bool
        Whether the virtual control carries the bound-rate gain ``Hbar1`` of Eq. (17).
    default_observer : bool
        Observer setting used when the caller does not choose (as in the paper).
    label : str
        Human-readable name for figures and tables.
    stop_at_crossing : bool
        Whether a run ends at a constraint crossing: a barrier law is undefined beyond the
        constraint set; a law defined everywhere (the quadratic) records the crossing and goes on.
    n_mode : str
        ``"derived"`` (Remark 3) or ``"zero"`` (Eq. (39)).
    specification : MethodSpecification
        The file content it was built from.
    """

    name: str
    barrier: Barrier
    use_hbar: bool
    default_observer: bool
    label: str
    stop_at_crossing: bool
    n_mode: str
    specification: MethodSpecification

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Method) and self.specification == other.specification

    def __hash__(self) -> int:
        return hash(self.specification)

    def to_toml(self) -> str:
        """The method as a file (the built-ins: their shipped text)."""
        spec = self.specification
        if spec.source.startswith("builtin:"):
            return method_file_text(spec.source.removeprefix("builtin:"))
        return specification_to_toml(spec)

    def __repr__(self) -> str:
        return f"Method({self.name!r}, V={self.specification.V!r})"


#: The comparison's default columns, in report order: the paper's PBF and TBF, the two
#: combinations the paper leaves out, and quadratic backstepping as the unconstrained baseline.
DEFAULT_MATRIX: tuple[str, ...] = ("pbf", "pbf-noobs", "tbf", "tbf-obs", "quadratic")

# Presentation of the built-in ids: (description for tables, legend label, figure style).
_PRESENTATION: dict[str, tuple[str, str, dict]] = {
    "pbf": ("universal barrier + observer (paper's PBF)", "PBF (universal + observer)",
            {"color": "tab:red", "ls": "-"}),
    "pbf-noobs": ("universal barrier, no observer", "universal, no observer",
                  {"color": "tab:orange", "ls": "--"}),
    "tbf": ("traditional barrier, no observer (paper's TBF)", "TBF (traditional, no observer)",
            {"color": "tab:blue", "ls": "-."}),
    "tbf-obs": ("traditional barrier + observer", "traditional + observer",
                {"color": "tab:cyan", "ls": ":"}),
    "quadratic": ("quadratic V = z^2/2 (plain backstepping) + observer", "quadratic + observer",
                  {"color": "tab:green", "ls": (0, (5, 1, 1, 1))}),
    "quadratic-noobs": ("quadratic V = z^2/2 (plain backstepping), no observer",
                        "quadratic, no observer",
                        {"color": "tab:olive", "ls": (0, (3, 1, 1, 1, 1, 1))}),
    "tangent": ("tangent barrier + observer", "tangent + observer",
                {"color": "tab:purple", "ls": "-"}),
    "tangent-noobs": ("tangent barrier, no observer", "tangent, no observer",
                      {"color": "tab:pink", "ls": "--"}),
}  # fmt: skip
_PALETTE = ("tab:brown", "tab:gray", "black", "darkgoldenrod", "teal", "indigo", "crimson")


def presentation(method_name: str, observer: bool) -> tuple[str, str, dict]:
    """``(description, legend label, figure style)`` of a controller with an observer setting.

    Built-in ids have fixed styles; a user's method gets a colour from a fixed palette chosen
    by its id (the same in every report).
    """
    if method_name in BUILTIN_METHODS:
        default = builtin_specification(method_name).observer
        cid = method_name if observer == default else (
            f"{method_name}-{'obs' if observer else 'noobs'}"
        )
        if cid in _PRESENTATION:
            return _PRESENTATION[cid]
    obs = "+ observer" if observer else "no observer"
    cid = f"{method_name} ({obs})"
    color = _PALETTE[sum(map(ord, cid)) % len(_PALETTE)]
    desc = f"{method_name}, {'with' if observer else 'without'} observer"
    return (desc, cid, {"color": color, "ls": "-" if observer else "--"})


@dataclass(frozen=True)
class MethodChoice:
    """One column of a comparison: a controller with an observer setting.

    Attributes
    ----------
    id : str
        ``name``, ``name-obs`` or ``name-noobs`` (see the module notes).
    method : Method
        The controller.
    observer : bool
        Whether the disturbance observer of Eq. (24) is in the loop.
    """

    id: str
    method: Method
    observer: bool

    @property
    def barrier(self) -> str:
        """Name of the controller's barrier."""
        return self.method.barrier.name

    @property
    def description(self) -> str:
        """One line for tables."""
        return presentation(self.method.name, self.observer)[0]

    @property
    def legend(self) -> str:
        """Legend label of its runs."""
        return presentation(self.method.name, self.observer)[1]

    @property
    def style(self) -> dict:
        """matplotlib line style of its runs (``color``, ``ls``)."""
        return dict(presentation(self.method.name, self.observer)[2])


def _build(spec: MethodSpecification) -> Method:
    where = f"{spec.source}: barrier.V"
    try:
        definition = define_barrier(
            spec.V, name=spec.barrier_name, where=where, derive_n=spec.n == "derived"
        )
    except BarrierDefinitionError:
        raise
    barrier = Barrier(definition, derive_n=spec.n == "derived")
    return Method(
        name=spec.name,
        barrier=barrier,
        use_hbar=spec.hbar1,
        default_observer=spec.observer,
        label=spec.label,
        stop_at_crossing=bool(definition.singular),
        n_mode=spec.n,
        specification=spec,
    )


@functools.cache
def _builtin(name: str) -> Method:
    return _build(builtin_specification(name))


@functools.lru_cache(maxsize=64)
def _from_file(path: str, mtime: float) -> Method:
    return _build(read_method_file(path))


def _looks_like_file(name: str) -> bool:
    return name.endswith(".toml") or os.sep in name or "/" in name


def load_method(method: str | os.PathLike[str] | Method) -> Method:
    """A controller by built-in name (``pbf``, ``tbf``, ``quadratic``, ``tangent``), by method
    file path, or as given.

    Raises
    ------
    UserInputError
        Unknown name, unreadable or malformed file, or a barrier that cannot define a law.
    """
    if isinstance(method, Method):
        return method
    name = os.fspath(method)
    if name in BUILTIN_METHODS:
        return _builtin(name)
    if _looks_like_file(name) or Path(name).is_file():
        p = Path(name)
        try:
            mtime = p.stat().st_mtime
        except OSError:
            raise MethodFileError(name, "", "no such file") from None
        return _from_file(str(p), mtime)
    raise UserInputError(
        f"unknown method {name!r}{suggest(name, method_ids())}; allowed: "
        f"{', '.join(method_ids())} or a method file (.toml)"
    )


def get_method(method: str | os.PathLike[str] | Method) -> Method:
    """Alias of :func:`load_method` (a controller, whatever its observer setting)."""
    return load_method(method)


def resolve_method(method_id: str | os.PathLike[str] | Method | MethodChoice) -> MethodChoice:
    """A controller x observer combination from its id (``pbf-noobs``, ``my.toml``, ...).

    A method file path takes its default observer; ``PATH-obs`` / ``PATH-noobs`` are not ids
    (choose the observer with the ``observer`` argument of the command or function).
    """
    if isinstance(method_id, MethodChoice):
        return method_id
    if isinstance(method_id, Method):
        return MethodChoice(method_id.name, method_id, method_id.default_observer)
    text = os.fspath(method_id)
    for suffix, observer in (("-noobs", False), ("-obs", True)):
        base = text.removesuffix(suffix)
        if base != text and base in BUILTIN_METHODS:
            method = load_method(base)
            if method.default_observer == observer:
                raise UserInputError(
                    f"unknown method {text!r}: {base!r} already has observer={observer} by "
                    f"default, so its id is {base!r}"
                )
            return MethodChoice(text, method, observer)
    method = load_method(text)
    return MethodChoice(method.name, method, method.default_observer)


def choice_id(method: Method, observer: bool) -> str:
    """The id of ``method`` with the observer setting ``observer``."""
    if observer == method.default_observer:
        return method.name
    return f"{method.name}-{'obs' if observer else 'noobs'}"


def method_ids() -> list[str]:
    """Every built-in controller x observer id, in report order."""
    out = []
    for name in BUILTIN_METHODS:
        default = builtin_specification(name).observer
        out += [name, f"{name}-{'noobs' if default else 'obs'}"]
    return out


def list_methods() -> list[tuple[str, str]]:
    """``(name, description)`` of the built-in controllers."""
    out = []
    for name in BUILTIN_METHODS:
        spec = builtin_specification(name)
        obs = "observer" if spec.observer else "no observer"
        out.append((name, f"{spec.label}: V = {spec.V}, n {spec.n}, default {obs}"))
    return out
