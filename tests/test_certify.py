"""Theorem 2 certified for the implemented loop (ubf_verify.certify): each part can fail."""

import json
import math

import numpy as np
import pytest
import sympy
from typer.testing import CliRunner

from ubf_verify.case import load_case
from ubf_verify.certify.barrier_part import BarrierSettings, axis_barrier_part
from ubf_verify.certify.horizon import common_period, horizon_for
from ubf_verify.certify.run import certify, initial_V2
from ubf_verify.certify.sprocedure import (
    QuadraticProgram,
    optimise,
    solve_fixed_beta1,
    verify_exact,
)
from ubf_verify.control_law import control_terms
from ubf_verify.kinematics import rotation
from ubf_verify.loop_symbolic import error_loop
from ubf_verify.methods.registry import load_method, resolve_method
from ubf_verify.vessel import cybership2, vessel_rhs

PAPER = load_case("paper")
M = cybership2.M
BOX = np.array([0.5, 0.6, 0.4])

NO_HBAR_TBF = """name = "tbf_nohbar"
label = "traditional, no Hbar1"
[barrier]
name = "traditional"
V = "log(1/(1 - E**2))/2"
[law]
n = "zero"
hbar1 = false
observer = false
"""


@pytest.fixture(scope="module")
def pbf_paper():
    return certify("paper", "pbf", simulate_tail=False)


def test_paper_pbf_certified_and_tighter_than_the_paper(pbf_paper):
    r = pbf_paper
    d = r.as_dict()
    assert d["thm2-certified"] == "certified" and d["ultimate-bound"] == "certified"
    assert 0 < r.beta1 <= 8.0 and r.beta2 > 0 and math.isclose(r.c, r.beta2 / r.beta1)
    # the paper's radius sqrt(2 beta2/beta1) with (33)-(34) is about 60 m
    assert 55 < d["paper_radius"] < 65
    assert all(10 * b <= d["paper_radius"] for b in r.ultimate_bound_z1)
    # the exact inverse of the universal barrier never exceeds sqrt(2c) (V >= z^2/2)
    assert all(b <= r.ultimate_bound_z1_sqrt2c * (1 + 1e-6) for b in r.ultimate_bound_z1)
    ev = d["evidence"]
    assert ev["symbolic_split"]["cross_terms_cancel"]
    assert ev["barrier_part"]["horizon"]["periodic"]
    assert ev["assumption1_box"]["horizon"]["periodic"]
    assert json.dumps(d, allow_nan=False)


def test_error_loop_split_and_z2_dot_equal_the_implemented_law():
    """The cross terms cancel symbolically, and M z2_dot of the symbolic loop equals
    M (nu_dot - alpha_dot) of control_terms and the vessel at random states."""
    m = resolve_method("pbf")
    el = error_loop(m, ("u", "l", "u"))
    assert el.split_residual() == 0
    rng = np.random.default_rng(3)
    g = PAPER.gains
    for _ in range(5):
        t = float(rng.uniform(0, 300))
        ref, lo, up = PAPER.reference.jet(t), PAPER.lower.jet(t), PAPER.upper.jet(t)
        E = np.array([0.4, -0.3, 0.5]) * rng.uniform(0.2, 1.0, 3)  # signs of el.sides
        k = np.where(E > 0, up[0], lo[0])
        eta = ref[0] + E * k
        nu = rng.normal(size=3)
        d_hat = rng.normal(size=3)
        d = PAPER.disturbance.value(t)
        ct = control_terms(m.method, PAPER.vessel, eta, nu, d_hat, ref, lo, up, g.H1, g.H2)
        _, nu_dot = vessel_rhs(PAPER.vessel, eta, nu, ct.tau, d)
        lhs = M @ (nu_dot - ct.alpha_dot)
        R = rotation(eta[2])
        rhs = (d - d_hat) - g.H2 * ct.z2 - R.T @ ct.Upsilon
        assert np.allclose(lhs, rhs, rtol=1e-9, atol=1e-9)
        subs = {el.psi: eta[2]}
        for i, (a, side) in enumerate(zip(("x", "y", "psi"), el.sides, strict=True)):
            kk = up[0][i] if side == "u" else lo[0][i]
            subs.update({el.z1[i]: ct.z1[i], el.z2[i]: ct.z2[i], el.d_tilde[i]: (d - d_hat)[i],
                         el.H2[i, i]: g.H2[i],
                         sympy.Symbol(f"k_{side}_{a}", positive=True): kk})  # fmt: skip
        sym = np.array([float(x) for x in el.M_z2_dot.xreplace(subs)])
        assert np.allclose(sym, lhs, rtol=1e-9, atol=1e-9)


def test_sdp_point_is_verified_exactly_and_a_perturbed_point_is_not():
    program = QuadraticProgram(M, np.array([2.0, 2, 2]), 40.0, BOX, observer=True)
    q = solve_fixed_beta1(program, 0.05)
    assert q.status == "certified" and q.min_pivot > 0
    bad = verify_exact(program, 0.05, q.P, q.lam * 0.5)
    assert bad.status != "certified"


@pytest.mark.parametrize("H2, kappa1", [([-0.1, 2.0, 2.0], 40.0), ([2.0, 2.0, 2.0], -1.0)])
def test_unstable_z2_or_observer_cannot_be_certified(H2, kappa1):
    best, _ = optimise(QuadraticProgram(M, np.array(H2), kappa1, BOX, observer=True), 8.0)
    assert best.status != "certified"


def test_paper_preconditions_are_not_needed_by_the_certificate():
    """H2 - I/2 not positive definite and kappa1 <= 1 break (33), not (32): the
    (z2, d_tilde) loop is a cascade of two stable systems. The certificate says so, with a
    larger c (the runs of the slow property test confirm it independently)."""
    best, _ = optimise(QuadraticProgram(M, np.array([0.3, 0.3, 0.3]), 0.5, BOX, observer=True), 8.0)
    assert best.status == "certified"
    good, _ = optimise(QuadraticProgram(M, np.array([2.0, 2, 2]), 40.0, BOX, observer=True), 8.0)
    assert best.c > 10 * good.c


def test_traditional_barrier_without_hbar1_fails_where_the_bound_moves_faster_than_H1(tmp_path):
    path = tmp_path / "tbf_nohbar.toml"
    path.write_text(NO_HBAR_TBF)
    m = load_method(str(path))
    hz = horizon_for([c.expr for c in PAPER.lower.components], PAPER.t_final)
    kw = dict(derive_n=False, use_hbar=False, beta=0.0, lower=PAPER.lower.components[0],
              upper=PAPER.upper.components[0], horizon=hz, settings=BarrierSettings())
    weak = axis_barrier_part(m.barrier.definition, H1=0.02, **kw)
    assert weak.status == "failed"
    w = weak.witness
    assert w is not None and abs(w["E"]) < 1 and w["B_over_k^p_plus_beta1_f_at_beta1_0"] > 0
    # the same law with the paper's H1 = 4 dominates the bound's rate: certified, beta1 < 2 H1
    strong = axis_barrier_part(m.barrier.definition, H1=4.0, **kw)
    assert strong.status == "certified" and 0 < strong.beta1_max < 8.0


def test_cli_exit_1_when_a_claim_fails(tmp_path):
    """The law without Hbar1 and a weak H1 = 0.02: (32) fails, and the command says so with
    exit 1 after printing the result (as `check` does)."""
    from ubf_verify.case import case_text
    from ubf_verify.cli import app

    method = tmp_path / "tbf_nohbar.toml"
    method.write_text(NO_HBAR_TBF)
    case = tmp_path / "weak.toml"
    case.write_text(case_text("paper").replace("H1 = [4.0, 4.0, 4.0]", "H1 = [0.02, 0.02, 0.02]"))
    res = CliRunner().invoke(app, ["certify", "--case", str(case), "--method", str(method),
                                   "--json", "--no-falsify"])  # fmt: skip
    assert res.exit_code == 1, res.output
    assert "failed: thm2-certified" in res.output


def test_common_period_of_sinusoids():
    t = sympy.Symbol("t", real=True)
    assert math.isclose(common_period([sympy.sin(t / 50) + sympy.cos(t / 10 - 1)]),
                        2 * math.pi * 50)  # fmt: skip
    assert common_period([t * sympy.sin(t)]) is None


def test_cli_bad_input_one_line_exit_2():
    from ubf_verify.cli import app

    runner = CliRunner()
    for args in (["--tau-max", "1,2"], ["--tau-max", "1,x,3"], ["--case", "nope"],
                 ["--method", "nope"]):  # fmt: skip
        res = runner.invoke(app, ["certify", *args])
        assert res.exit_code == 2
        assert len(res.output.strip().splitlines()) == 1 and "error:" in res.output


def test_tau_max_below_the_feedforward_certifies_no_region():
    r = certify("unconstrained", "pbf", tau_max=[0.1, 0.1, 0.01], simulate_tail=False,
                falsify=False)  # fmt: skip
    assert r.certified
    assert r.verdicts["saturation-region"].verdict != "certified"
    assert r.saturation["c_star"] is None


def _V2_of_run(traj, method, P):
    from ubf_verify.control_law import barrier_sum

    k = np.where(traj.z1 > 0, traj.k_upper, traj.k_lower)
    V1 = barrier_sum(method.barrier, traj.z1, k)
    dt = traj.d - traj.d_hat
    return (V1 + 0.5 * np.einsum("ti,ij,tj->t", traj.z2, M, traj.z2)
            + 0.5 * np.einsum("ti,ij,tj->t", dt, P, dt))  # fmt: skip


def test_runs_from_inside_stay_below_the_certified_bound(pbf_paper):
    """Property: V2(t) <= V2(0) exp(-beta1 t) + c along runs from drawn initial states."""
    from ubf_verify.simulation import simulate

    r = pbf_paper
    P = np.array(r.P)
    m = resolve_method("pbf").method
    rng = np.random.default_rng(11)
    ref, lo, up = PAPER.reference.jet(0.0), PAPER.lower.jet(0.0), PAPER.upper.jet(0.0)
    for _ in range(2):
        E = rng.uniform(-0.6, 0.6, 3)
        eta0 = ref[0] + E * np.where(E > 0, up[0], lo[0])
        ct = control_terms(m, PAPER.vessel, eta0, np.zeros(3), np.zeros(3), ref, lo, up,
                           PAPER.gains.H1, PAPER.gains.H2)  # fmt: skip
        nu0 = ct.alpha + rng.normal(scale=0.2, size=3)
        case = PAPER.replace(eta0=eta0, nu0=nu0, t_final=60.0, tail_start=20.0)
        traj = simulate(case, m, True, backend="fused")
        V2 = _V2_of_run(traj, m, P)
        assert math.isclose(V2[0], initial_V2(case, m, True, P)["V2"], rel_tol=1e-9)
        bound = V2[0] * np.exp(-r.beta1 * traj.t) + r.c
        assert np.all(V2 <= bound * (1 + 1e-6))


USER_METHOD = """name = "rational"
label = "rational barrier"
[barrier]
name = "rational"
V = "k**2*E**2/(2*(1 - E**2))"
[law]
n = "derived"
hbar1 = true
observer = true
"""


@pytest.mark.slow
@pytest.mark.parametrize("method", ["tangent", "tbf-obs", "FILE"])
def test_other_methods_certify_on_the_paper_case(method, tmp_path):
    if method == "FILE":
        path = tmp_path / "rational.toml"
        path.write_text(USER_METHOD)
        method = str(path)
    r = certify("paper", method, simulate_tail=False)
    assert r.certified and r.verdicts["ultimate-bound"].verdict == "certified"
    assert all(b < r.paper["paper_radius"] / 10 for b in r.ultimate_bound_z1)


@pytest.mark.slow
def test_quadratic_law_is_not_given_an_ultimate_bound_from_the_constraint():
    r = certify("paper", "quadratic", simulate_tail=False)
    assert r.verdicts["ultimate-bound"].verdict == "inconclusive"


@pytest.mark.slow
def test_weak_gains_certify_and_runs_agree():
    """H2 = 0.3 I and kappa1 = 0.5 violate (33)'s preconditions; (32) is certified anyway, and
    runs (an independent check) stay below the certified bound."""
    from ubf_verify.case import Gains
    from ubf_verify.simulation import simulate

    weak = PAPER.replace(gains=Gains(H1=np.array([4.0, 4, 4]), H2=np.array([0.3, 0.3, 0.3]),
                                     kappa1=0.5), t_final=80.0, tail_start=20.0)  # fmt: skip
    r = certify(weak, "pbf", simulate_tail=False)
    assert r.certified and r.paper.get("c") is None  # (33) gives no beta1 > 0 here
    m = resolve_method("pbf").method
    traj = simulate(weak, m, True, backend="fused")
    V2 = _V2_of_run(traj, m, np.array(r.P))
    assert np.all(V2 <= (V2[0] * np.exp(-r.beta1 * traj.t) + r.c) * (1 + 1e-6))


@pytest.mark.slow
def test_region_under_limits_and_runs_inside_never_saturate():
    """A region is certified where one exists (no bounds, a reference at rest, so the
    simulator's start x2_hat(0) = 0 can lie inside it); runs from inside never saturate and
    the falsifier's runs just outside are reported."""
    from ubf_verify.case.uncertainty import Actuator
    from ubf_verify.signals import VectorSignal
    from ubf_verify.simulation import simulate

    rest = VectorSignal.from_texts(["0", "0", "0"], where="reference", allow_inf=False)
    base = load_case("unconstrained").replace(reference=rest, t_final=40.0, tail_start=10.0)
    tau_max = np.array([1e5, 1e5, 1e5])  # the enclosure of tau is loose (README)
    r = certify(base, "pbf", tau_max=tau_max, simulate_tail=False, falsify_runs=2)
    sat = r.saturation
    assert r.verdicts["saturation-region"].verdict == "certified"
    assert sat["c_star"] > r.c
    assert sat["falsified"]["outside_level"], sat["falsified"]
    m = resolve_method("pbf").method
    P = np.array(r.P)
    rng = np.random.default_rng(2)
    ran = 0
    for _ in range(6):
        start = base.replace(eta0=rng.uniform(-0.05, 0.05, 3), nu0=np.zeros(3),
                             actuator=Actuator(tau_max))  # fmt: skip
        if initial_V2(start, m, True, P)["V2"] > sat["c_star"]:
            continue
        traj = simulate(start, m, True, backend="fused")
        cmd = traj.tau_cmd if traj.tau_cmd is not None else traj.tau
        assert np.max(np.abs(cmd) / tau_max) < 1
        V2 = _V2_of_run(traj, m, P)
        assert np.all(V2 <= sat["c_star"] * (1 + 1e-6))
        ran += 1
    assert ran > 0


def test_barrier_form_of_the_certificate_is_the_loops():
    """The form barrier_part bounds is the loop's barrier part; a wrong law choice is not."""
    from ubf_verify.certify.run import _barrier_form_matches

    for mid, derive_n in (("pbf", True), ("tbf", False)):
        ch = resolve_method(mid)
        el = error_loop(ch, ("l", "l", "l"))
        defn = ch.method.barrier.definition
        assert _barrier_form_matches(el, defn, derive_n)
        assert not _barrier_form_matches(el, defn, not derive_n)


@pytest.mark.parametrize("observer", [True, False])
def test_lmi_is_the_quadratic_part_of_the_loop(observer):
    """x^T L x equals the loop's Q + beta1 (z2'Mz2 + d_tilde'P d_tilde)/2 - sum lambda d_dot^2."""
    from ubf_verify.certify.sprocedure import lmi_matrix

    el = error_loop("pbf" if observer else "pbf-noobs")
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3))
    P = A @ A.T + np.eye(3)
    H2 = rng.uniform(0.5, 3, 3)
    kappa1, beta1 = 7.0, 0.3
    lam = rng.uniform(0.1, 1, 3)
    Mi = np.linalg.inv(M)
    L = lmi_matrix((M, Mi), H2, kappa1, beta1, P, lam, observer)
    for _ in range(3):
        z2, dt, dd = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        subs = {el.kappa1: kappa1}
        for i in range(3):
            subs.update({el.z2[i]: z2[i], el.d_tilde[i]: dt[i], el.d_dot[i]: dd[i],
                         el.H2[i, i]: H2[i]})  # fmt: skip
            for j in range(3):
                subs.update({el.P[i, j]: P[i, j], el.M_inv[i, j]: Mi[i, j]})
        Q = float(sympy.sympify(el.quadratic_part).xreplace(subs))
        x = np.concatenate([z2, dt, dd]) if observer else np.concatenate([z2, dt])
        rhs = Q + beta1 * (z2 @ M @ z2) / 2
        rhs += (beta1 * (dt @ P @ dt) / 2 - lam @ dd**2) if observer else -lam @ dt**2
        assert math.isclose(float(x @ L @ x), rhs, rel_tol=1e-10, abs_tol=1e-10)
