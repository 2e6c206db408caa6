"""Every proven/certified verdict covers exactly the set and the law it names (issue 18).

Each verdict is fed a deliberately broken design and must not survive it; each symbolic or
interval verdict is cross-checked with z3 and a disagreement is a failure here.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ubf_verify.case import load_case
from ubf_verify.case.model import Gains
from ubf_verify.checks import barrier as barrier_claim
from ubf_verify.checks import eq22, exp_bound, smt, thm1_9, thm1_10, thm1_certified, upsilon
from ubf_verify.cli import app
from ubf_verify.methods.definition import E
from ubf_verify.sign_certificate import certify_boundary, certify_sign

runner = CliRunner()

TBF_TEXT = """name = "{name}"
label = "traditional barrier"
[barrier]
name = "traditional"
V = "log(1/(1 - E**2))/2"
[law]
n = "zero"
hbar1 = {hbar1}
observer = false
"""

CANDIDATE = """name = "{name}"
[barrier]
V = "{V}"
[law]
n = "zero"
hbar1 = true
observer = true
"""

#: Negative only on a sliver 7e-12 < 1 - |E| < 5e-11 (where |log(1-E^2) + 24| < 1), and -> inf.
SLIVER = "E**2*((log(1/(1 - E**2)) - 24)**2 - 1)"
#: The same sliver near 1 - |E| = 1e-40.
DEEP_SLIVER = "E**2*((log(1/(1 - E**2)) - 92)**2 - 1)"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("designs")
    out = {}
    for name, hbar1 in (("tbf_nohbar", "false"), ("tbf_hbar", "true")):
        out[name] = root / f"{name}.toml"
        out[name].write_text(TBF_TEXT.format(name=name, hbar1=hbar1))
    for name, V in (("sliver", SLIVER), ("deep", DEEP_SLIVER),
                    ("neg", "k**2*(E**2/2 - E**4)/(1 - E**2)")):
        out[name] = root / f"{name}.toml"
        out[name].write_text(CANDIDATE.format(name=name, V=V))
    return {k: str(v) for k, v in out.items()}


# -- defect 1: eq22 is about the law the method defines ----------------------------------------


def test_eq22_without_hbar1_fails_with_the_exact_counterexample(files):
    r = eq22.check(barrier=files["tbf_nohbar"])
    assert r.verdict == "failed"
    assert r.evidence["law"]["hbar1"] is False
    w = r.counterexample["z1 > 0 (k = k_u)"]["witness"]
    assert (w["k_u"], w["z"], w["k_u_dot"], w["value_exact"]) == (1, "1/2", -3, "1")
    for region in r.counterexample.values():  # the second method finds one too
        assert float(region["z3_witness"]["value"]) > 0
    assert all(c["status"] == "refuted" for c in r.evidence["cross_check"].values())


def test_eq22_with_hbar1_is_proven_and_is_the_paper_law(files):
    r = eq22.check(barrier=files["tbf_hbar"])
    assert r.verdict == "proven"
    assert r.evidence["law"]["hbar1"] is True
    assert "Hbar1" in r.evidence["law"]["z1_dot"]
    assert all(c["status"] == "proven" for c in r.evidence["cross_check"].values())


def test_cli_eq22_reads_the_law_from_the_method_file(files):
    res = runner.invoke(app, ["check", "--barrier", files["tbf_nohbar"], "--claims", "eq22",
                              "--json"])
    assert res.exit_code == 1, res.output
    (row,) = json.loads(res.stdout[res.stdout.index("["):])
    assert row["verdict"] == "failed" and row["counterexample"]
    res = runner.invoke(app, ["check", "--barrier", files["tbf_hbar"], "--claims", "eq22",
                              "--json"])
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout[res.stdout.index("["):])
    assert row["verdict"] == "proven"


@pytest.mark.parametrize("barrier", ["universal", "traditional", "quadratic"])
def test_eq22_and_z3_agree_on_the_builtin_laws(barrier):
    r = eq22.check(barrier=barrier)
    assert r.verdict == "proven" and "disagreement" not in r.evidence
    assert {c["status"] for c in r.evidence["cross_check"].values()} == {"proven"}
    assert "covered" in r.evidence and "0 < |z| < k" in r.evidence["covered"]


def test_eq22_stronger_claim_fails_in_both_methods():
    r = eq22.check(barrier="universal", h1_factor=2.0)
    assert r.verdict == "failed"
    assert all(c["status"] == "refuted" for c in r.evidence["cross_check"].values())


def test_a_disagreement_of_the_two_methods_is_not_a_proof(monkeypatch):
    fake = smt.SmtResult("refuted", "stub: a confirmed counterexample", model={"z": "1/2"})
    monkeypatch.setattr(smt, "eq22_condition", lambda *a, **k: fake)
    r = eq22.check(barrier="traditional")
    assert r.verdict == "inconclusive" and "z3 says refuted" in r.evidence["disagreement"]


# -- defect 2: certificates reach |E| = 1 -----------------------------------------------------


def test_barrier_negative_on_a_sliver_below_the_bound_is_not_certified(files):
    r = barrier_claim.check(barrier=files["sliver"])
    assert r.verdict == "failed", r.evidence["parts"]["V > 0 on 0 < |E| < 1"]
    box = r.counterexample["V > 0"]["box"]
    d_lo, d_hi = (float(x) for x in box["d"])
    assert 6e-12 < d_lo <= d_hi < 6e-11  # inside the sliver, beyond the old 1 - 1e-9
    # z3 cannot decide the logarithm exactly; it must not claim the opposite
    statuses = {c["status"] for c in
                r.evidence["parts"]["V > 0 on 0 < |E| < 1"]["cross_check"].values()}
    assert "proven" not in statuses


@pytest.mark.slow
def test_barrier_negative_far_below_the_bound_is_not_certified(files):
    r = barrier_claim.check(barrier=files["deep"])
    assert r.verdict in ("failed", "inconclusive")
    if r.verdict == "inconclusive":
        assert r.evidence["uncovered"]


@pytest.mark.parametrize("name", ["universal", "traditional", "tangent"])
def test_barrier_certified_covers_the_whole_open_set(name):
    r = barrier_claim.check(barrier=name)
    assert r.verdict == "certified"
    assert r.evidence["covered"]["V > 0"].startswith("0 < |E| < 1")
    assert r.evidence["uncovered"] is None
    cross = r.evidence["parts"]["V > 0 on 0 < |E| < 1"]["cross_check"]
    assert {c["status"] for c in cross.values()} == {"proven"}


def test_negative_rational_candidate_fails_in_both_methods(files):
    r = barrier_claim.check(barrier=files["neg"])
    assert r.verdict == "failed"
    cross = r.evidence["parts"]["V > 0 on 0 < |E| < 1"]["cross_check"]
    assert {c["status"] for c in cross.values()} == {"refuted"}


def test_certify_sign_without_the_boundary_part_is_never_certified():
    u = E**2
    assert certify_sign(u, strict=True, sides=(1,)).status == "certified"
    r = certify_sign(u, strict=True, sides=(1,), boundary=False)
    assert r.status == "passed" and r.evidence["uncovered"]


def test_boundary_part_proves_growth_by_the_derivative_in_d():
    good = certify_boundary(E**2 / (2 * (1 - E**2)) + sympy_log() / 2, 1, strict=False,
                            delta=1e-6)
    assert good["status"] == "certified" and good["last_box_argument"].startswith("u(b)")


def sympy_log():
    import sympy

    return sympy.log(1 - E**2)


def test_thm1_certified_covers_the_open_set_or_says_what_it_leaves():
    r = thm1_certified.check(barrier="universal")
    assert r.verdict == "certified" and r.evidence["covered"].startswith("0 < |E| < 1")
    assert thm1_certified.check(barrier="universal", upper_factor=0.999).verdict == "failed"


@pytest.mark.slow
def test_thm1_certified_tangent_reaches_the_bound_by_splitting_the_pole_of_cot():
    # tan(pi E^2/2)/pi - E^2/(2(1 - E^2)) is inf - inf at |E| = 1 for plain intervals
    t = thm1_certified.check(barrier="tangent")
    assert t.verdict == "certified" and t.evidence["covered"].startswith("0 < |E| < 1")
    part = t.evidence["upper"]["boundary_part"]["E > 0"]
    assert "cot x = 1/x + s" in part["last_box_argument"]


# -- defect 5: labels -------------------------------------------------------------------------


def test_upsilon_reports_identity_and_kernel_test_separately():
    r = upsilon.check(barrier="universal")
    parts = r.evidence["parts"]
    assert parts["symbolic identity"]["verdict"] == "proven"
    assert parts["float kernel test"]["verdict"] == "passed"
    assert parts["float kernel test"]["points"] == upsilon.POINTS
    assert r.verdict == "proven"


@pytest.mark.parametrize("mod", [thm1_9, thm1_10])
def test_theorem1_worst_point_is_where_the_sides_differ(mod):
    r = mod.check(barrier="universal", examples=100)
    for side in ("lower", "upper"):
        w = r.evidence[side]["worst"]
        assert w["log10_relative_slack"] >= r.evidence["measurable_log10"]
        assert abs(w["E"]) > 1e-8  # not the draw closest to 0
        assert r.evidence[side]["touching"] >= 0


# -- broken designs of Theorem 2's preconditions -----------------------------------------------


@pytest.mark.parametrize("change", [{"H2": [0.4, 0.4, 0.4]}, {"kappa1": 0.5}])
def test_exp_bound_refuses_a_design_outside_theorem2(change):
    case = load_case("paper")
    g = case.gains
    gains = Gains(H1=g.H1, H2=change.get("H2", g.H2), kappa1=change.get("kappa1", g.kappa1),
                  beta=g.beta)
    r = exp_bound.check(case=case.replace(gains=gains), barrier="universal", t_final=1.0)
    assert r.verdict not in ("passed", "proven", "certified")
    assert not all(r.evidence["constants"]["preconditions"].values())


def test_upsilon_fails_when_the_kernel_is_not_the_gradient(monkeypatch):
    from ubf_verify.barriers import Barrier

    good = Barrier.dV_dz
    monkeypatch.setattr(Barrier, "dV_dz", lambda self, z, k, **kw: good(self, z, k, **kw)
                        * (1 + 1e-9))  # fmt: skip
    r = upsilon.check(barrier="universal")
    assert r.verdict == "failed"
    assert r.evidence["parts"]["symbolic identity"]["verdict"] == "proven"
    assert r.evidence["parts"]["float kernel test"]["verdict"] == "failed"


@pytest.mark.slow
@pytest.mark.parametrize("barrier", ["universal", "traditional", "quadratic", "tangent",
                                     "tbf_nohbar", "tbf_hbar", "neg"])
def test_z3_never_contradicts_the_primary_verdict(barrier, files):
    barrier = files.get(barrier, barrier)
    for mod in (eq22, barrier_claim):
        r = mod.check(barrier=barrier)
        assert "disagreement" not in r.evidence
        assert "disagreement" not in r.evidence.get("parts", {}).get("V > 0 on 0 < |E| < 1", {})
