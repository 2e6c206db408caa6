"""Every claim takes any barrier: built-in names, method ids and method files."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ubf_verify.checks import barrier as barrier_claim
from ubf_verify.checks import eq22, remark2, remark3, run_checks, thm1_9, thm1_10
from ubf_verify.checks._subject import resolve_subject
from ubf_verify.cli import app
from ubf_verify.errors import UserInputError

runner = CliRunner()

BOUNDED = """name = "bounded"
[barrier]
V = "k**2*E**2/2"
[law]
n = "derived"
hbar1 = true
observer = true
"""

TANGENT_NO_N = """name = "tangent0"
[barrier]
name = "tangent0"
V = "k**2/pi*tan(pi*E**2/2)"
[law]
n = "zero"
hbar1 = true
observer = true
"""


@pytest.fixture
def bounded_file(tmp_path):
    path = tmp_path / "bounded.toml"
    path.write_text(BOUNDED)
    return str(path)


def test_names_ids_and_files_resolve(bounded_file):
    assert resolve_subject("universal").method.name == "pbf"
    assert resolve_subject("traditional").paper == "traditional"
    tbf = resolve_subject("tbf-obs")
    assert tbf.name == "traditional" and tbf.observer is True
    assert resolve_subject("tangent").paper is None
    user = resolve_subject(bounded_file)
    assert user.name == "bounded" and user.definition.p == 2
    with pytest.raises(UserInputError, match="unknown barrier 'nope'"):
        resolve_subject("nope")


def test_bounded_candidate_is_not_a_barrier(bounded_file):
    r = barrier_claim.check(barrier=bounded_file)
    assert r.verdict == "failed"
    cx = r.counterexample["V -> inf"]
    assert set(cx) == {"E -> 1-", "E -> -1+"}
    assert cx["E -> 1-"]["limit_of_V_over_k^p"] == "1/2"
    parts = r.evidence["parts"]
    assert parts["V(0) = 0"]["verdict"] == "proven"
    assert parts["V > 0 on 0 < |E| < 1"]["verdict"] != "failed"


def test_negative_candidate_fails_positivity(tmp_path):
    path = tmp_path / "neg.toml"
    text = BOUNDED.replace('"k**2*E**2/2"', '"k**2*(E**2/2 - E**4)/(1 - E**2)"')
    path.write_text(text.replace('n = "derived"', 'n = "zero"'))  # n has a pole where f' = 0
    r = barrier_claim.check(barrier=str(path))
    assert r.verdict == "failed" and "V > 0" in r.counterexample
    box = r.counterexample["V > 0"]["box"]
    assert 0.7 < abs(box["E"][0]) < 1  # E^2/2 - E^4 < 0 for |E| > 1/sqrt(2)


def test_tangent_barrier_passes_the_barrier_claims():
    r = barrier_claim.check(barrier="tangent")
    assert r.verdict == "certified", r.evidence
    r = remark2.check(barrier="tangent")
    assert r.verdict == "proven"
    assert r.evidence["expected_exponent"] == -4.0  # V - z^2/2 ~ pi^2 z^6 / (24 k^4)
    r = remark3.check(barrier="tangent", examples=25)
    assert r.verdict == "passed", r.counterexample
    assert r.evidence["limit_at_0"]["g(0)"] == "0"


@pytest.mark.parametrize("mod", [thm1_9, thm1_10])
def test_tangent_satisfies_theorem1_lower_bound(mod):
    r = mod.check(barrier="tangent", examples=25, seed=0)
    assert r.evidence["lower"]["holds"] and r.evidence["lower"]["tried"] >= 25
    assert r.verdict == "passed"


def test_traditional_is_not_universal():
    for name in ("traditional", "tbf"):
        r = remark2.check(barrier=name)
        assert r.verdict == "failed" and r.counterexample["exact_limit"] == "0"


def test_22_with_derived_n_the_bracket_cancels():
    r = eq22.check(barrier="tangent")
    assert r.verdict in ("proven", "certified")
    for e in r.evidence["regions"].values():
        assert e["sign_conditions"]["bracket"].startswith("cancels")


@pytest.mark.slow
def test_22_for_a_law_without_n_depends_on_the_barrier(tmp_path):
    # with n = 0 the bracket does not cancel; the verdict says whether Hbar1 dominates it
    path = tmp_path / "t0.toml"
    path.write_text(TANGENT_NO_N)
    r = eq22.check(barrier=str(path))
    for e in r.evidence["regions"].values():
        assert e["sign_conditions"]["bracket"].startswith("does not cancel")
    if r.verdict == "failed":
        assert all(w["witness"]["value"] > 0 for w in r.counterexample.values())


def test_cli_method_file_every_fast_claim(tmp_path):
    res = runner.invoke(app, ["methods", "show", "tangent"])
    assert res.exit_code == 0
    path = tmp_path / "t.toml"
    path.write_text(res.stdout)
    res = runner.invoke(app, ["check", "--barrier", str(path), "--claims",
                              "barrier,remark2,upsilon,eq15", "--examples", "10", "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout[res.stdout.index("["):])
    assert [r["id"] for r in rows] == ["barrier", "remark2", "upsilon", "eq15"]
    for row in rows:
        assert {"id", "claim", "reference", "barrier", "verdict", "evidence"} <= set(row)
        assert row["barrier"] == "tangent" and row["verdict"] != "failed"


def test_cli_bounded_file_fails_barrier(bounded_file):
    res = runner.invoke(app, ["check", "--barrier", bounded_file, "--claims", "barrier",
                              "--json"])
    assert res.exit_code == 1
    rows = json.loads(res.stdout[res.stdout.index("["):])
    assert rows[0]["verdict"] == "failed" and rows[0]["counterexample"]


def test_trajectory_claims_run_a_user_barrier_with_generated_kernels():
    (r,) = run_checks("paper", "tangent", claims="invariance", runs=2, t_final=2.0)
    assert r.verdict == "passed" and "generated" in r.evidence["backend"]
    assert r.evidence["method"] == "tangent"

