"""Trajectory claims: the whole horizon and many runs by default, each barrier's own |z1|
bound in exp-bound, and the four statements of the paper that had no verdict
(exp-stability, bound-35-tightness, tbf-symmetric, tbf-unconstrained), each fed a design that
changes its verdict."""

from __future__ import annotations

import pytest

from ubf_verify.case import load_case
from ubf_verify.checks import (
    CLAIMS,
    DEFAULT_RUNS,
    SLOW_CLAIMS,
    bound35_tightness,
    exp_bound,
    exp_stability,
    run_checks,
    tbf_claims,
)
from ubf_verify.checks._lower_bound import quadratic_lower_bound
from ubf_verify.checks._runs import drawn_cases, horizon_for, run_count
from ubf_verify.checks._subject import resolve_subject
from ubf_verify.checks.expectations import load_expectation
from ubf_verify.errors import UserInputError

SHORT = 30.0  # [s]


def test_defaults_are_the_whole_horizon_and_a_hundred_runs():
    case = load_case("paper")
    assert horizon_for(case, None) == case.t_final == 300.0
    assert horizon_for(case, 12.5) == 12.5
    assert run_count(None) == DEFAULT_RUNS >= 100
    for bad in (0, -1, 2.5, True, 10**9):
        with pytest.raises(UserInputError, match="runs must be an integer"):
            run_count(bad)


def test_drawn_bounds_are_few_sets_shared_by_many_states():
    case = load_case("paper")
    cases = drawn_cases(case, 12, 0, vary_bounds=True, bound_draws=4)
    bounds = {(c.lower.texts, c.upper.texts) for c in cases}
    assert len(bounds) == 4  # one compiled loop per set, however many runs
    assert len({tuple(c.eta0) for c in cases}) == 12


@pytest.mark.parametrize(
    ("barrier", "bound"),
    [("universal", "|z1_i| <= sqrt(2 Delta)"), ("traditional", "|z1_i| <= k_i sqrt(2 Delta)"),
     ("tangent", "|z1_i| <= sqrt(2 Delta)")],
)  # fmt: skip
def test_each_barrier_gets_the_z1_bound_of_its_own_lower_bound(barrier, bound):
    low = quadratic_lower_bound(resolve_subject(barrier))
    assert low["status"] == "certified" and low["m"] == "1/2"
    assert low["z1_bound"] == bound


def test_a_barrier_without_a_quadratic_lower_bound_gets_none(tmp_path):
    path = tmp_path / "quartic.toml"  # f ~ E^4/4 at 0: inf f/E^2 = 0 on the open set
    path.write_text('name = "quartic"\n[barrier]\nname = "quartic"\n'
                    'V = "k**2/4*log(1/(1 - E**4))"\n[law]\nn = "derived"\nhbar1 = true\n'
                    'observer = true\n')  # fmt: skip
    low = quadratic_lower_bound(resolve_subject(str(path)))
    assert low["status"] == "none follows" and low["z1_bound"] is None


def test_exp_bound_records_the_bound_it_used_and_the_settings():
    r = exp_bound.check(barrier="traditional", runs=3, t_final=SHORT)
    assert r.verdict == "passed", r.counterexample
    e = r.evidence
    assert e["z1_bound_used"] == "|z1_i| <= k_i sqrt(2 Delta)"
    assert "V >= z^2/(2 k^2)" in e["finding"]
    assert e["runs"] == 3 and e["horizon_s"] == SHORT
    assert e["z1_bound_covers_every_sample"] is True


def test_exp_stability_as_printed_is_false_with_a_moving_disturbance():
    r = exp_stability.check(barrier="universal", runs=2, t_final=SHORT)
    assert r.verdict == "failed"
    assert r.counterexample["abs_d_dot_at_least"] > 0
    e = r.evidence
    assert all(v > 0 for v in e["tail_max_abs_d_tilde"])  # the tail does not decay to 0
    assert e["radius_sqrt_2_beta2_over_beta1"] == pytest.approx(59.94, rel=1e-3)


def test_exp_stability_holds_without_a_disturbance():
    case = load_case("paper").replace(disturbance_scale=0.0)  # d = 0: the origin is at rest
    r = exp_stability.check(case=case, barrier="universal", runs=2, t_final=SHORT)
    assert r.verdict == "passed", r.evidence
    assert r.evidence["largest_V2_over_V2_0_exp_minus_beta1_t"] <= 1 + exp_bound.TOLERANCE


def test_bound_35_is_no_tighter_than_the_constraint_on_the_paper_case():
    r = bound35_tightness.check(barrier="universal", runs=2, t_final=SHORT)
    assert r.verdict == "failed"
    e = r.evidence
    assert set(e["axes_where_bound_is_not_inside_the_constraint"]) == {"x", "y", "psi"}
    assert all(u > w for u, w in zip(e["ultimate_bound_on_abs_z1"],
                                     e["constraint_half_widths"], strict=True))  # fmt: skip


def test_bound_35_is_inside_the_constraint_for_a_small_disturbance():
    case = load_case("paper").replace(disturbance_scale=1e-3)
    r = bound35_tightness.check(case=case, barrier="universal", runs=2)
    assert r.verdict == "passed", r.evidence["finding"]
    assert r.evidence["radius_sqrt_2_beta2_over_beta1"] < 0.15


def test_tbf_unconstrained_limits_vanish_for_the_traditional_barrier_only():
    r = tbf_claims.check_unconstrained(runs=2, t_final=SHORT)
    assert r.verdict == "proven" and r.barrier == "traditional"
    assert r.evidence["limits_k_to_inf"]["V_limit"] == "0"
    assert r.evidence["limits_k_to_inf"]["Upsilon_limit"] == "0"
    assert r.evidence["runs"] == 2
    u = tbf_claims.degenerate_limits("universal")  # keeps z^2/2: the argument survives
    assert not u["both_zero"] and u["V_limit"] == "z**2/2"


@pytest.mark.slow
def test_tbf_unconstrained_fails_for_a_universal_design():
    u = tbf_claims.check_unconstrained(design="universal", runs=2, t_final=SHORT)
    assert u.verdict == "failed" and u.counterexample["V_limit"] == "z**2/2"


def test_tbf_symmetric_runs_refute_it():
    r = tbf_claims.check_symmetric(runs=4, t_final=SHORT)
    assert r.verdict == "failed" and r.evidence["runs"] == 4
    assert r.counterexample["smallest_margin_1_minus_abs_E"] > 0


@pytest.mark.slow
def test_tbf_symmetric_is_supported_by_a_design_that_crosses():
    # the quadratic law ignores the constraint: from near a symmetric bound it crosses
    near = load_case("symmetric-ti").replace(eta0=[1.2 + 1.19, 0.0, 0.0], nu0=[2.0, 0.0, 0.0])
    q = tbf_claims.check_symmetric(design="quadratic", symmetric_cases=[near], runs=2,
                                   t_final=SHORT)  # fmt: skip
    assert q.verdict == "passed" and q.evidence["crossed_or_unfinished"] >= 1


def test_new_claims_are_registered_expected_and_slow():
    new = ("exp-stability", "bound-35-tightness", "tbf-symmetric", "tbf-unconstrained")
    for cid in new:
        assert cid in CLAIMS and cid in SLOW_CLAIMS
        for barrier in ("universal", "traditional"):
            assert load_expectation("paper", barrier)[cid]


def test_run_checks_passes_runs_and_horizon_to_every_trajectory_claim():
    results = run_checks("paper", "universal", claims="exp-bound,eq22-traj", runs=2,
                         t_final=10.0)  # fmt: skip
    for r in results:
        assert r.evidence["runs"] == 2 and r.evidence["horizon_s"] == 10.0, r.claim_id
    with pytest.raises(UserInputError, match="runs must be"):
        run_checks("paper", "universal", claims="exp-bound", runs=0)


@pytest.mark.slow
@pytest.mark.parametrize("barrier", ["universal", "traditional"])
def test_paper_defaults_cover_the_horizon_with_a_hundred_runs(barrier):
    results = run_checks("paper", barrier, claims=list(SLOW_CLAIMS))
    expected = load_expectation("paper", barrier)
    for r in results:
        assert r.evidence["horizon_s"] == 300.0 and r.evidence["runs"] >= 100, r.claim_id
        assert r.verdict in expected[r.claim_id], (r.claim_id, r.evidence.get("finding"))
