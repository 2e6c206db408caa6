"""Properties of the public hypothesis strategies (ubf_verify.strategies)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from mpmath import mp, mpf

from ubf_verify.case import load_case
from ubf_verify.signals import VectorSignal
from ubf_verify.strategies import (
    bound_functions,
    constrained_points,
    gains,
    initial_states,
    normalized_errors,
    sample_bound_functions,
    sample_initial_states,
)

PAPER = load_case("paper")


@given(normalized_errors())
def test_normalized_errors_in_open_interval(E):
    assert -1.0 < E < 1.0


@given(constrained_points(k_min=1e-200, k_max=1e200, allow_inf=True))
def test_constrained_points_inside(point):
    z, k = point
    assert k > 0
    assert abs(z) < k
    assert math.isfinite(z)


def _check_bounds(lower, upper, symmetric, time_varying):
    lo = VectorSignal.from_texts(lower, where="lower", allow_inf=True)
    up = VectorSignal.from_texts(upper, where="upper", allow_inf=True)
    t = np.linspace(0.0, 300.0, 3001)
    for sig in (lo, up):
        values = sig.value(t)
        assert np.all(values > 0)
    assert list(lo.is_infinite) == list(up.is_infinite)
    if symmetric:
        assert lower == upper
    finite = [i for i in range(3) if not lo.is_infinite[i]]
    if time_varying is True:
        assert all(not lo.components[i].is_constant for i in finite)
    if time_varying is False:
        assert lo.is_constant and up.is_constant


@given(st.data(), st.sampled_from([None, True, False]), st.sampled_from([None, True, False]))
def test_bound_functions_positive_and_of_their_family(data, symmetric, time_varying):
    lower, upper = data.draw(bound_functions(symmetric=symmetric, time_varying=time_varying))
    _check_bounds(lower, upper, symmetric, time_varying)


def test_sample_bound_functions_same_family_and_seeded():
    for seed in range(20):
        rng = np.random.default_rng(seed)
        lower, upper = sample_bound_functions(rng, symmetric=seed % 2 == 0, time_varying=True)
        _check_bounds(lower, upper, seed % 2 == 0, True)
    a = sample_bound_functions(np.random.default_rng(3))
    b = sample_bound_functions(np.random.default_rng(3))
    assert a == b


@given(initial_states(PAPER))
def test_initial_states_inside(state):
    eta0, nu0 = state
    case = PAPER.replace(eta0=eta0, nu0=nu0)  # validation rejects a state outside the set
    assert np.all(np.abs(case.nu0) <= 0.2)


def test_sample_initial_states_inside():
    eta0, nu0 = sample_initial_states(PAPER, 10, np.random.default_rng(0))
    for j in range(10):
        PAPER.replace(eta0=eta0[j], nu0=nu0[j])


@given(gains(meet_preconditions=True))
def test_gains_meeting_preconditions(g):
    assert np.all(g.H2 > 0.5) and g.kappa1 > 1


@given(gains(meet_preconditions=False))
def test_gains_breaking_preconditions(g):
    assert np.min(g.H2) <= 0.5 or g.kappa1 <= 1


# A property test of a user's own barrier.
def tangent_barrier(z, k):
    """V = (k^2/pi) tan(pi z^2 / (2 k^2)), a barrier of one's own."""
    return k**2 / mp.pi * mp.tan(mp.pi * z**2 / (2 * k**2))


@given(constrained_points(k_min=1e-3, k_max=1e3))
def test_user_barrier_lower_bound(point):
    z, k = point
    # V - z^2/2 ~ z^2 (pi E^2)^2 / 24: the sign needs a precision growing like log2(1/E^4)
    E = abs(z / k)
    bits = 200 + (4 * max(0, -math.frexp(E)[1]) if E > 0 else 0)
    with mp.workprec(bits):
        z, k = mpf(z), mpf(k)
        assert tangent_barrier(z, k) >= z**2 / 2
