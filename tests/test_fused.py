"""The fused backend against the interconnected reference model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ubf_verify.case import case_from_toml, case_text, load_case
from ubf_verify.control_law import control_terms, get_method
from ubf_verify.simulation import simulate
from ubf_verify.simulation.compiled import COMPILED_METHOD
from ubf_verify.simulation.fused import scalar_control_terms
from ubf_verify.simulation.layout import loop_parameters

T_SHORT = 20.0  # [s]


def _states(traj) -> np.ndarray:
    parts = [traj.eta, traj.nu] + ([traj.x2_hat] if traj.x2_hat is not None else [])
    return np.hstack(parts)


def _rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)
    return float(np.max(np.max(np.abs(a - b), axis=0) / scale))


def crossing_case(t_final: float = 10.0):
    """The paper's case with a surge disturbance of 400 N, far beyond what the bound allows."""
    text = case_text("paper").replace('name = "paper"', 'name = "crossing"')
    text = text.replace('u = "1.3 + 2*sin(0.02*t) + 1.5*sin(0.1*t)"', 'u = "400*sin(0.5*t)"')
    return case_from_toml(text, t_final=t_final)


@pytest.mark.parametrize("method", ["pbf", "tbf", "quadratic"])
@pytest.mark.parametrize("case_name", ["paper", "unconstrained"])
def test_scalar_control_terms_equal_control_terms(method, case_name):
    case = load_case(case_name)
    g = case.gains
    m = get_method(method)
    p = loop_parameters(case, m.use_hbar, observer=False)
    rng = np.random.default_rng(7)
    for _ in range(60):
        t = float(rng.uniform(0.0, 300.0))
        ref, lo, up = case.reference.jet(t), case.lower.jet(t), case.upper.jet(t)
        E = rng.uniform(-1.1, 1.1, 3) * rng.choice([1.0, 1e-3, 1e-9], 3)
        E[rng.integers(3)] = rng.choice([0.0, 0.9999, -0.99999999, 0.3])
        k = np.where(E > 0, up[0], lo[0])
        z1 = np.where(np.isfinite(k), E * np.where(np.isfinite(k), k, 1.0), E)
        eta = ref[0] + z1
        nu, d_hat = rng.normal(size=3), rng.normal(size=3) * 10
        a = control_terms(m, case.vessel, eta, nu, d_hat, ref, lo, up, g.H1, g.H2, g.beta)
        jet = np.concatenate([ref, lo, up]).ravel()  # the flat jet of simulation.layout
        b = scalar_control_terms(m, p, jet, eta, nu, d_hat)
        for name in a._fields:
            x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
            np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-12, err_msg=name)


@pytest.mark.parametrize(("method", "observer"), [("pbf", True), ("tbf", False)])
def test_fast_reproduces_reference(method, observer):
    case = load_case("paper")
    ref = simulate(case, method, observer, t_final=T_SHORT)
    fast = simulate(case, method, observer, t_final=T_SHORT, backend="fused")
    assert fast.t.shape == ref.t.shape
    assert ref.settings.backend == "reference" and fast.settings.backend == "fused"
    # The compiled integrator is recorded by the method it runs, at the same tolerances.
    assert fast.settings.solver == dataclasses.replace(ref.settings.solver, method=COMPILED_METHOD)
    same = dataclasses.replace(fast.settings, backend="reference", solver=ref.settings.solver)
    assert same == ref.settings
    assert _rel_diff(_states(fast), _states(ref)) < 1e-6
    assert fast.extra["n_rhs"] > 0
    assert not fast.violated and not ref.violated


def test_fast_metrics_match_reference_keys():
    case = load_case("paper")
    ref = simulate(case, "pbf", t_final=5.0).metrics()
    fast = simulate(case, "pbf", backend="fused", t_final=5.0).metrics()
    assert ref.keys() == fast.keys()
    np.testing.assert_allclose(fast["rms_tail"], ref["rms_tail"], rtol=1e-6)


def stopping_quadratic():
    """Plain backstepping, ended at a crossing like the barrier laws.

    The barrier laws keep the constraint even under a 400 N disturbance (as
    Theorem 2 says), so a terminal crossing is produced with this law.
    """
    return dataclasses.replace(get_method("quadratic"), stop_at_crossing=True)


def test_fast_terminal_crossing_time_and_axis():
    case = crossing_case()
    method = stopping_quadratic()
    ref = simulate(case, method, False, t_final=5.0)
    fast = simulate(case, method, False, t_final=5.0, backend="fused")
    assert ref.violated and fast.violated
    assert fast.axis_violation == ref.axis_violation == 0
    assert fast.t_violation == pytest.approx(ref.t_violation, abs=1e-6)
    np.testing.assert_array_equal(fast.t, ref.t)
    assert _rel_diff(_states(fast), _states(ref)) < 1e-6
    assert np.all(np.isfinite(fast.E)) and np.all(np.abs(fast.E) < 1.0)


def test_fast_recorded_crossing_runs_on():
    case = crossing_case()
    ref = simulate(case, "quadratic", False, t_final=2.0, dt=0.01)
    fast = simulate(case, "quadratic", False, t_final=2.0, dt=0.01, backend="fused")
    assert ref.violated and fast.violated and fast.t[-1] == 2.0
    assert fast.axis_violation == ref.axis_violation == 0
    # the reference interpolates the samples (dt = 0.01 s); the event is exact
    assert abs(fast.t_violation - ref.t_violation) < 1e-4


def test_a_user_barrier_runs_on_kernels_generated_from_its_own_definition(tmp_path):
    """A file that calls its tangent barrier "universal" runs its own V, not the universal one."""
    from ubf_verify.methods.registry import load_method, method_file_text
    from ubf_verify.simulation import simulate_ensemble

    text = method_file_text("tangent").replace('name = "tangent"', 'name = "universal"')
    path = tmp_path / "disguised.toml"
    path.write_text(text.replace('name = "universal"\nlabel', 'name = "disguised"\nlabel', 1))
    disguised = load_method(path)
    assert disguised.barrier.name == "universal"
    case = load_case("paper")
    ref = simulate(case, disguised, t_final=8.0)
    fast = simulate(case, disguised, backend="fused", t_final=8.0)
    batch = simulate_ensemble(case, disguised, t_final=8.0).trajectory(0)
    pbf = simulate(case, "pbf", backend="fused", t_final=8.0)
    assert _rel_diff(_states(fast), _states(ref)) < 1e-6
    assert _rel_diff(_states(batch), _states(ref)) < 1e-6
    assert _rel_diff(_states(pbf), _states(ref)) > 1e-4  # a different controller indeed
