"""Hostile method and expectation files through the command line: exit 2, one line, no
traceback, bounded wall time; barrier texts drawn by hypothesis end in exit 0 or 2.

The inputs are those of the defect report on method, expectation and cache surfaces:
constants at the edge of the double range, non-integer or extreme powers of ``k``, a NUL in
a barrier's name, endless streams and FIFOs as files, deep nesting and 5000-digit numbers,
and barriers whose symbolic derivation explodes.
"""

import os
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from ubf_verify.cli import app

runner = CliRunner()
LOG = "log(1/(1-E**2))"
#: Wall-clock bound of one refusal [s] (generous: the suite shares two cores).
REFUSAL_SECONDS = 30


def _method(tmp_path, name, V, barrier_name=None):
    path = tmp_path / f"{name}.toml"
    extra = f'name = "{barrier_name}"\n' if barrier_name else ""
    path.write_text(f'name = "{name}"\n[barrier]\n{extra}V = "{V}"\n')
    return path


def _refused(args, fragment, seconds=REFUSAL_SECONDS):
    start = time.monotonic()
    result = runner.invoke(app, args)
    elapsed = time.monotonic() - start
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and fragment in lines[0], lines[0]
    assert elapsed < seconds
    return lines[0]


@pytest.mark.parametrize(
    ("V", "fragment"),
    [
        (f"1e-300*k**2*{LOG}", "within 1e-100 to 1e+100"),
        (f"1e300*k**2*{LOG}", "V reaches 1.66e+300 at E = 0.9"),
        ("exp(1000)*k**2*E**2", "V reaches 1.59e+434"),
        (f"k**0.5*{LOG}", "must be an integer from -4 to 4; here p = 1/2"),
        (f"k**pi*{LOG}", "must be an integer from -4 to 4; here p = pi"),
        (f"k**1e-300*{LOG}", "the power p of k must be an integer from -4 to 4"),
        (f"k**(-100)*{LOG}", "here p = -100"),
    ],
)
def test_barrier_numbers_are_refused_in_one_line(tmp_path, V, fragment):
    path = _method(tmp_path, "m", V)
    _refused(["simulate", "--case", "paper", "--t-final", "1", "--method", str(path)], fragment)


def test_nul_in_barrier_name_is_refused(tmp_path):
    path = tmp_path / "nul.toml"
    path.write_text('name = "nul"\n[barrier]\nname = "a\\u0000b"\nV = "k**2*E**2"\n')
    _refused(["simulate", "--case", "paper", "--method", str(path)], "barrier.name")


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_endless_streams_as_method_or_expectation_files(tmp_path, kind):
    for name in ("m.toml", "e.toml", "e.json"):
        path = tmp_path / name
        if kind == "fifo":
            os.mkfifo(path)
        else:
            path.symlink_to("/dev/zero")
    what = "FIFO" if kind == "fifo" else "character device"
    _refused(["simulate", "--case", "paper", "--method", str(tmp_path / "m.toml")], what)
    for name in ("e.toml", "e.json"):
        _refused(["check", "--claims", "barrier", "--expect", str(tmp_path / name)], what)


@pytest.mark.parametrize(
    ("name", "text", "fragment"),
    [
        ("deep.json", "[" * 5000 + "]" * 5000, "nested deeper than 32 levels"),
        ("deep.toml", "a = " + "[" * 5000 + "]" * 5000, "nested deeper than 32 levels"),
        ("inline.toml", "a = " + "{b = " * 3000 + "1" + "}" * 3000, "nested deeper than 32"),
        ("long.json", '{"universal": {"barrier": ' + "9" * 5000 + "}}", "more than 4000 digits"),
    ],
)
def test_hostile_expectation_files(tmp_path, name, text, fragment):
    path = tmp_path / name
    path.write_text(text)
    _refused(["check", "--claims", "barrier", "--expect", str(path)], fragment)


def test_an_exploding_derivation_ends_within_the_time_limit(tmp_path):
    # A product of sines whose derivation outgrows any budget: --time-limit 3 caps it.
    V = "k**2*E**2*" + "*".join(f"(2+sin({i}*E+1/(1-E**2)))" for i in range(1, 13))
    path = _method(tmp_path, "sines", V)
    line = _refused(
        ["simulate", "--case", "paper", "--time-limit", "3", "--method", str(path)],
        "barrier 'sines'",
        seconds=20,
    )
    assert "did not finish within" in line or "nodes" in line


def test_the_exponential_barrier_derives_within_its_budget(tmp_path, monkeypatch):
    """A real design of the literature: derived (series by truncated-series arithmetic),
    never a hang."""
    from ubf_verify.methods.definition import define_barrier

    monkeypatch.setenv("UBF_VERIFY_CACHE", "off")
    start = time.monotonic()
    defn = define_barrier("k**2*(exp(E**2/(1-E**2)) - 1)", name="exponential")
    assert time.monotonic() - start < 30
    assert defn.p == 2 and defn.singular
    # f = E^2 + E^4 + 3 E^6 / 2 + ...: exp(x) - 1 with x = E^2 / (1 - E^2)
    assert defn.f.valuation == 2 and defn.f.coeffs[:3] == (1.0, 1.5, 13 / 6)


# ---- barrier texts drawn by hypothesis ------------------------------------------------------

_ATOMS = st.sampled_from(["E", "E**2", "k", "k**2", "pi", "2", "0.5", "1e-300", "1e300",
                          "(1-E**2)", "(1-E)", "1/(1-E**2)"])  # fmt: skip
_FUNCS = st.sampled_from(["log", "exp", "sin", "cos", "tan", "atan", "sqrt", "abs", "tanh"])


def _expressions():
    return st.recursive(
        _ATOMS,
        lambda inner: st.one_of(
            st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**"]), inner).map(
                lambda t: f"({t[0]}{t[1]}{t[2]})"
            ),
            st.tuples(_FUNCS, inner).map(lambda t: f"{t[0]}({t[1]})"),
        ),
        max_leaves=6,
    )


@pytest.fixture(scope="module")
def warm():
    """One run first, so the bound below measures the barrier, not the first imports."""
    runner.invoke(app, ["simulate", "--case", "paper", "--t-final", "0.1"])


@settings(
    max_examples=max(2, settings.default.max_examples // 20),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(V=_expressions())
def test_drawn_barriers_end_in_exit_0_or_2(tmp_path, warm, V):
    path = _method(tmp_path, "drawn", V)
    start = time.monotonic()
    result = runner.invoke(
        app,
        ["simulate", "--case", "paper", "--t-final", "0.1", "--time-limit", "10",
         "--method", str(path)],
    )  # fmt: skip
    assert result.exit_code in (0, 2), (V, result.output)
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), (V, result.stderr)
    assert time.monotonic() - start < 40, V


def test_a_numba_compile_error_is_one_line(monkeypatch):
    """A backstop: the checks above are meant to keep numba from failing at all."""
    from numba.core.errors import TypingError

    from ubf_verify.methods import registry

    def broken(method):
        raise TypingError("Failed in nopython mode pipeline\nInt value is too large: 10**300")

    monkeypatch.setattr(registry, "resolve_method", broken)
    _refused(["simulate", "--case", "paper", "--method", "pbf"], "could not compile")


def test_generated_kernels_print_wide_integers_as_doubles():
    import sympy

    from ubf_verify.kernels.scalar import KernelPrinter

    x = sympy.Symbol("x")
    text = KernelPrinter().doprint(sympy.Integer(10) ** 300 * x + sympy.Rational(1, 3 * 10**300))
    assert "1e+300" in text and "e-301" in text and "**" not in text
