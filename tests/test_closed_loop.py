"""Closed loop: exact alpha_dot, limits, crossings, tolerance stability, the paper case."""

import dataclasses

import numpy as np
import pytest
import scipy.integrate

from ubf_verify.case import case_from_toml, case_text, load_case
from ubf_verify.control_law import control_terms
from ubf_verify.methods.registry import load_method
from ubf_verify.simulation import SolverStepLimit, build_closed_loop, simulate

PAPER = load_case("paper")


def _terms(case, method, eta, nu, d_hat, t):
    g = case.gains
    return control_terms(
        load_method(method), case.vessel, eta, nu, d_hat,
        case.reference.jet(t), case.lower.jet(t), case.upper.jet(t), g.H1, g.H2, g.beta,
    )  # fmt: skip


@pytest.mark.parametrize("method", ["pbf", "tbf"])
@pytest.mark.parametrize("t0", [0.7, 3.3, 11.9])
def test_alpha_dot_is_the_exact_derivative_along_the_closed_loop(method, t0):
    """alpha_dot of Eq. (28) against a 7-point central difference of alpha(t).

    The states around t0 come from a tight DOP853 integration of the interconnected
    closed loop started on the simulated trajectory, so the difference quotient
    sees the true flow, not an interpolant.
    """
    observer = load_method(method).default_observer
    traj = simulate(PAPER, method, observer, t_final=t0, dt=t0 / 10)
    clsys = build_closed_loop(PAPER, method, observer)
    x0 = np.concatenate([traj.eta[-1], traj.nu[-1]] + ([traj.x2_hat[-1]] if observer else []))
    h = 1e-3
    offsets = np.arange(-3, 4)

    def flow(t_end):
        sol = scipy.integrate.solve_ivp(
            lambda t, x: clsys.dynamics(t, x, np.zeros(12)), (t0, t_end), x0, method="DOP853",
            rtol=1e-13, atol=1e-13, dense_output=True,
        )  # fmt: skip
        return sol.sol

    fwd, bwd = flow(t0 + 3 * h), flow(t0 - 3 * h)
    states = [fwd(t0 + j * h) if j >= 0 else bwd(t0 + j * h) for j in offsets]
    alphas = []
    for j, x in zip(offsets, states, strict=True):
        d_hat = PAPER.gains.kappa1 * (x[3:6] - x[6:9]) if observer else np.zeros(3)
        alphas.append(_terms(PAPER, method, x[:3], x[3:6], d_hat, t0 + j * h).alpha)
    w = np.array([-1, 9, -45, 0, 45, -9, 1]) / (60 * h)
    fd = np.tensordot(w, np.array(alphas), axes=1)
    x = states[3]
    d_hat = PAPER.gains.kappa1 * (x[3:6] - x[6:9]) if observer else np.zeros(3)
    exact = _terms(PAPER, method, x[:3], x[3:6], d_hat, t0).alpha_dot
    np.testing.assert_allclose(exact, fd, rtol=1e-7, atol=1e-8 * np.abs(exact).max())


def test_controller_is_finite_on_zero_and_boundary_inputs():
    """interconnect's first pass feeds zeros; a NaN there reads as an algebraic loop."""
    for method in ("pbf", "tbf", "quadratic"):
        terms = _terms(PAPER, method, np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
        assert np.all(np.isfinite(terms.tau)) and not terms.inside
        ref = PAPER.reference.jet(0.0)[0]
        k_u = PAPER.upper.jet(0.0)[0]
        for E in (1.0, 1.0 - 1e-15, -1.0, 1.5):
            eta = ref + E * k_u if E > 0 else ref + E * PAPER.lower.jet(0.0)[0]
            terms = _terms(PAPER, method, eta, np.zeros(3), np.zeros(3), 0.0)
            assert np.all(np.isfinite(terms.tau)), (method, E)
            assert bool(terms.inside) == (abs(E) < 1)


def test_universal_controller_at_infinite_bounds_is_quadratic_backstepping():
    """Remark 2: with k = inf the universal law is plain backstepping, exactly."""
    case = load_case("unconstrained")
    rng = np.random.default_rng(1)
    eta = rng.normal(size=(64, 3)) * [3, 3, 0.5]
    nu = rng.normal(size=(64, 3))
    d_hat = rng.normal(size=(64, 3))
    t = rng.uniform(0, 300, size=64)
    ref, inf = case.reference.jet(t), case.lower.jet(t)
    g = case.gains
    pbf = control_terms(load_method("pbf"), case.vessel, eta, nu, d_hat, ref, inf, inf, g.H1, g.H2)
    quad = control_terms(
        load_method("quadratic"), case.vessel, eta, nu, d_hat, ref, inf, inf, g.H1, g.H2
    )
    np.testing.assert_array_equal(pbf.tau, quad.tau)
    a = simulate(case, "pbf", t_final=20)
    b = simulate(case, "quadratic", t_final=20)
    np.testing.assert_array_equal(a.eta, b.eta)


def _crossing_case():
    text = case_text("paper").replace(
        'u = "1.3 + 2*sin(0.02*t) + 1.5*sin(0.1*t)"', 'u = "300"'
    )
    return case_from_toml(text, source="test:crossing", t_final=10)


def test_crossing_stops_a_run_and_is_reported_without_nan():
    case = _crossing_case()
    stopping = dataclasses.replace(load_method("quadratic"), name="quadratic-stop",
                                   stop_at_crossing=True)  # fmt: skip
    traj = simulate(case, stopping, observer=False)
    m = traj.metrics()
    assert m["violated"] and m["axis_violation"] == "x"
    assert traj.t[-1] < m["t_violation"] < traj.t[-1] + 2 * traj.settings.dt
    assert m["max_abs_E"][0] == 1.0
    for arr in (traj.eta, traj.tau, traj.V1, traj.V2, traj.E):
        assert np.all(np.isfinite(arr))
    # Plain backstepping is defined beyond the set: it runs on and records the crossing.
    cont = simulate(case, "quadratic", observer=False).metrics()
    assert cont["violated"] and cont["t_end"] == 10.0
    assert cont["t_violation"] == pytest.approx(m["t_violation"], abs=traj.settings.dt)


def test_figures_do_not_move_when_tolerances_are_tightened_tenfold():
    base = simulate(PAPER, "pbf", t_final=15, rtol=1e-8, atol=1e-10)
    tight = simulate(PAPER, "pbf", t_final=15, rtol=1e-9, atol=1e-11)
    for name in ("eta", "z1", "tau", "d_hat"):
        a, b = getattr(base, name), getattr(tight, name)
        span = np.ptp(a, axis=0) + 1e-12
        # 1e-4 of each axis range is far below one pixel of the figures.
        assert np.max(np.abs(a - b) / span) < 1e-4, name


def test_solver_settings_are_recorded():
    traj = simulate(PAPER, "tbf", t_final=2, solver_method="BDF", rtol=1e-7, atol=1e-9)
    m = traj.metrics()
    assert m["solver"] == {
        "method": "BDF", "rtol": 1e-7, "atol": 1e-9, "max_step": 0.5, "backend": "reference"
    }
    assert m["observer"] is False and m["method"] == "tbf"


def test_paper_case_keeps_the_constraint_and_settles_with_the_observer():
    """Theorem 2 on the paper's own simulation: |E_i| < 1 throughout, small tail errors."""
    traj = simulate(PAPER, "pbf")
    m = traj.metrics()
    assert not m["violated"] and m["t_end"] == 300.0
    assert max(m["max_abs_E"]) < 1.0
    assert all(v > 0 for v in m["min_margin"])
    # "Small" tail error: under a tenth of the tightest bound on each axis.
    t = np.linspace(0.0, 300.0, 30001)
    tightest = np.minimum(PAPER.lower.value(t), PAPER.upper.value(t)).min(axis=0)
    assert np.all(np.array(m["max_abs_z1_tail"]) < 0.1 * tightest), (m, tightest)
    # The observer tracks the disturbance to a small fraction of its size.
    d_scale = np.abs(traj.d).max(axis=0)
    assert np.all(np.array(m["dhat_rms_error_tail"]) < 0.1 * d_scale)


def test_a_bound_touching_zero_between_grid_points_is_refused_before_any_run():
    """Positivity is proven on the horizon, not sampled: a zero off every grid is found."""
    from ubf_verify.case import CaseError

    text = case_text("paper").replace('"0.85 + 0.6*sin(0.05*t)"', '"abs(t - 0.123456)"')
    with pytest.raises(CaseError, match=r"falls below 1e-09 at t = 0\.123456 s"):
        case_from_toml(text, source="test:touching-zero", t_final=1)


def test_a_creeping_solver_ends_with_an_error_not_a_hang():
    """A huge initial speed makes the solver creep; the step limit ends the run."""
    text = case_text("paper").replace("nu = [0.0, 0.0, 0.0]", "nu = [1000.0, 0.0, 0.0]")
    case = case_from_toml(text, source="test:creep", t_final=1)
    with pytest.raises(SolverStepLimit, match=r"t = 0\.0006"):
        simulate(case, "pbf", backend="fused", solver_method="LSODA", max_steps=3000)
    with pytest.raises(SolverStepLimit, match="max_steps"):
        simulate(case, "pbf", max_steps=300)
    # The compiled integrator ends at a run limit too; it says which and where.
    with pytest.raises(SolverStepLimit, match=r"run limit: the step size .* at t = 0\.0006"):
        simulate(case, "pbf", backend="fused", max_steps=3000)
