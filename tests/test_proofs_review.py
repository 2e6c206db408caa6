"""Broken designs fed to the proven/certified verdicts must not survive them (issue 18 review).

Each test feeds a design that is wrong in one way (a barrier that grows without bound as
k -> inf, a candidate negative on a sliver the certificate could skip, ...) and asserts the
verdict is not ``proven``/``certified``, with no exception escaping the check.
"""

from __future__ import annotations

import pytest
import sympy

from ubf_verify.checks import barrier as barrier_claim
from ubf_verify.checks import remark2
from ubf_verify.interval import workprec
from ubf_verify.methods.definition import E
from ubf_verify.sign_certificate import certify_sign

CANDIDATE = """name = "{name}"
[barrier]
V = "{V}"
[law]
n = "{n}"
hbar1 = true
observer = true
"""


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    root = tmp_path_factory.mktemp("review")

    def write(name: str, V: str, n: str = "zero") -> str:
        path = root / f"{name}.toml"
        path.write_text(CANDIDATE.format(name=name, V=V, n=n))
        return str(path)

    return write


def test_remark2_fails_a_barrier_that_grows_with_k_instead_of_raising(design):
    # V = k^4 L/2 ~ k^2 z^2/2 -> inf as k -> inf: the float kernel refuses k = inf, and the
    # claim must fail with that limit, not end in a traceback
    r = remark2.check(barrier=design("p4", "(k**4/2)*log(1/(1 - E**2))"))
    assert r.verdict == "failed"
    assert r.evidence["exact_limit_k_to_inf"] == "oo"
    kernel = r.evidence["float_implementation_at_k_inf"]
    assert kernel["V(z, inf)"] is None and "grows without bound" in kernel["refused"]
    assert "k -> inf is oo" in r.evidence["finding"]


#: Negative only for 0.0099995 < |E| < 0.0100005 (|E^2 - 1e-4| < 1e-8), and -> inf at |E| = 1.
DIP_NEAR_0 = "k**2*log(1/(1 - E**2))*((E**2 - 10**(-4))**2 - 10**(-16))"


def test_a_dip_close_to_zero_is_found_not_left_behind_the_taylor_radius(design):
    # the leading coefficient 1e-8 - 1e-16 is small: the Taylor part closes only at a radius
    # below the dip, and the bisection must begin there (it began at 1/64, past the dip)
    r = barrier_claim.check(barrier=design("dip0", DIP_NEAR_0))
    assert r.verdict == "failed"
    box = r.counterexample["V > 0"]["box"]["E"]
    assert 0.0099 < box[0] <= box[1] < 0.0101
    positive = r.evidence["parts"]["V > 0 on 0 < |E| < 1"]
    assert positive["taylor_part"]["rigorous"] and positive["taylor_radius"] < 0.01


def test_a_dip_at_1e_minus_5_fails_the_sign_certificate():
    L = sympy.log(1 / (1 - E**2))
    u = L * ((E**2 - sympy.Rational(1, 10**10)) ** 2 - sympy.Rational(1, 10**30))
    res = certify_sign(u, strict=True)
    assert res.status == "failed"
    assert 9.9e-6 < res.witness["box"]["E"][0] < 1.01e-5


def test_no_sliver_between_the_bisection_and_the_boundary_part():
    # 1 - 1e-6 rounds below 1 - 1e-6: the bisection in E ended there and the boundary part
    # began at d = 1e-6, leaving d in (1e-6, 1 - fl(1 - 1e-6)) to neither; a candidate
    # negative only in that sliver was certified
    delta = 1e-6
    lo, hi = sympy.Rational(delta), 1 - sympy.Rational(1 - delta)
    assert hi > lo
    c, r = (lo + hi) / 2, (hi - lo) / 4
    u = ((1 - E) - c) ** 2 - r**2
    res = certify_sign(u, strict=True, sides=(1,), delta=delta)
    assert res.status != "certified"


@pytest.mark.parametrize("fn", [sympy.atan, sympy.sinh, sympy.cosh, sympy.tanh])
def test_interval_evaluation_never_falls_back_to_a_rounded_point_value(fn):
    # mpmath.iv has no atan, sinh, cosh, tanh: a lambdified expression fell back to mpmath's
    # point function, which for a point interval (u(b) in the boundary part) returned a
    # rounded number, then taken for an exact enclosure
    from mpmath import iv, mp, mpf

    from ubf_verify.methods.definition import ctx_function

    g = ctx_function((E,), fn(E), iv)
    with workprec(96):
        for x in (iv.mpf("0.3"), iv.mpf([-0.2, 0.5])):
            value = g(x)
            assert hasattr(value, "a")  # an interval, not a number
            with mp.workprec(200):
                for end in (x.a, x.b):
                    exact = getattr(mp, fn.__name__)(mpf(end))
                    assert value.a <= exact <= value.b


def test_a_tanh_candidate_negative_for_e_below_minus_0_14_fails_the_sign_certificate():
    # z3 cannot take tanh, and interval boxes of it raised: the certificate was undecided
    u = sympy.log(1 / (1 - E**2)) * (sympy.tanh(4 * E) + sympy.Rational(1, 2))
    res = certify_sign(u, strict=True)
    assert res.status == "failed"
    assert res.witness["box"]["E"][1] < -0.13


def test_a_failed_eq22_names_no_covered_set(tmp_path):
    # the set (22) is claimed on is not 'covered' by a refutation
    from ubf_verify.checks import eq22

    path = tmp_path / "tbf_nohbar.toml"
    path.write_text(CANDIDATE.format(name="tbf_nohbar", V="log(1/(1 - E**2))/2", n="zero")
                    .replace("hbar1 = true", "hbar1 = false"))  # fmt: skip
    r = eq22.check(barrier=str(path))
    assert r.verdict == "failed"
    assert r.evidence["covered"] is None and "0 < |z| < k" in r.evidence["claimed_on"]


def test_a_candidate_negative_only_for_e_below_0_fails_though_z3_proves_e_above_0(design):
    # z3 proves f > 0 on E > 0 and refutes it on E < 0; the interval failure is on E < 0, so
    # the proof on the other side is no disagreement (the verdict was 'inconclusive', exit 0)
    r = barrier_claim.check(barrier=design("asym", "(k**2/2)*log(1/(1 - E**2)) + 2*k**2*E**3"))
    assert r.verdict == "failed"
    positive = r.evidence["parts"]["V > 0 on 0 < |E| < 1"]
    assert "disagreement" not in positive
    assert positive["cross_check"]["E > 0"]["status"] == "proven"
    assert r.counterexample["V > 0"]["box"]["E"][1] < 0
