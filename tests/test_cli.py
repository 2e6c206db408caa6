"""The command line through Typer's CliRunner: outputs, exit codes, error paths."""

import json

import pytest
from typer.testing import CliRunner

from ubf_verify.case import case_text
from ubf_verify.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def assert_user_error(result, *fragments):
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    for f in fragments:
        assert f in result.output, (f, result.output)


def test_cases_lists_the_five_builtins_and_shows_one():
    result = run("cases")
    assert result.exit_code == 0
    for name in ("paper", "symmetric-tv", "asymmetric-ti", "symmetric-ti", "unconstrained"):
        assert name in result.output
    shown = run("cases", "show", "paper")
    assert shown.exit_code == 0 and shown.output == case_text("paper")
    assert_user_error(run("cases", "show", "nope"), "nope", "paper")


def test_simulate_json_prints_the_metrics_contract():
    result = run("simulate", "--case", "paper", "--method", "tbf", "--t-final", "3", "--json")
    assert result.exit_code == 0, result.output
    m = json.loads(result.output)
    for key in ("case", "method", "observer", "t_final", "tail_start", "max_abs_E", "min_margin",
                "rms_tail", "max_abs_z1_tail", "max_abs_tau", "energy", "dhat_rms_error_tail",
                "violated", "t_violation", "axis_violation", "solver", "wall_time_s"):  # fmt: skip
        assert key in m, key
    assert m["method"] == "tbf" and m["observer"] is False and m["dhat_rms_error_tail"] is None
    assert len(m["max_abs_E"]) == 3


def test_simulate_out_writes_trajectory_csv_with_units(tmp_path):
    out = tmp_path / "run"
    result = run("simulate", "--case", "paper", "--t-final", "2", "--out", out)
    assert result.exit_code == 0, result.output
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t [s],x [m],y [m],psi [rad],u [m/s],v [m/s],r [rad/s]")
    assert "tau_r [N m]" in header and "d_hat_u [N]" in header and "k_l_psi [rad]" in header
    assert "eta_offset_x" not in header  # the inputs appear only where a run had them
    assert json.loads((out / "metrics.json").read_text())["observer"] is True
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "trajectory.csv"]


def test_unknown_case_and_method_name_the_allowed_values():
    assert_user_error(run("simulate", "--case", "nope"), "nope", "paper", "unconstrained")
    result = run("simulate", "--case", "paper", "--method", "lqr")
    assert result.exit_code == 2 and "pbf" in result.output and "quadratic" in result.output


def test_non_positive_horizon_is_refused():
    assert_user_error(run("simulate", "--case", "paper", "--t-final", "-1"), "t_final")


def _write_case(tmp_path, old, new):
    text = case_text("paper")
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "fragments"),
    [
        ('psi = "0.01*t"', 'psi = "__import__(\'os\').system(\'echo hi\')"', ["reference.psi"]),
        ("eta = [2.0, 3.0, 0.0]", "eta = [2.0, 9.0, 0.0]", ["initial", "y"]),
        ("kappa1 = 40.0", "kappa1 = -1.0", ["gains.kappa1"]),
        ("kappa1 = 40.0", "kappa1 = 40.0\nkapa2 = 1.0", ["kapa2"]),
        ('"3 + cos(0.05*t)"', '"0.5 - 0.01*t"', ["constraints.lower[1]", "t ="]),
    ],
    ids=["unsafe-expression", "initial-outside", "negative-gain", "unknown-key", "bound-sign"],
)
def test_bad_case_files_are_refused_before_simulating(tmp_path, old, new, fragments):
    path = _write_case(tmp_path, old, new)
    result = run("simulate", "--case", path, "--t-final", "100")
    assert_user_error(result, str(path), *fragments)


def test_reproduce_writes_figures_metrics_and_readme(tmp_path):
    out = tmp_path / "paper"
    result = run("reproduce", "--out", out, "--t-final", "6")
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["fig1_tracking.png", "fig2_errors.png", "fig3_pose.png", "fig4_disturbance.png",
         "fig5_inputs.png", "metrics.json", "README.md"]
    )  # fmt: skip
    data = json.loads((out / "metrics.json").read_text())
    assert [(r["method"], r["observer"]) for r in data["runs"]] == [("pbf", True), ("tbf", False)]
    readme = (out / "README.md").read_text()
    assert "rtol = 1e-08" in readme and "LSODA" in readme and "numpy" in readme


@pytest.mark.parametrize("command", [["simulate", "--case", "paper"], ["reproduce"],
                                     ["compare", "--cases", "paper"]])  # fmt: skip
def test_an_output_folder_that_cannot_be_created_is_refused_before_any_run(tmp_path, command):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    result = run(*command, "--t-final", "1", "--out", blocker / "sub")
    assert_user_error(result, "cannot be created")
    assert "simulating" not in result.output
