"""The python-control model with the compiled law: same law, fewer evaluations, same states."""

from __future__ import annotations

import numpy as np
import pytest

from ubf_verify.case import load_case
from ubf_verify.control_law import control_terms, get_method
from ubf_verify.simulation import compiled
from ubf_verify.simulation.reference import build_closed_loop


@pytest.mark.parametrize(("method", "observer"), [("pbf", True), ("tbf", False)])
def test_compiled_controller_law_equals_the_numpy_law(method, observer):
    case = load_case("paper")
    m = get_method(method)
    g = case.gains
    law = compiled.controller_law(case, m, observer)
    params = {"H1": np.asarray(g.H1, float), "H2": np.asarray(g.H2, float), "beta": g.beta}
    rng = np.random.default_rng(5)
    for _ in range(30):
        t = float(rng.uniform(0, 300))
        ref = case.reference.jet(t)
        eta = ref[0] + rng.normal(scale=0.3, size=3)
        nu, d_hat = rng.normal(size=3), rng.normal(size=3) * (10.0 if observer else 0.0)
        u = np.concatenate([eta, nu] + ([d_hat] if observer else []))
        want = control_terms(
            m, case.vessel, eta, nu, d_hat, ref, case.lower.jet(t), case.upper.jet(t),
            g.H1, g.H2, g.beta,
        ).tau  # fmt: skip
        np.testing.assert_allclose(law(t, u, params), want, rtol=1e-10, atol=1e-9)
    # The block's params are honoured (a gain change reaches the compiled law).
    doubled = {**params, "H2": 2.0 * params["H2"]}
    assert not np.allclose(law(1.0, u, doubled), law(1.0, u, params))


@pytest.mark.parametrize("observer", [True, False])
def test_settling_skips_the_provisional_zero_pass(observer, monkeypatch):
    from ubf_verify.simulation import reference

    calls = {"n": 0}

    def counting_law(case, method, observer):
        inner = compiled.controller_law(case, method, observer)

        def law(t, u, params):
            calls["n"] += 1
            return inner(t, u, params)

        return law

    monkeypatch.setattr(reference, "controller_law", counting_law)
    case = load_case("paper")
    clsys = build_closed_loop(case, "pbf", observer, monitor=False)
    x = np.concatenate([case.eta0, [0.3, -0.1, 0.02]] + ([[0.1, 0.0, 0.0]] if observer else []))
    clsys.dynamics(1.0, x, np.zeros(clsys.ninputs))
    # One evaluation on the settled inputs; with the observer one more on the pass that
    # still carries its provisional estimate. None on the all-zero first pass.
    assert calls["n"] == (2 if observer else 1)
    # the output-only monitor adds no evaluation of the law
    calls["n"] = 0
    build_closed_loop(case, "pbf", observer).dynamics(1.0, x, np.zeros(12))
    assert calls["n"] == (2 if observer else 1)


def test_a_vessel_at_rest_at_the_origin_gets_its_real_law():
    """An all-zero controller input that is a real state is evaluated, not skipped."""
    case = load_case("paper")
    m = get_method("tbf")
    g = case.gains
    zeros = np.zeros(3)
    tau = control_terms(
        m, case.vessel, zeros, zeros, zeros, case.reference.jet(0.0), case.lower.jet(0.0),
        case.upper.jet(0.0), g.H1, g.H2, g.beta,
    ).tau  # fmt: skip
    assert np.any(tau != 0.0)  # so a skipped law would show
    nu_dot = case.vessel.M_inv @ (tau + case.disturbance.jet(0.0)[0])
    for compiled_law in (True, False):
        clsys = build_closed_loop(case, m, False, compiled_law=compiled_law)
        nu_dot_loop = clsys.dynamics(0.0, np.zeros(6), np.zeros(12))[3:6]
        np.testing.assert_allclose(nu_dot_loop, nu_dot, rtol=1e-9)
