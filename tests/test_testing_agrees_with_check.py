"""ubf_verify.testing gives the verdicts of `ubf-verify check` for every barrier and method the
CLI takes (the four built-in barriers, method ids and a method file), and raises
AssertionError, never another exception, for a failed or unexpected verdict."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ubf_verify.checks import run_checks
from ubf_verify.cli import app
from ubf_verify.testing import assert_barrier, assert_claims

USER = """name = "user_log"
label = "a rational universal barrier written by a user"
[barrier]
name = "user_log"
V = "k**2/2*E**2/(1 - E**2)"
[law]
n = "derived"
hbar1 = true
observer = true
"""

CLAIMS = "remark2,eq15"


@pytest.fixture(scope="module")
def user_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("methods") / "user_log.toml"
    path.write_text(USER)
    return str(path)


def _cli_verdicts(barrier: str) -> dict[str, str]:
    res = CliRunner().invoke(app, ["check", "--barrier", barrier, "--claims", CLAIMS,
                                   "--examples", "30", "--json"])  # fmt: skip
    assert res.exit_code in (0, 1), res.output
    start = res.stdout.index("[")
    return {r["id"]: r["verdict"] for r in json.loads(res.stdout[start:])}


@pytest.mark.parametrize("barrier", ["universal", "traditional", "tangent", "quadratic", "user"])
def test_assert_claims_gives_the_cli_verdicts(barrier, user_file):
    name = user_file if barrier == "user" else barrier
    cli = _cli_verdicts(name)
    results = assert_claims("paper", name, expect=dict(cli), claims=CLAIMS, examples=30)
    assert {r.claim_id: r.verdict for r in results} == cli
    # an unexpected verdict is an AssertionError, whatever the barrier (never UserInputError)
    wrong = {k: ("failed" if v != "failed" else "proven") for k, v in cli.items()}
    with pytest.raises(AssertionError, match="expected"):
        assert_claims("paper", name, expect=wrong, claims="remark2", examples=30)


@pytest.mark.parametrize("method", ["tbf-obs", "tangent-noobs", "pbf-noobs"])
def test_assert_claims_takes_method_ids(method):
    cli = {r.claim_id: r.verdict for r in run_checks(barrier=method, claims="eq15")}
    results = assert_claims("paper", method, expect=cli, claims="eq15")
    assert {r.claim_id: r.verdict for r in results} == cli


@pytest.mark.parametrize("barrier", ["traditional", "tangent", "quadratic", "user"])
def test_assert_barrier_gives_the_cli_verdicts(barrier, user_file):
    name = user_file if barrier == "user" else barrier
    ids = ["remark2", "thm1-9"]
    cli = {r.claim_id: r.verdict for r in run_checks(barrier=name, claims=ids, examples=20)}
    held = all(v not in ("failed", "inconclusive") for v in cli.values())
    if held:
        got = {r.claim_id: r.verdict for r in assert_barrier(name, claims=ids, examples=20)}
        assert got == cli
    else:
        with pytest.raises(AssertionError) as info:
            assert_barrier(name, claims=ids, examples=20)
        for cid, verdict in cli.items():
            if verdict in ("failed", "inconclusive"):
                assert f"{cid} (" in str(info.value) and verdict in str(info.value)


def test_a_model_of_a_universal_barrier_with_another_coefficient_passes():
    def user_log(E, k, ctx):  # universal, another k^-2 coefficient: V - z^2/2 ~ (3/8) z^4/k^2
        return k * k / 2 * ctx.log(1 / (1 - E * E)) + k * k * E**4 / 8

    def tangent(E, k, ctx):  # V - z^2/2 ~ pi^2 z^6/(24 k^4): another rate
        return k * k / ctx.pi * ctx.tan(ctx.pi * E * E / 2)

    for model in (user_log, tangent):
        verdicts = {r.claim_id: r.verdict for r in assert_barrier(model, examples=30)}
        assert verdicts == {"remark2": "passed", "thm1-9": "passed"}, model.__name__

    def twice(E, k, ctx):  # tends to z^2, not z^2/2: not universal
        return 2 * user_log(E, k, ctx)

    with pytest.raises(AssertionError, match="remark2"):
        assert_barrier(twice, claims=["remark2"])
