"""The compiled closed loop against the Python-float loop and the python-control reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ubf_verify.case import case_from_toml, case_text, load_case
from ubf_verify.control_law import get_method
from ubf_verify.simulation import backends, compiled, ensemble_metrics, simulate, simulate_ensemble
from ubf_verify.simulation.events import margin
from ubf_verify.simulation.fused import FusedLoop
from ubf_verify.simulation.layout import jet_evaluator, loop_parameters
from ubf_verify.simulation.settings import resolve_settings

METRIC_KEYS = (
    "max_abs_E", "min_margin", "min_normalized_margin", "rms_tail", "max_abs_z1_tail",
    "max_abs_tau", "energy", "dhat_rms_error_tail",
)  # fmt: skip


def _crossing_case(t_final: float = 10.0):
    """The paper's case with a surge disturbance of 400 N, far beyond what the bound allows."""
    text = case_text("paper").replace('name = "paper"', 'name = "crossing"')
    text = text.replace('u = "1.3 + 2*sin(0.02*t) + 1.5*sin(0.1*t)"', 'u = "400*sin(0.5*t)"')
    return case_from_toml(text, t_final=t_final)


def _rel(a, b) -> float:
    a = np.asarray([np.nan if v is None else v for v in np.atleast_1d(a)], float)
    b = np.asarray([np.nan if v is None else v for v in np.atleast_1d(b)], float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), 1e-300), initial=0.0))


@pytest.mark.parametrize(
    ("case_name", "method"),
    [
        ("paper", "pbf"),
        ("paper", "tangent"),
        ("unconstrained", "tbf"),
        ("asymmetric-ti", "quadratic"),
    ],
)
def test_compiled_right_hand_side_and_event_equal_the_python_loop(method, case_name):
    case = load_case(case_name)
    m = get_method(method)
    module = compiled.loop_module(case, m)
    jets = jet_evaluator(case)
    rng = np.random.default_rng(3)
    for observer in (True, False):
        loop = FusedLoop(case, m, observer)
        p = loop_parameters(case, m.use_hbar, observer)
        n = 9 if observer else 6
        for _ in range(40):
            t = float(rng.uniform(0.0, case.t_final))
            jet = jets(t)
            x = rng.normal(scale=0.5, size=n)
            x[:3] += jet[:3]
            got = np.empty(n)
            module.rhs(t, x, p, got)
            np.testing.assert_allclose(got, loop.rhs(t, x), rtol=1e-12, atol=1e-12)
            assert module.margin(t, x, p) == pytest.approx(margin(x[:3], jet), rel=1e-14)
        np.testing.assert_allclose(np.asarray(module.jets(1.5)), jets(1.5), rtol=1e-14)


@pytest.mark.parametrize("solver", compiled.COMPILED_METHODS)
@pytest.mark.parametrize(("method", "observer"), [("pbf", True), ("tbf", False)])
def test_compiled_run_matches_the_reference_model(method, observer, solver):
    # 120 s reach into the tail window (from 100 s), so every metric is exercised. At the
    # case's rtol 1e-8 the two differ by up to 1.4e-5 relative on the tail maximum of |z1|
    # (a few mm against a 60 m path), mostly the reference's own error (LSODA at 1e-8 is
    # 1e-5 off a 1e-12 solution there, either compiled integrator 4e-6 or less); at 1e-10
    # both are well inside 1e-6.
    kw = dict(t_final=120.0, rtol=1e-10, atol=1e-12)
    ref = simulate("paper", method, observer, backend="reference", **kw)
    fast = simulate("paper", method, observer, backend="fused", solver_method=solver, **kw)
    assert fast.settings.solver.method == solver
    assert fast.metrics()["solver"]["backend"] == "fused"
    np.testing.assert_array_equal(fast.t, ref.t)
    states = np.hstack([fast.eta, fast.nu]) - np.hstack([ref.eta, ref.nu])
    assert np.max(np.abs(states)) < 1e-5
    mf, mr = fast.metrics(), ref.metrics()
    for key in METRIC_KEYS:
        if mr[key] is None:
            assert mf[key] is None
            continue
        assert _rel(mf[key], mr[key]) <= 1e-6, key


def test_python_float_fallback_equals_compiled(monkeypatch):
    compiled_run = simulate("paper", "pbf", backend="fused", t_final=30.0)
    monkeypatch.setattr(compiled, "numba_available", lambda: False)
    monkeypatch.setattr(backends, "numba_available", lambda: False)
    python_run = simulate("paper", "pbf", backend="fused", t_final=30.0)
    assert python_run.settings.solver.method == "LSODA"
    mc, mp = compiled_run.metrics(), python_run.metrics()
    for key in ("max_abs_E", "max_abs_tau", "energy"):
        assert _rel(mc[key], mp[key]) <= 1e-6, key


def test_explicit_scipy_method_keeps_the_python_path():
    traj = simulate("paper", "pbf", backend="fused", t_final=5.0, solver_method="LSODA")
    assert traj.settings.solver.method == "LSODA"


def test_compiled_step_limit_is_a_settings_error():
    from ubf_verify.simulation.settings import SolverStepLimit

    with pytest.raises(SolverStepLimit, match="steps"):
        simulate("paper", "pbf", backend="fused", t_final=50.0, max_steps=20)


def test_compiled_ensemble_members_equal_single_runs_and_metrics_stream():
    case = load_case("paper", t_final=120.0)
    rng = np.random.default_rng(11)
    eta0 = case.eta0 + rng.normal(scale=0.2, size=(5, 3))
    nu0 = np.tile(case.nu0, (5, 1))
    members = [case] * 5
    settings = resolve_settings(case, "pbf", backend="batch")
    res = compiled.run_ensemble(members, settings, eta0, nu0, workers=2)
    streamed = compiled.ensemble_metrics(members, settings, eta0, nu0, workers=1)
    single_settings = resolve_settings(case, "pbf", backend="fused")
    for i in range(5):
        fused = compiled.compiled_settings(single_settings)
        single = backends.BACKENDS["fused"].run(dataclasses.replace(case, eta0=eta0[i]),
                                                fused.controller, fused)  # fmt: skip
        traj = res.trajectory(i)
        np.testing.assert_array_equal(traj.eta, single.eta)
        m_stored, m_streamed = traj.metrics(), streamed[i]
        for key in METRIC_KEYS:
            assert _rel(m_streamed[key], m_stored[key]) <= 1e-12, key
        assert m_streamed["n_samples"] == m_stored["n_samples"]
        assert m_streamed["t_end"] == m_stored["t_end"]


@pytest.mark.parametrize("observer", [True, False])
def test_streamed_and_stored_metrics_name_the_same_method_id(observer):
    """A streamed ensemble names its runs as Trajectory.metrics does: ``pbf-noobs`` too."""
    case = load_case("paper", t_final=2.0)
    streamed = ensemble_metrics(case, "pbf", observer, eta0=case.eta0[None, :],
                                nu0=case.nu0[None, :])  # fmt: skip
    stored = simulate(case, "pbf", observer, backend="fused").metrics()
    assert streamed[0]["method"] == stored["method"] == ("pbf" if observer else "pbf-noobs")
    assert streamed[0]["observer"] is stored["observer"] is observer


def test_compiled_ensemble_holds_a_crossing_member_and_spares_the_others():
    crossing = _crossing_case(t_final=5.0)
    calm = load_case("paper", t_final=5.0)
    # Plain backstepping ended at a crossing: the barrier laws keep even a 400 N disturbance.
    method = dataclasses.replace(get_method("quadratic"), stop_at_crossing=True)
    res = simulate_ensemble([calm, crossing, calm], method, False)
    assert res.settings.solver.method == compiled.COMPILED_METHOD
    assert res.t_violation[0] is None and res.t_violation[2] is None
    ref = simulate(crossing, method, False, backend="fused")
    assert res.t_violation[1] == ref.t_violation
    k = int(res.n_samples[1])
    assert k == ref.t.size < res.t.size
    assert np.all(res.eta[1, k:] == res.eta[1, k])
    np.testing.assert_array_equal(res.eta[0], res.eta[2])
    np.testing.assert_array_equal(res.eta[0], simulate(calm, method, False, backend="fused").eta)


@pytest.mark.parametrize("solver", compiled.COMPILED_METHODS)
def test_compiled_crossing_is_located_where_the_reference_finds_it(solver):
    # A planted crossing: 400 N of surge disturbance against plain backstepping, which
    # leaves the constraint after 1.24 s; each integrator locates it on its own interpolant.
    crossing = _crossing_case(t_final=5.0)
    method = dataclasses.replace(get_method("quadratic"), stop_at_crossing=True)
    kw = dict(rtol=1e-10, atol=1e-12)
    ref = simulate(crossing, method, False, backend="reference", **kw)
    fast = simulate(crossing, method, False, backend="fused", solver_method=solver, **kw)
    assert ref.t_violation is not None and 1.0 < ref.t_violation < 1.5
    assert fast.axis_violation == ref.axis_violation
    assert abs(fast.t_violation - ref.t_violation) < 1e-9
    np.testing.assert_array_equal(fast.t, ref.t)


def test_adams_is_recorded_and_refused_by_the_reference_backend():
    from ubf_verify.errors import SettingsError

    fast = simulate("paper", "pbf", backend="fused", t_final=5.0, solver_method="Adams")
    assert fast.metrics()["solver"]["method"] == "Adams"
    rk = simulate("paper", "pbf", backend="fused", t_final=5.0, solver_method="RK45")
    assert rk.metrics()["solver"]["method"] == "RK45"
    assert fast.extra["nfev"] < rk.extra["nfev"]
    with pytest.raises(SettingsError, match="compiled backends"):
        simulate("paper", "pbf", backend="reference", t_final=5.0, solver_method="Adams")


def test_adams_without_numba_is_a_settings_error(monkeypatch):
    from ubf_verify.errors import SettingsError

    monkeypatch.setattr(backends, "numba_available", lambda: False)
    with pytest.raises(SettingsError, match="numba"):
        simulate("paper", "pbf", backend="fused", t_final=5.0, solver_method="Adams")
