"""Expected verdicts: ``check --expect`` / ``--write-expect`` and the built-in ``paper``."""

from __future__ import annotations

import json
import tomllib

import pytest
from typer.testing import CliRunner

from ubf_verify.checks import CLAIMS, CheckResult
from ubf_verify.checks.expectations import (
    compare_verdicts,
    expectation_text,
    load_expectation,
)
from ubf_verify.cli import app
from ubf_verify.errors import UserInputError

runner = CliRunner()

def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def result(cid, verdict, counterexample=None):
    return CheckResult(claim="c", reference="(15)", barrier="universal", verdict=verdict,
                       counterexample=counterexample, claim_id=cid)  # fmt: skip


@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_builtin_paper_expectation_matches_the_default_run(barrier):
    # the whole default run (all claims, 20 s trajectories): about 5 s per barrier
    res = run("check", "--case", "paper", "--barrier", barrier, "--expect", "paper")
    assert res.exit_code == 0, res.output
    assert f"all {len(CLAIMS)} verdicts as expected (paper)" in res.output


def test_one_changed_expectation_exits_1_naming_claim_expected_and_got(tmp_path):
    expected = load_expectation("paper", "universal")
    assert expected["eq15"] == ("failed",)
    path = tmp_path / "expect.toml"
    path.write_text('eq15 = "proven"\nupsilon = ["proven", "passed"]\n')
    res = run("check", "--claims", "eq15,upsilon", "--expect", path)
    assert res.exit_code == 1, res.output
    assert "1 unexpected verdict(s)" in res.output
    assert "eq15: expected proven, got failed; counterexample" in res.output
    assert "upsilon:" not in res.output.split("unexpected verdict(s)")[1]


def test_write_expect_round_trips_through_expect(tmp_path):
    for suffix in (".toml", ".json"):
        path = tmp_path / f"recorded{suffix}"
        res = run("check", "--claims", "eq15,eq22", "--write-expect", path)
        assert res.exit_code == 1  # eq15 fails, and nothing says that it is expected
        assert path.exists(), res.output
        if suffix == ".json":
            assert json.loads(path.read_text()) == {"eq15": "failed", "eq22": "proven"}
        again = run("check", "--claims", "eq15,eq22", "--expect", path)
        assert again.exit_code == 0, again.output


def test_json_rows_carry_the_expectation(tmp_path):
    res = run("check", "--claims", "eq15", "--expect", "paper", "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout[res.stdout.index("["):])
    assert rows[0]["expected"] == ["failed"] and rows[0]["as_expected"] is True


def test_unlisted_claim_is_expected_not_to_fail():
    mism = compare_verdicts([result("eq15", "failed", {"x": 1}), result("eq22", "inconclusive")],
                            {})  # fmt: skip
    assert [(m.claim_id, m.listed) for m in mism] == [("eq15", False)]
    assert "not failed (not listed)" in mism[0].describe()
    # a listed claim that was not run is ignored
    assert compare_verdicts([result("eq22", "proven")], {"eq15": ("failed",)}) == []


def test_per_barrier_tables_and_flat_files(tmp_path):
    path = tmp_path / "e.json"
    tables = {"universal": {"eq15": "failed"}, "traditional": {"eq15": "proven"}}
    path.write_text(json.dumps(tables))
    assert load_expectation(path, "traditional") == {"eq15": ("proven",)}
    with pytest.raises(UserInputError, match="no expectation for barrier 'tangent'"):
        load_expectation(path, "tangent")
    text = expectation_text([result("eq15", "failed")], header="from a test")
    assert text == '# from a test\neq15 = "failed"\n'


def test_a_written_toml_expectation_reads_back_with_tomllib():
    results = [result("eq15", "failed"), result("thm1-9", "proven"), result("eq22", "proven")]
    text = expectation_text(results, header="two\nlines")
    assert text.startswith("# two\n# lines\n")
    assert tomllib.loads(text) == {"eq15": "failed", "thm1-9": "proven", "eq22": "proven"}


@pytest.mark.parametrize(
    ("content", "suffix", "fragment"),
    [
        ('eq16 = "failed"', ".toml", "unknown claim 'eq16'; allowed: barrier, thm1-9"),
        ('eq15 = "fail"', ".toml", "claim eq15: unknown verdict 'fail'; allowed: proven"),
        ("eq15 = []", ".toml", "claim eq15: expected a verdict or a non-empty list"),
        ("eq15 = ", ".toml", "invalid TOML"),
        ('{"eq15": 1}', ".json", "claim eq15: expected a verdict"),
        ("[1]", ".json", "expected a mapping of claim id"),
        ('eq15 = "failed"\n[universal]\neq22 = "proven"', ".toml", "mixes per-barrier tables"),
        ('eq15 = "failed"', ".yaml", "use a .toml or .json file"),
    ],
)
def test_bad_expectation_is_one_line_exit_2_before_any_work(tmp_path, content, suffix, fragment):
    path = tmp_path / f"e{suffix}"
    path.write_text(content)
    res = run("check", "--claims", "invariance", "--expect", path)
    assert res.exit_code == 2, res.output
    assert fragment in res.output and "Traceback" not in res.output
    assert "checking" not in res.output  # refused before any claim ran
    assert str(path) in res.output


def test_unknown_builtin_expectation_and_bad_write_path(tmp_path):
    res = run("check", "--claims", "eq15", "--expect", "nope")
    assert res.exit_code == 2 and "built-ins: paper" in res.output
    res = run("check", "--claims", "invariance", "--write-expect", tmp_path / "e.txt")
    assert res.exit_code == 2 and "use a .toml or .json file" in res.output
    assert "checking" not in res.output
