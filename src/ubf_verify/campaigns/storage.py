"""Campaign results on disk: Parquet part files that appear whole, and resuming from them.

Layout of a campaign folder::

    campaign.toml          the campaign file as given
    manifest.json          name, mode, fingerprint of everything that decides the results
    parts/<phase>-<method>-<first member>.parquet
                           one file per finished task, written atomically
    results.parquet        every row, sorted (phase, method, member), once the campaign ends
    summary.json, report.md, report.html, figures/, worst-<method>.toml

A row is one member and one method (a tidy table): ``phase``, ``method``, ``member``,
the point (``u_<dimension>`` unit coordinates and ``<dimension>`` values) and the
outcome of :func:`ubf_verify.campaigns.robustness.member_row`. A part file is written to
a temporary name and renamed, so a campaign killed at any moment leaves whole part
files only; ``--resume`` reads them and runs the missing tasks. The folder is written
as ``<out>.staging`` and renamed to ``<out>`` when complete (:mod:`.folder`).

Part files are read back defensively (:func:`read_parts`): a part that is not a regular
file, is larger than :data:`MAX_PART_BYTES`, does not parse as Parquet, or whose rows do
not fit its name (phase, method, members) or lack the key columns, is named, removed
and its members are simulated again.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import UserInputError
from ..files import InputKind, atomic_write, read_json, write_json

__all__ = [
    "PARTS",
    "part_path",
    "write_part",
    "read_parts",
    "write_results",
    "check_folder",
    "prepare_folder",
    "check_stage",
    "prepare_stage",
    "read_manifest",
    "discard_part",
    "MAX_PART_BYTES",
]

PARTS = "parts"
MANIFEST = "manifest.json"
RESULTS = "results.parquet"
_KEY_COLUMNS = ("phase", "method", "member")
#: Largest part file read back [bytes]: a part holds one task (at most 256 members of a
#: few dozen columns), some kilobytes; anything far larger is not one of ours.
MAX_PART_BYTES = 16 * 2**20
#: Largest manifest read back [bytes].
MAX_MANIFEST_BYTES = 2**20
_PART_NAME = re.compile(r"^(?P<phase>[a-z]+)-(?P<method>.+)-(?P<first>[0-9]{7,})\.parquet$")
_MAX_TASK = 256


def _manifest_error(source: str, key: str, reason: str) -> UserInputError:
    return UserInputError(f"{source}: unreadable manifest: {reason}")


#: A campaign folder's manifest, as the bounded reader reads it.
_MANIFEST_FILE = InputKind("manifest", MAX_MANIFEST_BYTES, _manifest_error)


def part_path(out: Path, phase: str, method: str, first: int) -> Path:
    """Path of the part file of the task whose first member is ``first``."""
    return out / PARTS / f"{phase}-{method}-{first:07d}.parquet"


def _write_table(path: Path, table: pa.Table) -> None:
    atomic_write(path, lambda fh: pq.write_table(table, fh), binary=True, mode=0o644)


def _table(rows: list[dict[str, Any]]) -> pa.Table:
    columns = list(rows[0])
    return pa.table({c: [r[c] for r in rows] for c in columns})


def write_part(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write the rows of one finished task, atomically."""
    _write_table(path, _table(rows))


def _regular(path: Path, cap: int) -> str | None:
    """Why ``path`` cannot be read as one of the folder's files, or ``None``."""
    try:
        st = os.lstat(path)
    except OSError as exc:
        return f"cannot be inspected ({exc.strerror})"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file"
    if st.st_size > cap:
        return f"is {st.st_size} bytes, more than {cap}"
    if st.st_size == 0:
        return "is empty"
    return None


def _part_rows(path: Path, methods: dict[str, str] | None) -> tuple[list[dict], str | None]:
    """The rows of one part file, or the reason it is discarded."""
    why = _regular(path, MAX_PART_BYTES)
    if why is not None:
        return [], why
    name = _PART_NAME.match(path.name)
    if name is None:
        return [], "its name is not <phase>-<method>-<first member>.parquet"
    try:
        rows = pq.read_table(path).to_pylist()
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many kinds on a broken file
        return [], f"is not a readable Parquet file ({type(exc).__name__})"
    if not rows or len(rows) > _MAX_TASK:
        return [], f"holds {len(rows)} rows, not 1 to {_MAX_TASK}"
    first = int(name["first"])
    for i, row in enumerate(rows):
        phase, method, member = row.get("phase"), row.get("method"), row.get("member")
        if not (isinstance(phase, str) and isinstance(method, str) and isinstance(member, int)
                and not isinstance(member, bool)):  # fmt: skip
            return [], f"row {i} lacks the key columns phase, method, member"
        label = methods.get(method) if methods is not None else name["method"]
        if phase != name["phase"] or label != name["method"] or member != first + i:
            return [], f"row {i} ({phase}, {method}, member {member}) does not fit its name"
        rho = row.get("rho")
        if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not math.isfinite(rho):
            return [], f"row {i} has no finite rho"
    return rows, None


def read_parts(
    out: Path,
    methods: dict[str, str] | None = None,
    discard: Callable[[str], None] | None = None,
) -> dict[tuple[str, str, int], dict[str, Any]]:
    """Every row on disk, keyed ``(phase, method, member)``.

    Parameters
    ----------
    out : Path
        The campaign folder (or its staging folder).
    methods : dict, optional
        ``{method id: file label}`` of the campaign; a part of another method is discarded.
    discard : callable, optional
        Called with one line per part discarded (see the module docstring); the part is
        removed so that its members run again.
    """
    rows: dict[tuple[str, str, int], dict[str, Any]] = {}
    folder = out / PARTS
    if not folder.is_dir() or folder.is_symlink():
        return rows
    for path in sorted(folder.glob("*.parquet")):
        got, why = _part_rows(path, methods)
        if why is not None:
            with contextlib.suppress(OSError):
                path.unlink()
            if discard is not None:
                discard(f"discarded part {path} ({why}); its members run again")
            continue
        for row in got:
            rows[(row["phase"], row["method"], int(row["member"]))] = row
    return rows


def discard_part(out: Path, phase: str, label: str, first: int) -> Path:
    """Remove the part file of a task (its rows are wrong for this campaign)."""
    path = part_path(out, phase, label, first)
    with contextlib.suppress(OSError):
        path.unlink()
    return path


def write_results(out: Path, rows: Iterable[dict[str, Any]]) -> Path:
    """``results.parquet``: all rows sorted by phase, method and member."""
    ordered = sorted(rows, key=lambda r: tuple(r[k] for k in _KEY_COLUMNS))
    path = out / RESULTS
    _write_table(path, _table(ordered))
    return path


def read_manifest(path: Path) -> dict[str, Any]:
    """The manifest of a campaign folder (a regular file of at most 1 MiB, a JSON object),
    through the one bounded reader (:func:`ubf_verify.files.read_json`)."""
    old = read_json(path, _MANIFEST_FILE)
    if not isinstance(old, dict):
        raise UserInputError(f"{path}: unreadable manifest (not a JSON object)")
    return old


def check_folder(out: Path, manifest: dict[str, Any], resume: bool) -> None:
    """Refuse a folder that cannot take this campaign, without writing anything.

    Raises
    ------
    UserInputError
        If the folder holds results and ``resume`` is not set, if it holds results of a
        different campaign, or if it is not a folder.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserInputError(f"output folder {out} exists and is not a folder")
    existing = out / MANIFEST
    if existing.exists() or existing.is_symlink():
        old = read_manifest(existing)
        if not resume:
            raise UserInputError(
                f"output folder {out} already holds a campaign; pass --resume to continue it "
                "or choose another --out"
            )
        if old.get("fingerprint") != manifest["fingerprint"]:
            raise UserInputError(
                f"output folder {out} holds a different campaign ({old.get('name')!r}, other "
                "settings); --resume needs the same campaign file and settings"
            )
    elif out.is_dir() and any(out.iterdir()):
        raise UserInputError(f"output folder {out} is not empty and holds no campaign")
    parent = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserInputError(f"output folder {out} cannot be created or written ({parent})")


def prepare_folder(out: Path, manifest: dict[str, Any], text: str, resume: bool) -> None:
    """Create (or, with ``resume``, reopen) a campaign folder; see :func:`check_folder`."""
    out = Path(out)
    check_folder(out, manifest, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserInputError(f"output folder {out} cannot be created: {exc.strerror}") from None
    (out / PARTS).mkdir(exist_ok=True)
    for stale in (out / PARTS).glob(".*.tmp"):
        stale.unlink()
    existing = out / MANIFEST
    if not existing.is_file():
        (out / "campaign.toml").write_text(text, encoding="utf-8")
        write_json(existing, manifest)


def check_stage(out: Path, stage: Path, manifest: dict[str, Any], resume: bool) -> str:
    """How a run of this campaign starts, refusing what it cannot take; writes nothing.

    Returns ``"continue"`` (``--resume`` of the interrupted run in ``stage``), ``"copy"``
    (``--resume`` of the finished campaign in ``out``: it is copied into ``stage``) or
    ``"new"``.
    """
    check_folder(out, manifest, resume)
    if stage.exists() or stage.is_symlink():
        if stage.is_symlink() or not stage.is_dir():
            raise UserInputError(f"staging folder {stage} exists and is not a folder")
        if not resume:
            raise UserInputError(
                f"an interrupted run of a campaign is in {stage}; pass --resume to continue "
                "it, or remove that folder"
            )
        if not (stage / MANIFEST).exists():
            raise UserInputError(f"staging folder {stage} holds no campaign; remove it")
        check_folder(stage, manifest, True)
        return "continue"
    if resume and (out / MANIFEST).exists():
        return "copy"
    return "new"


def prepare_stage(
    out: Path, stage: Path, manifest: dict[str, Any], text: str, how: str
) -> None:
    """Make ``stage`` ready to take the runs (see :func:`check_stage` for ``how``).

    A new staging folder is built under a temporary name and renamed, so a staging
    folder always holds its campaign file and manifest.
    """
    if how == "continue":
        for stale in (stage / PARTS).glob(".*.tmp"):
            stale.unlink()
        (stage / PARTS).mkdir(exist_ok=True)
        return
    fresh = Path(tempfile.mkdtemp(prefix=f".{stage.name}-", dir=stage.parent))
    try:
        if how == "copy":
            fresh.rmdir()
            shutil.copytree(out, fresh, symlinks=True)
        else:
            (fresh / "campaign.toml").write_text(text, encoding="utf-8")
            write_json(fresh / MANIFEST, manifest)
        (fresh / PARTS).mkdir(exist_ok=True)
        os.chmod(fresh, 0o755)
        os.replace(fresh, stage)
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise
