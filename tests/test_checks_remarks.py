"""Remarks 2 and 3."""

from __future__ import annotations

import numpy as np

from ubf_verify.barriers import get_barrier
from ubf_verify.checks import remark2, remark3


def test_remark2_universal_limit_and_rate():
    r = remark2.check(barrier="universal")
    assert r.verdict == "proven"
    for p in r.evidence["per_z"]:
        assert abs(p["fitted_exponent"] + 2) < 0.01
        assert abs(p["ratio_to_leading_term_at_k_1e8"] - 1) < 1e-9


def test_remark2_traditional_is_not_universal():
    r = remark2.check(barrier="traditional")
    assert r.verdict == "failed"
    assert r.counterexample["exact_limit"] == "0"
    assert r.evidence["float_implementation_at_k_inf"]["V(z, inf)"] == [0.0] * 4
    # what Remark 2 says of it: V -> 0 with rate k^-2, which loses positive definiteness
    r = remark2.check(barrier="traditional", expected_limit="zero")
    assert r.verdict == "proven"
    assert all(abs(p["fitted_exponent"] + 2) < 0.01 for p in r.evidence["per_z"])


def test_remark2_can_fail():
    # V -> 0.6 z^2, not z^2/2: V - z^2/2 tends to 0.1 z^2 (exponent 0, no decay)
    r = remark2.check(barrier=lambda E, k, ctx: k * k / 2 * ctx.log(1 / (1 - E * E))
                      + k * k * E * E / 10)  # fmt: skip
    assert r.verdict == "failed"
    assert abs(r.counterexample["per_z"][0]["fitted_exponent"]) < 0.5
    # V - z^2/2 ~ z^2/k: another rate, but the limit is z^2/2, which is what Remark 2 states
    slow = remark2.check(barrier=lambda E, k, ctx: k * k / 2 * ctx.log(1 / (1 - E * E))
                         + k * E * E)  # fmt: skip
    assert slow.verdict == "passed" and slow.evidence["per_z"][0]["exponent"] == -1
    assert remark2.check(barrier="universal", expected_limit="zero").verdict == "failed"


def test_remark3_universal():
    r = remark3.check(barrier="universal", examples=80, seed=2)
    assert r.verdict == "passed", r.counterexample
    cont = r.evidence["continuity_at_0"]
    assert cont["holds"] and cont["k_l"] != cont["k_u"] and cont["k_dot_l"] != cont["k_dot_u"]
    assert r.evidence["series_vs_closed_form"]["disagreements"] == 0


def test_remark3_traditional_has_no_n():
    assert remark3.check(barrier="traditional", examples=30).verdict == "passed"


def test_remark3_traditional_law_without_n():
    r = remark3.check(barrier="tbf", examples=20)
    assert r.verdict == "passed" and "n = 0" in r.evidence["note"]


class _WrongN:
    """The universal barrier with ``n`` computed from the closed form without the series."""

    def __init__(self):
        self._b = get_barrier("universal")

    def n(self, z, k, k_dot, **kw):
        with np.errstate(all="ignore"):
            E = np.asarray(z, float) / np.asarray(k, float)
            w = E * E
            return np.asarray(k_dot) * ((1 - w) * -np.log1p(-w) / E - E)


def test_remark3_can_fail(monkeypatch):
    from ubf_verify.checks._subject import resolve_subject

    sub = resolve_subject("universal")
    monkeypatch.setattr(type(sub), "barrier", property(lambda self: _WrongN()))
    r = remark3.check(barrier="universal", examples=60, seed=0)
    assert r.verdict == "failed"
    assert r.counterexample is not None
