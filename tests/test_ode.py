"""The compiled integrators (Dormand-Prince 5(4), variable-order Adams) against SciPy and exact
solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
from hypothesis import given, settings
from hypothesis import strategies as st

from ubf_verify import ode
from ubf_verify.ode import tableaux


def _vdp(t, y, p, out):
    out[0] = y[1]
    out[1] = p[0] * (1.0 - y[0] * y[0]) * y[1] - y[0]


def _linear(t, y, p, out):
    # y' = A y, A = [[p0, p1], [0, p2]] (p0, p2 the eigenvalues)
    out[0] = p[0] * y[0] + p[1] * y[1]
    out[1] = p[2] * y[1]


def _oscillator(t, y, p, out):
    out[0] = y[1]
    out[1] = -y[0]


def _blowup(t, y, p, out):
    # y' = y^2, y(0) = 1: y = 1 / (1 - t), infinite at t = 1
    out[0] = y[0] * y[0]


def _nan_start(t, y, p, out):
    out[0] = math.nan


def _level(t, y, p):
    return y[0] - p[0]


def _running_max(t, y, p, acc):
    acc[0] = max(acc[0], abs(y[0]))
    acc[1] += 1.0


vdp = ode.compile_rhs(_vdp)
linear = ode.compile_rhs(_linear)
oscillator = ode.compile_rhs(_oscillator)
blowup = ode.compile_rhs(_blowup)
nan_start = ode.compile_rhs(_nan_start)
level = ode.compile_event(_level)
running_max = ode.compile_rhs(_running_max)


def _vdp_py(mu):
    return lambda t, y: [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]]


METHODS = tuple(ode.METHODS)
both = pytest.mark.parametrize("method", METHODS)


def test_tableau_is_scipys_rk45():
    rk = scipy.integrate.RK45
    for name in ("A", "B", "C", "E", "P"):
        np.testing.assert_allclose(getattr(tableaux, name), getattr(rk, name), rtol=0, atol=1e-15)


@pytest.mark.parametrize("mu", [1.0, 5.0])
def test_van_der_pol_matches_solve_ivp(mu):
    te = np.linspace(0.0, 20.0, 401)
    r = ode.solve(vdp, (0.0, 20.0), [2.0, 0.0], [mu], t_eval=te, rtol=1e-8, atol=1e-10)
    ref = scipy.integrate.solve_ivp(
        _vdp_py(mu), (0, 20), [2, 0], t_eval=te, method="DOP853", rtol=1e-13, atol=1e-13
    )
    rk45 = scipy.integrate.solve_ivp(
        _vdp_py(mu), (0, 20), [2, 0], t_eval=te, method="RK45", rtol=1e-8, atol=1e-10
    )
    assert r.status == 0 and r.t_reached == 20.0
    np.testing.assert_array_equal(r.t, te)
    err = np.abs(r.y - ref.y.T).max()
    err_scipy = np.abs(rk45.y - ref.y).max()
    # Same method and tolerance: the same accuracy class and cost as SciPy's RK45.
    assert err < 10 * err_scipy + 1e-9
    assert r.nfev < 1.3 * rk45.nfev


@pytest.mark.parametrize("mu", [1.0, 5.0])
def test_adams_van_der_pol_matches_lsoda(mu):
    # The same family as LSODA's non-stiff part (variable-order Adams): its accuracy class
    # at the same tolerance, and about as few evaluations (two per step, PECE).
    te = np.linspace(0.0, 20.0, 401)
    r = ode.solve(
        vdp, (0.0, 20.0), [2.0, 0.0], [mu], t_eval=te, rtol=1e-8, atol=1e-10, method="Adams"
    )
    ref = scipy.integrate.solve_ivp(
        _vdp_py(mu), (0, 20), [2, 0], t_eval=te, method="DOP853", rtol=1e-13, atol=1e-13
    )
    lsoda = scipy.integrate.solve_ivp(
        _vdp_py(mu), (0, 20), [2, 0], t_eval=te, method="LSODA", rtol=1e-8, atol=1e-10
    )
    assert r.status == 0 and r.t_reached == 20.0
    np.testing.assert_array_equal(r.t, te)
    err = np.abs(r.y - ref.y.T).max()
    assert err < 10 * np.abs(lsoda.y - ref.y).max() + 1e-9
    assert r.nfev < 1.3 * lsoda.nfev
    assert r.nfev <= 2 * (r.n_accepted + r.n_rejected) + 1


def test_adams_raises_its_order_on_a_smooth_problem():
    # y = cos t at a tight tolerance: a high-order Adams step is far longer than a fifth-order
    # one, so the run costs a fraction of Dormand-Prince's evaluations (about a tenth) at
    # the same accuracy. Stuck at a low order it would cost more, not less.
    te = np.linspace(0.0, 20.0, 201)
    kw = dict(t_eval=te, rtol=1e-10, atol=1e-12)
    adams = ode.solve(oscillator, (0, 20), [1.0, 0.0], method="Adams", **kw)
    rk45 = ode.solve(oscillator, (0, 20), [1.0, 0.0], method="RK45", **kw)
    exact = np.column_stack([np.cos(te), -np.sin(te)])
    err_adams = np.abs(adams.y - exact).max()
    assert err_adams < 1e-8
    assert err_adams < 10 * np.abs(rk45.y - exact).max()
    assert adams.nfev < 0.25 * rk45.nfev


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method must be one of RK45, Adams"):
        ode.solve(oscillator, (0.0, 1.0), [1.0, 0.0], method="BDF")
    with pytest.raises(ValueError, match="method must be one of"):
        ode.solve_ensemble(oscillator, (0.0, 1.0), [1.0, 0.0], [[0.0]], method="adams")


@both
def test_linear_stiff_system_is_accurate_and_bounded(method):
    # Eigenvalues -1 and -1000: an explicit method is stability-limited but must stay accurate.
    lam1, lam2, c = -1.0, -1000.0, 1.0
    te = np.linspace(0.0, 5.0, 51)
    r = ode.solve(
        linear, (0, 5), [1.0, 1.0], [lam1, c, lam2], t_eval=te, rtol=1e-6, atol=1e-9,
        method=method,
    )  # fmt: skip
    assert r.status == 0
    A = np.array([[lam1, c], [0.0, lam2]])
    exact = np.array([scipy.linalg.expm(A * t) @ [1.0, 1.0] for t in te])
    if method == "RK45":
        np.testing.assert_allclose(r.y, exact, rtol=1e-4, atol=1e-8)
    else:
        # Adams PECE runs at the edge of its (smaller) stability region on the decayed
        # component, where the local errors are not damped: that component stays at a few
        # atol (1.2e-8 measured) instead of decaying. Bounded, not growing, and the slow
        # component as accurate as above.
        np.testing.assert_allclose(r.y[:, 0], exact[:, 0], rtol=1e-4, atol=1e-8)
        assert np.abs(r.y[:, 1] - exact[:, 1])[5:].max() < 100 * 1e-9
    ref = scipy.integrate.solve_ivp(
        lambda t, y: A @ y, (0, 5), [1.0, 1.0], method="RK45", rtol=1e-6, atol=1e-9
    )
    # Stability bounds the step (RK45: |h lambda| <= 3.3): every explicit method pays for it.
    assert 0.5 * ref.nfev < r.nfev < 2.0 * ref.nfev


@both
def test_max_steps_guard_returns_status_and_time(method):
    r = ode.solve(
        linear, (0, 100), [1.0, 1.0], [-1.0, 0.0, -1e6], rtol=1e-6, atol=1e-9, max_steps=200,
        method=method,
    )  # fmt: skip
    assert r.status == -1 and not r.success
    assert r.n_accepted == 200
    assert 0.0 < r.t_reached < 100.0
    assert np.all(np.isfinite(r.y_end))


@both
def test_blow_up_ends_at_the_singularity_with_a_failure_status(method):
    te = np.linspace(0.0, 2.0, 21)
    r = ode.solve(blowup, (0.0, 2.0), [1.0], t_eval=te, rtol=1e-8, atol=1e-10, method=method)
    assert r.status in (-1, -2, -5)  # steps, the step floor, or the step size collapsing
    assert abs(r.t_reached - 1.0) < 1e-6
    assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.y_end))
    assert np.all(r.t <= r.t_reached)


@both
def test_non_finite_start_is_reported(method):
    r = ode.solve(nan_start, (0.0, 1.0), [1.0], t_eval=[0.0, 0.5], method=method)
    assert r.status == -3 and r.t_reached == 0.0 and r.nfev == 1
    np.testing.assert_array_equal(r.y, [[1.0]])


@both
@pytest.mark.parametrize(
    ("direction", "expected"),
    [(-1.0, math.pi / 3), (1.0, 5 * math.pi / 3), (0.0, math.pi / 3)],
)
def test_terminal_event_direction_and_time(direction, expected, method):
    # y = cos t crosses 0.5 downwards at pi/3 and upwards at 5 pi/3.
    te = np.linspace(0.0, 7.0, 71)
    r = ode.solve(
        oscillator, (0, 7), [1.0, 0.0], [0.5], t_eval=te, rtol=1e-10, atol=1e-12,
        event=level, direction=direction, terminal=True, method=method,
    )  # fmt: skip
    assert r.status == 1 and r.n_events == 1
    assert abs(r.t_events[0] - expected) < 1e-9
    assert r.t_reached == r.t_events[0]
    np.testing.assert_allclose(r.y_end, [math.cos(expected), -math.sin(expected)], atol=1e-9)
    # No sample beyond the event.
    assert r.t[-1] <= r.t_reached < r.t[-1] + 0.1 + 1e-12


@both
def test_non_terminal_events_are_all_found_and_capped(method):
    r = ode.solve(
        oscillator, (0, 20), [1.0, 0.0], [0.5], rtol=1e-10, atol=1e-12,
        event=level, direction=0.0, max_events=4, method=method,
    )  # fmt: skip
    roots = sorted(
        [math.pi / 3 + 2 * math.pi * j for j in range(4)]
        + [5 * math.pi / 3 + 2 * math.pi * j for j in range(3)]
    )
    roots = [x for x in roots if x < 20]
    assert r.status == 0 and r.n_events == len(roots)
    np.testing.assert_allclose(r.t_events, roots[:4], atol=1e-9)
    sp = scipy.integrate.solve_ivp(
        lambda t, y: [y[1], -y[0]], (0, 20), [1, 0], rtol=1e-10, atol=1e-12,
        events=lambda t, y: y[0] - 0.5,
    )  # fmt: skip
    assert sp.t_events[0].size == r.n_events


@both
def test_dense_output_between_steps(method):
    # Few, long steps (loose tolerance): the samples come from the continuous extension.
    te = np.linspace(0.0, 10.0, 1001)
    r = ode.solve(oscillator, (0, 10), [1.0, 0.0], t_eval=te, rtol=1e-7, atol=1e-9, method=method)
    assert r.n_accepted < 200  # so most samples lie strictly inside steps
    err = np.abs(r.y[:, 0] - np.cos(te)).max()
    assert err < 1e-6
    ref = scipy.integrate.solve_ivp(
        lambda t, y: [y[1], -y[0]], (0, 10), [1, 0], t_eval=te, rtol=1e-7, atol=1e-9
    )
    assert err < 10 * np.abs(ref.y[0] - np.cos(te)).max()


@both
def test_max_step_is_respected(method):
    r = ode.solve(
        oscillator, (0, 10), [1.0, 0.0], rtol=1e-3, atol=1e-6, max_step=0.05, method=method
    )
    assert r.n_accepted >= 200


@settings(max_examples=25, deadline=None)
@given(
    rate=st.floats(-5.0, 2.0), size=st.floats(1e-3, 10.0), sign=st.sampled_from([-1.0, 1.0]),
    method=st.sampled_from(METHODS),
)  # fmt: skip
def test_scalar_linear_growth_matches_exponential(rate, size, sign, method):
    y0 = sign * size
    te = np.linspace(0.0, 2.0, 11)
    r = ode.solve(
        linear, (0, 2), [y0, 0.0], [rate, 0.0, 0.0], t_eval=te, rtol=1e-9, atol=1e-12,
        method=method,
    )  # fmt: skip
    assert r.status == 0
    np.testing.assert_allclose(r.y[:, 0], y0 * np.exp(rate * te), rtol=1e-7, atol=1e-10)


@both
def test_ensemble_members_equal_single_runs_and_workers_agree(method):
    mus = np.linspace(0.5, 3.0, 12)[:, None]
    te = np.linspace(0.0, 15.0, 151)
    kw = dict(t_eval=te, rtol=1e-8, atol=1e-10, method=method)
    e1 = ode.solve_ensemble(vdp, (0, 15), [2.0, 0.0], mus, store=True, workers=1, **kw)
    e2 = ode.solve_ensemble(vdp, (0, 15), [2.0, 0.0], mus, store=True, workers=2, **kw)
    np.testing.assert_array_equal(e1.y, e2.y)
    for i, mu in enumerate(mus[:, 0]):
        single = ode.solve(vdp, (0, 15), [2.0, 0.0], [mu], **kw)
        np.testing.assert_array_equal(e1.y[i], single.y)
        assert e1.nfev[i] == single.nfev
    # Each member takes its own steps.
    assert len(set(e1.n_accepted.tolist())) > 6


@both
def test_ensemble_streams_metrics_and_events(method):
    thresholds = np.array([[0.5], [0.0], [-0.5], [2.0]])
    te = np.linspace(0.0, 7.0, 701)
    e = ode.solve_ensemble(
        oscillator, (0, 7), [1.0, 0.0], thresholds, t_eval=te, rtol=1e-10, atol=1e-12,
        event=level, direction=-1.0, terminal=True, metric=running_max, acc0=[0.0, 0.0],
        method=method,
    )  # fmt: skip
    assert e.y is None
    expected = np.arccos(thresholds[:3, 0])
    np.testing.assert_allclose(e.t_events[:3, 0], expected, atol=1e-9)
    np.testing.assert_array_equal(e.status, [1, 1, 1, 0])
    # The metric saw exactly the samples up to each member's end.
    np.testing.assert_array_equal(e.acc[:, 1], e.n_samples)
    np.testing.assert_array_equal(e.n_samples[:3], np.searchsorted(te, expected, side="right"))
    np.testing.assert_allclose(e.acc[:, 0], 1.0, atol=1e-12)  # |cos t| peaks at t = 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(rtol=0.0), "rtol"),
        (dict(rtol=1e-20), "rtol"),
        (dict(atol=-1.0), "atol"),
        (dict(max_step=0.0), "max_step"),
        (dict(max_steps=0), "max_steps"),
        (dict(t_eval=[0.5, 0.2]), "t_eval"),
        (dict(t_eval=[2.0]), "t_eval"),
    ],
)
def test_bad_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ode.solve(oscillator, (0.0, 1.0), [1.0, 0.0], **kwargs)


def test_bad_span_and_state_are_refused():
    with pytest.raises(ValueError, match="t_span"):
        ode.solve(oscillator, (1.0, 1.0), [1.0, 0.0])
    with pytest.raises(ValueError, match="y0"):
        ode.solve(oscillator, (0.0, 1.0), [math.nan, 0.0])


def test_the_package_loads_the_integrators_only_when_asked_for():
    """The python-control controller block compiles a law of ``RHS_SIGNATURE`` only; building
    the closed loop must not load (or compile) the integrators in that process."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import ubf_verify.ode as ode\n"
        "from ubf_verify.simulation.reference import build_closed_loop\n"
        "build_closed_loop('paper', 'pbf')\n"
        "integrators = ('adams', 'dopri5', 'single', 'ensemble')\n"
        "loaded = [m for m in integrators if 'ubf_verify.ode.' + m in sys.modules]\n"
        "assert loaded == [], loaded\n"
        "assert ode.solve is ode.single.solve and 'ubf_verify.ode.adams' in sys.modules\n"
        "assert 'solve_ensemble' in dir(ode)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        ode.nonexistent  # noqa: B018
