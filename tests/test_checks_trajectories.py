"""Trajectory claims: (22) along runs, invariance and the exponential bound (35)."""

from __future__ import annotations

import pytest

from ubf_verify.case import load_case
from ubf_verify.checks import eq22_traj, exp_bound, invariance, run_checks

SHORT = 5.0  # [s]


@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_22_along_trajectories(barrier):
    r = eq22_traj.check(barrier=barrier, runs=2, t_final=SHORT)
    assert r.verdict == "passed", r.evidence
    assert r.evidence["runs"] == 2 and r.evidence["horizon_s"] == SHORT
    assert r.evidence["worst"]["relative_slack"] > -eq22_traj.SLACK_TOLERANCE


def test_22_along_trajectories_can_fail():
    r = eq22_traj.check(barrier="universal", runs=1, t_final=SHORT, h1_factor=3.0)
    assert r.verdict == "failed"
    assert r.counterexample["relative_slack"] < 0 and "case_toml" in r.counterexample


def test_invariance_universal():
    r = invariance.check(barrier="universal", runs=6, t_final=SHORT)
    assert r.verdict == "passed", r.counterexample
    assert r.evidence["runs"] == 6 and r.evidence["horizon_s"] == SHORT


def test_invariance_can_fail(monkeypatch):
    # the quadratic law ignores the constraint: from near the bound it crosses
    monkeypatch.setattr(invariance, "method_for", lambda barrier: "quadratic")
    case = load_case("asymmetric-ti").replace(eta0=[1.2 + 1.19, 0.0, 0.0], nu0=[2.0, 0.0, 0.0])
    r = invariance.check(case=case, barrier="universal", runs=2, t_final=SHORT)
    assert r.verdict == "failed"
    cx = r.counterexample["crossings"][0]
    assert cx["t_violation"] is not None and "[constraints]" in cx["case_toml"]


def test_exp_bound_holds_and_is_loose():
    r = exp_bound.check(barrier="universal", runs=2, t_final=SHORT)
    assert r.verdict == "passed", r.counterexample
    c = r.evidence["constants"]
    assert c["preconditions"] == {"H2 - I/2 > 0": True, "kappa1 > 1": True}
    assert c["U_dot"]["upper"] >= c["U_dot"]["lower"] > 0
    assert "loose" in r.evidence["finding"]


def test_exp_bound_can_fail():
    r = exp_bound.check(barrier="universal", runs=1, t_final=SHORT,
                        beta1_factor=50.0, beta2_factor=0.0)  # fmt: skip
    assert r.verdict == "failed" and r.counterexample["ratio"] > 1


def test_exp_bound_inconclusive_without_preconditions():
    case = load_case("paper")
    case = case.replace(gains=type(case.gains)(H1=case.gains.H1, H2=[0.4, 2, 2], kappa1=40.0))
    r = exp_bound.check(case=case, barrier="universal", runs=1, t_final=SHORT)
    assert r.verdict == "inconclusive"
    assert r.evidence["constants"]["preconditions"]["H2 - I/2 > 0"] is False


def test_run_checks_is_deterministic():
    a = [r.as_dict() for r in run_checks(claims="thm1-9,remark3", examples=30, seed=5)]
    b = [r.as_dict() for r in run_checks(claims=["thm1-9", "remark3"], examples=30, seed=5)]
    assert a == b


@pytest.mark.slow
@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_all_claims_paper_horizon(barrier):
    results = run_checks("paper", barrier, examples=1000, seed=0, t_final=300.0)
    assert {r.claim_id for r in results} == set(run_checks.__globals__["CLAIMS"])
    verdicts = {r.claim_id: r.verdict for r in results}
    # What the quick checks establish must hold on the paper's full horizon too.
    # exp-stability as printed, the tightness of (35) and tbf-symmetric are refuted for both
    expected_failed = {"exp-stability", "bound-35-tightness", "tbf-symmetric"} | (
        {"eq15"} if barrier == "universal" else {
            "thm1-9", "thm1-10", "thm1-certified", "remark2"})  # fmt: skip
    assert {c for c, v in verdicts.items() if v == "failed"} == expected_failed, verdicts
    for claim in ("invariance", "exp-bound"):
        assert verdicts[claim] == "passed", (claim, verdicts)
    # (22) along trajectories is decided on the full horizon too: the finite-difference
    # cross-check compares against the size of the terms at each sample and leaves out the
    # samples that do not resolve a fast start.
    assert verdicts["eq22-traj"] == "passed", verdicts
    assert not {c for c, v in verdicts.items() if v == "inconclusive"}, verdicts
