"""Barrier functions: Eq. (8), Remark 2, Remark 3, Eq. (25), Eq. (40) and their numerics.

Accuracy is measured against mpmath at (at least) 50 significant digits, on the exact value of
the float inputs: ``E`` for the module-level functions, ``(z, k)`` for the class methods (so the
rounding of ``z / k`` counts as an error). The error of a result ``x`` with exact value ``r`` is
``|x - r| / ulp(r)`` with ``ulp(r) = max(spacing(|r|), 2**-1074)``: relative in ulps for normal
results, absolute in units of the smallest subnormal where the exact value underflows. The
verified tolerance is :data:`TOL_ULPS` = 8 ulps for every quantity. For ``n_dot``, a sum of two
products with independent signs, the ulp is that of the scale
``|k_dot g'| (|z_dot| + |E k_dot|) / k + |k_ddot g|`` (the error of summing the terms exactly
rounded), also at 8 ulps.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from ubf_verify import barriers as B
from ubf_verify.barriers import (
    BARRIERS,
    BOUNDARY_SWITCH,
    SERIES_SWITCH,
    BarrierDomainError,
    g,
    g_prime,
    get_barrier,
    log_barrier,
    normalized_error,
    phi,
    quadratic,
    select_bound,
    traditional,
    universal,
)

TOL_ULPS = 8.0
TINY = 2.0**-1074


# ----------------------------------------------------------------------------------------------
# High-precision reference
# ----------------------------------------------------------------------------------------------


def _prec_bits(E: mp.mpf) -> int:
    """Working precision that survives the cancellation of the closed forms (~E^4 relative)."""
    if E == 0:
        return 200
    return 200 + 4 * max(0, -int(mp.floor(mp.log(abs(E), 2))))


def ref_E(E: mp.mpf) -> dict[str, mp.mpf]:
    """Closed forms of every quantity of ``E`` at a precision defeating their cancellation."""
    if E == 0:
        z = mp.mpf(0)
        return {"L": z, "g": z, "gp": z, "phi": mp.mpf(1), "G": z, "q": mp.mpf(1)}
    with mp.workprec(_prec_bits(E)):
        E = mp.mpf(E)
        w = E * E
        q = 1 - w
        L = -mp.log(q)
        return {
            "L": +L,
            "g": q * L / E - E,
            "gp": 1 - (1 + w) * L / w,
            "phi": L / w,
            "G": w - q * L,
            "q": +q,
        }


def ref_phi(w: float) -> mp.mpf:
    """``-log(1 - w) / w`` of the exact float ``w``."""
    if w == 0.0:
        return mp.mpf(1)
    with mp.workprec(1300):
        return -mp.log(1 - mp.mpf(w)) / mp.mpf(w)


def ulp_err(x: float, r: mp.mpf) -> float:
    """Error of float ``x`` against exact ``r`` in ulps of ``r`` (floored at 2**-1074)."""
    unit = max(float(np.spacing(abs(float(r)))), TINY)
    return float(abs(mp.mpf(float(x)) - r) / unit)


def max_err(values: np.ndarray, refs: list[mp.mpf]) -> float:
    return max(ulp_err(x, r) for x, r in zip(np.ravel(values), refs, strict=True))


def _adversarial_E() -> np.ndarray:
    rng = np.random.default_rng(20240915)
    pts = [0.0, 5e-324, 1e-320, 2.2250738585072014e-308, 1e-300, 1e-200, 1.5e-154, 1e-150]
    pts += [1e-103, 1e-100, 1e-30, 1e-16, 1e-8, 1e-4, 1e-3, 0.01, 0.1, 0.25, 0.5]
    for s in (0.5, SERIES_SWITCH, BOUNDARY_SWITCH):
        x = s
        for _ in range(3):
            x = np.nextafter(x, 0.0)
            pts.append(x)
        x = s
        for _ in range(3):
            pts.append(x)
            x = np.nextafter(x, 1.0)
        pts += [s * (1 - 1e-12), s * (1 + 1e-12), s * (1 - 1e-6), s * (1 + 1e-6)]
    pts += [1.0 - 10.0**-j for j in range(1, 16)]
    pts += [1.0 - 2.0**-52, np.nextafter(1.0, 0.0), 1.0 - 1e-15]
    pts += list(rng.uniform(0.0, 1.0, 400))
    pts += list(10.0 ** rng.uniform(-320, 0, 120))
    pts += list(1.0 - 10.0 ** rng.uniform(-16, -1, 120))
    pts += list(rng.uniform(0.6, 0.8, 60)) + list(rng.uniform(0.99, 0.9999, 40))
    a = np.array([p for p in pts if 0.0 <= p < 1.0])
    return np.concatenate([a, -a[a > 0][::3]])


E_GRID = _adversarial_E()
E_REFS = [ref_E(mp.mpf(float(e))) for e in E_GRID]

K_GRID = [1e-280, 1e-200, 3e-7, 0.3, 1.0, 7.7, 1e5, 1e150]


def _zk_points() -> tuple[np.ndarray, np.ndarray]:
    """``z = fl(k E)`` for the adversarial ``E`` and bounds from tiny to huge."""
    sel = E_GRID[:: max(1, len(E_GRID) // 220)]
    extra = np.array([0.5, SERIES_SWITCH, BOUNDARY_SWITCH, 1 - 1e-15, np.nextafter(1.0, 0.0)])
    e = np.concatenate([sel, extra, -extra])
    zs, ks = [], []
    for k in K_GRID:
        z = k * e
        ok = np.abs(z) < k
        zs.append(z[ok])
        ks.append(np.full(ok.sum(), k))
    return np.concatenate(zs), np.concatenate(ks)


Z_PTS, K_PTS = _zk_points()


def _exact_ratio(z: float, k: float) -> mp.mpf:
    with mp.workprec(400):
        return mp.mpf(z) / mp.mpf(k)


ZK_REFS = [ref_E(_exact_ratio(float(z), float(k))) for z, k in zip(Z_PTS, K_PTS, strict=True)]


# ----------------------------------------------------------------------------------------------
# Accuracy of the module-level kernels against mpmath
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("func", "key", "arg"),
    [(log_barrier, "L", "E"), (g, "g", "E"), (g_prime, "gp", "E"), (phi, "phi", "w")],
)
def test_kernels_match_mpmath_within_8_ulps(func, key, arg):
    if arg == "E":
        values = func(E_GRID)
        refs = [r[key] for r in E_REFS]
    else:
        w = np.unique(np.concatenate([E_GRID**2, [0.0, 5e-324, 0.5, 0.75, 1 - 2.0**-53]]))
        w = w[w < 1.0]
        values = func(w)
        refs = [ref_phi(float(x)) for x in w]
    assert np.isfinite(values).all()
    assert max_err(values, refs) <= TOL_ULPS


def test_kernels_exact_zeros_and_symmetry():
    assert log_barrier(0.0) == 0.0 and g(0.0) == 0.0 and g_prime(0.0) == 0.0 and phi(0.0) == 1.0
    e = E_GRID[E_GRID > 0]
    np.testing.assert_array_equal(g(-e), -g(e))
    np.testing.assert_array_equal(g_prime(-e), g_prime(e))
    np.testing.assert_array_equal(log_barrier(-e), log_barrier(e))


def test_kernels_finite_next_to_the_boundary():
    e = np.array([np.nextafter(1.0, 0.0), 1 - 1e-16, 1 - 1e-15])
    for f in (log_barrier, g, g_prime):
        assert np.isfinite(f(e)).all() and np.isfinite(f(-e)).all()
    assert np.isfinite(phi(np.nextafter(1.0, 0.0)))


# ----------------------------------------------------------------------------------------------
# Accuracy of the class methods at exact (z, k)
# ----------------------------------------------------------------------------------------------


def _ref_methods(z: float, k: float, r: dict[str, mp.mpf], kd: float, kdd: float, zd: float):
    with mp.workprec(_prec_bits(mp.mpf(z) / mp.mpf(k)) if z else 200):
        z, k, kd, kdd, zd = (mp.mpf(v) for v in (z, k, kd, kdd, zd))
        E = z / k
        out = {
            "universal.V": k**2 / 2 * r["L"],
            "universal.dV_dz": z / r["q"],
            "universal.dV_dk": -k * r["G"] / r["q"],
            "universal.n": kd * r["g"],
            "traditional.V": r["L"] / 2,
            "traditional.dV_dz": E / (k * r["q"]),
            "traditional.dV_dk": -E * E / (k * r["q"]),
        }
        E_dot = (zd - E * kd) / k
        out["universal.n_dot"] = kd * r["gp"] * E_dot + kdd * r["g"]
        scale = abs(kd * r["gp"]) * (abs(zd) + abs(E * kd)) / k + abs(kdd * r["g"])
        return out, scale


_RATES = np.random.default_rng(11).uniform(-2.0, 2.0, (3, Z_PTS.size))
KD, KDD, ZD = _RATES  # rates per unit bound, of either sign


@pytest.fixture(scope="module")
def method_errors() -> dict[str, float]:
    refs = [
        _ref_methods(float(z), float(k), r, float(a * k), float(b * k), float(c * k))
        for z, k, r, a, b, c in zip(Z_PTS, K_PTS, ZK_REFS, KD, KDD, ZD, strict=True)
    ]
    kd, kdd, zd = KD * K_PTS, KDD * K_PTS, ZD * K_PTS
    computed = {
        "universal.V": universal.V(Z_PTS, K_PTS),
        "universal.dV_dz": universal.dV_dz(Z_PTS, K_PTS),
        "universal.dV_dk": universal.dV_dk(Z_PTS, K_PTS),
        "universal.n": universal.n(Z_PTS, K_PTS, kd),
        "universal.n_dot": universal.n_dot(Z_PTS, K_PTS, kd, kdd, zd),
        "traditional.V": traditional.V(Z_PTS, K_PTS),
        "traditional.dV_dz": traditional.dV_dz(Z_PTS, K_PTS),
        "traditional.dV_dk": traditional.dV_dk(Z_PTS, K_PTS),
    }
    errors = {}
    for key, values in computed.items():
        assert np.isfinite(values).all(), key
        if key == "universal.n_dot":
            errs = [
                float(abs(mp.mpf(float(x)) - ref[key]) / max(float(np.spacing(float(s))), TINY))
                for x, (ref, s) in zip(values, refs, strict=True)
            ]
            errors[key] = max(errs)
        else:
            errors[key] = max_err(values, [ref[key] for ref, _ in refs])
    return errors


@pytest.mark.parametrize(
    "key",
    [
        "universal.V",
        "universal.dV_dz",
        "universal.dV_dk",
        "universal.n",
        "universal.n_dot",
        "traditional.V",
        "traditional.dV_dz",
        "traditional.dV_dk",
    ],
)
def test_methods_match_mpmath_within_8_ulps(method_errors, key):
    assert method_errors[key] <= TOL_ULPS


@pytest.mark.parametrize("barrier", [universal, traditional])
def test_gradients_match_mpmath_diff(barrier):
    rng = np.random.default_rng(7)
    E = np.concatenate([rng.uniform(-0.999, 0.999, 25), [1e-6, -1e-3, 0.5, -0.9]])
    k = 10.0 ** rng.uniform(-3, 3, E.size)
    z = k * E

    def V_mp(zz, kk):
        L = -mp.log(1 - (zz / kk) ** 2)
        return kk**2 / 2 * L if barrier is universal else L / 2

    gz, gk = barrier.dV_dz(z, k), barrier.dV_dk(z, k)
    with mp.workdps(50):
        for i in range(E.size):
            zi, ki = mp.mpf(float(z[i])), mp.mpf(float(k[i]))
            ref_z = mp.diff(lambda x, ki=ki: V_mp(x, ki), zi)
            ref_k = mp.diff(lambda x, zi=zi: V_mp(zi, x), ki)
            assert ulp_err(gz[i], ref_z) <= TOL_ULPS
            assert ulp_err(gk[i], ref_k) <= TOL_ULPS or abs(gk[i]) < 1e-300


# ----------------------------------------------------------------------------------------------
# Paper properties: Remark 2, Remark 3, Theorem 1 bounds
# ----------------------------------------------------------------------------------------------


def test_unbounded_limits_are_exact():
    z = np.array([-3.7, -1e-300, 0.0, 5e-324, 0.2, 41.0, 1e150])
    inf = np.inf
    np.testing.assert_array_equal(universal.V(z, inf), z**2 / 2)
    np.testing.assert_array_equal(universal.dV_dz(z, inf), z)
    np.testing.assert_array_equal(universal.dV_dk(z, inf), 0.0)
    np.testing.assert_array_equal(universal.n(z, inf, 0.3), 0.0)
    np.testing.assert_array_equal(universal.n_dot(z, inf, 0.3, -0.1, 2.0), 0.0)
    for method in ("V", "dV_dz", "dV_dk"):
        np.testing.assert_array_equal(getattr(traditional, method)(z, inf), 0.0)
    np.testing.assert_array_equal(traditional.n(z, inf, 1.0), 0.0)
    assert universal.inside(z, inf).all()


def test_remark2_convergence_as_bound_grows():
    z = np.array([-2.0, -0.3, 0.7, 1.5])
    k = np.array([1e1, 1e2, 1e4, 1e8])[:, None]
    V = universal.V(z, k)
    # Theorem 1, Eq. (9): z^2/2 <= V <= (k^2/2) z^2/(k^2 - z^2); both bounds -> z^2/2.
    assert (V >= z**2 / 2).all() and (V <= k**2 / 2 * z**2 / (k**2 - z**2) * (1 + 1e-15)).all()
    gap = np.abs(V - z**2 / 2).max(axis=1)
    assert (np.diff(gap) < 0).all() and gap[-1] < 1e-14
    ups = np.abs(universal.dV_dz(z, k) - z).max(axis=1)
    assert (np.diff(ups) < 0).all() and ups[-1] < 1e-15
    tbf = np.abs(traditional.V(z, k)).max(axis=1)
    assert (np.diff(tbf) < 0).all() and tbf[-1] < 1e-15
    assert np.abs(traditional.dV_dz(z, k)).max(axis=1)[-1] < 1e-15


def test_remark3_n_continuous_at_zero_from_both_sides():
    k, kd = 0.8, 0.6
    h = 10.0 ** -np.arange(1.0, 100.0, 7.0)  # E^3 stays representable
    for side in (1.0, -1.0):
        n = universal.n(side * h, k, kd)
        assert (np.sign(n) == -side).all()  # n = -k_dot E^3/2 + ..., odd in z
        np.testing.assert_allclose(n, -kd * (side * h / k) ** 3 / 2, rtol=0.5, atol=0)
        assert abs(n[-1]) < 1e-290 and np.diff(np.abs(n)).max() <= 0
        assert universal.n(side * 5e-324, k, kd) == 0.0
    assert universal.n(0.0, k, kd) == 0.0
    assert universal.n_dot(0.0, k, kd, 0.2, 0.5) == 0.0
    nd = universal.n_dot(np.array([-1e-9, 1e-9]), k, kd, 0.2, 0.5)
    assert np.abs(nd).max() < 1e-15


def test_theorem1_bounds_hold():
    E = np.linspace(-0.999, 0.999, 401)
    for k in (0.2, 3.0):
        z = k * E
        V = universal.V(z, k)
        assert (V >= z**2 / 2 * (1 - 1e-15)).all()
        assert (V <= k**2 / 2 * E**2 / (1 - E**2) * (1 + 1e-15)).all()


def _path(t: float):
    """Smooth z(t), k(t) crossing z = 0 and approaching the bound (|E| up to 0.84)."""
    k = 1.2 + 0.3 * math.cos(1.3 * t)
    kd = -0.39 * math.sin(1.3 * t)
    kdd = -0.507 * math.cos(1.3 * t)
    z = 0.8 * math.sin(t) + 0.05
    zd = 0.8 * math.cos(t)
    return z, k, kd, kdd, zd


@pytest.mark.parametrize("t0", [0.0, -0.05, 0.6, 1.2, 2.5, 4.0])
def test_n_dot_matches_seven_point_finite_difference(t0):
    z, k, kd, kdd, zd = _path(t0)
    h = 1e-3
    c = {1: 3 / 4, 2: -3 / 20, 3: 1 / 60}
    fd = 0.0
    for j, cj in c.items():
        zp, kp, kdp, _, _ = _path(t0 + j * h)
        zm, km, kdm, _, _ = _path(t0 - j * h)
        fd += cj * (universal.n(zp, kp, kdp) - universal.n(zm, km, kdm))
    fd /= h
    exact = universal.n_dot(z, k, kd, kdd, zd)
    assert abs(exact - fd) <= 1e-10 * (1 + abs(exact))


# ----------------------------------------------------------------------------------------------
# Domain, outside="zero", validation
# ----------------------------------------------------------------------------------------------

METHODS = [
    ("V", ()),
    ("dV_dz", ()),
    ("dV_dk", ()),
    ("n", (0.2,)),
    ("n_dot", (0.2, 0.1, 0.5)),
]


@pytest.mark.parametrize("barrier", [universal, traditional])
@pytest.mark.parametrize(("method", "extra"), METHODS)
def test_outside_raises_and_zero_mode(barrier, method, extra):
    z = np.array([0.5, 1.0, -2.0, 0.3, -0.999])
    k = np.array([1.0, 1.0, 1.5, 0.25, 1.0])
    f = getattr(barrier, method)
    with pytest.raises(BarrierDomainError, match=r"3 point\(s\).*worst \|E\| = 1\.333"):
        f(z, k, *extra)
    out = f(z, k, *extra, outside="zero")
    inside = barrier.inside(z, k)
    np.testing.assert_array_equal(inside, [True, False, False, False, True])
    np.testing.assert_array_equal(out[~inside], 0.0)
    np.testing.assert_array_equal(out[inside], f(z[inside], k[inside], *extra))
    np.testing.assert_array_equal(out[~inside], f(0.0 * z[~inside], k[~inside], *extra))
    for mode in ("raise", "zero"):
        with pytest.raises(ValueError, match="NaN"):
            f(np.array([0.1, np.nan]), 1.0, *extra, outside=mode)
        with pytest.raises(ValueError, match="NaN"):
            f(0.1, np.nan, *extra, outside=mode)
        if extra:
            bad = (np.nan,) + extra[1:]
            with pytest.raises(ValueError, match="NaN"):
                f(0.1, 1.0, *bad, outside=mode)
    assert isinstance(BarrierDomainError("x"), ValueError)


def test_quadratic_has_no_domain_and_ignores_k():
    z = np.array([-5.0, 0.0, 3.0])
    for k in (1.0, np.inf, 0.5):
        np.testing.assert_array_equal(quadratic.V(z, k), z**2 / 2)
        np.testing.assert_array_equal(quadratic.dV_dz(z, k), z)
        np.testing.assert_array_equal(quadratic.dV_dk(z, k), 0.0)
        np.testing.assert_array_equal(quadratic.n(z, k, 1.0), 0.0)
        np.testing.assert_array_equal(quadratic.n_dot(z, k, 1.0, 1.0, 1.0), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        quadratic.V(np.nan, 1.0)


def test_module_functions_domain():
    for f in (log_barrier, g, g_prime):
        with pytest.raises(BarrierDomainError, match="2 point"):
            f([0.5, 1.0, -1.5])
        with pytest.raises(ValueError, match="NaN"):
            f([0.5, np.nan])
    with pytest.raises(BarrierDomainError):
        phi([0.2, 1.0])
    with pytest.raises(BarrierDomainError):
        phi(-1e-3)


def test_invalid_arguments():
    with pytest.raises(ValueError, match="outside"):
        universal.V(0.1, 1.0, outside="clip")
    with pytest.raises(ValueError, match="positive"):
        universal.V(0.1, 0.0)
    with pytest.raises(ValueError, match="finite"):
        universal.V(np.inf, np.inf)


def test_terms_equal_individual_methods():
    z = np.array([-0.7, -1e-120, 0.0, 0.2, 0.6, 0.9995])
    k, kd, kdd, zd = np.array([1.0, 2.0, np.inf, 0.5, 0.7, 1.0]), 0.3, -0.2, 1.5
    for b in BARRIERS.values():
        t = b.terms(z, k, kd, kdd, zd)
        np.testing.assert_array_equal(t.V, b.V(z, k))
        np.testing.assert_array_equal(t.dV_dz, b.dV_dz(z, k))
        np.testing.assert_array_equal(t.dV_dk, b.dV_dk(z, k))
        np.testing.assert_array_equal(t.n, b.n(z, k, kd))
        np.testing.assert_array_equal(t.n_dot, b.n_dot(z, k, kd, kdd, zd))
    t = universal.terms(np.array([0.5, 2.0]), 1.0, 0.1, outside="zero")
    assert t.V[1] == t.dV_dz[1] == t.n[1] == 0.0


def test_registry():
    assert set(BARRIERS) == {"universal", "traditional", "quadratic"}
    for name, barrier in BARRIERS.items():
        assert barrier.name == name and get_barrier(name) is barrier
    with pytest.raises(ValueError, match="allowed: quadratic, traditional, universal"):
        get_barrier("tbf")
    assert isinstance(universal, B.Barrier)


# ----------------------------------------------------------------------------------------------
# Bound selection, normalized error, broadcasting
# ----------------------------------------------------------------------------------------------


def test_select_bound_eqs_5_6():
    z = np.array([0.3, 0.0, -0.2])
    k, P = select_bound(z, 1.0, np.array([2.0, 3.0, 4.0]))
    np.testing.assert_array_equal(k, [2.0, 1.0, 1.0])
    np.testing.assert_array_equal(P, [1.0, 0.0, 0.0])
    k, P, kd, kdd = select_bound(z, [1, 1, 1], [2, 2, 2], ([-1, -2, -3], [4, 5, 6]), (7, 8))
    np.testing.assert_array_equal(kd, [4, -2, -3])
    np.testing.assert_array_equal(kdd, [8, 7, 7])
    k, P = select_bound(0.5, 1.0, np.inf)
    assert k == np.inf and P == 1.0


def test_normalized_error():
    np.testing.assert_array_equal(
        normalized_error([0.5, -3.0, 2.0], [2.0, np.inf, 4.0]), [0.25, 0.0, 0.5]
    )


def test_broadcasting_shapes():
    z = np.linspace(-0.5, 0.5, 6).reshape(2, 1, 3)
    k = np.array([1.0, np.inf, 2.0, 0.7]).reshape(4, 1)
    kd = np.array([0.1, -0.2, 0.3])
    for b in BARRIERS.values():
        for method, extra in [("V", ()), ("dV_dz", ()), ("dV_dk", ()), ("n", (kd,))]:
            out = getattr(b, method)(z, k, *extra)
            assert out.shape == (2, 4, 3)
        out = b.n_dot(z, k, kd, 0.1, np.ones((2, 1, 1)))
        assert out.shape == (2, 4, 3)
        assert b.inside(z, k).shape == (2, 4, 3)
        # Elementwise: every entry equals the scalar evaluation.
        assert b.V(float(z[1, 0, 2]), float(k[2, 0])) == b.V(z, k)[1, 2, 2]
    assert np.ndim(universal.V(0.1, 1.0)) == 0
    assert log_barrier(np.zeros((3, 0))).shape == (3, 0)


# ----------------------------------------------------------------------------------------------
# Finite everywhere on the open set
# ----------------------------------------------------------------------------------------------

open_E = st.floats(-1.0, 1.0, exclude_min=True, exclude_max=True, allow_subnormal=True)
pos_k = st.floats(1e-100, 1e100)
rates = st.floats(-1e3, 1e3)


@given(open_E, pos_k, rates, rates, rates)
def test_all_outputs_finite_on_the_open_set(E, k, kd, kdd, zd):
    z = k * E
    assume(abs(z) < k)
    for b in BARRIERS.values():
        vals = [
            b.V(z, k),
            b.dV_dz(z, k),
            b.dV_dk(z, k),
            b.n(z, k, kd),
            b.n_dot(z, k, kd, kdd, zd),
        ]
        assert np.isfinite(vals).all()
    for f in (log_barrier, g, g_prime):
        assert np.isfinite(f(E))
    assert np.isfinite(phi(E * E))
    assert universal.V(z, k) >= 0.0 and traditional.V(z, k) >= 0.0
