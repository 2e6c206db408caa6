"""Hostile command lines: one line and exit 2 for bad input, whole output folders or none.

Also: write failures on stdout, the caps on samples, steps and examples, and results that
are the same for a seed in two separate processes.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ubf_verify.cli import app
from ubf_verify.files import staged_output

runner = CliRunner()
SRC = str(Path(__file__).resolve().parents[1] / "src")


def _one_line_refusal(args, fragment):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert fragment in lines[0]
    return lines[0]


# ---- bad choices and options are one line -------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["simulate", "--case", "paper", "--method", "foo"], "unknown method 'foo'"),
        (["simulate", "--case", "paper", "--bogus"], "No such option: --bogus"),
        (["simulate"], "Missing option '--case'"),
        (["check", "--barrier", "nope"], "unknown barrier 'nope'"),
        (["bench", "--n-memory", "1000000000"], "--n-memory"),
    ],
)
def test_bad_choices_are_one_line(args, fragment):
    _one_line_refusal(args, fragment)


# ---- caps ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["simulate", "--case", "paper", "--dt", "1e-7"], "more than the limit of 200001"),
        (["simulate", "--case", "paper", "--t-final", "1e7"], "output samples"),
        (["simulate", "--case", "paper", "--t-final", "1e7", "--dt", "100"], "max_steps"),
        (["simulate", "--case", "paper", "--t-final", "1e308"], "exceeds 1e+09 in magnitude"),
        (["simulate", "--case", "paper", "--rtol", "1e-300"], "2.22e-14"),
        (["check", "--examples", "1000000000"], "[1, 10000]"),
    ],
)
def test_caps_refuse_before_any_work(args, fragment):
    _one_line_refusal(args, fragment)


# ---- output folders: whole or nothing -----------------------------------------------------


def test_a_rejected_command_creates_no_output_folder(tmp_path):
    out = tmp_path / "new" / "run"
    _one_line_refusal(["simulate", "--case", "paper", "--dt", "1e-7", "--out", str(out)],
                      "output samples")  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_simulate_out_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    (out / "notes.txt").write_text("kept")
    result = runner.invoke(app, ["simulate", "--case", "paper", "--t-final", "1", "--out",
                                 str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert json.loads((out / "metrics.json").read_text())["case"] == "paper"
    assert (out / "notes.txt").read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_failing_run_leaves_the_previous_results_intact(tmp_path):
    out = tmp_path / "reports"
    out.mkdir()
    (out / "metrics.json").write_text("old metrics")
    (out / "report.md").write_text("old report")
    with pytest.raises(KeyboardInterrupt):
        with staged_output(out) as stage:
            (stage / "fig1.png").write_text("new figure")
            (stage / "metrics.json").write_text("half")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.md"]
    assert (out / "metrics.json").read_text() == "old metrics"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]


def test_staged_output_creates_missing_parents_only_on_success(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(RuntimeError):
        with staged_output(out) as stage:
            (stage / "x").write_text("1")
            raise RuntimeError("failed run")
    assert list(tmp_path.iterdir()) == []
    with staged_output(out) as stage:
        (stage / "x").write_text("2")
    assert (out / "x").read_text() == "2"
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask


def test_output_folder_that_is_a_file_is_refused(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    _one_line_refusal(["simulate", "--case", "paper", "--t-final", "1", "--out", str(target)],
                      "is a file")  # fmt: skip


# ---- processes ----------------------------------------------------------------------------


def _cli(*args, env=None, **kwargs):
    environment = {**os.environ, "PYTHONPATH": SRC, **(env or {})}
    return subprocess.run([sys.executable, "-m", "ubf_verify", *args], env=environment,
                          capture_output=True, text=True, timeout=300, **kwargs)  # fmt: skip


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_write_failure_on_stdout_is_one_line_not_a_traceback():
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "ubf_verify", "simulate", "--case", "paper", "--t-final",
             "0.5", "--json"],
            env={**os.environ, "PYTHONPATH": SRC}, stdout=full, stderr=subprocess.PIPE,
            text=True, timeout=300,
        )  # fmt: skip
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == ["error: cannot write output (standard output): No space left on device"]


def test_check_is_deterministic_for_a_seed_across_processes():
    args = ("check", "--claims", "thm1-10", "--examples", "25", "--seed", "3", "--json")
    a = _cli(*args, env={"PYTHONHASHSEED": "1"})
    b = _cli(*args, env={"PYTHONHASHSEED": "2"})
    assert a.returncode == b.returncode == 0, a.stderr
    assert json.loads(a.stdout) == json.loads(b.stdout)
