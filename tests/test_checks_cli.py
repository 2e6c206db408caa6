"""``ubf-verify check`` through the typer test runner."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from ubf_verify.cli import app

runner = CliRunner()


def test_check_passes_exit_0():
    res = runner.invoke(app, ["check", "--claims", "eq22", "--claims", "upsilon"])
    assert res.exit_code == 0, res.output
    assert "proven" in res.output


def test_check_failed_claim_exit_1():
    res = runner.invoke(app, ["check", "--claims", "eq15"])
    assert res.exit_code == 1
    assert "failed" in res.output


def test_unknown_claim_exit_2():
    res = runner.invoke(app, ["check", "--claims", "eq22,nope"])
    assert res.exit_code == 2
    assert "unknown claim 'nope'" in res.output and "thm1-9" in res.output


def test_bad_barrier_and_examples_exit_2():
    res = runner.invoke(app, ["check", "--barrier", "no-such-barrier", "--claims", "eq22"])
    assert res.exit_code == 2 and "unknown barrier 'no-such-barrier'" in res.output
    assert "tangent" in res.output and "method file" in res.output
    res = runner.invoke(app, ["check", "--barrier", "missing.toml", "--claims", "eq22"])
    assert res.exit_code == 2 and "missing.toml" in res.output
    res = runner.invoke(app, ["check", "--claims", "eq22", "--examples", "0"])
    assert res.exit_code == 2 and "examples" in res.output
    res = runner.invoke(app, ["check", "--claims", "invariance", "--case", "no-such-case"])
    assert res.exit_code == 2


def test_json_output_traditional():
    res = runner.invoke(app, ["check", "--barrier", "traditional", "--claims", "thm1-9,remark2",
                              "--examples", "30", "--json"])  # fmt: skip
    assert res.exit_code == 1  # thm1-9 fails for the traditional barrier
    start = res.stdout.index("[")
    data = json.loads(res.stdout[start:])
    assert [d["id"] for d in data] == ["thm1-9", "remark2"]
    for d in data:
        assert {"claim", "reference", "barrier", "verdict", "evidence"} <= set(d)
        assert d["barrier"] == "traditional"
    # (9) fails; the traditional barrier is not universal: V -> 0, not z^2/2, as k -> inf
    assert data[0]["verdict"] == "failed" and data[1]["verdict"] == "failed"
    assert data[1]["counterexample"]["exact_limit"] == "0"


def test_json_is_deterministic_for_a_seed():
    args = ["check", "--claims", "thm1-10", "--examples", "25", "--seed", "3", "--json"]
    a, b = runner.invoke(app, args), runner.invoke(app, args)
    assert a.exit_code == b.exit_code == 0
    assert a.stdout == b.stdout
