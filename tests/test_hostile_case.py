"""Hostile case inputs: each is refused quickly with one clear error, or accepted with a note.

Covers the certified horizon checks (poles and zeros off any grid), expression complexity,
literals beyond double range, TOML nesting, byte-order marks, mistyped horizons and the
warnings where Theorem 2's assumptions fail.
"""

import time

import pytest
import sympy

from ubf_verify.case import (
    BOUND_FLOOR,
    MAX_MAGNITUDE,
    MIN_RTOL,
    CaseError,
    case_from_toml,
    case_text,
    load_case,
)
from ubf_verify.expressions import TIME, ExpressionError, parse_expression
from ubf_verify.interval import certify
from ubf_verify.signals import MAX_NODES, ScalarSignal

PAPER = case_text("paper")


def _paper(old: str, new: str) -> str:
    assert old in PAPER
    return PAPER.replace(old, new)


def _refusal(text: str, **overrides) -> CaseError:
    started = time.perf_counter()
    with pytest.raises(CaseError) as info:
        case_from_toml(text, source="hostile.toml", **overrides)
    assert time.perf_counter() - started < 20
    assert "\n" not in str(info.value)
    return info.value


# ---- certified finiteness and positivity --------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "key", "fragment"),
    [
        ('"0.85 + 0.6*sin(0.05*t)"', '"abs(t - 0.123456)"', "constraints.lower[0]",
         "falls below 1e-09 at t = 0.123456 s"),
        ('x = "1.2 + 60*sin(0.02*t)"', 'x = "2 + 1/(t - 4.12345678)"', "reference.x",
         "at t = 4.12345"),
        ('psi = "0.01*t"', 'psi = "tan(t)"', "reference.psi", "at t = 1.570796 s"),
        ('x = "1.2 + 60*sin(0.02*t)"', 'x = "1.2 + t**100"', "reference.x",
         "exceeds 1e+09 in magnitude at t = 1.230269 s"),
        ('x = "1.2 + 60*sin(0.02*t)"', 'x = "1.7976931348623157e308*t*t"', "reference.x",
         "exceeds 1e+09"),
        ('"0.3 + 0.05*cos(0.05*t)"', '"0.3*exp(-t)"', "constraints.upper[2]",
         "falls below 1e-09 at t = 19.5"),
        ('psi = "0.01*t"', 'psi = "log(t - 1)"', "reference.psi", "is not finite at t = 0 s"),
    ],
)  # fmt: skip
def test_off_grid_failures_are_refused_with_time_and_interval(old, new, key, fragment):
    err = _refusal(_paper(old, new))
    assert err.key == key
    assert fragment in err.reason
    assert "examined " in err.reason


def test_certificate_refutes_exactly_and_proves_the_paper_bounds():
    cert = certify(parse_expression("abs(t - 0.123456)"), 0.0, 300.0, limit=MAX_MAGNITUDE,
                   floor=BOUND_FLOOR)  # fmt: skip
    assert cert.status == "refuted"
    assert cert.interval[0] <= cert.t <= cert.interval[1]
    assert abs(cert.t - 0.123456) < 1e-8
    proven = certify(parse_expression("0.85 + 0.6*sin(0.05*t)"), 0.0, 300.0,
                     limit=MAX_MAGNITUDE, floor=BOUND_FLOOR)  # fmt: skip
    assert proven.status == "proven"


def test_validation_of_every_builtin_case_is_fast():
    from ubf_verify.case import BUILTIN_CASES

    load_case("paper")  # compile once
    started = time.perf_counter()
    for name in BUILTIN_CASES:
        load_case(name)
    assert time.perf_counter() - started < 10  # generous: the machine may be loaded


# ---- expression complexity and literals ---------------------------------------------------


def test_product_of_many_sines_is_refused_before_it_is_differentiated_twice():
    text = "1.2 + " + "*".join(f"sin({i}*t)" for i in range(1, 61))
    started = time.perf_counter()
    with pytest.raises(ExpressionError, match="too complex: its first derivative has more than"):
        ScalarSignal.from_text(text, where="reference.x")
    assert time.perf_counter() - started < 10


def test_a_modest_product_is_accepted():
    text = "1.2 + " + "*".join(f"sin({i}*t)" for i in range(1, 6))
    signal = ScalarSignal.from_text(text)
    assert sum(1 for _ in sympy.preorder_traversal(signal.derivatives[2])) <= MAX_NODES[2]


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1.2 + " + "9" * 900 + "*t", "integer literal of 900 digits is beyond the range"),
        ("(-8)**(1/3)", "negative number to a fractional power"),
        ("(-2)**0.5", "negative number to a fractional power"),
    ],
)
def test_literals_beyond_range_and_complex_constants(text, fragment):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, where="reference.x")
    assert fragment in str(info.value)
    assert "float()" not in str(info.value)


def test_error_shows_a_shortened_text_not_the_whole_list():
    err = _refusal(_paper('x = "1.2 + 60*sin(0.02*t)"', 'x = "1.2 + ' + "9" * 900 + '*t"'))
    assert len(str(err)) < 600
    assert "9" * 100 not in str(err)


def test_expression_with_negative_base_and_time_is_left_to_the_certificate():
    expr = parse_expression("(-t)**(1/3)")
    assert expr.has(TIME)
    err = _refusal(_paper('psi = "0.01*t"', 'psi = "(-1 - t)**(1/3)"'))
    assert "is not finite" in err.reason


# ---- TOML layer ---------------------------------------------------------------------------


def test_deeply_nested_toml_is_one_line_not_a_recursion_error():
    err = _refusal(PAPER + "\nfoo = " + "[" * 500 + "]" * 500 + "\n")
    assert "nested deeper than" in err.reason


def test_moderately_nested_toml_names_the_key():
    err = _refusal(PAPER + "\nfoo = " + "[" * 12 + "]" * 12 + "\n")
    assert "foo[0][0]" in err.key
    assert "at most 8" in err.reason


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_text("\ufeff" + PAPER, encoding="utf-8")
    assert load_case(path) == load_case("paper")


def test_integer_beyond_tomllib_digits_is_refused_cleanly():
    err = _refusal(_paper("kappa1 = 40.0", "kappa1 = " + "9" * 5000))
    assert "invalid TOML value" in err.reason


def test_huge_integer_gain_is_refused_cleanly():
    err = _refusal(_paper("kappa1 = 40.0", "kappa1 = " + "9" * 400))
    assert err.key == "gains.kappa1"
    assert "beyond the range of a double" in err.reason


@pytest.mark.parametrize("override", [None, 1.0])
def test_string_t_final_is_refused_even_when_overridden(override, tmp_path):
    path = tmp_path / "f.toml"
    path.write_text(_paper("t_final = 300.0", 't_final = "300"'), encoding="utf-8")
    with pytest.raises(CaseError) as info:
        load_case(path, t_final=override)
    assert info.value.key == "t_final"
    assert "expected a number, got string" in info.value.reason


def test_t_final_of_1e308_in_a_file_is_refused_through_the_growing_reference():
    # psi_d = 0.01 t leaves the accepted magnitude long before t = 1e308 s
    err = _refusal(_paper("t_final = 300.0", "t_final = 1e308"))
    assert err.key == "reference.psi"
    assert "exceeds 1e+09 in magnitude at t = 1e+11 s" in err.reason


# ---- solver options -----------------------------------------------------------------------


def test_rtol_below_the_solver_floor_is_refused():
    err = _refusal(_paper("rtol = 1e-8", "rtol = 1e-300"))
    assert err.key == "solver.rtol"
    assert f"{MIN_RTOL:.3g}" in err.reason


def test_max_step_far_below_any_useful_step_is_refused():
    err = _refusal(_paper("max_step = 0.5", "max_step = 1e-300"))
    assert err.key == "solver.max_step"


# ---- warnings where Theorem 2 gives no guarantee -------------------------------------------


def test_weak_gains_warn_but_are_accepted():
    case = case_from_toml(
        _paper("H2 = [2.0, 2.0, 2.0]", "H2 = [0.3, 2.0, 2.0]").replace(
            "kappa1 = 40.0", "kappa1 = 0.5"
        )
    )
    text = " | ".join(case.warnings)
    assert "H2 - I/2 is not positive definite" in text
    assert "kappa1 = 0.5 <= 1" in text
    assert all("\n" not in w for w in case.warnings)


def test_simultaneous_vanishing_rates_warn_about_hbar1():
    assert load_case("paper").warnings == ()
    notes = load_case("symmetric-tv").warnings
    assert len(notes) == 1 and "Hbar1 (Eq. (17)) is not differentiable" in notes[0]
    smooth = load_case("symmetric-tv").replace(
        gains=load_case("symmetric-tv").gains.__class__(H1=[4, 4, 4], H2=[2, 2, 2],
                                                        kappa1=40.0, beta=0.01)
    )  # fmt: skip
    assert smooth.warnings == ()
