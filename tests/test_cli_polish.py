"""The command line's own options, help texts, progress and exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import ubf_verify
from ubf_verify.cli import COMMANDS, app, load_command

runner = CliRunner()
SRC = str(Path(ubf_verify.__file__).resolve().parents[1])


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_version_and_short_help_option():
    res = run("--version")
    assert res.exit_code == 0 and res.output.strip() == f"ubf-verify {ubf_verify.__version__}"
    assert run("-h").output == run("--help").output
    assert "Usage:" in run("simulate", "-h").output
    assert "Usage:" in run("cases", "show", "-h").output


def test_top_level_help_imports_no_library():
    code = (
        "import sys\n"
        "from ubf_verify.cli import main\n"
        "sys.argv = ['ubf-verify', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "heavy = sorted(m for m in ('control', 'scipy', 'sympy', 'mpmath', 'matplotlib', "
        "'numpy', 'hypothesis') if m in sys.modules)\n"
        "print('HEAVY', heavy)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": SRC}, timeout=120)  # fmt: skip
    assert "HEAVY []" in proc.stdout, proc.stdout + proc.stderr
    for name in COMMANDS:
        assert name in proc.stdout


@pytest.mark.parametrize("name", list(COMMANDS))
def test_command_list_line_is_the_commands_own_help(name):
    command = load_command(name)
    assert command.name == name
    assert (command.help or "").strip().splitlines()[0] == COMMANDS[name][2]


def test_units_in_brackets_show_in_help():
    assert "Horizon [s]" in run("simulate", "--help").output
    assert "Output sample spacing [s]" in run("compare", "--help").output
    assert "Horizon [s]" in run("reproduce", "--help").output


def test_fail_on_violation_exit_codes():
    args = ["simulate", "--case", "paper", "--backend", "fused", "--json", "--fail-on-violation"]
    kept = run(*args, "--method", "pbf", "--t-final", "5")
    assert kept.exit_code == 0, kept.output
    crossed = run(*args, "--method", "quadratic-noobs", "--t-final", "70")
    assert crossed.exit_code == 1, crossed.output
    metrics = json.loads(crossed.stdout)
    assert metrics["violated"] is True
    assert f"bound crossed on axis {metrics['axis_violation']} at t = " in crossed.output
    without = run(*args[:-1], "--method", "quadratic-noobs", "--t-final", "70")
    assert without.exit_code == 0


def test_reproduce_twice_writes_identical_files_and_shows_progress(tmp_path):
    outs = []
    for name in ("a", "b"):
        res = run("reproduce", "--out", tmp_path / name, "--t-final", "3")
        assert res.exit_code == 0, res.output
        assert "[1/2] simulating pbf (with observer) and tbf (without observer)" in res.output
        assert "[2/2] writing figures" in res.output
        outs.append({p.name: p.read_bytes() for p in (tmp_path / name).iterdir()})
    assert outs[0].keys() == outs[1].keys() and len(outs[0]) == 7
    assert [k for k in outs[0] if outs[0][k] != outs[1][k]] == []
    # in this process, one after the other: the same files as the forked runs and figures
    from ubf_verify.reproduce import reproduce_paper

    reproduce_paper(tmp_path / "serial", t_final=3.0, processes=1)
    serial = {p.name: p.read_bytes() for p in (tmp_path / "serial").iterdir()}
    assert [k for k in outs[0] if outs[0][k] != serial[k]] == []
    runs = json.loads(outs[0]["metrics.json"])["runs"]
    assert all("wall_time_s" not in m for m in runs)
    assert b"wall time" not in outs[0]["README.md"]


def test_commands_that_never_simulate_do_not_import_the_simulators():
    """``cases``, ``methods`` and every refusal of bad input share ``cli.common``; it must not
    pull in python-control and numba (seconds of imports) through the simulation package,
    nor scipy.optimize (half a second) through the case checks."""
    code = (
        "import sys\n"
        "import ubf_verify.cli.common, ubf_verify.cli.cases, ubf_verify.cli.methods\n"
        "heavy = [m for m in ('control', 'numba', 'ubf_verify.simulation.reference', "
        "'scipy.optimize') "
        "if m in sys.modules]\n"
        "assert heavy == [], heavy\n"
        "import ubf_verify.simulation as simulation\n"
        "assert simulation.reference.build_closed_loop is simulation.build_closed_loop\n"
        "assert 'simulate' in dir(simulation)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
