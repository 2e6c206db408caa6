"""The batch backend against serial fused runs, its step limit, and the bench command."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from ubf_verify.bench import metric_difference
from ubf_verify.case import case_from_toml, case_text, load_case
from ubf_verify.cli import app
from ubf_verify.control_law import get_method
from ubf_verify.errors import UserInputError
from ubf_verify.simulation import (
    SolverStepLimit,
    initial_states_inside,
    simulate,
    simulate_ensemble,
)
from ubf_verify.simulation.compiled import COMPILED_METHOD

T_SHORT = 20.0  # [s]


def crossing_case(t_final: float = 10.0):
    """The paper's case with a surge disturbance of 400 N, far beyond what the bound allows."""
    text = case_text("paper").replace('name = "paper"', 'name = "crossing"')
    text = text.replace('u = "1.3 + 2*sin(0.02*t) + 1.5*sin(0.1*t)"', 'u = "400*sin(0.5*t)"')
    return case_from_toml(text, t_final=t_final)


def stopping_quadratic():
    """Plain backstepping ended at a crossing (the barrier laws keep the constraint)."""
    return dataclasses.replace(get_method("quadratic"), stop_at_crossing=True)


def test_initial_states_inside_is_deterministic_and_inside():
    case = load_case("paper")
    eta0, nu0 = initial_states_inside(case, 50, seed=3, margin=0.9)
    again, _ = initial_states_inside(case, 50, seed=3, margin=0.9)
    np.testing.assert_array_equal(eta0, again)
    z1 = eta0 - case.reference.value(0.0)
    k = np.where(z1 > 0, case.upper.value(0.0), case.lower.value(0.0))
    assert np.all(np.abs(z1 / k) < 0.9)
    assert nu0.shape == (50, 3)


def test_batch_reproduces_serial_fast_runs():
    case = load_case("paper")
    eta0, nu0 = initial_states_inside(case, 3, seed=0)
    batch = simulate_ensemble(case, "pbf", eta0=eta0, nu0=nu0, t_final=T_SHORT)
    assert len(batch) == 3
    assert batch.eta.shape == (3, batch.t.size, 3)
    assert batch.settings.solver.method == COMPILED_METHOD  # compiled, each member its own steps
    metrics = batch.metrics()
    for i in range(3):
        member = case.replace(eta0=eta0[i], nu0=nu0[i])
        serial = simulate(member, "pbf", backend="fused", t_final=T_SHORT)
        assert metric_difference(metrics[i], serial.metrics()) < 1e-6


def test_batch_of_different_cases_and_bdf():
    cases = [load_case("paper"), load_case("symmetric-ti"), load_case("paper")]
    batch = simulate_ensemble(cases, "tbf", t_final=5.0, solver_method="BDF")
    assert batch.settings.solver.method == "BDF" and batch.stats["jac_sparsity"]
    assert len(batch.cases) == 3
    for i, c in enumerate(cases):
        serial = simulate(c, "tbf", t_final=5.0, solver_method="BDF", backend="fused")
        assert metric_difference(batch.metrics()[i], serial.metrics()) < 1e-5


def test_crossing_member_leaves_the_others_untouched():
    method = stopping_quadratic()
    paper, crossing = load_case("paper"), crossing_case()
    cases = [paper, crossing, paper]
    eta0, nu0 = initial_states_inside(paper, 3, seed=5)
    eta0[1] = crossing.eta0
    # The stacked SciPy path, which restarts without the crossing member (the compiled
    # path integrates members apart: tests/test_compiled.py).
    kw = dict(solver_method="LSODA")
    batch = simulate_ensemble(cases, method, False, eta0=eta0, nu0=nu0, t_final=5.0, **kw)
    assert batch.t_violation[0] is None and batch.t_violation[2] is None
    assert batch.axis_violation[1] == 0 and batch.stats["n_restarts"] == 1
    assert np.all(np.isfinite(batch.eta)) and np.all(np.isfinite(batch.nu))
    n = int(batch.n_samples[1])
    assert n < batch.t.size
    held = np.broadcast_to(batch.eta[1, -1], (batch.t.size - n, 3))
    np.testing.assert_array_equal(batch.eta[1, n:], held)
    metrics = batch.metrics()
    for i in range(3):
        serial = simulate(
            cases[i].replace(eta0=eta0[i], nu0=nu0[i]), method, False, backend="fused",
            t_final=5.0, **kw,
        )  # fmt: skip
        assert metric_difference(metrics[i], serial.metrics()) < 1e-6
        if i == 1:
            assert serial.violated
            assert batch.t_violation[1] == pytest.approx(serial.t_violation, abs=1e-9)
            assert batch.trajectory(1).t[-1] == serial.t[-1]


def test_bench_quick_runs():
    result = CliRunner().invoke(app, ["bench", "--quick"])
    assert result.exit_code == 0, result.output
    for label in (
        "python-control model", "compiled single run", "ensemble N", "peak memory", "compare",
    ):  # fmt: skip
        assert label in result.output


def test_batch_enforces_max_steps_with_one_line():
    """The ensemble steps its solver by hand; the step limit holds there too."""
    text = case_text("paper").replace("nu = [0.0, 0.0, 0.0]", "nu = [1000.0, 0.0, 0.0]")
    case = case_from_toml(text, source="test:creep", t_final=1)
    with pytest.raises(SolverStepLimit) as exc:
        simulate_ensemble([case, case], "pbf", max_steps=300, solver_method="LSODA")
    message = str(exc.value)
    assert "\n" not in message and "300 steps" in message and "max_steps" in message
    assert "of 1 s" in message
    with pytest.raises(SolverStepLimit):
        simulate(case, "pbf", backend="batch", max_steps=300, solver_method="LSODA")
    # The compiled members end at a run limit too, named and counted.
    res = simulate_ensemble([case, case], "pbf", max_steps=300)
    assert not res.solver_success
    assert res.solver_message.startswith("member 0 (paper) of 2: run limit: the step size")
    assert "2 of 2 members stopped at a run limit" in res.solver_message
    assert not res.trajectory(1).solver_success
    assert res.trajectory(1).solver_message.startswith("run limit: the step size")


def test_backend_is_validated_and_recorded():
    with pytest.raises(UserInputError, match="unknown backend 'gpu'; allowed: reference, fused"):
        simulate("paper", "pbf", backend="gpu", t_final=1.0)
    tr = simulate("paper", "pbf", backend="batch", t_final=1.0)
    assert tr.settings.backend == "batch" and tr.metrics()["solver"]["backend"] == "batch"
    res = CliRunner().invoke(app, ["simulate", "--case", "paper", "--backend", "gpu"])
    assert res.exit_code == 2 and "Traceback" not in res.output
