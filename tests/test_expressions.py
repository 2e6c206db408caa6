"""Safe expression parser: the grammar, every rejection class, and no code execution."""

import os
import sys

import pytest
import sympy

from ubf_verify.expressions import (
    MAX_DEPTH,
    MAX_LENGTH,
    TIME,
    ExpressionError,
    parse_expression,
)

t = TIME
R = sympy.Rational


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1.2 + 60*sin(0.02*t)", R(6, 5) + 60 * sympy.sin(R(1, 50) * t)),
        ("60*(1 - cos(0.02*t))", 60 * (1 - sympy.cos(R(1, 50) * t))),
        ("0.01*t", R(1, 100) * t),
        ("-sin(0.09*t + pi/3)", -sympy.sin(R(9, 100) * t + sympy.pi / 3)),
        ("1e-3*t**2", R(1, 1000) * t**2),
        ("+t - -t", 2 * t),
        ("1/3", sympy.Rational(1, 3)),
        ("2**-1", sympy.Rational(1, 2)),
        ("t**0.5", sympy.sqrt(t)),
        ("2**0.5", sympy.sqrt(2)),
        ("1.5e3", sympy.Integer(1500)),
        ("3", sympy.Integer(3)),
        ("  (t)  ", t),
        ("exp(1)", sympy.E),
        ("abs(t - 1)", sympy.Abs(t - 1)),
        ("atan(t) + tanh(t) + sinh(t) + cosh(t)", sympy.atan(t) + sympy.tanh(t) + sympy.sinh(t)
         + sympy.cosh(t)),
        ("sqrt(1 + t**2) * log(2 + t) / tan(1 + t)",
         sympy.sqrt(1 + t**2) * sympy.log(2 + t) / sympy.tan(1 + t)),
        ("+".join(["t"] * 200), 200 * t),
    ],
)  # fmt: skip
def test_valid_expressions_match_sympy(text, expected):
    expr = parse_expression(text)
    assert sympy.simplify(expr - expected) == 0
    assert expr.free_symbols <= {TIME}


@pytest.mark.parametrize("literal", ["0.1", "0.30000000000000004", "1e-300", "5e-324", "1.7e308"])
def test_decimal_literals_are_exact(literal):
    expr = parse_expression(literal)
    assert expr == sympy.Rational(literal)
    assert float(expr) == float(literal)


def test_time_symbol_is_real():
    assert TIME.name == "t"
    assert TIME.is_real
    assert parse_expression("t") is TIME


@pytest.mark.parametrize("text", ["inf", "INF", "  Inf  "])
def test_inf_only_when_allowed(text):
    assert parse_expression(text, allow_inf=True) is sympy.oo
    with pytest.raises(ExpressionError, match="only accepted for constraint bounds"):
        parse_expression(text)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty"),
        ("   ", "empty"),
        ("t^2", r"use '\*\*'"),
        ("t // 2", "floor division"),
        ("t % 2", "modulo"),
        ("x + 1", "unknown name 'x'"),
        ("e", "unknown name 'e'"),
        ("E*t", "unknown name 'E'"),
        ("2*inf", "must be the whole text"),
        ("sin", "must be called"),
        ("foo(t)", "unknown function 'foo'"),
        ("pow(t, 2)", "unknown function 'pow'"),
        ("atan2(t, 1)", "unknown function 'atan2'"),
        ("max(t, 1)", "unknown function 'max'"),
        ("sin(t, 1)", "exactly 1 argument, got 2"),
        ("sin()", "exactly 1 argument, got 0"),
        ("sin(x=t)", "keyword"),
        ("sin(*t)", "starred"),
        ("math.sin(t)", "no attributes"),
        ("t.real", "attribute access"),
        ("t[0]", "subscripts"),
        ("lambda: 1", "lambda"),
        ("[x for x in ()]", "comprehensions"),
        ("(x for x in ())", "generator"),
        ("'a'", "not a real number"),
        ('"a"*10', "not a real number"),
        ("f'{t}'", "strings"),
        ("True", "not a real number"),
        ("None", "not a real number"),
        ("1j", "not a real number"),
        ("t < 1", "comparisons"),
        ("t and 1", "'and'/'or'"),
        ("1 if t else 2", "conditional"),
        ("(t, 1)", "tuples"),
        ("[t]", "lists"),
        ("{t: 1}", "dictionaries"),
        ("(t := 1)", "assignments"),
        ("~t", "unary operator"),
        ("(t", "syntax error"),
        ("t +", "syntax error"),
        ("1/0", "not finite"),
        ("log(0)", "not finite"),
        ("sqrt(-1)", "not real"),
        ("1e999", "beyond the range of a double"),
        ("t**1000", "exponent"),
        ("9**9**9**9", "exponent"),
        ("((((2*t)**100)**100)**100)", "too large"),
        ("2.0**1000.0", "exponent"),
        ("-" * (MAX_DEPTH + 5) + "t", "nested deeper"),
        ("sin(" * (MAX_DEPTH + 1) + "t" + ")" * (MAX_DEPTH + 1), "nested deeper"),
        ("t" + "+t" * 600, "longer than"),
    ],
)
def test_rejections(text, fragment):
    with pytest.raises(ExpressionError, match=fragment):
        parse_expression(text, where="cases/my.toml: reference.x")


def test_error_names_where_text_column_and_allowed():
    with pytest.raises(ExpressionError) as info:
        parse_expression("1 + foo(t)", where="cases/my.toml: reference.x")
    err = info.value
    message = str(err)
    assert message.startswith("cases/my.toml: reference.x: ")
    assert "'1 + foo(t)'" in message
    assert "column 5" in message
    assert "allowed are" in message and "sin" in message and "pi" in message
    assert err.where == "cases/my.toml: reference.x"
    assert err.text == "1 + foo(t)"
    assert err.column == 5
    assert isinstance(err, ValueError)
    assert err.detail in message


def test_column_accounts_for_leading_whitespace():
    with pytest.raises(ExpressionError) as info:
        parse_expression("   t + y")
    assert info.value.column == 8


def test_non_string_rejected():
    with pytest.raises(ExpressionError, match="expected a string"):
        parse_expression(3)  # type: ignore[arg-type]


def test_length_limit_boundary():
    ok = "t" + "+0" * ((MAX_LENGTH - 1) // 2)
    assert len(ok) <= MAX_LENGTH
    parse_expression(ok)
    with pytest.raises(ExpressionError, match="longer than"):
        parse_expression(ok + " " * (MAX_LENGTH + 1 - len(ok)))


MALICIOUS = [
    "__import__('os').system('echo hi')",
    "().__class__.__bases__[0].__subclasses__()",
    "open('x')",
    "open('pwned.txt', 'w').write('x')",
    "lambda: 1",
    "t.__class__",
    "[x for x in ()]",
    '"a"*10',
    "exec('import os')",
    "eval('1')",
    "globals()",
    "__builtins__",
    "getattr(t, 'x')",
    "sin.__globals__",
    "(lambda: __import__('os').system('touch pwned.txt'))()",
]


_AUDITED = ("exec", "os.system", "subprocess.Popen", "os.posix_spawn", "os.exec", "os.spawn")
_recording: list[list[tuple[str, tuple]]] = []


def _audit(event, args):
    if not _recording:
        return
    opened = event == "open" and os.path.basename(str(args[0])) in ("x", "pwned.txt")
    if event in _AUDITED or opened:
        _recording[-1].append((event, args))


sys.addaudithook(_audit)


@pytest.mark.parametrize("text", MALICIOUS)
def test_code_is_never_run(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    system_calls = []
    monkeypatch.setattr(os, "system", lambda *a: system_calls.append(a) or 0)
    events: list[tuple[str, tuple]] = []
    _recording.append(events)
    try:
        with pytest.raises(ExpressionError):
            parse_expression(text)
    finally:
        _recording.pop()
    assert events == []
    assert system_calls == []
    assert list(tmp_path.iterdir()) == []


def test_audit_hook_sees_code_execution():
    # control: the hook used above does record execution of code
    events: list[tuple[str, tuple]] = []
    _recording.append(events)
    try:
        exec("pass")
    finally:
        _recording.pop()
    assert [e for e, _ in events] == ["exec"]
