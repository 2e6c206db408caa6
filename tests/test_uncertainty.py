"""Plant/controller mismatch, actuator saturation and measurement noise in a case.

Each is checked where it enters the loop (the right-hand side), against its own
definition (the noise formula, the clip), across backends, and for the nominal case,
which must compute exactly what it computes without these tables.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ubf_verify.case import CaseError, case_from_toml, load_case
from ubf_verify.case.uncertainty import MeasurementNoise, relative_vessel
from ubf_verify.simulation import simulate
from ubf_verify.simulation.fused import barrier_kernel, closed_loop_rhs
from ubf_verify.simulation.layout import jet_evaluator, loop_parameters
from ubf_verify.simulation.loop_parts import noise_scalar
from ubf_verify.vessel import vessel_rhs

PLANT = """
[plant]
relative = { m = 0.2, X_u = -0.2, Y_v = 0.2, N_r = -0.2 }
"""
ACTUATOR = """
[actuator]
tau_max = [30.0, 20.0, "inf"]
"""
NOISE = """
[noise]
eta = [0.02, 0.02, 0.002]
nu = [0.005, 0.005, 0.0005]
bandwidth = 1.0
components = 8
seed = 3
"""


def _case(extra: str, t_final: float = 40.0):
    base = load_case("paper", t_final=t_final)
    return case_from_toml(base.to_toml() + extra, source="u.toml")


def test_tables_round_trip_through_toml():
    case = _case(PLANT + ACTUATOR + NOISE)
    again = case_from_toml(case.to_toml(), source="again.toml")
    assert again == case
    assert case.plant.m == pytest.approx(1.2 * case.vessel.m)
    assert case.plant.X_u == pytest.approx(0.8 * case.vessel.X_u)
    assert case.plant.Iz == case.vessel.Iz
    assert np.array_equal(case.actuator.tau_max, [30.0, 20.0, math.inf])
    assert case.noise.components == 8 and case.noise.seed == 3
    assert not case.nominal and load_case("paper").nominal


@pytest.mark.parametrize(
    "extra, key",
    [
        ('[actuator]\ntau_max = [0, 1, 1]', "actuator.tau_max[0]"),
        ('[actuator]\ntau_max = [1, 1]', "actuator.tau_max"),
        ('[actuator]\ntau_max = [1, 1, "big"]', "actuator.tau_max[2]"),
        ('[actuator]\ntau_max = [1, 1, 1]\nrate = 3', "actuator.rate"),
        ('[noise]\neta = [1, 1]\nnu = [0, 0, 0]', "noise.eta"),
        ('[noise]\neta = [1, 1, -1]\nnu = [0, 0, 0]', "noise.eta[2]"),
        ('[noise]\neta = [1, 1, 1]\nnu = [0, 0, 0]\nbandwidth = 0', "noise.bandwidth"),
        ('[noise]\neta = [1, 1, 1]\nnu = [0, 0, 0]\nbandwidth = 1e4', "noise.bandwidth"),
        ('[noise]\neta = [1, 1, 1]\nnu = [0, 0, 0]\ncomponents = 99', "noise.components"),
        ('[noise]\neta = [1, 1, 1]\nnu = [0, 0, 0]\nseed = -1', "noise.seed"),
        ('[plant]\nrelative = { mm = 0.1 }', "plant.relative.mm"),
        ('[plant]\nrelative = { m = -1.0 }', "plant.relative.m"),
        ('[plant]\nrelative = {}', "plant.relative"),
        ('[plant]\nrelative = { m = 0.1 }\npreset = "cybership2"', "plant.preset"),
        ('[plant]\npreset = "nope"', "plant.preset"),
        ('[plant]\nrelative = { xg = 1000.0 }', "plant.relative"),
    ],
)
def test_bad_tables_name_the_key(extra, key):
    with pytest.raises(CaseError) as info:
        _case(extra)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith("u.toml: ")


def test_noise_formula_and_its_two_forms_agree():
    noise = MeasurementNoise(eta_std=[0.1, 0.2, 0.01], nu_std=[0.0, 0.05, 0.002],
                             bandwidth=2.0, components=12, seed=5)  # fmt: skip
    a, w, phi = noise.table
    assert a.shape == w.shape == phi.shape == (6, 12)
    assert np.all((w > 0.0) & (w <= 2.0)) and np.all((phi >= 0.0) & (phi < 2 * np.pi))
    t = np.linspace(0.0, 50.0, 7)
    direct = np.array([[np.sum(a[c] * np.cos(w[c] * ti + phi[c])) for c in range(6)] for ti in t])
    assert np.allclose(noise.sample(t), direct, rtol=1e-13, atol=1e-15)
    case = load_case("paper").replace(noise=noise)
    p = loop_parameters(case, True, True)
    for ti, row in zip(t, direct, strict=True):
        scalar = [noise_scalar(p, float(ti), c) for c in range(6)]
        assert np.allclose(scalar, row, rtol=1e-13, atol=1e-15)
    # the channel without noise is exactly zero; the RMS over a long window is sigma
    long = noise.sample(np.linspace(0.0, 20000.0, 400001))
    assert np.all(long[:, 3] == 0.0)
    rms = np.sqrt(np.mean(long**2, axis=0))
    nonzero = noise.std > 0
    assert np.allclose(rms[nonzero], noise.std[nonzero], rtol=0.15)


def test_right_hand_side_uses_the_plant_for_the_vessel_and_the_model_for_the_observer():
    case = _case(PLANT + ACTUATOR)
    from ubf_verify.control_law import get_method

    method = get_method("pbf")
    p = loop_parameters(case, method.use_hbar, True)
    jet = jet_evaluator(case)(3.0)
    x = [2.0, 3.5, 0.1, 0.3, -0.1, 0.02, 0.25, -0.05, 0.01]
    out = [0.0] * 9
    closed_loop_rhs(barrier_kernel(method), jet, 3.0, x, p, out)
    # the applied tau, recovered from the model's observer equation, is inside the limits
    nu = np.array(x[3:6])
    d_hat = case.gains.kappa1 * (nu - np.array(x[6:9]))
    tau = case.vessel.M @ np.array(out[6:9]) - d_hat + case.vessel.coriolis_damping(nu)
    assert np.all(np.abs(tau) <= case.actuator.tau_max * (1 + 1e-12))
    d = np.array(jet[27:30])
    eta_dot, nu_dot = vessel_rhs(case.plant, np.array(x[:3]), nu, tau, d)
    assert np.allclose(out[:3], eta_dot, rtol=1e-12)
    assert np.allclose(out[3:6], nu_dot, rtol=1e-10, atol=1e-12)
    eta_dot_m, nu_dot_m = vessel_rhs(case.vessel, np.array(x[:3]), nu, tau, d)
    assert not np.allclose(out[3:6], nu_dot_m, rtol=1e-6)


def test_the_nominal_tables_compute_exactly_the_nominal_loop():
    base = load_case("paper", t_final=30.0)
    same = """
[plant]
preset = "cybership2"
[actuator]
tau_max = ["inf", "inf", "inf"]
[noise]
eta = [0.0, 0.0, 0.0]
nu = [0.0, 0.0, 0.0]
"""
    case = case_from_toml(base.to_toml() + same, source="same.toml")
    assert case.nominal
    for backend, opts in (("fused", {}), ("batch", {}), ("fused", {"solver_method": "LSODA"})):
        a = simulate(base, "pbf", backend=backend, **opts)
        b = simulate(case, "pbf", backend=backend, **opts)
        assert np.array_equal(a.eta, b.eta) and np.array_equal(a.tau, b.tau), backend


def _key_metrics(m):
    return np.array(m["max_abs_E"] + m["max_abs_tau"] + m["rms_tail"] + [m["energy"]])


def test_backends_agree_on_a_loop_with_mismatch_saturation_and_noise():
    """python-control (sensor and actuator blocks), compiled, SciPy fused and SciPy batch."""
    case = _case(PLANT + ACTUATOR + NOISE)
    runs = {
        "compiled": simulate(case, "pbf", backend="fused"),
        "fused-lsoda": simulate(case, "pbf", backend="fused", solver_method="LSODA"),
        "batch-lsoda": simulate(case, "pbf", backend="batch", solver_method="LSODA"),
        "batch": simulate(case, "pbf", backend="batch"),
        "reference": simulate(case, "pbf", backend="reference"),
    }
    ref = _key_metrics(runs["compiled"].metrics())
    for name, traj in runs.items():
        m = traj.metrics()
        assert np.allclose(_key_metrics(m), ref, rtol=1e-5, atol=1e-8), name
        assert m["saturated_fraction"] is not None
    m = runs["compiled"].metrics()
    assert m["saturated_fraction"][0] > 0.0  # the surge limit of 30 N is hit at the start
    assert m["max_abs_tau"][0] <= 30.0 + 1e-9 and m["max_abs_tau"][1] <= 20.0 + 1e-9
    nominal = simulate(load_case("paper", t_final=40.0), "pbf", backend="fused").metrics()
    assert not np.allclose(_key_metrics(nominal), ref, rtol=1e-3)
    assert nominal["saturated_fraction"] is None


def test_streamed_metrics_equal_the_trajectory_metrics_with_uncertainty():
    from ubf_verify.simulation import ensemble_metrics

    case = _case(PLANT + ACTUATOR + NOISE)
    streamed = ensemble_metrics([case], "pbf")[0]
    whole = simulate(case, "pbf", backend="batch").metrics()
    for key in ("max_abs_E", "min_normalized_margin", "max_abs_tau", "rms_tail",
                "saturated_fraction"):  # fmt: skip
        assert np.allclose(streamed[key], whole[key], rtol=1e-9, atol=1e-12), key


def test_noise_reaches_the_controller_not_the_constraint():
    case = _case(NOISE)
    traj = simulate(case, "pbf", backend="fused")
    # z1 and E are of the true pose, tau of the measured one
    assert np.allclose(traj.z1, traj.eta - traj.eta_d, rtol=0, atol=1e-12)
    clean = simulate(case.replace(noise=None), "pbf", backend="fused")
    assert not np.allclose(traj.tau, clean.tau, rtol=1e-4)
    assert np.allclose(traj.eta, clean.eta, rtol=0, atol=0.5)  # small noise, small effect


def test_relative_vessel_refuses_a_plant_that_is_not_a_vessel():
    v = load_case("paper").vessel
    with pytest.raises(CaseError, match="positive definite"):
        relative_vessel(v, {"xg": 1000.0}, "x.toml", "plant.relative")
    assert relative_vessel(v, {}).as_dict() == v.as_dict()


def test_every_backend_watches_the_smaller_of_the_true_and_the_measured_margin():
    """A barrier law is undefined where the pose it sees leaves the set, so with noise the
    crossing event of every backend is the smaller of the two margins."""
    from ubf_verify.control_law import get_method
    from ubf_verify.simulation.compiled import loop_module
    from ubf_verify.simulation.events import MarginEvent, margin
    from ubf_verify.simulation.vectorized import StackedLoop

    loud = NOISE.replace("eta = [0.02, 0.02, 0.002]", "eta = [0.6, 0.02, 0.002]")
    case = _case(loud, t_final=20.0)
    method = get_method("pbf")
    jets = jet_evaluator(case)
    p = loop_parameters(case, method.use_hbar, True)
    module = loop_module(case, method)
    x = np.array([2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    checked = 0
    for t in np.linspace(0.0, 20.0, 41):
        jet = jets(float(t))
        true = margin(x[:3], jet)
        seen = margin(x[:3] + case.noise.sample(float(t))[:3], jet)
        expected = min(true, seen)
        checked += seen < true
        assert MarginEvent(jets, True, case.noise)(float(t), x) == pytest.approx(expected)
        assert module.margin(float(t), x, p) == pytest.approx(expected, rel=1e-12)
        loop = StackedLoop([case], method, True)
        assert loop.margins(float(t), x)[0] == pytest.approx(expected, rel=1e-12)
    assert checked > 5  # the measured pose had the smaller margin at several instants
    nominal = load_case("paper", t_final=20.0)
    assert MarginEvent(jets, True, nominal.noise)(1.0, x) == margin(x[:3], jets(1.0))
