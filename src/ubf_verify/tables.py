"""The one schema mechanism of the input files: case, method and campaign files.

Each table of a file is described once, as a :class:`Table` of :class:`Key` entries in the
order they are written: a key's converter (type and checks), whether it is required, its
default (a value, or :class:`Derived` from keys read before it) and older spellings it
accepts (:attr:`Table.aliases`). A :class:`Reader` reads a parsed file (the bounded
reader :func:`ubf_verify.files.parse_toml` stays in front of it) against those
descriptions, and every error it raises is one line::

    file: dotted.key: reason

with dotted keys that carry list indices (``constraints.lower[1]``, ``methods[0]``) and,
for a misspelt key or value, the one "did you mean" of :func:`ubf_verify.errors.suggest`.
The wording of each kind of error is defined here once:

- ``unknown key 'k' (did you mean 'x'?); valid keys here: a, b``
- ``missing required key``
- ``expected a number, got string '3'`` (the TOML kind of the value, then the value)
- ``unknown value 'v' (did you mean 'w'?); choose one of a, b``
- ``must lie in [lo, hi], got v``

What depends on the content (one table or another by a mode, a preset or every
coefficient, a check across keys) stays in the code of each file kind, reading through
the same :class:`Reader`. A value given on the command line in place of a file key is
named by its option (:attr:`Reader.options`): ``--budget: must lie in [1, 1000000], got 0
(file.toml)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputFileError, shown_source, suggest

__all__ = [
    "Converter",
    "Derived",
    "InputFileError",
    "Key",
    "Reader",
    "Table",
    "choice",
    "kind",
    "shown",
    "subtable",
]

_SHOWN_CHARS = 60


def kind(value: Any) -> str:
    """TOML-flavoured name of a value's type, for messages (``string``, ``table``, ...)."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, (int, float)):
        return "number"
    return type(value).__name__


def shown(value: Any) -> str:
    """``repr(value)`` cut to a readable length for messages."""
    try:
        text = repr(value)
    except ValueError:  # an integer beyond sys.get_int_max_str_digits()
        return f"<integer of {value.bit_length()} bits>"
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def _got(value: Any) -> str:
    return f"got {kind(value)} {shown(value)}"


Converter = Callable[["Reader", Any, str], Any]


@dataclass(frozen=True)
class Derived:
    """A default computed from the keys of the same table read before it.

    Attributes
    ----------
    value : callable
        ``value(values)`` with ``values`` the converted keys so far (a dict) gives the
        default.
    """

    value: Callable[[dict[str, Any]], Any]


_NO_DEFAULT = object()


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes
    ----------
    name : str
        The key as written in the file.
    convert : callable or None
        ``convert(reader, value, dotted_key)`` checks and converts the file's value
        (raising through ``reader.error``); ``None`` keeps the value as it is.
    required : bool
        Whether the key must be given.
    default : object
        The value of an optional key that is absent: a plain value (not converted), a
        :class:`Derived`, or nothing (the key is then absent from what is read).
    """

    name: str
    convert: Converter | None = None
    required: bool = False
    default: Any = _NO_DEFAULT


@dataclass(frozen=True)
class Table:
    """The keys of one table, in the order they are written.

    Attributes
    ----------
    keys : tuple of Key
        Every key the table accepts.
    aliases : (tuple of str, str) or None
        Older spellings: ``((old keys...), note)``, the old keys in the order of the first
        keys of :attr:`keys` they stand for (read as those), and the note a table mixing
        both spellings is refused with.
    """

    keys: tuple[Key, ...]
    aliases: tuple[tuple[str, ...], str] | None = None
    _index: dict[str, Key] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {key.name: key for key in self.keys})

    @property
    def names(self) -> tuple[str, ...]:
        """The keys' names, in order."""
        return tuple(self._index)

    def __getitem__(self, name: str) -> Key:
        return self._index[name]


def choice(options: tuple[str, ...]) -> Converter:
    """A converter accepting one of the strings ``options``."""
    return lambda reader, value, key: reader.string(value, key, options)


def subtable(spec: Table) -> Converter:
    """A converter reading a nested table against ``spec`` (:meth:`Reader.read`)."""
    return lambda reader, value, key: reader.read(reader.as_table(value, key), spec, f"{key}.")


class Reader:
    """Reads the tables of one file, raising every error as ``error(source, key, reason)``.

    Parameters
    ----------
    source : str
        The file (or origin label) named in messages.
    error : type of InputFileError
        The exception of this kind of file (:class:`~ubf_verify.case.CaseError`, ...).
    options : mapping of str to str, optional
        ``{dotted key: command-line option}`` for values given on the command line in
        place of the file's: their errors name the option, with the file in brackets.
    """

    def __init__(
        self,
        source: str,
        error: type[InputFileError],
        options: Mapping[str, str] | None = None,
    ) -> None:
        self.source = source
        self.error_type = error
        self.options = dict(options or {})

    # ---------------------------------------------------------------- errors

    def error(self, key: str, reason: str) -> InputFileError:
        """The error of ``key`` (named by its option if the command line gave it)."""
        if key in self.options:
            where = shown_source(self.source, self.error_type.what)
            return self.error_type("", self.options[key], f"{reason} ({where})")
        return self.error_type(self.source, key, reason)

    @contextmanager
    def nested(self) -> Iterator[None]:
        """Relabel errors of this kind raised by nested constructors with this file's source."""
        try:
            yield
        except self.error_type as exc:
            if exc.source == self.source:
                raise
            raise self.error_type(self.source, exc.key, exc.reason) from None

    # ---------------------------------------------------------------- tables

    def as_table(self, value: Any, key: str) -> Mapping[str, Any]:
        """``value``, which must be a table (``key`` is its dotted path)."""
        if not isinstance(value, Mapping):
            raise self.error(key, f"expected a table [{key}], {_got(value)}")
        return value

    def table(self, data: Mapping[str, Any], name: str, prefix: str = "") -> Mapping[str, Any]:
        """The table ``data[name]`` (an absent one is empty); ``prefix`` is ``data``'s path."""
        return self.as_table(data.get(name, {}), prefix + name)

    def check(self, table: Mapping[str, Any], spec: Table, prefix: str = "") -> Mapping[str, Any]:
        """``table`` with unknown keys refused, required ones present, aliases renamed.

        ``prefix`` is the table's dotted path with its trailing dot (``""`` at the top).
        Unknown keys are reported in the order written, then missing ones in the order of
        ``spec``.
        """
        table = self._renamed(table, spec, prefix)
        valid = spec.names
        for key in table:
            if key not in spec._index:
                raise self.error(
                    prefix + str(key),
                    f"unknown key {shown(key)}{suggest(key, valid)}; valid keys here: "
                    f"{', '.join(valid)}",
                )
        for key in spec.keys:
            if key.required and key.name not in table:
                raise self.error(prefix + key.name, "missing required key")
        return table

    def _renamed(self, table: Mapping[str, Any], spec: Table, prefix: str) -> Mapping[str, Any]:
        if spec.aliases is None:
            return table
        old_keys, note = spec.aliases
        old = [key for key in old_keys if key in table]
        if not old:
            return table
        current = spec.names[: len(old_keys)]
        new = [key for key in current if key in table]
        if new:
            raise self.error(prefix + old[0], f"mixes the keys {', '.join(old + new)}; {note}")
        rename = dict(zip(old_keys, current, strict=True))
        return {rename.get(key, key): value for key, value in table.items()}

    def read(self, table: Mapping[str, Any], spec: Table, prefix: str = "") -> dict[str, Any]:
        """The keys of ``table`` checked (:meth:`check`) and converted, in the order of ``spec``.

        An absent optional key takes its default (a :class:`Derived` one computed from the
        keys before it) or is left out when it has none.
        """
        table = self.check(table, spec, prefix)
        values: dict[str, Any] = {}
        for key in spec.keys:
            if key.name in table:
                value = table[key.name]
                if key.convert is not None:
                    value = key.convert(self, value, prefix + key.name)
                values[key.name] = value
            elif isinstance(key.default, Derived):
                values[key.name] = key.default.value(values)
            elif key.default is not _NO_DEFAULT:
                values[key.name] = key.default
        return values

    # ---------------------------------------------------------------- values

    def string(self, value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
        """A string (one of ``choices`` when given)."""
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, {_got(value)}")
        if choices is not None and value not in choices:
            raise self.error(
                key,
                f"unknown value {shown(value)}{suggest(value, choices)}; choose one of "
                f"{', '.join(choices)}",
            )
        return value

    def boolean(self, value: Any, key: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, (bool, np.bool_)):
            raise self.error(key, f"expected a boolean, {_got(value)}")
        return bool(value)

    def real(self, value: Any, key: str) -> float:
        """A finite real number (integers accepted; booleans and strings refused)."""
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise self.error(key, f"expected a number, {_got(value)}")
        if isinstance(value, complex | np.complexfloating):
            raise self.error(key, f"expected a real number, got {value!r}")
        try:
            number = float(value)
        except OverflowError:
            raise self.error(
                key, f"number {shown(value)} is beyond the range of a double (1.8e308)"
            ) from None
        if not math.isfinite(number):
            raise self.error(key, f"must be finite, got {value!r}")
        return number

    def positive(self, value: Any, key: str) -> float:
        """A finite number > 0."""
        number = self.real(value, key)
        if number <= 0:
            raise self.error(key, f"must be positive, got {number!r}")
        return number

    def integer(self, value: Any, key: str, lo: int, hi: int) -> int:
        """An integer in ``[lo, hi]``."""
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise self.error(key, f"expected an integer, {_got(value)}")
        if not lo <= value <= hi:
            raise self.error(key, f"must lie in [{lo}, {hi}], got {shown(value)}")
        return int(value)

    def unit(self, value: Any, key: str) -> float:
        """A number in the open interval (0, 1)."""
        number = self.real(value, key)
        if not 0.0 < number < 1.0:
            raise self.error(key, f"must lie in the open interval (0, 1), got {number!r}")
        return number

    def vector(
        self, value: Any, key: str, positive: bool = True,
        axes: tuple[str, ...] = ("x", "y", "psi"),
    ) -> tuple[float, float, float]:  # fmt: skip
        """Three finite numbers, one per axis (each > 0 when ``positive``)."""
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise self.error(key, f"expected a list of 3 numbers, {_got(value)}")
        if len(value) != 3:
            raise self.error(
                key, f"expected exactly 3 entries ({', '.join(axes)}), got {len(value)}"
            )
        out = tuple(self.real(v, f"{key}[{i}]") for i, v in enumerate(value))
        if positive and any(v <= 0 for v in out):
            raise self.error(key, f"entries must be positive, got {list(out)}")
        return out  # type: ignore[return-value]

    def range(self, value: Any, key: str, lo_min: float | None = None) -> tuple[float, float]:
        """A range ``[lo, hi]`` with ``lo < hi`` (and ``lo >= lo_min`` when given)."""
        if not isinstance(value, (list, tuple)):
            raise self.error(key, f"expected a range [lo, hi], {_got(value)}")
        if len(value) != 2:
            what = "an empty range" if not value else f"{len(value)} entries"
            raise self.error(key, f"expected a range [lo, hi] of 2 numbers, got {what}")
        lo, hi = (self.real(v, f"{key}[{i}]") for i, v in enumerate(value))
        if lo > hi:
            raise self.error(key, f"lo > hi in [{lo:g}, {hi:g}]; write the range as [lo, hi]")
        if lo == hi:
            raise self.error(
                key, f"empty range [{lo:g}, {hi:g}] (lo == hi); leave the key out to keep it fixed"
            )
        if lo_min is not None and lo < lo_min:
            raise self.error(key, f"lo must be >= {lo_min:g}, got {lo:g}")
        return lo, hi
