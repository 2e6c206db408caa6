"""``reproduce`` keeps the record: a clean ``git status`` after a rerun on any CPU.

Another CPU moves the last digits of a run (README, "Reproducibility across CPUs"). That is
simulated here by perturbing the record's ``metrics.json`` within the tolerance: a rerun
must leave every file byte for byte as the record has it (``git status --porcelain`` empty)
and say that it agrees; a record perturbed beyond the tolerance is rewritten, and the
command names what moved; ``--force`` rewrites an agreeing record.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from typer.testing import CliRunner

from ubf_verify.cli import app
from ubf_verify.reproduce import RECORD_ATOL, RECORD_RTOL, record_differences

T_FINAL = "2"  # [s] a short horizon: the record logic does not depend on it
GIT = shutil.which("git")


def _reproduce(out, *extra):
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--t-final", T_FINAL, *extra])
    assert res.exit_code == 0, res.output
    return res.output


def _scale_first_float(record: dict, factor: float) -> str:
    """Multiply one tail RMS value of the record by ``factor``; returns its path."""
    record["runs"][0]["rms_tail"][0] *= factor
    return "runs[0].rms_tail[0]"


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    out = tmp_path_factory.mktemp("record") / "paper"
    _reproduce(out)
    return out


def _snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_agreement_within_tolerance_keeps_the_record_bytes(record, tmp_path):
    if GIT is None:
        pytest.skip("git is not installed")
    repo = tmp_path / "repo"
    shutil.copytree(record, repo / "paper")
    path = repo / "paper" / "metrics.json"
    data = json.loads(path.read_text())
    _scale_first_float(data, 1.0 + 0.5 * RECORD_RTOL)  # "another CPU": within the tolerance
    path.write_text(json.dumps(data, indent=2) + "\n")
    def git(*a):
        return subprocess.run([GIT, "-C", str(repo), *a], check=True, capture_output=True,
                              text=True).stdout  # fmt: skip
    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "record")
    before = _snapshot(repo / "paper")
    output = _reproduce(repo / "paper")
    assert "agrees with the record" in output and "kept 7 files" in output, output
    assert _snapshot(repo / "paper") == before
    assert git("status", "--porcelain") == ""


def test_a_record_beyond_tolerance_is_rewritten_and_the_move_named(record, tmp_path):
    out = tmp_path / "paper"
    shutil.copytree(record, out)
    data = json.loads((out / "metrics.json").read_text())
    where = _scale_first_float(data, 1.01)
    (out / "metrics.json").write_text(json.dumps(data, indent=2) + "\n")
    output = _reproduce(out)
    assert "moved beyond" in output and where in output, output
    assert (out / "metrics.json").read_bytes() == (record / "metrics.json").read_bytes()


def test_force_rewrites_an_agreeing_record(record, tmp_path):
    out = tmp_path / "paper"
    shutil.copytree(record, out)
    (out / "README.md").write_text("edited\n")
    output = _reproduce(out, "--force")
    assert "rewrote it anyway (--force)" in output, output
    assert (out / "README.md").read_bytes() == (record / "README.md").read_bytes()


def test_record_differences_compares_numbers_within_tolerance_and_the_rest_exactly():
    old = {"a": [1.0, 2.0], "b": "x", "c": True, "versions": {"numpy": "1"}}
    assert record_differences(
        {"a": [1.0 + 0.5 * RECORD_RTOL, 2.0 + 0.5 * RECORD_ATOL], "b": "x", "c": True,
         "versions": {"numpy": "2"}}, old) == []  # fmt: skip
    moved = record_differences({"a": [1.1, 2.0], "b": "y", "c": True}, old)
    assert moved == ["a[0]: 1.0 -> 1.1", "b: 'x' -> 'y'"]
    assert record_differences({"a": [1.0], "b": "x", "c": True}, old) == ["a: 2 entries -> 1"]
