"""The per-axis parts of the certificate: the cascade ultimate bound and the box region."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ubf_verify.case import load_case
from ubf_verify.certify.barrier_part import axis_barrier_part
from ubf_verify.certify.box_region import (
    BoxSettings,
    W_z_of,
    box_region,
    dtilde_box,
    invariant_box,
    z2_set,
)
from ubf_verify.certify.horizon import horizon_for
from ubf_verify.certify.run import certify
from ubf_verify.certify.saturation import SaturationSettings, _time_table, horizon_of_law
from ubf_verify.control_law import control_terms
from ubf_verify.methods.registry import resolve_method
from ubf_verify.simulation.fused import FusedLoop

PAPER = load_case("paper")
M = PAPER.vessel.M
U_DOT = np.array([0.19, 0.489979, 0.129807])  # the certified box of the paper case


@pytest.fixture(scope="module")
def paper_axes():
    choice = resolve_method("pbf")
    m = choice.method
    lo, up = PAPER.lower.components, PAPER.upper.components
    k_exprs = [c.expr for c in lo + up] + [c.derivatives[1] for c in lo + up]
    hz = horizon_for(k_exprs, PAPER.t_final)
    axes = [axis_barrier_part(m.barrier.definition, derive_n=m.barrier.derive_n,
                              use_hbar=m.use_hbar, H1=float(PAPER.gains.H1[i]),
                              beta=float(PAPER.gains.beta), lower=lo[i], upper=up[i],
                              horizon=hz) for i in range(3)]  # fmt: skip
    return choice, axes, hz


def test_cascade_bound_is_much_tighter_than_one_level_and_above_the_runs():
    r = certify("paper", "pbf", falsify=False)
    casc = r.evidence["ultimate_bounds"]["cascade"]
    # rho_i = Z_i / H1_i with Z from {z2^T M z2 / 2 <= c}
    assert casc["rho"][0] == pytest.approx(casc["Z"][0] / 4.0, rel=1e-5)
    # x and y: under 0.1 m (one level gives about 1.1-1.3 m); the heading keeps the constraint
    assert r.ultimate_bound_z1[0] < 0.1 and r.ultimate_bound_z1[1] < 0.1
    assert math.isinf(casc["bound"][2])
    assert r.ultimate_bound_z1[2] == pytest.approx(0.35, rel=1e-6)
    assert all(b >= t for b, t in zip(r.ultimate_bound_z1, r.tail_max_abs_z1, strict=True))


def test_d_tilde_box_faces_point_inward_and_a_negative_gain_has_none():
    d = dtilde_box(M, 40.0, U_DOT)
    assert d["status"] == "certified"
    delta = np.array(d["delta"])
    # at least the decoupled steady value M_ii U_dot_i / kappa1 on each axis
    assert np.all(delta >= np.diag(M) * U_DOT / 40.0)
    assert dtilde_box(M, -1.0, U_DOT)["status"] != "certified"
    # property: (30) driven by a bang-bang d_dot in the box never leaves the box
    Mi = np.linalg.inv(M)
    rng = np.random.default_rng(3)
    for _ in range(3):
        signs = rng.choice([-1.0, 1.0], size=(40, 3))

        def rhs(t, x, signs=signs):
            return signs[min(int(t), 39)] * U_DOT - 40.0 * Mi @ x

        x0 = rng.uniform(-1, 1, 3) * delta * 0.99
        sol = solve_ivp(rhs, (0, 40), x0, max_step=0.05, rtol=1e-9, atol=1e-12)
        assert np.all(np.abs(sol.y).max(axis=1) <= delta)


def test_z2_face_cannot_be_certified_for_a_too_small_zeta_or_a_weak_H2():
    delta = dtilde_box(M, 40.0, U_DOT)["delta"]
    ups = [0.1, 0.1, 0.05]
    st = BoxSettings()
    assert z2_set(M, [2.0, 2.0, 2.0], delta, ups, (0.5, 0.5), st)["status"] == "certified"
    assert z2_set(M, [2.0, 2.0, 2.0], delta, ups, (0.05, 0.5), st)["status"] != "certified"
    assert z2_set(M, [0.05, 0.05, 0.05], delta, ups, (0.5, 0.5), st)["status"] != "certified"


def test_runs_from_inside_a_certified_box_stay_inside_and_within_its_tau_bound(paper_axes):
    """Property: the certified box is forward invariant and the law stays within its bound."""
    from ubf_verify.certify.saturation import tau_enclosure

    choice, axes, hz_k = paper_axes
    m = choice.method
    delta = dtilde_box(M, PAPER.gains.kappa1, U_DOT)["delta"]
    sat = SaturationSettings()
    table = _time_table(PAPER, m.use_hbar, horizon_of_law(PAPER), sat.time_boxes)
    box = invariant_box(PAPER, choice, 0.6, axes=axes, horizon_k=hz_k, w_box=delta,
                        settings=BoxSettings())  # fmt: skip
    assert box["status"] == "certified", box.get("reason")
    tau_sup, _ = tau_enclosure(PAPER, choice, 1.0, None, table, sat, barrier_levels=box["a"],
                               Q=box["Q"], d_tilde_box=delta)  # fmt: skip
    Q = np.asarray(box["Q"])
    defn = m.barrier.definition
    g = PAPER.gains
    loop = FusedLoop(PAPER, m, True)
    rng = np.random.default_rng(5)
    for _ in range(3):
        t0 = float(rng.uniform(0, 100))
        ref, lo, up = PAPER.reference.jet(t0), PAPER.lower.jet(t0), PAPER.upper.jet(t0)
        z1 = rng.uniform(-0.9, 0.9, 3) * np.asarray(box["face_radius"])
        eta0 = ref[0] + z1
        ct = control_terms(m, PAPER.vessel, eta0, np.zeros(3), np.zeros(3), ref, lo, up,
                           g.H1, g.H2, g.beta)  # fmt: skip
        u = rng.normal(size=3)
        z2 = u * math.sqrt(2 * 0.9 / float(u @ Q @ u))
        nu0 = np.asarray(ct.alpha) + z2
        dt0 = rng.uniform(-0.9, 0.9, 3) * np.asarray(delta)
        d0 = PAPER.disturbance_scale * PAPER.disturbance.value(t0)
        x2hat0 = nu0 - (d0 - dt0) / g.kappa1  # d_hat = kappa1 (nu - x2_hat) = d - d_tilde
        x0 = np.concatenate([eta0, nu0, x2hat0])
        sol = solve_ivp(loop.rhs, (t0, t0 + 40.0), x0, rtol=1e-9, atol=1e-11, max_step=0.05,
                        t_eval=np.linspace(t0, t0 + 40.0, 801))  # fmt: skip
        assert sol.success
        for t, x in zip(sol.t, sol.y.T, strict=True):
            ref, lo, up = PAPER.reference.jet(t), PAPER.lower.jet(t), PAPER.upper.jet(t)
            d = PAPER.disturbance_scale * PAPER.disturbance.value(t)
            d_hat = g.kappa1 * (x[3:6] - x[6:9])
            c = control_terms(m, PAPER.vessel, x[:3], x[3:6], d_hat, ref, lo, up, g.H1, g.H2,
                              g.beta)  # fmt: skip
            V = [float(defn.mp_V(float(e), float(k))) for e, k in zip(c.E, c.k, strict=True)]
            assert all(v <= a for v, a in zip(V, box["a"], strict=True))
            assert W_z_of(Q, c.z2) <= 1.0
            assert np.all(np.abs(d - d_hat) <= np.asarray(delta))
            assert np.all(np.abs(c.tau) <= np.asarray(tau_sup))


def test_box_region_certifies_with_wide_limits_and_names_what_the_paper_limits_need(paper_axes):
    choice, axes, hz_k = paper_axes
    st = BoxSettings(s_grid=(0.6, 0.7), refine_steps=0)
    P32 = np.eye(3)
    wide = box_region(PAPER, choice, np.array([8000.0, 8000.0, 1100.0]), axes=axes,
                      horizon_k=hz_k, box=U_DOT, P32=P32, settings=st)  # fmt: skip
    # both levels are invariant and within the limits: the larger is the region
    assert wide["status"] == "certified" and wide["region"]["s"] == 0.7
    assert [t["within_tau_max"] for t in wide["tried"]] == [True, True]
    assert wide["c_star"] > 0 and not wide["initial"]["inside"]
    tight = box_region(PAPER, choice, np.array([60.0, 60.0, 8.0]), axes=axes, horizon_k=hz_k,
                       box=U_DOT, P32=P32, settings=st)  # fmt: skip
    assert tight["status"] == "inconclusive" and tight["region"] is None
    # the enclosure is an upper bound: no drawn state of the box needs more
    assert np.all(np.asarray(wide["region"]["tau_sampled_max"])
                  <= np.asarray(wide["region"]["tau_sup"]))  # fmt: skip
    # with the paper's limits a drawn state of the smallest invariant box already saturates
    assert tight["limits_exceeded_by_a_state_of_that_box"]["tau"] > 8.0
    assert "no tighter enclosure" in tight["reason"]
    need = np.asarray(tight["tau_max_min_for_region"])
    assert np.all(need > [60.0, 60.0, 8.0])
    assert need / np.array([60.0, 60.0, 8.0]) == pytest.approx(need[0] / 60.0)
