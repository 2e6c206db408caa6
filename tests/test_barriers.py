"""Barrier kernels generated from one definition: accuracy, limits, domain, registry.

Accuracy is measured by the public oracle :func:`ubf_verify.methods.accuracy.kernel_errors`
(sympy derivatives of the barrier's own expression, evaluated in mpmath at the exact value of
the float inputs). Measured maxima over its adversarial points (|E| from subnormal to
1 - 1e-16, k from 1e-280 to 1e150, the switch points from both sides): universal 7.7 ulps,
traditional 3.2, quadratic 2.4, tangent 9.0; the tolerance below is 10 ulps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ubf_verify.barriers import BARRIERS, BarrierDomainError, get_barrier, select_bound
from ubf_verify.kernels.scalar import axis_terms_function
from ubf_verify.methods.accuracy import adversarial_points, kernel_errors

TOL_ULPS = 10.0


@pytest.fixture(scope="module", params=BARRIERS)
def errors(request):
    z, k = adversarial_points(n_random=40)
    return request.param, kernel_errors(request.param, (z, k))


def test_generated_kernels_match_mpmath(errors):
    name, errs = errors
    for key, err in errs.items():
        if math.isinf(err.ulps) and abs(err.k) >= 1e150:
            continue  # the exact value overflows the double range
        assert err.ulps <= TOL_ULPS, (name, key, err)


@pytest.mark.parametrize("name", ["universal", "tangent", "quadratic"])
def test_unbounded_limit_is_z_squared_over_two(name):
    b = get_barrier(name)
    z = np.array([-3.0, -1e-3, 0.0, 2.5])
    assert np.array_equal(b.V(z, np.inf), z * z / 2)
    assert np.array_equal(b.dV_dz(z, np.inf), z)
    assert np.array_equal(b.n(z, np.inf, 0.0), np.zeros(4))


def test_traditional_degenerates_at_infinity():
    b = get_barrier("traditional")
    z = np.array([-3.0, 2.5])
    assert np.array_equal(b.V(z, np.inf), np.zeros(2))
    assert np.array_equal(b.dV_dz(z, np.inf), np.zeros(2))


@pytest.mark.parametrize("name", ["universal", "tangent", "traditional"])
def test_outside_raises_or_zero(name):
    b = get_barrier(name)
    with pytest.raises(BarrierDomainError):
        b.V(1.0, 1.0)
    assert b.V(2.0, 1.0, outside="zero") == 0.0
    assert b.dV_dz(-2.0, 1.0, outside="zero") == 0.0


def test_quadratic_has_no_domain():
    b = get_barrier("quadratic")
    assert not b.restricted
    assert b.V(3.0, 1.0) == 4.5
    assert b.dV_dz(3.0, 1.0) == 3.0


def test_n_is_continuous_at_zero_from_both_sides():
    b = get_barrier("universal")
    z = np.array([-1e-300, -1e-12, 0.0, 1e-12, 1e-300])
    n = b.n(z, 2.0, 0.7)
    assert np.all(np.isfinite(n)) and n[2] == 0.0
    assert abs(n[1]) < 1e-30 and abs(n[3]) < 1e-30


def test_nan_is_refused():
    with pytest.raises(ValueError):
        get_barrier("universal").V(np.nan, 1.0)


@pytest.mark.parametrize("name", ["universal", "traditional"])
def test_a_nan_rate_is_refused_also_where_n_is_zero(name):
    """The traditional design has n = 0 (Eq. (39)); a NaN rate still raises, as every method."""
    b = get_barrier(name)
    with pytest.raises(ValueError, match="k_dot contains NaN"):
        b.n(0.1, 1.0, np.nan)
    with pytest.raises(ValueError, match="z_dot contains NaN"):
        b.n_dot(0.1, 1.0, 0.0, 0.0, np.nan)
    with pytest.raises(ValueError, match="k_ddot contains NaN"):
        b.terms(0.1, 1.0, 0.0, np.nan, 0.0)


def test_select_bound_eqs_5_6():
    k, P, kd = select_bound(np.array([-1.0, 0.0, 1.0]), 2.0, 3.0, (0.1, 0.2))
    assert k.tolist() == [2.0, 2.0, 3.0] and P.tolist() == [0.0, 0.0, 1.0]
    assert kd.tolist() == [0.1, 0.1, 0.2]


@pytest.mark.parametrize("name", BARRIERS)
@given(
    E=st.floats(-0.999999, 0.999999),
    k=st.floats(1e-3, 1e3),
    kd=st.floats(-2.0, 2.0),
    kdd=st.floats(-2.0, 2.0),
    zd=st.floats(-5.0, 5.0),
)
def test_scalar_kernel_equals_numpy_kernel(name, E, k, kd, kdd, zd):
    """The generated scalar kernel (fused path) against the accurate numpy kernel."""
    b = get_barrier(name)
    z = E * k
    f = axis_terms_function(b.definition, b.derive_n)
    n, n_dot, ups = f(z, k, kd, kdd, zd)
    t = b.terms(z, k, kd, kdd, zd)
    U, N, ND = t.dV_dz, t.n, t.n_dot
    for got, ref in ((ups, U), (n, N), (n_dot, ND)):
        assert math.isfinite(got)
        assert abs(got - float(ref)) <= 1e-12 * (1.0 + abs(float(ref)))


@pytest.mark.parametrize("name", BARRIERS)
def test_array_kernel_equals_numpy_kernel(name):
    """The generated array kernel (ensembles) against the accurate numpy kernel."""
    from ubf_verify.kernels.array import law_terms_array_function

    b = get_barrier(name)
    rng = np.random.default_rng(3)
    E = np.concatenate([rng.uniform(-0.9999, 0.9999, 300), [0.0, 1e-300, -0.3, 0.3, 0.99999]])
    k = np.concatenate([10.0 ** rng.uniform(-3, 3, E.size - 3), [np.inf, np.inf, 2.0]])
    z = np.where(np.isinf(k), E * 5.0, E * k)
    kd, kdd, zd = (rng.normal(size=E.size) for _ in range(3))
    kd = np.where(np.isinf(k), 0.0, kd)
    kdd = np.where(np.isinf(k), 0.0, kdd)
    got = law_terms_array_function(b.definition, b.derive_n)(z, k, kd, kdd, zd)
    t = b.terms(z, k, kd, kdd, zd)
    ref = (t.dV_dz, t.n, t.n_dot)
    for g_, r_ in zip(got, ref, strict=True):
        assert np.all(np.isfinite(g_))
        assert np.all(np.abs(g_ - r_) <= 1e-12 * (1.0 + np.abs(r_)))
    # outside the set: as at z = 0
    if b.restricted:
        out = law_terms_array_function(b.definition, b.derive_n)(
            np.array([3.0]), np.array([1.0]), np.array([0.1]), np.array([0.0]), np.array([0.0])
        )
        assert [float(v[0]) for v in out] == [0.0, 0.0, 0.0]
