"""Files in and out: one bounded reader for every input file, and outputs that appear whole.

:func:`read_text` is the one reader of every file the toolkit takes from a user (case,
method, campaign, expectation and worst-case files, a campaign's parts): only a regular file
is opened (a FIFO, device, folder or socket is refused by its type before it is opened for
reading, so ``/dev/zero`` or a pipe cannot stall or exhaust the process), at most a stated
number of bytes is read, and the text must be UTF-8. :func:`parse_toml` and
:func:`parse_json` check nesting depth and the length of number literals *before* the parser
runs (so no input reaches its recursion or Python's 4300-digit integer limit), and every
failure is one line naming the file, the key and the reason (:class:`FileReadError`, or the
caller's own error class). What a reader needs to know about the kind of file it reads (how
messages name it, its size cap, its error class) is one :class:`InputKind`, defined once per
kind next to that kind's error class.

Outputs that appear whole or not at all: single files and whole output folders.

:func:`atomic_write` writes one file through a temporary file and a rename.
:func:`staged_output` is the one mechanism every command that writes a folder uses: the run
writes into a fresh staging folder next to the output folder, and only when it completed are
the staged entries swapped in, so an interrupted or failed run leaves the previous results
intact, never a mixture of two runs. :func:`check_output_dir` refuses an unusable folder
before any work without creating anything.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from .errors import UserInputError

__all__ = [
    "DEFAULT_KIND",
    "FileReadError",
    "InputKind",
    "MAX_INPUT_BYTES",
    "MAX_INPUT_NESTING",
    "MAX_NUMBER_DIGITS",
    "atomic_write",
    "builtin_descriptions",
    "check_output_dir",
    "check_regular_file",
    "parse_json",
    "parse_toml",
    "read_bytes",
    "read_json",
    "read_text",
    "read_toml",
    "staged_output",
    "to_jsonable",
    "write_json",
]

#: Default size cap of an input file [bytes].
MAX_INPUT_BYTES = 1_000_000
#: Deepest nesting of arrays and tables (TOML) or arrays and objects (JSON) accepted.
MAX_INPUT_NESTING = 32
#: Longest run of digits in a number literal accepted (Python refuses 4300 and more;
#: the schemas name a number beyond double range with its key).
MAX_NUMBER_DIGITS = 4000

ErrorFactory = Callable[[str, str, str], Exception]


class FileReadError(UserInputError):
    """An input file that cannot be read; the message names the file, the key and the reason."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source, self.key, self.reason = source, key, reason
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class InputKind:
    """A kind of input file, as its readers need it: its name, its size cap and its errors.

    Each kind (case, method, campaign and expectation files, a campaign's manifest) is one
    module constant next to its error class, handed to every reader of that kind
    (:func:`read_text` and the others).

    Attributes
    ----------
    what : str
        What the file is, for messages (``"method file"``).
    max_bytes : int
        Size cap [bytes]; a longer file (or one that grows while read) is refused.
    error : callable
        ``error(source, key, reason)`` builds the exception raised (default
        :class:`FileReadError`).
    """

    what: str
    max_bytes: int = MAX_INPUT_BYTES
    error: ErrorFactory = FileReadError


#: A file of no particular kind: ``"file"``, :data:`MAX_INPUT_BYTES`, :class:`FileReadError`.
DEFAULT_KIND = InputKind("file")


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _not_regular(mode: int, what: str) -> str:
    return f"is {_kind(mode)}, not a regular file (the {what} must be one)"


def check_regular_file(
    path: str | os.PathLike[str], kind: InputKind = DEFAULT_KIND, *, source: str | None = None
) -> os.stat_result:
    """Refuse ``path`` unless it is a regular file within ``kind.max_bytes``; nothing is opened.

    For a reader that opens the file itself (pyarrow reading a campaign's Parquet part):
    call this first, so a FIFO or device never reaches that reader. Parameters and errors as
    :func:`read_bytes`.

    Returns
    -------
    os.stat_result
        The file's ``stat``.
    """
    source = os.fspath(path) if source is None else source
    what, max_bytes, error = kind.what, kind.max_bytes, kind.error
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise error(source, "", f"no such {what}") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        reason = getattr(exc, "strerror", None) or str(exc)
        raise error(source, "", f"cannot read the {what}: {reason}") from None
    if not stat.S_ISREG(info.st_mode):
        raise error(source, "", _not_regular(info.st_mode, what))
    if info.st_size > max_bytes:
        raise error(source, "", f"{what} larger than {max_bytes} bytes ({info.st_size})")
    return info


def read_bytes(
    path: str | os.PathLike[str], kind: InputKind = DEFAULT_KIND, *, source: str | None = None
) -> bytes:
    """The bytes of a regular file of at most ``kind.max_bytes``, read with a bounded read.

    The path is examined with ``stat`` before anything is opened: a folder, FIFO, device or
    socket is refused by its type. The file is then opened non-blocking (a FIFO swapped in
    between cannot block the open) and examined again through the open descriptor.

    Parameters
    ----------
    path : path-like
        The file.
    kind : InputKind
        What the file is (for messages), its size cap [bytes] and the error class; a longer
        file (or one that grows while read) is refused.
    source : str, optional
        How the file is named in messages (default: the path).

    Raises
    ------
    Exception
        Built by ``kind.error`` for a missing, special, oversized or unreadable file.
    """
    source = os.fspath(path) if source is None else source
    check_regular_file(path, kind, source=source)
    what, max_bytes, error = kind.what, kind.max_bytes, kind.error
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)

    def unreadable(exc: OSError) -> Exception:
        return error(source, "", f"cannot read the {what}: {exc.strerror or exc}")

    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise unreadable(exc) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(source, "", _not_regular(info.st_mode, what))
        chunks: list[bytes] = []
        size = 0
        while True:
            chunk = os.read(fd, min(65536, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > max_bytes:
                raise error(source, "", f"{what} larger than {max_bytes} bytes")
    except OSError as exc:
        raise unreadable(exc) from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def read_text(
    path: str | os.PathLike[str], kind: InputKind = DEFAULT_KIND, *, source: str | None = None
) -> str:
    """The UTF-8 text of a regular file (see :func:`read_bytes`); a leading BOM is dropped.

    Parameters as :func:`read_bytes`; text that is not UTF-8 is refused through
    ``kind.error`` too, naming the line of the first bad byte.
    """
    source = os.fspath(path) if source is None else source
    raw = read_bytes(path, kind, source=source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise kind.error(
            source, "", f"not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line})"
        ) from None
    return text.removeprefix("\ufeff")


# Strings and comments are blanked out before brackets are counted: what is quoted does not
# nest. The alternatives are tried in order, so a triple quote wins over a single one.
_TOML_SKIP = re.compile(
    r'"""(?:[^"\\]|\\.|"(?!""))*"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*',
    re.DOTALL,
)
_JSON_SKIP = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = re.compile(r"[\[\]{}]")
_DIGITS = re.compile(r"[0-9][0-9_]{" + str(MAX_NUMBER_DIGITS) + ",}")


def _precheck(text: str, skip: re.Pattern[str], source: str, kind: str, max_depth: int,
              error: ErrorFactory) -> None:  # fmt: skip
    """Refuse text nested deeper than ``max_depth`` or with an over-long number, unparsed."""
    bare = skip.sub(" ", text)

    def refused(at: re.Match[str], reason: str) -> Exception:
        # the reason names what is refused, the line is where it starts
        line = bare.count("\n", 0, at.start()) + 1
        return error(source, "", f"invalid {kind}{reason} (line {line})")

    depth = 0
    for match in _BRACKETS.finditer(bare):
        if match.group() in "[{":
            depth += 1
            if depth > max_depth:
                raise refused(match, f": nested deeper than {max_depth} levels")
        else:
            depth = max(depth - 1, 0)
    # a dotted key nests one level per dot without a bracket (and tomllib builds it in
    # quadratic time): a chain of max_depth dots is refused as nesting too
    if kind == "TOML":
        chain = re.search(
            r"(?<![\w-])(?:[\w-]*+[ \t]*+\.[ \t]*+){" + str(max_depth) + r"}[\w-]", bare
        )
        if chain:
            raise refused(chain, f": a dotted key nested deeper than {max_depth} levels")
    long = _DIGITS.search(bare)
    if long:
        raise refused(long, f" value: a number of more than {MAX_NUMBER_DIGITS} digits")


def _depth_check(data: Any, source: str, max_depth: int, error: ErrorFactory) -> None:
    """Refuse parsed data nested deeper than ``max_depth`` (dotted keys nest without brackets);
    iterative, so it cannot recurse itself."""
    stack: list[tuple[Any, int, str]] = [(data, 0, "")]
    while stack:
        value, depth, key = stack.pop()
        if isinstance(value, Mapping):
            items = [(f"{key}.{k}" if key else str(k), v) for k, v in value.items()]
        elif isinstance(value, list):
            items = [(f"{key}[{i}]", v) for i, v in enumerate(value)]
        else:
            continue
        if depth + 1 > max_depth:
            raise error(source, key, f"nested deeper than {max_depth} levels")
        stack.extend((v, depth + 1, k) for k, v in items)


def _parse(text: str, kind: str, skip: re.Pattern[str], loads: Callable[[str], Any],
           syntax_error: type[Exception], detail: Callable[[Exception], str], source: str,
           max_depth: int, error: ErrorFactory) -> Any:  # fmt: skip
    """``loads(text)`` after :func:`_precheck`, then :func:`_depth_check`: a ``syntax_error``
    is reported with its message, an exhausted parser (recursion, memory, a value it refuses)
    with ``detail(exc)``."""
    text = text.removeprefix("\ufeff")
    _precheck(text, skip, source, kind, max_depth, error)
    try:
        data = loads(text)
    except syntax_error as exc:
        raise error(source, "", f"invalid {kind}: {exc}") from None
    except (RecursionError, ValueError, MemoryError) as exc:
        raise error(source, "", f"invalid {kind}: {detail(exc)}") from None
    _depth_check(data, source, max_depth, error)
    return data


def parse_toml(
    text: str,
    *,
    source: str = "<string>",
    max_depth: int = MAX_INPUT_NESTING,
    error: ErrorFactory = FileReadError,
) -> dict[str, Any]:
    """TOML text as data; nesting and number length are checked before the parser runs."""
    import tomllib

    return _parse(text, "TOML", _TOML_SKIP, tomllib.loads, tomllib.TOMLDecodeError,
                  lambda exc: type(exc).__name__, source, max_depth, error)  # fmt: skip


def builtin_descriptions(names: Iterable[str], text: Callable[[str], str]) -> list[tuple[str, str]]:
    """``(name, description)`` of shipped TOML files, ``text(name)`` the text of each: its
    ``description``, or its ``title`` where it has none (``""`` where it has neither)."""
    import tomllib

    out = []
    for name in names:
        data = tomllib.loads(text(name))
        out.append((name, str(data.get("description") or data.get("title", ""))))
    return out


def _json_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def parse_json(
    text: str,
    *,
    source: str = "<string>",
    max_depth: int = MAX_INPUT_NESTING,
    error: ErrorFactory = FileReadError,
) -> Any:
    """JSON text as data; nesting and number length are checked before the parser runs, and
    ``NaN``/``Infinity`` are refused."""
    return _parse(text, "JSON", _JSON_SKIP, lambda t: json.loads(t, parse_constant=_json_constant),
                  json.JSONDecodeError, lambda exc: str(exc)[:120] or type(exc).__name__, source,
                  max_depth, error)  # fmt: skip


def read_toml(
    path: str | os.PathLike[str],
    kind: InputKind = DEFAULT_KIND,
    *,
    max_depth: int = MAX_INPUT_NESTING,
    source: str | None = None,
) -> dict[str, Any]:
    """A TOML file through :func:`read_text` and :func:`parse_toml`.

    Parameters as :func:`read_bytes`; ``max_depth`` is the deepest nesting accepted.
    """
    return _read_parsed(parse_toml, path, kind, max_depth, source)


def read_json(
    path: str | os.PathLike[str],
    kind: InputKind = DEFAULT_KIND,
    *,
    max_depth: int = MAX_INPUT_NESTING,
    source: str | None = None,
) -> Any:
    """A JSON file through :func:`read_text` and :func:`parse_json`.

    Parameters as :func:`read_toml`.
    """
    return _read_parsed(parse_json, path, kind, max_depth, source)


def _read_parsed(parse: Callable[..., Any], path: str | os.PathLike[str], kind: InputKind,
                 max_depth: int, source: str | None) -> Any:  # fmt: skip
    """``parse`` (:func:`parse_toml` or :func:`parse_json`) of the text :func:`read_text`
    reads, both naming the file ``source`` (default: the path)."""
    source = os.fspath(path) if source is None else source
    text = read_text(path, kind, source=source)
    return parse(text, source=source, max_depth=max_depth, error=kind.error)


def atomic_write(
    path: str | Path,
    writer: Callable[[IO], None],
    *,
    binary: bool = False,
    mode: int | None = None,
) -> Path:
    """Write a file through ``writer(handle)`` into a temporary file, then rename it.

    A failure while writing leaves no partial file behind: the temporary file is
    removed and ``path`` keeps its previous content (or stays absent). The file gets
    permission bits ``mode``, by default those a plain ``open()`` would give it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        kwargs = {} if binary else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, "wb" if binary else "w", **kwargs) as fh:
            writer(fh)
        # mkstemp creates the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp, 0o666 & ~_umask() if mode is None else mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def check_output_dir(path: str | Path) -> Path:
    """Refuse an output folder that cannot be written, before any work; create nothing.

    The folder may exist (a directory) or not; then its nearest existing parent must be a
    writable directory. Nothing is created, so a rejected command leaves no folder behind.

    Raises
    ------
    UserInputError
        Naming the folder and why it cannot be used.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserInputError(f"output folder {path} exists and is not a folder")
    probe = path if path.exists() else path.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise UserInputError(f"output folder {path} cannot be created: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UserInputError(f"output folder {path} cannot be written: {probe} is not writable")
    if path.exists() and not os.access(path.parent, os.W_OK | os.X_OK):
        raise UserInputError(
            f"output folder {path} cannot be replaced: {path.parent} is not writable"
        )
    return path


@contextlib.contextmanager
def staged_output(path: str | Path) -> Iterator[Path]:
    """A fresh staging folder whose entries replace those of ``path`` when the block ends.

    The block writes every output into the yielded folder (created next to ``path``, on
    the same file system). When it ends normally, the staged folder takes the place of
    ``path`` by renames; entries of ``path`` the run did not write (another command's
    outputs, such as ``reports/paper`` inside ``reports``) are carried over. When the block
    raises (a failed run, Ctrl-C), the staging folder is removed and ``path`` is untouched;
    folders created for it are removed again.

    Yields
    ------
    Path
        The staging folder.
    """
    path = Path(path)
    check_output_dir(path)
    parent = path.parent
    created: list[Path] = []
    probe = parent
    while not probe.exists():
        created.append(probe)
        probe = probe.parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.staging-", dir=parent))
    try:
        os.chmod(staging, 0o777 & ~_umask())
        yield staging
        _publish(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        for folder in created:  # innermost first
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _publish(staging: Path, path: Path) -> None:
    """Swap ``staging`` in for ``path``, keeping the entries of ``path`` it does not hold."""
    if not path.exists():
        os.rename(staging, path)
        return
    written = set(os.listdir(staging))
    for entry in os.listdir(path):
        if entry not in written:
            os.rename(path / entry, staging / entry)
    old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
    os.rmdir(old)
    os.rename(path, old)
    try:
        os.rename(staging, path)
    except BaseException:
        os.rename(old, path)
        raise
    shutil.rmtree(old, ignore_errors=True)


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars and arrays to plain JSON data; non-finite floats become None."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if np.isfinite(v) else None
    return value


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; NaN and inf are never written."""
    text = json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(text))
