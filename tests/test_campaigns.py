"""Campaigns: statistics, file validation, falsification, storage, resume and Dask runs."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import scipy.stats
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from ubf_verify.campaigns import (
    BUILTIN_CAMPAIGNS,
    campaign_from_toml,
    clopper_pearson,
    load_campaign,
    run_campaign,
    sample_size,
)
from ubf_verify.campaigns.falsification import add_common_target, differential_evolution_search
from ubf_verify.campaigns.robustness import rho_from_metrics
from ubf_verify.cli import app
from ubf_verify.errors import UserInputError

SRC = Path(__file__).resolve().parents[1] / "src"

FALSIFY = """
name = "tiny-falsify"
mode = "falsify"
case = "paper"
methods = ["quadratic-noobs"]
seed = 7
t_final = 20.0
[uncertainty.disturbance]
scale = [0.0, 3.0]
[falsify]
budget = 20
popsize = 5
[execution]
task_size = 5
"""

MONTECARLO = """
name = "tiny-mc"
mode = "montecarlo"
case = "paper"
methods = ["pbf"]
seed = 3
t_final = 4.0
[uncertainty]
initial = "inside"
[uncertainty.disturbance]
scale = [0.0, 2.0]
[montecarlo]
samples = 24
[execution]
task_size = 4
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- statistics


@pytest.mark.parametrize(
    ("epsilon", "delta", "n"),
    [(0.05, 1e-3, 135), (0.01, 0.01, 459), (0.1, 0.05, 29), (0.5, 0.5, 1), (0.05, 0.05, 59)],
)
def test_sample_size_known_values(epsilon, delta, n):
    assert sample_size(epsilon, delta) == n


@given(st.floats(1e-4, 0.9), st.floats(1e-9, 0.9))
def test_sample_size_is_the_smallest_n_with_the_bound(epsilon, delta):
    n = sample_size(epsilon, delta)
    assert n * math.log1p(-epsilon) <= math.log(delta)
    assert n == 1 or (n - 1) * math.log1p(-epsilon) > math.log(delta)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, 1.5, float("nan")])
def test_sample_size_refuses_outside_open_interval(bad):
    with pytest.raises(UserInputError, match=r"\(0, 1\)"):
        sample_size(bad, 0.01)
    with pytest.raises(UserInputError, match=r"\(0, 1\)"):
        sample_size(0.05, bad)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [  # exact 95 % intervals: published tables and the closed forms at k = 0 and k = n
        (0, 10, 0.0, 0.3084971),
        (5, 10, 0.1870860, 0.8129140),
        (1, 20, 0.0012650, 0.2487328),
        (10, 10, 0.6915029, 1.0),
        (0, 135, 0.0, 1.0 - 0.025 ** (1 / 135)),  # closed form for k = 0
    ],
)
def test_clopper_pearson_known_values(k, n, lo, hi):
    got = clopper_pearson(k, n)
    assert got == pytest.approx((lo, hi), abs=2e-7)
    ref = scipy.stats.binomtest(k, n).proportion_ci(0.95, method="exact")
    assert got == pytest.approx((ref.low, ref.high), abs=1e-12)


# --------------------------------------------------------------------------- validation


def test_builtin_campaigns_load():
    for name in BUILTIN_CAMPAIGNS[:2]:
        c = load_campaign(name)
        assert c.mode == "falsify" and c.budget == 200
        assert c.dimensions[0].name == "disturbance_scale"
        assert (c.dimensions[0].lo, c.dimensions[0].hi) == (0.0, 3.0)
    assert [d.name for d in load_campaign("falsify-quadratic").dimensions] == ["disturbance_scale"]
    # falsify-pbf draws its initial state too (from the paper's, rho is decided at t = 0)
    assert [d.name for d in load_campaign("falsify-pbf").dimensions] == [
        "disturbance_scale", "E0_x", "E0_y", "E0_psi"]  # fmt: skip
    assert load_campaign("falsify-quadratic").methods == ("quadratic-noobs",)
    assert load_campaign("falsify-pbf").methods == ("pbf",)


BAD = [
    (FALSIFY.replace("seed = 7", "seed = 7\nsede = 1"), "unknown key 'sede'.*did you mean 'seed'"),
    (FALSIFY.replace("[0.0, 3.0]", "[]"), "empty range"),
    (FALSIFY.replace("[0.0, 3.0]", "[1.0, 1.0]"), "empty range"),
    (FALSIFY.replace("[0.0, 3.0]", "[3.0, 1.0]"), "lo > hi"),
    (FALSIFY.replace("budget = 20", "budget = 9"), "below the optimiser's minimum 10"),
    (FALSIFY.replace('"quadratic-noobs"', '"quadratik"'), "did you mean 'quadratic'"),
    (MONTECARLO.replace("[montecarlo]\nsamples = 24", "[certificate]\nepsilon = 0\ndelta = 0.1"),
     r"certificate.epsilon: must lie in the open interval \(0, 1\)"),
    (MONTECARLO.replace("[montecarlo]\nsamples = 24", "[certificate]\nepsilon = 0.1\ndelta = 1"),
     r"certificate.delta: must lie in the open interval \(0, 1\)"),
    (MONTECARLO.replace("[uncertainty]", "[uncertainty.plant]\nrelative = 1.5\n[uncertainty]"),
     r"uncertainty.plant.relative: must lie in the open interval \(0, 1\)"),
    (MONTECARLO.replace("[uncertainty]", "[uncertainty.plant]\nrelative = { mm = [0, 1] }\n"
                        "[uncertainty]"), "unknown vessel coefficient 'mm'.*did you mean 'm'"),
    (MONTECARLO.replace("[uncertainty]", "[uncertainty.plant]\nrelative = { Y_rdot = [0, 1] }"
                        "\n[uncertainty]"), "Y_rdot: is 0 in the case's vessel"),
    (MONTECARLO.replace("[uncertainty]", '[uncertainty.actuator]\ntau_max = ["inf", "inf", '
                        '"inf"]\n[uncertainty]'), 'every limit is "inf"'),
    (MONTECARLO.replace("[uncertainty]", "[uncertainty.noise]\neta = [0, 0, 0]\nnu = [0, 0, 0]"
                        "\n[uncertainty]"), "every RMS value is 0"),
    (MONTECARLO.replace("[uncertainty]", "[uncertainty.noise]\neta = [1, 1, 1]\nnu = [0, 0, 0]"
                        "\nlevel = [2, 1]\n[uncertainty]"), "noise.level: lo > hi"),
    # the wording every input file shares (ubf_verify.tables): the key, the kind and the value
    (FALSIFY.replace("seed = 7", 'seed = "7"'), r"c\.toml: seed: expected an integer, got string "
     r"'7'$"),
    (FALSIFY.replace("task_size = 5", "task_sise = 5"), r"execution\.task_sise: unknown key "
     r"'task_sise' \(did you mean 'task_size'\?\); valid keys here: task_size$"),
    (FALSIFY.replace("budget = 20", ""), r"c\.toml: falsify\.budget: missing required key$"),
    (FALSIFY.replace('mode = "falsify"', 'mode = "falsif"'), r"mode: unknown value 'falsif' "
     r"\(did you mean 'falsify'\?\); choose one of falsify, montecarlo$"),
    (FALSIFY.replace("[0.0, 3.0]", "3.0"), r"uncertainty\.disturbance\.scale: expected a range "
     r"\[lo, hi\], got number 3\.0$"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_campaign_files_exit_2_with_one_line_and_write_nothing(tmp_path, text, message):
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["campaign", "run", str(path), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert __import__("re").search(message, lines[0]), lines[0]
    assert not out.exists()


def test_unreachable_scheduler_is_a_quick_error(tmp_path):
    path = _write(tmp_path, FALSIFY)
    out = tmp_path / "out"
    started = time.perf_counter()
    result = CliRunner().invoke(
        app, ["campaign", "run", str(path), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert time.perf_counter() - started < 15.0
    assert result.exit_code == 2
    assert "no Dask scheduler answered" in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


def test_folder_with_results_needs_resume(tmp_path):
    c = campaign_from_toml(MONTECARLO.replace("samples = 24", "samples = 4"))
    run_campaign(c, tmp_path / "o", workers=0, report=False)
    with pytest.raises(UserInputError, match="--resume"):
        run_campaign(c, tmp_path / "o", workers=0, report=False)
    other = campaign_from_toml(MONTECARLO.replace("samples = 24", "samples = 5"))
    with pytest.raises(UserInputError, match="different campaign"):
        run_campaign(other, tmp_path / "o", workers=0, resume=True, report=False)


# --------------------------------------------------------------------------- falsification


def test_optimiser_finds_a_planted_violation_within_budget():
    """rho < 0 only in a diamond of radius 0.03 (0.2 % of the 4-D cube) inside a wide basin."""
    c = campaign_from_toml(
        FALSIFY.replace("budget = 20", "budget = 150").replace(
            "[execution]", '[uncertainty]\ninitial = "inside"\n[execution]'
        )
    )
    assert len(c.dimensions) == 4
    calls = []

    def evaluate(first, pts):
        calls.append((first, len(pts)))
        return np.abs(pts[:, 0] - 0.73) + np.abs(pts[:, 1] - 0.2) - 0.03

    trace = differential_evolution_search(c, "quadratic-noobs", evaluate)
    assert len(trace) == 150  # every simulation counted, the budget spent exactly
    assert [f for f, _ in calls] == list(np.cumsum([0] + [n for _, n in calls])[:-1])
    assert min(trace.rho) < 0.0
    again = differential_evolution_search(c, "quadratic-noobs", evaluate)
    assert again.rho == trace.rho  # seeded


def test_falsify_finds_a_crossing_and_the_worst_case_file_reproduces(tmp_path):
    out = tmp_path / "o"
    summary = run_campaign(campaign_from_toml(FALSIFY), out, workers=0)
    (s,) = summary
    assert s["worst_rho"] < 0.0 and s["worst_violated"]
    assert s["optimizer"]["runs"] == 20 and s["baseline"]["runs"] == 20
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert len(table) == 40 and {r["phase"] for r in table} == {"optimizer", "random"}
    assert min(r["rho"] for r in table) == s["worst_rho"]
    result = CliRunner().invoke(
        app,
        ["simulate", "--case", str(out / s["worst_case_file"]), "--method", s["method"],
         "--dt", repr(s["dt"]), "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert rho_from_metrics(json.loads(result.output)) == pytest.approx(s["worst_rho"], abs=1e-6)
    for name in ("summary.json", "report.md", "report.html", "figures/search.png"):
        assert (out / name).is_file()
    o, b = s["optimizer"], s["baseline"]
    assert o["common_rho"] == b["common_rho"] == max(o["best_rho"], b["best_rho"])
    for search, phase in ((o, "optimizer"), (b, "random")):
        rho = [r["rho"] for r in sorted(table, key=lambda r: r["member"]) if r["phase"] == phase]
        n = search["evaluations_to_common"]
        assert rho[n - 1] <= search["common_rho"] < min(rho[: n - 1], default=np.inf)


def test_common_target_is_the_worse_best_and_each_search_s_first_reach():
    o, b = {}, {}
    add_common_target(o, b, [0.5, 0.2, -0.1, -0.3], [0.4, 0.1, 0.0])
    assert o == {"common_rho": 0.0, "evaluations_to_common": 3}
    assert b == {"common_rho": 0.0, "evaluations_to_common": 3}
    add_common_target(o, b, [0.5, 0.6], [0.4, 0.1, 0.0])
    assert o["evaluations_to_common"] == 1 and b["evaluations_to_common"] == 1


# --------------------------------------------------------------------------- execution


def _rows(path: Path) -> list[dict]:
    return pq.read_table(path / "results.parquet").to_pylist()


def test_results_identical_for_one_and_two_workers_and_in_process(tmp_path):
    c = campaign_from_toml(MONTECARLO.replace("samples = 24", "samples = 8"))
    inline = run_campaign(c, tmp_path / "w0", workers=0, report=False)
    one = run_campaign(c, tmp_path / "w1", workers=1, report=False)
    two = run_campaign(c, tmp_path / "w2", workers=2, report=False)
    assert inline == one == two
    assert _rows(tmp_path / "w0") == _rows(tmp_path / "w1") == _rows(tmp_path / "w2")
    assert one[0]["runs"] == 8


def test_sigkill_midway_then_resume_gives_the_same_results(tmp_path):
    # 24 one-member tasks over the full 300 s horizon: long enough (tens of ms a task) for
    # the kill to land between the second part and the last
    spec = MONTECARLO.replace("t_final = 4.0", "t_final = 300.0")
    path = _write(tmp_path, spec.replace("task_size = 4", "task_size = 1"))
    full = run_campaign(load_campaign(path), tmp_path / "full", workers=0, report=False)
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    cmd = [sys.executable, "-m", "ubf_verify", "campaign", "run", str(path), "--out", str(out),
           "--workers", "0"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stage = tmp_path / "killed.staging"  # the run writes here until it is complete
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((stage / "parts").glob("*.parquet"))) < 2:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    parts = list((stage / "parts").glob("*.parquet"))
    assert 2 <= len(parts) < 24, "the kill must come midway"
    assert not out.exists()  # the output folder is as before the run: absent
    before = {p.name: p.stat().st_mtime_ns for p in parts}
    resumed = run_campaign(load_campaign(path), out, workers=0, resume=True, report=False)
    assert resumed == full
    assert _rows(out) == _rows(tmp_path / "full")
    for name, mtime in before.items():  # finished tasks are not recomputed
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    assert not stage.exists() and not (tmp_path / "killed.lock").exists()


def test_montecarlo_mismatch_varies_the_plant_only():
    c = load_campaign("montecarlo-mismatch")
    assert c.samples == 135 and c.methods == ("pbf", "tbf")
    plant_dims = [d for d in c.dimensions if d.name.startswith("plant_")]
    nonzero = [k for k, v in c.case.vessel.as_dict().items() if v != 0.0]
    assert [d.name for d in plant_dims] == [f"plant_{k}" for k in nonzero]
    assert all((d.lo, d.hi) == (-0.2, 0.2) for d in plant_dims)
    from ubf_verify.campaigns.sampling import member_case, random_points

    u = random_points(c.seed, "montecarlo", [0], len(c.dimensions))[0]
    member = member_case(c.case, c.uncertainty, u, "m0")
    assert member.vessel == c.case.vessel  # the controller keeps its model
    ratio = {k: member.plant.as_dict()[k] / v for k, v in c.case.vessel.as_dict().items() if v}
    assert all(0.8 <= r <= 1.2 for r in ratio.values()) and len(set(ratio.values())) > 5


NOISY = MONTECARLO.replace(
    "[uncertainty]",
    """[uncertainty.noise]
eta = [0.05, 0.05, 0.005]
nu = [0.01, 0.01, 0.001]
level = [0.5, 2.0]
components = 4
[uncertainty.actuator]
tau_max = [40.0, 40.0, "inf"]
scale = [0.5, 1.0]
[uncertainty.plant]
relative = { m = [-0.1, 0.1], X_u = [-0.3, 0.3] }
[uncertainty]""",
)


def test_noise_actuator_and_plant_dimensions_reach_the_member_case(tmp_path):
    c = campaign_from_toml(NOISY.replace("samples = 24", "samples = 3"))
    names = [d.name for d in c.dimensions]
    for name in ("plant_m", "plant_X_u", "noise_seed", "noise_level", "tau_max_scale"):
        assert name in names
    out = tmp_path / "o"
    (s,) = run_campaign(c, out, workers=0)
    rows = _rows(out)
    assert len(rows) == 3 and len({r["noise_seed"] for r in rows}) == 3
    worst = load_case_file(out / s["worst_case_file"])
    assert worst.noise is not None and worst.actuator is not None and worst.plant is not None
    assert worst.noise.components == 4 and worst.actuator.tau_max[2] == math.inf
    row = min(rows, key=lambda r: r["rho"])
    assert worst.noise.seed == int(row["noise_seed"])
    assert np.allclose(worst.noise.eta_std, row["noise_level"] * np.array([0.05, 0.05, 0.005]))
    assert worst.plant.m == pytest.approx(c.case.vessel.m * (1 + row["plant_m"]))
    # saturation is a column per channel and a summary entry the report states
    keys = ("saturated_fraction_tau_u", "saturated_fraction_tau_v", "saturated_fraction_tau_r")
    assert all(0.0 <= r[k] <= 1.0 for r in rows for k in keys)
    sat = s["saturation"]
    assert sat["runs"] == 3 and sat["max_fraction"] == [max(r[k] for r in rows) for k in keys]
    assert sat["runs_saturated"] == sum(any(r[k] > 0 for k in keys) for r in rows)
    assert "Actuator saturation: active" in (out / "report.md").read_text()
    # the worst case reproduces with the reference backend (python-control) too
    result = CliRunner().invoke(
        app, ["simulate", "--case", str(out / s["worst_case_file"]), "--method", s["method"],
              "--dt", repr(s["dt"]), "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert rho_from_metrics(json.loads(result.output)) == pytest.approx(s["worst_rho"], abs=1e-6)


def load_case_file(path):
    from ubf_verify.case import load_case

    return load_case(path)
