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
files only; ``--resume`` reads them and runs the missing tasks.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import UserInputError
from ..files import write_json

__all__ = [
    "PARTS",
    "part_path",
    "write_part",
    "read_parts",
    "write_results",
    "check_folder",
    "prepare_folder",
]

PARTS = "parts"
MANIFEST = "manifest.json"
RESULTS = "results.parquet"
_KEY_COLUMNS = ("phase", "method", "member")


def part_path(out: Path, phase: str, method: str, first: int) -> Path:
    """Path of the part file of the task whose first member is ``first``."""
    return out / PARTS / f"{phase}-{method}-{first:07d}.parquet"


def _write_table(path: Path, table: pa.Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _table(rows: list[dict[str, Any]]) -> pa.Table:
    columns = list(rows[0])
    return pa.table({c: [r[c] for r in rows] for c in columns})


def write_part(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write the rows of one finished task, atomically."""
    _write_table(path, _table(rows))


def read_parts(out: Path) -> dict[tuple[str, str, int], dict[str, Any]]:
    """Every row on disk, keyed ``(phase, method, member)``."""
    rows: dict[tuple[str, str, int], dict[str, Any]] = {}
    folder = out / PARTS
    if not folder.is_dir():
        return rows
    for path in sorted(folder.glob("*.parquet")):
        for row in pq.read_table(path).to_pylist():
            rows[(row["phase"], row["method"], int(row["member"]))] = row
    return rows


def write_results(out: Path, rows: Iterable[dict[str, Any]]) -> Path:
    """``results.parquet``: all rows sorted by phase, method and member."""
    ordered = sorted(rows, key=lambda r: tuple(r[k] for k in _KEY_COLUMNS))
    path = out / RESULTS
    _write_table(path, _table(ordered))
    return path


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
    if existing.is_file():
        try:
            old = json.loads(existing.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise UserInputError(f"{existing}: unreadable manifest ({exc})") from None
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
