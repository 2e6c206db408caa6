"""Symbolic audits: the gradient term (25)/(40), expression (15) and inequality (22)."""

from __future__ import annotations

import pytest

from ubf_verify.checks import eq15, eq22, upsilon


@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_upsilon_is_the_gradient(barrier):
    r = upsilon.check(barrier=barrier)
    assert r.verdict == "proven"
    parts = r.evidence["parts"]
    assert all(e["identical"] for e in parts["symbolic identity"]["regions"].values())
    assert parts["float kernel test"]["worst_relative_error"] < 1e-13


def test_printed_15_is_not_the_derivative():
    r = eq15.check(barrier="universal")
    assert r.verdict == "failed"
    for region, cx in r.counterexample.items():
        k = "k_u" if "k_u" in region else "k_l"
        # printed - true = -k k_dot z^2 / (k^2 - z^2): the k_dot part counted twice
        assert f"{k}*{k}_dot*z**2" in cx["residual_printed_minus_true"]
        assert abs(cx["witness"]["value"]) > 0
    for entry in r.evidence["regions"].values():
        assert entry["chain_rule_in_E_k_equals_true"]


def test_traditional_chain_rule_is_exact():
    assert eq15.check(barrier="traditional").verdict == "proven"


@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_22_holds_for_the_controller_as_designed(barrier):
    r = eq22.check(barrier=barrier)
    assert r.verdict == "proven"
    assert all(e["certificate"]["proven"] for e in r.evidence["regions"].values())


def test_22_universal_slack_is_the_hbar_term():
    r = eq22.check(barrier="universal")
    for e in r.evidence["regions"].values():
        assert e["certificate"]["c"] == "0"  # V_dot - rhs = -Hbar1 k^2 z^2/(k^2 - z^2)
        assert "Hbar1" in e["V_dot_minus_rhs"]


def test_22_check_can_fail():
    r = eq22.check(barrier="universal", h1_factor=3.0)
    assert r.verdict == "failed"
    assert all(w["witness"]["value"] > 0 for w in r.counterexample.values())
