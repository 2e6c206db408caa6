"""Checks of Theorem 1: pointwise searches (9), (10) and the certified proof of (10)."""

from __future__ import annotations

from hypothesis import given
from mpmath import iv

from ubf_verify.checks import thm1_9, thm1_10, thm1_certified
from ubf_verify.checks._models import universal_model
from ubf_verify.checks._theorem1 import _decide, _sides
from ubf_verify.strategies import constrained_points


@given(constrained_points(k_min=1e-100, k_max=1e100))
def test_universal_9_both_sides_hold_pointwise(point):
    z, k = point
    for side in _sides(universal_model, 1.0, 1.0).values():
        status, _, info = _decide(side, z, k, "z")
        assert status == "ok", info


def test_universal_9_and_10_pass():
    for mod in (thm1_9, thm1_10):
        r = mod.check(barrier="universal", examples=60, seed=1)
        assert r.verdict == "passed", r.evidence
        assert r.counterexample is None
        assert r.evidence["lower"]["tried"] >= 60


def test_traditional_fails_on_both_sides_with_witnesses():
    r = thm1_9.check(barrier="traditional", examples=60, seed=0)
    assert r.verdict == "failed"
    lower, upper = r.counterexample["lower"], r.counterexample["upper"]
    assert lower["k"] > 1 and upper["k"] < 1  # z^2/2 <= V_T needs k <= 1, the upper k >= 1
    assert lower["slack"].startswith("-") and upper["slack"].startswith("-")


def test_theorem1_search_can_fail_for_a_wrong_inequality():
    r = thm1_10.check_theorem1("10", "universal", examples=60, seed=0, lower_factor=1.01)
    assert r.verdict == "failed"
    assert "lower" in r.counterexample and "upper" not in r.counterexample


def test_wrong_barrier_model_fails():
    def half(E, k, ctx):
        return k * k / 4 * ctx.log(1 / (1 - E * E))

    r = thm1_9.check(barrier=half, examples=40, seed=0)
    assert r.verdict == "failed" and "lower" in r.counterexample


def test_certified_universal():
    r = thm1_certified.check(barrier="universal")
    assert r.verdict == "certified"
    assert r.evidence["delta"] == 1e-6 and r.evidence["boxes"] > 0
    for side in ("lower", "upper"):
        assert r.evidence[side]["series_lemma"]["holds"]
        assert r.evidence[side]["bisection"]["n_failed"] == 0


def test_certified_fails_for_wrong_bounds():
    r = thm1_certified.check(barrier="universal", upper_factor=0.9)
    assert r.verdict == "failed" and "upper" in r.counterexample
    lemma = r.evidence["upper"]["series_lemma"]
    assert not lemma["holds"]


def test_bisection_finds_failing_box():
    res = thm1_certified.bisect_1d(lambda E: 0.9 * (E * E) / (1 - E * E)
                                   - iv.log(1 / (1 - E * E)), 0.1, 0.5)  # fmt: skip
    assert res.n_failed > 0 and not res.certified
    assert 0.1 <= res.failed_boxes[0]["E"][0] < 0.5


def test_certified_traditional_maps_failures():
    r = thm1_certified.check(barrier="traditional", max_boxes=1500)
    assert r.verdict == "failed"
    ext_lo = r.evidence["lower"]["failed_extent"]["log10_k"]
    ext_up = r.evidence["upper"]["failed_extent"]["log10_k"]
    assert ext_lo[0] >= 0.0  # lower side fails only for k > 1
    assert ext_up[1] <= 0.0  # upper side fails only for k < 1
