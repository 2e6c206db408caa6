"""Time signals: derivatives, infinite bounds, scalar/array agreement and shapes."""

import math
import timeit

import numpy as np
import pytest
import sympy

from ubf_verify.expressions import TIME, ExpressionError
from ubf_verify.signals import AXES, ScalarSignal, VectorSignal

PAPER_REFERENCE = ["1.2 + 60*sin(0.02*t)", "60*(1 - cos(0.02*t))", "0.01*t"]
PAPER_LOWER = ["0.85 + 0.6*sin(0.05*t)", "3 + cos(0.05*t)", "0.2 + 0.05*sin(0.05*t)"]
TIMES = np.array([0.0, 0.37, 1.3, 17.0, 123.4, 299.9])


def vector(texts, allow_inf=False):
    return VectorSignal.from_texts(texts, where="test", allow_inf=allow_inf)


@pytest.mark.parametrize(
    "text",
    [
        "1.2 + 60*sin(0.02*t)",
        "-sin(0.09*t + pi/3) - 4*sin(0.01*t)",
        "exp(-0.1*t)*cos(t)",
        "sqrt(1 + t**2)",
        "log(2 + t) + atan(t) + tanh(0.1*t)",
        "t**3/6",
    ],
)
def test_scalar_derivatives_match_sympy(text):
    s = ScalarSignal.from_text(text)
    expr = s.expr
    for tv in TIMES:
        expected = [float(sympy.diff(expr, TIME, k).subs(TIME, tv)) for k in range(3)]
        np.testing.assert_allclose(s.jet(float(tv)), expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("text", PAPER_REFERENCE + PAPER_LOWER)
def test_derivatives_match_finite_differences(text):
    s = ScalarSignal.from_text(text)
    h = 1e-4
    for tv in TIMES[1:]:
        f = [s.jet(tv + k * h)[0] for k in (-1, 0, 1)]
        d1 = (f[2] - f[0]) / (2 * h)
        d2 = (f[2] - 2 * f[1] + f[0]) / h**2
        jet = s.jet(tv)
        assert jet[1] == pytest.approx(d1, rel=1e-6, abs=1e-8)
        assert jet[2] == pytest.approx(d2, rel=1e-3, abs=1e-5)


def test_scalar_shapes_and_constant_broadcast():
    s = ScalarSignal.from_text("0.9")
    assert s.is_constant and not s.is_infinite
    assert s.jet(2.0).shape == (3,)
    out = s.jet(np.zeros((4, 5)))
    assert out.shape == (4, 5, 3)
    np.testing.assert_array_equal(out[..., 0], 0.9)
    np.testing.assert_array_equal(out[..., 1:], 0.0)
    assert out.dtype == np.float64


def test_linear_signal_second_derivative_is_zero_array():
    s = ScalarSignal.from_text("0.01*t")
    out = s.jet(TIMES)
    np.testing.assert_allclose(out[:, 0], 0.01 * TIMES)
    np.testing.assert_array_equal(out[:, 1], 0.01)
    np.testing.assert_array_equal(out[:, 2], 0.0)


def test_infinite_scalar():
    s = ScalarSignal.from_text("inf", allow_inf=True)
    assert s.is_infinite and s.is_constant
    assert s.text == "inf"
    jet = s.jet(1.0)
    assert jet[0] == math.inf
    assert jet[1] == 0.0 and jet[2] == 0.0
    out = s.jet(TIMES)
    assert out.shape == (TIMES.size, 3)
    assert np.all(np.isposinf(out[:, 0]))
    np.testing.assert_array_equal(out[:, 1:], 0.0)


def test_scalar_signal_rejects_text_and_other_symbols():
    with pytest.raises(TypeError, match="from_text"):
        ScalarSignal("sin(t)")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="only t"):
        ScalarSignal(sympy.Symbol("x") + TIME)
    with pytest.raises(ValueError, match="neither finite"):
        ScalarSignal(-sympy.oo)


def test_number_constructor_and_text():
    s = ScalarSignal(3)
    assert s.is_constant and s.text == "3"
    np.testing.assert_array_equal(s.jet(0.0), [3.0, 0.0, 0.0])
    assert ScalarSignal.from_text(" 2*t ").text == " 2*t "


def test_abs_drops_impulse():
    s = ScalarSignal.from_text("abs(t - 1)")
    np.testing.assert_allclose(s.jet(2.0), [1.0, 1.0, 0.0])
    np.testing.assert_allclose(s.jet(0.5), [0.5, -1.0, 0.0])
    np.testing.assert_allclose(s.jet(np.array([0.5, 2.0]))[:, 2], 0.0)


def test_domain_errors_give_nan_not_exceptions():
    s = ScalarSignal.from_text("log(t - 1)")
    assert np.isnan(s.jet(0.5)[0])
    np.testing.assert_allclose(s.jet(2.0), [0.0, 1.0, -1.0])
    out = s.jet(np.array([0.5, 2.0]))
    assert np.isnan(out[0, 0]) and out[1, 0] == 0.0
    big = ScalarSignal.from_text("exp(1000*t)")
    assert big.jet(10.0)[0] == math.inf
    root = ScalarSignal.from_text("t**(1/3)")
    assert np.isnan(root.jet(-8.0)[0])


def test_vector_jet_layout_and_shapes():
    v = vector(PAPER_REFERENCE)
    jet = v.jet(1.3)
    assert jet.shape == (3, 3)
    assert jet.dtype == np.float64
    for axis, component in enumerate(v.components):
        np.testing.assert_array_equal(jet[:, axis], component.jet(1.3))
    np.testing.assert_allclose(jet[0], [1.2 + 60 * math.sin(0.026), 60 * (1 - math.cos(0.026)),
                                        0.013])  # fmt: skip
    np.testing.assert_allclose(jet[1], [1.2 * math.cos(0.026), 1.2 * math.sin(0.026), 0.01])
    np.testing.assert_allclose(jet[2], [-0.024 * math.sin(0.026), 0.024 * math.cos(0.026), 0.0])
    assert v.jet(TIMES).shape == (TIMES.size, 3, 3)
    assert v.jet(np.zeros((2, 4))).shape == (2, 4, 3, 3)
    assert v.jet(np.array(1.3)).shape == (3, 3)
    assert v.value(TIMES).shape == (TIMES.size, 3)


@pytest.mark.parametrize(
    "texts",
    [
        PAPER_REFERENCE,
        PAPER_LOWER,
        ["0.9", "inf", "0.2 + 0.05*sin(0.05*t)"],
        ["inf", "inf", "inf"],
        ["abs(t - 1)", "log(t - 1)", "3"],
    ],
)
def test_vector_scalar_and_array_agree(texts):
    v = vector(texts, allow_inf=True)
    grid = np.concatenate([TIMES, [0.5, 1.0, 2.0]])
    array = v.jet(grid)
    for i, tv in enumerate(grid):
        np.testing.assert_allclose(v.jet(float(tv)), array[i], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(v.jet(np.float64(tv)), array[i], rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(v.jet(2), v.jet(2.0))


def test_vector_infinite_components():
    v = vector(["0.9", "inf", "0.2 + 0.05*sin(0.05*t)"], allow_inf=True)
    np.testing.assert_array_equal(v.is_infinite, [False, True, False])
    assert not v.is_constant
    for jet in (v.jet(3.0), v.jet(TIMES)[2]):
        assert jet[0, 1] == math.inf
        assert jet[1, 1] == 0.0 and jet[2, 1] == 0.0
        assert np.isfinite(jet[:, [0, 2]]).all()
    with pytest.raises(ValueError):
        v.is_infinite[0] = True


def test_vector_texts_and_constant():
    v = vector(["0.9", "3.2", "0.2"])
    assert v.texts == ("0.9", "3.2", "0.2")
    assert v.is_constant
    assert not v.is_infinite.any()
    assert len(AXES) == 3


def test_vector_from_texts_errors():
    with pytest.raises(ValueError, match="expected 3"):
        VectorSignal.from_texts(["t", "t"], where="x", allow_inf=False)
    with pytest.raises(ExpressionError, match=r"^lim\[1\]: "):
        VectorSignal.from_texts(["t", "inf", "t"], where="lim", allow_inf=False)
    with pytest.raises(ValueError, match="three"):
        VectorSignal([ScalarSignal(1)])


def test_equality():
    a = vector(PAPER_REFERENCE)
    b = vector(PAPER_REFERENCE)
    assert a == b and hash(a) == hash(b)
    assert a != vector(PAPER_LOWER)


def test_scalar_jet_is_fast():
    v = vector(PAPER_REFERENCE)
    number = 2000
    per_call = min(timeit.repeat(lambda: v.jet(1.3), number=number, repeat=5)) / number
    assert per_call < 20e-6
