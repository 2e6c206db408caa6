"""Vessel model: Eq. (1)-(2) structure and the properties a correct model has."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ubf_verify.kinematics import rotation, rotation_dot, wrap_angle
from ubf_verify.vessel import VesselParams, cybership2, vessel_rhs

finite = st.floats(-20, 20, allow_nan=False, allow_infinity=False)
nus = arrays(np.float64, (3,), elements=finite)


def test_inertia_matrix_is_cybership2_and_spd():
    M = cybership2.M
    np.testing.assert_allclose(M, [[25.8, 0, 0], [0, 33.8, 1.0948], [0, 1.0948, 2.76]])
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


@given(nus)
def test_coriolis_does_no_work(nu):
    # nu^T C(nu) nu = 0 for every nu (C is skew-symmetric).
    C = cybership2.C(nu)
    np.testing.assert_allclose(C, -C.T, atol=0)
    assert abs(nu @ C @ nu) <= 1e-12 * (1 + np.abs(nu).max() ** 3) * 40


@given(nus)
def test_damping_is_dissipative(nu):
    # For CyberShip II the damping dissipates energy on this velocity range.
    assert nu @ cybership2.D(nu) @ nu >= -1e-12


def test_kernels_broadcast_over_batch_axis():
    rng = np.random.default_rng(0)
    nu = rng.normal(size=(4, 5, 3))
    C, D = cybership2.C(nu), cybership2.D(nu)
    assert C.shape == D.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(C[2, 3], cybership2.C(nu[2, 3]))
    eta = rng.normal(size=(7, 3))
    eta_dot, nu_dot = vessel_rhs(cybership2, eta, nu[0, :1].repeat(7, 0), np.ones(3), 0.0)
    assert eta_dot.shape == nu_dot.shape == (7, 3)


@given(st.floats(-10, 10), st.floats(-2, 2))
def test_rotation_is_orthogonal_and_its_derivative_matches(psi, r):
    R = rotation(psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    h = 1e-6
    fd = (rotation(psi + r * h) - rotation(psi - r * h)) / (2 * h)
    np.testing.assert_allclose(rotation_dot(psi, r), fd, atol=1e-8)


def test_wrap_angle_range():
    a = wrap_angle(np.linspace(-20, 20, 101))
    assert np.all((a >= -np.pi) & (a < np.pi))


def test_another_vessel_is_another_instance():
    params = cybership2.as_dict() | {"m": 30.0}
    other = VesselParams(**params)
    assert other.M[0, 0] == pytest.approx(32.0)
    with pytest.raises(ValueError, match="positive"):
        VesselParams(**(params | {"m": -1.0}))
    with pytest.raises(ValueError, match="finite"):
        VesselParams(**(params | {"X_u": float("nan")}))
