"""python-control data: named signals, the closed loop's inputs and outputs, pandas."""

from __future__ import annotations

import json
from pathlib import Path

import control as ct
import matplotlib
import numpy as np
import pytest

from ubf_verify.case import load_case
from ubf_verify.errors import UserInputError
from ubf_verify.simulation import build_closed_loop, resolve_settings, simulate
from ubf_verify.simulation.layout import initial_state
from ubf_verify.simulation.names import LOOP_INPUTS, UNITS, loop_outputs, loop_states
from ubf_verify.simulation.reference import run

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
PAPER = load_case("paper")


@pytest.fixture(scope="module")
def short_pbf():
    return simulate("paper", "pbf", t_final=5.0, dt=0.1)


def _x0(case=PAPER, observer=True):
    return initial_state(case.eta0, case.nu0, observer)


def test_closed_loop_signals_are_named_by_one_scheme():
    clsys = build_closed_loop("paper")
    states = ["x", "y", "psi", "u", "v", "r", "x2_hat_u", "x2_hat_v", "x2_hat_r"]
    assert clsys.state_labels == states
    assert clsys.input_labels == list(LOOP_INPUTS)
    assert clsys.output_labels == loop_outputs(True)
    for name in ("z1_x", "E_psi", "k_l_y", "k_u_x", "V1", "tau_u", "d_r", "d_hat_v"):
        assert name in clsys.output_labels
    no_obs = build_closed_loop("paper", "tbf")
    assert no_obs.state_labels == ["x", "y", "psi", "u", "v", "r"]
    assert "d_hat_u" not in no_obs.output_labels
    assert set(clsys.output_labels) <= set(UNITS) and set(clsys.input_labels) <= set(UNITS)


def test_build_closed_loop_takes_names_files_and_list_params(tmp_path):
    x0 = _x0()
    u = np.zeros(12)
    by_name = build_closed_loop("paper", "pbf").dynamics(0.0, x0, u)
    by_object = build_closed_loop(PAPER, "pbf").dynamics(0.0, x0, u)
    np.testing.assert_array_equal(by_name, by_object)
    # a method file, as simulate accepts
    method_file = ROOT / "src/ubf_verify/methods/builtin/pbf.toml"
    if method_file.exists():
        from_file = build_closed_loop("paper", method_file).dynamics(0.0, x0, u)
        np.testing.assert_allclose(from_file, by_name, rtol=1e-12)
    # list gains, at build time and as python-control params at run time
    doubled = [2.0 * h for h in PAPER.gains.H1]
    clsys = build_closed_loop("paper", params={"H1": doubled})
    built = clsys.dynamics(0.0, x0, u)
    at_run = build_closed_loop("paper").dynamics(0.0, x0, u, params={"H1": doubled})
    np.testing.assert_allclose(at_run, built, rtol=1e-12)
    assert not np.allclose(built, by_name)
    with pytest.raises(UserInputError, match="unknown parameter 'H3'"):
        build_closed_loop("paper", params={"H3": [1, 1, 1]})
    with pytest.raises(UserInputError):
        build_closed_loop("no-such-case")


def test_linearize_the_paper_loop():
    clsys = build_closed_loop("paper")
    lin = ct.linearize(clsys, _x0(), 0)
    assert lin.A.shape == (9, 9) and lin.B.shape == (9, 12)
    assert np.all(np.isfinite(lin.A)) and np.all(np.isfinite(lin.B))
    assert np.all(np.isfinite(lin.C)) and np.all(np.isfinite(lin.D))
    # d_extra enters the vessel's acceleration through M^-1 only
    b = lin.B[3:6, LOOP_INPUTS.index("d_extra_u") :][:, :3]
    np.testing.assert_allclose(b, PAPER.vessel.M_inv, rtol=1e-5, atol=1e-8)


def test_monitor_outputs_match_the_trajectory_and_are_finite_without_bounds():
    for case_name, method in (("paper", "pbf"), ("unconstrained", "pbf"), ("paper", "tbf")):
        case = load_case(case_name)
        traj = simulate(case, method, t_final=2.0, dt=0.5)
        clsys = build_closed_loop(case, method)
        response = traj.to_response()
        assert response.output_labels == clsys.output_labels
        for j in (0, len(traj.t) - 1):
            y = clsys.output(traj.t[j], response.states[:, j], np.zeros(12))
            assert np.all(np.isfinite(y))
            np.testing.assert_allclose(y, response.outputs[:, j], rtol=1e-9, atol=1e-9)
    # no bound: 0 in python-control signals, inf in the trajectory's arrays and CSV
    unconstrained = simulate("unconstrained", t_final=1.0)
    assert np.all(np.isinf(unconstrained.k_upper))
    response = unconstrained.to_response()
    assert np.all(response.outputs[response.output_labels.index("k_u_x")] == 0.0)


def test_time_response_plot_draws_z1_and_its_bounds(short_pbf):
    import matplotlib.pyplot as plt

    response = short_pbf.to_response()
    plt.figure(figsize=(8, 56))  # 28 outputs and 12 inputs, stacked
    cplt = ct.time_response_plot(response)
    titles = [ax.get_ylabel() for ax in cplt.axes.ravel()]
    for name in ("z1_x", "k_l_x", "k_u_x", "E_psi", "V1", "tau_u", "eta_noise_x"):
        assert name in titles, name
    z1_axis = cplt.axes.ravel()[titles.index("z1_x")]
    (line,) = z1_axis.get_lines()
    np.testing.assert_array_equal(line.get_ydata(), short_pbf.z1[:, 0])
    plt.close("all")


#: Agreement of a run with the committed record, which may come from another kind of CPU:
#: with the same libraries, the record and a rerun on an AVX2-only machine differ by up to
#: 1.2e-6 relative (a tail maximum of |z1| of 0.014 m, 1.7e-8 m absolute) and about 1e-7
#: elsewhere (README, "Reproducibility across CPUs"). Relative: the project's agreement
#: standard on metrics at rtol 1e-8; absolute [m, rad, N, ...]: for metrics that are small
#: differences of states of order 10.
RECORD_RTOL = 1e-6
RECORD_ATOL = 1e-7


def test_zero_inputs_leave_the_reference_metrics_unchanged():
    committed = json.loads((ROOT / "reports/paper/metrics.json").read_text())
    want = next(r for r in committed["runs"] if r["method"] == "pbf")
    got = simulate("paper", "pbf").metrics()
    for key, value in want.items():
        if isinstance(value, float) or (isinstance(value, list) and value and
                                        isinstance(value[0], float)):  # fmt: skip
            np.testing.assert_allclose(
                got[key], value, rtol=RECORD_RTOL, atol=RECORD_ATOL, err_msg=key
            )
        else:
            assert got[key] == value, key
    # an explicit zero input function takes the other path and gives the same run
    settings = resolve_settings(PAPER, "pbf", None, backend="reference")
    short = load_case(PAPER, t_final=10.0)
    settings = resolve_settings(short, "pbf", None, backend="reference")
    plain = run(short, settings)
    zero = run(short, settings, inputs=lambda t: np.zeros(12))
    np.testing.assert_array_equal(zero.eta, plain.eta)
    # the same states; the samples of a run with inputs come from the numpy law, those of
    # a plain run from the compiled loop: the same formulas, equal to rounding
    np.testing.assert_allclose(zero.tau, plain.tau, rtol=1e-12, atol=1e-12)


def _with_input(name, value, t_final=10.0):
    case = load_case(PAPER, t_final=t_final)
    settings = resolve_settings(case, "pbf", None, backend="reference")
    j = LOOP_INPUTS.index(name)

    def inputs(t):
        u = np.zeros(12)
        u[j] = value
        return u

    return run(case, settings), run(case, settings, inputs=inputs)


def test_an_extra_disturbance_changes_the_run_and_the_observer_sees_it(tmp_path):
    plain, pushed = _with_input("d_extra_u", 20.0)
    header = pushed.to_csv(tmp_path / "pushed.csv").read_text().splitlines()[0].split(",")
    assert header[-12:] == [f"{n} [{UNITS[n]}]" for n in LOOP_INPUTS]
    assert not np.allclose(plain.eta, pushed.eta)
    np.testing.assert_allclose(pushed.d[:, 0] - plain.d[:, 0], 20.0)
    # the observer's estimate follows the whole disturbance
    assert abs(pushed.d_hat[-1, 0] - pushed.d[-1, 0]) < 0.1 * 20.0
    np.testing.assert_array_equal(pushed.inputs[:, LOOP_INPUTS.index("d_extra_u")], 20.0)


def test_noise_and_offset_reach_the_law_not_the_vessel():
    plain, noisy = _with_input("eta_noise_x", 0.05, t_final=60.0)
    assert not np.allclose(plain.eta, noisy.eta)
    # z1 is the true error; the law drives the measured pose (true + 0.05) to the
    # reference, so the true pose settles off by the noise
    np.testing.assert_array_equal(noisy.z1[:, 0], noisy.eta[:, 0] - noisy.eta_d[:, 0])
    np.testing.assert_array_equal(noisy.eta_d, plain.eta_d)
    assert abs(noisy.z1[-1, 0] - (plain.z1[-1, 0] - 0.05)) < 0.01
    plain, offset = _with_input("eta_offset_y", 0.3, t_final=60.0)
    np.testing.assert_allclose(offset.eta_d[:, 1] - plain.eta_d[:, 1], 0.3)
    assert abs(offset.z1[-1, 1] - plain.z1[-1, 1]) < 0.01  # it tracks the shifted reference
    assert abs(offset.eta[-1, 1] - plain.eta[-1, 1] - 0.3) < 0.01
    # the velocity noise reaches the observer: its estimate moves
    plain, vel = _with_input("nu_noise_u", 0.05)
    assert not np.allclose(plain.d_hat, vel.d_hat)


def test_bad_inputs_are_one_clear_error():
    case = load_case(PAPER, t_final=1.0)
    settings = resolve_settings(case, "pbf", None, backend="reference")
    with pytest.raises(UserInputError, match="expected 12 finite numbers"):
        run(case, settings, inputs=lambda t: np.zeros(3))
    with pytest.raises(UserInputError, match="non-finite"):
        run(case, settings, inputs=lambda t: np.full(12, np.nan))


def test_to_response_and_to_dataframe_for_every_backend(short_pbf):
    pd = pytest.importorskip("pandas")
    fused = simulate("paper", "pbf", backend="fused", t_final=5.0, dt=0.1)
    for traj in (short_pbf, fused):
        response = traj.to_response()
        assert response.state_labels == loop_states(True)
        assert response.input_labels == list(LOOP_INPUTS)
        np.testing.assert_array_equal(response.time, traj.t)
        np.testing.assert_array_equal(response.states[0], traj.eta[:, 0])
        assert np.all(np.isfinite(response.outputs))
        df = traj.to_dataframe()
        assert isinstance(df, pd.DataFrame) and df.index.name == "t"
        np.testing.assert_array_equal(df.index.to_numpy(), traj.t)
        names = ("x", "psi", "u", "r", "tau_u", "d_hat_r", "z1_psi", "z2_u", "E_y", "k_l_x",
                 "k_u_psi", "eta_d_x", "V1", "V2", "x2_hat_u", "d_extra_u")  # fmt: skip
        for name in names:
            assert name in df.columns, name
        assert len(df.columns) == len(set(df.columns))
        np.testing.assert_array_equal(df["u"].to_numpy(), traj.nu[:, 0])
        np.testing.assert_array_equal(df["k_l_y"].to_numpy(), traj.k_lower[:, 1])
        units = df.attrs["units"]
        assert units["t"] == "s" and units["x"] == "m" and units["psi"] == "rad"
        assert units["u"] == "m/s" and units["r"] == "rad/s" and units["tau_r"] == "N m"
        assert units["E_x"] == "-" and set(units) == set(df.columns) | {"t"}


def test_to_dataframe_without_pandas_names_the_extra(short_pbf, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"pip install 'ubf-verify\[pandas\]'"):
        short_pbf.to_dataframe()


def test_csv_header_uses_the_signal_names(tmp_path, short_pbf):
    header = short_pbf.to_csv(tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["t [s]", "x [m]", "y [m]", "psi [rad]", "u [m/s]", "v [m/s]",
                          "r [rad/s]"]  # fmt: skip
    assert "k_u_psi [rad]" in header and "d_hat_u [N]" in header and header[-1] == "V2 [-]"
