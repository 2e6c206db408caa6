"""The scalar kernels of the closed loop against the numpy definitions (the oracle).

Every backend evaluates the loop built from these kernels (Python floats or compiled);
each is checked against the numpy definition the tests and the numpy post-processing use.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from ubf_verify.barriers import get_barrier, select_bound
from ubf_verify.control_law import hbar1
from ubf_verify.simulation import loop_parts as K
from ubf_verify.simulation.events import crossing_axis, margin
from ubf_verify.simulation.layout import JET_SIZE, jet_evaluator, jet_index
from ubf_verify.vessel import cybership2

finite = st.floats(-5.0, 5.0, allow_nan=False)
bound = st.floats(0.05, 20.0) | st.just(math.inf)
rate = st.floats(-3.0, 3.0, allow_nan=False)


@given(st.tuples(finite, finite, finite))
def test_coriolis_damping_is_C_plus_D_times_nu(nu):
    nu = np.array(nu)
    expected = (cybership2.C(nu) + cybership2.D(nu)) @ nu
    scalar = np.array(K.coriolis_damping(cybership2.cd_coefficients, *nu.tolist()))
    np.testing.assert_allclose(scalar, expected, rtol=1e-12, atol=1e-12)
    # The float call and the array call run the same code: equal to the last bit.
    np.testing.assert_array_equal(cybership2.coriolis_damping(nu[None, :])[0], scalar)


@given(bound, rate, rate, bound, rate, rate, st.floats(0.0, 2.0))
def test_hbar1_scalar_and_numpy_agree(kl, kld, kldd, ku, kud, kudd, beta):
    if kl == math.inf:
        kld = kldd = 0.0
    if ku == math.inf:
        kud = kudd = 0.0
    s = K.hbar1_scalar(kl, kld, kldd, ku, kud, kudd, beta)
    lower = np.array([[kl] * 3, [kld] * 3, [kldd] * 3])
    upper = np.array([[ku] * 3, [kud] * 3, [kudd] * 3])
    n = hbar1(lower, upper, beta)
    for i in range(2):
        np.testing.assert_allclose(n[i], s[i], rtol=1e-15, atol=0.0)


@given(finite, bound, bound)
def test_margin_selects_the_bound_of_eq6(z, kl, ku):
    k, _ = select_bound(np.array([z]), np.array([kl]), np.array([ku]))
    assert K.axis_margin(z, kl, ku) == (1.0 if k[0] == math.inf else 1.0 - abs(z) / k[0])


@given(finite, bound, bound, finite, finite, finite, finite)
@example(0.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.4)  # z = 0 takes the lower side
def test_axis_bound_selects_k_and_its_rates_as_select_bound(z, kl, ku, kld, kud, kldd, kudd):
    """The loop's scalar Eq. (6) against the numpy form the checks use on samples."""
    a = [np.array([v]) for v in (z, kl, ku, kld, kud, kldd, kudd)]
    k, _, kd, kdd = select_bound(a[0], a[1], a[2], (a[3], a[4]), (a[5], a[6]))
    assert K.axis_bound(z, kl, ku) == k[0]
    assert K.axis_bound(z, kld, kud) == kd[0]
    assert K.axis_bound(z, kldd, kudd) == kdd[0]


@pytest.mark.parametrize("barrier", ["universal", "traditional", "quadratic", "tangent"])
@given(
    E=st.floats(-1.2, 1.2) | st.floats(-1e-6, 1e-6),
    k=bound,
    kd=rate,
    kdd=rate,
    zd=finite,
)
def test_generated_barrier_terms_scalar_and_numpy_agree(barrier, E, k, kd, kdd, zd):
    b_ = get_barrier(barrier)
    z = E * k if k != math.inf else E
    if k == math.inf:
        kd = kdd = 0.0
    s = K.generated_axis_terms(b_)(z, k, kd, kdd, zd)
    t = b_.terms(
        np.array([z]), np.array([k]), np.array([kd]), np.array([kdd]), np.array([zd]),
        outside="zero",
    )  # fmt: skip
    ref = (t.dV_dz, t.n, t.n_dot)
    for i in range(3):
        np.testing.assert_allclose(ref[i][0], s[i], rtol=1e-12, atol=1e-14)


def test_jet_layout_and_events_on_a_case():
    from ubf_verify.case import load_case

    case = load_case("paper")
    jets = jet_evaluator(case)
    t = 12.5
    jet = jets(t)
    assert len(jet) == JET_SIZE
    assert jet[jet_index("upper", 1, 2)] == pytest.approx(case.upper.jet(t)[1, 2])
    assert jet[jet_index("disturbance", 0, 0)] == pytest.approx(case.disturbance.jet(t)[0, 0])
    ref, lo, up = case.reference.value(t), case.lower.value(t), case.upper.value(t)
    E = np.array([0.3, -0.95, 0.5])
    eta = ref + np.where(E > 0, E * up, E * lo)
    assert margin(eta, jet) == pytest.approx(0.05)
    assert crossing_axis(eta, jet) == 1
