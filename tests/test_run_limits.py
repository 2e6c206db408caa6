"""Run limits in every backend: step count, collapsing step size, wall clock."""

import time

import pytest
from typer.testing import CliRunner

from ubf_verify.case import case_from_toml, case_text, load_case
from ubf_verify.cli import app
from ubf_verify.simulation import (
    SolverStepLimit,
    WallClockLimit,
    resolve_settings,
    simulate,
    simulate_ensemble,
    time_limit,
)
from ubf_verify.simulation.events import COLLAPSE_MIN_STEPS, StepMonitor

CREEP = case_from_toml(
    case_text("paper").replace("nu = [0.0, 0.0, 0.0]", "nu = [1000.0, 0.0, 0.0]"),
    source="test:creep",
    t_final=1,
)


def _monitor(t_final=300.0, max_steps=20_000):
    return StepMonitor(resolve_settings(load_case("paper"), "pbf", t_final=t_final,
                                        max_steps=max_steps))  # fmt: skip


def test_a_stalled_solver_is_stopped_after_a_few_hundred_steps():
    monitor = _monitor()
    t = 1.0
    with pytest.raises(SolverStepLimit, match=r"step size collapsed to 1.*e-15 s at t = 1 s") as e:
        for _ in range(1000):
            t += 1e-15
            monitor.step(t)
    assert monitor.steps <= 400
    assert "max_steps" in str(e.value) and "\n" not in str(e.value)


def test_a_transient_that_recovers_is_not_mistaken_for_a_collapse():
    # 1300 small steps of 1e-4 s, then steps that grow to 0.5 s: a stiff start, not a stall
    monitor = _monitor()
    t = 0.0
    for i in range(COLLAPSE_MIN_STEPS + 500):
        t += 1e-4 * 1.01 ** max(0, i - 1300)
        monitor.step(min(t, 300.0))
    while t < 300.0:
        t = min(300.0, t + 0.5)
        monitor.step(t)


def test_a_slow_but_steady_run_within_its_budget_is_left_alone():
    monitor = _monitor(t_final=300.0, max_steps=20_000)
    for i in range(1, 15_001):
        monitor.step(i * 0.02)


def test_the_step_count_still_limits():
    monitor = _monitor(t_final=10.0, max_steps=50)
    with pytest.raises(SolverStepLimit, match="more than max_steps = 50 steps"):
        for i in range(1, 100):
            monitor.step(i * 1.0)


# the SciPy paths (a SciPy method other than the compiled integrators) and python-control
SCIPY = {"solver_method": "LSODA"}


@pytest.mark.parametrize("backend", ["fused", "reference", "batch"])
def test_every_scipy_backend_ends_a_creeping_run_quickly(backend):
    started = time.perf_counter()
    with pytest.raises(SolverStepLimit, match="run limit: the step size collapsed") as e:
        if backend == "batch":
            simulate_ensemble([CREEP, CREEP], "pbf", **SCIPY)
        else:
            simulate(CREEP, "pbf", backend=backend, **SCIPY)
    assert "of 1 s" in str(e.value)
    assert time.perf_counter() - started < 120  # 20000 steps took minutes on the reference


@pytest.mark.parametrize("solver_method", ["Adams", "RK45"])
def test_the_compiled_path_ends_a_creeping_run_with_a_run_limit(solver_method):
    started = time.perf_counter()
    with pytest.raises(SolverStepLimit, match="run limit: the step size fell to") as e:
        simulate(CREEP, "pbf", backend="fused", solver_method=solver_method)
    assert "of 1 s" in str(e.value) and "\n" not in str(e.value)
    assert time.perf_counter() - started < 120


@pytest.mark.parametrize("backend", ["fused", "reference", "batch"])
def test_wall_clock_limit_in_every_scipy_backend(backend):
    # a 3000 s horizon: the stacked SciPy ensemble of two 300 s members takes only about
    # 0.07 s on an idle machine, too close to the 0.05 s limit to be sure it is reached
    case = load_case("paper", t_final=3000.0)
    with time_limit(0.05):
        with pytest.raises(WallClockLimit, match="wall-clock limit of 0.05 s was reached at t ="):
            if backend == "batch":
                simulate_ensemble([case] * 2, "pbf", **SCIPY)
            else:
                simulate(case, "pbf", backend=backend, **SCIPY)


def test_time_limit_must_be_positive():
    with pytest.raises(WallClockLimit, match="positive"):
        with time_limit(-1):
            pass


def test_cli_time_limit_is_one_line_with_how_to_raise_it():
    result = CliRunner().invoke(app, ["simulate", "--case", "paper", "--time-limit", "0.01"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "raise it with --time-limit" in lines[0]
    assert "Traceback" not in result.output
