"""Property: any generated hostile expression or option value ends cleanly.

Through the command line (Typer's runner): exit code 0 with finite JSON, or 2 with one
``error:`` line; never a traceback; within a time budget.
"""

import json
import math
import time

from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from ubf_verify.case import case_text
from ubf_verify.cli import app

runner = CliRunner()
PAPER = case_text("paper")
_EXAMPLES = max(8, settings.default.max_examples // 5)

_NUMBERS = ["0", "1", "0.5", "3", "-8", "1e-320", "1e308", "1.7976931348623157e308", "9" * 400,
            "0.123456", "pi", "2e-9", "100"]  # fmt: skip
_FUNCTIONS = ["sin", "cos", "tan", "exp", "log", "sqrt", "abs", "atan", "tanh", "cosh",
              "sinh", "pow", "eval", "__import__"]  # fmt: skip
_OPERATORS = ["+", "-", "*", "/", "**", "^", "//", "%"]

leaves = st.sampled_from(["t", "t - 0.123456", *_NUMBERS])
expressions = st.recursive(
    leaves,
    lambda inner: st.one_of(
        st.tuples(inner, st.sampled_from(_OPERATORS), inner).map(
            lambda p: f"({p[0]}) {p[1]} ({p[2]})"
        ),
        st.tuples(st.sampled_from(_FUNCTIONS), inner).map(lambda p: f"{p[0]}({p[1]})"),
    ),
    max_leaves=12,
) | st.text(alphabet="t()+-*/.0123456789eE sincoxp_[]'\"", max_size=40)

# where the text goes: a reference, a disturbance or a bound (quoted into the TOML)
targets = st.sampled_from([
    ('x = "1.2 + 60*sin(0.02*t)"', 'x = "{}"'),
    ('v = "-0.9 + 2*sin(0.02*t - pi/6) + 1.5*sin(0.3*t)"', 'v = "{}"'),
    ('"0.85 + 0.6*sin(0.05*t)"', '"{}"'),
])  # fmt: skip
options = st.fixed_dictionaries({
    "--t-final": st.sampled_from(["0.5", "1", "2", "1e308", "-1", "nan", "1e7"]),
    "--dt": st.sampled_from(["0.05", "0.5", "1e-7", "0", "inf"]),
    "--rtol": st.sampled_from(["1e-6", "1e-300", "2", "1e-8"]),
})  # fmt: skip


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def _reject_constant(name):
    raise ValueError(f"non-finite JSON constant {name}")


@settings(max_examples=_EXAMPLES, deadline=None)
@given(text=expressions, target=targets, opts=options)
def test_hostile_input_ends_in_exit_0_or_2_without_a_traceback(tmp_path_factory, text, target,
                                                               opts):  # fmt: skip
    old, new = target
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    path = tmp_path_factory.mktemp("hostile") / "case.toml"
    path.write_text(PAPER.replace(old, new.format(escaped), 1), encoding="utf-8")
    args = ["simulate", "--case", str(path), "--backend", "fused", "--json",
            "--time-limit", "20"]  # fmt: skip
    for key, value in opts.items():
        args += [key, value]
    started = time.perf_counter()
    result = runner.invoke(app, args)
    elapsed = time.perf_counter() - started
    assert result.exit_code in (0, 2), (text, opts, result.output, result.exception)
    assert "Traceback" not in result.output
    errors = [line for line in result.stderr.splitlines() if not line.startswith("warning: ")]
    if result.exit_code == 2:
        assert len(errors) == 1 and errors[0].startswith("error: "), result.stderr
    else:
        data = json.loads(result.stdout, parse_constant=_reject_constant)
        assert _finite(data)
    assert elapsed < 60, (text, opts, elapsed)
