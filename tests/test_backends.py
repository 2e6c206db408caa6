"""Backends behind one interface, samples from one loop evaluation, built-in cases parsed once."""

from __future__ import annotations

import numpy as np
import pytest

from ubf_verify.case import case_from_toml, load_case
from ubf_verify.errors import UserInputError
from ubf_verify.simulation import BACKENDS, Backend, simulate
from ubf_verify.simulation.backends import FusedBackend
from ubf_verify.simulation.layout import loop_parameters
from ubf_verify.simulation.settings import BACKEND_DESCRIPTIONS
from ubf_verify.simulation.trajectory import SampledRun, build_trajectory
from ubf_verify.simulation.vectorized import trajectory_from_loop

#: Signals a trajectory stores, compared between the loop's samples and the numpy law.
SIGNALS = ("z1", "z2", "E", "k_lower", "k_upper", "eta_d", "tau", "d", "d_hat", "alpha",
           "Upsilon", "n", "Hbar1", "V1", "V2")  # fmt: skip

UNCERTAIN = """
[plant]
relative = { m = 0.2, X_u = -0.2, Y_v = 0.2, N_r = -0.2 }

[actuator]
tau_max = [30.0, 20.0, "inf"]

[noise]
eta = [0.02, 0.02, 0.002]
nu = [0.005, 0.005, 0.0005]
bandwidth = 1.0
components = 8
seed = 3
"""


def test_every_backend_is_registered_once_with_its_description():
    assert list(BACKENDS) == list(BACKEND_DESCRIPTIONS)
    for name, backend in BACKENDS.items():
        assert isinstance(backend, Backend)
        assert backend.name == name


def test_simulate_refuses_an_unknown_backend_before_any_work():
    with pytest.raises(UserInputError, match="unknown backend 'fast'.*reference, fused, batch"):
        simulate("paper", "pbf", backend="fast")


def test_single_case_backends_refuse_ensembles():
    case = load_case("paper")
    settings = BACKENDS["fused"].resolve(case, "pbf", None, dt=0.05)
    with pytest.raises(UserInputError, match="batch"):
        BACKENDS["fused"].run_ensemble(
            [case], settings.controller, settings, case.eta0[None], case.nu0[None],
            chunk=1, workers=1,
        )  # fmt: skip


def _assert_same_samples(a, b, rtol=1e-12):
    for name in SIGNALS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape, name
        finite = np.isfinite(y)
        assert np.array_equal(np.isfinite(x), finite), name
        scale = 1.0 + np.abs(y[finite])
        assert np.max(np.abs(x[finite] - y[finite]) / scale, initial=0.0) <= rtol, name


@pytest.mark.parametrize(
    "case_name,method", [("paper", "pbf"), ("paper", "tbf"), ("symmetric-tv", "pbf"),
                         ("paper", "quadratic")],
)  # fmt: skip
def test_compiled_samples_equal_the_numpy_law(case_name, method):
    """The samples of a compiled run come from its loop; the numpy law is the oracle."""
    traj = simulate(case_name, method, backend="fused", t_final=20.0)
    assert traj.settings.solver.method == "Adams"
    oracle = build_trajectory(
        SampledRun(traj.case, traj.settings, traj.t, traj.eta, traj.nu, traj.x2_hat)
    )
    _assert_same_samples(traj, oracle)
    assert traj.tau_cmd is None and oracle.tau_cmd is None


@pytest.mark.parametrize("backend,options", [("reference", {}), ("batch", {}),
                                             ("fused", {"solver_method": "LSODA"})])  # fmt: skip
def test_every_backends_samples_equal_the_numpy_law(backend, options):
    traj = simulate("paper", "pbf", backend=backend, t_final=10.0, **options)
    oracle = build_trajectory(
        SampledRun(traj.case, traj.settings, traj.t, traj.eta, traj.nu, traj.x2_hat)
    )
    _assert_same_samples(traj, oracle)


def test_compiled_samples_with_mismatch_saturation_and_noise():
    case = case_from_toml(load_case("paper", t_final=20.0).to_toml() + UNCERTAIN, source="u.toml")
    traj = simulate(case, "pbf", backend="fused")
    oracle = build_trajectory(
        SampledRun(case, traj.settings, traj.t, traj.eta, traj.nu, traj.x2_hat)
    )
    _assert_same_samples(traj, oracle)
    np.testing.assert_allclose(traj.tau_cmd, oracle.tau_cmd, rtol=1e-12, atol=1e-9)
    assert np.any(traj.tau_cmd != traj.tau)  # the actuator saturates in this run


def test_a_wrong_sample_column_is_caught():
    """The comparison above fails when the loop's samples are not the law's."""
    traj = simulate("paper", "pbf", backend="fused", t_final=20.0)
    oracle = build_trajectory(
        SampledRun(traj.case, traj.settings, traj.t, traj.eta, traj.nu, traj.x2_hat)
    )
    traj.alpha, traj.Upsilon = traj.Upsilon, traj.alpha
    with pytest.raises(AssertionError):
        _assert_same_samples(traj, oracle)


def test_trajectory_from_loop_keeps_the_solver_status():
    traj = simulate("paper", "pbf", backend="fused", t_final=5.0)
    p = loop_parameters(traj.case, traj.settings.controller.use_hbar, traj.settings.observer)
    x = np.hstack([traj.eta, traj.nu, traj.x2_hat])
    again = trajectory_from_loop(
        traj.case, traj.settings, traj.t, x, p, solver_success=False, solver_message="stopped"
    )
    assert not again.solver_success and again.solver_message == "stopped"
    np.testing.assert_array_equal(again.tau, traj.tau)


def test_fused_with_a_scipy_method_runs_on_python_floats():
    backend = FusedBackend()
    case = load_case("paper", t_final=5.0)
    settings = backend.resolve(case, "pbf", None, dt=0.05, solver_method="LSODA")
    assert settings.solver.method == "LSODA"
    traj = backend.run(case, settings.controller, settings)
    assert "n_steps" not in traj.extra  # the compiled integrator records its steps


def test_builtin_cases_are_parsed_once_per_content_and_override():
    assert load_case("paper") is load_case("paper")
    short = load_case("paper", t_final=30.0)
    assert short is load_case("paper", t_final=30.0)
    assert short is not load_case("paper") and short.t_final == 30.0
    assert load_case("paper", t_final=None) is load_case("paper")
    with pytest.raises(UserInputError):
        load_case("paper", t_final=[1.0])  # an unhashable override is still refused


def _mixed_members():
    paper = load_case("paper", t_final=20.0)
    other = load_case("symmetric-tv", t_final=20.0)
    stiff = paper.replace(gains=type(paper.gains)(**{**paper.gains.__dict__, "kappa1": 3.0}))
    return [paper, other, stiff, paper]


def _member_states(members, rng):
    rows = []
    for c in members:
        eta = c.reference.value(1.5) + rng.normal(scale=0.05, size=3)
        rows.append(np.concatenate([eta, rng.normal(size=3), rng.normal(size=3)]))
    return np.array(rows)


@pytest.mark.parametrize("compiled", [True, False])
def test_stacked_loop_is_each_members_own_loop(compiled, monkeypatch):
    """An ensemble integrates the single run's loop, member by member."""
    from ubf_verify.control_law import get_method
    from ubf_verify.simulation import vectorized
    from ubf_verify.simulation.compiled import event_margin
    from ubf_verify.simulation.fused import FusedLoop

    if not compiled:
        monkeypatch.setattr(vectorized, "numba_available", lambda: False)
    members = _mixed_members()
    method = get_method("pbf")
    loop = vectorized.StackedLoop(members, method, observer=True)
    X = _member_states(members, np.random.default_rng(5))
    t = 1.5
    dy = loop.rhs(t, X.ravel()).reshape(X.shape)
    margins = loop.margins(t, X.ravel())
    for i, c in enumerate(members):
        single = FusedLoop(c, method, True)
        np.testing.assert_allclose(dy[i], single.rhs(t, X[i]), rtol=1e-12, atol=1e-12)
        assert margins[i] == pytest.approx(event_margin(single.jets(t), t, X[i], single.p))
    loop.select(np.array([3, 1]))
    again = loop.rhs(t, X[[3, 1]].ravel()).reshape(2, -1)
    np.testing.assert_allclose(again, dy[[3, 1]], rtol=1e-12, atol=1e-12)
    assert loop.jets(t).shape == (2, 36)


def test_scipy_ensemble_equals_serial_runs_of_the_same_loop():
    members = _mixed_members()[:2]
    from ubf_verify.simulation import simulate_ensemble

    batch = simulate_ensemble(members, "pbf", t_final=10.0, solver_method="LSODA")
    assert batch.settings.solver.method == "LSODA"
    for i, c in enumerate(members):
        serial = simulate(c, "pbf", backend="fused", t_final=10.0, solver_method="LSODA")
        # one shared step size against each member's own: the same loop to solver tolerance
        np.testing.assert_allclose(batch.eta[i], serial.eta, rtol=0, atol=1e-5)
