"""Campaigns sized from the command line, the in-process choice, an honest falsify-pbf and
the self-contained campaign report."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from ubf_verify.campaigns import campaign_from_toml, load_campaign, run_campaign
from ubf_verify.campaigns.execution import CLUSTER_PAYS_FROM, Task, choose_workers, run_task
from ubf_verify.campaigns.falsification import search_comment
from ubf_verify.campaigns.report import _bins, _distributions, _outliers
from ubf_verify.campaigns.sampling import random_points
from ubf_verify.campaigns.spec import CampaignError
from ubf_verify.cli import app

TINY_MC = """
name = "tiny-mc"
mode = "montecarlo"
case = "paper"
methods = ["pbf"]
seed = 3
t_final = 3.0
[uncertainty]
initial = "inside"
[uncertainty.disturbance]
scale = [0.0, 2.0]
[montecarlo]
samples = 40
[execution]
task_size = 4
"""

NOMINAL_FALSIFY = """
name = "nominal-start"
mode = "falsify"
case = "paper"
methods = ["pbf"]
seed = 1
t_final = 2.0
[uncertainty]
initial = "nominal"
[uncertainty.disturbance]
scale = [0.0, 3.0]
[falsify]
budget = 10
popsize = 1
[execution]
task_size = 5
"""


# --------------------------------------------------------------------------- sizing


def test_sizes_replace_the_file_values_and_are_recorded():
    c = load_campaign("falsify-pbf", budget=100, t_final=20.0)
    assert (c.budget, c.case.t_final) == (100, 20.0)
    assert c.sizing == {"--budget": 100, "--t-final": 20.0}
    assert c.fingerprint() != load_campaign("falsify-pbf").fingerprint()
    m = load_campaign("montecarlo-mismatch", samples=5)
    assert (m.samples, m.epsilon) == (5, None)  # N given: the file's certificate no longer holds
    e = load_campaign("montecarlo-mismatch", epsilon=0.1)
    assert (e.epsilon, e.delta, e.samples) == (0.1, 1e-3, 66)  # delta from the file
    assert load_campaign("falsify-pbf").sizing == {}


@pytest.mark.parametrize(
    ("name", "kwargs", "message"),
    [
        ("falsify-pbf", {"budget": 3}, "--budget: budget 3 is below the optimiser's minimum"),
        ("falsify-pbf", {"budget": 0}, "--budget: must lie in [1,"),
        ("falsify-pbf", {"samples": 5}, "--samples: only for a montecarlo campaign"),
        ("falsify-pbf", {"t_final": float("nan")}, "--t-final: must be finite"),
        ("falsify-pbf", {"t_final": -1.0}, "--t-final: must be positive"),
        ("montecarlo-mismatch", {"budget": 80}, "--budget: only for a falsify campaign"),
        ("montecarlo-mismatch", {"samples": 0}, "--samples: must lie in [1,"),
        ("montecarlo-mismatch", {"epsilon": 1.5}, "--epsilon: must lie in the open interval"),
        ("montecarlo-mismatch", {"samples": 9, "delta": 0.1}, "--samples: give --samples or"),
    ],
)
def test_bad_sizes_name_the_option(name, kwargs, message):
    with pytest.raises(CampaignError) as info:
        load_campaign(name, **kwargs)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_epsilon_alone_needs_delta_without_a_certificate_in_the_file():
    c = campaign_from_toml(TINY_MC)
    with pytest.raises(CampaignError, match="--epsilon: needs --delta too"):
        load_campaign(c, epsilon=0.2)
    assert load_campaign(c, epsilon=0.2, delta=0.1).samples == 11


@pytest.mark.parametrize(
    "args",
    [["--budget", "3"], ["--samples", "4"], ["--t-final", "nan"], ["--t-final", "0"],
     ["--budget", "many"]],
)  # fmt: skip
def test_cli_refuses_bad_sizes_in_one_line_before_any_work(tmp_path, args):
    out = tmp_path / "o"
    result = CliRunner().invoke(app, ["campaign", "run", "falsify-pbf", "--out", str(out), *args])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert args[0] in lines[0] and "Traceback" not in result.output
    assert not out.exists()


def test_run_help_lists_the_sizing_options():
    result = CliRunner().invoke(app, ["campaign", "run", "--help"], env={"COLUMNS": "100"})
    for option in ("--budget", "--samples", "--t-final", "--epsilon", "--delta"):
        assert option in result.output


def test_show_says_method_files_work():
    result = CliRunner().invoke(app, ["campaign", "show", "falsify-pbf"])
    line = next(ln for ln in result.output.splitlines() if ln.startswith("methods"))
    assert "method files" in line


# --------------------------------------------------------------------------- in process or not


def test_small_campaigns_run_in_process_and_large_ones_on_the_cluster():
    workers, why = choose_workers(40, 300.0, None, None)
    assert workers == 0 and "below" in why and "--workers" in why
    workers, why = choose_workers(int(CLUSTER_PAYS_FROM / 300.0) + 1, 300.0, None, None)
    assert workers is None and "above" in why
    assert choose_workers(4, 1.0, None, 2) == (2, "")  # the user's choice stands
    assert choose_workers(4, 1.0, "tcp://127.0.0.1:1", None) == (None, "")


# --------------------------------------------------------------------------- falsify-pbf


def _task(c, initial: str, n: int = 4) -> Task:
    unc = dataclasses.replace(c.uncertainty, initial=initial)
    pts = random_points(c.seed, "random", range(n), len(unc.dimensions()))
    return Task(c.name, c.case_toml, unc, "pbf", "random", tuple(range(n)), pts, c.dt)


def test_falsify_pbf_searches_a_set_not_decided_at_t0():
    c = load_campaign("falsify-pbf", t_final=4.0)
    assert c.uncertainty.initial == "inside"
    assert {d.name for d in c.dimensions} >= {"E0_x", "E0_y", "E0_psi"}
    rows = run_task(_task(c, "inside"))
    assert all(r["worst_time"] > 0.0 for r in rows)
    assert len({round(r["rho"], 9) for r in rows}) == len(rows)  # the point matters
    # the old set (the paper's initial state) decides every run at t = 0: a guard that the
    # test above can fail
    nominal = run_task(_task(c, "nominal", n=2))
    assert all(r["worst_time"] == 0.0 for r in nominal)
    assert nominal[0]["rho"] == pytest.approx(nominal[1]["rho"], abs=1e-12)


def test_a_campaign_decided_at_t0_says_so(tmp_path):
    out = tmp_path / "o"
    (s,) = run_campaign(campaign_from_toml(NOMINAL_FALSIFY), out, workers=0)
    assert s["worst_at_start"] and s["worst_time"] == 0.0
    assert any("sits at t = 0" in n for n in s["notes"])
    assert "sits at t = 0" in (out / "report.md").read_text()
    assert "every run of both searches has rho" in s["search_comment"]


def test_search_comment_says_where_the_best_came_from():
    opt = {"best_rho": 0.2, "evaluations_to_best": 3, "evaluations_to_common": 3}
    base = {"best_rho": 0.25, "evaluations_to_best": 7, "evaluations_to_common": 7}
    text = search_comment(opt, base, 10, [0.5, 0.4, 0.2], [0.3, 0.25])
    assert "initial population of 10" in text and "did not improve" in text
    assert "lower rho than random sampling" in text
    later = dict(opt, evaluations_to_best=30)
    assert "improved on its initial population" in search_comment(
        later, base, 10, [0.5, 0.2], [0.3, 0.25]
    )
    worse = dict(opt, best_rho=0.3)
    assert "added nothing" in search_comment(worse, base, 10, [0.3], [0.25])


# --------------------------------------------------------------------------- report


def test_histogram_bins_are_logarithmic_across_decades_and_outliers_found():
    edges, log = _bins([np.array([1.0, 2.0, 3.0]), np.array([12_700.0])])
    assert log and edges[0] == 1.0 and edges[-1] == 12_700.0
    assert np.allclose(np.diff(np.log(edges)), np.log(edges[1] / edges[0]))
    _, log = _bins([np.array([0.1, 0.5, 0.9])])
    assert not log
    values = np.array([10.0, 11.0, 12.0, 10.5, 11.5, 12_700.0])
    assert _outliers(values).tolist() == [12_700.0]
    assert _outliers(values[:-1]).size == 0


def test_montecarlo_report_is_self_contained_with_named_channels(tmp_path):
    out = tmp_path / "o"
    c = load_campaign(campaign_from_toml(TINY_MC), samples=8)
    (s,) = run_campaign(c, out, workers=0)
    assert s["sizing"] == {"--samples": 8}
    assert json.loads((out / "manifest.json").read_text())["sizing"] == {"--samples": 8}
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "src='figures" not in page
    assert not re.search(r"`[^`]+`", re.sub(r"<code>.*?</code>", "", page))  # no raw backticks
    assert "<code>ubf-verify simulate" in page
    columns = pq.read_table(out / "results.parquet").column_names
    assert {"max_abs_tau_u", "max_abs_tau_v", "max_abs_tau_r"} <= set(columns)
    assert not any(col.startswith("max_abs_tau_x") for col in columns)
    assert (out / "figures" / "distributions.png").stat().st_size > 10_000


def test_distribution_figure_has_units_labels_channels_log_bins_and_outliers():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)
    rows = []
    axes3 = ("x", "y", "psi")
    for _ in range(40):
        row = {f"min_normalized_margin_{a}": float(rng.uniform(0.2, 0.6)) for a in axes3}
        row |= {f"rms_tail_{a}": float(rng.uniform(0.01, 0.02)) for a in axes3}
        row |= {f"max_abs_tau_{ch}": float(rng.uniform(50, 80)) for ch in "uvr"}
        rows.append(row)
    rows[0]["max_abs_tau_u"] = 12_700.0  # the outlier the linear bins used to hide
    fig = _distributions(campaign_from_toml(TINY_MC), {"pbf": {"montecarlo": rows}})
    axes = np.array(fig.axes[:9]).reshape(3, 3)
    try:
        assert [ax.get_title().split(",")[1].split()[0] for ax in axes[2]] == [
            "tau_u", "tau_v", "tau_r"]  # fmt: skip
        assert axes[2, 0].get_xlabel() == "peak |tau| [N]"
        assert axes[2, 2].get_xlabel() == "peak |tau| [N m]"
        assert axes[1, 0].get_xlabel().endswith("[m]") and axes[1, 2].get_xlabel().endswith("[rad]")
        assert all(ax.get_ylabel() == "members" for ax in axes.flat)
        assert axes[2, 0].get_xscale() == "log" and axes[2, 1].get_xscale() == "linear"
        assert "1 outlier(s) marked" in axes[2, 0].get_title()
        assert axes[2, 0].get_title().startswith("peak |tau|, tau_u\n")
        assert "outlier" not in axes[2, 1].get_title()
    finally:
        plt.close(fig)
